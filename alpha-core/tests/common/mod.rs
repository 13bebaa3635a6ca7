//! Test support shared by the network and robot tests: seeded random weight blobs.
#![allow(dead_code)]

use alpha_core::blob::{BlobBody, TensorRecord, encode};
use alpha_core::net_config::{NetConfig, Shape};
use alpha_core::nn::Precision;
use alpha_core::observation::FeatureScales;

/// A small seeded generator (SplitMix64), uniform in [−1, 1).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }
}

/// Owned tensor bytes of one random model: (name, shape, scales, data).
pub type Tensors = Vec<(String, Vec<u32>, Vec<u8>, Vec<u8>)>;

/// Random weights for `config`: matrices uniform in ±1/√fan-in, biases ±0.1, LayerNorm gains
/// around 1; int8 matrices quantized per row.
pub fn random_tensors(config: &NetConfig, seed: u64, precision: Precision) -> Tensors {
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    for spec in config.tensors().unwrap() {
        let name = spec.name.as_str().to_string();
        match spec.shape {
            Shape::Matrix { rows, cols } => {
                let bound = 1.0 / (spec.fan_in() as f32).sqrt();
                let w: Vec<f32> = (0..rows * cols).map(|_| rng.next_f32() * bound).collect();
                let shape = vec![rows as u32, cols as u32];
                match precision {
                    Precision::F32 => out.push((name, shape, vec![], w.iter().flat_map(|v| v.to_le_bytes()).collect())),
                    Precision::Int8 => {
                        let mut scales = Vec::new();
                        let mut data = Vec::new();
                        for row in w.chunks(cols) {
                            let amax = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                            let s = amax / 127.0;
                            scales.extend_from_slice(&s.to_le_bytes());
                            data.extend(row.iter().map(|v| {
                                if s == 0.0 {
                                    0u8
                                } else {
                                    (v / s).round().clamp(-127.0, 127.0) as i8 as u8
                                }
                            }));
                        }
                        out.push((name, shape, scales, data));
                    }
                }
            }
            Shape::Vector { len } => {
                let gain = name.ends_with(".gain");
                let v: Vec<f32> = (0..len)
                    .map(|_| {
                        if gain {
                            1.0 + 0.1 * rng.next_f32()
                        } else {
                            0.1 * rng.next_f32()
                        }
                    })
                    .collect();
                out.push((
                    name,
                    vec![len as u32],
                    vec![],
                    v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                ));
            }
        }
    }
    out
}

/// A whole random blob for `config`.
pub fn random_blob(config: &NetConfig, seed: u64, precision: Precision) -> Vec<u8> {
    let tensors = random_tensors(config, seed, precision);
    let mut records = heapless::Vec::new();
    for (name, shape, scales, data) in &tensors {
        let record = TensorRecord {
            name,
            shape: shape.iter().copied().collect(),
            scales,
            data,
        };
        assert!(records.push(record).is_ok());
    }
    let body = BlobBody {
        config: *config,
        scales: FeatureScales::default(),
        precision,
        tensors: records,
    };
    let capacity: usize = tensors.iter().map(|t| t.2.len() + t.3.len()).sum::<usize>() + 65536;
    let mut out = vec![0; capacity];
    let len = encode(&body, &mut out).unwrap();
    out.truncate(len);
    out
}
