//! Linear layers: `y = W x + b` over all rows or a row range, and the transposed product
//! `y = Wᵀ x` over a row range.
//!
//! # f32 ([`Precision::F32`])
//! Each output is a dot product of one weight row with `x`, accumulated in 8 lanes: lane `j`
//! sums the products `wᵢ·xᵢ` of `i ≡ j (mod 8)` in increasing `i`, starting from 0; the lanes
//! are then added as a balanced tree, `lⱼ += lⱼ₊₄` (`j < 4`), `lⱼ += lⱼ₊₂` (`j < 2`),
//! `l₀ += l₁`, i.e. `((l₀ + l₄) + (l₂ + l₆)) + ((l₁ + l₅) + (l₃ + l₇))`; then the bias:
//! `y = l₀ + b` (no bias: no addition). Every product and every sum is one correctly rounded
//! f32 operation (no fused multiply-add), so the result is the same on every target. An int8
//! matrix is dequantized per element, `wᵢ = qᵢ · s[o]` (one f32 product, exactly [`Matrix::get`]): the f32 path on an
//! int8 matrix gives bit for bit the f32 path on the f32 matrix of the dequantized weights.
//!
//! Error bound, `u = 2⁻²⁴`, `γₖ = k·u / (1 − k·u)`, for the `n` products of one output:
//! `|ŷ − y| ≤ γₙ₊₁ · (Σᵢ |wᵢ xᵢ| + |b|)` (any summation tree of depth ≤ `n` obeys `γₙ`, plus one
//! rounding for the bias). The transposed product sums its `K` terms `W[k][c]·x[k]` in
//! increasing `k`: `γ_K · Σₖ |W[k][c]·x[k]|`.
//!
//! # int8 ([`Precision::Int8`])
//! `x` is quantized per call with [`quantize`] into `(q_x, s_x)`, each output row `o` is the
//! exact integer `acc = Σᵢ q_w[o][i] · q_x[i]` (i32), and
//!
//! `y[o] = (acc as f32) * (s_w[o] * s_x) + b[o]`
//!
//! in exactly that f32 operation order (no bias: the product alone). `acc` is exact as long as
//! `n ≤` [`MAX_INT8_INPUT`] `= 132 104`: the activations lie in ±127 and a blob's weights in
//! −128..=127, so `|acc| ≤ n · 128 · 127 < 2³¹` (with weights limited to ±127 the limit would be
//! `⌊2³¹ / 127²⌋ = 133 144`). Longer inputs are refused.
//!
//! Error against the f32 product with the original weights `w` (the ones quantized per row
//! with scale `s_w`, `|w − q_w·s_w| ≤ s_w/2`), exact arithmetic:
//!
//! `|y₈ − y| ≤ (s_w/2)·‖x‖₁ + (s_x/2)·‖w‖₁ + n·s_w·s_x/4`
//!
//! (from `w·x − (w − e_w)(x − e_x) = w·e_x + e_w·x − e_w·e_x`), plus the f32 rounding: at most
//! `12u · (Σᵢ (|wᵢ| + s_w/2)(|xᵢ| + s_x/2) + |b|)` for the int8 computation (the `γ₃` of
//! [`quantize`] on both operands, four roundings of the output formula), and the f32 form's own
//! `γₙ₊₁ (Σ|wᵢxᵢ| + |b|)` when comparing with it.
//!
//! The transposed int8 product ([`linear_transposed_rows`]) scales before it quantizes:
//! `p_k = s_w[rows.start + k] * x[k]`, `(q_p, s_p) = quantize(p)`,
//! `y[c] = (Σₖ q_w[k][c] · q_p[k]) as f32 * s_p`. Against the same product with the dequantized
//! weights `q_w[k][c]·s_w[k]`: `|y₈[c] − y[c]| ≤ (s_p/2)·Σₖ |q_w[k][c]|` plus the rounding
//! `8u · Σₖ |q_w[k][c]|·(|p_k| + s_p/2)`.
//!
//! # Speed
//! The inner loops run over `chunks_exact` and zipped slices, without per-element bounds checks,
//! so they auto-vectorize (8 f32 lanes; i8 × i8 → i32 sums).

use core::ops::Range;

use super::Precision;
use super::quant::{dequantize, quantize};
use super::tensor::{Matrix, Storage, TensorSource, Vector, check_len};
use crate::capacity::MAX_EMBED;
use crate::error::Error;

/// Longest input of one int8 dot product: `⌊(2³¹ − 1) / (128 · 127)⌋`, so that the i32
/// accumulator cannot overflow; see the [module docs](self).
pub const MAX_INT8_INPUT: usize = 132_104;

/// Lanes of the f32 dot products; see the [module docs](self).
const LANES: usize = 8;

/// The little-endian f32 of a 4-byte chunk (0.0 for any other length, which `chunks_exact(4)`
/// never yields).
#[inline(always)]
fn le_f32(b: &[u8]) -> f32 {
    match *b {
        [b0, b1, b2, b3] => f32::from_le_bytes([b0, b1, b2, b3]),
        _ => 0.0,
    }
}

/// The int8 weight of a 1-byte chunk (0 for any other length, which `chunks_exact(1)` never
/// yields).
#[inline(always)]
fn byte_i8(b: &[u8]) -> i8 {
    match *b {
        [b0] => b0 as i8,
        _ => 0,
    }
}

/// `Σ wᵢ·xᵢ` in the lane order of the [module docs](self), the weights decoded from `B`-byte
/// chunks of `row` by `weight`; stops at the shorter of the two.
#[inline(always)]
fn dot_lanes<const B: usize>(row: &[u8], x: &[f32], weight: impl Fn(&[u8]) -> f32) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let mut row_chunks = row.chunks_exact(B * LANES);
    let mut x_chunks = x.chunks_exact(LANES);
    for (r, xs) in (&mut row_chunks).zip(&mut x_chunks) {
        for ((l, wb), &xv) in lanes.iter_mut().zip(r.chunks_exact(B)).zip(xs) {
            *l += weight(wb) * xv;
        }
    }
    let tail = row_chunks.remainder().chunks_exact(B).zip(x_chunks.remainder());
    for (l, (wb, &xv)) in lanes.iter_mut().zip(tail) {
        *l += weight(wb) * xv;
    }
    tree_sum(&mut lanes)
}

/// `Σ aᵢ·bᵢ` of two f32 slices in the lane order of the [module docs](self); stops at the
/// shorter of the two.
#[inline(always)]
pub(crate) fn dot_f32(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let mut a_chunks = a.chunks_exact(LANES);
    let mut b_chunks = b.chunks_exact(LANES);
    for (xa, xb) in (&mut a_chunks).zip(&mut b_chunks) {
        for ((l, &u), &v) in lanes.iter_mut().zip(xa).zip(xb) {
            *l += u * v;
        }
    }
    for ((l, &u), &v) in lanes.iter_mut().zip(a_chunks.remainder()).zip(b_chunks.remainder()) {
        *l += u * v;
    }
    tree_sum(&mut lanes)
}

/// Sums `v` (a power-of-two length) as a balanced tree, halving it in place:
/// `v[j] += v[j + len/2]` for `j < len/2`, then the same on the first half, down to `v[0]`.
/// Depth `log₂ len`, and it maps onto vector registers.
#[inline(always)]
pub(crate) fn tree_sum(v: &mut [f32]) -> f32 {
    let mut len = v.len();
    while len > 1 {
        len /= 2;
        if let Some((lo, hi)) = v.split_at_mut_checked(len) {
            for (a, &b) in lo.iter_mut().zip(hi.iter()) {
                *a += b;
            }
        }
    }
    v.first().copied().unwrap_or(0.0)
}

/// Calls `f` with `Σᵢ W[o][i] · xᵢ` for each row `o` of `rows` in order, in f32 (an int8 row
/// dequantized per element); see the [module docs](self). `x` must have `w.cols()` values.
/// One storage dispatch for all the rows, so the per-row cost is the dot product alone.
///
/// Errors: [`Error::ShapeMismatch`] if `rows` leaves the matrix.
#[inline(always)]
pub(crate) fn for_each_dot_f32(
    w: &Matrix<'_>,
    rows: Range<usize>,
    x: &[f32],
    mut f: impl FnMut(f32),
) -> Result<(), Error> {
    if rows.is_empty() {
        return Ok(());
    }
    let cols = w.cols();
    check_rows("matrix rows", w, &rows)?;
    let outside = rows_outside("matrix rows", w, &rows);
    if cols == 0 {
        rows.for_each(|_| f(0.0));
        return Ok(());
    }
    match w.storage() {
        Storage::F32(data) => {
            let block = data.get(4 * cols * rows.start..4 * cols * rows.end).ok_or(outside)?;
            for row in block.chunks_exact(4 * cols) {
                f(dot_lanes::<4>(row, x, le_f32));
            }
        }
        Storage::Int8 { data, scales } => {
            let block = data.get(cols * rows.start..cols * rows.end).ok_or(outside)?;
            let scales = scales.get(4 * rows.start..4 * rows.end).ok_or(outside)?;
            for (row, s) in block.chunks_exact(cols).zip(scales.chunks_exact(4)) {
                let s = le_f32(s);
                f(dot_lanes::<1>(row, x, |b| f32::from(byte_i8(b)) * s));
            }
        }
    }
    Ok(())
}

/// Calls `f(acc, s_w)` for each row `o` of `rows` in order: the exact
/// `acc = Σᵢ q_w[o][i] · qx[i]` and the row's scale. `qx` must have `w.cols()` values, at most
/// [`MAX_INT8_INPUT`].
///
/// Errors: [`Error::NotQuantized`] (`what`) for f32 storage; [`Error::ShapeMismatch`] if `rows`
/// leaves the matrix.
#[inline(always)]
pub(crate) fn for_each_dot_i8(
    w: &Matrix<'_>,
    what: &'static str,
    rows: Range<usize>,
    qx: &[i8],
    mut f: impl FnMut(i32, f32),
) -> Result<(), Error> {
    let Storage::Int8 { data, scales } = w.storage() else {
        return Err(Error::NotQuantized(what));
    };
    if rows.is_empty() {
        return Ok(());
    }
    let cols = w.cols();
    check_rows("matrix rows", w, &rows)?;
    let outside = rows_outside("matrix rows", w, &rows);
    let scales = scales.get(4 * rows.start..4 * rows.end).ok_or(outside)?;
    if cols == 0 {
        scales.chunks_exact(4).for_each(|s| f(0, le_f32(s)));
        return Ok(());
    }
    let block = data.get(cols * rows.start..cols * rows.end).ok_or(outside)?;
    for (row, s) in block.chunks_exact(cols).zip(scales.chunks_exact(4)) {
        f(dot_i8(row, qx), le_f32(s));
    }
    Ok(())
}

/// `Σᵢ wᵢ · qᵢ` exactly, int8 weights (as bytes) against quantized activations; stops at the
/// shorter slice. Exact for at most [`MAX_INT8_INPUT`] terms.
#[inline(always)]
pub(crate) fn dot_i8(row: &[u8], q: &[i8]) -> i32 {
    row.iter()
        .zip(q)
        .map(|(&w, &x)| i32::from(w as i8) * i32::from(x))
        .sum()
}

/// `Err(NotQuantized(what))` unless `w` has int8 storage.
pub(crate) fn require_int8(w: &Matrix<'_>, what: &'static str) -> Result<(), Error> {
    match w.storage() {
        Storage::Int8 { .. } => Ok(()),
        Storage::F32(_) => Err(Error::NotQuantized(what)),
    }
}

/// `Err(CapacityExceeded)` when an int8 dot product of `n` terms could overflow its i32.
pub(crate) fn check_int8_len(n: usize) -> Result<(), Error> {
    if n <= MAX_INT8_INPUT {
        Ok(())
    } else {
        Err(Error::CapacityExceeded {
            what: "int8 dot product terms",
            capacity: MAX_INT8_INPUT,
        })
    }
}

/// The error of a row range that leaves the matrix.
fn rows_outside(what: &'static str, w: &Matrix<'_>, rows: &Range<usize>) -> Error {
    Error::ShapeMismatch {
        what,
        expected: w.rows(),
        got: rows.end,
    }
}

/// The one row-range check: `Err(ShapeMismatch)` unless `rows` ends within the matrix.
fn check_rows(what: &'static str, w: &Matrix<'_>, rows: &Range<usize>) -> Result<(), Error> {
    if rows.end <= w.rows() {
        Ok(())
    } else {
        Err(rows_outside(what, w, rows))
    }
}

/// The shape checks of [`linear_rows`]: `inputs` values in, one output a row of `rows`, a bias
/// (when given) of one value a row of `W`.
fn check_linear(
    w: &Matrix<'_>,
    rows: &Range<usize>,
    bias: Option<&Vector<'_>>,
    inputs: usize,
    outputs: usize,
) -> Result<(), Error> {
    check_len("linear input", w.cols(), inputs)?;
    check_len("linear output", rows.len(), outputs)?;
    check_rows("linear rows", w, rows)?;
    match bias {
        Some(b) => check_len("linear bias", w.rows(), b.len()),
        None => Ok(()),
    }
}

/// `y[k] = Σ_c W[rows.start + k][c] · x[c] + b[rows.start + k]` for each row of `rows`; see the
/// [module docs](self) for the f32 summation order, the int8 formula and their error bounds.
/// `bias`, when given, has one value per row of `W` (all of them, not only `rows`). `q` is the
/// int8 scratch (at least `x.len()` values; unused in f32).
///
/// Errors: [`Error::ShapeMismatch`] if `x.len() ≠ W.cols()`, `y.len() ≠ rows.len()`,
/// `rows.end > W.rows()` or the bias length differs from `W.rows()`; in int8,
/// [`Error::NotQuantized`] for f32 weights, [`Error::BufferTooSmall`] if `q` is shorter than `x`
/// and [`Error::CapacityExceeded`] beyond [`MAX_INT8_INPUT`] inputs.
pub fn linear_rows(
    p: Precision,
    w: &Matrix<'_>,
    rows: Range<usize>,
    bias: Option<&Vector<'_>>,
    x: &[f32],
    y: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    check_linear(w, &rows, bias, x.len(), y.len())?;
    match p {
        Precision::F32 => match bias {
            Some(b) => {
                let mut out = y.iter_mut().zip(b.iter().skip(rows.start));
                for_each_dot_f32(w, rows, x, |d| {
                    if let Some((yk, b)) = out.next() {
                        *yk = d + b;
                    }
                })
            }
            None => {
                let mut out = y.iter_mut();
                for_each_dot_f32(w, rows, x, |d| {
                    if let Some(yk) = out.next() {
                        *yk = d;
                    }
                })
            }
        },
        Precision::Int8 => {
            require_int8(w, "linear weights")?;
            check_int8_len(x.len())?;
            let got = q.len();
            let sx = quantize(x, q)?;
            let qx = q.get(..x.len()).ok_or(Error::BufferTooSmall { needed: x.len(), got })?;
            int8_rows(w, rows, bias, qx, sx, y)
        }
    }
}

/// The int8 form of [`linear_rows`] on an input already quantized (`x ≈ qx · sx`, e.g. by
/// [`quantize`]), so that several matrices applied to the same input quantize it once:
/// `y[k] = (Σ_c q_w[o][c]·qx[c]) as f32 * (s_w[o] * sx) + b[o]`, `o = rows.start + k`.
///
/// Errors: as [`linear_rows`] in int8 (`qx` in place of `x`).
pub fn linear_rows_quantized(
    w: &Matrix<'_>,
    rows: Range<usize>,
    bias: Option<&Vector<'_>>,
    qx: &[i8],
    sx: f32,
    y: &mut [f32],
) -> Result<(), Error> {
    check_linear(w, &rows, bias, qx.len(), y.len())?;
    require_int8(w, "linear weights")?;
    check_int8_len(qx.len())?;
    int8_rows(w, rows, bias, qx, sx, y)
}

/// The int8 output formula over `rows` (shapes already checked).
fn int8_rows(
    w: &Matrix<'_>,
    rows: Range<usize>,
    bias: Option<&Vector<'_>>,
    qx: &[i8],
    sx: f32,
    y: &mut [f32],
) -> Result<(), Error> {
    match bias {
        Some(b) => {
            let mut out = y.iter_mut().zip(b.iter().skip(rows.start));
            for_each_dot_i8(w, "linear weights", rows, qx, |acc, sw| {
                if let Some((yk, b)) = out.next() {
                    *yk = dequantize(acc, sw, sx) + b;
                }
            })
        }
        None => {
            let mut out = y.iter_mut();
            for_each_dot_i8(w, "linear weights", rows, qx, |acc, sw| {
                if let Some(yk) = out.next() {
                    *yk = dequantize(acc, sw, sx);
                }
            })
        }
    }
}

/// `y = W x + b` over all rows: [`linear_rows`] with `rows = 0..W.rows()`.
///
/// Errors: as [`linear_rows`].
pub fn linear(
    p: Precision,
    w: &Matrix<'_>,
    bias: Option<&Vector<'_>>,
    x: &[f32],
    y: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    linear_rows(p, w, 0..w.rows(), bias, x, y, q)
}

/// `y[c] = Σ_k W[rows.start + k][c] · x[k]`: the transposed product over a row range, no bias.
/// f32: the terms summed in increasing `k`; int8: the scaled-then-quantized form of the
/// [module docs](self) (both with their error bounds there). Sized for attention:
/// `rows.len() ≤` [`MAX_EMBED`] and `W.cols() ≤` [`MAX_EMBED`] in int8 (no limit in f32). `q`
/// is the int8 scratch (at least `x.len()` values; unused in f32).
///
/// Errors: [`Error::ShapeMismatch`] if `x.len() ≠ rows.len()`, `y.len() ≠ W.cols()` or
/// `rows.end > W.rows()`; in int8, [`Error::NotQuantized`] for f32 weights,
/// [`Error::CapacityExceeded`] beyond [`MAX_EMBED`] rows or columns and
/// [`Error::BufferTooSmall`] if `q` is shorter than `x`.
pub fn linear_transposed_rows(
    p: Precision,
    w: &Matrix<'_>,
    rows: Range<usize>,
    x: &[f32],
    y: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    check_len("transposed input", rows.len(), x.len())?;
    check_len("transposed output", w.cols(), y.len())?;
    check_rows("transposed rows", w, &rows)?;
    let outside = rows_outside("transposed rows", w, &rows);
    match p {
        Precision::F32 => {
            y.fill(0.0);
            for (o, &xk) in rows.zip(x) {
                match w.storage() {
                    Storage::F32(_) => {
                        let row = w.f32_row(o).ok_or(outside)?;
                        for (yc, b) in y.iter_mut().zip(row.chunks_exact(4)) {
                            *yc += le_f32(b) * xk;
                        }
                    }
                    Storage::Int8 { .. } => {
                        let (row, s) = w.int8_row(o).ok_or(outside)?;
                        for (yc, &b) in y.iter_mut().zip(row) {
                            *yc += (f32::from(b as i8) * s) * xk;
                        }
                    }
                }
            }
            Ok(())
        }
        Precision::Int8 => {
            require_int8(w, "transposed weights")?;
            let capacity = |what| Error::CapacityExceeded {
                what,
                capacity: MAX_EMBED,
            };
            let mut scaled = [0.0f32; MAX_EMBED];
            let scaled = scaled.get_mut(..x.len()).ok_or(capacity("transposed product rows"))?;
            let mut acc = [0i32; MAX_EMBED];
            let acc = acc.get_mut(..w.cols()).ok_or(capacity("transposed product columns"))?;
            for ((pk, &xk), o) in scaled.iter_mut().zip(x).zip(rows.clone()) {
                let (_, sw) = w.int8_row(o).ok_or(Error::NotQuantized("transposed weights"))?;
                *pk = sw * xk;
            }
            let sp = quantize(scaled, q)?;
            for (o, &qk) in rows.zip(q.iter()) {
                let (row, _) = w.int8_row(o).ok_or(Error::NotQuantized("transposed weights"))?;
                let qk = i32::from(qk);
                for (a, &b) in acc.iter_mut().zip(row) {
                    *a += i32::from(b as i8) * qk;
                }
            }
            for (yc, &a) in y.iter_mut().zip(acc.iter()) {
                *yc = a as f32 * sp;
            }
            Ok(())
        }
    }
}

/// A weight matrix `{name}.weight` and its bias `{name}.bias`: a fully connected layer, or a
/// convolution's kernels as the matrix `[out, in · kh · kw]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Linear<'a> {
    /// `[outputs, inputs]`; a graph embedding's is stored transposed, `[inputs, outputs]`.
    pub weight: Matrix<'a>,
    /// One value per output.
    pub bias: Vector<'a>,
}

impl<'a> Linear<'a> {
    /// Reads the layer `name` with `outputs × inputs` weights from `source`.
    pub fn read<S: TensorSource<'a>>(
        source: &mut S,
        name: core::fmt::Arguments<'_>,
        outputs: usize,
        inputs: usize,
    ) -> Result<Self, S::Error> {
        Ok(Linear {
            weight: source.read_matrix(format_args!("{name}.weight"), outputs, inputs)?,
            bias: source.read_vector(format_args!("{name}.bias"), outputs)?,
        })
    }

    /// `y = W x + b`: [`linear`].
    ///
    /// Errors: as [`linear`].
    pub fn forward(&self, p: Precision, x: &[f32], y: &mut [f32], q: &mut [i8]) -> Result<(), Error> {
        linear(p, &self.weight, Some(&self.bias), x, y, q)
    }
}
