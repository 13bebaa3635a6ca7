//! The attention-focusing layer and the encoder layers (`nn::focus`, `nn::encoder`):
//! - f32 against naive f64 implementations of the standard formulas, written here;
//! - int8 against an integer reference composed here (quantization as `nn::quant` documents,
//!   i64 accumulation, the kernels' f32 output formulas in the same order), bit for bit; the
//!   parts with no weight product (LayerNorm, softmax, `1/√d`) call the crate's own `norm` and
//!   `math`, which the f32 tests check against f64;
//! - int8 against f32, relative to the size of the output's terms (see the tolerances);
//! - typed errors on bad input, and nothing written by a failed call.
//!
//! Shapes, inputs and weights are random and fresh each run (seeded from the clock); a failing
//! test prints its seed, and `ALPHA_TEST_SEED=<seed>` replays it (`ALPHA_TEST_TRIALS=<k>` runs
//! `k` random shapes per test instead of 24).

mod common;

use std::ops::Range;

use alpha_core::Error;
use alpha_core::capacity::{MAX_EMBED, MAX_FFN, MAX_HEAD_DIM, MAX_TOKENS};
use alpha_core::nn::encoder::{EncoderScratch, EncoderWeights, FullLayerScratch, encoder_layer, encoder_layer_ego};
use alpha_core::nn::focus::{FocusScratch, FocusWeights, focus};
use alpha_core::nn::norm::{LAYER_NORM_EPS, layer_norm, softmax};
use alpha_core::nn::{Matrix, Precision, Vector, math};
use common::{Rng, le_bytes, quantize_rows};

/// Random trials per property (plus the fixed extreme shapes); `ALPHA_TEST_TRIALS` overrides.
const TRIALS: usize = 24;

fn trials() -> usize {
    std::env::var("ALPHA_TEST_TRIALS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(TRIALS)
}

// Tolerances. Each test compares `error ≤ TOL · (1 + S) · κ · M`, where
// - `S` is the score scale of the layer (`max |q| |k| / √width` over its scores, the sizes of
//   `q` and `k` as `product_size` measures them): the softmax turns an absolute error δ of the
//   scores into relative errors of at most 2δ in the weights, and a score's error is
//   proportional to the sizes of its operands, so the attention's relative error grows with `S`
//   (the 1 stands for the parts outside the softmax);
// - `κ` is the conditioning of the LayerNorms involved (`‖x‖∞ / σ`, `ln_kappa`; 1 for the
//   focusing layer): a LayerNorm amplifies a relative error of its input by `κ`;
// - `M` is the size of the output's terms: for an encoder `|x| + |W_O z + b_O| + |FFN|` per value
//   (a rounding error is relative to the terms of a sum, and the sum can cancel: at d = 1 the
//   output is one number), for the focusing layer the output itself (a product, no
//   cancellation). `max` over the values for f32 against f64, `‖·‖₂` for int8 against f32.

/// f32 against f64. Every value is a chain of a few sums of at most 256 terms, each rounded once
/// (u = 2⁻²⁴ ≈ 6e-8: about √256 · u ≈ 1e-6 typically, γ₂₅₆ ≈ 1.5e-5 in the worst case); the
/// observed `error / ((1 + S) κ M)` is at most 5.4e-7 over 20 000 random layers of each form.
/// With the `micromath` feature the softmax and LayerNorm carry micromath's exp and sqrt errors
/// (2.4e-3 and 1.8e-3 relative, `nn::math`) instead of libm's ulp, so the bound is theirs.
const TOL_F32: f64 = if cfg!(feature = "micromath") { 0.02 } else { 5e-6 };

/// int8 against f32 on the original f32 weights. Each quantized operand errs by up to half a
/// step (`amax / 254`), about 0.2 %–0.4 % of a typical product's size per operand with two
/// operands per product and products chained into the scores; the observed
/// `error / ((1 + S) κ M)` is at most 5.2e-3 over 20 000 random layers of each form.
const TOL_INT8: f64 = 0.02;

// ---------------------------------------------------------------------------------------------
// Randomness

/// Prints the seed when the test fails (on drop during a panic).
struct Seed(u64, &'static str);

impl Drop for Seed {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!(
                "{} failed with seed {} (replay: ALPHA_TEST_SEED={})",
                self.1, self.0, self.0
            );
        }
    }
}

fn seeded(test: &'static str) -> (Seed, Rng) {
    let seed = std::env::var("ALPHA_TEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap();
            let mut h = t.as_nanos() as u64;
            for b in test.bytes() {
                h = h.rotate_left(5) ^ u64::from(b);
            }
            h
        });
    eprintln!("{test}: seed {seed}");
    (Seed(seed, test), Rng(seed))
}

// ---------------------------------------------------------------------------------------------
// Weights as blob bytes

/// A matrix in both storages: f32 bytes and the per-row int8 quantization of the same values
/// (`s = max |w| / 127`, `q = round(w / s)`).
struct Mat {
    rows: usize,
    cols: usize,
    f32_bytes: Vec<u8>,
    i8_bytes: Vec<u8>,
    scales: Vec<u8>,
}

impl Mat {
    fn from_values(rows: usize, cols: usize, values: &[f32]) -> Mat {
        let (i8_bytes, scales) = quantize_rows(rows, cols, values);
        Mat {
            rows,
            cols,
            f32_bytes: le_bytes(values),
            i8_bytes,
            scales,
        }
    }

    /// Entries uniform in `±gain / √cols`.
    fn random(rng: &mut Rng, rows: usize, cols: usize, gain: f32) -> Mat {
        let k = gain / (cols.max(1) as f32).sqrt();
        let values: Vec<f32> = (0..rows * cols).map(|_| rng.signed_f32() * k).collect();
        Mat::from_values(rows, cols, &values)
    }

    fn view(&self, int8: bool) -> Matrix<'_> {
        if int8 {
            Matrix::new_int8(self.rows, self.cols, &self.i8_bytes, &self.scales).unwrap()
        } else {
            Matrix::new_f32(self.rows, self.cols, &self.f32_bytes).unwrap()
        }
    }
}

struct Vect {
    len: usize,
    bytes: Vec<u8>,
}

impl Vect {
    /// Entries `offset + uniform(±spread)`.
    fn random(rng: &mut Rng, len: usize, offset: f32, spread: f32) -> Vect {
        let bytes = (0..len)
            .flat_map(|_| (offset + spread * rng.signed_f32()).to_le_bytes())
            .collect();
        Vect { len, bytes }
    }

    fn view(&self) -> Vector<'_> {
        Vector::new(self.len, &self.bytes).unwrap()
    }
}

struct FocusSet {
    wq: Mat,
    wk: Mat,
}

impl FocusSet {
    fn random(rng: &mut Rng, d: usize, gain: f32) -> FocusSet {
        FocusSet {
            wq: Mat::random(rng, d, d, gain),
            wk: Mat::random(rng, d, d, gain),
        }
    }

    fn view(&self, int8: bool) -> FocusWeights<'_> {
        FocusWeights {
            wq: self.wq.view(int8),
            wk: self.wk.view(int8),
        }
    }
}

struct EncoderSet {
    ln1_gain: Vect,
    ln1_bias: Vect,
    wq: Mat,
    bq: Vect,
    wk: Mat,
    bk: Vect,
    wv: Mat,
    bv: Vect,
    wo: Mat,
    bo: Vect,
    ln2_gain: Vect,
    ln2_bias: Vect,
    ffn1: Mat,
    ffn1_bias: Vect,
    ffn2: Mat,
    ffn2_bias: Vect,
}

impl EncoderSet {
    fn random(rng: &mut Rng, d: usize, ffn: usize, gain: f32) -> EncoderSet {
        EncoderSet {
            ln1_gain: Vect::random(rng, d, 1.0, 0.3),
            ln1_bias: Vect::random(rng, d, 0.0, 0.2),
            wq: Mat::random(rng, d, d, gain),
            bq: Vect::random(rng, d, 0.0, 0.3),
            wk: Mat::random(rng, d, d, gain),
            bk: Vect::random(rng, d, 0.0, 0.3),
            wv: Mat::random(rng, d, d, gain),
            bv: Vect::random(rng, d, 0.0, 0.3),
            wo: Mat::random(rng, d, d, gain),
            bo: Vect::random(rng, d, 0.0, 0.3),
            ln2_gain: Vect::random(rng, d, 1.0, 0.3),
            ln2_bias: Vect::random(rng, d, 0.0, 0.2),
            ffn1: Mat::random(rng, ffn, d, gain),
            ffn1_bias: Vect::random(rng, ffn, 0.0, 0.3),
            ffn2: Mat::random(rng, d, ffn, gain),
            ffn2_bias: Vect::random(rng, d, 0.0, 0.3),
        }
    }

    fn view(&self, int8: bool) -> EncoderWeights<'_> {
        EncoderWeights {
            ln1_gain: self.ln1_gain.view(),
            ln1_bias: self.ln1_bias.view(),
            wq: self.wq.view(int8),
            bq: self.bq.view(),
            wk: self.wk.view(int8),
            bk: self.bk.view(),
            wv: self.wv.view(int8),
            bv: self.bv.view(),
            wo: self.wo.view(int8),
            bo: self.bo.view(),
            ln2_gain: self.ln2_gain.view(),
            ln2_bias: self.ln2_bias.view(),
            ffn1: self.ffn1.view(int8),
            ffn1_bias: self.ffn1_bias.view(),
            ffn2: self.ffn2.view(int8),
            ffn2_bias: self.ffn2_bias.view(),
        }
    }
}

/// A layer's sizes.
#[derive(Debug, Clone, Copy)]
struct Dims {
    n: usize,
    d: usize,
    heads: usize,
    ffn: usize,
}

/// The fixed extreme shapes, then random ones: `n ∈ 1..=128`, `heads ∈ 1..=16`,
/// `d = heads · dh` with `dh ≤ 16` and `d ≤ 64`, `ffn ∈ 1..=256`.
fn shapes(rng: &mut Rng) -> Vec<Dims> {
    let mut v = vec![
        Dims {
            n: MAX_TOKENS,
            d: MAX_EMBED,
            heads: MAX_EMBED / MAX_HEAD_DIM,
            ffn: MAX_FFN,
        },
        Dims {
            n: 1,
            d: 1,
            heads: 1,
            ffn: 1,
        },
        Dims {
            n: MAX_TOKENS,
            d: MAX_EMBED,
            heads: MAX_EMBED,
            ffn: 7,
        },
        Dims {
            n: 2,
            d: MAX_HEAD_DIM,
            heads: 1,
            ffn: 3,
        },
    ];
    for _ in 0..trials() {
        let heads = rng.int(1, 16);
        let dh = rng.int(1, MAX_HEAD_DIM.min(MAX_EMBED / heads));
        v.push(Dims {
            n: rng.int(1, MAX_TOKENS),
            d: heads * dh,
            heads,
            ffn: rng.int(1, MAX_FFN),
        });
    }
    v
}

/// Tokens `[n, d]`, uniform in `±gain`.
fn random_tokens(rng: &mut Rng, n: usize, d: usize, gain: f32) -> Vec<f32> {
    (0..n * d).map(|_| gain * rng.signed_f32()).collect()
}

/// A weight gain (1 spreads the softmax, 3 sharpens it) and a token gain.
fn gains(rng: &mut Rng) -> (f32, f32) {
    let w = if rng.int(0, 1) == 0 { 1.0 } else { 3.0 };
    (w, 0.5 + 2.5 * (rng.signed_f32() + 1.0) / 2.0)
}

// ---------------------------------------------------------------------------------------------
// f64 references: the standard formulas, weights read as the matrices expose them

fn matvec64(m: &Matrix<'_>, rows: Range<usize>, bias: Option<&Vector<'_>>, x: &[f64]) -> Vec<f64> {
    assert_eq!(x.len(), m.cols());
    rows.map(|o| {
        let acc: f64 = x.iter().enumerate().map(|(c, xc)| f64::from(m.get(o, c)) * xc).sum();
        acc + bias.map_or(0.0, |b| f64::from(b.get(o)))
    })
    .collect()
}

fn ln64(x: &[f64], gain: &Vector<'_>, bias: &Vector<'_>) -> Vec<f64> {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let inv = 1.0 / (var + f64::from(LAYER_NORM_EPS)).sqrt();
    x.iter()
        .enumerate()
        .map(|(i, v)| (v - mean) * inv * f64::from(gain.get(i)) + f64::from(bias.get(i)))
        .collect()
}

fn softmax64(s: &mut [f64]) {
    let max = s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = s
        .iter_mut()
        .map(|v| {
            *v = (*v - max).exp();
            *v
        })
        .sum();
    for v in s.iter_mut() {
        *v /= sum;
    }
}

fn dot64(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn to64(x: &[f32]) -> Vec<f64> {
    x.iter().map(|&v| f64::from(v)).collect()
}

/// The paper's focusing layer: `q = W_Q u_ego`, `k_j = W_K u_j`, `s_j = q·k_j/√d`,
/// `u_j ← softmax(s)_j u_j`.
fn focus64(w: &FocusWeights<'_>, u: &[f64], n: usize, d: usize, ego: usize) -> Vec<f64> {
    let q = matvec64(&w.wq, 0..d, None, &u[ego * d..(ego + 1) * d]);
    let mut s: Vec<f64> = (0..n)
        .map(|j| dot64(&q, &matvec64(&w.wk, 0..d, None, &u[j * d..(j + 1) * d])) / (d as f64).sqrt())
        .collect();
    softmax64(&mut s);
    (0..n * d).map(|i| s[i / d] * u[i]).collect()
}

/// The conditioning of a LayerNorm at `x`: `max(1, ‖x‖∞ / √(var + ε))`, the factor by which
/// it amplifies a relative error of its input (1 for a single value, whose normalization is
/// exactly 0).
fn ln_kappa(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return 1.0;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let amax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (amax / (var + f64::from(LAYER_NORM_EPS)).sqrt()).max(1.0)
}

/// The f64 encoder layer: its output, the magnitude of its terms and the conditioning of its
/// LayerNorms per token.
struct Ref64 {
    out: Vec<f64>,
    /// `|x| + |W_O z + b_O| + |FFN|` per value: the scale of the sums that make the output,
    /// which the output itself can cancel below.
    mag: Vec<f64>,
    ln1_kappa: Vec<f64>,
    ln2_kappa: Vec<f64>,
}

/// The standard pre-LN multi-head encoder layer over all tokens.
fn encoder64(w: &EncoderWeights<'_>, heads: usize, x: &[f64], n: usize, d: usize) -> Ref64 {
    let dh = d / heads;
    let l: Vec<Vec<f64>> = (0..n)
        .map(|j| ln64(&x[j * d..(j + 1) * d], &w.ln1_gain, &w.ln1_bias))
        .collect();
    let qs: Vec<Vec<f64>> = l.iter().map(|lj| matvec64(&w.wq, 0..d, Some(&w.bq), lj)).collect();
    let ks: Vec<Vec<f64>> = l.iter().map(|lj| matvec64(&w.wk, 0..d, Some(&w.bk), lj)).collect();
    let vs: Vec<Vec<f64>> = l.iter().map(|lj| matvec64(&w.wv, 0..d, Some(&w.bv), lj)).collect();
    let mut out = Vec::with_capacity(n * d);
    let mut mag = Vec::with_capacity(n * d);
    let mut ln2_kappa = Vec::with_capacity(n);
    for i in 0..n {
        let mut z = vec![0.0; d];
        for h in 0..heads {
            let hs = h * dh..(h + 1) * dh;
            let mut s: Vec<f64> = (0..n)
                .map(|j| dot64(&qs[i][hs.clone()], &ks[j][hs.clone()]) / (dh as f64).sqrt())
                .collect();
            softmax64(&mut s);
            for (j, b) in s.iter().enumerate() {
                for c in hs.clone() {
                    z[c] += b * vs[j][c];
                }
            }
        }
        let attn = matvec64(&w.wo, 0..d, Some(&w.bo), &z);
        let x1: Vec<f64> = (0..d).map(|c| x[i * d + c] + attn[c]).collect();
        ln2_kappa.push(ln_kappa(&x1));
        let l2 = ln64(&x1, &w.ln2_gain, &w.ln2_bias);
        let mut hid = matvec64(&w.ffn1, 0..w.ffn1.rows(), Some(&w.ffn1_bias), &l2);
        for v in hid.iter_mut() {
            *v = v.max(0.0);
        }
        let f = matvec64(&w.ffn2, 0..d, Some(&w.ffn2_bias), &hid);
        out.extend((0..d).map(|c| x1[c] + f[c]));
        mag.extend((0..d).map(|c| x[i * d + c].abs() + attn[c].abs() + f[c].abs()));
    }
    Ref64 {
        out,
        mag,
        ln1_kappa: x.chunks_exact(d).map(ln_kappa).collect(),
        ln2_kappa,
    }
}

impl Ref64 {
    /// The LayerNorm conditioning that bears on the outputs of `tokens`: LN1 of every token,
    /// LN2 of those.
    fn kappa(&self, tokens: Range<usize>) -> f64 {
        let k1 = self.ln1_kappa.iter().cloned().fold(1.0, f64::max);
        self.ln2_kappa[tokens].iter().cloned().fold(k1, f64::max)
    }
}

fn norm64(x: &[f64]) -> f64 {
    dot64(x, x).sqrt()
}

/// The size of the product `y = W[rows] x (+ b)` as quantization sees it:
/// `max(‖y‖, ‖W[rows]‖_F ‖x‖ / √cols)`, i.e. at least the norm `y` has for an `x` of random
/// direction (an int8 product errs relative to its operands, so a `y` that cancels to near 0
/// keeps the error of a typical one).
fn product_size(w: &Matrix<'_>, rows: Range<usize>, x: &[f64], y: &[f64]) -> f64 {
    let frob: f64 = rows
        .flat_map(|o| (0..w.cols()).map(move |c| f64::from(w.get(o, c)).powi(2)))
        .sum::<f64>()
        .sqrt();
    norm64(y).max(frob * norm64(x) / (w.cols() as f64).sqrt())
}

/// The focusing layer's score scale `S = max_j |q| |k_j| / √d` (sizes of [`product_size`]):
/// the Cauchy–Schwarz bound of its scores.
fn focus_score_scale(w: &FocusWeights<'_>, u: &[f64], d: usize, ego: usize) -> f64 {
    let ue = &u[ego * d..(ego + 1) * d];
    let nq = product_size(&w.wq, 0..d, ue, &matvec64(&w.wq, 0..d, None, ue));
    u.chunks_exact(d)
        .map(|uj| nq * product_size(&w.wk, 0..d, uj, &matvec64(&w.wk, 0..d, None, uj)) / (d as f64).sqrt())
        .fold(0.0, f64::max)
}

/// An encoder layer's score scale `S = max_{i,h,j} |Q_ih| |K_jh| / √dh` (sizes of
/// [`product_size`]) over the query tokens `queries`.
fn encoder_score_scale(w: &EncoderWeights<'_>, heads: usize, x: &[f64], d: usize, queries: Range<usize>) -> f64 {
    let dh = d / heads;
    let l: Vec<Vec<f64>> = x.chunks_exact(d).map(|xj| ln64(xj, &w.ln1_gain, &w.ln1_bias)).collect();
    let sizes = |m: &Matrix<'_>, b: &Vector<'_>, lj: &[f64]| -> Vec<f64> {
        let y = matvec64(m, 0..d, Some(b), lj);
        (0..heads)
            .map(|h| product_size(m, h * dh..(h + 1) * dh, lj, &y[h * dh..(h + 1) * dh]))
            .collect()
    };
    let ks: Vec<Vec<f64>> = l.iter().map(|lj| sizes(&w.wk, &w.bk, lj)).collect();
    let mut s = 0.0f64;
    for i in queries {
        let q = sizes(&w.wq, &w.bq, &l[i]);
        for (h, qh) in q.iter().enumerate() {
            for k in &ks {
                s = s.max(qh * k[h] / (dh as f64).sqrt());
            }
        }
    }
    s
}

/// `max |a − b| / max |scale|` (0 when `a = b`).
fn rel_inf(a: &[f32], b: &[f64], scale: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((f64::from(*x) - y).abs()));
    let norm = scale.iter().fold(0.0f64, |m, y| m.max(y.abs()));
    if err == 0.0 { 0.0 } else { err / norm }
}

/// `‖a − b‖₂ / ‖scale‖₂` (0 when `a = b`).
fn rel_l2(a: &[f32], b: &[f32], scale: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let err: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2))
        .sum();
    let norm: f64 = scale.iter().map(|y| y * y).sum();
    if err == 0.0 { 0.0 } else { (err / norm).sqrt() }
}

/// Checks `error ≤ tol · scale` and keeps the worst `error / scale` seen.
struct Worst {
    what: &'static str,
    tol: f64,
    ratio: f64,
}

impl Worst {
    fn new(what: &'static str, tol: f64) -> Worst {
        Worst { what, tol, ratio: 0.0 }
    }

    fn check(&mut self, error: f64, scale: f64, dims: Dims, ego: usize) {
        let ratio = error / scale;
        self.ratio = self.ratio.max(ratio);
        assert!(
            ratio <= self.tol,
            "{} {dims:?} ego {ego}: error {error:e} is {ratio:e} × the scale {scale:.3}, above {:e}",
            self.what,
            self.tol
        );
    }

    fn report(&self) {
        eprintln!(
            "{}: worst error / scale {:e} (tolerance {:e})",
            self.what, self.ratio, self.tol
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The int8 reference: integer products with i64 accumulation, the kernels' f32 formulas

/// As `nn::quant::quantize` documents: `amax = max |x|`, `q = clamp(round(x · (127 / amax)))`
/// (half away from zero), `s = amax / 127`; all zeros and `s = 0` when `amax` is 0 or not
/// finite.
fn quant(x: &[f32]) -> (Vec<i8>, f32) {
    let amax = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    if amax == 0.0 || !amax.is_finite() {
        return (vec![0; x.len()], 0.0);
    }
    let inv = 127.0 / amax;
    let q = x.iter().map(|v| (v * inv).round().clamp(-127.0, 127.0) as i8).collect();
    (q, amax / 127.0)
}

/// `linear_rows` in int8: `y = acc · (s_w · s_x) + b`.
fn lin8(m: &Matrix<'_>, rows: Range<usize>, bias: Option<&Vector<'_>>, x: &[f32]) -> Vec<f32> {
    let (qx, sx) = quant(x);
    rows.map(|o| {
        let (row, sw) = m.int8_row(o).unwrap();
        let acc: i64 = row
            .iter()
            .zip(&qx)
            .map(|(&a, &b)| i64::from(a as i8) * i64::from(b))
            .sum();
        acc as f32 * (sw * sx) + bias.map_or(0.0, |b| b.get(o))
    })
    .collect()
}

/// `linear_transposed_rows` in int8: the input scaled by its rows' scales, quantized once
/// (scale `s_p`), `y_c = acc_c · s_p`.
fn lin8_t(m: &Matrix<'_>, rows: Range<usize>, x: &[f32]) -> Vec<f32> {
    let scaled: Vec<f32> = rows
        .clone()
        .zip(x)
        .map(|(o, xk)| m.int8_row(o).unwrap().1 * xk)
        .collect();
    let (qs, sp) = quant(&scaled);
    (0..m.cols())
        .map(|c| {
            let acc: i64 = rows
                .clone()
                .zip(&qs)
                .map(|(o, &qk)| i64::from(m.int8_row(o).unwrap().0[c] as i8) * i64::from(qk))
                .sum();
            acc as f32 * sp
        })
        .collect()
}

/// The columns `cols` of `W` times `z` (one quantization of `z`): `acc · (s_w · s_z)` per row.
fn cols8(m: &Matrix<'_>, cols: Range<usize>, z: &[f32]) -> Vec<f32> {
    let (qz, sz) = quant(z);
    (0..m.rows())
        .map(|o| {
            let (row, sw) = m.int8_row(o).unwrap();
            let acc: i64 = row[cols.clone()]
                .iter()
                .zip(&qz)
                .map(|(&a, &b)| i64::from(a as i8) * i64::from(b))
                .sum();
            acc as f32 * (sw * sz)
        })
        .collect()
}

/// The f32 dot product in the crate's order.
fn dot32(a: &[f32], b: &[f32]) -> f32 {
    // The crate's documented order: 8 lanes (term i into lane i mod 8 for whole chunks of 8,
    // the remainder into lanes 0, 1, …), then a balanced tree over the lanes.
    let n = a.len().min(b.len());
    let whole = n - n % 8;
    let mut lanes = [0.0f32; 8];
    for i in 0..whole {
        lanes[i % 8] += a[i] * b[i];
    }
    for i in whole..n {
        lanes[i - whole] += a[i] * b[i];
    }
    let mut len = 8;
    while len > 1 {
        len /= 2;
        for j in 0..len {
            lanes[j] += lanes[j + len];
        }
    }
    lanes[0]
}

/// `z[c] = Σ_j β_j v_j[c]`, `j` in order, in f32.
fn wsum32(beta: &[f32], v: &[f32], width: usize) -> Vec<f32> {
    let mut z = vec![0.0f32; width];
    for (b, vj) in beta.iter().zip(v.chunks_exact(width)) {
        for (zc, vc) in z.iter_mut().zip(vj) {
            *zc += b * vc;
        }
    }
    z
}

fn ln32(x: &[f32], gain: &Vector<'_>, bias: &Vector<'_>) -> Vec<f32> {
    let mut y = vec![0.0; x.len()];
    layer_norm(x, gain, bias, &mut y).unwrap();
    y
}

fn focus8(w: &FocusWeights<'_>, u: &[f32], d: usize, ego: usize) -> Vec<f32> {
    let q = lin8(&w.wq, 0..d, None, &u[ego * d..(ego + 1) * d]);
    let r = lin8_t(&w.wk, 0..d, &q);
    let scale = 1.0 / math::sqrt(d as f32);
    let mut s: Vec<f32> = u.chunks_exact(d).map(|uj| dot32(&r, uj) * scale).collect();
    softmax(&mut s);
    u.iter().enumerate().map(|(i, v)| v * s[i / d]).collect()
}

fn ffn8(w: &EncoderWeights<'_>, x: &[f32]) -> Vec<f32> {
    let l2 = ln32(x, &w.ln2_gain, &w.ln2_bias);
    let mut hid = lin8(&w.ffn1, 0..w.ffn1.rows(), Some(&w.ffn1_bias), &l2);
    for v in hid.iter_mut() {
        *v = v.max(0.0);
    }
    lin8(&w.ffn2, 0..x.len(), Some(&w.ffn2_bias), &hid)
}

fn encoder8(w: &EncoderWeights<'_>, heads: usize, x: &[f32], n: usize, d: usize) -> Vec<f32> {
    let dh = d / heads;
    let mut x = x.to_vec();
    let l: Vec<f32> = x
        .chunks_exact(d)
        .flat_map(|xj| ln32(xj, &w.ln1_gain, &w.ln1_bias))
        .collect();
    let scale = 1.0 / math::sqrt(dh as f32);
    for h in 0..heads {
        let hs = h * dh..(h + 1) * dh;
        let k: Vec<f32> = l
            .chunks_exact(d)
            .flat_map(|lj| lin8(&w.wk, hs.clone(), Some(&w.bk), lj))
            .collect();
        let v: Vec<f32> = l
            .chunks_exact(d)
            .flat_map(|lj| lin8(&w.wv, hs.clone(), Some(&w.bv), lj))
            .collect();
        for i in 0..n {
            let q = lin8(&w.wq, hs.clone(), Some(&w.bq), &l[i * d..(i + 1) * d]);
            let mut s: Vec<f32> = k.chunks_exact(dh).map(|kj| dot32(&q, kj) * scale).collect();
            softmax(&mut s);
            let z = wsum32(&s, &v, dh);
            let c = cols8(&w.wo, hs.clone(), &z);
            for (xo, co) in x[i * d..(i + 1) * d].iter_mut().zip(&c) {
                *xo += co;
            }
        }
    }
    for xi in x.chunks_exact_mut(d) {
        for (o, xo) in xi.iter_mut().enumerate() {
            *xo += w.bo.get(o);
        }
        let f = ffn8(w, xi);
        for (xo, fo) in xi.iter_mut().zip(&f) {
            *xo += fo;
        }
    }
    x
}

fn encoder_ego8(w: &EncoderWeights<'_>, heads: usize, x: &[f32], d: usize, ego: usize) -> Vec<f32> {
    let dh = d / heads;
    let mut xe = x[ego * d..(ego + 1) * d].to_vec();
    let l: Vec<f32> = x
        .chunks_exact(d)
        .flat_map(|xj| ln32(xj, &w.ln1_gain, &w.ln1_bias))
        .collect();
    let q = lin8(&w.wq, 0..d, Some(&w.bq), &l[ego * d..(ego + 1) * d]);
    let scale = 1.0 / math::sqrt(dh as f32);
    let mut z = vec![0.0f32; d];
    for h in 0..heads {
        let hs = h * dh..(h + 1) * dh;
        let r = lin8_t(&w.wk, hs.clone(), &q[hs.clone()]);
        let mut s: Vec<f32> = l.chunks_exact(d).map(|lj| dot32(&r, lj) * scale).collect();
        softmax(&mut s);
        let m = wsum32(&s, &l, d);
        z[hs.clone()].copy_from_slice(&lin8(&w.wv, hs, Some(&w.bv), &m));
    }
    let o = lin8(&w.wo, 0..d, Some(&w.bo), &z);
    for (xo, oo) in xe.iter_mut().zip(&o) {
        *xo += oo;
    }
    let f = ffn8(w, &xe);
    xe.iter().zip(&f).map(|(a, b)| a + b).collect()
}

fn assert_bits(got: &[f32], want: &[f32], what: &str, dims: Dims) {
    assert_eq!(got.len(), want.len());
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            g.to_bits() == w.to_bits(),
            "{what} {dims:?}: value {i} is {g:e}, the integer reference gives {w:e}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Running the layers

fn run_focus(p: Precision, w: &FocusWeights<'_>, tokens: &[f32], n: usize, d: usize, ego: usize) -> Vec<f32> {
    let mut t = tokens.to_vec();
    let mut scratch = FocusScratch::new();
    let mut q = [0i8; MAX_FFN];
    focus(p, w, &mut t, n, d, ego, &mut scratch, &mut q).unwrap();
    t
}

fn run_encoder(p: Precision, w: &EncoderWeights<'_>, dims: Dims, tokens: &[f32]) -> Vec<f32> {
    let mut t = tokens.to_vec();
    let mut scratch = Box::new(FullLayerScratch::new());
    let mut q = [0i8; MAX_FFN];
    encoder_layer(p, w, dims.heads, &mut t, dims.n, dims.d, &mut scratch, &mut q).unwrap();
    t
}

fn run_ego(p: Precision, w: &EncoderWeights<'_>, dims: Dims, tokens: &[f32], ego: usize) -> Vec<f32> {
    let mut t = tokens.to_vec();
    let mut out = vec![0.0; dims.d];
    let mut scratch = Box::new(EncoderScratch::new());
    let mut q = [0i8; MAX_FFN];
    encoder_layer_ego(
        p,
        w,
        dims.heads,
        &mut t,
        dims.n,
        dims.d,
        ego,
        &mut out,
        &mut scratch,
        &mut q,
    )
    .unwrap();
    out
}

// ---------------------------------------------------------------------------------------------
// f32 against f64

#[test]
fn focus_f32_matches_f64_reference() {
    let (_seed, mut rng) = seeded("focus_f32_matches_f64_reference");
    let mut worst = Worst::new("focus f32 vs f64", TOL_F32);
    for dims in shapes(&mut rng) {
        let (wg, xg) = gains(&mut rng);
        let set = FocusSet::random(&mut rng, dims.d, wg);
        let w = set.view(rng.int(0, 1) == 1);
        let ego = rng.int(0, dims.n - 1);
        let tokens = random_tokens(&mut rng, dims.n, dims.d, xg);
        let got = run_focus(Precision::F32, &w, &tokens, dims.n, dims.d, ego);
        let t64 = to64(&tokens);
        let want = focus64(&w, &t64, dims.n, dims.d, ego);
        let scale = 1.0 + focus_score_scale(&w, &t64, dims.d, ego);
        worst.check(rel_inf(&got, &want, &want), scale, dims, ego);
    }
    worst.report();
}

#[test]
fn focus_leaves_the_rest_of_the_buffer_alone() {
    let (_seed, mut rng) = seeded("focus_leaves_the_rest_of_the_buffer_alone");
    let (n, d) = (5, 8);
    let set = FocusSet::random(&mut rng, d, 1.0);
    for int8 in [false, true] {
        let p = if int8 { Precision::Int8 } else { Precision::F32 };
        let w = set.view(int8);
        let mut tokens = random_tokens(&mut rng, n + 3, d, 1.0);
        let tail = tokens[n * d..].to_vec();
        let want = run_focus(p, &w, &tokens[..n * d], n, d, 2);
        let mut scratch = FocusScratch::default();
        let mut q = [0i8; MAX_EMBED];
        focus(p, &w, &mut tokens, n, d, 2, &mut scratch, &mut q).unwrap();
        assert_eq!(&tokens[..n * d], &want[..]);
        assert_eq!(&tokens[n * d..], &tail[..]);
    }
}

#[test]
fn encoder_layer_f32_matches_f64_reference() {
    let (_seed, mut rng) = seeded("encoder_layer_f32_matches_f64_reference");
    let mut worst = Worst::new("encoder f32 vs f64", TOL_F32);
    for dims in shapes(&mut rng) {
        let (wg, xg) = gains(&mut rng);
        let set = EncoderSet::random(&mut rng, dims.d, dims.ffn, wg);
        let w = set.view(rng.int(0, 1) == 1);
        let tokens = random_tokens(&mut rng, dims.n, dims.d, xg);
        let got = run_encoder(Precision::F32, &w, dims, &tokens);
        let t64 = to64(&tokens);
        let want = encoder64(&w, dims.heads, &t64, dims.n, dims.d);
        let scale = (1.0 + encoder_score_scale(&w, dims.heads, &t64, dims.d, 0..dims.n)) * want.kappa(0..dims.n);
        worst.check(rel_inf(&got, &want.out, &want.mag), scale, dims, 0);
    }
    worst.report();
}

#[test]
fn encoder_layer_ego_f32_matches_the_ego_row_of_the_f64_layer() {
    let (_seed, mut rng) = seeded("encoder_layer_ego_f32_matches_the_ego_row_of_the_f64_layer");
    let mut worst = Worst::new("encoder ego f32 vs f64", TOL_F32);
    for dims in shapes(&mut rng) {
        let (wg, xg) = gains(&mut rng);
        let set = EncoderSet::random(&mut rng, dims.d, dims.ffn, wg);
        let w = set.view(rng.int(0, 1) == 1);
        let ego = rng.int(0, dims.n - 1);
        let tokens = random_tokens(&mut rng, dims.n, dims.d, xg);
        let got = run_ego(Precision::F32, &w, dims, &tokens, ego);
        let t64 = to64(&tokens);
        let full = encoder64(&w, dims.heads, &t64, dims.n, dims.d);
        let row = ego * dims.d..(ego + 1) * dims.d;
        let want = &full.out[row.clone()];
        let scale = (1.0 + encoder_score_scale(&w, dims.heads, &t64, dims.d, ego..ego + 1)) * full.kappa(ego..ego + 1);
        worst.check(rel_inf(&got, want, &full.mag[row]), scale, dims, ego);
    }
    worst.report();
}

#[test]
fn encoder_layer_ego_consumes_the_tokens_into_their_layer_norms() {
    let (_seed, mut rng) = seeded("encoder_layer_ego_consumes_the_tokens_into_their_layer_norms");
    let dims = Dims {
        n: 9,
        d: 12,
        heads: 3,
        ffn: 20,
    };
    let set = EncoderSet::random(&mut rng, dims.d, dims.ffn, 1.0);
    let w = set.view(false);
    let mut tokens = random_tokens(&mut rng, dims.n + 1, dims.d, 1.0);
    let tail = tokens[dims.n * dims.d..].to_vec();
    let want: Vec<f32> = tokens[..dims.n * dims.d]
        .chunks_exact(dims.d)
        .flat_map(|x| ln32(x, &w.ln1_gain, &w.ln1_bias))
        .collect();
    let mut out = vec![0.0; dims.d];
    let mut scratch = Box::new(EncoderScratch::default());
    let mut q = [0i8; 0];
    encoder_layer_ego(
        Precision::F32,
        &w,
        dims.heads,
        &mut tokens,
        dims.n,
        dims.d,
        4,
        &mut out,
        &mut scratch,
        &mut q,
    )
    .unwrap();
    assert_eq!(&tokens[..dims.n * dims.d], &want[..]);
    assert_eq!(&tokens[dims.n * dims.d..], &tail[..]);
}

// ---------------------------------------------------------------------------------------------
// int8 against the integer reference (bit for bit) and against f32

#[test]
fn focus_int8_is_bit_exact_and_close_to_f32() {
    let (_seed, mut rng) = seeded("focus_int8_is_bit_exact_and_close_to_f32");
    let mut worst = Worst::new("focus int8 vs f32", TOL_INT8);
    for dims in shapes(&mut rng) {
        let (wg, xg) = gains(&mut rng);
        let set = FocusSet::random(&mut rng, dims.d, wg);
        let ego = rng.int(0, dims.n - 1);
        let tokens = random_tokens(&mut rng, dims.n, dims.d, xg);
        let w8 = set.view(true);
        let got = run_focus(Precision::Int8, &w8, &tokens, dims.n, dims.d, ego);
        assert_bits(&got, &focus8(&w8, &tokens, dims.d, ego), "focus", dims);
        let w = set.view(false);
        let f32_out = run_focus(Precision::F32, &w, &tokens, dims.n, dims.d, ego);
        let scale = 1.0 + focus_score_scale(&w, &to64(&tokens), dims.d, ego);
        worst.check(rel_l2(&got, &f32_out, &to64(&f32_out)), scale, dims, ego);
    }
    worst.report();
}

#[test]
fn encoder_layer_int8_is_bit_exact_and_close_to_f32() {
    let (_seed, mut rng) = seeded("encoder_layer_int8_is_bit_exact_and_close_to_f32");
    let mut worst = Worst::new("encoder int8 vs f32", TOL_INT8);
    for dims in shapes(&mut rng) {
        let (wg, xg) = gains(&mut rng);
        let set = EncoderSet::random(&mut rng, dims.d, dims.ffn, wg);
        let tokens = random_tokens(&mut rng, dims.n, dims.d, xg);
        let w8 = set.view(true);
        let got = run_encoder(Precision::Int8, &w8, dims, &tokens);
        assert_bits(
            &got,
            &encoder8(&w8, dims.heads, &tokens, dims.n, dims.d),
            "encoder",
            dims,
        );
        let w = set.view(false);
        let f32_out = run_encoder(Precision::F32, &w, dims, &tokens);
        let t64 = to64(&tokens);
        let want = encoder64(&w, dims.heads, &t64, dims.n, dims.d);
        let scale = (1.0 + encoder_score_scale(&w, dims.heads, &t64, dims.d, 0..dims.n)) * want.kappa(0..dims.n);
        worst.check(rel_l2(&got, &f32_out, &want.mag), scale, dims, 0);
    }
    worst.report();
}

#[test]
fn encoder_layer_ego_int8_is_bit_exact_and_close_to_f32() {
    let (_seed, mut rng) = seeded("encoder_layer_ego_int8_is_bit_exact_and_close_to_f32");
    let mut worst = Worst::new("encoder ego int8 vs f32", TOL_INT8);
    for dims in shapes(&mut rng) {
        let (wg, xg) = gains(&mut rng);
        let set = EncoderSet::random(&mut rng, dims.d, dims.ffn, wg);
        let ego = rng.int(0, dims.n - 1);
        let tokens = random_tokens(&mut rng, dims.n, dims.d, xg);
        let w8 = set.view(true);
        let got = run_ego(Precision::Int8, &w8, dims, &tokens, ego);
        assert_bits(
            &got,
            &encoder_ego8(&w8, dims.heads, &tokens, dims.d, ego),
            "encoder ego",
            dims,
        );
        let w = set.view(false);
        let f32_out = run_ego(Precision::F32, &w, dims, &tokens, ego);
        let t64 = to64(&tokens);
        let full = encoder64(&w, dims.heads, &t64, dims.n, dims.d);
        let scale = (1.0 + encoder_score_scale(&w, dims.heads, &t64, dims.d, ego..ego + 1)) * full.kappa(ego..ego + 1);
        worst.check(
            rel_l2(&got, &f32_out, &full.mag[ego * dims.d..(ego + 1) * dims.d]),
            scale,
            dims,
            ego,
        );
    }
    worst.report();
}

// ---------------------------------------------------------------------------------------------
// Errors

/// The scratch sizes documented in `focus.rs` and `encoder.rs` (default capacities), and with
/// the `large-network` feature's MAX_EMBED = 128.
#[cfg(not(feature = "large-network"))]
const SCRATCH_BYTES: [usize; 3] = [1024, 3_328, 52_480];
#[cfg(feature = "large-network")]
const SCRATCH_BYTES: [usize; 3] = [1_536, 5_120, 87_040];

#[test]
fn scratch_sizes_are_as_documented() {
    let sizes = [
        size_of::<FocusScratch>(),
        size_of::<EncoderScratch>(),
        size_of::<FullLayerScratch>(),
    ];
    assert_eq!(sizes, SCRATCH_BYTES);
}

fn focus_err(
    p: Precision,
    w: &FocusWeights<'_>,
    tokens: &mut [f32],
    n: usize,
    d: usize,
    ego: usize,
    q: &mut [i8],
) -> Error {
    let before = tokens.to_vec();
    let err = focus(p, w, tokens, n, d, ego, &mut FocusScratch::new(), q).unwrap_err();
    assert_eq!(tokens, &before[..], "a failed call must not write");
    err
}

#[test]
fn focus_rejects_bad_input_with_typed_errors() {
    let mut rng = Rng(7);
    let d = 8;
    let set = FocusSet::random(&mut rng, d, 1.0);
    let w = set.view(false);
    let w8 = set.view(true);
    let mut tokens = random_tokens(&mut rng, MAX_TOKENS + 1, MAX_EMBED + 1, 1.0);
    let mut q = [0i8; MAX_FFN];
    let f = Precision::F32;

    assert_eq!(
        focus_err(f, &w, &mut tokens, 4, d, 4, &mut q),
        Error::ShapeMismatch {
            what: "ego token index (must be below the token count)",
            expected: 4,
            got: 4
        }
    );
    assert!(matches!(
        focus_err(f, &w, &mut tokens, 0, d, 0, &mut q),
        Error::ShapeMismatch {
            expected: 1,
            got: 0,
            ..
        }
    ));
    assert_eq!(
        focus_err(f, &w, &mut tokens, MAX_TOKENS + 1, d, 0, &mut q),
        Error::CapacityExceeded {
            what: "tokens",
            capacity: MAX_TOKENS
        }
    );
    let big = Mat::random(&mut rng, MAX_EMBED + 1, MAX_EMBED + 1, 1.0);
    let wbig = FocusWeights {
        wq: big.view(false),
        wk: big.view(false),
    };
    assert_eq!(
        focus_err(f, &wbig, &mut tokens, 2, MAX_EMBED + 1, 0, &mut q),
        Error::CapacityExceeded {
            what: "embedding width",
            capacity: MAX_EMBED
        }
    );
    assert!(matches!(
        focus_err(f, &w, &mut tokens, 2, 0, 0, &mut q),
        Error::InvalidConfig(_)
    ));
    assert_eq!(
        focus_err(f, &w, &mut tokens, 3, 4, 0, &mut q),
        Error::ShapeMismatch {
            what: "focus wq rows",
            expected: 4,
            got: 8
        }
    );
    let wide = Mat::random(&mut rng, d, d + 1, 1.0);
    let wbad = FocusWeights {
        wq: w.wq,
        wk: wide.view(false),
    };
    assert_eq!(
        focus_err(f, &wbad, &mut tokens, 3, d, 0, &mut q),
        Error::ShapeMismatch {
            what: "focus wk columns",
            expected: d,
            got: d + 1
        }
    );
    assert_eq!(
        focus_err(Precision::Int8, &w, &mut tokens, 3, d, 0, &mut q),
        Error::NotQuantized("focus wq")
    );
    let mixed = FocusWeights { wq: w8.wq, wk: w.wk };
    assert_eq!(
        focus_err(Precision::Int8, &mixed, &mut tokens, 3, d, 0, &mut q),
        Error::NotQuantized("focus wk")
    );
    assert_eq!(
        focus_err(Precision::Int8, &w8, &mut tokens, 3, d, 0, &mut q[..d - 1]),
        Error::BufferTooSmall { needed: d, got: d - 1 }
    );
    assert_eq!(
        focus_err(f, &w, &mut tokens[..3 * d - 1], 3, d, 0, &mut q),
        Error::BufferTooSmall {
            needed: 3 * d,
            got: 3 * d - 1
        }
    );
    // f32 needs no int8 buffer.
    focus(f, &w, &mut tokens, 3, d, 0, &mut FocusScratch::new(), &mut []).unwrap();
}

/// Runs both encoder forms on the same bad input: they must fail alike, without writing.
#[allow(clippy::too_many_arguments)]
fn encoder_errs(
    p: Precision,
    w: &EncoderWeights<'_>,
    heads: usize,
    tokens: &mut [f32],
    n: usize,
    d: usize,
    q: &mut [i8],
) -> Error {
    let before = tokens.to_vec();
    let mut full_scratch = Box::new(FullLayerScratch::new());
    let full = encoder_layer(p, w, heads, tokens, n, d, &mut full_scratch, q).unwrap_err();
    assert_eq!(tokens, &before[..], "a failed call must not write");
    let mut out = vec![0.0; d];
    let mut scratch = Box::new(EncoderScratch::new());
    let ego = encoder_layer_ego(p, w, heads, tokens, n, d, 0, &mut out, &mut scratch, q).unwrap_err();
    assert_eq!(tokens, &before[..], "a failed call must not write");
    assert_eq!(full, ego);
    full
}

#[test]
fn encoder_rejects_bad_input_with_typed_errors() {
    let mut rng = Rng(11);
    let (d, ffn) = (16, 24);
    let set = EncoderSet::random(&mut rng, d, ffn, 1.0);
    let w = set.view(false);
    let w8 = set.view(true);
    let mut tokens = random_tokens(&mut rng, MAX_TOKENS + 1, MAX_EMBED, 1.0);
    let mut q = [0i8; MAX_FFN];
    let f = Precision::F32;

    assert!(matches!(
        encoder_errs(f, &w, 4, &mut tokens, 0, d, &mut q),
        Error::ShapeMismatch {
            expected: 1,
            got: 0,
            ..
        }
    ));
    assert_eq!(
        encoder_errs(f, &w, 4, &mut tokens, MAX_TOKENS + 1, d, &mut q),
        Error::CapacityExceeded {
            what: "tokens",
            capacity: MAX_TOKENS
        }
    );
    assert!(matches!(
        encoder_errs(f, &w, 0, &mut tokens, 3, d, &mut q),
        Error::InvalidConfig(_)
    ));
    assert!(matches!(
        encoder_errs(f, &w, 3, &mut tokens, 3, d, &mut q),
        Error::InvalidConfig(_)
    ));
    let wide = EncoderSet::random(&mut rng, MAX_EMBED, ffn, 1.0);
    assert_eq!(
        encoder_errs(f, &wide.view(false), 2, &mut tokens, 3, MAX_EMBED, &mut q),
        Error::CapacityExceeded {
            what: "head width",
            capacity: MAX_HEAD_DIM
        }
    );
    assert_eq!(
        encoder_errs(f, &w, 2, &mut tokens, 3, 8, &mut q),
        Error::ShapeMismatch {
            what: "encoder wq rows",
            expected: 8,
            got: d
        }
    );
    let odd = Mat::random(&mut rng, d, d + 1, 1.0);
    let short_ffn2 = Mat::random(&mut rng, d, ffn - 1, 1.0);
    let short_bias = Vect::random(&mut rng, d - 1, 0.0, 1.0);
    let big_ffn = Mat::random(&mut rng, MAX_FFN + 1, d, 1.0);
    let cases: [(EncoderWeights<'_>, Error); 5] = [
        (
            EncoderWeights {
                wo: odd.view(false),
                ..w
            },
            Error::ShapeMismatch {
                what: "encoder wo columns",
                expected: d,
                got: d + 1,
            },
        ),
        (
            EncoderWeights {
                ffn2: short_ffn2.view(false),
                ..w
            },
            Error::ShapeMismatch {
                what: "encoder ffn2 columns (ffn1 rows)",
                expected: ffn,
                got: ffn - 1,
            },
        ),
        (
            EncoderWeights {
                bv: short_bias.view(),
                ..w
            },
            Error::ShapeMismatch {
                what: "encoder bv",
                expected: d,
                got: d - 1,
            },
        ),
        (
            EncoderWeights {
                ffn1: big_ffn.view(false),
                ..w
            },
            Error::CapacityExceeded {
                what: "feed-forward width",
                capacity: MAX_FFN,
            },
        ),
        (
            EncoderWeights {
                ln2_gain: short_bias.view(),
                ..w
            },
            Error::ShapeMismatch {
                what: "encoder ln2 gain",
                expected: d,
                got: d - 1,
            },
        ),
    ];
    for (bad, want) in cases {
        assert_eq!(encoder_errs(f, &bad, 4, &mut tokens, 3, d, &mut q), want);
    }
    assert_eq!(
        encoder_errs(Precision::Int8, &w, 4, &mut tokens, 3, d, &mut q),
        Error::NotQuantized("encoder wq")
    );
    let mixed = EncoderWeights { ffn2: w.ffn2, ..w8 };
    assert_eq!(
        encoder_errs(Precision::Int8, &mixed, 4, &mut tokens, 3, d, &mut q),
        Error::NotQuantized("encoder ffn2")
    );
    assert_eq!(
        encoder_errs(Precision::Int8, &w8, 4, &mut tokens, 3, d, &mut q[..ffn - 1]),
        Error::BufferTooSmall {
            needed: ffn,
            got: ffn - 1
        }
    );
    assert_eq!(
        encoder_errs(f, &w, 4, &mut tokens[..3 * d - 1], 3, d, &mut q),
        Error::BufferTooSmall {
            needed: 3 * d,
            got: 3 * d - 1
        }
    );

    // The ego form's own checks.
    let mut scratch = Box::new(EncoderScratch::new());
    let before = tokens.clone();
    let mut out = vec![0.0; d];
    assert_eq!(
        encoder_layer_ego(f, &w, 4, &mut tokens, 3, d, 3, &mut out, &mut scratch, &mut q),
        Err(Error::ShapeMismatch {
            what: "ego token index (must be below the token count)",
            expected: 3,
            got: 3
        })
    );
    let mut short_out = vec![0.0; d - 1];
    assert_eq!(
        encoder_layer_ego(f, &w, 4, &mut tokens, 3, d, 0, &mut short_out, &mut scratch, &mut q),
        Err(Error::ShapeMismatch {
            what: "encoder ego output",
            expected: d,
            got: d - 1
        })
    );
    assert_eq!(tokens, before, "a failed call must not write");
    // f32 needs no int8 buffer.
    encoder_layer(f, &w, 4, &mut tokens, 3, d, &mut FullLayerScratch::new(), &mut []).unwrap();
    encoder_layer_ego(f, &w, 4, &mut tokens, 3, d, 0, &mut out, &mut scratch, &mut []).unwrap();
}
