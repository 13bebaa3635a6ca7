//! A pre-LayerNorm multi-head self-attention encoder layer (paper, appendix "Self-attention
//! Layer"; the standard transformer encoder block).
//!
//! # Math
//! For the `n` tokens `x_j` of width `d`, `heads` heads of width `dh = d / heads`:
//!
//! ```text
//! l_j   = LN1(x_j)
//! Q_j   = W_Q l_j + b_Q,   K_j = W_K l_j + b_K,   V_j = W_V l_j + b_V
//! β_ihj = softmax_j(Q_ih · K_jh / √dh)          (head h: the slice [h·dh, (h+1)·dh))
//! z_ih  = Σ_j β_ihj V_jh
//! x_i  ← x_i + W_O z_i + b_O
//! x_i  ← x_i + W_2 ReLU(W_1 LN2(x_i) + b_1) + b_2
//! ```
//!
//! The scale is `1/√dh`, the standard multi-head form; the paper writes `√d`, its single-head
//! notation. Only the `n` real tokens take part: there is no padding mask beyond that.
//!
//! # Two forms
//! - [`encoder_layer`] updates every token in place: LN1 of all tokens into the scratch, then per
//!   head the keys and values of all tokens into the per-head buffers, then per token its query,
//!   scores and `z_h`, and `W_O`'s columns of head `h` times `z_h` added into `x_i` (the keys,
//!   values and LN1 outputs come from the pre-update tokens, so the update can be in place),
//!   then the feed-forward block per token. `x_i` takes the heads' terms in head order, then
//!   `b_O`, then the feed-forward output. `4n·d² + 2n²·d + 2n·d·ffn` MACs.
//! - [`encoder_layer_ego`], the last layer of a graph, computes only the ego token's output and
//!   never materializes a key or a value: per head `r_h = W_K,hᵀ q_h`, `s_hj = r_h · l_j / √dh`
//!   (the term `q_h · b_K,h` is the same for every `j` and cancels in the softmax),
//!   `m_h = Σ_j β_hj l_j` and `z_h = W_V,h m_h + b_V,h` (exact because `Σ_j β_hj = 1`), then
//!   `x = x_ego + (W_O z + b_O)` and `out = x + FFN(x)`. `4d² + 2·heads·n·d + 2d·ffn` MACs.
//!
//! Both counts are those of [`NetConfig::macs`](crate::network::config::NetConfig::macs).
//!
//! # Precision
//! [`Precision::Int8`]: every weight product is int8 × int8 with i32 accumulation:
//! [`linear_rows`]/[`linear`] for `W_Q`, `W_K`, `W_V`, the feed-forward block and (ego form) `W_O`,
//! [`linear_transposed_rows`] for `W_K,hᵀ q_h`. In the full form `W_O` is applied head by head
//! (the scratch holds one head's `z_h` at a time): each `z_ih` is quantized on its own (its own
//! scale, as [`quantize`] documents) and multiplied by the int8 columns `[h·dh, (h+1)·dh)` of
//! `W_O`, the result scaled by `s_row · s_z` like [`linear_rows`]. Scores, attention-weighted
//! sums, softmax and LayerNorm stay f32.

use core::ops::Range;

use super::Precision;
use super::focus::{check_ego, check_matrix, check_quant_buffer, check_tokens, dot, prefix_mut, row};
use super::linear::{linear, linear_rows, linear_transposed_rows};
use super::math;
use super::norm::{layer_norm, layer_norm_in_place, relu, softmax};
use super::quant::{dequantize, quantize};
use super::tensor::{Matrix, Storage, TensorSource, Vector, check_len};
use crate::capacity::{MAX_EMBED, MAX_FFN, MAX_HEAD_DIM, MAX_TOKENS};
use crate::error::Error;

/// The weights of one encoder layer, in blob order (the order of [`read`](Self::read)); `d` is
/// the embedding width, `ffn` the feed-forward width. Matrices are `[out, in]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EncoderWeights<'a> {
    /// `ln1.gain`: LN1's gain, `d`.
    pub ln1_gain: Vector<'a>,
    /// `ln1.bias`: LN1's shift, `d`.
    pub ln1_bias: Vector<'a>,
    /// `wq`: queries, `[d, d]`.
    pub wq: Matrix<'a>,
    /// `bq`: query bias, `d`.
    pub bq: Vector<'a>,
    /// `wk`: keys, `[d, d]`.
    pub wk: Matrix<'a>,
    /// `bk`: key bias, `d` (cancels in the ego form's softmax, still checked).
    pub bk: Vector<'a>,
    /// `wv`: values, `[d, d]`.
    pub wv: Matrix<'a>,
    /// `bv`: value bias, `d`.
    pub bv: Vector<'a>,
    /// `wo`: output projection of the concatenated heads, `[d, d]`.
    pub wo: Matrix<'a>,
    /// `bo`: output projection bias, `d`.
    pub bo: Vector<'a>,
    /// `ln2.gain`: LN2's gain, `d`.
    pub ln2_gain: Vector<'a>,
    /// `ln2.bias`: LN2's shift, `d`.
    pub ln2_bias: Vector<'a>,
    /// `ffn1.weight`: first feed-forward layer, `[ffn, d]`.
    pub ffn1: Matrix<'a>,
    /// `ffn1.bias`: its bias, `ffn`.
    pub ffn1_bias: Vector<'a>,
    /// `ffn2.weight`: second feed-forward layer, `[d, ffn]` (`ffn` is taken from `ffn1`'s rows).
    pub ffn2: Matrix<'a>,
    /// `ffn2.bias`: its bias, `d`.
    pub ffn2_bias: Vector<'a>,
}

impl<'a> EncoderWeights<'a> {
    /// Reads the layer whose tensors are named `{prefix}.{part}` (the parts as the fields' docs
    /// name them) from `source`.
    pub fn read<S: TensorSource<'a>>(
        source: &mut S,
        prefix: core::fmt::Arguments<'_>,
        d: usize,
        ffn: usize,
    ) -> Result<Self, S::Error> {
        Ok(EncoderWeights {
            ln1_gain: source.read_vector(format_args!("{prefix}.ln1.gain"), d)?,
            ln1_bias: source.read_vector(format_args!("{prefix}.ln1.bias"), d)?,
            wq: source.read_matrix(format_args!("{prefix}.wq"), d, d)?,
            bq: source.read_vector(format_args!("{prefix}.bq"), d)?,
            wk: source.read_matrix(format_args!("{prefix}.wk"), d, d)?,
            bk: source.read_vector(format_args!("{prefix}.bk"), d)?,
            wv: source.read_matrix(format_args!("{prefix}.wv"), d, d)?,
            bv: source.read_vector(format_args!("{prefix}.bv"), d)?,
            wo: source.read_matrix(format_args!("{prefix}.wo"), d, d)?,
            bo: source.read_vector(format_args!("{prefix}.bo"), d)?,
            ln2_gain: source.read_vector(format_args!("{prefix}.ln2.gain"), d)?,
            ln2_bias: source.read_vector(format_args!("{prefix}.ln2.bias"), d)?,
            ffn1: source.read_matrix(format_args!("{prefix}.ffn1.weight"), ffn, d)?,
            ffn1_bias: source.read_vector(format_args!("{prefix}.ffn1.bias"), ffn)?,
            ffn2: source.read_matrix(format_args!("{prefix}.ffn2.weight"), d, ffn)?,
            ffn2_bias: source.read_vector(format_args!("{prefix}.ffn2.bias"), d)?,
        })
    }
}

/// Working memory of [`encoder_layer_ego`], and the small part of [`FullLayerScratch`]:
/// 3 328 bytes.
///
/// - the scores, `MAX_TOKENS` f32: 512 bytes;
/// - the feed-forward hidden layer, `MAX_FFN` f32: 1 024 bytes;
/// - seven vectors of `MAX_EMBED` f32 (query, `W_Kᵀ q_h`, `m_h` or `z_h`, the concatenated
///   heads, the residual, the LN2 output, a projection output): 1 792 bytes.
#[derive(Debug, Clone)]
pub struct EncoderScratch {
    scores: [f32; MAX_TOKENS],
    hidden: [f32; MAX_FFN],
    query: [f32; MAX_EMBED],
    proj: [f32; MAX_EMBED],
    mix: [f32; MAX_EMBED],
    concat: [f32; MAX_EMBED],
    resid: [f32; MAX_EMBED],
    norm: [f32; MAX_EMBED],
    tmp: [f32; MAX_EMBED],
}

impl EncoderScratch {
    /// A zeroed scratch (`const`, so it can live in a `static`).
    pub const fn new() -> Self {
        EncoderScratch {
            scores: [0.0; MAX_TOKENS],
            hidden: [0.0; MAX_FFN],
            query: [0.0; MAX_EMBED],
            proj: [0.0; MAX_EMBED],
            mix: [0.0; MAX_EMBED],
            concat: [0.0; MAX_EMBED],
            resid: [0.0; MAX_EMBED],
            norm: [0.0; MAX_EMBED],
            tmp: [0.0; MAX_EMBED],
        }
    }
}

impl Default for EncoderScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// Working memory of [`encoder_layer`], the full layer that every encoder layer but a graph's
/// last one is: 52 480 bytes. Only a network with more than one encoder layer needs it, so it
/// is not part of [`Workspace`](crate::network::Workspace).
///
/// - the LN1 outputs of all tokens, `MAX_TOKENS × MAX_EMBED` f32: 32 768 bytes;
/// - one head's keys and values, `MAX_TOKENS × MAX_HEAD_DIM` f32 each: 2 × 8 192 bytes;
/// - an [`EncoderScratch`]: 3 328 bytes.
#[derive(Debug, Clone)]
pub struct FullLayerScratch {
    ln: [f32; MAX_TOKENS * MAX_EMBED],
    keys: [f32; MAX_TOKENS * MAX_HEAD_DIM],
    values: [f32; MAX_TOKENS * MAX_HEAD_DIM],
    small: EncoderScratch,
}

impl FullLayerScratch {
    /// A zeroed scratch (`const`, so it can live in a `static`).
    pub const fn new() -> Self {
        FullLayerScratch {
            ln: [0.0; MAX_TOKENS * MAX_EMBED],
            keys: [0.0; MAX_TOKENS * MAX_HEAD_DIM],
            values: [0.0; MAX_TOKENS * MAX_HEAD_DIM],
            small: EncoderScratch::new(),
        }
    }
}

impl Default for FullLayerScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// One full encoder layer over the `n` tokens `tokens[..n·d]` (row-major `[n, d]`; the slice may
/// be longer, the rest is left alone), every token updated in place; see the
/// [module docs](self). `q` is the int8 buffer of the products (at least `max(d, ffn)` long for
/// [`Precision::Int8`], unused for f32).
///
/// # Rounding and error
/// f32, every sum left to right with one rounding per operation (`u = 2⁻²⁴`,
/// `γ_k = k·u / (1 − k·u)`): each projection, score and attention-weighted sum has a forward
/// error of at most `γ_k` times the sum of its terms' magnitudes (`k` = `d`, `dh`, `n` or `ffn`,
/// the length of the sum); a LayerNorm amplifies the relative error of its input by its
/// conditioning `κ = ‖x‖∞ / σ` and adds a few `d·u`; the softmax turns an absolute score error
/// `δ` into relative weight errors of at most `2δ`, plus about `(n + 4)·u`. Int8: each weight
/// product carries the quantization error of its input (each value within half a step,
/// `amax / 254`) and of its weights (within half their row's step).
///
/// With `S` the score scale (`max |Q_ih| |K_jh| / √dh`), `κ` the largest LayerNorm conditioning
/// and `M = |x| + |W_O z + b_O| + |FFN|` per value (the size of the output's terms), the tests
/// (`tests/nn_attention.rs`, random layers up to 128 × 64, ffn 256) hold f32 within
/// `5e-6 · (1 + S) · κ · max M` of exact arithmetic (observed: 5.4e-7) and int8 within
/// `‖Δ‖₂ ≤ 0.02 · (1 + S) · κ · ‖M‖₂` of f32 (observed: 5.2e-3).
///
/// # Errors
/// Checked before anything is written:
/// - [`Error::ShapeMismatch`]: `n = 0`, a matrix or vector not of its shape above (rows, then
///   columns, then lengths);
/// - [`Error::CapacityExceeded`]: `n > MAX_TOKENS`, `d > MAX_EMBED`, `d / heads > MAX_HEAD_DIM`,
///   `ffn > MAX_FFN`;
/// - [`Error::InvalidConfig`]: `d = 0`, `heads = 0` or `d` not a multiple of `heads`;
/// - [`Error::BufferTooSmall`]: `tokens` shorter than `n·d`, or (int8) `q` shorter than
///   `max(d, ffn)`;
/// - [`Error::NotQuantized`]: [`Precision::Int8`] with f32 weights.
#[allow(clippy::too_many_arguments)]
pub fn encoder_layer(
    p: Precision,
    w: &EncoderWeights<'_>,
    heads: usize,
    tokens: &mut [f32],
    n: usize,
    d: usize,
    scratch: &mut FullLayerScratch,
    q: &mut [i8],
) -> Result<(), Error> {
    let Shape { dh, ffn } = validate(p, w, heads, tokens.len(), n, d, q.len())?;
    let FullLayerScratch {
        ln,
        keys,
        values,
        small,
    } = scratch;
    let EncoderScratch {
        scores,
        hidden,
        query,
        mix,
        norm,
        tmp,
        ..
    } = small;
    let tokens = prefix_mut(tokens, n * d)?;
    let ln = prefix_mut(ln, n * d)?;
    let keys = prefix_mut(keys, n * dh)?;
    let values = prefix_mut(values, n * dh)?;
    let scores = prefix_mut(scores, n)?;
    let query = prefix_mut(query, dh)?;
    let z = prefix_mut(mix, dh)?;

    for (l, x) in ln.chunks_exact_mut(d).zip(tokens.chunks_exact(d)) {
        layer_norm(x, &w.ln1_gain, &w.ln1_bias, l)?;
    }

    let scale = 1.0 / math::sqrt(dh as f32);
    for h in 0..heads {
        let rows = h * dh..(h + 1) * dh;
        for ((l, k), v) in ln
            .chunks_exact(d)
            .zip(keys.chunks_exact_mut(dh))
            .zip(values.chunks_exact_mut(dh))
        {
            linear_rows(p, &w.wk, rows.clone(), Some(&w.bk), l, k, q)?;
            linear_rows(p, &w.wv, rows.clone(), Some(&w.bv), l, v, q)?;
        }
        for (l, x) in ln.chunks_exact(d).zip(tokens.chunks_exact_mut(d)) {
            linear_rows(p, &w.wq, rows.clone(), Some(&w.bq), l, query, q)?;
            for (s, k) in scores.iter_mut().zip(keys.chunks_exact(dh)) {
                *s = dot(query, k) * scale;
            }
            softmax(scores);
            weighted_sum(scores, values, z);
            add_column_product(p, &w.wo, rows.clone(), z, x, q)?;
        }
    }

    let norm = prefix_mut(norm, d)?;
    let hidden = prefix_mut(hidden, ffn)?;
    let out = prefix_mut(tmp, d)?;
    for x in tokens.chunks_exact_mut(d) {
        for (xo, b) in x.iter_mut().zip(w.bo.iter()) {
            *xo += b;
        }
        feed_forward(p, w, x, norm, hidden, out, q)?;
        for (xo, f) in x.iter_mut().zip(out.iter()) {
            *xo += f;
        }
    }
    Ok(())
}

/// The last encoder layer of a graph, for the ego token only: `out` (`d` values) is the ego
/// token's output of [`encoder_layer`] (in real arithmetic), computed without keys or values;
/// see the [module docs](self). The tokens are consumed: on success `tokens[..n·d]` holds
/// `LN1(x_j)` of every token (the normalization is done in place, so this form needs only the
/// small [`EncoderScratch`], no token-sized buffer). `q` as for [`encoder_layer`].
///
/// # Rounding and error
/// As [`encoder_layer`], with the same tested bounds (for the ego row); the ego form sums in a
/// different order (`W_V,h m_h` instead of
/// `Σ_j β_hj V_jh`, the key bias dropped), so the two forms agree within those bounds, not bit
/// for bit. In int8 they differ by their quantization too (`m_h`, `W_Kᵀ q_h` and the whole `z`
/// are quantized instead of `l_j` per key and value and `z_h` per head).
///
/// # Errors
/// Those of [`encoder_layer`], checked before anything is written, and
/// [`Error::ShapeMismatch`] for `ego ≥ n` (`expected` n, `got` ego) or `out.len() ≠ d`.
#[allow(clippy::too_many_arguments)]
pub fn encoder_layer_ego(
    p: Precision,
    w: &EncoderWeights<'_>,
    heads: usize,
    tokens: &mut [f32],
    n: usize,
    d: usize,
    ego: usize,
    out: &mut [f32],
    scratch: &mut EncoderScratch,
    q: &mut [i8],
) -> Result<(), Error> {
    let Shape { dh, ffn } = validate(p, w, heads, tokens.len(), n, d, q.len())?;
    check_ego(ego, n)?;
    check_len("encoder ego output", d, out.len())?;
    let EncoderScratch {
        scores,
        hidden,
        query,
        proj,
        mix,
        concat,
        resid,
        norm,
        tmp,
        ..
    } = scratch;
    let tokens = prefix_mut(tokens, n * d)?;
    let scores = prefix_mut(scores, n)?;
    let query = prefix_mut(query, d)?;
    let proj = prefix_mut(proj, d)?;
    let mix = prefix_mut(mix, d)?;
    let z = prefix_mut(concat, d)?;
    let x = prefix_mut(resid, d)?;

    for (xc, t) in x.iter_mut().zip(row(tokens, ego, d)?) {
        *xc = *t;
    }
    for t in tokens.chunks_exact_mut(d) {
        layer_norm_in_place(t, &w.ln1_gain, &w.ln1_bias)?;
    }
    linear(p, &w.wq, Some(&w.bq), row(tokens, ego, d)?, query, q)?;

    let scale = 1.0 / math::sqrt(dh as f32);
    for (h, (qh, zh)) in query.chunks_exact(dh).zip(z.chunks_exact_mut(dh)).enumerate() {
        let rows = h * dh..(h + 1) * dh;
        linear_transposed_rows(p, &w.wk, rows.clone(), qh, proj, q)?;
        for (s, l) in scores.iter_mut().zip(tokens.chunks_exact(d)) {
            *s = dot(proj, l) * scale;
        }
        softmax(scores);
        weighted_sum(scores, tokens, mix);
        linear_rows(p, &w.wv, rows, Some(&w.bv), mix, zh, q)?;
    }

    let o = prefix_mut(tmp, d)?;
    linear(p, &w.wo, Some(&w.bo), z, o, q)?;
    for (xo, v) in x.iter_mut().zip(o.iter()) {
        *xo += v;
    }
    let norm = prefix_mut(norm, d)?;
    let hidden = prefix_mut(hidden, ffn)?;
    feed_forward(p, w, x, norm, hidden, o, q)?;
    for ((y, xo), f) in out.iter_mut().zip(x.iter()).zip(o.iter()) {
        *y = xo + f;
    }
    Ok(())
}

/// The validated sizes of a layer.
struct Shape {
    /// Head width `d / heads`.
    dh: usize,
    /// Feed-forward width.
    ffn: usize,
}

/// Checks the sizes, every weight's shape and (int8) storage, and the int8 buffer.
fn validate(
    p: Precision,
    w: &EncoderWeights<'_>,
    heads: usize,
    tokens_len: usize,
    n: usize,
    d: usize,
    q_len: usize,
) -> Result<Shape, Error> {
    check_tokens(tokens_len, n, d)?;
    if heads == 0 || d % heads != 0 {
        return Err(Error::InvalidConfig(
            "the embedding width must be a positive multiple of the head count",
        ));
    }
    let dh = d / heads;
    if dh > MAX_HEAD_DIM {
        return Err(Error::CapacityExceeded {
            what: "head width",
            capacity: MAX_HEAD_DIM,
        });
    }
    let ffn = w.ffn1.rows();
    if ffn > MAX_FFN {
        return Err(Error::CapacityExceeded {
            what: "feed-forward width",
            capacity: MAX_FFN,
        });
    }
    check_matrix(p, &w.wq, d, d, ["encoder wq rows", "encoder wq columns", "encoder wq"])?;
    check_matrix(p, &w.wk, d, d, ["encoder wk rows", "encoder wk columns", "encoder wk"])?;
    check_matrix(p, &w.wv, d, d, ["encoder wv rows", "encoder wv columns", "encoder wv"])?;
    check_matrix(p, &w.wo, d, d, ["encoder wo rows", "encoder wo columns", "encoder wo"])?;
    check_matrix(
        p,
        &w.ffn1,
        ffn,
        d,
        ["encoder ffn1 rows", "encoder ffn1 columns", "encoder ffn1"],
    )?;
    check_matrix(
        p,
        &w.ffn2,
        d,
        ffn,
        ["encoder ffn2 rows", "encoder ffn2 columns (ffn1 rows)", "encoder ffn2"],
    )?;
    let vectors: [(&'static str, &Vector<'_>, usize); 10] = [
        ("encoder ln1 gain", &w.ln1_gain, d),
        ("encoder ln1 bias", &w.ln1_bias, d),
        ("encoder bq", &w.bq, d),
        ("encoder bk", &w.bk, d),
        ("encoder bv", &w.bv, d),
        ("encoder bo", &w.bo, d),
        ("encoder ln2 gain", &w.ln2_gain, d),
        ("encoder ln2 bias", &w.ln2_bias, d),
        ("encoder ffn1 bias", &w.ffn1_bias, ffn),
        ("encoder ffn2 bias", &w.ffn2_bias, d),
    ];
    for (what, v, len) in vectors {
        check_len(what, len, v.len())?;
    }
    check_quant_buffer(p, q_len, d.max(ffn))?;
    Ok(Shape { dh, ffn })
}

/// `z[c] = Σ_j β_j · v_j[c]` over the rows `v_j` of the row-major `v` (width `z.len()`), summed
/// over `j` in order from 0.
fn weighted_sum(beta: &[f32], v: &[f32], z: &mut [f32]) {
    z.fill(0.0);
    if z.is_empty() {
        return;
    }
    let width = z.len();
    for (b, vj) in beta.iter().zip(v.chunks_exact(width)) {
        for (zc, vc) in z.iter_mut().zip(vj) {
            *zc += b * vc;
        }
    }
}

/// `x[o] += Σ_c W[o][cols.start + c] · z[c]` for every row `o` (`x.len()` rows): the columns
/// `cols` of `W` times `z`.
///
/// f32: the sum over `c` left to right from 0 in f32 (an int8 weight dequantized as
/// [`Matrix::get`] does), then added to `x[o]`. Int8: `z` quantized as [`quantize`] documents
/// (scale `s_z`), `acc = Σ_c q_w[o][cols.start + c] · q_z[c]` exact in i32, and
/// `x[o] += acc · (s_w[o] · s_z)`, the output formula of [`linear_rows`].
fn add_column_product(
    p: Precision,
    w: &Matrix<'_>,
    cols: Range<usize>,
    z: &[f32],
    x: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    check_len("column product input", cols.len(), z.len())?;
    let bad_cols = Error::ShapeMismatch {
        what: "column product columns",
        expected: w.cols(),
        got: cols.end,
    };
    match p {
        Precision::F32 => {
            for (o, xo) in x.iter_mut().enumerate() {
                let acc = match w.storage() {
                    Storage::F32(_) => {
                        let bytes = w
                            .f32_row(o)
                            .and_then(|r| r.get(4 * cols.start..4 * cols.end))
                            .ok_or(bad_cols)?;
                        bytes.chunks_exact(4).zip(z).fold(0.0f32, |acc, (b, zc)| {
                            acc + f32::from_le_bytes([b[0], b[1], b[2], b[3]]) * zc
                        })
                    }
                    Storage::Int8 { .. } => {
                        let (r, s) = w.int8_row(o).ok_or(bad_cols)?;
                        let seg = r.get(cols.clone()).ok_or(bad_cols)?;
                        seg.iter()
                            .zip(z)
                            .fold(0.0f32, |acc, (&v, zc)| acc + f32::from(v as i8) * s * zc)
                    }
                };
                *xo += acc;
            }
        }
        Precision::Int8 => {
            let got = q.len();
            let sz = quantize(z, q)?;
            let qz = q.get(..z.len()).ok_or(Error::BufferTooSmall { needed: z.len(), got })?;
            for (o, xo) in x.iter_mut().enumerate() {
                let (r, sw) = w.int8_row(o).ok_or(Error::NotQuantized("column product weights"))?;
                let seg = r.get(cols.clone()).ok_or(bad_cols)?;
                let acc: i32 = seg
                    .iter()
                    .zip(qz)
                    .map(|(&a, &b)| i32::from(a as i8) * i32::from(b))
                    .sum();
                *xo += dequantize(acc, sw, sz);
            }
        }
    }
    Ok(())
}

/// `out = W_2 ReLU(W_1 LN2(x) + b_1) + b_2` (`norm` and `hidden` are working buffers of `d` and
/// `ffn` values).
fn feed_forward(
    p: Precision,
    w: &EncoderWeights<'_>,
    x: &[f32],
    norm: &mut [f32],
    hidden: &mut [f32],
    out: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    layer_norm(x, &w.ln2_gain, &w.ln2_bias, norm)?;
    linear(p, &w.ffn1, Some(&w.ffn1_bias), norm, hidden, q)?;
    relu(hidden);
    linear(p, &w.ffn2, Some(&w.ffn2_bias), hidden, out, q)
}
