//! The blocking detector of the paper's appendix ("Reward Structure"), after PRIMAL: does the ego
//! agent, by standing where it stands, block another agent's way to its goal?
//!
//! # Rule
//! For the ego agent `e` and each other agent `j` inside the ego's field of view (`|Δrow| ≤ 4`
//! and `|Δcol| ≤ 4`, the 9 × 9 window of [`FOV_SIZE`]):
//! - `before` = length of `j`'s shortest path from its cell to its goal with **every** other
//!   agent as an obstacle, the ego included (`j` itself is no obstacle to itself);
//! - `after` = the same with the ego removed (the other agents still obstacles).
//!
//! `e` blocks `j` when `before` does not exist but `after` does, or when
//! `before > after + τ` (`τ` = [`DEFAULT_TAU`] = 10 by default). The ego's count `η` is the
//! number of agents it blocks; the simulator's reward adds `blocking × η` to an agent that chose
//! to wait (see [`Rewards`](crate::sim::Rewards)).
//!
//! `j`'s goal may be occupied by another agent: the goal then counts as reachable only while it
//! is free, i.e. it is an obstacle like every other occupied cell. So an ego standing on `j`'s
//! goal blocks `j` whenever `j` could reach the goal without it, and an agent whose goal holds a
//! third agent is blocked by nobody (neither search finds a path). An agent on its own goal has
//! `before = after = 0` and is never blocked. Every agent counts as an obstacle, whether it is
//! inside the field of view or not, as the appendix describes; the field of view only limits
//! which agents can be blocked.
//!
//! # Cost
//! Most of the time the verdict needs no search at all. Once per call, the free cells that no
//! agent occupies are labelled by connected component (one flood fill, `O(cells)`). Then for
//! each agent `j` with another agent in view:
//! - `j` on its goal, or its goal cut off even without agents: nobody blocks `j`;
//! - `j`'s goal held by a third agent: only that agent can block `j`, and whether `j` could
//!   reach its goal without it is a question about component labels;
//! - no path before (the components next to `j` do not contain the goal): the ego blocks `j`
//!   exactly when a path appears through the ego's cell, i.e. when the ego's cell touches one
//!   of `j`'s components (or `j` itself) and the goal's component (or is the goal): labels
//!   again, O(1) per pair;
//! - a path before: its length comes from A*, with the goal's obstacle-only distance field as
//!   the heuristic (exact when no agent is in the way, so the search walks straight down a
//!   shortest path; a BFS per goal, cached in the detector while the grid stays the same).
//!   On a 4-connected grid that field changes by exactly 1 per move, so `f = g + h` grows by 0
//!   or 2 per step and the open list is two buckets (`f`, `f + 2`) instead of a heap. When
//!   `before ≤ D + τ`, with `D` the obstacle-only distance, no ego can block `j` (`after ≥ D`).
//!   Otherwise an ego's removal can only shorten the path if a 4-neighbour of its cell was
//!   reached by the "before" search (A* with a consistent heuristic expands every cell with
//!   `f < before`, and the cell before the ego on any shorter path is one of them); only then
//!   does a second A* ("after") run.
//!
//! Measured on an x86-64 host, a congested shortest-path episode on a 64 × 64 room map with
//! 128 agents costs ≈ 0.09 ms of detection per joint step (the literal rule, two A* searches per
//! pair in view, took ≈ 4 ms); 40 × 40 with 64 agents ≈ 0.03 ms.
//!
//! Scratch: 4 + 4 + 2 × 12 bytes a cell, plus 2 bytes a cell per cached goal field (at most
//! [`MAX_CACHED_FIELDS`]; the cache is emptied when full or when the grid changes).

use std::collections::HashMap;

use alpha_core::capacity::FOV_SIZE;
use alpha_core::{Cell, HostGrid, UNREACHABLE, distance_field};

/// Default tolerance `τ` of the blocking rule, in steps.
pub const DEFAULT_TAU: usize = 10;

/// Largest `|Δrow|` and `|Δcol|` of an agent the ego sees: 4 for the 9 × 9 field of view.
pub const FOV_RADIUS: usize = FOV_SIZE / 2;

/// Goal fields a [`BlockingDetector`] keeps before it empties its cache.
pub const MAX_CACHED_FIELDS: usize = 1024;

/// Errors of [`blocked_by`] and [`BlockingDetector`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BlockingError {
    /// Bad positions or goals: off the map, two agents on one cell, lengths that differ.
    #[error(transparent)]
    Core(#[from] alpha_core::Error),
    /// The ego index is past the team.
    #[error("agent {ego} does not exist in a team of {agents}")]
    NoSuchAgent {
        /// The index asked for.
        ego: usize,
        /// Team size.
        agents: usize,
    },
}

/// Whether `other` is inside the field of view of an agent at `ego` (`|Δrow|, |Δcol| ≤ 4`).
pub fn in_fov(ego: Cell, other: Cell) -> bool {
    usize::from(ego.row.abs_diff(other.row)) <= FOV_RADIUS && usize::from(ego.col.abs_diff(other.col)) <= FOV_RADIUS
}

/// Number of agents that agent `ego` blocks (see the [module docs](self)), with tolerance `tau`.
/// Allocates its scratch; to call it every step, keep a [`BlockingDetector`].
pub fn blocked_by(
    grid: &HostGrid,
    positions: &[Cell],
    goals: &[Cell],
    ego: usize,
    tau: usize,
) -> Result<usize, BlockingError> {
    BlockingDetector::new(tau).blocked_by(grid, positions, goals, ego)
}

/// For every agent, the number of agents it blocks (see the [module docs](self)), with tolerance
/// `tau`. Allocates its scratch; to call it every step, keep a [`BlockingDetector`].
pub fn blocking_counts(
    grid: &HostGrid,
    positions: &[Cell],
    goals: &[Cell],
    tau: usize,
) -> Result<Vec<usize>, alpha_core::Error> {
    let mut counts = vec![0; positions.len()];
    BlockingDetector::new(tau).count_all(grid, positions, goals, &mut counts)?;
    Ok(counts)
}

/// No agent on the cell.
const EMPTY: u32 = u32::MAX;

/// The blocking detector with its reusable scratch (sized to the grid on first use).
#[derive(Debug, Clone)]
pub struct BlockingDetector {
    tau: usize,
    /// Agent index on each cell, or [`EMPTY`].
    occupant: Vec<u32>,
    /// Component of each free cell no agent stands on, or [`EMPTY`].
    label: Vec<u32>,
    flood: Vec<u32>,
    before: Search,
    after: Search,
    /// Obstacle-only distance field of each goal seen, for the grid `field_grid`.
    fields: HashMap<Cell, Vec<u16>>,
    field_grid: Option<Box<HostGrid>>,
    field_queue: Vec<u16>,
}

/// What the "before" situation of one agent says about who can block it.
#[derive(Debug, Clone, Copy)]
enum Before {
    /// Nobody: the agent is on its goal, or the goal is cut off even without agents.
    Nobody,
    /// The goal holds another agent: only that one can block (by freeing the goal).
    GoalHeldBy(usize),
    /// No path; the components next to the agent are these (`EMPTY` where none).
    NoPath([u32; 4]),
    /// A path of this length, longer than the obstacle-only distance plus τ (the search's
    /// visited cells are left in `BlockingDetector::before`).
    Detour(usize),
}

impl BlockingDetector {
    /// A detector with tolerance `tau` (the paper's τ, [`DEFAULT_TAU`] by default).
    pub fn new(tau: usize) -> Self {
        BlockingDetector {
            tau,
            occupant: Vec::new(),
            label: Vec::new(),
            flood: Vec::new(),
            before: Search::default(),
            after: Search::default(),
            fields: HashMap::new(),
            field_grid: None,
            field_queue: Vec::new(),
        }
    }

    /// The tolerance τ.
    pub fn tau(&self) -> usize {
        self.tau
    }

    /// Number of agents that agent `ego` blocks.
    pub fn blocked_by(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        ego: usize,
    ) -> Result<usize, BlockingError> {
        let n = positions.len();
        if ego >= n {
            return Err(BlockingError::NoSuchAgent { ego, agents: n });
        }
        self.place(grid, positions, goals)?;
        let others: Vec<usize> = self.in_view(grid, positions[ego]).filter(|o| *o != ego).collect();
        let mut count = 0;
        for other in others {
            let before = self.before(grid, positions, goals, other);
            count += usize::from(self.ego_blocks(grid, positions, goals, other, ego, before));
        }
        self.clear(grid, positions);
        Ok(count)
    }

    /// Fills `counts[i]` with the number of agents that agent `i` blocks, for every agent.
    /// `counts` needs one entry per agent ([`alpha_core::Error::LengthMismatch`]).
    pub fn count_all(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        counts: &mut [usize],
    ) -> Result<(), alpha_core::Error> {
        if counts.len() != positions.len() {
            return Err(alpha_core::Error::LengthMismatch {
                agents: positions.len(),
                got: counts.len(),
            });
        }
        self.place(grid, positions, goals)?;
        counts.fill(0);
        let mut egos = Vec::new();
        for other in 0..positions.len() {
            egos.clear();
            egos.extend(self.in_view(grid, positions[other]).filter(|e| *e != other));
            if egos.is_empty() {
                continue;
            }
            let before = self.before(grid, positions, goals, other);
            if matches!(before, Before::Nobody) {
                continue;
            }
            for &ego in &egos {
                if self.ego_blocks(grid, positions, goals, other, ego, before) {
                    counts[ego] += 1;
                }
            }
        }
        self.clear(grid, positions);
        Ok(())
    }

    /// Validates the team, marks its cells, caches the goal fields and labels the components.
    fn place(&mut self, grid: &HostGrid, positions: &[Cell], goals: &[Cell]) -> Result<(), alpha_core::Error> {
        if goals.len() != positions.len() {
            return Err(alpha_core::Error::LengthMismatch {
                agents: positions.len(),
                got: goals.len(),
            });
        }
        let cells = grid.cell_count();
        if self.occupant.len() != cells {
            self.occupant = vec![EMPTY; cells];
        }
        for goal in goals {
            grid.index(*goal)?;
        }
        for (k, cell) in positions.iter().enumerate() {
            let i = match grid.index(*cell) {
                Ok(i) => i,
                Err(e) => {
                    self.clear(grid, &positions[..k]);
                    return Err(e);
                }
            };
            if self.occupant[i] != EMPTY {
                let first = self.occupant[i] as usize;
                self.clear(grid, &positions[..k]);
                return Err(alpha_core::Error::DuplicatePosition { first, second: k });
            }
            // A team never exceeds u32::MAX − 1 agents: a grid has at most 65 536 cells.
            self.occupant[i] = k as u32;
        }
        if let Err(e) = self.cache_fields(grid, goals) {
            self.clear(grid, positions);
            return Err(e);
        }
        self.label_components(grid);
        Ok(())
    }

    /// Makes sure the field of every goal is cached (a goal on an obstacle gets an all-
    /// unreachable field: nobody can reach it).
    fn cache_fields(&mut self, grid: &HostGrid, goals: &[Cell]) -> Result<(), alpha_core::Error> {
        if self.field_grid.as_deref() != Some(grid) {
            self.fields.clear();
            self.field_grid = Some(Box::new(grid.clone()));
        }
        let cells = grid.cell_count();
        for goal in goals {
            if self.fields.contains_key(goal) {
                continue;
            }
            if self.fields.len() >= MAX_CACHED_FIELDS {
                self.fields.clear();
            }
            let mut field = vec![UNREACHABLE; cells];
            if grid.is_free(*goal) {
                self.field_queue.resize(cells, 0);
                distance_field(grid, *goal, &mut field, &mut self.field_queue)?;
            }
            self.fields.insert(*goal, field);
        }
        Ok(())
    }

    /// Labels the connected components of the free cells that no agent occupies.
    fn label_components(&mut self, grid: &HostGrid) {
        let cells = grid.cell_count();
        let width = grid.width();
        self.label.clear();
        self.label.resize(cells, EMPTY);
        let open = |occupant: &[u32], i: usize| grid.is_free_index(i) && occupant.get(i) == Some(&EMPTY);
        let mut next = 0u32;
        for seed in 0..cells {
            if self.label[seed] != EMPTY || !open(&self.occupant, seed) {
                continue;
            }
            self.label[seed] = next;
            self.flood.clear();
            self.flood.push(seed as u32);
            while let Some(i) = self.flood.pop() {
                let i = i as usize;
                for j in adjacent(i, width, cells).into_iter().flatten() {
                    if self.label[j] == EMPTY && open(&self.occupant, j) {
                        self.label[j] = next;
                        self.flood.push(j as u32);
                    }
                }
            }
            next += 1;
        }
    }

    /// The components next to the cell of index `i` (`EMPTY` where a neighbour is blocked).
    fn components_around(&self, grid: &HostGrid, i: usize) -> [u32; 4] {
        adjacent(i, grid.width(), grid.cell_count())
            .map(|j| j.and_then(|j| self.label.get(j).copied()).unwrap_or(EMPTY))
    }

    /// Unmarks the cells of `positions` (leaves the occupancy all-empty between calls).
    fn clear(&mut self, grid: &HostGrid, positions: &[Cell]) {
        for cell in positions {
            if let Some(slot) = grid.index(*cell).ok().and_then(|i| self.occupant.get_mut(i)) {
                *slot = EMPTY;
            }
        }
    }

    /// The agents inside the field of view of `cell` (the agent on `cell` included), in
    /// row-major order of their cells.
    fn in_view<'a>(&'a self, grid: &'a HostGrid, cell: Cell) -> impl Iterator<Item = usize> + 'a {
        // The field of view is 9 × 9: its radius fits `u16`.
        let radius = u16::try_from(FOV_RADIUS).unwrap_or(u16::MAX);
        let rows = cell.row.saturating_sub(radius)..=cell.row.saturating_add(radius);
        let cols = cell.col.saturating_sub(radius)..=cell.col.saturating_add(radius);
        // Cells off the map have no index and drop out.
        rows.flat_map(move |row| cols.clone().map(move |col| Cell::new(row, col)))
            .filter_map(|c| grid.index(c).ok())
            .filter_map(|i| self.occupant.get(i).copied())
            .filter(|a| *a != EMPTY)
            .map(|a| a as usize)
    }

    /// Classifies agent `other`'s situation with every agent in place (see [`Before`]).
    fn before(&mut self, grid: &HostGrid, positions: &[Cell], goals: &[Cell], other: usize) -> Before {
        let (from, to) = (positions[other], goals[other]);
        let (Ok(start), Ok(goal)) = (grid.index(from), grid.index(to)) else {
            return Before::Nobody;
        };
        let Some(field) = self.fields.get(&to) else {
            return Before::Nobody;
        };
        let direct = field.get(start).copied().unwrap_or(UNREACHABLE);
        if start == goal || direct == UNREACHABLE {
            return Before::Nobody;
        }
        if let Some(&holder) = self.occupant.get(goal).filter(|a| **a != EMPTY) {
            return Before::GoalHeldBy(holder as usize);
        }
        let around = self.components_around(grid, start);
        let goal_label = self.label.get(goal).copied().unwrap_or(EMPTY);
        if !around.contains(&goal_label) {
            return Before::NoPath(around);
        }
        match self.before.run(grid, &self.occupant, field, from, to, None) {
            Some(length) if length > usize::from(direct) + self.tau => Before::Detour(length),
            // A path within the tolerance: `after` is never below `direct`.
            _ => Before::Nobody,
        }
    }

    /// Whether `ego` blocks `other`, given `other`'s situation.
    fn ego_blocks(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        other: usize,
        ego: usize,
        before: Before,
    ) -> bool {
        let (from, to) = (positions[other], goals[other]);
        let ego_cell = positions[ego];
        let Ok(removed) = grid.index(ego_cell) else {
            return false;
        };
        let ego_touches = |around: &[u32; 4], ego_around: &[u32; 4]| {
            from.manhattan(ego_cell) == 1 || ego_around.iter().any(|l| *l != EMPTY && around.contains(l))
        };
        match before {
            Before::Nobody => false,
            Before::GoalHeldBy(holder) => {
                // With the holder gone, its cell (the goal) is reachable when it touches `other`
                // or one of `other`'s components.
                holder == ego && {
                    let Ok(start) = grid.index(from) else { return false };
                    let around = self.components_around(grid, start);
                    ego_touches(&around, &self.components_around(grid, removed))
                }
            }
            Before::NoPath(around) => {
                // A path appears only through the ego's cell: from `other`'s side into the
                // goal's component.
                let ego_around = self.components_around(grid, removed);
                let goal_label = grid
                    .index(to)
                    .ok()
                    .and_then(|g| self.label.get(g).copied())
                    .unwrap_or(EMPTY);
                ego_touches(&around, &ego_around) && goal_label != EMPTY && ego_around.contains(&goal_label)
            }
            Before::Detour(length) => {
                // Removing the ego matters only next to a cell the "before" search reached.
                let reached = adjacent(removed, grid.width(), grid.cell_count())
                    .into_iter()
                    .flatten()
                    .any(|i| self.before.seen(i));
                if !reached {
                    return false;
                }
                let Some(field) = self.fields.get(&to) else {
                    return false;
                };
                self.after
                    .run(grid, &self.occupant, field, from, to, Some(removed))
                    .is_some_and(|after| length > after + self.tau)
            }
        }
    }
}

/// The 4-neighbours of cell `i` on a `width`-wide grid of `cells` cells (up, down, left,
/// right; `None` past an edge).
fn adjacent(i: usize, width: usize, cells: usize) -> [Option<usize>; 4] {
    let col = i % width;
    [
        i.checked_sub(width),
        Some(i + width).filter(|j| *j < cells),
        (col > 0).then(|| i - 1),
        (col + 1 < width).then_some(i + 1),
    ]
}

/// Scratch of one A* search; entries are valid where `seen == generation`.
#[derive(Debug, Clone, Default)]
struct Search {
    g: Vec<u32>,
    seen: Vec<u32>,
    closed: Vec<u32>,
    generation: u32,
    current: Vec<u32>,
    next: Vec<u32>,
}

impl Search {
    fn seen(&self, index: usize) -> bool {
        self.generation != 0 && self.seen.get(index) == Some(&self.generation)
    }

    /// Length of a shortest path from `from` to `to` avoiding obstacles and occupied cells
    /// (except `from` itself and the cell `removed`); `None` when there is none. `field` is the
    /// obstacle-only distance field of `to`, the heuristic.
    fn run(
        &mut self,
        grid: &HostGrid,
        occupant: &[u32],
        field: &[u16],
        from: Cell,
        to: Cell,
        removed: Option<usize>,
    ) -> Option<usize> {
        let cells = grid.cell_count();
        if self.g.len() != cells {
            self.g = vec![0; cells];
            self.seen = vec![0; cells];
            self.closed = vec![0; cells];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.seen.fill(0);
            self.closed.fill(0);
            self.generation = 1;
        }
        let generation = self.generation;
        let (start, goal) = (grid.index(from).ok()?, grid.index(to).ok()?);
        let width = grid.width();
        let h = |i: usize| field.get(i).copied().unwrap_or(UNREACHABLE);
        let passable =
            |i: usize| grid.is_free_index(i) && (occupant.get(i).is_none_or(|a| *a == EMPTY) || Some(i) == removed);
        self.g[start] = 0;
        self.seen[start] = generation;
        if start == goal {
            return Some(0);
        }
        if !passable(goal) || h(start) == UNREACHABLE {
            return None;
        }
        self.current.clear();
        self.next.clear();
        self.current.push(start as u32);
        loop {
            while let Some(i) = self.current.pop() {
                let i = i as usize;
                if self.closed[i] == generation {
                    continue;
                }
                self.closed[i] = generation;
                let g = self.g[i];
                if i == goal {
                    return Some(g as usize);
                }
                let here = h(i);
                for j in adjacent(i, width, cells).into_iter().flatten() {
                    if !passable(j) {
                        continue;
                    }
                    let better = self.seen[j] != generation || g + 1 < self.g[j];
                    if better && self.closed[j] != generation {
                        self.g[j] = g + 1;
                        self.seen[j] = generation;
                        // Neighbours' distances to the goal differ by exactly 1: towards
                        // the goal f stays, away from it f grows by 2.
                        if h(j) < here {
                            self.current.push(j as u32);
                        } else {
                            self.next.push(j as u32);
                        }
                    }
                }
            }
            if self.next.is_empty() {
                return None;
            }
            std::mem::swap(&mut self.current, &mut self.next);
        }
    }
}
