//! Room-like maps, after the ALPHA paper's generator: rooms of varying number, size and shape,
//! corridors of varying width, one-cell doors.

use alpha_core::HostGrid;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::canvas::{Canvas, Components, NO_COMPONENT};
use super::{GenerateError, MapKind, below, check_probability, check_size, invalid, seeded_rng, shuffle_prefix};

/// How [`room_map`] opens the doors between rooms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DoorRule {
    /// The paper's: repeatedly one door at a random cell of a random wall segment between two
    /// rooms, until all free space is connected. Doors also join rooms already connected, so
    /// the rooms form loops and most rooms have several ways in.
    #[default]
    Random,
    /// Randomized Kruskal: wall cells between two regions, in random order, each opened only
    /// when its regions are not yet connected. The rooms form a tree: one way from any room to
    /// any other, long detours.
    Tree,
}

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
    /// How doors are opened; default [`DoorRule::Random`], the paper's.
    pub doors: DoorRule,
}

impl Default for RoomParams {
    fn default() -> Self {
        RoomParams {
            line_spacing: 10,
            segment_removal: 1.0 / 6.0,
            min_segment: 3,
            doors: DoorRule::Random,
        }
    }
}

/// A room map with its room graph, for measuring how the rooms hang together.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomLayout {
    /// The map, as [`room_map`] returns it.
    pub grid: HostGrid,
    /// Number of rooms: the 4-connected free regions of the map with every door closed.
    pub rooms: usize,
    /// The doors, one entry per opened door cell: the rooms (numbered `0..rooms`) it joins.
    pub doors: Vec<(usize, usize)>,
}

impl RoomLayout {
    /// Independent cycles of the room graph (rooms as vertices, doors as edges): `E − V + C`,
    /// with `C` its connected components. 0 when the rooms form a tree (one way between any two
    /// rooms); every door that joins rooms already joined adds one.
    pub fn independent_cycles(&self) -> usize {
        let mut regions = UnionFind::new(self.rooms);
        let mut components = self.rooms;
        for &(a, b) in &self.doors {
            if regions.union(a, b) {
                components -= 1;
            }
        }
        self.doors.len() + components - self.rooms
    }
}

/// A `size × size` room-like map; [`room_layout`]'s map.
pub fn room_map(size: usize, seed: u64, params: &RoomParams) -> Result<HostGrid, GenerateError> {
    room_layout(size, seed, params).map(|layout| layout.grid)
}

/// A `size × size` room-like map and its rooms and doors.
///
/// Algorithm, on an `n × n` map:
/// 1. walls on the border;
/// 2. `max(1, n / line_spacing)` horizontal and as many vertical wall lines, each running from
///    border to border, at random rows (columns) in `2..=n − 3`; no line is adjacent to the
///    border or to another line of the same direction (lines closer than that are skipped);
/// 3. the lines cut each other and the border into *segments* (the wall cells between two
///    crossings); every segment shorter than `min_segment` cells is removed, every other one with
///    probability `segment_removal`; crossings left with no wall beside them are removed too.
///    The free regions left are the *rooms*;
/// 4. doors, by `params.doors`:
///    - [`DoorRule::Random`] (the paper's): repeatedly, a uniformly random kept segment with
///      different rooms on its two sides is chosen and one door opened at a uniformly random
///      cell of it (a cell beside a door already there is skipped), until all rooms are
///      connected. A segment may be chosen again and doors open between rooms already
///      connected, so the room graph has loops: over 40 seeds, on average about 1 independent
///      cycle at side 20, 10 at 40, 22 at 60, and a mean detour ([`super::mean_detour`]) of
///      about 1.5 at sides 40 and 60, against 1.96 and 2.05 for the tree;
///    - [`DoorRule::Tree`]: the wall cells with free cells of two different regions on opposite
///      sides are visited in random order, and each one that still separates two regions is
///      opened, until all free space is one region (randomized Kruskal): a tree of rooms.
///
/// Obstacle density with the default parameters is about 0.2–0.25 on 40 × 40 and 60 × 60 maps,
/// higher on small maps, where the border weighs more.
pub fn room_layout(size: usize, seed: u64, params: &RoomParams) -> Result<RoomLayout, GenerateError> {
    let kind = match params.doors {
        DoorRule::Random => MapKind::Room,
        DoorRule::Tree => MapKind::RoomTree,
    };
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
    let mut segments = Vec::new();
    for (lines, crossings, horizontal) in [(&rows, &cols, true), (&cols, &rows, false)] {
        let mut stops = vec![0];
        stops.extend(crossings.iter().copied());
        stops.push(n - 1);
        for &at in lines {
            for pair in stops.windows(2) {
                segments.push(Segment {
                    at,
                    from: pair[0] + 1,
                    to: pair[1],
                    horizontal,
                });
            }
        }
    }
    let mut kept = Vec::new();
    for segment in segments {
        let removed = segment.to - segment.from < params.min_segment || rng.random_bool(params.segment_removal);
        if !removed {
            for k in 0..segment.to - segment.from {
                let i = segment.cell(&canvas, k);
                canvas.blocked[i] = true;
            }
            kept.push(segment);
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
    let rooms = canvas.components();
    let doors = match params.doors {
        DoorRule::Random => open_segment_doors(&mut canvas, &rooms, &kept, &mut rng),
        DoorRule::Tree => open_tree_doors(&mut canvas, &rooms, &mut rng),
    };
    Ok(RoomLayout {
        grid: canvas.finish()?,
        rooms: rooms.count(),
        doors,
    })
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

/// A run of wall cells of one line between two crossings (or a crossing and the border).
#[derive(Debug, Clone, Copy)]
struct Segment {
    /// Row of a horizontal line, column of a vertical one.
    at: usize,
    /// First cell along the line.
    from: usize,
    /// One past the last cell along the line.
    to: usize,
    /// Whether the line is a row.
    horizontal: bool,
}

impl Segment {
    /// Index of the `k`-th cell of the segment.
    fn cell(&self, canvas: &Canvas, k: usize) -> usize {
        if self.horizontal {
            canvas.index(self.at, self.from + k)
        } else {
            canvas.index(self.from + k, self.at)
        }
    }

    /// The two cells beside the segment's first cell, across the line (lines keep off the
    /// border, so both are on the map).
    fn beside(&self, canvas: &Canvas) -> (usize, usize) {
        let step = if self.horizontal { canvas.width } else { 1 };
        let first = self.cell(canvas, 0);
        (first - step, first + step)
    }
}

/// [`DoorRule::Random`]: doors at random cells of randomly chosen kept segments between two
/// different rooms, until all rooms are connected (or every such segment has a door, which
/// connects them all). Returns the doors' rooms.
fn open_segment_doors(
    canvas: &mut Canvas,
    rooms: &Components,
    kept: &[Segment],
    rng: &mut ChaCha8Rng,
) -> Vec<(usize, usize)> {
    // The cells beside a segment, on each side, lie in one room: no other line runs there.
    let sides = |segment: &Segment| {
        let (a, b) = segment.beside(canvas);
        (rooms.label[a], rooms.label[b])
    };
    let between: Vec<(Segment, (usize, usize))> = kept
        .iter()
        .map(|segment| (*segment, sides(segment)))
        .filter(|(_, (a, b))| *a != NO_COMPONENT && *b != NO_COMPONENT && a != b)
        .map(|(segment, (a, b))| (segment, (a as usize, b as usize)))
        .collect();

    let mut regions = UnionFind::new(rooms.count());
    let mut remaining = rooms.count();
    let mut has_door = vec![false; between.len()];
    let mut doorless = between.len();
    let mut doors = Vec::new();
    while remaining > 1 && doorless > 0 {
        let pick = below(rng, between.len());
        let (segment, (a, b)) = between[pick];
        let k = below(rng, segment.to - segment.from);
        // A door beside another would widen it rather than add a way in.
        let taken = (k.saturating_sub(1)..(k + 2).min(segment.to - segment.from))
            .any(|j| canvas.is_free(segment.cell(canvas, j)));
        if taken {
            continue;
        }
        let door = segment.cell(canvas, k);
        canvas.blocked[door] = false;
        if !has_door[pick] {
            has_door[pick] = true;
            doorless -= 1;
        }
        if regions.union(a, b) {
            remaining -= 1;
        }
        doors.push((a, b));
    }
    doors
}

/// [`DoorRule::Tree`]: opens one-cell doors in random order, each only between regions not yet
/// connected, until all free cells form one region (or no wall cell separates two regions any
/// more; [`Canvas::finish`] then keeps the largest). Returns the doors' rooms.
fn open_tree_doors(canvas: &mut Canvas, rooms: &Components, rng: &mut ChaCha8Rng) -> Vec<(usize, usize)> {
    let mut doors = Vec::new();
    if rooms.count() <= 1 {
        return doors;
    }
    let view = &*canvas;
    let (h, w) = (view.height, view.width);
    let room = |i: usize| rooms.label[i];
    // Interior wall cells with free cells of two different regions on opposite sides.
    let mut candidates: Vec<usize> = (1..h - 1)
        .flat_map(|row| (1..w - 1).map(move |col| view.index(row, col)))
        .filter(|&i| !view.is_free(i))
        .filter(|&i| {
            [(i - w, i + w), (i - 1, i + 1)].into_iter().any(|(a, b)| {
                let (la, lb) = (room(a), room(b));
                la != NO_COMPONENT && lb != NO_COMPONENT && la != lb
            })
        })
        .collect();
    let len = candidates.len();
    shuffle_prefix(rng, &mut candidates, len);

    let mut regions = UnionFind::new(rooms.count());
    let mut remaining = rooms.count();
    for door in candidates {
        if remaining == 1 {
            break;
        }
        let mut sides: Vec<usize> = canvas
            .neighbours(door)
            .map(room)
            .filter(|l| *l != NO_COMPONENT)
            .map(|l| l as usize)
            .collect();
        sides.sort_unstable();
        sides.dedup();
        let Some((&first, others)) = sides.split_first() else {
            continue;
        };
        let mut opened = false;
        for &side in others {
            if regions.union(first, side) {
                remaining -= 1;
                opened = true;
            }
        }
        if opened {
            canvas.blocked[door] = false;
            doors.extend(others.iter().map(|&side| (first, side)));
        }
    }
    doors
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
