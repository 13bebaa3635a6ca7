//! Room-like maps, after the ALPHA paper's generator: rooms of varying number, size and shape,
//! corridors of varying width, one-cell doors.

use alpha_core::HostGrid;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::canvas::{Canvas, NO_COMPONENT};
use super::{GenerateError, MapKind, check_probability, check_size, invalid, seeded_rng, shuffle_prefix};

/// Parameters of [`room_map`].
#[derive(Debug, Clone, PartialEq)]
pub struct RoomParams {
    /// One wall line each way per this many cells of side: `max(1, size / line_spacing)` lines.
    /// At least 1; default 10.
    pub line_spacing: usize,
    /// Probability that a wall segment between two crossings is removed, in `0..=1`; default 1/6.
    pub segment_removal: f64,
    /// Segments shorter than this many cells are always removed; default 3.
    pub min_segment: usize,
}

impl Default for RoomParams {
    fn default() -> Self {
        RoomParams {
            line_spacing: 10,
            segment_removal: 1.0 / 6.0,
            min_segment: 3,
        }
    }
}

/// A `size × size` room-like map.
///
/// Algorithm, on an `n × n` map:
/// 1. walls on the border;
/// 2. `max(1, n / line_spacing)` horizontal and as many vertical wall lines, each running from
///    border to border, at random rows (columns) in `2..=n − 3`; no line is adjacent to the
///    border or to another line of the same direction (lines closer than that are skipped);
/// 3. the lines cut each other and the border into *segments* (the wall cells between two
///    crossings); every segment shorter than `min_segment` cells is removed, every other one with
///    probability `segment_removal`; crossings left with no wall beside them are removed too;
/// 4. doors: the wall cells that have free cells of two different regions on opposite sides are
///    visited in random order, and each one that still separates two regions is opened, until
///    all free space is one region (randomized Kruskal).
///
/// Obstacle density with the default parameters is about 0.2–0.25 on 40 × 40 and 60 × 60 maps,
/// higher on small maps, where the border weighs more.
pub fn room_map(size: usize, seed: u64, params: &RoomParams) -> Result<HostGrid, GenerateError> {
    let kind = MapKind::Room;
    check_size(kind, size)?;
    check_probability(kind, "segment_removal", params.segment_removal)?;
    if params.line_spacing == 0 {
        return Err(invalid(kind, "line_spacing must be at least 1".to_owned()));
    }
    let n = size;
    let mut rng = seeded_rng(seed);
    let lines = (n / params.line_spacing).max(1);
    let rows = line_positions(&mut rng, n, lines);
    let cols = line_positions(&mut rng, n, lines);

    let mut canvas = Canvas::filled(n, n, false);
    canvas.wall_border();
    // Wall segments: (fixed coordinate, first cell, one past the last cell, horizontal?).
    let mut segments = Vec::new();
    for (lines, crossings, horizontal) in [(&rows, &cols, true), (&cols, &rows, false)] {
        let mut stops = vec![0];
        stops.extend(crossings.iter().copied());
        stops.push(n - 1);
        for &at in lines {
            for pair in stops.windows(2) {
                segments.push((at, pair[0] + 1, pair[1], horizontal));
            }
        }
    }
    for &(at, from, to, horizontal) in &segments {
        let removed = to - from < params.min_segment || rng.random_bool(params.segment_removal);
        if removed {
            continue;
        }
        if horizontal {
            canvas.fill_rect(at..at + 1, from..to, true);
        } else {
            canvas.fill_rect(from..to, at..at + 1, true);
        }
    }
    // Crossings stand where a kept segment needs them.
    for &row in &rows {
        for &col in &cols {
            let i = canvas.index(row, col);
            if canvas.neighbours(i).any(|j| !canvas.is_free(j)) {
                canvas.blocked[i] = true;
            }
        }
    }
    open_doors(&mut canvas, &mut rng);
    canvas.finish()
}

/// Up to `count` distinct positions in `2..=n − 3`, sorted, no two adjacent.
fn line_positions(rng: &mut ChaCha8Rng, n: usize, count: usize) -> Vec<usize> {
    let mut candidates: Vec<usize> = (2..n.saturating_sub(2)).collect();
    let len = candidates.len();
    shuffle_prefix(rng, &mut candidates, len);
    let mut chosen: Vec<usize> = Vec::with_capacity(count);
    for p in candidates {
        if chosen.len() == count {
            break;
        }
        if chosen.iter().all(|q| p.abs_diff(*q) >= 2) {
            chosen.push(p);
        }
    }
    chosen.sort_unstable();
    chosen
}

/// Opens one-cell doors in random order until all free cells form one region (or no wall cell
/// separates two regions any more; [`Canvas::finish`] then keeps the largest).
fn open_doors(canvas: &mut Canvas, rng: &mut ChaCha8Rng) {
    let components = canvas.components();
    if components.count() <= 1 {
        return;
    }
    let (h, w) = (canvas.height, canvas.width);
    let free_label = |i: usize| components.label[i];
    // Interior wall cells with free cells of two different regions on opposite sides.
    let mut doors: Vec<usize> = (1..h - 1)
        .flat_map(|row| (1..w - 1).map(move |col| row * w + col))
        .filter(|&i| !canvas.is_free(i))
        .filter(|&i| {
            [(i - w, i + w), (i - 1, i + 1)].into_iter().any(|(a, b)| {
                let (la, lb) = (free_label(a), free_label(b));
                la != NO_COMPONENT && lb != NO_COMPONENT && la != lb
            })
        })
        .collect();
    let len = doors.len();
    shuffle_prefix(rng, &mut doors, len);

    let mut regions = UnionFind::new(components.count());
    let mut remaining = components.count();
    for door in doors {
        if remaining == 1 {
            break;
        }
        let sides: Vec<usize> = canvas
            .neighbours(door)
            .map(free_label)
            .filter(|l| *l != NO_COMPONENT)
            .map(|l| l as usize)
            .collect();
        let mut opened = false;
        for &side in &sides[1..] {
            if regions.union(sides[0], side) {
                remaining -= 1;
                opened = true;
            }
        }
        if opened {
            canvas.blocked[door] = false;
        }
    }
}

/// Disjoint sets of region labels.
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// Joins the sets of `a` and `b`; whether they were apart.
    fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.parent[ra.max(rb)] = ra.min(rb);
        true
    }
}
