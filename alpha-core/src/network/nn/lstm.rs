//! One step of an LSTM cell, PyTorch's gate layout.
//!
//! With `H = h.len()`, the gates are `g = W_ih x + W_hh h + b` (`4H` values: input `i`, forget
//! `f`, cell `g`, output `o`, in that order; one bias, PyTorch's `b_ih + b_hh`), then
//!
//! `c' = σ(f)·c + σ(i)·tanh(g)`, `h' = σ(o)·tanh(c')`
//!
//! (each product and the sum one f32 operation, evaluated left to right). The gate of row `j`:
//! - f32: `(W_ih[j]·x + b[j]) + W_hh[j]·h`, each dot product in the 8-lane order of
//!   [`linear`](super::linear) (int8 matrices dequantized per element);
//! - int8: `x` and `h` are quantized separately ([`quantize`]: `(q_x, s_x)`, `(q_h, s_h)`) and
//!   `((acc_ih as f32) * (s_ih[j] * s_x) + b[j]) + (acc_hh as f32) * (s_hh[j] * s_h)`, the two
//!   accumulators exact in i32: the sum of two int8 linears, the bias added to the first.
//!
//! Error: each gate has the error of its two products ([`linear`](super::linear)'s bounds,
//! summed, plus one rounding of their sum); the pointwise part turns a gate error `Δ` into at
//! most `Δ/4` through a sigmoid and `Δ` through a tanh (their slopes), plus
//! [`SIGMOID_ABS_ERROR`](super::math::SIGMOID_ABS_ERROR) and
//! [`TANH_ABS_ERROR`](super::math::TANH_ABS_ERROR) per evaluation and a few ulps of rounding:
//! `|Δc'| ≤ |c|·Δσ_f + Δσ_i + Δtanh_g + Δσ_i·Δtanh_g + 4u(|c| + 1)` and
//! `|Δh'| ≤ Δσ_o + Δtanh(c') + Δσ_o·Δtanh(c') + 3u`, with `Δtanh(c') ≤ |Δc'| + TANH_ABS_ERROR`
//! (the form the tests check).

use super::Precision;
use super::linear::{check_int8_len, for_each_dot_f32, for_each_dot_i8, require_int8};
use super::math::{sigmoid, tanh};
use super::quant::{dequantize, quantize};
use super::tensor::{Matrix, TensorSource, Vector, check_len};
use crate::error::Error;

/// The weights of an LSTM cell of width `H`: `{name}.w_ih` `[4H, in]`, `{name}.w_hh` `[4H, H]`
/// and one bias `{name}.bias` of `4H` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LstmWeights<'a> {
    /// Input to gates, `[4H, in]`.
    pub w_ih: Matrix<'a>,
    /// Hidden state to gates, `[4H, H]`.
    pub w_hh: Matrix<'a>,
    /// Gate bias, `4H`.
    pub bias: Vector<'a>,
}

impl<'a> LstmWeights<'a> {
    /// Reads the cell `name` with `inputs` inputs and width `hidden` from `source`.
    pub fn read<S: TensorSource<'a>>(
        source: &mut S,
        name: core::fmt::Arguments<'_>,
        inputs: usize,
        hidden: usize,
    ) -> Result<Self, S::Error> {
        Ok(LstmWeights {
            w_ih: source.read_matrix(format_args!("{name}.w_ih"), 4 * hidden, inputs)?,
            w_hh: source.read_matrix(format_args!("{name}.w_hh"), 4 * hidden, hidden)?,
            bias: source.read_vector(format_args!("{name}.bias"), 4 * hidden)?,
        })
    }
}

/// One LSTM step, `h` and `c` updated in place; see the [module docs](self). `W_ih` is
/// `[4H, in]`, `W_hh` `[4H, H]`, `bias` `4H`, `x` `in` values; `gates` is scratch of at least
/// `4H` values (it holds the pre-activation gates afterwards); `q` is the int8 scratch, at
/// least `in + H` values (unused in f32).
///
/// Errors: [`Error::ShapeMismatch`] for any length or matrix shape other than the above;
/// [`Error::BufferTooSmall`] if `gates` (or, in int8, `q`) is too short; in int8,
/// [`Error::NotQuantized`] for f32 weights and [`Error::CapacityExceeded`] beyond
/// [`MAX_INT8_INPUT`](super::linear::MAX_INT8_INPUT) inputs.
#[allow(clippy::too_many_arguments)]
pub fn lstm_cell(
    p: Precision,
    w_ih: &Matrix<'_>,
    w_hh: &Matrix<'_>,
    bias: &Vector<'_>,
    x: &[f32],
    h: &mut [f32],
    c: &mut [f32],
    gates: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    let hn = h.len();
    let g4 = 4 * hn;
    check_len("lstm cell state", hn, c.len())?;
    check_len("lstm w_ih rows", g4, w_ih.rows())?;
    check_len("lstm input", w_ih.cols(), x.len())?;
    check_len("lstm w_hh rows", g4, w_hh.rows())?;
    check_len("lstm w_hh columns", hn, w_hh.cols())?;
    check_len("lstm bias", g4, bias.len())?;
    let got = gates.len();
    let gates = gates.get_mut(..g4).ok_or(Error::BufferTooSmall { needed: g4, got })?;
    match p {
        Precision::F32 => {
            let mut out = gates.iter_mut().zip(bias.iter());
            for_each_dot_f32(w_ih, 0..g4, x, |d| {
                if let Some((g, b)) = out.next() {
                    *g = d + b;
                }
            })?;
            let mut out = gates.iter_mut();
            for_each_dot_f32(w_hh, 0..g4, h, |d| {
                if let Some(g) = out.next() {
                    *g += d;
                }
            })?;
        }
        Precision::Int8 => {
            require_int8(w_ih, "lstm w_ih")?;
            require_int8(w_hh, "lstm w_hh")?;
            check_int8_len(x.len())?;
            check_int8_len(hn)?;
            let needed = x.len() + hn;
            let got = q.len();
            let (qx, qh) = q
                .get_mut(..needed)
                .and_then(|q| q.split_at_mut_checked(x.len()))
                .ok_or(Error::BufferTooSmall { needed, got })?;
            let sx = quantize(x, qx)?;
            let sh = quantize(h, qh)?;
            let mut out = gates.iter_mut().zip(bias.iter());
            for_each_dot_i8(w_ih, "lstm w_ih", 0..g4, qx, |acc, s| {
                if let Some((g, b)) = out.next() {
                    *g = dequantize(acc, s, sx) + b;
                }
            })?;
            let mut out = gates.iter_mut();
            for_each_dot_i8(w_hh, "lstm w_hh", 0..g4, qh, |acc, s| {
                if let Some(g) = out.next() {
                    *g += dequantize(acc, s, sh);
                }
            })?;
        }
    }
    let (gi, rest) = gates.split_at(hn);
    let (gf, rest) = rest.split_at(hn);
    let (gg, go) = rest.split_at(hn);
    let gate_rows = gi.iter().zip(gf).zip(gg).zip(go);
    for ((hv, cv), (((&i, &f), &g), &o)) in h.iter_mut().zip(c.iter_mut()).zip(gate_rows) {
        let c_new = sigmoid(f) * *cv + sigmoid(i) * tanh(g);
        *cv = c_new;
        *hv = sigmoid(o) * tanh(c_new);
    }
    Ok(())
}
