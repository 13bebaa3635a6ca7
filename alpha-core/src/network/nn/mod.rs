//! Neural-network layers of the ALPHA policy, each in an f32 reference form and an int8 form,
//! one layer per file. The [`network`](crate::network) module assembles them.
//!
//! # Conventions (the contract the trainer mirrors)
//! - Activations are f32 slices, row-major: a token matrix `[n, d]` is `n` rows of `d`; a
//!   feature map `[c, h, w]` is channel-major.
//! - Weights are [`Matrix`] views (`[out, in]`, `y = W x + b`) and [`Vector`] biases borrowed
//!   from the blob; see [`tensor`].
//! - [`Precision::F32`]: every product in f32 (an int8 matrix is dequantized on the fly, so the
//!   f32 path runs on any blob). [`Precision::Int8`]: every weight product is int8 × int8 with
//!   i32 accumulation (see [`quant`] for the activation quantization and rounding); products of
//!   two activations (attention scores, attention-weighted sums), softmax, LayerNorm, sigmoid and
//!   tanh stay in f32.
//! - Transcendental functions go through [`math`] (libm, or micromath with the `micromath`
//!   feature).

pub mod conv;
pub mod encoder;
pub mod focus;
pub mod linear;
pub mod lstm;
pub mod math;
pub mod norm;
pub mod quant;
pub mod tensor;

pub use linear::Linear;
pub use tensor::{MAX_NAME, Matrix, Shape, Storage, TensorName, TensorSource, TensorSpec, Vector};

/// Which arithmetic a forward pass uses; see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Precision {
    /// f32 everywhere: the reference.
    F32,
    /// int8 weights and activations in every weight product, i32 accumulation.
    #[default]
    Int8,
}
