//! A plain `Vec<bool>` obstacle map the generators draw on, with 4-connected component labels.

use alpha_core::{Cell, HostGrid};

use super::GenerateError;

/// Label of an obstacle cell in [`Components::label`].
pub(crate) const NO_COMPONENT: u32 = u32::MAX;

/// A `height × width` obstacle map, row-major; `true` is an obstacle.
#[derive(Debug, Clone)]
pub(crate) struct Canvas {
    pub height: usize,
    pub width: usize,
    pub blocked: Vec<bool>,
}

/// The 4-connected regions of free cells of a [`Canvas`].
#[derive(Debug, Clone)]
pub(crate) struct Components {
    /// Region of each cell (numbered in row-major order of their first cell), or
    /// [`NO_COMPONENT`] for obstacles.
    pub label: Vec<u32>,
    /// Number of cells of each region.
    pub sizes: Vec<usize>,
}

impl Components {
    /// Number of regions.
    pub fn count(&self) -> usize {
        self.sizes.len()
    }
}

impl Canvas {
    /// A map whose cells are all obstacles (`blocked`) or all free.
    pub fn filled(height: usize, width: usize, blocked: bool) -> Self {
        Canvas {
            height,
            width,
            blocked: vec![blocked; height * width],
        }
    }

    /// A copy of `grid`'s obstacles.
    pub fn from_grid(grid: &HostGrid) -> Self {
        Canvas {
            height: grid.height(),
            width: grid.width(),
            blocked: (0..grid.cell_count()).map(|i| !grid.is_free_index(i)).collect(),
        }
    }

    /// The [`HostGrid`] with these obstacles.
    pub fn to_grid(&self) -> Result<HostGrid, GenerateError> {
        let mut grid = HostGrid::new(self.height, self.width)?;
        for (i, _) in self.blocked.iter().enumerate().filter(|(_, b)| **b) {
            if let Some(cell) = grid.cell(i) {
                grid.set_blocked(cell, true)?;
            }
        }
        Ok(grid)
    }

    /// Row-major index of `(row, col)`.
    pub fn index(&self, row: usize, col: usize) -> usize {
        row * self.width + col
    }

    /// The cell of row-major index `i` (indices are below 65 536 for any [`HostGrid`]).
    pub fn cell(&self, i: usize) -> Cell {
        Cell::new((i / self.width) as u16, (i % self.width) as u16)
    }

    /// Marks `(row, col)` as an obstacle or free.
    pub fn set(&mut self, row: usize, col: usize, blocked: bool) {
        let i = self.index(row, col);
        self.blocked[i] = blocked;
    }

    /// Marks every cell of `rows × cols` as an obstacle or free.
    pub fn fill_rect(&mut self, rows: core::ops::Range<usize>, cols: core::ops::Range<usize>, blocked: bool) {
        for row in rows {
            for col in cols.clone() {
                self.set(row, col, blocked);
            }
        }
    }

    /// Makes the outermost rows and columns obstacles.
    pub fn wall_border(&mut self) {
        let (h, w) = (self.height, self.width);
        self.fill_rect(0..1, 0..w, true);
        self.fill_rect(h - 1..h, 0..w, true);
        self.fill_rect(0..h, 0..1, true);
        self.fill_rect(0..h, w - 1..w, true);
    }

    /// Whether the cell of index `i` is free.
    pub fn is_free(&self, i: usize) -> bool {
        !self.blocked[i]
    }

    /// Number of free cells.
    pub fn free_count(&self) -> usize {
        self.blocked.iter().filter(|b| !**b).count()
    }

    /// Indices of the in-map 4-neighbours of cell `i`: up, down, left, right.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + use<> {
        let (row, col, w) = (i / self.width, i % self.width, self.width);
        let up = row.checked_sub(1).map(|_| i - w);
        let down = (row + 1 < self.height).then_some(i + w);
        let left = col.checked_sub(1).map(|_| i - 1);
        let right = (col + 1 < w).then_some(i + 1);
        [up, down, left, right].into_iter().flatten()
    }

    /// Labels the 4-connected regions of free cells by breadth-first search.
    pub fn components(&self) -> Components {
        let mut label = vec![NO_COMPONENT; self.blocked.len()];
        let mut sizes = Vec::new();
        let mut queue = Vec::new();
        for seed in 0..self.blocked.len() {
            if !self.is_free(seed) || label[seed] != NO_COMPONENT {
                continue;
            }
            let id = sizes.len() as u32;
            label[seed] = id;
            queue.clear();
            queue.push(seed);
            let mut head = 0;
            while let Some(&i) = queue.get(head) {
                head += 1;
                for j in self.neighbours(i) {
                    if self.is_free(j) && label[j] == NO_COMPONENT {
                        label[j] = id;
                        queue.push(j);
                    }
                }
            }
            sizes.push(queue.len());
        }
        Components { label, sizes }
    }

    /// Fills every free region but the largest (the first one on ties) with obstacles.
    pub fn keep_largest_component(&mut self) {
        let components = self.components();
        let Some(largest) = (0..components.count()).max_by_key(|&c| (components.sizes[c], usize::MAX - c)) else {
            return;
        };
        for (blocked, &label) in self.blocked.iter_mut().zip(&components.label) {
            if label != largest as u32 {
                *blocked = true;
            }
        }
    }

    /// The generators' final repair and check: keeps the largest free region and, where fewer
    /// than 2 free cells are left, frees a neighbour of the free cell (or of cell 0). Returns the
    /// grid, whose free cells then form one region of at least 2 cells.
    pub fn finish(mut self) -> Result<HostGrid, GenerateError> {
        self.keep_largest_component();
        if self.free_count() < 2 {
            let anchor = self.blocked.iter().position(|b| !*b).unwrap_or(0);
            self.blocked[anchor] = false;
            if let Some(next) = self.neighbours(anchor).next() {
                self.blocked[next] = false;
            }
        }
        self.to_grid()
    }
}
