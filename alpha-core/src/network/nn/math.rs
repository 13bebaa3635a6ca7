//! Transcendental functions of the forward pass: [`exp`], [`sqrt`], [`tanh`] and [`sigmoid`].
//!
//! # Backends
//! - Default: libm (`expf`, `sqrtf`, `tanhf`), each within about one unit in the last place;
//!   [`sigmoid`] is `1 / (1 + exp(−x))` on top of libm's `expf`.
//! - Feature `micromath`: [`exp`] and [`sqrt`] are micromath's approximations
//!   (`micromath::F32Ext`), guarded for the inputs where they are wrong or trip a debug assertion
//!   (non-finite, zero, and results outside the normal range); micromath has no tanh, so
//!   [`tanh`] is built from [`exp`] (an odd Taylor polynomial below |x| = 0.5, where the
//!   `(1 − e⁻²ˣ) / (1 + e⁻²ˣ)` form loses its relative accuracy), and [`sigmoid`] is
//!   `1 / (1 + exp(−x))` on micromath's exp.
//!
//! # Error bounds
//! The constants [`EXP_REL_ERROR`], [`SQRT_REL_ERROR`], [`TANH_ABS_ERROR`] and
//! [`SIGMOID_ABS_ERROR`] are the documented bounds of the backend compiled in. The test
//! `math_error_bounds` of `alpha-core/tests/nn_layers.rs` measures every function against libm's
//! f64 functions over a dense grid (every 2⁻¹⁰ on −88..=88 for exp, tanh and sigmoid, the
//! relative error of exp counted where eˣ is a normal f32, x ≥ −87.3; for sqrt every normal
//! exponent with 4096 mantissas each) and asserts them; with the feature, the test
//! `micromath_error_vs_libm` measures micromath against libm's f32 functions (every 2⁻¹² on
//! −87..=88). Measured maxima:
//!
//! | function  | metric   | libm vs f64 | micromath vs f64 | micromath vs libm f32 | bound (libm / micromath) |
//! |-----------|----------|-------------|------------------|-----------------------|--------------------------|
//! | `exp`     | relative | 7.2e-8      | 2.39e-3          | 2.39e-3               | 1.2e-7 / 2.4e-3          |
//! | `sqrt`    | relative | 5.8e-8      | 1.74e-3          | 1.74e-3               | 6.0e-8 / 1.8e-3          |
//! | `tanh`    | absolute | 7.2e-8      | 7.5e-4           | 7.6e-4                | 1.2e-7 / 8.0e-4          |
//! | `tanh`    | relative | 1.3e-7      | 1.26e-3          |                       |                          |
//! | `sigmoid` | absolute | 8.9e-8      | 5.3e-4           | 5.3e-4                | 1.8e-7 / 5.5e-4          |
//!
//! (libm's sqrt is correctly rounded, hence `u = 2⁻²⁴`; the libm sigmoid bound is `3u`: one
//! ulp of exp and two roundings.) micromath's exp is a 4-term Taylor series on the fraction
//! of `x / ln 2`, worst just above a negative integer multiple of ln 2; its `sqrt` is the
//! classic exponent-halving bit trick, 6.07e-2 off at worst; one Newton step on top of it brings
//! that to 1.74e-3 (the error goes straight into the scale of every LayerNorm output, see
//! [`norm`](super::norm)).
//!
//! Special values, both backends: `exp(−∞) = 0`, `exp(+∞) = +∞`, `exp(NaN) = NaN`;
//! `sqrt(±0) = ±0`, `sqrt(+∞) = +∞`, `sqrt(x < 0) = NaN`; `tanh(±∞) = ±1`; `sigmoid(−∞) = 0`,
//! `sigmoid(+∞) = 1`; NaN gives NaN everywhere.

/// Bound on `|exp(x) − eˣ| / eˣ` wherever `eˣ` is a normal f32 (`−87.3 ≤ x ≤ 88.7`); below
/// that the result is within `2⁻¹²⁶` of `eˣ` (micromath returns 0 there).
pub const EXP_REL_ERROR: f32 = if cfg!(feature = "micromath") { 2.4e-3 } else { 1.2e-7 };

/// Bound on `|sqrt(x) − √x| / √x` for a normal or zero `x ≥ 0`.
pub const SQRT_REL_ERROR: f32 = if cfg!(feature = "micromath") { 1.8e-3 } else { 6.0e-8 };

/// Bound on `|tanh(x) − tanh x|` for every finite `x`.
pub const TANH_ABS_ERROR: f32 = if cfg!(feature = "micromath") { 8.0e-4 } else { 1.2e-7 };

/// Bound on `|sigmoid(x) − σ(x)|` for every finite `x`.
pub const SIGMOID_ABS_ERROR: f32 = if cfg!(feature = "micromath") { 5.5e-4 } else { 1.8e-7 };

/// eˣ, within [`EXP_REL_ERROR`] (relative).
#[inline]
pub fn exp(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        // ln(f32::MAX) ≈ 88.7228 and ln(f32::MIN_POSITIVE) ≈ −87.3365: outside, micromath builds
        // a wrong exponent field (and trips its debug assertion at 128); inside, its result is
        // a normal float.
        if x.is_nan() {
            x
        } else if x > 88.722_83 {
            f32::INFINITY
        } else if x < -87.336_54 {
            0.0
        } else {
            micromath::F32Ext::exp(x)
        }
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::expf(x)
    }
}

/// √x, within [`SQRT_REL_ERROR`] (relative).
#[inline]
pub fn sqrt(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        // The bit trick maps 0 to 2⁻⁶³ and +∞ to a finite value.
        if x == 0.0 || x == f32::INFINITY {
            x
        } else {
            // One Newton step on micromath's estimate: a relative error e becomes about e²/2
            // (6 % → 0.2 %) for one division, one addition and one multiplication.
            let y = micromath::F32Ext::sqrt(x);
            0.5 * (y + x / y)
        }
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::sqrtf(x)
    }
}

/// tanh x, within [`TANH_ABS_ERROR`] (absolute).
#[inline]
pub fn tanh(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        let a = x.abs();
        if a < 0.5 {
            // x − x³/3 + 2x⁵/15 − 17x⁷/315, truncation error below 62·a⁹/2835 ≤ 4.3e-5.
            let x2 = x * x;
            x * (1.0 + x2 * (-1.0 / 3.0 + x2 * (2.0 / 15.0 + x2 * (-17.0 / 315.0))))
        } else {
            // t ≤ e⁻¹, so no overflow; a relative error ε in t moves the result by at most ε/2.
            let t = exp(-2.0 * a);
            ((1.0 - t) / (1.0 + t)).copysign(x)
        }
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::tanhf(x)
    }
}

/// The logistic sigmoid `1 / (1 + e⁻ˣ)`, within [`SIGMOID_ABS_ERROR`] (absolute; a relative
/// error ε of the exponential moves the result by at most ε/4).
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}
