//! The attention-focusing layer (paper §V, "Attention-focusing Layer"): the ego token attends to
//! every token of its graph, and every token is scaled by the attention it receives.
//!
//! # Math
//! With the tokens `u_j` (`j < n`, each of width `d`) and the ego token `u_ego`:
//!
//! ```text
//! q = W_Q u_ego,   k_j = W_K u_j,   s_j = q · k_j / √d,   α = softmax(s),   u_j ← α_j u_j
//! ```
//!
//! `W_Q` and `W_K` are `d × d` without bias, as in the paper. The scores are computed as
//! `r = W_Kᵀ q` (one transposed product) and `s_j = r · u_j / √d`: the same value in real
//! arithmetic (`q · (W_K u_j) = (W_Kᵀ q) · u_j`), but `d² + n·d` multiply-accumulates instead of
//! `n·d²` for the keys. With the scaling, one layer costs `2d² + 2n·d` MACs, the count of
//! [`NetConfig::macs`](crate::network::config::NetConfig::macs).
//!
//! # Precision
//! [`Precision::F32`]: everything in f32. [`Precision::Int8`]: `q` and `r` are int8 × int8
//! products with i32 accumulation ([`linear`] and [`linear_transposed_rows`], see
//! [`quant`](super::quant)); the scores `r · u_j`, the softmax and the scaling (products of two
//! activations) stay f32.

use super::Precision;
use super::linear::{linear, linear_transposed_rows};
use super::math;
use super::norm::softmax;
use super::tensor::{Matrix, Storage, TensorSource};
use crate::capacity::{MAX_EMBED, MAX_TOKENS};
use crate::error::Error;

/// The weights of one attention-focusing layer, both `[d, d]`, no bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FocusWeights<'a> {
    /// `W_Q`: the ego token to the query `q`.
    pub wq: Matrix<'a>,
    /// `W_K`: a token to its key `k_j`.
    pub wk: Matrix<'a>,
}

impl<'a> FocusWeights<'a> {
    /// Reads the layer whose tensors are `{prefix}.wq` and `{prefix}.wk`, both `[d, d]`.
    pub fn read<S: TensorSource<'a>>(
        source: &mut S,
        prefix: core::fmt::Arguments<'_>,
        d: usize,
    ) -> Result<Self, S::Error> {
        Ok(FocusWeights {
            wq: source.read_matrix(format_args!("{prefix}.wq"), d, d)?,
            wk: source.read_matrix(format_args!("{prefix}.wk"), d, d)?,
        })
    }
}

/// Working memory of [`focus`]: the query, `W_Kᵀ q` and the scores, 1 024 bytes
/// (`(2 · MAX_EMBED + MAX_TOKENS) · 4`).
#[derive(Debug, Clone)]
pub struct FocusScratch {
    query: [f32; MAX_EMBED],
    proj: [f32; MAX_EMBED],
    scores: [f32; MAX_TOKENS],
}

impl FocusScratch {
    /// A zeroed scratch (`const`, so it can live in a `static`).
    pub const fn new() -> Self {
        FocusScratch {
            query: [0.0; MAX_EMBED],
            proj: [0.0; MAX_EMBED],
            scores: [0.0; MAX_TOKENS],
        }
    }
}

impl Default for FocusScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// One attention-focusing layer over the `n` tokens `tokens[..n·d]` (row-major `[n, d]`; the
/// slice may be longer, the rest is left alone), in place: `u_j ← α_j u_j`; see the
/// [module docs](self). `q` is the int8 buffer of the products (at least `d` long for
/// [`Precision::Int8`], unused for f32).
///
/// # Rounding and error
/// f32: `q` and `r` are sums of `d` products and each score a further sum of `d` products, each
/// rounded to nearest in order, so `|ŝ_j − s_j| ≤ γ_{2d} · (|W_K|ᵀ|W_Q||u_ego|) · |u_j| / √d`
/// with `γ_k = k·u / (1 − k·u)`, `u = 2⁻²⁴` (plus the rounding of `1/√d`); the softmax turns the
/// score errors `δ` into relative weight errors of at most `2·max δ`, plus about `(n + 4)·u`,
/// and the scaling adds one rounding. Int8: `q` and `r` carry the quantization error of
/// [`linear`] and [`linear_transposed_rows`] (each input within half a step, `amax / 254`, each
/// weight within half its row's step).
///
/// With `S = max_j |q| |k_j| / √d` the score scale, the tests (`tests/nn_attention.rs`, random
/// layers up to 128 × 64) hold f32 within `5e-6 · (1 + S) · max |y|` of exact arithmetic
/// (observed: 5.4e-7) and int8 within `‖Δ‖₂ ≤ 0.02 · (1 + S) · ‖y‖₂` of f32 (observed: 4e-3).
///
/// # Errors
/// Checked before anything is written:
/// - [`Error::ShapeMismatch`]: `n = 0` (`expected` 1, `got` 0), `ego ≥ n` (`expected` n, `got`
///   ego), `W_Q` or `W_K` not `d × d` (rows, then columns);
/// - [`Error::CapacityExceeded`]: `n > MAX_TOKENS` or `d > MAX_EMBED`;
/// - [`Error::InvalidConfig`]: `d = 0`;
/// - [`Error::BufferTooSmall`]: `tokens` shorter than `n·d`, or (int8) `q` shorter than `d`;
/// - [`Error::NotQuantized`]: [`Precision::Int8`] with f32 weights.
#[allow(clippy::too_many_arguments)]
pub fn focus(
    p: Precision,
    w: &FocusWeights<'_>,
    tokens: &mut [f32],
    n: usize,
    d: usize,
    ego: usize,
    scratch: &mut FocusScratch,
    q: &mut [i8],
) -> Result<(), Error> {
    check_tokens(tokens.len(), n, d)?;
    check_ego(ego, n)?;
    check_matrix(p, &w.wq, d, d, ["focus wq rows", "focus wq columns", "focus wq"])?;
    check_matrix(p, &w.wk, d, d, ["focus wk rows", "focus wk columns", "focus wk"])?;
    check_quant_buffer(p, q.len(), d)?;

    let tokens = prefix_mut(tokens, n * d)?;
    let query = prefix_mut(&mut scratch.query, d)?;
    let proj = prefix_mut(&mut scratch.proj, d)?;
    let scores = prefix_mut(&mut scratch.scores, n)?;

    let u_ego = row(tokens, ego, d)?;
    linear(p, &w.wq, None, u_ego, query, q)?;
    linear_transposed_rows(p, &w.wk, 0..d, query, proj, q)?;

    let scale = 1.0 / math::sqrt(d as f32);
    for (s, u) in scores.iter_mut().zip(tokens.chunks_exact(d)) {
        *s = dot(proj, u) * scale;
    }
    softmax(scores);
    for (a, u) in scores.iter().zip(tokens.chunks_exact_mut(d)) {
        for v in u {
            *v *= a;
        }
    }
    Ok(())
}

/// `Σ a_c b_c` in f32, in the 8-lane order of [`linear`](super::linear) (lane `j` sums the
/// terms `c ≡ j mod 8`, then a balanced tree): the order the int8 tests mirror. The lanes
/// vectorize; a left-to-right sum is one long dependency chain.
pub(super) fn dot(a: &[f32], b: &[f32]) -> f32 {
    super::linear::dot_f32(a, b)
}

/// The first `len` values of `buf`, or `BufferTooSmall`.
pub(super) fn prefix_mut<T>(buf: &mut [T], len: usize) -> Result<&mut [T], Error> {
    let got = buf.len();
    buf.get_mut(..len).ok_or(Error::BufferTooSmall { needed: len, got })
}

/// Row `i` of the row-major `[_, d]` matrix `m`.
pub(super) fn row(m: &[f32], i: usize, d: usize) -> Result<&[f32], Error> {
    m.get(i * d..(i + 1) * d).ok_or(Error::BufferTooSmall {
        needed: (i + 1) * d,
        got: m.len(),
    })
}

/// Checks the token count `n`, the width `d` and the length of the token buffer.
pub(super) fn check_tokens(len: usize, n: usize, d: usize) -> Result<(), Error> {
    if n == 0 {
        return Err(Error::ShapeMismatch {
            what: "token count (at least 1)",
            expected: 1,
            got: 0,
        });
    }
    if n > MAX_TOKENS {
        return Err(Error::CapacityExceeded {
            what: "tokens",
            capacity: MAX_TOKENS,
        });
    }
    if d == 0 {
        return Err(Error::InvalidConfig("embedding width d must be at least 1"));
    }
    if d > MAX_EMBED {
        return Err(Error::CapacityExceeded {
            what: "embedding width",
            capacity: MAX_EMBED,
        });
    }
    if len < n * d {
        return Err(Error::BufferTooSmall {
            needed: n * d,
            got: len,
        });
    }
    Ok(())
}

/// `Err(ShapeMismatch)` unless `ego < n`.
pub(super) fn check_ego(ego: usize, n: usize) -> Result<(), Error> {
    if ego < n {
        Ok(())
    } else {
        Err(Error::ShapeMismatch {
            what: "ego token index (must be below the token count)",
            expected: n,
            got: ego,
        })
    }
}

/// Checks a matrix's shape and, for int8, its storage; `what` names its rows, its columns and
/// the matrix.
pub(super) fn check_matrix(
    p: Precision,
    m: &Matrix<'_>,
    rows: usize,
    cols: usize,
    what: [&'static str; 3],
) -> Result<(), Error> {
    let [what_rows, what_cols, name] = what;
    if m.rows() != rows {
        return Err(Error::ShapeMismatch {
            what: what_rows,
            expected: rows,
            got: m.rows(),
        });
    }
    if m.cols() != cols {
        return Err(Error::ShapeMismatch {
            what: what_cols,
            expected: cols,
            got: m.cols(),
        });
    }
    if p == Precision::Int8 && matches!(m.storage(), Storage::F32(_)) {
        return Err(Error::NotQuantized(name));
    }
    Ok(())
}

/// For int8, `Err(BufferTooSmall)` unless the quantization buffer holds `needed` values.
pub(super) fn check_quant_buffer(p: Precision, len: usize, needed: usize) -> Result<(), Error> {
    if p == Precision::Int8 && len < needed {
        Err(Error::BufferTooSmall { needed, got: len })
    } else {
        Ok(())
    }
}
