//! The layers of `alpha_core::nn` against naive references written here: f64 for the f32
//! forms (within the documented error bounds, computed per case), an integer reference for the
//! int8 forms (bit-exact), and the int8 forms against the f32 forms (within the documented
//! quantization bounds). Shapes and values are random, fresh each run: the seed comes from the
//! clock and is printed on failure; `ALPHA_NN_SEED=<seed>` replays a run.
//!
//! Notation of the tolerances: `u = 2⁻²⁴` (f32 unit roundoff), `γ(k) = k·u / (1 − k·u)`.

// The references index by hand on purpose: they mirror the formulas, not the library's loops.
#![allow(clippy::needless_range_loop)]

mod common;

use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};

use alpha_core::Error;
use alpha_core::capacity::{MAX_CNN_CHANNELS, MAX_EMBED};
use alpha_core::nn::conv::{ConvShape, MAX_CONV_PATCH, conv2d, max_pool2};
use alpha_core::nn::linear::{MAX_INT8_INPUT, linear, linear_rows, linear_rows_quantized, linear_transposed_rows};
use alpha_core::nn::lstm::lstm_cell;
use alpha_core::nn::math;
use alpha_core::nn::norm::{LAYER_NORM_EPS, layer_norm, layer_norm_in_place, relu, softmax};
use alpha_core::nn::quant::quantize;
use alpha_core::nn::{Matrix, Precision, Vector};
use common::{Rng, le_bytes};

const U: f64 = 1.0 / 16_777_216.0;

fn gamma(k: usize) -> f64 {
    let ku = k as f64 * U;
    ku / (1.0 - ku)
}

// ---------------------------------------------------------------------------------------------
// Random cases

/// The random values of the layer tests, on the shared generator.
impl Rng {
    fn chance(&mut self, p: f64) -> bool {
        self.unit_f64() < p
    }

    /// A magnitude, log-uniform in [10⁻³, 10³].
    fn magnitude(&mut self) -> f32 {
        10f64.powf(self.unit_f64() * 6.0 - 3.0) as f32
    }

    /// `n` values uniform in `[−scale, scale]`, a few of them exact zeros.
    fn values(&mut self, n: usize, scale: f32) -> Vec<f32> {
        (0..n)
            .map(|_| {
                if self.chance(0.05) {
                    0.0
                } else {
                    ((self.unit_f64() * 2.0 - 1.0) * f64::from(scale)) as f32
                }
            })
            .collect()
    }

    /// `n` values at a random magnitude.
    fn vector(&mut self, n: usize) -> Vec<f32> {
        let m = self.magnitude();
        self.values(n, m)
    }

    fn int8(&mut self) -> i8 {
        self.next_u64() as u8 as i8
    }
}

/// The seed of this run: `ALPHA_NN_SEED`, else the clock.
fn run_seed() -> u64 {
    if let Ok(s) = std::env::var("ALPHA_NN_SEED") {
        return s.trim().parse().expect("ALPHA_NN_SEED must be a u64");
    }
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap();
    t.as_nanos() as u64 ^ u64::from(std::process::id()).rotate_left(32)
}

/// Runs `cases` random cases of `body`; on a failure prints the test, the case and the seed.
fn check(name: &str, cases: usize, mut body: impl FnMut(&mut Rng)) {
    let seed = run_seed();
    let mut name_hash = Rng(name.bytes().fold(0u64, |h, b| h.rotate_left(8) ^ u64::from(b)));
    let base = seed ^ name_hash.next_u64();
    for case in 0..cases {
        let mut rng = Rng(base.wrapping_add((case as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)));
        if let Err(e) = catch_unwind(AssertUnwindSafe(|| body(&mut rng))) {
            eprintln!("{name}: failed at case {case}; replay with ALPHA_NN_SEED={seed}");
            resume_unwind(e);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Weights as a blob holds them

/// An f32 matrix `[rows, cols]` and its bytes.
struct MatF32 {
    rows: usize,
    cols: usize,
    w: Vec<f32>,
    bytes: Vec<u8>,
}

impl MatF32 {
    fn new(rows: usize, cols: usize, w: Vec<f32>) -> Self {
        assert_eq!(w.len(), rows * cols);
        let bytes = le_bytes(&w);
        MatF32 { rows, cols, w, bytes }
    }

    fn random(rng: &mut Rng, rows: usize, cols: usize) -> Self {
        let w = rng.vector(rows * cols);
        MatF32::new(rows, cols, w)
    }

    fn view(&self) -> Matrix<'_> {
        Matrix::new_f32(self.rows, self.cols, &self.bytes).unwrap()
    }

    fn at(&self, r: usize, c: usize) -> f32 {
        self.w[r * self.cols + c]
    }

    /// Quantized per row by the reference quantizer (as the trainer does).
    fn quantized(&self) -> MatI8 {
        let mut q = Vec::new();
        let mut s = Vec::new();
        for row in self.w.chunks(self.cols.max(1)).take(self.rows) {
            let (qr, sr) = ref_quantize(row);
            q.extend(qr);
            s.push(sr);
        }
        if self.cols == 0 {
            s = vec![0.0; self.rows];
        }
        MatI8::new(self.rows, self.cols, q, s)
    }
}

/// An int8 matrix: values, per-row scales and their bytes.
struct MatI8 {
    rows: usize,
    cols: usize,
    q: Vec<i8>,
    s: Vec<f32>,
    data: Vec<u8>,
    scales: Vec<u8>,
}

impl MatI8 {
    fn new(rows: usize, cols: usize, q: Vec<i8>, s: Vec<f32>) -> Self {
        assert_eq!(q.len(), rows * cols);
        assert_eq!(s.len(), rows);
        let data = q.iter().map(|&v| v as u8).collect();
        let scales = le_bytes(&s);
        MatI8 {
            rows,
            cols,
            q,
            s,
            data,
            scales,
        }
    }

    /// Any int8 values (−128 included) and positive scales.
    fn random(rng: &mut Rng, rows: usize, cols: usize) -> Self {
        let q = (0..rows * cols).map(|_| rng.int8()).collect();
        let s = (0..rows).map(|_| rng.magnitude() / 127.0).collect();
        MatI8::new(rows, cols, q, s)
    }

    fn view(&self) -> Matrix<'_> {
        Matrix::new_int8(self.rows, self.cols, &self.data, &self.scales).unwrap()
    }

    fn q_at(&self, r: usize, c: usize) -> i8 {
        self.q[r * self.cols + c]
    }

    /// The dequantized weight as the f32 path uses it: one f32 product.
    fn deq(&self, r: usize, c: usize) -> f32 {
        f32::from(self.q_at(r, c)) * self.s[r]
    }

    /// The dequantized matrix as f32 storage.
    fn dequantized(&self) -> MatF32 {
        let w = (0..self.rows * self.cols)
            .map(|i| self.deq(i / self.cols, i % self.cols))
            .collect();
        MatF32::new(self.rows, self.cols, w)
    }
}

fn view_vec(bytes: &[u8]) -> Vector<'_> {
    Vector::new(bytes.len() / 4, bytes).unwrap()
}

// ---------------------------------------------------------------------------------------------
// References

/// The documented quantizer, written independently: f64 rounding (halves away from zero) of
/// the f32 product `x · (127 / amax)`.
fn ref_quantize(x: &[f32]) -> (Vec<i8>, f32) {
    if x.iter().any(|v| !v.is_finite()) {
        return (vec![0; x.len()], f32::NAN);
    }
    let amax = x.iter().fold(0.0f32, |m, v| if v.abs() > m { v.abs() } else { m });
    let inv = 127.0f32 / amax;
    if amax == 0.0 || inv.is_infinite() {
        return (vec![0; x.len()], 0.0);
    }
    let q = x
        .iter()
        .map(|&v| f64::from(v * inv).round().clamp(-127.0, 127.0) as i8)
        .collect();
    (q, amax / 127.0)
}

/// The documented int8 output formula.
fn int8_out(acc: i64, sw: f32, sx: f32, b: Option<f32>) -> f32 {
    assert!(acc.abs() < 1 << 31);
    let v = acc as f32 * (sw * sx);
    match b {
        Some(b) => v + b,
        None => v,
    }
}

/// f64 dot product and `Σ|wᵢxᵢ|`.
fn dot64(w: impl Iterator<Item = f32>, x: &[f32]) -> (f64, f64) {
    w.zip(x).fold((0.0, 0.0), |(s, a), (w, &x)| {
        let p = f64::from(w) * f64::from(x);
        (s + p, a + p.abs())
    })
}

fn l1(v: impl Iterator<Item = f32>) -> f64 {
    v.map(|x| f64::from(x).abs()).sum()
}

/// `Σ (|wᵢ| + s_w/2)(|xᵢ| + s_x/2)`: bounds both `Σ|wᵢxᵢ|` and the int8 form's `Σ|q_w s_w q_x s_x|`.
fn padded_mag(w: &[f32], sw: f32, x: &[f32], sx: f32) -> f64 {
    let (sw, sx) = (f64::from(sw), f64::from(sx));
    w.iter()
        .zip(x)
        .map(|(&w, &x)| (f64::from(w).abs() + sw / 2.0) * (f64::from(x).abs() + sx / 2.0))
        .sum()
}

/// The documented int8-vs-f32 bound of one output: original weights `w` (quantized with scale
/// `sw`), input `x` (scale `sx`), bias `b`; the f32 form's own rounding included.
fn int8_bound(w: &[f32], sw: f32, x: &[f32], sx: f32, b: f32) -> f64 {
    let (sw, sx, b) = (f64::from(sw), f64::from(sx), f64::from(b).abs());
    let n = w.len() as f64;
    let main = sw / 2.0 * l1(x.iter().copied()) + sx / 2.0 * l1(w.iter().copied()) + n * sw * sx / 4.0;
    let padded = padded_mag(w, sw as f32, x, sx as f32);
    let (_, abs) = dot64(w.iter().copied(), x);
    main + 12.0 * U * (padded + b) + gamma(w.len() + 1) * (abs + b)
}

/// Asserts `|got − want| ≤ tol` with context.
fn close(what: &str, i: usize, got: f32, want: f64, tol: f64) {
    let err = (f64::from(got) - want).abs();
    assert!(
        err <= tol,
        "{what}[{i}]: got {got:e}, want {want:e}, error {err:e} > tolerance {tol:e}"
    );
}

/// Bit-exact equality of two f32 slices (NaN equal to NaN).
fn same_bits(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan()),
            "{what}[{i}]: got {g:e} ({:#010x}), want {w:e} ({:#010x})",
            g.to_bits(),
            w.to_bits()
        );
    }
}

// ---------------------------------------------------------------------------------------------
// quantize

#[test]
fn quantize_matches_reference_and_bound() {
    check("quantize", 500, |rng| {
        let n = rng.int(0, 300);
        let x = if rng.chance(0.25) {
            // amax = 127 makes 127/amax = 1 exactly: x.5 values are exact ties.
            let mut x: Vec<f32> = (0..n).map(|_| rng.int(0, 254) as f32 - 127.0 + 0.5).collect();
            if let Some(v) = x.first_mut() {
                *v = 127.0;
            }
            x
        } else {
            rng.vector(n)
        };
        let mut q = vec![99i8; n + 3];
        let s = quantize(&x, &mut q).unwrap();
        let (want_q, want_s) = ref_quantize(&x);
        assert_eq!(&q[..n], &want_q[..]);
        assert_eq!(&q[n..], &[99, 99, 99], "q past x.len() must stay untouched");
        assert_eq!(s.to_bits(), want_s.to_bits());
        // |x − q·s| ≤ s/2 + γ₃|x|, q·s exact in f64.
        for (i, (&xi, &qi)) in x.iter().zip(&q).enumerate() {
            let tol = f64::from(s) / 2.0 + gamma(3) * f64::from(xi).abs();
            close("dequantized", i, xi, f64::from(qi) * f64::from(s), tol);
        }
        if let Some(m) = x.iter().map(|v| v.abs()).reduce(f32::max).filter(|&m| m > 0.0) {
            let top = x.iter().position(|v| v.abs() == m).unwrap();
            assert_eq!(q[top].unsigned_abs(), 127);
        }
    });
}

#[test]
fn quantize_ties_round_away_from_zero() {
    let x = [127.0, 0.5, -0.5, 1.5, -2.5, 126.5, -126.5, 0.49999997];
    let mut q = [0i8; 8];
    let s = quantize(&x, &mut q).unwrap();
    assert_eq!(s, 1.0);
    let want: Vec<i8> = x.iter().map(|&v| f64::from(v).round() as i8).collect();
    assert_eq!(q.to_vec(), want);
}

#[test]
fn quantize_special_inputs() {
    let mut q = [5i8; 4];
    assert_eq!(quantize(&[], &mut q).unwrap(), 0.0);
    assert_eq!(q, [5; 4]);
    assert_eq!(quantize(&[0.0, -0.0, 0.0], &mut q).unwrap(), 0.0);
    assert_eq!(q, [0, 0, 0, 5]);
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut q = [5i8; 3];
        let s = quantize(&[1.0, bad, 2.0], &mut q).unwrap();
        assert!(s.is_nan(), "{bad}: scale {s}");
        assert_eq!(q, [0; 3]);
    }
    // 127 / amax overflows: treated as zero.
    let mut q = [5i8; 2];
    assert_eq!(quantize(&[1e-38, -2e-39], &mut q).unwrap(), 0.0);
    assert_eq!(q, [0, 0]);
    assert_eq!(
        quantize(&[1.0, 2.0, 3.0], &mut [0i8; 2]),
        Err(Error::BufferTooSmall { needed: 3, got: 2 })
    );
}

// ---------------------------------------------------------------------------------------------
// linear

/// Runs `linear_rows` (or `linear` for the full range) and returns y.
fn run_linear(
    p: Precision,
    w: &Matrix<'_>,
    rows: Range<usize>,
    bias: Option<&Vector<'_>>,
    x: &[f32],
) -> Result<Vec<f32>, Error> {
    let mut y = vec![f32::NAN; rows.len()];
    let mut q = vec![0i8; x.len()];
    if rows == (0..w.rows()) {
        linear(p, w, bias, x, &mut y, &mut q)?;
    } else {
        linear_rows(p, w, rows, bias, x, &mut y, &mut q)?;
    }
    Ok(y)
}

/// A random row range of `0..rows` (often the whole of it).
fn row_range(rng: &mut Rng, rows: usize) -> Range<usize> {
    if rng.chance(0.5) {
        return 0..rows;
    }
    let a = rng.int(0, rows);
    a..rng.int(a, rows)
}

#[test]
fn linear_f32_matches_f64() {
    check("linear_f32", 300, |rng| {
        let (rows, cols) = (rng.int(0, 40), rng.int(0, 150));
        let m = MatF32::random(rng, rows, cols);
        let x = rng.vector(cols);
        let b = rng.vector(rows);
        let bb = le_bytes(&b);
        let with_bias = rng.chance(0.7);
        let bias = with_bias.then(|| view_vec(&bb));
        let range = row_range(rng, rows);
        let y = run_linear(Precision::F32, &m.view(), range.clone(), bias.as_ref(), &x).unwrap();
        for (k, o) in range.enumerate() {
            let (dot, abs) = dot64((0..cols).map(|c| m.at(o, c)), &x);
            let bo = if with_bias { f64::from(b[o]) } else { 0.0 };
            // γ(n+1): n rounded products summed by a tree of depth ≤ n, plus the bias.
            close("linear", k, y[k], dot + bo, gamma(cols + 1) * (abs + bo.abs()));
        }
    });
}

#[test]
fn linear_f32_on_int8_storage_is_the_dequantized_f32() {
    check("linear_deq", 200, |rng| {
        let (rows, cols) = (rng.int(1, 30), rng.int(0, 100));
        let m = MatI8::random(rng, rows, cols);
        let d = m.dequantized();
        let x = rng.vector(cols);
        let bb = le_bytes(&rng.vector(rows));
        let bias = view_vec(&bb);
        let range = row_range(rng, rows);
        let got = run_linear(Precision::F32, &m.view(), range.clone(), Some(&bias), &x).unwrap();
        let want = run_linear(Precision::F32, &d.view(), range, Some(&bias), &x).unwrap();
        same_bits("linear f32 on int8", &got, &want);
        // and the transposed product
        let range = row_range(rng, rows);
        let xt = rng.vector(range.len());
        let mut got = vec![0.0; cols];
        let mut want = vec![0.0; cols];
        linear_transposed_rows(Precision::F32, &m.view(), range.clone(), &xt, &mut got, &mut []).unwrap();
        linear_transposed_rows(Precision::F32, &d.view(), range, &xt, &mut want, &mut []).unwrap();
        same_bits("transposed f32 on int8", &got, &want);
    });
}

#[test]
fn linear_int8_is_bit_exact() {
    check("linear_int8_exact", 300, |rng| {
        let (rows, cols) = (rng.int(0, 40), rng.int(0, 300));
        let m = MatI8::random(rng, rows, cols);
        let x = rng.vector(cols);
        let b = rng.vector(rows);
        let bb = le_bytes(&b);
        let with_bias = rng.chance(0.7);
        let bias = with_bias.then(|| view_vec(&bb));
        let range = row_range(rng, rows);
        let y = run_linear(Precision::Int8, &m.view(), range.clone(), bias.as_ref(), &x).unwrap();
        let (qx, sx) = ref_quantize(&x);
        let want: Vec<f32> = range
            .clone()
            .map(|o| {
                let acc: i64 = (0..cols).map(|c| i64::from(m.q_at(o, c)) * i64::from(qx[c])).sum();
                int8_out(acc, m.s[o], sx, with_bias.then(|| b[o]))
            })
            .collect();
        same_bits("linear int8", &y, &want);
        let mut y2 = vec![0.0; range.len()];
        linear_rows_quantized(&m.view(), range, bias.as_ref(), &qx, sx, &mut y2).unwrap();
        same_bits("linear_rows_quantized", &y2, &want);
    });
}

#[test]
fn linear_int8_within_bound_of_f32() {
    check("linear_int8_bound", 300, |rng| {
        let (rows, cols) = (rng.int(1, 40), rng.int(0, 200));
        let m = MatF32::random(rng, rows, cols);
        let mq = m.quantized();
        let x = rng.vector(cols);
        let b = rng.vector(rows);
        let bb = le_bytes(&b);
        let bias = view_vec(&bb);
        let y8 = run_linear(Precision::Int8, &mq.view(), 0..rows, Some(&bias), &x).unwrap();
        let y = run_linear(Precision::F32, &m.view(), 0..rows, Some(&bias), &x).unwrap();
        let (_, sx) = ref_quantize(&x);
        for o in 0..rows {
            let w = &m.w[o * cols..(o + 1) * cols];
            let tol = int8_bound(w, mq.s[o], &x, sx, b[o]);
            close("linear int8 vs f32", o, y8[o], f64::from(y[o]), tol);
        }
    });
}

#[test]
fn linear_int8_accumulator_limit() {
    // The largest accepted input, every product at its extreme: −128 · 127.
    let n = MAX_INT8_INPUT;
    let m = MatI8::new(1, n, vec![-128; n], vec![1.0]);
    let x = vec![1.0f32; n];
    let y = run_linear(Precision::Int8, &m.view(), 0..1, None, &x).unwrap();
    let acc = -128i64 * 127 * n as i64;
    assert_eq!(y[0], acc as f32 * (1.0 / 127.0));
    let n = MAX_INT8_INPUT + 1;
    let m = MatI8::new(1, n, vec![1; n], vec![1.0]);
    let e = run_linear(Precision::Int8, &m.view(), 0..1, None, &vec![1.0; n]);
    assert!(matches!(e, Err(Error::CapacityExceeded { .. })), "{e:?}");
}

#[test]
fn linear_int8_non_finite_input_gives_nan() {
    let m = MatI8::new(2, 3, vec![1, 2, 3, 4, 5, 6], vec![0.5, 0.25]);
    for bad in [f32::NAN, f32::INFINITY] {
        let y = run_linear(Precision::Int8, &m.view(), 0..2, None, &[1.0, bad, 0.0]).unwrap();
        assert!(y.iter().all(|v| v.is_nan()), "{y:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// transposed product

#[test]
fn transposed_f32_matches_f64() {
    check("transposed_f32", 300, |rng| {
        let (rows, cols) = (rng.int(0, 80), rng.int(0, 80));
        let m = MatF32::random(rng, rows, cols);
        let range = row_range(rng, rows);
        let x = rng.vector(range.len());
        let mut y = vec![f32::NAN; cols];
        linear_transposed_rows(Precision::F32, &m.view(), range.clone(), &x, &mut y, &mut []).unwrap();
        for c in 0..cols {
            let (dot, abs) = dot64(range.clone().map(|k| m.at(k, c)), &x);
            close("transposed", c, y[c], dot, gamma(range.len()) * abs);
        }
    });
}

#[test]
fn transposed_int8_bit_exact_and_bounded() {
    check("transposed_int8", 300, |rng| {
        let (rows, cols) = (rng.int(0, 2 * MAX_EMBED), rng.int(0, MAX_EMBED));
        let m = MatI8::random(rng, rows, cols);
        let a = rng.int(0, rows);
        let range = a..rng.int(a, rows.min(a + MAX_EMBED));
        let x = rng.vector(range.len());
        let mut y = vec![f32::NAN; cols];
        let mut q = vec![0i8; x.len()];
        linear_transposed_rows(Precision::Int8, &m.view(), range.clone(), &x, &mut y, &mut q).unwrap();
        // Integer reference.
        let p: Vec<f32> = range.clone().zip(&x).map(|(k, &xk)| m.s[k] * xk).collect();
        let (qp, sp) = ref_quantize(&p);
        let want: Vec<f32> = (0..cols)
            .map(|c| {
                let acc: i64 = range
                    .clone()
                    .zip(&qp)
                    .map(|(k, &qk)| i64::from(m.q_at(k, c)) * i64::from(qk))
                    .sum();
                acc as f32 * sp
            })
            .collect();
        same_bits("transposed int8", &y, &want);
        // Against the f32 form on the same (dequantized) weights.
        let mut yf = vec![0.0; cols];
        linear_transposed_rows(Precision::F32, &m.view(), range.clone(), &x, &mut yf, &mut []).unwrap();
        let sp = f64::from(sp);
        for c in 0..cols {
            let qabs: f64 = range.clone().map(|k| f64::from(m.q_at(k, c)).abs()).sum();
            let round: f64 = range
                .clone()
                .zip(&p)
                .map(|(k, &pk)| f64::from(m.q_at(k, c)).abs() * (f64::from(pk).abs() + sp / 2.0))
                .sum();
            let (_, abs) = dot64(range.clone().map(|k| m.deq(k, c)), &x);
            let tol = sp / 2.0 * qabs + 8.0 * U * round + gamma(range.len() + 1) * abs;
            close("transposed int8 vs f32", c, y[c], f64::from(yf[c]), tol);
        }
    });
}

// ---------------------------------------------------------------------------------------------
// conv2d and max_pool2

/// The f64 convolution and `Σ|w·x|` per output.
fn conv_ref(w: impl Fn(usize, usize) -> f32, b: &[f32], s: &ConvShape, x: &[f32]) -> Vec<(f64, f64)> {
    let (oh, ow, k) = (s.out_height(), s.out_width(), s.kernel);
    let mut out = Vec::new();
    for o in 0..s.out_channels {
        for r in 0..oh {
            for c in 0..ow {
                let (mut sum, mut abs) = (f64::from(b[o]), f64::from(b[o]).abs());
                for ic in 0..s.in_channels {
                    for kr in 0..k {
                        for kc in 0..k {
                            let ir = (r + kr) as isize - s.padding as isize;
                            let icol = (c + kc) as isize - s.padding as isize;
                            if ir < 0 || icol < 0 || ir >= s.height as isize || icol >= s.width as isize {
                                continue;
                            }
                            let xv = x[ic * s.height * s.width + ir as usize * s.width + icol as usize];
                            let p = f64::from(w(o, ic * k * k + kr * k + kc)) * f64::from(xv);
                            sum += p;
                            abs += p.abs();
                        }
                    }
                }
                out.push((sum, abs));
            }
        }
    }
    out
}

/// The patch of output position `(r, c)`, zeros where padded (as the reference quantized conv
/// sees it).
fn patch_of<T: Copy>(s: &ConvShape, x: &[T], zero: T, r: usize, c: usize) -> Vec<T> {
    let k = s.kernel;
    let mut p = Vec::new();
    for ic in 0..s.in_channels {
        for kr in 0..k {
            for kc in 0..k {
                let ir = (r + kr) as isize - s.padding as isize;
                let icol = (c + kc) as isize - s.padding as isize;
                let inside = ir >= 0 && icol >= 0 && ir < s.height as isize && icol < s.width as isize;
                p.push(if inside {
                    x[ic * s.height * s.width + ir as usize * s.width + icol as usize]
                } else {
                    zero
                });
            }
        }
    }
    p
}

/// A random shape: the network's (3×3 pad 1 on 9×9 and 4×4, 2×2 pad 0 on 2×2) or any other.
fn conv_shape(rng: &mut Rng) -> ConvShape {
    let (height, width, kernel, padding) = match rng.int(0, 3) {
        0 => (9, 9, 3, 1),
        1 => (4, 4, 3, 1),
        2 => (2, 2, 2, 0),
        _ => loop {
            let (h, w, k, p) = (rng.int(1, 10), rng.int(1, 10), rng.int(1, 3), rng.int(0, 2));
            if h + 2 * p >= k && w + 2 * p >= k {
                break (h, w, k, p);
            }
        },
    };
    let max_in = (MAX_CONV_PATCH / (kernel * kernel)).min(MAX_CNN_CHANNELS);
    let max_in = if rng.chance(0.3) { max_in } else { 6 };
    let max_out = if rng.chance(0.3) { MAX_CNN_CHANNELS } else { 6 };
    ConvShape {
        in_channels: rng.int(1, max_in),
        out_channels: rng.int(1, max_out),
        height,
        width,
        kernel,
        padding,
    }
}

fn run_conv(p: Precision, w: &Matrix<'_>, b: &[u8], s: &ConvShape, x: &[f32]) -> Result<Vec<f32>, Error> {
    let mut y = vec![f32::NAN; s.out_channels * s.out_height() * s.out_width()];
    let mut q = vec![0i8; x.len()];
    conv2d(p, w, &view_vec(b), s, x, &mut y, &mut q)?;
    Ok(y)
}

#[test]
fn conv2d_f32_matches_f64() {
    check("conv_f32", 150, |rng| {
        let s = conv_shape(rng);
        let m = MatF32::random(rng, s.out_channels, s.patch_len());
        let x = rng.vector(s.in_channels * s.height * s.width);
        let b = rng.vector(s.out_channels);
        let y = run_conv(Precision::F32, &m.view(), &le_bytes(&b), &s, &x).unwrap();
        let want = conv_ref(|o, c| m.at(o, c), &b, &s, &x);
        assert_eq!(y.len(), want.len());
        for (i, (&got, &(v, abs))) in y.iter().zip(&want).enumerate() {
            // As linear: γ(n+1) over the products and the bias.
            close("conv", i, got, v, gamma(s.patch_len() + 1) * abs);
        }
        // f32 on int8 storage: the dequantized f32, bit for bit.
        let mq = MatI8::random(rng, s.out_channels, s.patch_len());
        let got = run_conv(Precision::F32, &mq.view(), &le_bytes(&b), &s, &x).unwrap();
        let want = run_conv(Precision::F32, &mq.dequantized().view(), &le_bytes(&b), &s, &x).unwrap();
        same_bits("conv f32 on int8", &got, &want);
    });
}

#[test]
fn conv2d_int8_bit_exact_and_bounded() {
    check("conv_int8", 150, |rng| {
        let s = conv_shape(rng);
        let (oh, ow) = (s.out_height(), s.out_width());
        let m = MatF32::random(rng, s.out_channels, s.patch_len());
        let mq = m.quantized();
        let x = rng.vector(s.in_channels * s.height * s.width);
        let b = rng.vector(s.out_channels);
        let bb = le_bytes(&b);
        let y8 = run_conv(Precision::Int8, &mq.view(), &bb, &s, &x).unwrap();
        let yf = run_conv(Precision::F32, &m.view(), &bb, &s, &x).unwrap();
        let (qx, sx) = ref_quantize(&x);
        for o in 0..s.out_channels {
            let w = &m.w[o * s.patch_len()..(o + 1) * s.patch_len()];
            for r in 0..oh {
                for c in 0..ow {
                    let i = (o * oh + r) * ow + c;
                    let qp = patch_of(&s, &qx, 0, r, c);
                    let acc: i64 = qp
                        .iter()
                        .enumerate()
                        .map(|(j, &v)| i64::from(mq.q_at(o, j)) * i64::from(v))
                        .sum();
                    let want = int8_out(acc, mq.s[o], sx, Some(b[o]));
                    same_bits("conv int8", &[y8[i]], &[want]);
                    let patch = patch_of(&s, &x, 0.0, r, c);
                    let tol = int8_bound(w, mq.s[o], &patch, sx, b[o]);
                    close("conv int8 vs f32", i, y8[i], f64::from(yf[i]), tol);
                }
            }
        }
    });
}

#[test]
fn max_pool2_matches_reference() {
    check("max_pool2", 200, |rng| {
        let (ch, h, w) = (rng.int(0, 6), rng.int(0, 11), rng.int(0, 11));
        let x = rng.vector(ch * h * w);
        let (oh, ow) = (h / 2, w / 2);
        let mut y = vec![f32::NAN; ch * oh * ow];
        max_pool2(ch, h, w, &x, &mut y).unwrap();
        for c in 0..ch {
            for r in 0..oh {
                for col in 0..ow {
                    let at = |dr: usize, dc: usize| f64::from(x[c * h * w + (2 * r + dr) * w + 2 * col + dc]);
                    let want = at(0, 0).max(at(0, 1)).max(at(1, 0)).max(at(1, 1));
                    close(
                        "max_pool2",
                        (c * oh + r) * ow + col,
                        y[(c * oh + r) * ow + col],
                        want,
                        0.0,
                    );
                }
            }
        }
    });
    // The network's sizes, and NaN propagation.
    let mut y = [0.0; 16];
    max_pool2(1, 9, 9, &[1.0; 81], &mut y).unwrap();
    for at in [0, 1, 4, 5] {
        let mut y = [0.0; 4];
        let mut x = [0.0f32; 16];
        x[at] = f32::NAN;
        max_pool2(1, 4, 4, &x, &mut y).unwrap();
        assert!(y[0].is_nan() && y[1..].iter().all(|&v| v == 0.0), "NaN at {at}: {y:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// LayerNorm, softmax, ReLU

#[test]
fn layer_norm_matches_f64() {
    check("layer_norm", 400, |rng| {
        let n = rng.int(1, 200);
        let offset = if rng.chance(0.3) { rng.magnitude() * 10.0 } else { 0.0 };
        let x: Vec<f32> = rng.vector(n).iter().map(|v| v + offset).collect();
        let g = rng.values(n, 2.0);
        let b = rng.values(n, 2.0);
        let (gb, bb) = (le_bytes(&g), le_bytes(&b));
        let mut y = vec![f32::NAN; n];
        layer_norm(&x, &view_vec(&gb), &view_vec(&bb), &mut y).unwrap();
        let mut y2 = x.clone();
        layer_norm_in_place(&mut y2, &view_vec(&gb), &view_vec(&bb)).unwrap();
        same_bits("layer_norm_in_place", &y2, &y);
        let x64: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let mean = x64.iter().sum::<f64>() / n as f64;
        let var = x64.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
        let sigma = (var + f64::from(LAYER_NORM_EPS)).sqrt();
        // The documented bound; ×1.01 for the neglected second-order terms.
        let d_mu = gamma(n) * x64.iter().map(|v| v.abs()).sum::<f64>() / n as f64;
        let rho = f64::from(math::SQRT_REL_ERROR) + 2.0 * U + (gamma(n + 4) + d_mu * d_mu / (sigma * sigma)) / 2.0;
        for i in 0..n {
            let z = (x64[i] - mean) / sigma;
            let (gi, bi) = (f64::from(g[i]), f64::from(b[i]));
            let tol = gi.abs() * (d_mu / sigma + z.abs() * (rho + 2.0 * U)) + 2.0 * U * ((gi * z).abs() + bi.abs());
            close("layer_norm", i, y[i], z * gi + bi, tol * 1.01);
        }
    });
}

#[test]
fn softmax_matches_f64() {
    check("softmax", 400, |rng| {
        let n = rng.int(1, 150);
        let spread = rng.magnitude().min(40.0);
        let mut x = rng.values(n, spread);
        if rng.chance(0.2) {
            // masked entries
            for _ in 0..rng.int(1, n) {
                let i = rng.int(0, n - 1);
                x[i] = f32::NEG_INFINITY;
            }
            x[rng.int(0, n - 1)] = 0.5;
        }
        let mut y = x.clone();
        softmax(&mut y);
        let m = x.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(f64::from(v)));
        let e: Vec<f64> = x.iter().map(|&v| (f64::from(v) - m).exp()).collect();
        let s: f64 = e.iter().sum();
        let spread_max = x
            .iter()
            .filter(|v| v.is_finite())
            .map(|&v| (f64::from(v) - m).abs())
            .fold(0.0, f64::max);
        let eps = f64::from(math::EXP_REL_ERROR);
        for i in 0..n {
            let want = e[i] / s;
            let d = if x[i].is_finite() {
                (f64::from(x[i]) - m).abs()
            } else {
                0.0
            };
            let tol = want * (2.0 * eps + (d + spread_max) * U + n as f64 * U) * 1.01 + f64::from(f32::MIN_POSITIVE);
            close("softmax", i, y[i], want, tol);
        }
    });
    let mut empty: [f32; 0] = [];
    softmax(&mut empty);
    let mut one = [-3.0f32];
    softmax(&mut one);
    assert_eq!(one, [1.0]);
}

#[test]
fn relu_is_exact() {
    check("relu", 100, |rng| {
        let n = rng.int(0, 100);
        let x = rng.vector(n);
        let mut y = x.clone();
        relu(&mut y);
        for (i, (&got, &v)) in y.iter().zip(&x).enumerate() {
            close("relu", i, got, f64::from(v).max(0.0), 0.0);
        }
    });
    let mut y = [f32::NAN, -0.0, -1.0];
    relu(&mut y);
    assert!(y[0].is_nan() && y[1] == 0.0 && y[2] == 0.0);
}

// ---------------------------------------------------------------------------------------------
// math

/// Maximum errors of the backend against libm's f64 functions on a dense grid:
/// `(exp rel, sqrt rel, tanh abs, tanh rel, sigmoid abs)`.
fn measure_math(exp: fn(f32) -> f32, sqrt: fn(f32) -> f32, tanh: fn(f32) -> f32, sigmoid: fn(f32) -> f32) -> [f64; 5] {
    let mut m = [0.0f64; 5];
    // Every 2⁻¹⁰ over −88..88.
    for i in -(88 << 10)..=90_828 {
        let x = i as f32 / 1024.0;
        let xd = f64::from(x);
        let e = libm::exp(xd);
        let got = f64::from(exp(x));
        if x >= -87.3 && e <= f64::from(f32::MAX) {
            m[0] = m[0].max((got - e).abs() / e);
        } else if e < f64::from(f32::MIN_POSITIVE) {
            assert!((got - e).abs() <= f64::from(f32::MIN_POSITIVE), "exp({x}) = {got}");
        }
        let t = libm::tanh(xd);
        let tg = f64::from(tanh(x));
        m[2] = m[2].max((tg - t).abs());
        if t != 0.0 {
            m[3] = m[3].max((tg - t).abs() / t.abs());
        }
        let s = 1.0 / (1.0 + libm::exp(-xd));
        m[4] = m[4].max((f64::from(sigmoid(x)) - s).abs());
    }
    // sqrt: every normal exponent, 4096 mantissas each (the bit trick's error depends on the
    // mantissa and the exponent's parity).
    for e in 1u32..=254 {
        for k in 0..4096u32 {
            let x = f32::from_bits(e << 23 | k << 11 | 0x3ff);
            let want = libm::sqrt(f64::from(x));
            m[1] = m[1].max((f64::from(sqrt(x)) - want).abs() / want);
        }
    }
    m
}

#[test]
fn math_error_bounds() {
    let m = measure_math(math::exp, math::sqrt, math::tanh, math::sigmoid);
    println!(
        "math ({}): exp rel {:.3e}, sqrt rel {:.3e}, tanh abs {:.3e}, tanh rel {:.3e}, sigmoid abs {:.3e}",
        if cfg!(feature = "micromath") {
            "micromath"
        } else {
            "libm"
        },
        m[0],
        m[1],
        m[2],
        m[3],
        m[4]
    );
    assert!(m[0] <= f64::from(math::EXP_REL_ERROR), "exp {:e}", m[0]);
    assert!(m[1] <= f64::from(math::SQRT_REL_ERROR), "sqrt {:e}", m[1]);
    assert!(m[2] <= f64::from(math::TANH_ABS_ERROR), "tanh {:e}", m[2]);
    assert!(m[4] <= f64::from(math::SIGMOID_ABS_ERROR), "sigmoid {:e}", m[4]);
    // Special values.
    assert_eq!(math::exp(f32::NEG_INFINITY), 0.0);
    assert_eq!(math::exp(f32::INFINITY), f32::INFINITY);
    assert_eq!(math::exp(100.0), f32::INFINITY);
    assert_eq!(math::exp(-200.0), 0.0);
    assert!(math::exp(f32::NAN).is_nan());
    assert_eq!(math::sqrt(0.0), 0.0);
    assert_eq!(math::sqrt(f32::INFINITY), f32::INFINITY);
    assert!(math::sqrt(-1.0).is_nan() && math::sqrt(f32::NAN).is_nan());
    assert_eq!(math::tanh(f32::INFINITY), 1.0);
    assert_eq!(math::tanh(f32::NEG_INFINITY), -1.0);
    assert!(math::tanh(f32::NAN).is_nan());
    assert_eq!(math::sigmoid(f32::NEG_INFINITY), 0.0);
    assert_eq!(math::sigmoid(f32::INFINITY), 1.0);
    assert!(math::sigmoid(f32::NAN).is_nan());
}

/// The measured micromath figures of the `math` module docs, against libm's f32 functions.
#[cfg(feature = "micromath")]
#[test]
fn micromath_error_vs_libm() {
    let mut worst = [0.0f64; 4];
    for i in -(87 << 12)..=(88 << 12) {
        let x = i as f32 / 4096.0;
        let e = f64::from(libm::expf(x));
        worst[0] = worst[0].max((f64::from(math::exp(x)) - e).abs() / e);
        let t = f64::from(libm::tanhf(x));
        worst[2] = worst[2].max((f64::from(math::tanh(x)) - t).abs());
        let s = f64::from(1.0 / (1.0 + libm::expf(-x)));
        worst[3] = worst[3].max((f64::from(math::sigmoid(x)) - s).abs());
    }
    for e in 1u32..=254 {
        for k in 0..4096u32 {
            let x = f32::from_bits(e << 23 | k << 11);
            let want = f64::from(libm::sqrtf(x));
            worst[1] = worst[1].max((f64::from(math::sqrt(x)) - want).abs() / want);
        }
    }
    println!(
        "micromath vs libm: exp rel {:.3e}, sqrt rel {:.3e}, tanh abs {:.3e}, sigmoid abs {:.3e}",
        worst[0], worst[1], worst[2], worst[3]
    );
    // Within the documented bounds (plus libm's own error, 2.4e-7 at most), and not far below
    // them (a stale, too generous figure fails too).
    let documented = [
        math::EXP_REL_ERROR,
        math::SQRT_REL_ERROR,
        math::TANH_ABS_ERROR,
        math::SIGMOID_ABS_ERROR,
    ];
    for (i, (&w, &d)) in worst.iter().zip(&documented).enumerate() {
        let d = f64::from(d);
        assert!(
            w <= d + 2.4e-7 && w >= d / 2.0,
            "function {i}: measured {w:e}, documented {d:e}"
        );
    }
}

#[test]
fn sigmoid_and_tanh_match_f64() {
    check("sigmoid_tanh", 50, |rng| {
        for _ in 0..200 {
            let x = ((rng.unit_f64() * 2.0 - 1.0) * f64::from(rng.magnitude()).min(100.0)) as f32;
            let xd = f64::from(x);
            close(
                "sigmoid",
                0,
                math::sigmoid(x),
                1.0 / (1.0 + (-xd).exp()),
                f64::from(math::SIGMOID_ABS_ERROR),
            );
            close("tanh", 0, math::tanh(x), xd.tanh(), f64::from(math::TANH_ABS_ERROR));
            if x > -87.3 && x < 88.7 {
                let e = xd.exp();
                close("exp", 0, math::exp(x), e, e * f64::from(math::EXP_REL_ERROR));
            }
            let a = x.abs();
            if a > f32::MIN_POSITIVE {
                let r = f64::from(a).sqrt();
                close("sqrt", 0, math::sqrt(a), r, r * f64::from(math::SQRT_REL_ERROR));
            }
        }
    });
}

// ---------------------------------------------------------------------------------------------
// LSTM

struct Lstm {
    w_ih: MatF32,
    w_hh: MatF32,
    b: Vec<f32>,
}

impl Lstm {
    fn random(rng: &mut Rng, input: usize, hidden: usize) -> Self {
        Lstm {
            w_ih: MatF32::random(rng, 4 * hidden, input),
            w_hh: MatF32::random(rng, 4 * hidden, hidden),
            b: rng.values(4 * hidden, 1.0),
        }
    }
}

fn run_lstm(p: Precision, w_ih: &Matrix<'_>, w_hh: &Matrix<'_>, b: &[f32], x: &[f32], h: &mut [f32], c: &mut [f32]) {
    let bb = le_bytes(b);
    let mut gates = vec![0.0; 4 * h.len() + 1];
    let mut q = vec![0i8; x.len() + h.len()];
    lstm_cell(p, w_ih, w_hh, &view_vec(&bb), x, h, c, &mut gates, &mut q).unwrap();
}

/// Propagates a gate error through the cell: for gates `(i, f, g, o)` with absolute errors
/// `d`, the error bounds of `(c', h')` (Lipschitz constants ¼ for σ, 1 for tanh, the math
/// functions' documented errors, and a few ulps of rounding).
fn cell_tolerance(c: f64, d: [f64; 4], evaluations: f64) -> (f64, f64) {
    let es = evaluations * f64::from(math::SIGMOID_ABS_ERROR);
    let et = evaluations * f64::from(math::TANH_ABS_ERROR);
    let ds = |d: f64| d / 4.0 + es;
    let dt = |d: f64| d + et;
    let tol_c = c.abs() * ds(d[1]) + ds(d[0]) + dt(d[2]) + ds(d[0]) * dt(d[2]) + 4.0 * U * (c.abs() + 1.0);
    let tol_h = ds(d[3]) + dt(tol_c) + ds(d[3]) * dt(tol_c) + 3.0 * U;
    (tol_c, tol_h)
}

#[test]
fn lstm_f32_matches_f64() {
    check("lstm_f32", 150, |rng| {
        let (input, hidden) = (rng.int(0, 60), rng.int(0, 40));
        let l = Lstm::random(rng, input, hidden);
        let x = rng.values(input, 2.0);
        let h0 = rng.values(hidden, 1.0);
        let c0 = rng.values(hidden, 3.0);
        let (mut h, mut c) = (h0.clone(), c0.clone());
        run_lstm(Precision::F32, &l.w_ih.view(), &l.w_hh.view(), &l.b, &x, &mut h, &mut c);
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        let gate = |j: usize| {
            let (a, aa) = dot64((0..input).map(|k| l.w_ih.at(j, k)), &x);
            let (r, ra) = dot64((0..hidden).map(|k| l.w_hh.at(j, k)), &h0);
            let b = f64::from(l.b[j]);
            (a + b + r, gamma(input.max(hidden) + 2) * (aa + ra + b.abs()))
        };
        for k in 0..hidden {
            let [(i, di), (f, df), (g, dg), (o, dout)] = [0, 1, 2, 3].map(|q| gate(q * hidden + k));
            let c1 = sig(f) * f64::from(c0[k]) + sig(i) * g.tanh();
            let h1 = sig(o) * c1.tanh();
            let (tc, th) = cell_tolerance(f64::from(c0[k]), [di, df, dg, dout], 1.0);
            close("lstm c", k, c[k], c1, tc);
            close("lstm h", k, h[k], h1, th);
        }
    });
}

#[test]
fn lstm_int8_bit_exact_and_bounded() {
    check("lstm_int8", 150, |rng| {
        let (input, hidden) = (rng.int(0, 60), rng.int(0, 40));
        let l = Lstm::random(rng, input, hidden);
        let (qi, qh) = (l.w_ih.quantized(), l.w_hh.quantized());
        let x = rng.values(input, 2.0);
        let h0 = rng.values(hidden, 1.0);
        let c0 = rng.values(hidden, 3.0);
        let (mut h, mut c) = (h0.clone(), c0.clone());
        run_lstm(Precision::Int8, &qi.view(), &qh.view(), &l.b, &x, &mut h, &mut c);
        // Integer reference for the gates, the library's sigmoid and tanh for the rest.
        let (qx, sx) = ref_quantize(&x);
        let (qhv, sh) = ref_quantize(&h0);
        let gate = |j: usize| {
            let a: i64 = (0..input).map(|k| i64::from(qi.q_at(j, k)) * i64::from(qx[k])).sum();
            let r: i64 = (0..hidden).map(|k| i64::from(qh.q_at(j, k)) * i64::from(qhv[k])).sum();
            int8_out(a, qi.s[j], sx, Some(l.b[j])) + int8_out(r, qh.s[j], sh, None)
        };
        let mut want_h = vec![0.0; hidden];
        let mut want_c = vec![0.0; hidden];
        for k in 0..hidden {
            let [i, f, g, o] = [0, 1, 2, 3].map(|q| gate(q * hidden + k));
            want_c[k] = math::sigmoid(f) * c0[k] + math::sigmoid(i) * math::tanh(g);
            want_h[k] = math::sigmoid(o) * math::tanh(want_c[k]);
        }
        same_bits("lstm int8 c", &c, &want_c);
        same_bits("lstm int8 h", &h, &want_h);
        // Against the f32 cell on the original weights.
        let (mut hf, mut cf) = (h0.clone(), c0.clone());
        run_lstm(
            Precision::F32,
            &l.w_ih.view(),
            &l.w_hh.view(),
            &l.b,
            &x,
            &mut hf,
            &mut cf,
        );
        for k in 0..hidden {
            let d = [0, 1, 2, 3].map(|q| {
                let j = q * hidden + k;
                let wi = &l.w_ih.w[j * input..(j + 1) * input];
                let wh = &l.w_hh.w[j * hidden..(j + 1) * hidden];
                // Each side's gate adds its two products once more: u·|gate| each.
                let mag = padded_mag(wi, qi.s[j], &x, sx) + padded_mag(wh, qh.s[j], &h0, sh) + f64::from(l.b[j]).abs();
                int8_bound(wi, qi.s[j], &x, sx, l.b[j]) + int8_bound(wh, qh.s[j], &h0, sh, 0.0) + 3.0 * U * mag
            });
            // Both sides evaluate σ and tanh: twice the math error.
            let (tc, th) = cell_tolerance(f64::from(c0[k]), d, 2.0);
            close("lstm int8 vs f32 c", k, c[k], f64::from(cf[k]), tc);
            close("lstm int8 vs f32 h", k, h[k], f64::from(hf[k]), th);
        }
    });
}

// ---------------------------------------------------------------------------------------------
// Errors

fn shape_err(r: Result<(), Error>, what: &str, expected: usize, got: usize) {
    match r {
        Err(Error::ShapeMismatch {
            what: w,
            expected: e,
            got: g,
        }) => {
            assert_eq!((w, e, g), (what, expected, got));
        }
        other => panic!("{what}: expected ShapeMismatch, got {other:?}"),
    }
}

#[test]
fn linear_errors() {
    let mut rng = Rng(1);
    let f = MatF32::random(&mut rng, 3, 4);
    let i = MatI8::random(&mut rng, 3, 4);
    let bb = le_bytes(&[1.0; 3]);
    let b = view_vec(&bb);
    let b2b = le_bytes(&[1.0; 2]);
    let b2 = view_vec(&b2b);
    let (x, mut y, mut q) = ([1.0f32; 4], [0.0f32; 3], [0i8; 4]);
    for p in [Precision::F32, Precision::Int8] {
        let w = i.view();
        shape_err(linear(p, &w, None, &x[..3], &mut y, &mut q), "linear input", 4, 3);
        shape_err(linear(p, &w, None, &x, &mut y[..2], &mut q), "linear output", 3, 2);
        shape_err(linear(p, &w, Some(&b2), &x, &mut y, &mut q), "linear bias", 3, 2);
        shape_err(
            linear_rows(p, &w, 1..4, Some(&b), &x, &mut y, &mut q),
            "linear rows",
            3,
            4,
        );
        shape_err(
            linear_transposed_rows(p, &w, 0..2, &x[..3], &mut y, &mut q),
            "transposed input",
            2,
            3,
        );
        shape_err(
            linear_transposed_rows(p, &w, 0..2, &x[..2], &mut y, &mut q),
            "transposed output",
            4,
            3,
        );
        shape_err(
            linear_transposed_rows(p, &w, 2..4, &x[..2], &mut [0.0; 4], &mut q),
            "transposed rows",
            3,
            4,
        );
    }
    let nq = Err(Error::NotQuantized("linear weights"));
    assert_eq!(linear(Precision::Int8, &f.view(), Some(&b), &x, &mut y, &mut q), nq);
    assert_eq!(linear_rows_quantized(&f.view(), 0..3, None, &[0; 4], 1.0, &mut y), nq);
    assert_eq!(
        linear_transposed_rows(Precision::Int8, &f.view(), 0..3, &x[..3], &mut [0.0; 4], &mut q),
        Err(Error::NotQuantized("transposed weights"))
    );
    assert_eq!(
        linear(Precision::Int8, &i.view(), None, &x, &mut y, &mut q[..3]),
        Err(Error::BufferTooSmall { needed: 4, got: 3 })
    );
    assert_eq!(
        linear_transposed_rows(Precision::Int8, &i.view(), 0..3, &x[..3], &mut [0.0; 4], &mut q[..2]),
        Err(Error::BufferTooSmall { needed: 3, got: 2 })
    );
    // f32 ignores q.
    linear(Precision::F32, &f.view(), Some(&b), &x, &mut y, &mut []).unwrap();
    // The transposed int8 capacity.
    let big = MatI8::random(&mut rng, MAX_EMBED + 1, MAX_EMBED + 1);
    let xs = vec![1.0; MAX_EMBED + 1];
    let mut qs = vec![0i8; MAX_EMBED + 1];
    let e = linear_transposed_rows(
        Precision::Int8,
        &big.view(),
        0..MAX_EMBED + 1,
        &xs,
        &mut vec![0.0; MAX_EMBED + 1],
        &mut qs,
    );
    assert!(matches!(e, Err(Error::CapacityExceeded { .. })), "{e:?}");
    let e = linear_transposed_rows(
        Precision::Int8,
        &big.view(),
        0..MAX_EMBED,
        &xs[..MAX_EMBED],
        &mut vec![0.0; MAX_EMBED + 1],
        &mut qs,
    );
    assert!(matches!(e, Err(Error::CapacityExceeded { .. })), "{e:?}");
    // ... but f32 has no limit.
    linear_transposed_rows(
        Precision::F32,
        &big.view(),
        0..MAX_EMBED + 1,
        &xs,
        &mut vec![0.0; MAX_EMBED + 1],
        &mut [],
    )
    .unwrap();
}

#[test]
fn conv_errors() {
    let mut rng = Rng(2);
    let s = ConvShape {
        in_channels: 2,
        out_channels: 3,
        height: 4,
        width: 5,
        kernel: 3,
        padding: 1,
    };
    let w = MatI8::random(&mut rng, 3, 18);
    let wf = MatF32::random(&mut rng, 3, 18);
    let bb = le_bytes(&[0.5; 3]);
    let b = view_vec(&bb);
    let x = vec![1.0f32; 40];
    let mut y = vec![0.0f32; 60];
    let mut q = vec![0i8; 40];
    for p in [Precision::F32, Precision::Int8] {
        conv2d(p, &w.view(), &b, &s, &x, &mut y, &mut q).unwrap();
        shape_err(
            conv2d(p, &w.view(), &b, &s, &x[..39], &mut y, &mut q),
            "conv input",
            40,
            39,
        );
        shape_err(
            conv2d(p, &w.view(), &b, &s, &x, &mut y[..59], &mut q),
            "conv output",
            60,
            59,
        );
        let b2b = le_bytes(&[0.5; 2]);
        shape_err(
            conv2d(p, &w.view(), &view_vec(&b2b), &s, &x, &mut y, &mut q),
            "conv bias",
            3,
            2,
        );
        let s4 = ConvShape { out_channels: 4, ..s };
        shape_err(
            conv2d(p, &w.view(), &b, &s4, &x, &mut y, &mut q),
            "conv weight rows",
            4,
            3,
        );
        let s2 = ConvShape { kernel: 2, ..s };
        shape_err(
            conv2d(p, &w.view(), &b, &s2, &x, &mut y, &mut q),
            "conv weight columns",
            8,
            18,
        );
        for bad in [
            ConvShape { kernel: 0, ..s },
            ConvShape { height: 0, ..s },
            ConvShape { kernel: 7, ..s },
        ] {
            let e = conv2d(p, &w.view(), &b, &bad, &x, &mut y, &mut q);
            assert!(matches!(e, Err(Error::InvalidConfig(_))), "{bad:?}: {e:?}");
        }
        let wide = ConvShape {
            in_channels: MAX_CONV_PATCH / 9 + 1,
            ..s
        };
        let ww = MatI8::random(&mut rng, 3, wide.patch_len());
        let xw = vec![0.0; wide.in_channels * 20];
        let mut qw = vec![0i8; xw.len()];
        let e = conv2d(p, &ww.view(), &b, &wide, &xw, &mut y, &mut qw);
        assert!(matches!(e, Err(Error::CapacityExceeded { .. })), "{e:?}");
    }
    assert_eq!(
        conv2d(Precision::Int8, &wf.view(), &b, &s, &x, &mut y, &mut q),
        Err(Error::NotQuantized("conv weights"))
    );
    assert_eq!(
        conv2d(Precision::Int8, &w.view(), &b, &s, &x, &mut y, &mut q[..39]),
        Err(Error::BufferTooSmall { needed: 40, got: 39 })
    );
    conv2d(Precision::F32, &wf.view(), &b, &s, &x, &mut y, &mut []).unwrap();
    shape_err(max_pool2(2, 4, 5, &x[..39], &mut [0.0; 8]), "max-pool input", 40, 39);
    shape_err(max_pool2(2, 4, 5, &x, &mut [0.0; 9]), "max-pool output", 8, 9);
}

#[test]
fn norm_errors() {
    let gb = le_bytes(&[1.0; 4]);
    let g = view_vec(&gb);
    let g3b = le_bytes(&[1.0; 3]);
    let g3 = view_vec(&g3b);
    let x = [1.0f32, 2.0, 3.0, 4.0];
    shape_err(layer_norm(&x, &g, &g, &mut [0.0; 3]), "layer norm output", 4, 3);
    shape_err(layer_norm(&x, &g3, &g, &mut [0.0; 4]), "layer norm gain", 4, 3);
    shape_err(layer_norm_in_place(&mut [0.0; 4], &g, &g3), "layer norm bias", 4, 3);
    let empty = view_vec(&[]);
    layer_norm_in_place(&mut [], &empty, &empty).unwrap();
}

#[test]
fn lstm_errors() {
    let mut rng = Rng(3);
    let (input, hidden) = (5, 3);
    let wi = MatI8::random(&mut rng, 12, input);
    let wh = MatI8::random(&mut rng, 12, hidden);
    let wf = MatF32::random(&mut rng, 12, input);
    let bb = le_bytes(&[0.1; 12]);
    let b = view_vec(&bb);
    let x = [1.0f32; 5];
    let (mut h, mut c, mut gates, mut q) = ([0.5f32; 3], [0.5f32; 3], [0.0f32; 12], [0i8; 8]);
    for p in [Precision::F32, Precision::Int8] {
        lstm_cell(p, &wi.view(), &wh.view(), &b, &x, &mut h, &mut c, &mut gates, &mut q).unwrap();
        shape_err(
            lstm_cell(
                p,
                &wi.view(),
                &wh.view(),
                &b,
                &x,
                &mut h,
                &mut c[..2],
                &mut gates,
                &mut q,
            ),
            "lstm cell state",
            3,
            2,
        );
        shape_err(
            lstm_cell(
                p,
                &wi.view(),
                &wh.view(),
                &b,
                &x[..4],
                &mut h,
                &mut c,
                &mut gates,
                &mut q,
            ),
            "lstm input",
            5,
            4,
        );
        shape_err(
            lstm_cell(p, &wi.view(), &wi.view(), &b, &x, &mut h, &mut c, &mut gates, &mut q),
            "lstm w_hh columns",
            3,
            5,
        );
        let (mut h2, mut c2) = ([0.0f32; 2], [0.0f32; 2]);
        shape_err(
            lstm_cell(p, &wi.view(), &wh.view(), &b, &x, &mut h2, &mut c2, &mut gates, &mut q),
            "lstm w_ih rows",
            8,
            12,
        );
        let b11b = le_bytes(&[0.1; 11]);
        shape_err(
            lstm_cell(
                p,
                &wi.view(),
                &wh.view(),
                &view_vec(&b11b),
                &x,
                &mut h,
                &mut c,
                &mut gates,
                &mut q,
            ),
            "lstm bias",
            12,
            11,
        );
        assert_eq!(
            lstm_cell(
                p,
                &wi.view(),
                &wh.view(),
                &b,
                &x,
                &mut h,
                &mut c,
                &mut gates[..11],
                &mut q
            ),
            Err(Error::BufferTooSmall { needed: 12, got: 11 })
        );
    }
    assert_eq!(
        lstm_cell(
            Precision::Int8,
            &wi.view(),
            &wh.view(),
            &b,
            &x,
            &mut h,
            &mut c,
            &mut gates,
            &mut q[..7]
        ),
        Err(Error::BufferTooSmall { needed: 8, got: 7 })
    );
    assert_eq!(
        lstm_cell(
            Precision::Int8,
            &wf.view(),
            &wh.view(),
            &b,
            &x,
            &mut h,
            &mut c,
            &mut gates,
            &mut q
        ),
        Err(Error::NotQuantized("lstm w_ih"))
    );
    lstm_cell(
        Precision::F32,
        &wf.view(),
        &wh.view(),
        &b,
        &x,
        &mut h,
        &mut c,
        &mut gates,
        &mut [],
    )
    .unwrap();
}

// ---------------------------------------------------------------------------------------------
// Timing (no assertion): `cargo test --release -p alpha-core --test nn_layers -- --ignored
// --nocapture layer_timing`.

#[test]
#[ignore = "timing print, run by hand in release"]
fn layer_timing() {
    let mut rng = Rng(4);
    // The fastest of 200 batches of 10 calls (the least disturbed by other processes).
    let time = |name: &str, f: &mut dyn FnMut()| -> f64 {
        f();
        let best = (0..200)
            .map(|_| {
                let t = std::time::Instant::now();
                for _ in 0..10 {
                    f();
                }
                t.elapsed().as_secs_f64() * 1e6 / 10.0
            })
            .fold(f64::INFINITY, f64::min);
        println!("{name:<40} {best:8.2} µs");
        best
    };
    // The default network's CNN (16/32 channels, 64 out) and the H = 96 tail.
    let convs = [
        (4, 16, 9, 3, 1),
        (16, 16, 9, 3, 1),
        (16, 32, 4, 3, 1),
        (32, 32, 4, 3, 1),
        (32, 64, 2, 2, 0),
    ];
    for p in [Precision::F32, Precision::Int8] {
        let mut total = 0.0;
        for (i, &(ci, co, side, k, pad)) in convs.iter().enumerate() {
            let s = ConvShape {
                in_channels: ci,
                out_channels: co,
                height: side,
                width: side,
                kernel: k,
                padding: pad,
            };
            let m = MatF32::random(&mut rng, co, s.patch_len());
            let mq = m.quantized();
            let bb = le_bytes(&rng.vector(co));
            let x = rng.vector(ci * side * side);
            let mut y = vec![0.0; co * s.out_height() * s.out_width()];
            let mut q = vec![0i8; x.len()];
            let (f, fq) = (m.view(), mq.view());
            let w = if p == Precision::F32 { &f } else { &fq };
            total += time(&format!("{p:?} conv{} {ci}->{co} {side}x{side}", i + 1), &mut || {
                conv2d(p, w, &view_vec(&bb), &s, &x, &mut y, &mut q).unwrap()
            });
        }
        println!("{p:?} CNN total {total:.2} µs");
        let m = MatF32::random(&mut rng, 64, 64);
        let mq = m.quantized();
        let x = rng.vector(64);
        let (mut y, mut q) = (vec![0.0; 64], vec![0i8; 64]);
        let (f, fq) = (m.view(), mq.view());
        let w = if p == Precision::F32 { &f } else { &fq };
        time(&format!("{p:?} linear 64x64 (x178 tokens)"), &mut || {
            for _ in 0..178 {
                linear(p, w, None, &x, &mut y, &mut q).unwrap()
            }
        });
        let m = MatF32::random(&mut rng, 128, 64);
        let mq = m.quantized();
        let (f, fq) = (m.view(), mq.view());
        let w = if p == Precision::F32 { &f } else { &fq };
        let (mut y, mut q) = (vec![0.0; 128], vec![0i8; 64]);
        time(&format!("{p:?} linear 128x64 (x178 tokens)"), &mut || {
            for _ in 0..178 {
                linear(p, w, None, &x, &mut y, &mut q).unwrap()
            }
        });
        let l = Lstm::random(&mut rng, 96, 96);
        let (qi, qh) = (l.w_ih.quantized(), l.w_hh.quantized());
        let (mut h, mut c) = (vec![0.1; 96], vec![0.1; 96]);
        let x = rng.vector(96);
        let (wi, wh) = if p == Precision::F32 {
            (l.w_ih.view(), l.w_hh.view())
        } else {
            (qi.view(), qh.view())
        };
        time(&format!("{p:?} lstm 96"), &mut || {
            run_lstm(p, &wi, &wh, &l.b, &x, &mut h, &mut c)
        });
    }
}
