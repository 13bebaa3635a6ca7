//! The map as a graph over cell indices (`row * width + col`), shared by the planners that
//! search it by index: LaCAM's configuration search and the LNS refiner's space-time searches.

use alpha_core::{Cell, HostGrid};

/// The free 4-neighbours of every cell index (empty for an obstacle), in the grid's neighbour
/// order, so that every planner walking the lists breaks ties the same way.
pub(crate) fn adjacency(grid: &HostGrid) -> Vec<Vec<u32>> {
    (0..grid.cell_count())
        .map(|i| match grid.cell(i) {
            Some(cell) if grid.is_free_index(i) => grid
                .free_neighbours(cell)
                .filter_map(|c| grid.index(c).ok())
                .map(|c| c as u32)
                .collect(),
            _ => Vec::new(),
        })
        .collect()
}

/// The index of every cell of `cells`; cells off the map are left out (callers pass cells an
/// instance check has put on the map).
pub(crate) fn indices(grid: &HostGrid, cells: &[Cell]) -> Vec<u32> {
    cells
        .iter()
        .filter_map(|&c| grid.index(c).ok())
        .map(|i| i as u32)
        .collect()
}

/// The cell of index `v` (computed from the width for an index off the grid, which a planner
/// never produces).
pub(crate) fn cell_of(grid: &HostGrid, v: u32) -> Cell {
    let v = v as usize;
    let width = grid.width().max(1);
    grid.cell(v)
        .unwrap_or(Cell::new((v / width) as u16, (v % width) as u16))
}
