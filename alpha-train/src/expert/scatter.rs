//! Space-utilisation scattering: one single-agent path per agent, chosen so that the paths
//! together crowd the map as little as possible, for PIBT to follow where it can.
//!
//! Written from the published idea (Han and Yu, "Optimizing Space Utilization for More Effective
//! Multi-Robot Path Planning", ICRA 2022, used as a guide of LaCAM's PIBT in Okumura,
//! "Engineering LaCAM\*", AAMAS 2024). Plain PIBT sends every agent along a shortest path, so
//! agents pile up in the same corridors; a scattered path may be a little longer but meets fewer
//! other paths.
//!
//! The paths are found in rounds. In each round every agent (in a random order) drops its path
//! and plans a new one by A\* over the map's cells, one step per time unit and no waits, ordered
//! first by the collisions the path has with the other agents' current paths (same cell at the
//! same time, a swap along an edge, entering a cell where another agent has already arrived for
//! good), then by length; a path is at most [`MARGIN`] steps longer than the agent's distance.
//! The rounds go on while the total collision count drops (at least two rounds), until it reaches
//! zero or the time budget runs out. What PIBT reads is, for each agent and each cell of its
//! path, the next cell of the path.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use alpha_core::UNREACHABLE;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::deadline::Deadline;

/// Steps a scattered path may take beyond the agent's distance to its goal (lacam3's default).
pub const MARGIN: u32 = 10;

/// No cell.
const NONE: u32 = u32::MAX;

/// Pops of one A\* search between two looks at the clock.
const CLOCK_EVERY: u32 = 256;

/// The scattered paths, as each agent's next cell from each cell of its path.
pub(crate) struct Scatter {
    /// Per agent: `(cell, next cell)` along its path, sorted by cell.
    next: Vec<Vec<(u32, u32)>>,
}

impl Scatter {
    /// Scatters the agents of `starts` and `goals` on the graph `adj` (`dist[i][v]`: agent i's
    /// distance from `v` to its goal) until `budget` runs out; `seed` draws the planning orders.
    /// An agent whose path was not found in time gets no guidance.
    pub(crate) fn build(
        adj: &[Vec<u32>],
        dist: &[Vec<u16>],
        starts: &[u32],
        goals: &[u32],
        seed: u64,
        budget: &Deadline,
    ) -> Scatter {
        let n = starts.len();
        let longest = (0..n)
            .map(|i| u32::from(dist[i][starts[i] as usize]))
            .filter(|&d| d != u32::from(UNREACHABLE))
            .max()
            .unwrap_or(0);
        let mut table = Table::new(adj.len(), (longest + MARGIN + 1) as usize);
        let mut search = Search::new(adj.len());
        let mut paths: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut order: Vec<usize> = (0..n).collect();
        let mut round = 0;
        loop {
            round += 1;
            let last = table.collisions;
            order.shuffle(&mut rng);
            for &i in &order {
                if budget.expired() {
                    break;
                }
                let start = starts[i];
                let reach = u32::from(dist[i][start as usize]);
                if reach == u32::from(UNREACHABLE) {
                    continue;
                }
                table.remove(&paths[i]);
                if let Some(path) = search.run(adj, &dist[i], &table, start, goals[i], reach + MARGIN, budget) {
                    paths[i] = path;
                }
                table.insert(&paths[i]);
            }
            let stalled = round >= 2 && table.collisions >= last;
            if budget.expired() || table.collisions == 0 || stalled {
                break;
            }
        }
        let next = paths
            .iter()
            .map(|path| {
                let mut steps: Vec<(u32, u32)> = path.windows(2).map(|w| (w[0], w[1])).collect();
                steps.sort_unstable();
                steps
            })
            .collect();
        Scatter { next }
    }

    /// The cell after `cell` on `agent`'s scattered path, if its path passes `cell`.
    pub(crate) fn next(&self, agent: usize, cell: u32) -> Option<u32> {
        let steps = self.next.get(agent)?;
        let k = steps.binary_search_by_key(&cell, |&(v, _)| v).ok()?;
        Some(steps[k].1)
    }
}

/// The current paths in space-time and the number of collisions among them.
struct Table {
    cells: usize,
    horizon: usize,
    /// `here[t * cells + v]`: paths on cell `v` at time `t`.
    here: Vec<u32>,
    /// `(t, from, to)`: paths stepping from `from` at `t` to `to` at `t + 1`.
    moves: HashMap<(u32, u32, u32), u16>,
    /// Per cell: the time a path ends there (its agent stays from then on), or [`NONE`]. Goals
    /// are distinct, so at most one path ends on a cell.
    arrival: Vec<u32>,
    /// Pairs of paths in collision, counted once per collision.
    collisions: u64,
}

impl Table {
    fn new(cells: usize, horizon: usize) -> Self {
        Table {
            cells,
            horizon,
            here: vec![0; cells * horizon],
            moves: HashMap::new(),
            arrival: vec![NONE; cells],
            collisions: 0,
        }
    }

    fn here(&self, v: u32, t: u32) -> u32 {
        let t = t as usize;
        if t < self.horizon {
            self.here[t * self.cells + v as usize]
        } else {
            0
        }
    }

    /// Collisions of the step `v` at `t` → `u` at `t + 1` with the paths in the table.
    fn step_cost(&self, v: u32, u: u32, t: u32) -> u32 {
        let mut cost = self.here(u, t + 1);
        if self.here(u, t) > 0 && self.here(v, t + 1) > 0 {
            cost += self.moves.get(&(t, u, v)).copied().map_or(0, u32::from);
        }
        let arrived = self.arrival[u as usize];
        if arrived != NONE && t + 1 > arrived {
            cost += 1;
        }
        cost
    }

    /// Collisions of `path` with the paths in the table: its steps', and the other paths' visits
    /// of its last cell after it arrived there.
    fn path_cost(&self, path: &[u32]) -> u64 {
        let Some(&goal) = path.last() else {
            return 0;
        };
        let steps: u64 = path
            .windows(2)
            .enumerate()
            .map(|(t, w)| u64::from(self.step_cost(w[0], w[1], t as u32)))
            .sum();
        let after: u64 = (path.len()..self.horizon)
            .map(|t| u64::from(self.here(goal, t as u32)))
            .sum();
        steps + after
    }

    fn insert(&mut self, path: &[u32]) {
        let Some(&goal) = path.last() else {
            return;
        };
        self.collisions += self.path_cost(path);
        for (t, &v) in path.iter().enumerate() {
            self.here[t * self.cells + v as usize] += 1;
        }
        for (t, w) in path.windows(2).enumerate() {
            *self.moves.entry((t as u32, w[0], w[1])).or_insert(0) += 1;
        }
        self.arrival[goal as usize] = (path.len() - 1) as u32;
    }

    fn remove(&mut self, path: &[u32]) {
        let Some(&goal) = path.last() else {
            return;
        };
        for (t, &v) in path.iter().enumerate() {
            self.here[t * self.cells + v as usize] -= 1;
        }
        for (t, w) in path.windows(2).enumerate() {
            let key = (t as u32, w[0], w[1]);
            if let Some(count) = self.moves.get_mut(&key) {
                *count -= 1;
                if *count == 0 {
                    self.moves.remove(&key);
                }
            }
        }
        self.arrival[goal as usize] = NONE;
        self.collisions -= self.path_cost(path);
    }
}

/// An open A\* entry: collisions so far, f = g + h, cell, g (the time), and the cell it came
/// from. The heap pops the fewest collisions, then the lowest f, then the lowest cell index.
type Entry = (u32, u32, u32, u32, u32);

/// A\* over cells with time as the step count, least collisions first, then shortest; its
/// scratch space is kept between agents.
struct Search {
    /// Per cell: the cell it was first reached from ([`NONE`]: not closed yet).
    parent: Vec<u32>,
    closed: Vec<u32>,
    open: BinaryHeap<Reverse<Entry>>,
}

impl Search {
    fn new(cells: usize) -> Self {
        Search {
            parent: vec![NONE; cells],
            closed: Vec::new(),
            open: BinaryHeap::new(),
        }
    }

    /// The path of fewest collisions with `table`, then shortest, from `start` to `goal` within
    /// `limit` steps (`dist`: distances to `goal`); `None` if the budget ran out first.
    #[allow(clippy::too_many_arguments, reason = "one search's inputs, all read-only")]
    fn run(
        &mut self,
        adj: &[Vec<u32>],
        dist: &[u16],
        table: &Table,
        start: u32,
        goal: u32,
        limit: u32,
        budget: &Deadline,
    ) -> Option<Vec<u32>> {
        self.open
            .push(Reverse((0, u32::from(dist[start as usize]), start, 0, start)));
        let mut pops = 0u32;
        let mut found = false;
        while let Some(Reverse((collisions, _, v, g, from))) = self.open.pop() {
            pops += 1;
            if pops % CLOCK_EVERY == 0 && budget.expired() {
                break;
            }
            if self.parent[v as usize] != NONE {
                continue;
            }
            self.parent[v as usize] = from;
            self.closed.push(v);
            if v == goal {
                found = true;
                break;
            }
            for &u in &adj[v as usize] {
                let h = u32::from(dist[u as usize]);
                if self.parent[u as usize] != NONE || g + 1 + h > limit {
                    continue;
                }
                let c = collisions + table.step_cost(v, u, g);
                self.open.push(Reverse((c, g + 1 + h, u, g + 1, v)));
            }
        }
        let path = found.then(|| {
            let mut path = vec![goal];
            let mut v = goal;
            while v != start {
                v = self.parent[v as usize];
                path.push(v);
            }
            path.reverse();
            path
        });
        for &v in &self.closed {
            self.parent[v as usize] = NONE;
        }
        self.closed.clear();
        self.open.clear();
        path
    }
}
