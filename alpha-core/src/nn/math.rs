//! Transcendental functions of the forward pass (placeholder bodies; see the layer issue).

/// eˣ.
pub fn exp(x: f32) -> f32 {
    libm::expf(x)
}

/// √x.
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// tanh x.
pub fn tanh(x: f32) -> f32 {
    libm::tanhf(x)
}

/// The logistic sigmoid `1 / (1 + e⁻ˣ)`.
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}
