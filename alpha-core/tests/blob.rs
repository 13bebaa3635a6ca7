//! The weight blob: round trips, corruption and truncation, typed errors, zero-copy reads.

mod common;

use alpha_core::ConfigError;
use alpha_core::blob::{
    BLOB_SIZE, Blob, BlobBody, BlobError, FORMAT_VERSION, HEADER_LEN, MAGIC, TRAILER_LEN, TensorRecord, encode,
    encoded_len,
};
use alpha_core::capacity::{MAX_AGENTS, MAX_NODES};
use alpha_core::net_config::{NetConfig, Shape, TensorName};
use alpha_core::nn::{Precision, Storage};
use alpha_core::observation::FeatureScales;
use common::Rng;

/// The owned contents of a blob, from which a [`BlobBody`] borrows.
struct Owned {
    config: NetConfig,
    scales: FeatureScales,
    precision: Precision,
    /// (name, shape, scales, data) in tensor order.
    tensors: Vec<(String, Shape, Vec<u8>, Vec<u8>)>,
}

fn owned(config: NetConfig, precision: Precision, seed: u64) -> Owned {
    let mut rng = Rng(seed);
    let tensors = config
        .tensors()
        .unwrap()
        .iter()
        .map(|spec| {
            let (scales, data) = match (spec.shape, precision) {
                (Shape::Matrix { rows, cols }, Precision::Int8) => {
                    let scales = (0..rows)
                        .flat_map(|_| (rng.signed_f32().abs() / 64.0).to_le_bytes())
                        .collect();
                    let data = (0..rows * cols).map(|_| rng.next_u64() as u8).collect();
                    (scales, data)
                }
                (shape, _) => (
                    Vec::new(),
                    (0..shape.len()).flat_map(|_| rng.signed_f32().to_le_bytes()).collect(),
                ),
            };
            (spec.name.as_str().to_owned(), spec.shape, scales, data)
        })
        .collect();
    Owned {
        config,
        scales: FeatureScales {
            distance: 32.0,
            variance: 16.0,
        },
        precision,
        tensors,
    }
}

impl Owned {
    fn body(&self) -> BlobBody<'_> {
        let mut tensors = heapless::Vec::new();
        for (name, shape, scales, data) in &self.tensors {
            tensors
                .push(TensorRecord::new(name, *shape, scales, data).unwrap())
                .unwrap();
        }
        BlobBody {
            config: self.config,
            scales: self.scales,
            precision: self.precision,
            tensors,
        }
    }
}

fn small() -> NetConfig {
    NetConfig {
        cnn_channels: [2, 2],
        cnn_out: 4,
        vector_out: 2,
        embed: 8,
        heads: 2,
        ffn: 8,
        hidden: 4,
        ..NetConfig::default()
    }
}

fn ablation() -> NetConfig {
    NetConfig {
        use_dynamic: false,
        share_encoder: false,
        ..small()
    }
}

fn to_file(body: &BlobBody<'_>) -> Vec<u8> {
    let len = encoded_len(body).unwrap();
    let mut out = vec![0u8; len + 7];
    let n = encode(body, &mut out).unwrap();
    assert_eq!(n, len);
    out.truncate(n);
    out
}

/// A file around an arbitrary payload, with a correct header and CRC (what `encode` refuses to
/// write).
fn raw_file(payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(payload);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// The file of an unvalidated body.
fn raw_body(body: &BlobBody<'_>) -> Vec<u8> {
    raw_file(&payload(body))
}

/// The postcard encoding of `body` (postcard's `alloc` feature is off: into a sized buffer).
fn payload(body: &BlobBody<'_>) -> Vec<u8> {
    let mut buf = vec![0u8; postcard::experimental::serialized_size(body).unwrap()];
    let n = postcard::to_slice(body, &mut buf).unwrap().len();
    buf.truncate(n);
    buf
}

fn blob_error(result: Result<Blob<'_>, BlobError>) -> BlobError {
    match result {
        Err(e) => e,
        Ok(_) => panic!("the blob was accepted"),
    }
}

/// The name of tensor `index` of the [`small`] configuration.
fn spec_name(index: usize) -> TensorName {
    small().tensors().unwrap()[index].name
}

/// `name` as a [`TensorName`].
fn tensor_name(name: &str) -> TensorName {
    TensorName::new(format_args!("{name}")).unwrap()
}

/// Reads `body` from a raw file and (when `encode` refuses it) checks that `encode` gives the
/// same error.
fn rejected(body: &BlobBody<'_>) -> BlobError {
    let file = raw_body(body);
    let e = blob_error(Blob::read(&file));
    let mut out = vec![0u8; file.len() + 64];
    assert_eq!(encode(body, &mut out), Err(e));
    e
}

fn check_round_trip(config: NetConfig, precision: Precision, seed: u64) {
    let owned = owned(config, precision, seed);
    let body = owned.body();
    let file = to_file(&body);
    let blob = Blob::read(&file).unwrap();
    assert_eq!(blob.config(), &config);
    assert_eq!(blob.feature_scales(), &owned.scales);
    assert_eq!(blob.precision(), precision);
    assert_eq!(blob.body(), &body);
    assert_eq!(blob.tensors().len(), owned.tensors.len());
    for (record, (name, shape, scales, data)) in blob.tensors().iter().zip(&owned.tensors) {
        assert_eq!(record.name, name.as_str());
        assert_eq!(record.shape(), Some(*shape));
        assert_eq!(record.scales, &scales[..]);
        assert_eq!(record.data, &data[..]);
        match *shape {
            Shape::Matrix { rows, cols } => {
                let m = blob.matrix(name).unwrap();
                assert_eq!((m.rows(), m.cols()), (rows, cols));
                let (r, c) = (rows - 1, cols / 2);
                let expected = match precision {
                    Precision::F32 => f32::from_le_bytes(data[4 * (r * cols + c)..][..4].try_into().unwrap()),
                    Precision::Int8 => {
                        f32::from(data[r * cols + c] as i8)
                            * f32::from_le_bytes(scales[4 * r..][..4].try_into().unwrap())
                    }
                };
                assert_eq!(m.get(r, c), expected);
                assert_eq!(
                    blob.vector(name),
                    Err(BlobError::NotAVector {
                        name: tensor_name(name)
                    })
                );
            }
            Shape::Vector { len } => {
                let v = blob.vector(name).unwrap();
                assert_eq!(v.len(), len);
                let values: Vec<f32> = v.iter().collect();
                let expected: Vec<f32> = data
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                    .collect();
                assert_eq!(values, expected);
                assert_eq!(
                    blob.matrix(name),
                    Err(BlobError::NotAMatrix {
                        name: tensor_name(name)
                    })
                );
            }
        }
    }
    assert_eq!(
        blob.matrix("no.such.tensor"),
        Err(BlobError::MissingTensor {
            name: tensor_name("no.such.tensor")
        })
    );
    assert_eq!(
        blob.vector("no.such.tensor"),
        Err(BlobError::MissingTensor {
            name: tensor_name("no.such.tensor")
        })
    );
}

#[test]
fn round_trips() {
    for (k, config) in [NetConfig::default(), small(), ablation()].into_iter().enumerate() {
        for precision in [Precision::F32, Precision::Int8] {
            check_round_trip(config, precision, 0x5eed + k as u64);
        }
    }
}

#[test]
fn file_layout() {
    let owned = owned(small(), Precision::Int8, 7);
    let file = to_file(&owned.body());
    assert_eq!(&file[..4], b"ALPH");
    assert_eq!(u16::from_le_bytes([file[4], file[5]]), 1);
    let n = u32::from_le_bytes(file[6..10].try_into().unwrap()) as usize;
    assert_eq!(file.len(), HEADER_LEN + n + TRAILER_LEN);
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&file[HEADER_LEN..HEADER_LEN + n]);
    assert_eq!(file[HEADER_LEN + n..], crc.to_le_bytes());
    assert_eq!(raw_body(&owned.body()), file);
}

fn small_files() -> Vec<Vec<u8>> {
    [(small(), Precision::Int8), (ablation(), Precision::F32)]
        .into_iter()
        .map(|(config, precision)| to_file(&owned(config, precision, 99).body()))
        .collect()
}

#[test]
fn every_single_byte_corruption_is_detected() {
    for file in small_files() {
        for i in 0..file.len() {
            for pattern in [0x01, 0x80, 0xff, 0x5a] {
                let mut bad = file.clone();
                bad[i] ^= pattern;
                let e = blob_error(Blob::read(&bad));
                let expected_kind = match i {
                    0..4 => matches!(e, BlobError::BadMagic { .. }),
                    4..6 => matches!(e, BlobError::UnsupportedVersion { .. }),
                    6..10 => matches!(e, BlobError::LengthMismatch { .. }),
                    _ => matches!(e, BlobError::Checksum { .. }),
                };
                assert!(expected_kind, "byte {i} ^ {pattern:#x}: {e:?}");
            }
        }
    }
}

#[test]
fn every_truncation_is_detected() {
    for file in small_files() {
        for len in 0..file.len() {
            let e = blob_error(Blob::read(&file[..len]));
            if len < HEADER_LEN + TRAILER_LEN {
                assert_eq!(
                    e,
                    BlobError::TooShort {
                        len,
                        min: HEADER_LEN + TRAILER_LEN
                    }
                );
            } else {
                assert!(matches!(e, BlobError::LengthMismatch { .. }), "length {len}: {e:?}");
            }
        }
        // An appended byte too.
        let mut longer = file.clone();
        longer.push(0);
        assert!(matches!(
            blob_error(Blob::read(&longer)),
            BlobError::LengthMismatch { .. }
        ));
    }
}

/// A corrupt payload behind a correct CRC (what the CRC cannot catch) never panics, and any
/// blob it reads still passes validation.
#[test]
fn corrupt_payload_with_matching_crc_never_panics() {
    for file in small_files() {
        let payload = &file[HEADER_LEN..file.len() - TRAILER_LEN];
        for i in 0..payload.len() {
            for pattern in [0x01, 0x80, 0xff] {
                let mut bad = payload.to_vec();
                bad[i] ^= pattern;
                let bad = raw_file(&bad);
                if let Ok(blob) = Blob::read(&bad) {
                    for (spec, record) in blob.config().tensors().unwrap().iter().zip(blob.tensors()) {
                        assert_eq!(record.name, spec.name.as_str());
                        assert_eq!(record.shape(), Some(spec.shape));
                    }
                }
            }
        }
        // Payloads cut short inside a value.
        for len in 0..payload.len() {
            assert!(Blob::read(&raw_file(&payload[..len])).is_err());
        }
    }
}

#[test]
fn wrong_magic_and_version() {
    let file = to_file(&owned(small(), Precision::Int8, 3).body());
    let mut bad = file.clone();
    bad[..4].copy_from_slice(b"ALPX");
    assert_eq!(blob_error(Blob::read(&bad)), BlobError::BadMagic { found: *b"ALPX" });
    let mut bad = file.clone();
    bad[4..6].copy_from_slice(&2u16.to_le_bytes());
    assert_eq!(
        blob_error(Blob::read(&bad)),
        BlobError::UnsupportedVersion {
            found: 2,
            supported: FORMAT_VERSION
        }
    );
    let mut bad = file.clone();
    let n = (file.len() - HEADER_LEN - TRAILER_LEN) as u32;
    bad[6..10].copy_from_slice(&(n + 1).to_le_bytes());
    assert_eq!(
        blob_error(Blob::read(&bad)),
        BlobError::LengthMismatch {
            declared: n + 1,
            actual: n as usize
        }
    );
    let mut bad = file.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0x10;
    let stored = u32::from_le_bytes(bad[last - 3..].try_into().unwrap());
    assert_eq!(
        blob_error(Blob::read(&bad)),
        BlobError::Checksum {
            stored,
            computed: stored ^ 0x1000_0000
        }
    );
}

#[test]
fn payload_errors() {
    let owned = owned(small(), Precision::Int8, 4);
    let mut payload = payload(&owned.body());
    payload.push(0);
    assert_eq!(
        blob_error(Blob::read(&raw_file(&payload))),
        BlobError::TrailingBytes { count: 1 }
    );
    assert!(matches!(blob_error(Blob::read(&raw_file(&[]))), BlobError::Decode(_)));
    assert!(matches!(
        blob_error(Blob::read(&raw_file(&[0xff; 40]))),
        BlobError::Decode(_)
    ));
}

#[test]
fn config_mismatches_have_their_own_errors() {
    let o = owned(small(), Precision::Int8, 5);
    let specs = small().tensors().unwrap();

    let mut body = o.body();
    body.config.max_nodes = MAX_NODES as u16 + 1;
    assert_eq!(
        rejected(&body),
        BlobError::Config(ConfigError::BuildMismatch {
            field: "max_nodes",
            value: MAX_NODES + 1,
            build: MAX_NODES
        })
    );

    // K, the intent records the network sees: any of 1..=MAX_AGENTS, else a typed error.
    for k in [0, MAX_AGENTS + 1] {
        let mut body = o.body();
        body.config.max_agents = k as u16;
        assert_eq!(
            rejected(&body),
            BlobError::Config(ConfigError::OutOfRange {
                field: "max_agents",
                value: k,
                min: 1,
                max: MAX_AGENTS
            })
        );
    }
    for k in [1, 8, MAX_AGENTS] {
        let mut body = o.body();
        body.config.max_agents = k as u16;
        let file = to_file(&body);
        assert_eq!(usize::from(Blob::read(&file).unwrap().config().max_agents), k);
    }

    let mut body = o.body();
    body.config.heads = 3;
    assert!(matches!(rejected(&body), BlobError::Config(_)));

    let mut body = o.body();
    body.scales.distance = 0.0;
    assert_eq!(rejected(&body), BlobError::FeatureScales);
    let mut body = o.body();
    body.scales.variance = f32::NAN;
    assert_eq!(rejected(&body), BlobError::FeatureScales);

    // A blob whose config is another's (its tensors no longer match).
    let mut body = o.body();
    body.config = ablation();
    assert!(matches!(
        rejected(&body),
        BlobError::TensorName { .. } | BlobError::TensorShape { .. } | BlobError::TensorCount { .. }
    ));

    let mut body = o.body();
    body.tensors.pop();
    assert_eq!(
        rejected(&body),
        BlobError::TensorCount {
            expected: specs.len(),
            found: specs.len() - 1
        }
    );

    let mut body = o.body();
    let first = body.tensors[0].clone();
    body.tensors.push(first).unwrap();
    assert_eq!(
        rejected(&body),
        BlobError::TensorCount {
            expected: specs.len(),
            found: specs.len() + 1
        }
    );

    let mut body = o.body();
    body.tensors[3].name = "cnn.conv2.weigth";
    assert_eq!(
        rejected(&body),
        BlobError::TensorName {
            index: 3,
            expected: spec_name(3)
        }
    );

    // Two tensors swapped.
    let mut body = o.body();
    body.tensors.swap(0, 1);
    assert_eq!(
        rejected(&body),
        BlobError::TensorName {
            index: 0,
            expected: spec_name(0)
        }
    );

    // Transposed matrix.
    let mut body = o.body();
    body.tensors[2].shape.reverse();
    let Shape::Matrix { rows, cols } = specs[2].shape else {
        panic!()
    };
    assert_eq!(
        rejected(&body),
        BlobError::TensorShape {
            name: spec_name(2),
            expected: specs[2].shape,
            found: Some(Shape::Matrix { rows: cols, cols: rows })
        }
    );

    // A matrix given as a vector of the same size.
    let mut body = o.body();
    body.tensors[2].shape = heapless::Vec::from_slice(&[(rows * cols) as u32]).unwrap();
    assert_eq!(
        rejected(&body),
        BlobError::TensorShape {
            name: spec_name(2),
            expected: specs[2].shape,
            found: Some(Shape::Vector { len: rows * cols })
        }
    );

    let mut body = o.body();
    body.tensors[1].shape.clear();
    assert_eq!(
        rejected(&body),
        BlobError::TensorShape {
            name: spec_name(1),
            expected: specs[1].shape,
            found: None
        }
    );

    let mut body = o.body();
    let data = body.tensors[1].data;
    body.tensors[1].data = &data[1..];
    let expected = body.tensors[1].data.len() + 1;
    assert_eq!(
        rejected(&body),
        BlobError::DataLength {
            name: spec_name(1),
            expected,
            found: expected - 1
        }
    );

    let mut body = o.body();
    body.tensors[0].scales = &[];
    assert_eq!(
        rejected(&body),
        BlobError::ScalesLength {
            name: spec_name(0),
            expected: 4 * rows_of(specs[0].shape),
            found: 0
        }
    );

    // Scales on a vector.
    let mut body = o.body();
    body.tensors[1].scales = &[0, 0, 0, 0];
    assert_eq!(
        rejected(&body),
        BlobError::ScalesLength {
            name: spec_name(1),
            expected: 0,
            found: 4
        }
    );

    for bad in [-1.0f32, f32::NAN, f32::INFINITY] {
        let mut scales = o.tensors[4].2.clone();
        scales[4..8].copy_from_slice(&bad.to_le_bytes());
        let mut body = o.body();
        body.tensors[4].scales = &scales;
        assert_eq!(
            rejected(&body),
            BlobError::BadScale {
                name: spec_name(4),
                row: 1
            }
        );
    }

    // f32 data in an int8 blob, and int8 data in an f32 blob.
    let f = owned(small(), Precision::F32, 5);
    let mut body = f.body();
    body.precision = Precision::Int8;
    let Shape::Matrix { rows, cols } = specs[0].shape else {
        panic!()
    };
    assert_eq!(
        rejected(&body),
        BlobError::DataLength {
            name: spec_name(0),
            expected: rows * cols,
            found: 4 * rows * cols
        }
    );
    let mut body = o.body();
    body.precision = Precision::F32;
    assert_eq!(
        rejected(&body),
        BlobError::DataLength {
            name: spec_name(0),
            expected: 4 * rows * cols,
            found: rows * cols
        }
    );
}

fn rows_of(shape: Shape) -> usize {
    match shape {
        Shape::Matrix { rows, .. } => rows,
        Shape::Vector { len } => len,
    }
}

#[test]
fn encode_needs_a_large_enough_buffer() {
    let o = owned(small(), Precision::Int8, 6);
    let body = o.body();
    let len = encoded_len(&body).unwrap();
    for short in [0, 1, HEADER_LEN, len - TRAILER_LEN, len - 1] {
        let mut out = vec![0u8; short];
        assert_eq!(
            encode(&body, &mut out),
            Err(BlobError::BufferTooSmall {
                needed: len,
                got: short
            })
        );
    }
    let mut out = vec![0u8; len];
    assert_eq!(encode(&body, &mut out), Ok(len));
    Blob::read(&out).unwrap();
}

#[test]
fn reads_zero_copy_from_static_bytes() {
    let o = owned(small(), Precision::Int8, 8);
    let file: &'static [u8] = Box::leak(to_file(&o.body()).into_boxed_slice());
    let range = file.as_ptr_range();
    let blob: Blob<'static> = Blob::read(file).unwrap();
    let m = blob.matrix("cnn.conv1.weight").unwrap();
    let Storage::Int8 { data, scales } = m.storage() else {
        panic!("not int8")
    };
    assert!(range.contains(&data.as_ptr()) && range.contains(&scales.as_ptr()));
    assert_eq!(data, &o.tensors[0].3[..]);
    for record in blob.tensors() {
        assert!(range.contains(&record.name.as_ptr()));
        assert!(range.contains(&record.data.as_ptr()));
    }

    let f = owned(small(), Precision::F32, 8);
    let file: &'static [u8] = Box::leak(to_file(&f.body()).into_boxed_slice());
    let blob = Blob::read(file).unwrap();
    let Storage::F32(data) = blob.matrix("lstm.w_hh").unwrap().storage() else {
        panic!("not f32")
    };
    assert!(file.as_ptr_range().contains(&data.as_ptr()));
}

#[test]
fn sizes() {
    #[cfg(target_pointer_width = "64")]
    {
        assert_eq!(core::mem::size_of::<Blob<'static>>(), 8240);
        assert_eq!(core::mem::size_of::<TensorRecord<'static>>(), 64);
    }
    assert_eq!(BLOB_SIZE, core::mem::size_of::<Blob<'static>>());
    let o = owned(NetConfig::default(), Precision::Int8, 1);
    let len = to_file(&o.body()).len();
    let params = NetConfig::default().parameters().unwrap();
    // The default int8 blob stays under its 200 KiB budget.
    assert!(len < 200 * 1024, "{len} bytes for {params} parameters");
}

#[test]
fn non_finite_values_are_refused_naming_the_tensor() {
    for (precision, index) in [(Precision::F32, 0), (Precision::F32, 1), (Precision::Int8, 1)] {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut o = owned(small(), precision, 8);
            // Tensor 0 is a matrix (f32 data only in an f32 blob), tensor 1 its bias.
            o.tensors[index].3[4..8].copy_from_slice(&bad.to_le_bytes());
            let e = rejected(&o.body());
            assert_eq!(
                e,
                BlobError::NonFinite {
                    name: spec_name(index),
                    element: 1
                },
                "{precision:?} tensor {index} {bad}"
            );
            assert!(e.to_string().contains(spec_name(index).as_str()), "{e}");
        }
    }
}

#[test]
fn errors_display() {
    let errors = [
        BlobError::TooShort { len: 3, min: 14 },
        BlobError::BadMagic { found: *b"ALPX" },
        BlobError::UnsupportedVersion { found: 2, supported: 1 },
        BlobError::LengthMismatch { declared: 9, actual: 8 },
        BlobError::Checksum { stored: 1, computed: 2 },
        BlobError::Decode("x"),
        BlobError::TrailingBytes { count: 1 },
        BlobError::Config(ConfigError::NameTooLong),
        BlobError::FeatureScales,
        BlobError::TensorCount { expected: 2, found: 1 },
        BlobError::TensorName {
            index: 1,
            expected: spec_name(1),
        },
        BlobError::TensorShape {
            name: spec_name(1),
            expected: Shape::Vector { len: 3 },
            found: None,
        },
        BlobError::DataLength {
            name: spec_name(1),
            expected: 2,
            found: 3,
        },
        BlobError::ScalesLength {
            name: spec_name(1),
            expected: 2,
            found: 3,
        },
        BlobError::BadScale {
            name: spec_name(1),
            row: 0,
        },
        BlobError::MissingTensor { name: spec_name(1) },
        BlobError::NotAMatrix { name: spec_name(1) },
        BlobError::NotAVector { name: spec_name(1) },
        BlobError::NonFinite {
            name: spec_name(1),
            element: 0,
        },
        BlobError::NotAsDeclared {
            name: spec_name(1),
            declared: Shape::Vector { len: 3 },
        },
        BlobError::TooLarge { len: 1 },
        BlobError::Encode("x"),
        BlobError::BufferTooSmall { needed: 2, got: 1 },
    ];
    for e in errors {
        let text = e.to_string();
        assert!(text.len() > 20, "{text}");
    }
    assert_eq!(
        BlobError::TensorShape {
            name: spec_name(2),
            expected: Shape::Matrix { rows: 2, cols: 36 },
            found: Some(Shape::Matrix { rows: 36, cols: 2 }),
        }
        .to_string(),
        "tensor `cnn.conv2.weight` is matrix [36, 2] where the configuration needs matrix [2, 36]"
    );
}
