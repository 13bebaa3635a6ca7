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
    /// The `0 × 0` matrix: what a source that only records declarations answers.
    pub const EMPTY: Matrix<'static> = Matrix {
        rows: 0,
        cols: 0,
        storage: Storage::F32(&[]),
    };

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
    /// The empty vector: what a source that only records declarations answers.
    pub const EMPTY: Vector<'static> = Vector { data: &[] };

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

/// Longest tensor name, in bytes.
pub const MAX_NAME: usize = 32;

/// The shape of one tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A weight matrix `[rows, cols]` (int8-quantizable, one scale per row).
    Matrix {
        /// Outputs.
        rows: usize,
        /// Inputs.
        cols: usize,
    },
    /// An f32 vector (bias, LayerNorm gain or shift).
    Vector {
        /// Length.
        len: usize,
    },
}

impl Shape {
    /// Number of values.
    pub fn len(&self) -> usize {
        match *self {
            Shape::Matrix { rows, cols } => rows * cols,
            Shape::Vector { len } => len,
        }
    }

    /// Whether the tensor holds no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl core::fmt::Display for Shape {
    /// `matrix [rows, cols]` or `vector [len]`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Shape::Matrix { rows, cols } => write!(f, "matrix [{rows}, {cols}]"),
            Shape::Vector { len } => write!(f, "vector [{len}]"),
        }
    }
}

/// A tensor's dotted name (e.g. `graph.encoder0.wq`), at most [`MAX_NAME`] bytes, stored inline
/// so that it is `Copy` and an error can carry it (33 bytes).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct TensorName {
    bytes: [u8; MAX_NAME],
    len: u8,
}

impl TensorName {
    /// The name written by `parts`, e.g. `TensorName::new(format_args!("{p}.wq"))`; `None` when
    /// it is longer than [`MAX_NAME`] bytes.
    pub fn new(parts: core::fmt::Arguments<'_>) -> Option<Self> {
        let mut name = TensorName {
            bytes: [0; MAX_NAME],
            len: 0,
        };
        core::fmt::write(&mut name, parts).ok()?;
        Some(name)
    }

    /// The name as text.
    pub fn as_str(&self) -> &str {
        // Only whole `str`s are ever appended (see `write_str`), so the bytes are UTF-8.
        self.bytes
            .get(..usize::from(self.len))
            .and_then(|b| core::str::from_utf8(b).ok())
            .unwrap_or("")
    }
}

impl core::fmt::Write for TensorName {
    /// Appends `s` whole, or fails without appending when it does not fit.
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let start = usize::from(self.len);
        let end = start + s.len();
        let dst = self.bytes.get_mut(start..end).ok_or(core::fmt::Error)?;
        dst.copy_from_slice(s.as_bytes());
        self.len = u8::try_from(end).map_err(|_| core::fmt::Error)?;
        Ok(())
    }
}

impl core::fmt::Display for TensorName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::fmt::Debug for TensorName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl PartialEq<str> for TensorName {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

/// One tensor a network needs: its name and shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TensorSpec {
    /// Dotted name, e.g. `graph.encoder0.wq`.
    pub name: TensorName,
    /// Shape.
    pub shape: Shape,
    /// Whether the matrix is stored `[inputs, outputs]` (the graph embeddings) instead of
    /// `[outputs, inputs]`.
    pub transposed: bool,
}

impl TensorSpec {
    /// Inputs per output of a matrix (its fan-in, for initialisation): `cols`, or `rows` for a
    /// transposed one; 0 for a vector.
    pub fn fan_in(&self) -> usize {
        match self.shape {
            Shape::Matrix { rows, .. } if self.transposed => rows,
            Shape::Matrix { cols, .. } => cols,
            Shape::Vector { .. } => 0,
        }
    }
}

/// Where a layer gets its tensors. Each layer declares the tensors it reads, by name and shape,
/// through this trait and nowhere else: [`Blob`](crate::Blob) answers with views of its data
/// (checking the shapes), the table behind [`NetConfig::tensors`](crate::NetConfig::tensors)
/// records the declarations (and answers with empty views). So the table and the forward pass
/// cannot disagree.
pub trait TensorSource<'a> {
    /// Why a tensor cannot be had.
    type Error;

    /// The tensor `spec` as a matrix.
    fn matrix(&mut self, spec: TensorSpec) -> Result<Matrix<'a>, Self::Error>;

    /// The tensor `spec` as a vector.
    fn vector(&mut self, spec: TensorSpec) -> Result<Vector<'a>, Self::Error>;

    /// A name from its parts; the source's error for one longer than [`MAX_NAME`] bytes.
    fn name(&mut self, parts: core::fmt::Arguments<'_>) -> Result<TensorName, Self::Error>;

    /// The spec of the tensor named by `parts`.
    fn spec(
        &mut self,
        parts: core::fmt::Arguments<'_>,
        shape: Shape,
        transposed: bool,
    ) -> Result<TensorSpec, Self::Error> {
        Ok(TensorSpec {
            name: self.name(parts)?,
            shape,
            transposed,
        })
    }

    /// The `[rows, cols]` matrix named by `parts`, stored `[outputs, inputs]`.
    fn read_matrix(
        &mut self,
        parts: core::fmt::Arguments<'_>,
        rows: usize,
        cols: usize,
    ) -> Result<Matrix<'a>, Self::Error> {
        let spec = self.spec(parts, Shape::Matrix { rows, cols }, false)?;
        self.matrix(spec)
    }

    /// The `[rows, cols]` matrix named by `parts`, stored `[inputs, outputs]`.
    fn read_transposed(
        &mut self,
        parts: core::fmt::Arguments<'_>,
        rows: usize,
        cols: usize,
    ) -> Result<Matrix<'a>, Self::Error> {
        let spec = self.spec(parts, Shape::Matrix { rows, cols }, true)?;
        self.matrix(spec)
    }

    /// The vector of `len` values named by `parts`.
    fn read_vector(&mut self, parts: core::fmt::Arguments<'_>, len: usize) -> Result<Vector<'a>, Self::Error> {
        let spec = self.spec(parts, Shape::Vector { len }, false)?;
        self.vector(spec)
    }
}
