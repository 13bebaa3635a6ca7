//! PRIMAL-style random maps.

use alpha_core::HostGrid;
use rand::Rng;

use super::canvas::Canvas;
use super::{GenerateError, MapKind, check_size, invalid, seeded_rng};

/// Parameters of [`random_map`].
#[derive(Debug, Clone, PartialEq)]
pub struct RandomParams {
    /// Probability that a cell is an obstacle, in `0..1`; default 0.2.
    pub density: f64,
}

impl Default for RandomParams {
    fn default() -> Self {
        RandomParams { density: 0.2 }
    }
}

/// A `size × size` random map.
///
/// Algorithm, on an `n × n` map with no border walls: every cell independently becomes an
/// obstacle with probability `density`; then only the largest 4-connected free region is kept
/// (the other regions are filled), so the final obstacle density is somewhat above `density`.
pub fn random_map(size: usize, seed: u64, params: &RandomParams) -> Result<HostGrid, GenerateError> {
    let kind = MapKind::Random;
    check_size(kind, size)?;
    if !(0.0..1.0).contains(&params.density) {
        return Err(invalid(
            kind,
            format!("density must be in 0..1, got {}", params.density),
        ));
    }
    let mut rng = seeded_rng(seed);
    let mut canvas = Canvas::filled(size, size, false);
    for blocked in &mut canvas.blocked {
        *blocked = rng.random_bool(params.density);
    }
    canvas.finish()
}
