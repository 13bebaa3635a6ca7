//! Maze maps: corridors carved by a randomized depth-first search.

use alpha_core::HostGrid;
use rand::Rng;

use super::canvas::Canvas;
use super::{GenerateError, MapKind, below, check_probability, check_size, invalid, seeded_rng};

/// Parameters of [`maze_map`].
#[derive(Debug, Clone, PartialEq)]
pub struct MazeParams {
    /// Width of every corridor, in cells; at least 1, default 1.
    pub corridor_width: usize,
    /// Probability that a wall left closed by the search is opened, in `0..=1`; default 0.1.
    pub loop_fraction: f64,
}

impl Default for MazeParams {
    fn default() -> Self {
        MazeParams {
            corridor_width: 1,
            loop_fraction: 0.1,
        }
    }
}

/// A `size × size` maze.
///
/// Algorithm, on an `n × n` map that starts as all walls: a lattice of `m × m` rooms, each
/// `corridor_width` cells square, one wall cell apart, `m = (n − 1) / (corridor_width + 1)`
/// (rows and columns past the last lattice wall stay walls, so the border is one or two cells
/// thick). A depth-first search from a random lattice room carves a passage to a random unvisited
/// neighbour until every room is visited (a perfect maze, a spanning tree); then every wall still
/// closed between two neighbouring rooms is opened with probability `loop_fraction`, adding loops.
///
/// Errors when a parameter is out of range or the map has room for fewer than 2 × 2 lattice
/// rooms (`size < 2 × corridor_width + 3`).
pub fn maze_map(size: usize, seed: u64, params: &MazeParams) -> Result<HostGrid, GenerateError> {
    let kind = MapKind::Maze;
    check_size(kind, size)?;
    check_probability(kind, "loop_fraction", params.loop_fraction)?;
    let w = params.corridor_width;
    if w == 0 {
        return Err(invalid(kind, "corridor_width must be at least 1".to_owned()));
    }
    let pitch = w + 1;
    let m = (size - 1) / pitch;
    if m < 2 {
        return Err(invalid(
            kind,
            format!("corridor width {w} needs a size of at least {}", 2 * w + 3),
        ));
    }
    let mut rng = seeded_rng(seed);
    let mut canvas = Canvas::filled(size, size, true);
    // Lattice room (i, j) covers rows 1 + i·pitch .. 1 + i·pitch + w, and likewise columns.
    let origin = |i: usize| 1 + i * pitch;
    for i in 0..m {
        for j in 0..m {
            canvas.fill_rect(origin(i)..origin(i) + w, origin(j)..origin(j) + w, false);
        }
    }
    // Opens the wall between room `a` and its right (`horizontal`) or lower neighbour.
    let open = |canvas: &mut Canvas, (i, j): (usize, usize), horizontal: bool| {
        if horizontal {
            canvas.fill_rect(origin(i)..origin(i) + w, origin(j) + w..origin(j) + w + 1, false);
        } else {
            canvas.fill_rect(origin(i) + w..origin(i) + w + 1, origin(j)..origin(j) + w, false);
        }
    };

    // open_right[i][j] / open_down[i][j]: passage from room (i, j) to (i, j + 1) / (i + 1, j).
    let mut open_right = vec![vec![false; m]; m];
    let mut open_down = vec![vec![false; m]; m];
    let mut visited = vec![vec![false; m]; m];
    let first = (below(&mut rng, m), below(&mut rng, m));
    visited[first.0][first.1] = true;
    let mut stack = vec![first];
    while let Some(&(i, j)) = stack.last() {
        let unvisited: Vec<(usize, usize)> = [
            i.checked_sub(1).map(|i| (i, j)),
            (i + 1 < m).then_some((i + 1, j)),
            j.checked_sub(1).map(|j| (i, j)),
            (j + 1 < m).then_some((i, j + 1)),
        ]
        .into_iter()
        .flatten()
        .filter(|&(a, b)| !visited[a][b])
        .collect();
        if unvisited.is_empty() {
            stack.pop();
            continue;
        }
        let next = unvisited[below(&mut rng, unvisited.len())];
        // The passage belongs to the upper-left room of the pair.
        let (low, high) = ((i, j).min(next), (i, j).max(next));
        if low.0 == high.0 {
            open_right[low.0][low.1] = true;
        } else {
            open_down[low.0][low.1] = true;
        }
        visited[next.0][next.1] = true;
        stack.push(next);
    }
    for i in 0..m {
        for j in 0..m {
            if j + 1 < m && !open_right[i][j] && rng.random_bool(params.loop_fraction) {
                open_right[i][j] = true;
            }
            if i + 1 < m && !open_down[i][j] && rng.random_bool(params.loop_fraction) {
                open_down[i][j] = true;
            }
            if open_right[i][j] {
                open(&mut canvas, (i, j), true);
            }
            if open_down[i][j] {
                open(&mut canvas, (i, j), false);
            }
        }
    }
    canvas.finish()
}
