//! Safe-interval path planning (Phillips and Likhachev, "SIPP: Safe Interval Path Planning for
//! Dynamic Environments", ICRA 2011): LNS's single-agent replanning against the other paths,
//! the alternative to space-time A\* ([`Replanner::Sipp`](super::lns::Replanner)).
//!
//! A cell's *safe intervals* are the maximal time ranges in which no other path stands on it
//! (a resting agent holds its goal from its arrival on). A search state is a cell and one of its
//! safe intervals, reached at the earliest time the search found; waiting is implicit, since
//! an agent may stay on its cell to the end of the interval it is in. From a state on cell `v`,
//! reached at `t` in the interval `[a, b]`, a move to a neighbour `u` enters each safe interval
//! `[c, e]` of `u` at the earliest `t' = max(t + 1, c)` with `t' − 1 ≤ b` and `t' ≤ e`, one step
//! later while an agent coming from `u` would swap with it. An earliest arrival in an interval
//! dominates every later one (the agent can wait), so the search is optimal as space-time A\*
//! is, and it expands one state per interval instead of one per time step. The goal test: the
//! goal's last safe interval, which no path enters again.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use alpha_core::UNREACHABLE;

use super::deadline::Deadline;
use super::lns::{Limits, MAX_TIME, NONE, NoPath, Query, Table};

/// A safe interval's last step when no path comes back: forever.
const FOREVER: u32 = u32::MAX;

/// SIPP's scratch space, kept between searches.
#[derive(Clone, Default)]
pub(super) struct Sipp {
    /// Per cell: its safe intervals (first, last), computed when the search first reaches it.
    intervals: Vec<Vec<(u32, u32)>>,
    /// Per cell: the search whose intervals `intervals` holds.
    computed: Vec<u32>,
    /// This search's number.
    search: u32,
    /// Generated states: cell, interval index, arrival time, parent (index into `nodes`).
    nodes: Vec<(u32, u32, u32, u32)>,
    /// Per cell and safe interval: the earliest arrival generated ([`FOREVER`]: none yet).
    best: Vec<Vec<u32>>,
    /// (f, the latest arrival first, node), smallest first.
    open: BinaryHeap<Reverse<(u32, Reverse<u32>, u32)>>,
    /// States expanded, over every search.
    pub(super) expanded: u64,
}

impl Sipp {
    /// The cheapest path of `query`'s agent that avoids every path of `table` (vertex and swap
    /// conflicts, resting agents included) and arrives within the bound, ending on its goal at
    /// its arrival: the cost of space-time A\*'s path, one cell per time step.
    pub(super) fn search(&mut self, query: &Query, table: &Table, clock: &Deadline) -> Result<Vec<u32>, NoPath> {
        self.search = self.search.wrapping_add(1);
        if self.search == 0 || self.computed.len() != query.adj.len() {
            self.intervals = vec![Vec::new(); query.adj.len()];
            self.best = vec![Vec::new(); query.adj.len()];
            self.computed = vec![0; query.adj.len()];
            self.search = 1;
        }
        self.nodes.clear();
        self.open.clear();
        let Limits {
            earliest,
            bound,
            start_f,
        } = query.limits(table).ok_or(NoPath::Bound)?;
        self.compute(table, query.start);
        let Some(first) = self.intervals[query.start as usize].iter().position(|&(a, _)| a == 0) else {
            return Err(NoPath::Bound);
        };
        self.nodes.push((query.start, first as u32, 0, NONE));
        self.best[query.start as usize][first] = 0;
        self.open.push(Reverse((start_f, Reverse(0), 0)));
        while let Some(Reverse((_, _, id))) = self.open.pop() {
            self.expanded += 1;
            if self.expanded % 256 == 0 && clock.expired() {
                return Err(NoPath::Timeout);
            }
            let (v, k, t, _) = self.nodes[id as usize];
            if self.best[v as usize][k as usize] < t {
                continue; // reached earlier since
            }
            let (_, end) = self.intervals[v as usize][k as usize];
            if v == query.goal && end == FOREVER {
                return Ok(self.path(id));
            }
            for &u in &query.adj[v as usize] {
                if query.dist[u as usize] == UNREACHABLE {
                    continue;
                }
                self.compute(table, u);
                for (j, &(c, e)) in self.intervals[u as usize].iter().enumerate() {
                    if c > end.saturating_add(1) {
                        break;
                    }
                    let mut arrive = (t + 1).max(c);
                    // One step later while an agent coming from `u` would swap with this one.
                    while arrive <= e && arrive - 1 <= end && table.swaps(v, u, arrive - 1) {
                        arrive += 1;
                    }
                    if arrive > e || arrive - 1 > end || arrive > MAX_TIME {
                        continue;
                    }
                    let f = (arrive + query.h(u)).max(earliest);
                    let best = &mut self.best[u as usize][j];
                    if f > bound || *best <= arrive {
                        continue;
                    }
                    *best = arrive;
                    let node = self.nodes.len() as u32;
                    self.nodes.push((u, j as u32, arrive, id));
                    self.open.push(Reverse((f, Reverse(arrive), node)));
                }
            }
        }
        Err(NoPath::Bound)
    }

    /// Makes `intervals[v]` the safe intervals of cell `v` against `table` (once a search).
    fn compute(&mut self, table: &Table, v: u32) {
        if self.computed[v as usize] != self.search {
            self.computed[v as usize] = self.search;
            safe_intervals(table, v, &mut self.intervals[v as usize]);
            let best = &mut self.best[v as usize];
            best.clear();
            best.resize(self.intervals[v as usize].len(), FOREVER);
        }
    }

    /// The path to node `id`, one cell per time step: the agent waits on each cell until it
    /// leaves for the next.
    fn path(&self, mut id: u32) -> Vec<u32> {
        let mut steps = Vec::new();
        while id != NONE {
            let (v, _, t, parent) = self.nodes[id as usize];
            steps.push((v, t));
            id = parent;
        }
        steps.reverse();
        let mut path = Vec::with_capacity(steps.last().map_or(1, |&(_, t)| t as usize + 1));
        for pair in steps.windows(2) {
            let ((v, t), (_, next)) = (pair[0], pair[1]);
            path.extend(std::iter::repeat_n(v, (next - t) as usize));
        }
        if let Some(&(v, _)) = steps.last() {
            path.push(v);
        }
        path
    }
}

/// Fills `intervals` with the maximal time ranges in which no path of `table` stands on `v`,
/// first and last step included ([`FOREVER`] for the last when nobody comes back): the gaps
/// between the visits of the cell, up to the time a resting agent takes it.
fn safe_intervals(table: &Table, v: u32, intervals: &mut Vec<(u32, u32)>) {
    intervals.clear();
    let (rest_from, _) = table.resting(v);
    let mut free_from = 0;
    for &t in table.visits(v).iter().chain(std::iter::once(&rest_from)) {
        if t > free_from {
            intervals.push((free_from, t - 1));
        }
        free_from = t.saturating_add(1);
    }
    if rest_from == u32::MAX {
        // Nobody rests here: the last gap, which ran to u32::MAX − 1, is forever.
        if let Some(last) = intervals.last_mut() {
            last.1 = FOREVER;
        }
    }
}
