//! Linear layers (placeholder bodies; see the layer issue).

use core::ops::Range;

use super::Precision;
use super::quant::quantize;
use super::tensor::{Matrix, Vector, check_len};
use crate::error::Error;

/// `y[k] = Σ_c W[rows.start + k][c] · x[c] + b[rows.start + k]` for each row of `rows`.
pub fn linear_rows(
    p: Precision,
    w: &Matrix<'_>,
    rows: Range<usize>,
    bias: Option<&Vector<'_>>,
    x: &[f32],
    y: &mut [f32],
    q: &mut [i8],
) -> Result<(), Error> {
    check_len("linear input", w.cols(), x.len())?;
    check_len("linear output", rows.len(), y.len())?;
    if rows.end > w.rows() {
        return Err(Error::ShapeMismatch {
            what: "linear rows",
            expected: w.rows(),
            got: rows.end,
        });
    }
    let b = |o: usize| bias.map_or(0.0, |b| b.get(o));
    match p {
        Precision::F32 => {
            for (yk, o) in y.iter_mut().zip(rows) {
                let mut acc = 0.0f32;
                for (c, xc) in x.iter().enumerate() {
                    acc += w.get(o, c) * xc;
                }
                *yk = acc + b(o);
            }
        }
        Precision::Int8 => {
            let sx = quantize(x, q)?;
            let qx = q.get(..x.len()).unwrap_or(&[]);
            for (yk, o) in y.iter_mut().zip(rows) {
                let (row, sw) = w.int8_row(o).ok_or(Error::NotQuantized("linear weights"))?;
                let acc: i32 = row
                    .iter()
                    .zip(qx)
                    .map(|(&a, &b)| i32::from(a as i8) * i32::from(b))
                    .sum();
                *yk = acc as f32 * (sw * sx) + b(o);
            }
        }
    }
    Ok(())
}

/// `y = W x + b` over all rows.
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
    y.fill(0.0);
    match p {
        Precision::F32 => {
            for (k, o) in rows.enumerate() {
                let xk = x.get(k).copied().unwrap_or(0.0);
                for (c, yc) in y.iter_mut().enumerate() {
                    *yc += w.get(o, c) * xk;
                }
            }
        }
        Precision::Int8 => {
            let mut scaled = [0.0f32; crate::capacity::MAX_HIDDEN * 4];
            let scaled = scaled.get_mut(..x.len()).ok_or(Error::BufferTooSmall {
                needed: x.len(),
                got: crate::capacity::MAX_HIDDEN * 4,
            })?;
            for ((s, xk), o) in scaled.iter_mut().zip(x).zip(rows.clone()) {
                let (_, sw) = w.int8_row(o).ok_or(Error::NotQuantized("transposed weights"))?;
                *s = sw * xk;
            }
            let sp = quantize(scaled, q)?;
            let mut acc = [0i32; crate::capacity::MAX_EMBED];
            for (k, o) in rows.enumerate() {
                let (row, _) = w.int8_row(o).ok_or(Error::NotQuantized("transposed weights"))?;
                let qk = i32::from(q.get(k).copied().unwrap_or(0));
                for (a, &wv) in acc.iter_mut().zip(row) {
                    *a += i32::from(wv as i8) * qk;
                }
            }
            for (yc, a) in y.iter_mut().zip(acc) {
                *yc = a as f32 * sp;
            }
        }
    }
    Ok(())
}
