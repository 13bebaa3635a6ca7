//! ODM\*: M\* with operator decomposition (Wagner & Choset, "Subdimensional expansion for
//! multirobot path planning", AIJ 2015; Ferner, Wagner & Choset, ICRA 2013), inflated.
//!
//! # What is implemented
//!
//! - **M\***: every agent outside the node's *collision set* follows its individual optimal
//!   policy ([`alpha_core::descend`] on its goal's distance field; on the goal it waits); agents
//!   in the collision set branch over all five actions. A collision (vertex or swap; following is
//!   allowed, the simulator's semantics) found while generating a successor adds the colliding
//!   agents to the collision set of the node being expanded, and the grown set is
//!   back-propagated along the *back-propagation sets* (every node a node was generated from)
//!   to all ancestors, re-opening each node whose set grew.
//! - **Operator decomposition (OD)**: the agents of the collision set are assigned their moves
//!   one at a time, in agent order; each partial assignment is an *intermediate* node with its own
//!   `f = g + eps · h` in the open list, so unpromising branches are pruned before the full
//!   `5^|C|` product is formed. Intermediate nodes are not shared between different standard
//!   parents (they are identified by their parent), which is correct but merges fewer duplicates
//!   than Standley's OD.
//! - **Inflation**: `h` is the sum of the agents' BFS distances to their goals, multiplied by
//!   [`OdrmConfig::eps`]; `eps = 1` gives an optimal plan, `eps ≥ 1` a plan of cost at most
//!   `eps` times the optimum.
//!
//! **Not implemented: the recursive split of rM\* / ODrM\*.** The collision set is one global
//! set: disjoint groups of colliding agents are *not* solved as independent subproblems, so a
//! node whose set is `{a, b} ∪ {c, d}` branches over all four agents jointly. This is ODM\*,
//! correct and (with `eps = 1`) optimal, but slower than ODrM\* on instances with many small
//! independent conflicts.
//!
//! # Cost
//!
//! 1 per agent per step, except waiting on the own goal. The cost of an agent is the time it
//! last arrives at its goal: the search keeps, per agent, the number of steps it has waited on its
//! goal since it last arrived there, and charges them when the agent leaves the goal again. That
//! counter is part of the search state (two nodes with the same positions but different counters
//! are different nodes), which keeps the search exact.
//!
//! Because of that counter the state space is unbounded, so on an instance without a solution
//! the open list usually does not empty: the search ends with [`SolveOutcome::Timeout`].
//! [`SolveOutcome::NoSolution`] is returned when a goal cannot be reached from its start at all,
//! or when the open list does empty.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};
use std::time::{Duration, Instant};

use alpha_core::{Cell, HostGrid, UNREACHABLE, descend, distance_field};

use super::{Plan, SolveOutcome, SolveReport};
use crate::instance::Instance;

/// Settings of [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct OdrmConfig {
    /// Heuristic inflation, `≥ 1`: the plan costs at most `eps` times the optimum (values below
    /// 1 are treated as 1).
    pub eps: f64,
    /// Wall-clock limit of the search; [`SolveOutcome::Timeout`] when it runs out.
    pub time_limit: Duration,
}

impl Default for OdrmConfig {
    /// `eps = 2`, 10 s.
    fn default() -> Self {
        OdrmConfig {
            eps: 2.0,
            time_limit: Duration::from_secs(10),
        }
    }
}

/// Pops between two looks at the clock.
const CLOCK_EVERY: u64 = 64;

/// Solves `instance` on `grid` with inflated ODM\* (see the module docs: the recursive split of
/// ODrM\* is not done). The plan, when found, has every path of the same length, padded with
/// the goals. [`SolveReport::elapsed`] is the search time, taken before the search's memory is
/// freed (after a search of millions of nodes, freeing it adds up to a few tenths of a second).
pub fn solve(grid: &HostGrid, instance: &Instance, config: &OdrmConfig) -> SolveReport {
    let started = Instant::now();
    let Some(mut search) = Search::new(grid, instance, config) else {
        return SolveReport {
            outcome: SolveOutcome::NoSolution,
            elapsed: started.elapsed(),
            expanded: 0,
        };
    };
    let (outcome, expanded) = search.run(started);
    // Measured before the search's memory is freed: after a long search, freeing millions of
    // nodes takes a further fraction of a second of the caller's time.
    let elapsed = started.elapsed();
    drop(search);
    SolveReport {
        outcome,
        elapsed,
        expanded,
    }
}

/// A set of agents as a bitset.
#[derive(Debug, Clone, PartialEq, Eq)]
struct AgentSet(Vec<u64>);

impl AgentSet {
    fn empty(agents: usize) -> Self {
        AgentSet(vec![0; agents.div_ceil(64)])
    }

    fn insert(&mut self, agent: usize) {
        if let Some(word) = self.0.get_mut(agent / 64) {
            *word |= 1 << (agent % 64);
        }
    }

    fn contains(&self, agent: usize) -> bool {
        self.0.get(agent / 64).is_some_and(|w| w >> (agent % 64) & 1 == 1)
    }

    fn is_empty(&self) -> bool {
        self.0.iter().all(|w| *w == 0)
    }

    /// Adds `other`; true when the set grew.
    fn union_with(&mut self, other: &AgentSet) -> bool {
        let mut grew = false;
        for (a, b) in self.0.iter_mut().zip(&other.0) {
            grew |= *b & !*a != 0;
            *a |= *b;
        }
        grew
    }
}

/// A joint configuration of the search (a standard node of M\*).
struct Node {
    /// Cell index of every agent.
    positions: Vec<u16>,
    /// Steps each agent has waited on its goal since it last arrived there.
    pending: Vec<u16>,
    /// Cost from the start.
    g: u64,
    /// Sum of the agents' distances to their goals (not inflated).
    h: u64,
    /// The node this one was best reached from.
    parent: Option<usize>,
    /// The collision set.
    collisions: AgentSet,
    /// Nodes this one was generated from (the back-propagation set).
    back: Vec<usize>,
    /// Bumped whenever `g` or the collision set changes; older open entries are stale.
    version: u32,
}

/// A partial joint move of the agents of a node's collision set: the first `assigned` of them
/// (and every agent outside the set) already have their next cell.
struct Intermediate {
    base: usize,
    base_version: u32,
    /// Agents of the collision set (in order) whose move is assigned.
    assigned: usize,
    positions: Vec<u16>,
    pending: Vec<u16>,
    g: u64,
    h: u64,
}

enum Entry {
    Standard { node: usize, version: u32 },
    Intermediate(Intermediate),
}

struct Open {
    f: f64,
    g: u64,
    entry: Entry,
}

impl PartialEq for Open {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Open {}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Open {
    /// Max-heap order: smallest `f` first, then largest `g` (deepest).
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then(self.g.cmp(&other.g))
    }
}

struct Search<'a> {
    grid: &'a HostGrid,
    config: &'a OdrmConfig,
    eps: f64,
    agents: usize,
    goals: Vec<u16>,
    fields: Vec<Vec<u16>>,
    nodes: Vec<Node>,
    index: HashMap<Vec<u16>, usize>,
    open: BinaryHeap<Open>,
}

/// Cost of one agent's step and its new goal-wait counter.
fn step_cost(goal: u16, from: u16, pending: u16, to: u16) -> (u64, u16) {
    if from == goal && to == goal {
        (0, pending.saturating_add(1))
    } else if from == goal {
        (u64::from(pending) + 1, 0)
    } else {
        (1, 0)
    }
}

impl<'a> Search<'a> {
    /// `None` when some agent's goal is unreachable from its start (or a cell is off the map).
    fn new(grid: &'a HostGrid, instance: &Instance, config: &'a OdrmConfig) -> Option<Self> {
        let agents = instance.agents();
        let cells = grid.cell_count();
        let mut queue = vec![0u16; cells];
        let mut fields = Vec::with_capacity(agents);
        let mut goals = Vec::with_capacity(agents);
        let mut starts = Vec::with_capacity(agents);
        for (&start, &goal) in instance.starts.iter().zip(&instance.goals) {
            let mut field = vec![0u16; cells];
            distance_field(grid, goal, &mut field, &mut queue).ok()?;
            let s = u16::try_from(grid.index(start).ok()?).ok()?;
            let g = u16::try_from(grid.index(goal).ok()?).ok()?;
            if !grid.is_free(start) || field.get(usize::from(s)).is_none_or(|d| *d == UNREACHABLE) {
                return None;
            }
            fields.push(field);
            goals.push(g);
            starts.push(s);
        }
        let mut search = Search {
            grid,
            config,
            eps: config.eps.max(1.0),
            agents,
            goals,
            fields,
            nodes: Vec::new(),
            index: HashMap::new(),
            open: BinaryHeap::new(),
        };
        let h = search.heuristic(&starts);
        let pending = vec![0; agents];
        search.index.insert(key(&starts, &pending), 0);
        search.nodes.push(Node {
            positions: starts,
            pending,
            g: 0,
            h,
            parent: None,
            collisions: AgentSet::empty(agents),
            back: Vec::new(),
            version: 0,
        });
        search.push_standard(0);
        Some(search)
    }

    fn distance(&self, agent: usize, cell: u16) -> u64 {
        self.fields
            .get(agent)
            .and_then(|f| f.get(usize::from(cell)))
            .map_or(u64::from(UNREACHABLE), |d| u64::from(*d))
    }

    fn heuristic(&self, positions: &[u16]) -> u64 {
        positions.iter().enumerate().map(|(a, &c)| self.distance(a, c)).sum()
    }

    fn f(&self, g: u64, h: u64) -> f64 {
        g as f64 + self.eps * h as f64
    }

    fn push_standard(&mut self, node: usize) {
        if let Some(n) = self.nodes.get(node) {
            self.open.push(Open {
                f: self.f(n.g, n.h),
                g: n.g,
                entry: Entry::Standard {
                    node,
                    version: n.version,
                },
            });
        }
    }

    fn run(&mut self, started: Instant) -> (SolveOutcome, u64) {
        let mut expanded = 0u64;
        let mut pops = 0u64;
        while let Some(Open { entry, .. }) = self.open.pop() {
            pops += 1;
            if pops % CLOCK_EVERY == 0 && started.elapsed() > self.config.time_limit {
                return (SolveOutcome::Timeout, expanded);
            }
            match entry {
                Entry::Standard { node, version } => {
                    let Some(n) = self.nodes.get(node) else { continue };
                    if n.version != version {
                        continue;
                    }
                    expanded += 1;
                    if n.positions == self.goals {
                        return (SolveOutcome::Solved(self.plan(node)), expanded);
                    }
                    self.expand_standard(node);
                }
                Entry::Intermediate(inter) => {
                    let current = self.nodes.get(inter.base).map(|n| n.version);
                    if current != Some(inter.base_version) {
                        continue;
                    }
                    expanded += 1;
                    self.expand_intermediate(inter);
                }
            }
        }
        (SolveOutcome::NoSolution, expanded)
    }

    /// The agents of `node`'s collision set, in order.
    fn members(&self, node: usize) -> Vec<usize> {
        self.nodes.get(node).map_or_else(Vec::new, |n| {
            (0..self.agents).filter(|&a| n.collisions.contains(a)).collect()
        })
    }

    /// Moves every agent outside the collision set along its individual policy, then starts
    /// the one-agent-at-a-time expansion of the collision set.
    fn expand_standard(&mut self, node: usize) {
        let Some(n) = self.nodes.get(node) else { return };
        let base_positions = n.positions.clone();
        let mut positions = n.positions.clone();
        let mut pending = n.pending.clone();
        let (mut g, mut h, version) = (n.g, n.h, n.version);
        let mut moved: Vec<usize> = Vec::with_capacity(self.agents);
        let mut conflicts = AgentSet::empty(self.agents);
        for agent in (0..self.agents).filter(|&a| !n.collisions.contains(a)) {
            let (Some(&from), Some(&goal)) = (base_positions.get(agent), self.goals.get(agent)) else {
                return;
            };
            let to = self.policy(agent, from);
            for other in self.conflicts(&base_positions, &positions, &moved, from, to) {
                conflicts.insert(agent);
                conflicts.insert(other);
            }
            let (cost, wait) = step_cost(goal, from, pending.get(agent).copied().unwrap_or(0), to);
            g += cost;
            h = h + self.distance(agent, to) - self.distance(agent, from);
            if let (Some(p), Some(w)) = (positions.get_mut(agent), pending.get_mut(agent)) {
                *p = to;
                *w = wait;
            }
            moved.push(agent);
        }
        if !conflicts.is_empty() {
            // Every successor of this node collides: grow its set and retry later.
            self.back_propagate(node, conflicts);
            return;
        }
        let inter = Intermediate {
            base: node,
            base_version: version,
            assigned: 0,
            positions,
            pending,
            g,
            h,
        };
        if self.members(node).is_empty() {
            self.finish(inter);
        } else {
            self.expand_intermediate(inter);
        }
    }

    /// Branches the next agent of the collision set over its five actions.
    fn expand_intermediate(&mut self, inter: Intermediate) {
        let members = self.members(inter.base);
        let Some(&agent) = members.get(inter.assigned) else {
            return;
        };
        let Some(base) = self.nodes.get(inter.base) else { return };
        let base_positions = base.positions.clone();
        // Agents whose move is already in `inter`: those outside the set, then the first
        // `assigned` members.
        let mut moved: Vec<usize> = (0..self.agents).filter(|&a| !base.collisions.contains(a)).collect();
        moved.extend(members.iter().take(inter.assigned));
        let (Some(&from), Some(&goal), Some(&wait)) = (
            base_positions.get(agent),
            self.goals.get(agent),
            inter.pending.get(agent),
        ) else {
            return;
        };
        let from_cell = self.grid.cell(usize::from(from));
        let neighbours = from_cell.into_iter().flat_map(|c| self.grid.free_neighbours(c));
        let targets: Vec<u16> = std::iter::once(from)
            .chain(neighbours.filter_map(|c| self.grid.index(c).ok().and_then(|i| u16::try_from(i).ok())))
            .collect();
        for to in targets {
            let hits = self.conflicts(&base_positions, &inter.positions, &moved, from, to);
            if !hits.is_empty() {
                let mut set = AgentSet::empty(self.agents);
                set.insert(agent);
                for other in hits {
                    set.insert(other);
                }
                self.back_propagate(inter.base, set);
                if self.nodes.get(inter.base).map(|n| n.version) != Some(inter.base_version) {
                    return; // the base was re-opened with a larger set
                }
                continue;
            }
            let (cost, new_wait) = step_cost(goal, from, wait, to);
            let mut child = Intermediate {
                base: inter.base,
                base_version: inter.base_version,
                assigned: inter.assigned + 1,
                positions: inter.positions.clone(),
                pending: inter.pending.clone(),
                g: inter.g + cost,
                h: inter.h + self.distance(agent, to) - self.distance(agent, from),
            };
            if let (Some(p), Some(w)) = (child.positions.get_mut(agent), child.pending.get_mut(agent)) {
                *p = to;
                *w = new_wait;
            }
            if child.assigned == members.len() {
                self.finish(child);
                if self.nodes.get(inter.base).map(|n| n.version) != Some(inter.base_version) {
                    return;
                }
            } else {
                self.open.push(Open {
                    f: self.f(child.g, child.h),
                    g: child.g,
                    entry: Entry::Intermediate(child),
                });
            }
        }
    }

    /// A complete joint move: the standard successor of `inter.base`.
    fn finish(&mut self, inter: Intermediate) {
        let k = key(&inter.positions, &inter.pending);
        let id = match self.index.get(&k) {
            Some(&id) => id,
            None => {
                let id = self.nodes.len();
                self.index.insert(k, id);
                self.nodes.push(Node {
                    positions: inter.positions,
                    pending: inter.pending,
                    g: u64::MAX,
                    h: inter.h,
                    parent: None,
                    collisions: AgentSet::empty(self.agents),
                    back: Vec::new(),
                    version: 0,
                });
                id
            }
        };
        let Some(child) = self.nodes.get_mut(id) else { return };
        if !child.back.contains(&inter.base) {
            child.back.push(inter.base);
        }
        let set = child.collisions.clone();
        if inter.g < child.g {
            child.g = inter.g;
            child.parent = Some(inter.base);
            child.version = child.version.wrapping_add(1);
            self.push_standard(id);
        }
        if !set.is_empty() {
            self.back_propagate(inter.base, set);
        }
    }

    /// Adds `set` to `node`'s collision set and, where it grew, re-opens the node and passes
    /// its set on to every node it was generated from.
    fn back_propagate(&mut self, node: usize, set: AgentSet) {
        let mut work = vec![(node, set)];
        while let Some((id, set)) = work.pop() {
            let Some(n) = self.nodes.get_mut(id) else { continue };
            if !n.collisions.union_with(&set) {
                continue;
            }
            n.version = n.version.wrapping_add(1);
            let grown = n.collisions.clone();
            work.extend(n.back.iter().map(|&b| (b, grown.clone())));
            self.push_standard(id);
        }
    }

    /// The individual optimal policy's next cell.
    fn policy(&self, agent: usize, from: u16) -> u16 {
        let (Some(cell), Some(field)) = (self.grid.cell(usize::from(from)), self.fields.get(agent)) else {
            return from;
        };
        let action = descend(self.grid, field, cell);
        self.grid
            .step(cell, action)
            .and_then(|c| self.grid.index(c).ok())
            .and_then(|i| u16::try_from(i).ok())
            .unwrap_or(from)
    }

    /// The agents of `moved` (new cells in `positions`, old ones in `base`) that a move
    /// `from → to` collides with: same new cell, or a swap.
    fn conflicts(&self, base: &[u16], positions: &[u16], moved: &[usize], from: u16, to: u16) -> Vec<usize> {
        moved
            .iter()
            .copied()
            .filter(|&b| {
                let (Some(&old), Some(&new)) = (base.get(b), positions.get(b)) else {
                    return false;
                };
                new == to || (new == from && old == to)
            })
            .collect()
    }

    /// The joint plan ending at `goal`, following parents back to the start.
    fn plan(&self, goal: usize) -> Plan {
        let mut chain = Vec::new();
        let mut at = Some(goal);
        while let Some(id) = at {
            let Some(n) = self.nodes.get(id) else { break };
            chain.push(id);
            at = n.parent;
        }
        chain.reverse();
        let mut paths: Vec<Vec<Cell>> = vec![Vec::with_capacity(chain.len()); self.agents];
        for id in chain {
            let Some(n) = self.nodes.get(id) else { continue };
            for (path, &c) in paths.iter_mut().zip(&n.positions) {
                if let Some(cell) = self.grid.cell(usize::from(c)) {
                    path.push(cell);
                }
            }
        }
        Plan { paths }
    }
}

/// The hash key of a standard node: positions, then goal-wait counters.
fn key(positions: &[u16], pending: &[u16]) -> Vec<u16> {
    positions.iter().chain(pending).copied().collect()
}
