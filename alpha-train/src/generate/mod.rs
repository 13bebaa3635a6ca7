//! Seeded map generators: room-like, random, warehouse and maze maps, and the mean detour that
//! tells how roundabout a map's shortest paths are.
//!
//! Every generator makes a square `size × size` [`HostGrid`] with
//! [`MIN_SIZE`]` ≤ size ≤ `[`MAX_SIZE`], draws all its randomness from
//! `ChaCha8Rng::seed_from_u64(seed)` (only through `u32` ranges and `f64` probabilities, which are
//! the same on every platform), so the same seed gives the same map everywhere.
//!
//! Every map it returns has its free cells in **one** 4-connected region of at least 2 cells: each
//! generator ends with the same check, which keeps only the largest free region (filling the
//! others) and, should fewer than 2 free cells remain, frees a neighbour of the last one.
//!
//! | kind | function | algorithm (parameters) |
//! |------|----------|------------------------|
//! | [`MapKind::Room`] | [`room_map`] | border walls, about `size / line_spacing` full wall lines each way, some segments removed, doors at random in wall segments until connected, loops between rooms ([`RoomParams`]) |
//! | [`MapKind::RoomTree`] | [`room_map`] | the same walls, doors only between rooms not yet connected: a tree of rooms ([`DoorRule::Tree`]) |
//! | [`MapKind::Random`] | [`random_map`] | each cell an obstacle with probability `density`, largest free region kept ([`RandomParams`]) |
//! | [`MapKind::Warehouse`] | [`warehouse_map`] | rows of shelf blocks between aisles, free margin ([`WarehouseParams`]) |
//! | [`MapKind::Maze`] | [`maze_map`] | randomized depth-first search on a coarse lattice plus a few loops ([`MazeParams`]) |
//!
//! [`generate`] picks a kind by name with default parameters.

mod canvas;
mod maze;
mod random;
mod room;
mod warehouse;

use core::fmt;
use core::str::FromStr;

use alpha_core::{HostGrid, UNREACHABLE, distance_field};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub(crate) use canvas::Canvas;
pub use maze::{MazeParams, maze_map};
pub use random::{RandomParams, random_map};
pub use room::{DoorRule, RoomLayout, RoomParams, room_layout, room_map};
pub use warehouse::{WarehouseParams, warehouse_map};

/// Smallest side of a generated map.
pub const MIN_SIZE: usize = 8;

/// Largest side of a generated map (256 × 256 = 65 536 cells, the [`HostGrid`] capacity).
pub const MAX_SIZE: usize = 256;

/// The families of generated maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MapKind {
    /// Room-like maps, the paper's: rooms of varying number, size and shape joined by narrow
    /// doors opened at random, so rooms have several ways in ([`DoorRule::Random`]).
    Room,
    /// Room-like maps whose rooms form a tree: one door into every room but the first, long
    /// detours ([`DoorRule::Tree`]). Named `room-tree`.
    #[serde(rename = "room-tree")]
    RoomTree,
    /// PRIMAL-style random obstacles.
    Random,
    /// Shelf blocks separated by one-cell aisles.
    Warehouse,
    /// Corridors of a randomized depth-first-search maze.
    Maze,
}

impl MapKind {
    /// All kinds, in declaration order.
    pub const ALL: [MapKind; 5] = [
        MapKind::Room,
        MapKind::RoomTree,
        MapKind::Random,
        MapKind::Warehouse,
        MapKind::Maze,
    ];

    /// The kind's name: `room`, `room-tree`, `random`, `warehouse` or `maze`.
    pub const fn as_str(self) -> &'static str {
        match self {
            MapKind::Room => "room",
            MapKind::RoomTree => "room-tree",
            MapKind::Random => "random",
            MapKind::Warehouse => "warehouse",
            MapKind::Maze => "maze",
        }
    }
}

impl fmt::Display for MapKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for MapKind {
    type Err = GenerateError;

    /// Parses `room`, `room-tree`, `random`, `warehouse` or `maze` (ASCII case-insensitive).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MapKind::ALL
            .into_iter()
            .find(|kind| kind.as_str().eq_ignore_ascii_case(s))
            .ok_or_else(|| GenerateError::UnknownKind(s.to_owned()))
    }
}

/// Why a map could not be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GenerateError {
    /// The requested side is outside `min..=max` for this kind.
    #[error("{kind} map size {size} is out of range: the side must be in {min}..={max}")]
    SizeOutOfRange {
        /// Kind asked for.
        kind: MapKind,
        /// Side asked for.
        size: usize,
        /// Smallest allowed side.
        min: usize,
        /// Largest allowed side.
        max: usize,
    },
    /// A generator parameter is out of range, or the map is too small for it.
    #[error("invalid {kind} map parameters: {message}")]
    InvalidParameter {
        /// Kind asked for.
        kind: MapKind,
        /// What is wrong.
        message: String,
    },
    /// A map kind name that is not `room`, `room-tree`, `random`, `warehouse` or `maze`.
    #[error("unknown map kind {0:?}: expected room, room-tree, random, warehouse or maze")]
    UnknownKind(String),
    /// The grid rejected the map (not expected for sizes within range).
    #[error("grid error: {0}")]
    Grid(#[from] alpha_core::Error),
}

/// A `size × size` map of `kind` with that kind's default parameters.
///
/// Errors when `size` is outside [`MIN_SIZE`]`..=`[`MAX_SIZE`].
pub fn generate(kind: MapKind, size: usize, seed: u64) -> Result<HostGrid, GenerateError> {
    match kind {
        MapKind::Room => room_map(size, seed, &RoomParams::default()),
        MapKind::RoomTree => room_map(
            size,
            seed,
            &RoomParams {
                doors: DoorRule::Tree,
                ..RoomParams::default()
            },
        ),
        MapKind::Random => random_map(size, seed, &RandomParams::default()),
        MapKind::Warehouse => warehouse_map(size, seed, &WarehouseParams::default()),
        MapKind::Maze => maze_map(size, seed, &MazeParams::default()),
    }
}

/// Whether `grid` has at least one free cell and all its free cells form one 4-connected region.
pub fn is_connected(grid: &HostGrid) -> bool {
    free_space(grid) == FreeSpace::Connected
}

/// How the free cells of a map hang together; its `Display` is the phrase `alpha map info`
/// prints (`no free cell`, `connected`, `split into 3 regions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FreeSpace {
    /// Every cell is an obstacle.
    NoFreeCell,
    /// The free cells form one 4-connected region.
    Connected,
    /// The free cells form several 4-connected regions.
    Split {
        /// Number of regions (at least 2).
        regions: usize,
    },
}

impl fmt::Display for FreeSpace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FreeSpace::NoFreeCell => f.write_str("no free cell"),
            FreeSpace::Connected => f.write_str("connected"),
            FreeSpace::Split { regions } => write!(f, "split into {regions} regions"),
        }
    }
}

/// The [`FreeSpace`] of `grid`.
pub fn free_space(grid: &HostGrid) -> FreeSpace {
    match Canvas::from_grid(grid).components().count() {
        0 => FreeSpace::NoFreeCell,
        1 => FreeSpace::Connected,
        regions => FreeSpace::Split { regions },
    }
}

/// The mean detour of `grid`: over `pairs` random pairs of distinct free cells, the mean of
/// the shortest-path (BFS, 4-connected) distance between the two cells divided by their
/// Manhattan distance. 1 on an open map; the longer the way round walls, the higher.
///
/// The pairs are drawn from `seed`, uniformly and independently: the first cell among all free
/// cells, the second among the others. Pairs whose cells cannot reach each other (a split map)
/// are left out of the mean. `None` when no pair could be measured: `pairs` is 0, fewer than 2
/// free cells, or every pair drawn was split. One BFS per pair.
pub fn mean_detour(grid: &HostGrid, pairs: usize, seed: u64) -> Option<f64> {
    let free: Vec<usize> = (0..grid.cell_count()).filter(|&i| grid.is_free_index(i)).collect();
    if free.len() < 2 {
        return None;
    }
    let mut rng = seeded_rng(seed);
    let mut dist = vec![0; grid.cell_count()];
    let mut queue = vec![0; grid.cell_count()];
    let (mut sum, mut measured) = (0.0, 0usize);
    for _ in 0..pairs {
        let first = below(&mut rng, free.len());
        let second = (first + 1 + below(&mut rng, free.len() - 1)) % free.len();
        let (a, b) = (free[first], free[second]);
        let (Some(from), Some(to)) = (grid.cell(a), grid.cell(b)) else {
            continue;
        };
        distance_field(grid, from, &mut dist, &mut queue).ok()?;
        if dist[b] == UNREACHABLE {
            continue;
        }
        sum += f64::from(dist[b]) / f64::from(from.manhattan(to));
        measured += 1;
    }
    (measured > 0).then(|| sum / measured as f64)
}

/// Checks `size` against [`MIN_SIZE`]`..=`[`MAX_SIZE`].
fn check_size(kind: MapKind, size: usize) -> Result<(), GenerateError> {
    if (MIN_SIZE..=MAX_SIZE).contains(&size) {
        Ok(())
    } else {
        Err(GenerateError::SizeOutOfRange {
            kind,
            size,
            min: MIN_SIZE,
            max: MAX_SIZE,
        })
    }
}

/// Checks that a probability parameter lies in `0..=1`.
fn check_probability(kind: MapKind, name: &str, p: f64) -> Result<(), GenerateError> {
    if (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(invalid(kind, format!("{name} must be in 0..=1, got {p}")))
    }
}

/// An [`GenerateError::InvalidParameter`].
fn invalid(kind: MapKind, message: String) -> GenerateError {
    GenerateError::InvalidParameter { kind, message }
}

/// The generators' random stream.
pub(crate) fn seeded_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A uniform integer in `0..n` (`n ≥ 1`), drawn as a `u32` so it is the same on every platform.
/// Every `n` used here is a cell count or a side, at most 65 536.
pub(crate) fn below(rng: &mut ChaCha8Rng, n: usize) -> usize {
    let n = u32::try_from(n.max(1)).unwrap_or(u32::MAX);
    rng.random_range(0..n) as usize
}

/// Fisher–Yates: puts a uniform random selection of `min(k, len)` items, in random order, at the
/// front of `items`.
pub(crate) fn shuffle_prefix<T>(rng: &mut ChaCha8Rng, items: &mut [T], k: usize) {
    let len = items.len();
    for i in 0..k.min(len) {
        let j = i + below(rng, len - i);
        items.swap(i, j);
    }
}
