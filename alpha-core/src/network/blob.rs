//! The weight blob: one file holding a trained network (its [`NetConfig`], the
//! [`FeatureScales`] of its inputs, and every tensor of [`NetConfig::tensors`]), read zero-copy
//! from flash (`include_bytes!`) on the robot and written by the trainer on the host.
//!
//! # File layout
//!
//! All integers are little-endian.
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 4 | magic [`MAGIC`] = `b"ALPH"` |
//! | 4 | 2 | format version, `u16` = [`FORMAT_VERSION`] |
//! | 6 | 4 | payload length `n`, `u32` |
//! | 10 | `n` | payload: the [postcard](https://docs.rs/postcard) encoding of a [`BlobBody`] |
//! | 10 + `n` | 4 | CRC-32 (ISO-HDLC, the zlib / PNG CRC) of the payload, `u32` |
//!
//! The header is [`HEADER_LEN`] bytes, the trailer [`TRAILER_LEN`]; a file is exactly
//! `HEADER_LEN + n + TRAILER_LEN` bytes, so every truncation and every appended byte is
//! detected by the length check, and every change of the payload by the CRC.
//!
//! # Payload
//!
//! [`BlobBody`], in postcard's order: the [`NetConfig`], the [`FeatureScales`], the
//! [`Precision`] (`F32`: every matrix f32; `Int8`: every matrix int8 with one f32 scale per
//! row), then the tensor records in the order of [`NetConfig::tensors`]. A [`TensorRecord`] is
//! its name, its shape (`[rows, cols]` for a matrix, `[len]` for a vector), its scales
//! (`rows` little-endian f32 for an int8 matrix, else empty) and its data (little-endian f32,
//! 4 bytes a value, or int8, 1 byte a value). Vectors (biases, LayerNorm gains and shifts) are
//! f32 in both precisions. Names, scales and data are postcard byte strings (a varint length,
//! then the bytes), so a [`Blob`] borrows them straight from the file.
//!
//! # Validation
//!
//! [`Blob::read`] checks, in this order, and stops at the first failure with a
//! [`BlobError`]: the file is at least
//! `HEADER_LEN + TRAILER_LEN` bytes ([`BlobError::TooShort`]); the magic
//! ([`BlobError::BadMagic`]); the version ([`BlobError::UnsupportedVersion`]); the declared
//! payload length against the actual one ([`BlobError::LengthMismatch`]); the CRC
//! ([`BlobError::Checksum`]); the postcard decoding ([`BlobError::Decode`]) with no byte left
//! over ([`BlobError::TrailingBytes`]); the configuration ([`NetConfig::validate`],
//! [`BlobError::Config`]); the feature scales (finite and positive,
//! [`BlobError::FeatureScales`]); then the tensors against [`NetConfig::tensors`]: their count,
//! and each one's name, shape, data length (by precision), scales length, (int8) every
//! scale finite and ≥ 0, and every f32 value (weights, biases, gains, shifts) finite
//! ([`BlobError::NonFinite`]). A tensor error names the tensor. [`encode`] runs the same checks
//! on the body it is given, so it never writes a file that [`Blob::read`] rejects.
//!
//! # Memory
//!
//! A [`Blob`] copies nothing out of the file: it holds the decoded configuration and scales and
//! a fixed-capacity table of [`MAX_TENSORS`] [`TensorRecord`]s, each with its name, scales and
//! data borrowed and its shape inline (64 bytes on x86-64, 36 on thumbv7em). That is
//! [`BLOB_SIZE`] bytes: 8 240 on x86-64 and 4 648 on thumbv7em (checked at compile time for
//! both targets, and by `tests/blob.rs`). Reading one uses no heap; its stack is the returned
//! value plus postcard's copies of the table while it decodes (not measured: budget a few times
//! [`BLOB_SIZE`]). The CRC uses a 1 KiB lookup table in flash.

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::network::config::{ConfigError, MAX_TENSORS, NetConfig};
use crate::network::nn::{Matrix, Precision, Shape, TensorName, TensorSource, TensorSpec, Vector};
#[cfg(doc)]
use crate::network::weights::Weights;
use crate::observation::FeatureScales;

/// The first four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"ALPH";
/// The format version this build reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes before the payload: magic, version, payload length.
pub const HEADER_LEN: usize = 4 + 2 + 4;
/// Bytes after the payload: its CRC-32.
pub const TRAILER_LEN: usize = 4;
/// Size in bytes of a [`Blob`] on this target (8 240 on x86-64, 4 648 on thumbv7em).
pub const BLOB_SIZE: usize = core::mem::size_of::<Blob<'static>>();

#[cfg(target_pointer_width = "64")]
const _: () = assert!(
    BLOB_SIZE == 8240,
    "update the documented size of Blob on 64-bit targets"
);
#[cfg(target_pointer_width = "32")]
const _: () = assert!(
    BLOB_SIZE == 4648,
    "update the documented size of Blob on 32-bit targets"
);

/// The CRC of the trailer: CRC-32/ISO-HDLC with a 256-entry table built at compile time.
static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Why a weight blob cannot be used; see the [module docs](self) for the order of the checks.
///
/// A tensor is named by its name in [`NetConfig::tensors`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BlobError {
    /// The file is shorter than a header and a trailer.
    TooShort {
        /// Bytes given.
        len: usize,
        /// Fewest bytes of a blob (`HEADER_LEN + TRAILER_LEN`).
        min: usize,
    },
    /// The file does not start with [`MAGIC`].
    BadMagic {
        /// The first four bytes found.
        found: [u8; 4],
    },
    /// A format version this build does not read.
    UnsupportedVersion {
        /// Version in the file.
        found: u16,
        /// The version this build reads ([`FORMAT_VERSION`]).
        supported: u16,
    },
    /// The header's payload length disagrees with the file's length (a truncated file, or
    /// bytes appended to it).
    LengthMismatch {
        /// Payload length in the header.
        declared: u32,
        /// Payload length the file has room for (its length less header and trailer).
        actual: usize,
    },
    /// The payload's CRC-32 differs from the trailer's.
    Checksum {
        /// CRC in the trailer.
        stored: u32,
        /// CRC of the payload as read.
        computed: u32,
    },
    /// The payload is not a postcard-encoded [`BlobBody`].
    Decode(&'static str),
    /// The payload holds bytes after the [`BlobBody`].
    TrailingBytes {
        /// Bytes left over.
        count: usize,
    },
    /// The configuration is outside what this build supports.
    Config(ConfigError),
    /// A feature scale is zero, negative or not finite.
    FeatureScales,
    /// The blob holds another number of tensors than its configuration needs.
    TensorCount {
        /// Tensors the configuration needs.
        expected: usize,
        /// Tensors in the blob.
        found: usize,
    },
    /// The tensor at `index` is not named as the configuration's tensor there.
    TensorName {
        /// Index of the tensor.
        index: usize,
        /// The name the configuration gives it.
        expected: TensorName,
    },
    /// A tensor's shape differs from the configuration's.
    TensorShape {
        /// The tensor.
        name: TensorName,
        /// Shape the configuration needs.
        expected: Shape,
        /// Shape in the blob (`None`: neither one nor two dimensions, or a dimension beyond
        /// `usize`).
        found: Option<Shape>,
    },
    /// A tensor's data has the wrong number of bytes for its shape and the blob's precision
    /// (for example f32 data in an int8 blob).
    DataLength {
        /// The tensor.
        name: TensorName,
        /// Bytes the shape and precision need.
        expected: usize,
        /// Bytes in the blob.
        found: usize,
    },
    /// A tensor's scales have the wrong number of bytes (`4 · rows` for an int8 matrix, none
    /// otherwise).
    ScalesLength {
        /// The tensor.
        name: TensorName,
        /// Bytes needed.
        expected: usize,
        /// Bytes in the blob.
        found: usize,
    },
    /// A per-row scale of an int8 matrix is negative or not finite.
    BadScale {
        /// The tensor.
        name: TensorName,
        /// Row of the scale.
        row: usize,
    },
    /// An f32 value of a tensor (weight, bias, LayerNorm gain or shift) is NaN or infinite.
    NonFinite {
        /// The tensor.
        name: TensorName,
        /// Row-major index of the value.
        element: usize,
    },
    /// No tensor of this name is in the blob.
    MissingTensor {
        /// The name asked for.
        name: TensorName,
    },
    /// A vector was asked for as a matrix.
    NotAMatrix {
        /// The tensor.
        name: TensorName,
    },
    /// A matrix was asked for as a vector.
    NotAVector {
        /// The tensor.
        name: TensorName,
    },
    /// A tensor's shape or kind differs from what the layer reading it declares.
    NotAsDeclared {
        /// The tensor.
        name: TensorName,
        /// What the layer declares.
        declared: Shape,
    },
    /// The payload does not fit the header's `u32` length, or a dimension does not fit `u32`.
    TooLarge {
        /// The size that does not fit.
        len: usize,
    },
    /// postcard failed to encode the body.
    Encode(&'static str),
    /// The output buffer of [`encode`] is shorter than the file.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
}

impl From<ConfigError> for BlobError {
    fn from(e: ConfigError) -> Self {
        BlobError::Config(e)
    }
}

/// Writes a shape, or "an unsupported shape".
struct ShapeText(Option<Shape>);

impl core::fmt::Display for ShapeText {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            Some(shape) => write!(f, "{shape}"),
            None => write!(f, "an unsupported shape"),
        }
    }
}

impl core::fmt::Display for BlobError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            BlobError::TooShort { len, min } => {
                write!(f, "{len} bytes are too short for a blob (at least {min})")
            }
            BlobError::BadMagic { found } => {
                write!(f, "the file starts with {found:02x?}, not the magic \"ALPH\"")
            }
            BlobError::UnsupportedVersion { found, supported } => {
                write!(f, "format version {found}; this build reads version {supported}")
            }
            BlobError::LengthMismatch { declared, actual } => write!(
                f,
                "the header declares a payload of {declared} bytes but the file holds {actual} \
                 (truncated or extended)"
            ),
            BlobError::Checksum { stored, computed } => write!(
                f,
                "payload CRC-32 is {computed:#010x} but the trailer holds {stored:#010x} (corrupt)"
            ),
            BlobError::Decode(why) => write!(f, "the payload cannot be decoded: {why}"),
            BlobError::TrailingBytes { count } => {
                write!(f, "{count} bytes follow the blob body inside the payload")
            }
            BlobError::Config(e) => write!(f, "unsupported network configuration: {e}"),
            BlobError::FeatureScales => write!(f, "a feature scale is zero, negative or not finite"),
            BlobError::TensorCount { expected, found } => {
                write!(f, "{found} tensors where the configuration needs {expected}")
            }
            BlobError::TensorName { index, expected } => {
                write!(f, "tensor {index} should be named `{expected}`")
            }
            BlobError::TensorShape { name, expected, found } => write!(
                f,
                "tensor `{name}` is {} where the configuration needs {expected}",
                ShapeText(found),
            ),
            BlobError::DataLength { name, expected, found } => write!(
                f,
                "tensor `{name}` holds {found} data bytes where its shape and the blob's precision \
                 need {expected}"
            ),
            BlobError::ScalesLength { name, expected, found } => {
                write!(
                    f,
                    "tensor `{name}` holds {found} scale bytes where {expected} are needed"
                )
            }
            BlobError::BadScale { name, row } => {
                write!(f, "tensor `{name}`: the scale of row {row} is negative or not finite")
            }
            BlobError::NonFinite { name, element } => {
                write!(f, "tensor `{name}`: value {element} is not finite")
            }
            BlobError::MissingTensor { name } => write!(f, "no tensor `{name}` in the blob"),
            BlobError::NotAMatrix { name } => write!(f, "tensor `{name}` is a vector, not a matrix"),
            BlobError::NotAVector { name } => write!(f, "tensor `{name}` is a matrix, not a vector"),
            BlobError::NotAsDeclared { name, declared } => {
                write!(f, "tensor `{name}` is not the {declared} its layer reads")
            }
            BlobError::TooLarge { len } => {
                write!(f, "a size of {len} exceeds the format's u32 range")
            }
            BlobError::Encode(why) => write!(f, "the body cannot be encoded: {why}"),
            BlobError::BufferTooSmall { needed, got } => {
                write!(f, "the output holds {got} bytes; the blob needs {needed}")
            }
        }
    }
}

impl core::error::Error for BlobError {}

/// The payload of a blob; see the [module docs](self).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlobBody<'a> {
    /// The network's sizes and switches.
    pub config: NetConfig,
    /// The scales of the network's inputs.
    pub scales: FeatureScales,
    /// `F32`: every matrix f32; `Int8`: every matrix int8 with per-row scales. Vectors are f32
    /// in both.
    pub precision: Precision,
    /// Every tensor of [`NetConfig::tensors`], in its order.
    #[serde(borrow)]
    pub tensors: Vec<TensorRecord<'a>, MAX_TENSORS>,
}

/// One tensor of a blob, borrowed from the file; see the [module docs](self).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TensorRecord<'a> {
    /// Dotted name, as in [`NetConfig::tensors`].
    pub name: &'a str,
    /// `[rows, cols]` for a matrix, `[len]` for a vector.
    pub shape: Vec<u32, 2>,
    /// int8 matrix: `rows` little-endian f32 scales; otherwise empty.
    #[serde(serialize_with = "bytes")]
    pub scales: &'a [u8],
    /// Little-endian f32 (4 bytes a value) or int8 (1 byte a value), row-major.
    #[serde(serialize_with = "bytes")]
    pub data: &'a [u8],
}

/// Serializes a byte slice as one byte string (postcard: a varint length and the bytes, the
/// encoding `&[u8]` deserializes from, borrowed).
fn bytes<S: serde::Serializer>(value: &&[u8], serializer: S) -> Result<S::Ok, S::Error> {
    serializer.serialize_bytes(value)
}

impl<'a> TensorRecord<'a> {
    /// A record of `shape` over `scales` and `data` (nothing is checked but the dimensions).
    ///
    /// Errors: [`BlobError::TooLarge`] for a dimension beyond `u32`.
    pub fn new(name: &'a str, shape: Shape, scales: &'a [u8], data: &'a [u8]) -> Result<Self, BlobError> {
        let dim = |len: usize| u32::try_from(len).map_err(|_| BlobError::TooLarge { len });
        let dims = match shape {
            Shape::Matrix { rows, cols } => [dim(rows)?, dim(cols)?].as_slice().try_into(),
            Shape::Vector { len } => [dim(len)?].as_slice().try_into(),
        };
        Ok(TensorRecord {
            name,
            // Two dimensions at most: always fits.
            shape: dims.unwrap_or_default(),
            scales,
            data,
        })
    }

    /// The shape as a [`Shape`]; `None` unless it has one or two dimensions that fit `usize`.
    pub fn shape(&self) -> Option<Shape> {
        match *self.shape.as_slice() {
            [rows, cols] => Some(Shape::Matrix {
                rows: usize::try_from(rows).ok()?,
                cols: usize::try_from(cols).ok()?,
            }),
            [len] => Some(Shape::Vector {
                len: usize::try_from(len).ok()?,
            }),
            _ => None,
        }
    }
}

/// A validated weight blob borrowed from its file; see the [module docs](self).
#[derive(Debug, Clone, PartialEq)]
pub struct Blob<'a> {
    body: BlobBody<'a>,
}

impl<'a> Blob<'a> {
    /// Reads and validates the blob in `bytes`, borrowing every name and tensor from it (works
    /// on the `&'static [u8]` of `include_bytes!`).
    ///
    /// Errors: the [`BlobError`] of the first failed check of the [module docs](self).
    ///
    /// ```
    /// use alpha_core::blob::{self, Blob, BlobBody, BlobError, TensorRecord};
    /// use alpha_core::nn::Precision;
    /// use alpha_core::observation::FeatureScales;
    /// use alpha_core::NetConfig;
    ///
    /// // A file for the default network with every value zero, as the trainer would write one.
    /// let config = NetConfig::default();
    /// let specs = config.tensors()?;
    /// let zeros = vec![0u8; specs.iter().map(|s| 4 * s.shape.len()).max().unwrap_or(0)];
    /// let body = BlobBody {
    ///     config,
    ///     scales: FeatureScales::default(),
    ///     precision: Precision::F32,
    ///     tensors: specs
    ///         .iter()
    ///         .map(|s| TensorRecord::new(s.name.as_str(), s.shape, &[], &zeros[..4 * s.shape.len()]))
    ///         .collect::<Result<_, _>>()?,
    /// };
    /// let mut file = vec![0; blob::encoded_len(&body)?];
    /// blob::encode(&body, &mut file)?;
    ///
    /// let weights = Blob::read(&file)?;
    /// assert_eq!(weights.config(), &config);
    /// assert_eq!(weights.tensors().len(), specs.len());
    ///
    /// // One flipped bit of the payload fails the CRC.
    /// let mut corrupt = file.clone();
    /// corrupt[blob::HEADER_LEN] ^= 1;
    /// assert!(matches!(Blob::read(&corrupt), Err(BlobError::Checksum { .. })));
    /// # Ok::<(), BlobError>(())
    /// ```
    pub fn read(bytes: &'a [u8]) -> Result<Blob<'a>, BlobError> {
        let min = HEADER_LEN + TRAILER_LEN;
        let too_short = BlobError::TooShort { len: bytes.len(), min };
        let (header, rest) = bytes.split_at_checked(HEADER_LEN).ok_or(too_short)?;
        let actual = rest.len().checked_sub(TRAILER_LEN).ok_or(too_short)?;
        let (payload, trailer) = rest.split_at_checked(actual).ok_or(too_short)?;
        let magic: [u8; 4] = array(header, 0).ok_or(too_short)?;
        if magic != MAGIC {
            return Err(BlobError::BadMagic { found: magic });
        }
        let version = u16::from_le_bytes(array(header, 4).ok_or(too_short)?);
        if version != FORMAT_VERSION {
            return Err(BlobError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let declared = u32::from_le_bytes(array(header, 6).ok_or(too_short)?);
        if usize::try_from(declared).ok() != Some(actual) {
            return Err(BlobError::LengthMismatch { declared, actual });
        }
        let stored = u32::from_le_bytes(array(trailer, 0).ok_or(too_short)?);
        let computed = CRC32.checksum(payload);
        if stored != computed {
            return Err(BlobError::Checksum { stored, computed });
        }
        let (body, left) =
            postcard::take_from_bytes::<BlobBody<'a>>(payload).map_err(|e| BlobError::Decode(postcard_reason(&e)))?;
        if !left.is_empty() {
            return Err(BlobError::TrailingBytes { count: left.len() });
        }
        validate(&body)?;
        Ok(Blob { body })
    }

    /// The whole decoded payload.
    pub fn body(&self) -> &BlobBody<'a> {
        &self.body
    }

    /// The network's configuration (validated).
    pub fn config(&self) -> &NetConfig {
        &self.body.config
    }

    /// The scales of the network's inputs (finite and positive).
    pub fn feature_scales(&self) -> &FeatureScales {
        &self.body.scales
    }

    /// How the matrices are stored.
    pub fn precision(&self) -> Precision {
        self.body.precision
    }

    /// Every tensor, in the order of [`NetConfig::tensors`].
    pub fn tensors(&self) -> &[TensorRecord<'a>] {
        &self.body.tensors
    }

    /// The weight matrix `name`, borrowed from the file.
    ///
    /// Errors: [`BlobError::MissingTensor`]; [`BlobError::NotAMatrix`] for a vector.
    pub fn matrix(&self, name: &str) -> Result<Matrix<'a>, BlobError> {
        let (name, record) = self.find(name)?;
        self.matrix_of(name, record)
    }

    /// The f32 vector `name` (bias, LayerNorm gain or shift), borrowed from the file.
    ///
    /// Errors: [`BlobError::MissingTensor`]; [`BlobError::NotAVector`] for a matrix.
    pub fn vector(&self, name: &str) -> Result<Vector<'a>, BlobError> {
        let (name, record) = self.find(name)?;
        vector_of(name, record)
    }

    /// The view of the matrix `record` (its lengths were checked by [`Blob::read`]).
    fn matrix_of(&self, name: TensorName, record: &TensorRecord<'a>) -> Result<Matrix<'a>, BlobError> {
        let Some(Shape::Matrix { rows, cols }) = record.shape() else {
            return Err(BlobError::NotAMatrix { name });
        };
        match self.body.precision {
            Precision::F32 => {
                Matrix::new_f32(rows, cols, record.data).map_err(|_| data_length(name, record, 4 * rows * cols))
            }
            Precision::Int8 => Matrix::new_int8(rows, cols, record.data, record.scales)
                .map_err(|_| data_length(name, record, rows * cols)),
        }
    }

    /// The record of the tensor `spec` names, which must have the shape `spec` declares.
    fn declared(&self, spec: &TensorSpec) -> Result<(TensorName, &TensorRecord<'a>), BlobError> {
        let (name, record) = self.find(spec.name.as_str())?;
        if record.shape() == Some(spec.shape) {
            Ok((name, record))
        } else {
            Err(BlobError::NotAsDeclared {
                name,
                declared: spec.shape,
            })
        }
    }

    /// The name and record of the tensor `name`.
    fn find(&self, name: &str) -> Result<(TensorName, &TensorRecord<'a>), BlobError> {
        let name = TensorName::new(format_args!("{name}")).ok_or(ConfigError::NameTooLong)?;
        let record = self
            .body
            .tensors
            .iter()
            .find(|t| name == *t.name)
            .ok_or(BlobError::MissingTensor { name })?;
        Ok((name, record))
    }
}

/// The view of the vector `record` (its length was checked by [`Blob::read`]).
fn vector_of<'a>(name: TensorName, record: &TensorRecord<'a>) -> Result<Vector<'a>, BlobError> {
    let Some(Shape::Vector { len }) = record.shape() else {
        return Err(BlobError::NotAVector { name });
    };
    Vector::new(len, record.data).map_err(|_| data_length(name, record, 4 * len))
}

/// A [`BlobError::DataLength`] for `record`.
fn data_length(name: TensorName, record: &TensorRecord<'_>, expected: usize) -> BlobError {
    BlobError::DataLength {
        name,
        expected,
        found: record.data.len(),
    }
}

/// The blob as the source of the layers' tensors ([`Weights::read`]): each declared tensor must
/// be in the blob with the declared shape.
impl<'a> TensorSource<'a> for &Blob<'a> {
    type Error = BlobError;

    fn matrix(&mut self, spec: TensorSpec) -> Result<Matrix<'a>, BlobError> {
        let (name, record) = self.declared(&spec)?;
        self.matrix_of(name, record)
    }

    fn vector(&mut self, spec: TensorSpec) -> Result<Vector<'a>, BlobError> {
        let (name, record) = self.declared(&spec)?;
        vector_of(name, record)
    }

    fn name(&mut self, parts: core::fmt::Arguments<'_>) -> Result<TensorName, BlobError> {
        Ok(TensorName::new(parts).ok_or(ConfigError::NameTooLong)?)
    }
}

/// Exact length in bytes of the file [`encode`] writes for `body` (header, payload, trailer).
/// The body is not validated.
///
/// Errors: [`BlobError::Encode`] if postcard cannot size it; [`BlobError::TooLarge`].
pub fn encoded_len(body: &BlobBody<'_>) -> Result<usize, BlobError> {
    let payload = postcard::experimental::serialized_size(body).map_err(|e| BlobError::Encode(postcard_reason(&e)))?;
    payload
        .checked_add(HEADER_LEN + TRAILER_LEN)
        .ok_or(BlobError::TooLarge { len: payload })
}

/// Writes the blob of `body` into `out` (see the [module docs](self) for the layout) and returns
/// its length, [`encoded_len`]. The body passes the same checks as [`Blob::read`] first, so the
/// file written always reads back.
///
/// Errors: any [`BlobError`] of the validation; [`BlobError::TooLarge`] for a payload beyond
/// `u32::MAX` bytes; [`BlobError::BufferTooSmall`] when `out` is shorter than the file.
pub fn encode(body: &BlobBody<'_>, out: &mut [u8]) -> Result<usize, BlobError> {
    validate(body)?;
    let total = encoded_len(body)?;
    let payload_len = total - HEADER_LEN - TRAILER_LEN;
    let declared = u32::try_from(payload_len).map_err(|_| BlobError::TooLarge { len: payload_len })?;
    let too_small = BlobError::BufferTooSmall {
        needed: total,
        got: out.len(),
    };
    let file = out.get_mut(..total).ok_or(too_small)?;
    let (header, rest) = file.split_at_mut_checked(HEADER_LEN).ok_or(too_small)?;
    let (payload, trailer) = rest.split_at_mut_checked(payload_len).ok_or(too_small)?;
    for (dst, src) in header.iter_mut().zip(
        MAGIC
            .iter()
            .chain(&FORMAT_VERSION.to_le_bytes())
            .chain(&declared.to_le_bytes()),
    ) {
        *dst = *src;
    }
    let written = postcard::to_slice(body, payload)
        .map_err(|e| BlobError::Encode(postcard_reason(&e)))?
        .len();
    if written != payload_len {
        return Err(BlobError::Encode(
            "the payload's size changed between sizing and writing",
        ));
    }
    trailer.copy_from_slice(&CRC32.checksum(payload).to_le_bytes());
    Ok(total)
}

/// The `N` bytes of `bytes` at `at`.
fn array<const N: usize>(bytes: &[u8], at: usize) -> Option<[u8; N]> {
    bytes.get(at..at.checked_add(N)?)?.try_into().ok()
}

/// A short reason for a postcard error.
fn postcard_reason(e: &postcard::Error) -> &'static str {
    match e {
        postcard::Error::DeserializeUnexpectedEnd => "the payload ends inside a value",
        postcard::Error::DeserializeBadVarint => "a malformed variable-length integer",
        postcard::Error::DeserializeBadBool => "a boolean that is neither 0 nor 1",
        postcard::Error::DeserializeBadUtf8 => "a tensor name that is not UTF-8",
        postcard::Error::DeserializeBadEnum => "a malformed enum discriminant",
        postcard::Error::SerdeDeCustom => {
            "a value outside its type (an unknown precision, more than MAX_TENSORS tensors or more \
             than two dimensions)"
        }
        postcard::Error::SerializeBufferFull => "the output buffer is full",
        _ => "malformed postcard data",
    }
}

/// Every check of [`Blob::read`] after decoding; see the [module docs](self).
fn validate(body: &BlobBody<'_>) -> Result<(), BlobError> {
    let FeatureScales { distance, variance } = body.scales;
    let specs = body.config.tensors()?;
    if !(distance.is_finite() && distance > 0.0 && variance.is_finite() && variance > 0.0) {
        return Err(BlobError::FeatureScales);
    }
    if specs.len() != body.tensors.len() {
        return Err(BlobError::TensorCount {
            expected: specs.len(),
            found: body.tensors.len(),
        });
    }
    for (index, (spec, record)) in specs.iter().zip(&body.tensors).enumerate() {
        let name = spec.name;
        if name != *record.name {
            return Err(BlobError::TensorName { index, expected: name });
        }
        let found = record.shape();
        if found != Some(spec.shape) {
            return Err(BlobError::TensorShape {
                name,
                expected: spec.shape,
                found,
            });
        }
        // The sizes come from a validated configuration: far from overflowing.
        let int8_matrix = body.precision == Precision::Int8 && matches!(spec.shape, Shape::Matrix { .. });
        let (data, scales) = match spec.shape {
            Shape::Matrix { rows, cols } if int8_matrix => (rows * cols, 4 * rows),
            shape => (4 * shape.len(), 0),
        };
        if record.data.len() != data {
            return Err(data_length(name, record, data));
        }
        if record.scales.len() != scales {
            return Err(BlobError::ScalesLength {
                name,
                expected: scales,
                found: record.scales.len(),
            });
        }
        if let Some(row) = f32s(record.scales).position(|s| !(s.is_finite() && s >= 0.0)) {
            return Err(BlobError::BadScale { name, row });
        }
        if !int8_matrix && let Some(element) = f32s(record.data).position(|v| !v.is_finite()) {
            return Err(BlobError::NonFinite { name, element });
        }
    }
    Ok(())
}

/// The little-endian f32 values of `bytes`.
fn f32s(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|b| array::<4>(b, 0).map_or(f32::NAN, f32::from_le_bytes))
}
