//! 2-D convolution (stride 1, zero padding) and 2×2 max-pooling of channel-major feature maps.
//!
//! [`conv2d`] works as an im2col product, one output position at a time: the `in · k · k`
//! input values under the kernel (zeros where the window leaves the map) are gathered into a
//! patch on the stack, column `ic·k·k + kr·k + kc` (the weight matrix's column order), and each
//! output channel is the dot product of its weight row with the patch, as in
//! [`linear`](super::linear):
//! - f32: the 8-lane summation order of [`linear`](super::linear), then `+ b[o]`; error
//!   `≤ γₙ₊₁ (Σ|wᵢ pᵢ| + |b|)` with `n = in·k·k` and `p` the patch (padding contributes exact
//!   zeros).
//! - int8: the whole input tensor `[in, h, w]` is quantized once ([`quantize`], one scale `s_x`
//!   for the tensor), padding contributes `q = 0`, and
//!   `y = (acc as f32) * (s_w[o] * s_x) + b[o]` with `acc = Σ q_w · q_patch` exact in i32. The
//!   error bound is [`linear`](super::linear)'s with `x` the patch:
//!   `(s_w/2)·‖p‖₁ + (s_x/2)·‖w‖₁ + n·s_w·s_x/4` plus rounding.
//!
//! No activation is applied. The patch holds at most [`MAX_CONV_PATCH`] values.

use super::Precision;
use super::linear::{check_int8_len, for_each_dot_f32, for_each_dot_i8, require_int8};
use super::quant::{dequantize, quantize};
use super::tensor::{Matrix, Vector, check_len};
use crate::capacity::MAX_CNN_CHANNELS;
use crate::error::Error;

/// Most values under one kernel window, `in · k · k` (the patch buffer): a 3×3 kernel over
/// [`MAX_CNN_CHANNELS`] channels.
pub const MAX_CONV_PATCH: usize = MAX_CNN_CHANNELS * 3 * 3;

/// The shape of a stride-1, zero-padded, square-kernel convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvShape {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels (rows of the weight matrix).
    pub out_channels: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Side `k` of the square kernel.
    pub kernel: usize,
    /// Zeros added on every side.
    pub padding: usize,
}

impl ConvShape {
    /// Output height, `height + 2·padding − kernel + 1` (0 when the kernel does not fit).
    pub fn out_height(&self) -> usize {
        out_side(self.height, self.padding, self.kernel)
    }

    /// Output width, `width + 2·padding − kernel + 1` (0 when the kernel does not fit).
    pub fn out_width(&self) -> usize {
        out_side(self.width, self.padding, self.kernel)
    }

    /// Columns of the weight matrix, `in_channels · kernel²`.
    pub fn patch_len(&self) -> usize {
        self.in_channels.saturating_mul(self.kernel).saturating_mul(self.kernel)
    }
}

/// `side + 2·padding − kernel + 1`, 0 when negative (saturating: absurd shapes fail the
/// length checks instead of overflowing).
fn out_side(side: usize, padding: usize, kernel: usize) -> usize {
    side.saturating_add(padding.saturating_mul(2))
        .saturating_add(1)
        .saturating_sub(kernel)
}

/// `a · b · c`, saturating.
fn volume(a: usize, b: usize, c: usize) -> usize {
    a.saturating_mul(b).saturating_mul(c)
}

/// Gathers the window of output position `(r, c)` from the channel-major `src` (`[in, h, w]`)
/// into `patch` (`in · k · k`), `zero` where the window leaves the map. Shapes checked by the
/// caller (`h, w, k ≥ 1`). The network's kernel sides (3 and 2) get their own inlined copies,
/// so that the short runs are unrolled moves, not `memcpy` calls.
fn gather<T: Copy>(src: &[T], zero: T, s: &ConvShape, r: usize, c: usize, patch: &mut [T]) {
    match s.kernel {
        3 => gather_k(src, zero, s, 3, r, c, patch),
        2 => gather_k(src, zero, s, 2, r, c, patch),
        k => gather_k(src, zero, s, k, r, c, patch),
    }
}

/// [`gather`] for kernel side `k` (= `s.kernel`).
#[inline(always)]
fn gather_k<T: Copy>(src: &[T], zero: T, s: &ConvShape, k: usize, r: usize, c: usize, patch: &mut [T]) {
    let plane = s.height * s.width;
    let (p, w) = (s.padding, s.width);
    if r >= p && c >= p && r - p + k <= s.height && c - p + k <= w {
        // The window lies inside the map: k runs of k values a channel, no padding.
        let base = (r - p) * w + (c - p);
        for (channel_patch, channel) in patch.chunks_exact_mut(k * k).zip(src.chunks_exact(plane)) {
            for (kr, seg) in channel_patch.chunks_exact_mut(k).enumerate() {
                let start = base + kr * w;
                if let Some(run) = channel.get(start..start + k) {
                    for (v, &x) in seg.iter_mut().zip(run) {
                        *v = x;
                    }
                }
            }
        }
        return;
    }
    let col0 = c.checked_sub(p);
    for (channel_patch, channel) in patch.chunks_exact_mut(k * k).zip(src.chunks_exact(plane)) {
        for (kr, seg) in channel_patch.chunks_exact_mut(k).enumerate() {
            let row = (r + kr)
                .checked_sub(s.padding)
                .filter(|&ir| ir < s.height)
                .and_then(|ir| channel.get(ir * s.width..(ir + 1) * s.width));
            let Some(row) = row else {
                seg.fill(zero);
                continue;
            };
            // A run inside the map is copied; one crossing its left or right edge goes value by value.
            if let Some(run) = col0.and_then(|c0| row.get(c0..c0 + k)) {
                for (v, &x) in seg.iter_mut().zip(run) {
                    *v = x;
                }
            } else {
                for (kc, v) in seg.iter_mut().enumerate() {
                    *v = (c + kc)
                        .checked_sub(s.padding)
                        .and_then(|ic| row.get(ic))
                        .copied()
                        .unwrap_or(zero);
                }
            }
        }
    }
}

/// `y = conv(W, x) + b`: `x` is `[in, h, w]` channel-major, `W` the matrix
/// `[out, in·k·k]` (column `ic·k·k + kr·k + kc`), `y` is `[out, oh, ow]`; stride 1, zero
/// padding, no activation. See the [module docs](self) for the f32 and int8 arithmetic and
/// their error bounds. `q` is the int8 scratch (at least `in·h·w` values; unused in f32).
///
/// Errors: [`Error::InvalidConfig`] for a zero kernel, height or width, or a kernel larger than
/// the padded input; [`Error::ShapeMismatch`] if `W` is not `[out, in·k·k]`, the bias not `out`
/// long, `x` not `in·h·w` or `y` not `out·oh·ow`; [`Error::CapacityExceeded`] if `in·k·k`
/// exceeds [`MAX_CONV_PATCH`]; in int8, [`Error::NotQuantized`] for f32 weights and
/// [`Error::BufferTooSmall`] if `q` is shorter than `x`.
pub fn conv2d(
    p: Precision,
    w: &Matrix<'_>,
    bias: &Vector<'_>,
    shape: &ConvShape,
    x: &[f32],
    y: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    let s = shape;
    if s.kernel == 0 || s.height == 0 || s.width == 0 {
        return Err(Error::InvalidConfig(
            "convolution kernel, height and width must be at least 1",
        ));
    }
    let (oh, ow) = (s.out_height(), s.out_width());
    if oh == 0 || ow == 0 {
        return Err(Error::InvalidConfig("convolution kernel larger than the padded input"));
    }
    let n = s.patch_len();
    check_len("conv weight rows", s.out_channels, w.rows())?;
    check_len("conv weight columns", n, w.cols())?;
    check_len("conv bias", s.out_channels, bias.len())?;
    check_len("conv input", volume(s.in_channels, s.height, s.width), x.len())?;
    let out_plane = oh.saturating_mul(ow);
    check_len("conv output", volume(s.out_channels, oh, ow), y.len())?;
    if n > MAX_CONV_PATCH {
        return Err(Error::CapacityExceeded {
            what: "convolution patch values",
            capacity: MAX_CONV_PATCH,
        });
    }
    if p == Precision::Int8 {
        require_int8(w, "conv weights")?;
        check_int8_len(n)?;
    }
    if s.out_channels == 0 {
        return Ok(());
    }
    match p {
        Precision::F32 => {
            let mut patch = [0.0f32; MAX_CONV_PATCH];
            let patch = patch.get_mut(..n).unwrap_or(&mut []);
            for r in 0..oh {
                for c in 0..ow {
                    gather(x, 0.0, s, r, c, patch);
                    let mut out = y.iter_mut().skip(r * ow + c).step_by(out_plane).zip(bias.iter());
                    for_each_dot_f32(w, 0..s.out_channels, patch, |d| {
                        if let Some((yv, b)) = out.next() {
                            *yv = d + b;
                        }
                    })?;
                }
            }
        }
        Precision::Int8 => {
            let got = q.len();
            let sx = quantize(x, q)?;
            let qx = q.get(..x.len()).ok_or(Error::BufferTooSmall { needed: x.len(), got })?;
            let mut patch = [0i8; MAX_CONV_PATCH];
            let patch = patch.get_mut(..n).unwrap_or(&mut []);
            for r in 0..oh {
                for c in 0..ow {
                    gather(qx, 0, s, r, c, patch);
                    let mut out = y.iter_mut().skip(r * ow + c).step_by(out_plane).zip(bias.iter());
                    for_each_dot_i8(w, "conv weights", 0..s.out_channels, patch, |acc, sw| {
                        if let Some((yv, b)) = out.next() {
                            *yv = dequantize(acc, sw, sx) + b;
                        }
                    })?;
                }
            }
        }
    }
    Ok(())
}

/// The larger of `a` and `b`, NaN if either is NaN (`f32::max` would drop it).
#[inline]
fn max_nan(a: f32, b: f32) -> f32 {
    if a > b || a.is_nan() { a } else { b }
}

/// 2×2 max-pooling, stride 2, flooring (an odd last row or column is dropped: 9 → 4, 4 → 2):
/// `x` is `[channels, height, width]`, `y` is `[channels, height/2, width/2]`. Exact (no
/// rounding); a NaN in a window gives NaN.
///
/// Errors: [`Error::ShapeMismatch`] if `x` or `y` has the wrong length.
pub fn max_pool2(channels: usize, height: usize, width: usize, x: &[f32], y: &mut [f32]) -> Result<(), Error> {
    let (oh, ow) = (height / 2, width / 2);
    check_len("max-pool input", volume(channels, height, width), x.len())?;
    check_len("max-pool output", volume(channels, oh, ow), y.len())?;
    if oh == 0 || ow == 0 {
        return Ok(());
    }
    for (xc, yc) in x.chunks_exact(height * width).zip(y.chunks_exact_mut(oh * ow)) {
        for (pair, yrow) in xc.chunks_exact(2 * width).zip(yc.chunks_exact_mut(ow)) {
            let Some((top, bottom)) = pair.split_at_checked(width) else {
                continue;
            };
            for ((v, t), b) in yrow.iter_mut().zip(top.chunks_exact(2)).zip(bottom.chunks_exact(2)) {
                if let ([t0, t1], [b0, b1]) = (t, b) {
                    *v = max_nan(max_nan(*t0, *t1), max_nan(*b0, *b1));
                }
            }
        }
    }
    Ok(())
}
