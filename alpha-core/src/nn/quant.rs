//! Symmetric int8 quantization of activations (placeholder body; see the layer issue).

use crate::error::Error;

/// Quantizes `x` into `q[..x.len()]`, symmetric per vector, and returns the scale `s` with
/// `x ≈ q · s`. `amax = max |xᵢ|`; `amax = 0` gives all zeros and `s = 0`. Otherwise
/// `qᵢ = clamp(round(xᵢ · (127 / amax)), −127, 127)`, rounding half away from zero, and
/// `s = amax / 127`.
pub fn quantize(x: &[f32], q: &mut [i8]) -> Result<f32, Error> {
    let got = q.len();
    let q = q
        .get_mut(..x.len())
        .ok_or(Error::BufferTooSmall { needed: x.len(), got })?;
    let amax = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    if amax == 0.0 || !amax.is_finite() {
        q.fill(0);
        return Ok(0.0);
    }
    let inv = 127.0 / amax;
    for (qi, xi) in q.iter_mut().zip(x) {
        *qi = libm::roundf(xi * inv).clamp(-127.0, 127.0) as i8;
    }
    Ok(amax / 127.0)
}
