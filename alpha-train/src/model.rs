//! Weight blobs on the host: a seeded random initialisation, symmetric per-row int8
//! quantization, and reading and writing blob files.
//!
//! The blob format itself (postcard body, magic, version, checksum) is `alpha-core`'s
//! [`blob`](alpha_core::blob) module; this module only builds the tensors and calls its
//! [`encode`] and [`Blob::read`].
//!
//! # Random initialisation ([`random_blob`])
//! One ChaCha8 generator seeded with `seed` draws every value, tensor by tensor in
//! [`NetConfig::tensors`] order, row-major, so the same seed and configuration always give the
//! same bytes:
//! - a weight matrix: uniform in `±1/√fan-in` (the bound of PyTorch's default
//!   `Linear`/`Conv2d` initialisation; [`TensorSpec::fan_in`](alpha_core::net_config::TensorSpec::fan_in):
//!   `cols`, a convolution's `in · kh · kw`, and `rows` for the transposed graph embeddings);
//! - a LayerNorm gain (name ending in `.gain`): 1; a LayerNorm shift (`.bias` of an `ln…`
//!   part): 0;
//! - any other bias: uniform in `±1/√fan-in` of its layer, the matrix just before it in the
//!   table (for `lstm.bias`, `lstm.w_hh`).
//!
//! # Named tensors ([`f32_blob`], [`blob_tensors`], [`tensor_table`])
//! The trainer's side of the contract: a blob built from tensors given by name (the export of
//! a trained network), a blob's tensors read back as named f32 values (its import), and the
//! table of names and stored shapes a configuration declares.
//!
//! # K, the intent records the network sees ([`set_intent_records`])
//! A blob with another `max_agents` and the same bytes otherwise (`alpha model set
//! --intent-records`).
//!
//! # Quantization ([`quantize`])
//! Symmetric, one scale per row (output channel): `s = max|w| / 127`,
//! `q = round(w / s)` (half away from zero) clamped to `±127`, so the weight the int8 kernels
//! use is `q · s`, within `s / 2` of `w`. A row of zeros gets `s = 0` and `q = 0`.

use std::path::{Path, PathBuf};

use alpha_core::ConfigError;
use alpha_core::blob::{Blob, BlobBody, TensorRecord, encode, encoded_len};
use alpha_core::capacity::MAX_AGENTS;
use alpha_core::net_config::{NetConfig, Shape};
use alpha_core::nn::Precision;
use alpha_core::observation::FeatureScales;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::file::{self, FileError};

/// Why [`quantize`] refused a matrix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QuantizeError {
    /// The weights are not `rows · cols` long.
    #[error("a {rows} × {cols} matrix needs {} weights, got {got}", rows * cols)]
    WeightCount {
        /// Rows of the matrix.
        rows: usize,
        /// Columns of the matrix.
        cols: usize,
        /// Weights given.
        got: usize,
    },
    /// A weight is NaN or infinite.
    #[error("weight ({row}, {col}) is {value}: only finite weights can be quantized")]
    NotFinite {
        /// Its row.
        row: usize,
        /// Its column.
        col: usize,
        /// Its value.
        value: f32,
    },
}

/// What can go wrong making, converting, reading or writing a weight blob.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// `alpha-core` refused the network configuration.
    #[error(transparent)]
    Config(#[from] alpha_core::ConfigError),
    /// `alpha-core` refused the blob, or could not encode it.
    #[error(transparent)]
    Blob(#[from] alpha_core::BlobError),
    /// A matrix of a tensor cannot be quantized.
    #[error("tensor {tensor} cannot be quantized")]
    Quantize {
        /// The tensor's name.
        tensor: String,
        /// Why.
        source: QuantizeError,
    },
    /// [`quantize_blob`] was given an int8 blob.
    #[error("the blob is already int8")]
    AlreadyInt8,
    /// More tensors than a blob holds.
    #[error("more tensors than a blob holds ({count})")]
    TooManyTensors {
        /// Tensors given.
        count: usize,
    },
    /// [`f32_blob`] was given no values for a tensor of the configuration.
    #[error("no values for tensor {name}")]
    MissingTensor {
        /// The tensor's name.
        name: String,
    },
    /// [`f32_blob`] was given a tensor the configuration does not declare (or one twice).
    #[error("tensor {name} is not in the configuration's table, or given twice")]
    UnexpectedTensor {
        /// The tensor's name.
        name: String,
    },
    /// [`f32_blob`] was given the wrong number of values for a tensor.
    #[error("tensor {name} has {expected} values, got {got}")]
    TensorLength {
        /// The tensor's name.
        name: String,
        /// Values its shape holds.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// Reading or writing a blob file failed.
    #[error(transparent)]
    Io(#[from] FileError),
    /// A blob file is corrupt, truncated or inconsistent.
    #[error("{}: not a valid blob", path.display())]
    InvalidBlob {
        /// The file.
        path: PathBuf,
        /// [`Blob::read`]'s error.
        source: alpha_core::BlobError,
    },
}

/// One tensor's bytes, owned, in blob layout (f32 little-endian, or int8 values and per-row f32
/// scales).
#[derive(Debug, Clone)]
struct OwnedTensor {
    name: String,
    shape: Shape,
    scales: Vec<u8>,
    data: Vec<u8>,
}

/// f32 values as little-endian bytes.
fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Little-endian bytes as f32 values (the length is a multiple of 4 in a blob that was read).
fn f32_values(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Whether a vector tensor is a LayerNorm shift (`….ln1.bias`, `….ln2.bias`).
fn is_norm_shift(name: &str) -> bool {
    name.rsplit('.').nth(1).is_some_and(|part| part.starts_with("ln")) && name.ends_with(".bias")
}

/// A whole blob file of seeded random weights for `config`, its matrices stored at `precision`
/// (int8 ones quantized with [`quantize`]); see the [module docs](self) for the distribution.
/// The feature scales are [`FeatureScales::default`].
///
/// Errors: an invalid configuration, or an encoder error.
pub fn random_blob(config: &NetConfig, seed: u64, precision: Precision) -> Result<Vec<u8>, ModelError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tensors = Vec::new();
    let mut fan_in = 1usize;
    for spec in config.tensors()? {
        let name = spec.name.as_str().to_owned();
        let tensor = match spec.shape {
            Shape::Matrix { rows, cols } => {
                fan_in = spec.fan_in().max(1);
                let bound = 1.0 / (fan_in as f32).sqrt();
                let weights: Vec<f32> = (0..rows * cols).map(|_| rng.random_range(-bound..bound)).collect();
                let shape = spec.shape;
                match precision {
                    Precision::F32 => OwnedTensor {
                        name,
                        shape,
                        scales: Vec::new(),
                        data: f32_bytes(&weights),
                    },
                    Precision::Int8 => {
                        let (data, scales) = quantize(&weights, rows, cols).map_err(|source| ModelError::Quantize {
                            tensor: name.clone(),
                            source,
                        })?;
                        OwnedTensor {
                            name,
                            shape,
                            scales,
                            data,
                        }
                    }
                }
            }
            Shape::Vector { len } => {
                let values: Vec<f32> = if name.ends_with(".gain") {
                    vec![1.0; len]
                } else if is_norm_shift(&name) {
                    vec![0.0; len]
                } else {
                    let bound = 1.0 / (fan_in as f32).sqrt();
                    (0..len).map(|_| rng.random_range(-bound..bound)).collect()
                };
                OwnedTensor {
                    shape: spec.shape,
                    name,
                    scales: Vec::new(),
                    data: f32_bytes(&values),
                }
            }
        };
        tensors.push(tensor);
    }
    encode_tensors(config, &FeatureScales::default(), precision, &tensors)
}

/// One tensor's values by name: f32, row-major in the blob's layout (`[rows, cols]` as
/// [`NetConfig::tensors`] declares it, the graph embeddings `[features, d]`). What the trainer
/// exports to and imports from a blob.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    /// Dotted name, as in [`NetConfig::tensors`].
    pub name: String,
    /// Its values, `shape.len()` of them.
    pub values: Vec<f32>,
}

/// Builds an f32 blob file from named tensors: the one way the trainer exports a network, so
/// that export is a copy. `tensors` may come in any order; every tensor of
/// `config.tensors()` must be there once with its number of values, and nothing else. The result
/// is validated with [`Blob::read`] (which refuses non-finite values).
///
/// Errors: an invalid configuration, a missing, unexpected or mis-sized tensor, or the blob
/// error of a non-finite value.
pub fn f32_blob(config: &NetConfig, scales: &FeatureScales, tensors: &[NamedTensor]) -> Result<Vec<u8>, ModelError> {
    let specs = config.tensors()?;
    let mut given: std::collections::HashMap<&str, &NamedTensor> = std::collections::HashMap::new();
    for t in tensors {
        let declared = specs.iter().any(|s| s.name.as_str() == t.name);
        if !declared || given.insert(t.name.as_str(), t).is_some() {
            return Err(ModelError::UnexpectedTensor { name: t.name.clone() });
        }
    }
    let mut owned = Vec::with_capacity(specs.len());
    for spec in &specs {
        let name = spec.name.as_str();
        let t = given
            .get(name)
            .ok_or_else(|| ModelError::MissingTensor { name: name.to_owned() })?;
        if t.values.len() != spec.shape.len() {
            return Err(ModelError::TensorLength {
                name: name.to_owned(),
                expected: spec.shape.len(),
                got: t.values.len(),
            });
        }
        owned.push(OwnedTensor {
            name: name.to_owned(),
            shape: spec.shape,
            scales: Vec::new(),
            data: f32_bytes(&t.values),
        });
    }
    let bytes = encode_tensors(config, scales, Precision::F32, &owned)?;
    Blob::read(&bytes)?;
    Ok(bytes)
}

/// A blob's contents as named f32 tensors: what [`f32_blob`] takes, for importing a blob into the
/// trainer (resuming, fine-tuning, tests).
#[derive(Debug, Clone, PartialEq)]
pub struct BlobTensors {
    /// The network configuration.
    pub config: NetConfig,
    /// The feature scales.
    pub scales: FeatureScales,
    /// The precision the blob was stored at.
    pub precision: Precision,
    /// Every tensor in blob order; int8 matrices dequantized (`q · s`, the weight the int8
    /// kernels use).
    pub tensors: Vec<NamedTensor>,
}

/// Reads every tensor of the blob `bytes` as f32 values; see [`BlobTensors`].
///
/// Errors: `bytes` is not a valid blob ([`Blob::read`]'s error).
pub fn blob_tensors(bytes: &[u8]) -> Result<BlobTensors, ModelError> {
    let blob = Blob::read(bytes)?;
    let tensors = blob
        .tensors()
        .iter()
        .map(|record| {
            let values = if record.scales.is_empty() {
                f32_values(record.data)
            } else {
                let scales = f32_values(record.scales);
                let cols = record.data.len() / scales.len().max(1);
                record
                    .data
                    .iter()
                    .enumerate()
                    .map(|(i, &q)| f32::from(q as i8) * scales.get(i / cols.max(1)).copied().unwrap_or(0.0))
                    .collect()
            };
            NamedTensor {
                name: record.name.to_owned(),
                values,
            }
        })
        .collect();
    Ok(BlobTensors {
        config: *blob.config(),
        scales: *blob.feature_scales(),
        precision: blob.precision(),
        tensors,
    })
}

/// One row of the machine-readable tensor table ([`tensor_table`], `alpha model info --json`).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct TensorInfo {
    /// Dotted name.
    pub name: String,
    /// `[rows, cols]` for a matrix, `[len]` for a vector, as stored.
    pub shape: Vec<usize>,
    /// Whether the matrix is stored `[inputs, outputs]` (the graph embeddings).
    pub transposed: bool,
}

/// The tensor table of `config` in blob order, names and stored shapes: the contract a trainer
/// outside this crate builds its network from.
///
/// Errors: an invalid configuration.
pub fn tensor_table(config: &NetConfig) -> Result<Vec<TensorInfo>, ModelError> {
    Ok(config
        .tensors()?
        .iter()
        .map(|spec| TensorInfo {
            name: spec.name.as_str().to_owned(),
            shape: match spec.shape {
                Shape::Matrix { rows, cols } => vec![rows, cols],
                Shape::Vector { len } => vec![len],
            },
            transposed: spec.transposed,
        })
        .collect())
}

/// Quantizes the row-major `rows × cols` f32 matrix `weights` to int8, symmetric per row (see
/// the [module docs](self)). Returns the `rows · cols` int8 values (two's complement bytes) and
/// the `rows` scales (f32 little-endian), the layout of an int8 matrix in a blob.
///
/// Errors: `weights` not `rows · cols` long, or a weight that is not finite.
pub fn quantize(weights: &[f32], rows: usize, cols: usize) -> Result<(Vec<u8>, Vec<u8>), QuantizeError> {
    if weights.len() != rows * cols {
        return Err(QuantizeError::WeightCount {
            rows,
            cols,
            got: weights.len(),
        });
    }
    if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
        return Err(QuantizeError::NotFinite {
            row: i / cols.max(1),
            col: i % cols.max(1),
            value: weights[i],
        });
    }
    let mut data = Vec::with_capacity(rows * cols);
    let mut scales = Vec::with_capacity(4 * rows);
    if cols == 0 {
        scales.resize(4 * rows, 0);
        return Ok((data, scales));
    }
    for row in weights.chunks_exact(cols) {
        let max = row.iter().fold(0.0f32, |m, w| m.max(w.abs()));
        let s = max / 127.0;
        scales.extend_from_slice(&s.to_le_bytes());
        data.extend(row.iter().map(|w| {
            if s == 0.0 {
                0
            } else {
                // `round` rounds half away from zero; the clamp keeps −128 out.
                (w / s).round().clamp(-127.0, 127.0) as i8 as u8
            }
        }));
    }
    Ok((data, scales))
}

/// Quantizes every matrix of the f32 blob `bytes` with [`quantize`] and returns the int8 blob
/// with the same configuration, feature scales, vectors and tensor order.
///
/// Errors: `bytes` is not a valid blob ([`Blob::read`]'s error), or is already int8.
pub fn quantize_blob(bytes: &[u8]) -> Result<Vec<u8>, ModelError> {
    let blob = Blob::read(bytes)?;
    if blob.precision() == Precision::Int8 {
        return Err(ModelError::AlreadyInt8);
    }
    let mut tensors = Vec::new();
    // A blob that was read holds its configuration's tensors, in order.
    for (spec, record) in blob.config().tensors()?.iter().zip(blob.tensors()) {
        let (scales, data) = match spec.shape {
            Shape::Matrix { rows, cols } => {
                let (data, scales) =
                    quantize(&f32_values(record.data), rows, cols).map_err(|source| ModelError::Quantize {
                        tensor: record.name.to_owned(),
                        source,
                    })?;
                (scales, data)
            }
            _ => (Vec::new(), record.data.to_vec()),
        };
        tensors.push(OwnedTensor {
            name: record.name.to_owned(),
            shape: spec.shape,
            scales,
            data,
        });
    }
    encode_tensors(blob.config(), blob.feature_scales(), Precision::Int8, &tensors)
}

/// The blob `bytes` with K, the intent records its network sees ([`NetConfig::max_agents`]: the
/// own record and the K − 1 nearest others), set to `records`; everything else (feature
/// scales, precision, every tensor byte) as it was. No tensor's shape depends on K, so this
/// measures a trained network at another K without retraining.
///
/// Errors: `bytes` is not a valid blob; [`ConfigError::OutOfRange`] for `records` outside
/// `1..=MAX_AGENTS`.
pub fn set_intent_records(bytes: &[u8], records: usize) -> Result<Vec<u8>, ModelError> {
    let blob = Blob::read(bytes)?;
    let out_of_range = ConfigError::OutOfRange {
        field: "max_agents",
        value: records,
        min: 1,
        max: MAX_AGENTS,
    };
    let config = NetConfig {
        max_agents: u16::try_from(records).map_err(|_| out_of_range)?,
        ..*blob.config()
    };
    config.validate()?;
    let mut body = blob.body().clone();
    body.config = config;
    let mut out = vec![0; encoded_len(&body)?];
    let len = encode(&body, &mut out)?;
    out.truncate(len);
    Ok(out)
}

/// Encodes owned tensors (in [`NetConfig::tensors`] order) into a whole blob file.
fn encode_tensors(
    config: &NetConfig,
    scales: &FeatureScales,
    precision: Precision,
    tensors: &[OwnedTensor],
) -> Result<Vec<u8>, ModelError> {
    let mut body = BlobBody {
        config: *config,
        scales: *scales,
        precision,
        tensors: Default::default(),
    };
    for t in tensors {
        let record = TensorRecord::new(&t.name, t.shape, &t.scales, &t.data)?;
        body.tensors
            .push(record)
            .map_err(|_| ModelError::TooManyTensors { count: tensors.len() })?;
    }
    let mut out = vec![0; encoded_len(&body)?];
    let len = encode(&body, &mut out)?;
    out.truncate(len);
    Ok(out)
}

/// Bytes of a blob's tensor payload for `config` at `precision`: f32 is 4 bytes a parameter;
/// int8 is 1 byte a matrix weight plus a 4-byte scale a matrix row, and 4 bytes a vector value.
/// The file adds its header and tensor table.
///
/// Errors: an invalid configuration.
pub fn payload_bytes(config: &NetConfig, precision: Precision) -> Result<usize, ModelError> {
    Ok(config
        .tensors()?
        .iter()
        .map(|t| match (t.shape, precision) {
            (Shape::Matrix { rows, cols }, Precision::Int8) => rows * cols + 4 * rows,
            (shape, _) => 4 * shape.len(),
        })
        .sum())
}

/// Reads the blob file `path` and validates it with [`Blob::read`]; returns its bytes.
///
/// Errors name the file: it cannot be read, or it is not a valid blob (corrupt, truncated or
/// inconsistent; the typed error says which).
pub fn load(path: &Path) -> Result<Vec<u8>, ModelError> {
    let bytes = file::read(path)?;
    Blob::read(&bytes).map_err(|source| ModelError::InvalidBlob {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(bytes)
}

/// Writes blob bytes to `path` atomically (a temporary file renamed into place): a failure
/// leaves nothing behind and `path` as it was.
///
/// Errors name the file.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), ModelError> {
    Ok(file::write(path, bytes)?)
}
