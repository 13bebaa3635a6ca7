//! Host-side wrappers around `alpha-core`'s observation code: heap scratch, the map graph of a
//! whole map, every agent's observation in a running simulator, and the JSON feature dump.

use alpha_core::{Cell, HostGrid, MapGraph, SkeletonScratch, Thinning};

/// The skeleton and graph nodes of one map, computed once.
#[derive(Debug, Clone)]
pub struct MapFeatures {
    /// The graph nodes.
    pub graph: MapGraph,
    /// The thinning used.
    pub thinning: Thinning,
    skeleton: Vec<u8>,
    width: usize,
}

impl MapFeatures {
    /// Thins `grid`'s free space and extracts its nodes.
    pub fn build(grid: &HostGrid, thinning: Thinning) -> Result<Self, alpha_core::Error> {
        let cells = grid.cell_count();
        let (mut distance, mut order, mut skeleton) = (vec![0u16; cells], vec![0u16; cells], vec![0u8; cells]);
        let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
        let graph = MapGraph::build(grid, thinning, &mut skeleton, &mut scratch)?;
        Ok(MapFeatures {
            graph,
            thinning,
            skeleton,
            width: grid.width(),
        })
    }

    /// The skeleton cells, row-major.
    pub fn skeleton_cells(&self) -> impl Iterator<Item = Cell> + '_ {
        let width = self.width.max(1);
        self.skeleton
            .iter()
            .enumerate()
            .filter(|(_, s)| **s != 0)
            .map(move |(i, _)| Cell::new((i / width) as u16, (i % width) as u16))
    }
}
