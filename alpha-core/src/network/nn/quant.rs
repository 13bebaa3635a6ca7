//! Symmetric int8 quantization of activations: one scale per vector (per tensor for a
//! convolution input), the same scheme as the per-row weight scales of a blob.
//!
//! # Rounding
//! `amax = max |xᵢ|`, `inv = 127 / amax` and `s = amax / 127` (each one correctly rounded f32
//! division), `tᵢ = xᵢ · inv` (one correctly rounded f32 product), and
//! `qᵢ = clamp(round(tᵢ), −127, 127)` with `round` to the nearest integer, halves away from
//! zero. The clamp only catches a `tᵢ` a few ulps past ±127 when `|xᵢ| = amax`; the element of
//! largest magnitude always gets `|qᵢ| = 127`.
//!
//! # Error bound
//! With `u = 2⁻²⁴` and `γ₃ = 3u / (1 − 3u)`, every element satisfies, `qᵢ · s` taken exactly,
//!
//! `|xᵢ − qᵢ · s| ≤ s/2 + γ₃ · |xᵢ|`
//!
//! (`s/2` from the rounding to an integer, `γ₃|xᵢ|` from the three f32 roundings of `inv`, `tᵢ`
//! and `s`). A caller that forms `qᵢ · s` in f32 adds one more rounding, `u · |qᵢ · s|`.
//!
//! # Special inputs
//! - `amax = 0` (all zeros, or empty): all `qᵢ = 0` and `s = 0`.
//! - `amax` so small that `127 / amax` overflows (`amax < 127 / f32::MAX ≈ 3.7e-37`): treated
//!   as zero (all `qᵢ = 0`, `s = 0`; the error is then `|xᵢ| ≤ amax`).
//! - A NaN or an infinity anywhere: all `qᵢ = 0` and `s = NaN`, so that every product computed
//!   from the quantized vector is NaN, as the f32 path would be (never a silently finite
//!   result).

use crate::error::Error;

/// Bits of `|x|` (the sign cleared). For non-NaN floats their order as integers is the order of
/// the magnitudes, and every NaN lies above the infinity's `0x7f80_0000`.
#[inline]
fn abs_bits(x: f32) -> u32 {
    x.to_bits() & 0x7fff_ffff
}

/// Bits of `+∞`: every magnitude at or above it is an infinity or a NaN.
const INF_BITS: u32 = 0x7f80_0000;

/// Quantizes `x` into `q[..x.len()]`, symmetric per vector, and returns the scale `s` with
/// `x ≈ q · s`. `amax = max |xᵢ|`; `amax = 0` gives all zeros and `s = 0`. Otherwise
/// `qᵢ = clamp(round(xᵢ · (127 / amax)), −127, 127)`, rounding half away from zero, and
/// `s = amax / 127`. See the [module docs](self) for the exact f32 operations, the error bound
/// (`|xᵢ − qᵢ·s| ≤ s/2 + γ₃|xᵢ|`) and non-finite inputs (NaN scale).
///
/// Errors: [`Error::BufferTooSmall`] if `q` is shorter than `x`; `q[x.len()..]` is never
/// touched.
pub fn quantize(x: &[f32], q: &mut [i8]) -> Result<f32, Error> {
    let got = q.len();
    let q = q
        .get_mut(..x.len())
        .ok_or(Error::BufferTooSmall { needed: x.len(), got })?;
    // An integer max over the magnitudes' bits vectorizes, and catches NaN and ±∞ in one pass.
    let amax_bits = x.iter().fold(0u32, |m, &v| m.max(abs_bits(v)));
    if amax_bits >= INF_BITS {
        q.fill(0);
        return Ok(f32::NAN);
    }
    let amax = f32::from_bits(amax_bits);
    let inv = 127.0 / amax;
    if amax == 0.0 || !inv.is_finite() {
        q.fill(0);
        return Ok(0.0);
    }
    for (qi, &xi) in q.iter_mut().zip(x) {
        *qi = round_clamp(xi * inv);
    }
    Ok(amax / 127.0)
}

/// `clamp(round(t), −127, 127)`, halves away from zero, for `|t| < 2²³` (here `|t| ≤ 127` plus a
/// few ulps). `t − trunc(t)` is exact, so the comparison with ±0.5 decides the rounding
/// exactly, without libm's scalar `roundf` (this form vectorizes).
#[inline]
fn round_clamp(t: f32) -> i8 {
    let whole = t as i32; // truncation toward zero
    let frac = t - whole as f32; // exact
    let rounded = whole + i32::from(frac >= 0.5) - i32::from(frac <= -0.5);
    rounded.clamp(-127, 127) as i8
}

/// The real value of an int8 product: the exact integer sum `acc = Σ q_w·q_x` of a row with
/// weight scale `s_w` against an input with scale `s_x`, as `acc · (s_w · s_x)` in f32 (the
/// scales multiplied first, then one product; two roundings). Every int8 layer turns its
/// accumulators into values through this, in this order: the contract the integer references
/// of the tests and the trainer reproduce bit for bit.
#[inline(always)]
pub fn dequantize(acc: i32, s_w: f32, s_x: f32) -> f32 {
    acc as f32 * (s_w * s_x)
}
