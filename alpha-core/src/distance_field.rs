//! Breadth-first distance field: the length of a shortest 4-connected path from one cell to
//! every cell of the map, written into a caller buffer. No heap.

use crate::error::Error;
use crate::grid::{Action, Cell, Grid};

/// Distance of a cell that cannot be reached (obstacles included).
pub const UNREACHABLE: u16 = u16::MAX;

/// Fills `dist[i]` with the shortest-path length from `source` to the cell of row-major index
/// `i`, or [`UNREACHABLE`]. `queue` is scratch space for the BFS frontier.
///
/// Both buffers need at least `grid.cell_count()` entries (2 bytes a cell each: 8 KiB each for
/// 64 × 64, 128 KiB each for 256 × 256); entries past that are left alone. Runs in
/// O(cells) time. The distance from a cell to itself is 0; since moves are symmetric, the field
/// of a goal also gives every cell's distance *to* that goal.
pub fn distance_field<const W: usize>(
    grid: &Grid<W>,
    source: Cell,
    dist: &mut [u16],
    queue: &mut [u16],
) -> Result<(), Error> {
    let cells = grid.cell_count();
    for buffer in [&*dist, &*queue] {
        if buffer.len() < cells {
            return Err(Error::BufferTooSmall {
                needed: cells,
                got: buffer.len(),
            });
        }
    }
    let start = grid.index(source)?;
    if !grid.is_free(source) {
        return Err(Error::CellBlocked(source));
    }
    let (dist, queue) = (&mut dist[..cells], &mut queue[..cells]);
    dist.fill(UNREACHABLE);
    let width = grid.width();
    dist[start] = 0;
    // A cell index is below MAX_CELLS = 65 536, so it fits in u16.
    queue[0] = start as u16;
    let (mut head, mut tail) = (0usize, 1usize);
    while head < tail {
        let i = usize::from(queue[head]);
        head += 1;
        let next = dist[i]
            .checked_add(1)
            .filter(|d| *d != UNREACHABLE)
            .ok_or(Error::DistanceOverflow)?;
        let (row, col) = (i / width, i % width);
        let up = row.checked_sub(1).map(|_| i - width);
        let down = (row + 1 < grid.height()).then_some(i + width);
        let left = col.checked_sub(1).map(|_| i - 1);
        let right = (col + 1 < width).then_some(i + 1);
        for j in [up, down, left, right].into_iter().flatten() {
            if dist[j] == UNREACHABLE && grid.is_free_index(j) {
                dist[j] = next;
                // Each cell enters the queue at most once, so tail < cells.
                queue[tail] = j as u16;
                tail += 1;
            }
        }
    }
    Ok(())
}

/// The first move of a shortest path from `cell` to the source of `field` (a field from
/// [`distance_field`] on the same grid): the first of up, down, left, right (the
/// [`Action::MOVES`] order, the one tie-break used everywhere) whose cell is one step closer.
/// [`Action::Wait`] on the source itself, where the source is unreachable, or when `field` is
/// too short for the grid or `cell` is off the map.
pub fn descend<const W: usize>(grid: &Grid<W>, field: &[u16], cell: Cell) -> Action {
    let distance = |c: Cell| grid.index(c).ok().and_then(|i| field.get(i)).copied().unwrap_or(UNREACHABLE);
    let here = distance(cell);
    if here == 0 || here == UNREACHABLE {
        return Action::Wait;
    }
    Action::MOVES
        .into_iter()
        .find(|a| grid.step(cell, *a).is_some_and(|c| grid.is_free(c) && distance(c) < here))
        .unwrap_or(Action::Wait)
}
