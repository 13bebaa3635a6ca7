//! Read-only views of weights as they lie in a weight blob: zero-copy over the blob's bytes.
//!
//! A weight matrix is row-major `[rows, cols]`: row `o` holds the weights of output `o`. A
//! convolution kernel `[out, in, kh, kw]` is the matrix `[out, in · kh · kw]`. Its storage is
//! either
//! - [`Storage::F32`]: `rows · cols` little-endian f32, or
//! - [`Storage::Int8`]: `rows · cols` int8 values `q` (one byte each, two's complement) and one
//!   little-endian f32 scale `s[o]` per row; the weight is `q · s[o]` (symmetric, per output
//!   channel; the graph embeddings are stored transposed, so theirs are per input feature).
//!
//! A [`Vector`] (bias, LayerNorm gain) is always f32.

use crate::error::Error;

/// How a matrix's values are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage<'a> {
    /// Little-endian f32, row-major.
    F32(&'a [u8]),
    /// int8 values, row-major, and one little-endian f32 scale per row.
    Int8 {
        /// `rows · cols` int8 values.
        data: &'a [u8],
        /// `rows` f32 scales.
        scales: &'a [u8],
    },
}

/// A `[rows, cols]` weight matrix borrowed from a blob; see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Matrix<'a> {
    rows: usize,
    cols: usize,
    storage: Storage<'a>,
}

/// An f32 vector borrowed from a blob (little-endian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Vector<'a> {
    data: &'a [u8],
}

/// Reads the little-endian f32 at index `i` of `bytes` (0.0 past the end; callers check lengths
/// when the view is built).
fn f32_at(bytes: &[u8], i: usize) -> f32 {
    match bytes.get(4 * i..4 * i + 4) {
        Some(&[a, b, c, d]) => f32::from_le_bytes([a, b, c, d]),
        _ => 0.0,
    }
}

impl<'a> Matrix<'a> {
    /// An f32 matrix over `data` (`4 · rows · cols` bytes).
    pub fn new_f32(rows: usize, cols: usize, data: &'a [u8]) -> Result<Self, Error> {
        check_len("f32 matrix", 4 * rows * cols, data.len())?;
        Ok(Matrix {
            rows,
            cols,
            storage: Storage::F32(data),
        })
    }

    /// An int8 matrix over `data` (`rows · cols` bytes) with per-row `scales` (`4 · rows` bytes).
    pub fn new_int8(rows: usize, cols: usize, data: &'a [u8], scales: &'a [u8]) -> Result<Self, Error> {
        check_len("int8 matrix", rows * cols, data.len())?;
        check_len("int8 matrix scales", 4 * rows, scales.len())?;
        Ok(Matrix {
            rows,
            cols,
            storage: Storage::Int8 { data, scales },
        })
    }

    /// Number of rows (outputs).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (inputs).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The storage.
    pub fn storage(&self) -> Storage<'a> {
        self.storage
    }

    /// The weight at `(row, col)` as f32 (dequantized for int8: `q · s[row]`, one f32 product,
    /// correctly rounded); 0.0 outside the matrix.
    pub fn get(&self, row: usize, col: usize) -> f32 {
        if row >= self.rows || col >= self.cols {
            return 0.0;
        }
        let i = row * self.cols + col;
        match self.storage {
            Storage::F32(data) => f32_at(data, i),
            Storage::Int8 { data, scales } => f32::from(data.get(i).map_or(0, |&b| b as i8)) * f32_at(scales, row),
        }
    }

    /// The int8 values of row `row` and its scale; `None` for f32 storage or a row outside the
    /// matrix.
    pub fn int8_row(&self, row: usize) -> Option<(&'a [u8], f32)> {
        match self.storage {
            Storage::Int8 { data, scales } if row < self.rows => {
                let values = data.get(row * self.cols..(row + 1) * self.cols)?;
                Some((values, f32_at(scales, row)))
            }
            _ => None,
        }
    }

    /// The f32 bytes of row `row` (`4 · cols`); `None` for int8 storage or a row outside the matrix.
    pub fn f32_row(&self, row: usize) -> Option<&'a [u8]> {
        match self.storage {
            Storage::F32(data) if row < self.rows => data.get(4 * row * self.cols..4 * (row + 1) * self.cols),
            _ => None,
        }
    }
}

impl<'a> Vector<'a> {
    /// An f32 vector of `len` values over `data` (`4 · len` bytes).
    pub fn new(len: usize, data: &'a [u8]) -> Result<Self, Error> {
        check_len("f32 vector", 4 * len, data.len())?;
        Ok(Vector { data })
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.data.len() / 4
    }

    /// Whether the vector is empty.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The value at `i`; 0.0 past the end.
    pub fn get(&self, i: usize) -> f32 {
        f32_at(self.data, i)
    }

    /// The values in order.
    pub fn iter(&self) -> impl Iterator<Item = f32> + 'a {
        self.data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
    }
}

/// `Err(ShapeMismatch)` unless `got == expected`.
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), Error> {
    if got == expected {
        Ok(())
    } else {
        Err(Error::ShapeMismatch { what, expected, got })
    }
}
