//! LayerNorm, softmax and ReLU, all in f32 in both precisions.
//!
//! Notation: `u = 2⁻²⁴`, `γₖ = k·u / (1 − k·u)`; `ε_sqrt` and `ε_exp` are the relative errors
//! of [`math::sqrt`] and [`math::exp`] ([`math::SQRT_REL_ERROR`], [`math::EXP_REL_ERROR`]).
//! The bounds below are first order (products of two error terms neglected; the tests allow
//! 1 % on top for them).
//!
//! # LayerNorm
//! With `n = x.len()`: `μ = (Σ xᵢ) / n` and `v = (Σ (xᵢ − μ)²) / n` (two passes, population
//! variance; each sum in the 8 lanes and the tree of [`linear`](super::linear)),
//! `inv = 1 / sqrt(v + ε)` with `ε =` [`LAYER_NORM_EPS`], and
//! `yᵢ = ((xᵢ − μ) · inv) · gᵢ + bᵢ` in that order. Against the exact
//! `yᵢ = zᵢ·gᵢ + bᵢ`, `zᵢ = (xᵢ − μ) / σ`, `σ = √(v + ε)`:
//!
//! `|ŷᵢ − yᵢ| ≤ |gᵢ| · (δ_μ / σ + |zᵢ| · (ρ + 2u)) + 2u · (|gᵢ zᵢ| + |bᵢ|)`,
//!
//! where `δ_μ = γₙ · (Σ|xᵢ|) / n` bounds the error of the mean and
//! `ρ = ε_sqrt + 2u + (γₙ₊₄ + δ_μ² / σ²) / 2` the relative error of `inv`. (Inputs with a large
//! mean and a tiny spread lose accuracy through `δ_μ / σ`, as any f32 LayerNorm does.)
//!
//! # Softmax
//! `m = max xᵢ`, `eᵢ = exp(xᵢ − m)`, `S = Σ eᵢ` (in order), `yᵢ = eᵢ / S`. Each output obeys
//!
//! `|ŷᵢ − yᵢ| ≤ yᵢ · (2·ε_exp + (|xᵢ − m| + maxⱼ |xⱼ − m|) · u + n·u) + 2⁻¹²⁶`
//!
//! (one `ε_exp` for `eᵢ`, one for `S`, the rounding of the argument `xᵢ − m` amplified by the
//! exponential, `n − 1` additions and one division; `2⁻¹²⁶` covers exponentials below the
//! normal range, as `S ≥ 1`).
//!
//! # ReLU
//! Exact.

use super::linear::tree_sum;
use super::math;
use super::tensor::{Vector, check_len};
use crate::error::Error;

/// The ε added to the variance of a LayerNorm.
pub const LAYER_NORM_EPS: f32 = 1e-5;

/// Lanes of the LayerNorm sums.
const LANES: usize = 8;

/// `Σ f(xᵢ)` in the lane order of the [module docs](self).
#[inline(always)]
fn lane_sum(x: &[f32], f: impl Fn(f32) -> f32) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let mut chunks = x.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (l, &v) in lanes.iter_mut().zip(chunk) {
            *l += f(v);
        }
    }
    for (l, &v) in lanes.iter_mut().zip(chunks.remainder()) {
        *l += f(v);
    }
    tree_sum(&mut lanes)
}

/// `y = (x − mean) / sqrt(var + ε) · gain + bias`, population variance; see the
/// [module docs](self) for the operation order and the error bound. An empty `x` is a no-op.
///
/// Errors: [`Error::ShapeMismatch`] if `y`, `gain` or `bias` differs in length from `x`.
pub fn layer_norm(x: &[f32], gain: &Vector<'_>, bias: &Vector<'_>, y: &mut [f32]) -> Result<(), Error> {
    check_len("layer norm output", x.len(), y.len())?;
    y.copy_from_slice(x);
    layer_norm_in_place(y, gain, bias)
}

/// [`layer_norm`] in place (bit for bit the same result).
///
/// Errors: [`Error::ShapeMismatch`] if `gain` or `bias` differs in length from `x`.
pub fn layer_norm_in_place(x: &mut [f32], gain: &Vector<'_>, bias: &Vector<'_>) -> Result<(), Error> {
    check_len("layer norm gain", x.len(), gain.len())?;
    check_len("layer norm bias", x.len(), bias.len())?;
    if x.is_empty() {
        return Ok(());
    }
    let n = x.len() as f32;
    let mean = lane_sum(x, |v| v) / n;
    let var = lane_sum(x, |v| (v - mean) * (v - mean)) / n;
    let inv = 1.0 / math::sqrt(var + LAYER_NORM_EPS);
    for ((v, g), b) in x.iter_mut().zip(gain.iter()).zip(bias.iter()) {
        *v = ((*v - mean) * inv) * g + b;
    }
    Ok(())
}

/// Softmax in place, the maximum subtracted first; see the [module docs](self) for the error
/// bound. An empty slice is left as it is. `−∞` entries get 0 (masking works) as long as one
/// entry is finite; all entries `−∞`, any `+∞` or any NaN give NaN everywhere.
pub fn softmax(x: &mut [f32]) {
    let max = x.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
    let mut sum = 0.0f32;
    for v in x.iter_mut() {
        *v = math::exp(*v - max);
        sum += *v;
    }
    for v in x.iter_mut() {
        *v /= sum;
    }
}

/// ReLU in place: negative values become 0; `−0.0` and NaN are kept (a NaN propagates).
pub fn relu(x: &mut [f32]) {
    for v in x.iter_mut() {
        if *v < 0.0 {
            *v = 0.0;
        }
    }
}
