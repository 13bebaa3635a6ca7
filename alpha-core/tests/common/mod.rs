//! Test support shared by the test files: the seeded generator, drawn and random grids, distance
//! fields, the shared MovingAI maps, the weight quantizer and random weight blobs. Each file that
//! uses it declares `mod common;`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use alpha_core::blob::{BlobBody, TensorRecord, encode};
use alpha_core::net_config::{NetConfig, Shape};
use alpha_core::nn::Precision;
use alpha_core::observation::FeatureScales;
use alpha_core::{Action, Cell, HostGrid, HostPibtScratch, PibtSlot, Preferences, distance_field, pibt_step};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------------
// Randomness

/// A small seeded generator (SplitMix64).
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [−1, 1) (24 random bits).
    pub fn signed_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    /// Uniform in [0, 1) (53 random bits).
    pub fn unit_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// Uniform in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }
}

// ---------------------------------------------------------------------------------------------
// Grids and maps

/// The grid drawn by `rows` (`.` free, `@` obstacle).
pub fn grid_from(rows: &[&str]) -> HostGrid {
    HostGrid::from_rows(rows).unwrap()
}

/// Random grids with sides in `min_side..12` and about 25 % obstacles, and their obstacle flags.
pub fn arb_grid(min_side: usize) -> impl Strategy<Value = (HostGrid, Vec<bool>)> {
    (min_side..12, min_side..12).prop_flat_map(|(h, w)| {
        proptest::collection::vec(proptest::bool::weighted(0.25), h * w).prop_map(move |blocked| {
            let mut g = HostGrid::new(h, w).unwrap();
            for (i, b) in blocked.iter().enumerate() {
                g.set_blocked(g.cell(i).unwrap(), *b).unwrap();
            }
            (g, blocked)
        })
    })
}

/// The distance field of `source` on `grid`.
pub fn field(grid: &HostGrid, source: Cell) -> Vec<u16> {
    let mut dist = vec![0; grid.cell_count()];
    let mut queue = vec![0; grid.cell_count()];
    distance_field(grid, source, &mut dist, &mut queue).unwrap();
    dist
}

/// The shared MovingAI maps: `ALPHA_MAPS_DIR`, or `shared/maps` next to the workspace.
pub fn maps_dir() -> PathBuf {
    let dir = std::env::var_os("ALPHA_MAPS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/maps").into());
    assert!(
        dir.is_dir(),
        "map directory {} is missing (set ALPHA_MAPS_DIR)",
        dir.display()
    );
    dir
}

/// The `.map` files of [`maps_dir`], sorted by name.
pub fn map_paths() -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(maps_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "map"))
        .collect();
    paths.sort();
    paths
}

/// A tiny MovingAI `.map` reader: four header lines, then rows; `.`, `G` and `S` are free.
pub fn read_movingai(path: &Path) -> HostGrid {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
    assert_eq!(lines[0].trim(), "type octile", "{}", path.display());
    let number = |line: &str, key: &str| {
        let mut words = line.split_whitespace();
        assert_eq!(words.next(), Some(key), "{}", path.display());
        words.next().unwrap().parse::<usize>().unwrap()
    };
    let (height, width) = (number(lines[1], "height"), number(lines[2], "width"));
    assert_eq!(lines[3].trim(), "map", "{}", path.display());
    let mut grid = HostGrid::new(height, width).unwrap();
    for r in 0..height {
        let row = lines[4 + r].as_bytes();
        assert_eq!(row.len(), width, "{} row {r}", path.display());
        for (c, ch) in row.iter().enumerate() {
            grid.set_blocked(Cell::new(r as u16, c as u16), !matches!(ch, b'.' | b'G' | b'S'))
                .unwrap();
        }
    }
    grid
}

// ---------------------------------------------------------------------------------------------
// Weights

/// The per-row int8 quantization of a `[rows, cols]` matrix, as the trainer writes it:
/// `s = max |w| / 127`, `q = round(w / s)` (0 for an all-zero row). Returns the int8 bytes and
/// the little-endian f32 scales.
pub fn quantize_rows(rows: usize, cols: usize, values: &[f32]) -> (Vec<u8>, Vec<u8>) {
    assert_eq!(values.len(), rows * cols);
    let mut data = Vec::with_capacity(rows * cols);
    let mut scales = Vec::with_capacity(4 * rows);
    for r in 0..rows {
        let row = &values[r * cols..(r + 1) * cols];
        let s = row.iter().fold(0.0f32, |m, v| m.max(v.abs())) / 127.0;
        for v in row {
            let q = if s == 0.0 {
                0
            } else {
                (v / s).round().clamp(-127.0, 127.0) as i8
            };
            data.push(q as u8);
        }
        scales.extend_from_slice(&s.to_le_bytes());
    }
    (data, scales)
}

/// The little-endian bytes of f32 values.
pub fn le_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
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
                let w: Vec<f32> = (0..rows * cols).map(|_| rng.signed_f32() * bound).collect();
                let shape = vec![rows as u32, cols as u32];
                match precision {
                    Precision::F32 => out.push((name, shape, vec![], le_bytes(&w))),
                    Precision::Int8 => {
                        let (data, scales) = quantize_rows(rows, cols, &w);
                        out.push((name, shape, scales, data));
                    }
                }
            }
            Shape::Vector { len } => {
                let gain = name.ends_with(".gain");
                let v: Vec<f32> = (0..len)
                    .map(|_| {
                        if gain {
                            1.0 + 0.1 * rng.signed_f32()
                        } else {
                            0.1 * rng.signed_f32()
                        }
                    })
                    .collect();
                out.push((name, vec![len as u32], vec![], le_bytes(&v)));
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

// ---------------------------------------------------------------------------------------------
// Teams for the shield

/// A random team on `grid`: distinct free start cells (up to `max_agents`), random preference
/// lists (permutations of the five actions) and priorities from a small range, so that ties are
/// common.
pub fn random_team(grid: &HostGrid, seed: u64, max_agents: usize) -> (Vec<Cell>, Vec<Preferences>, Vec<u32>) {
    let mut rng = Rng(seed);
    let free = shuffled_free_cells(grid, &mut rng);
    let agents = if free.is_empty() {
        0
    } else {
        rng.int(1, free.len().min(max_agents))
    };
    let positions = free[..agents].to_vec();
    let preferences = (0..agents)
        .map(|_| {
            let mut p = Action::ALL;
            for i in (1..5).rev() {
                p.swap(i, rng.below(i + 1));
            }
            p
        })
        .collect();
    let priorities = (0..agents).map(|_| rng.below(4) as u32).collect();
    (positions, preferences, priorities)
}

/// The free cells of `grid` in a random order drawn from `rng`.
pub fn shuffled_free_cells(grid: &HostGrid, rng: &mut Rng) -> Vec<Cell> {
    let mut free: Vec<Cell> = (0..grid.cell_count())
        .filter_map(|i| grid.cell(i))
        .filter(|c| grid.is_free(*c))
        .collect();
    for i in (1..free.len()).rev() {
        free.swap(i, rng.below(i + 1));
    }
    free
}

/// The centralized PIBT shield's actions for one step, on fresh buffers.
pub fn centralized_shield(
    grid: &HostGrid,
    positions: &[Cell],
    preferences: &[Preferences],
    priorities: &[u32],
) -> Vec<Action> {
    let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
    let mut scratch = Box::new(HostPibtScratch::new());
    let mut actions = vec![Action::Wait; positions.len()];
    pibt_step(
        grid,
        positions,
        preferences,
        priorities,
        &mut cells,
        &mut scratch,
        &mut actions,
    )
    .unwrap();
    actions
}
