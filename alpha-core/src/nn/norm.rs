//! LayerNorm, softmax and ReLU (placeholder bodies; see the layer issue).

use super::math;
use super::tensor::{Vector, check_len};
use crate::error::Error;

/// The ε added to the variance of a LayerNorm.
pub const LAYER_NORM_EPS: f32 = 1e-5;

/// `y = (x − mean) / sqrt(var + ε) · gain + bias`, population variance.
pub fn layer_norm(x: &[f32], gain: &Vector<'_>, bias: &Vector<'_>, y: &mut [f32]) -> Result<(), Error> {
    check_len("layer norm output", x.len(), y.len())?;
    y.copy_from_slice(x);
    layer_norm_in_place(y, gain, bias)
}

/// [`layer_norm`] in place.
pub fn layer_norm_in_place(x: &mut [f32], gain: &Vector<'_>, bias: &Vector<'_>) -> Result<(), Error> {
    check_len("layer norm gain", x.len(), gain.len())?;
    check_len("layer norm bias", x.len(), bias.len())?;
    let n = x.len() as f32;
    let mean = x.iter().sum::<f32>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
    let inv = 1.0 / math::sqrt(var + LAYER_NORM_EPS);
    for (i, v) in x.iter_mut().enumerate() {
        *v = (*v - mean) * inv * gain.get(i) + bias.get(i);
    }
    Ok(())
}

/// Softmax in place, the maximum subtracted first.
pub fn softmax(x: &mut [f32]) {
    let max = x.iter().fold(f32::NEG_INFINITY, |m, v| m.max(*v));
    let mut sum = 0.0;
    for v in x.iter_mut() {
        *v = math::exp(*v - max);
        sum += *v;
    }
    for v in x.iter_mut() {
        *v /= sum;
    }
}

/// ReLU in place.
pub fn relu(x: &mut [f32]) {
    for v in x.iter_mut() {
        *v = v.max(0.0);
    }
}
