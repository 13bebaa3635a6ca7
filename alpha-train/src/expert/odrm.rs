//! ODrM\*: recursive M\* with operator decomposition (Wagner & Choset, "Subdimensional
//! expansion for multirobot path planning", AIJ 2015; Ferner, Wagner & Choset, ICRA 2013),
//! inflated.
//!
//! # What is implemented
//!
//! - **M\***: every agent outside the node's *collision set* follows its individual optimal
//!   policy ([`alpha_core::descend`] on its goal's distance field; on the goal it waits). A
//!   collision (vertex or swap; following is allowed, the simulator's semantics) found while
//!   generating a successor adds the colliding agents to the collision set of the node being
//!   expanded, and the grown set is back-propagated along the *back-propagation sets* (every
//!   node a node was generated from) to all ancestors, re-opening each node whose set grew.
//! - **Recursive collision sets (the "r" of rM\*)**: a collision set is a partition into
//!   disjoint *groups*, kept as a sorted `Vec` of sorted agent lists. A collision between agents
//!   `a` and `b` merges the group of `a`, the group of `b` and the two agents into one group;
//!   groups whose agents never collided with each other stay apart (also when sets are merged
//!   during back-propagation). When expanding a node:
//!   - if its set is one group holding *every* agent of the search, the search branches jointly
//!     over all of them (with operator decomposition, below);
//!   - otherwise the node has exactly one successor: agents outside the set follow their
//!     individual policies and each group follows the **optimal policy of its own subproblem**,
//!     found by a recursive ODrM\* search over just that group's agents (from the group's current
//!     cells and goal-wait counters to the group's goals, same `eps`, same cost rule, same
//!     deadline). The recursion ends because every group is smaller than the search it is in.
//!
//!   Sub-search results are **memoised for the whole call of [`solve`]**: when a sub-search for
//!   group `G` succeeds, every state `(G, cells of G, wait counters of G)` along its plan is
//!   stored with the next cells of that plan, so a later lookup from any of these states (from
//!   any node, at any recursion level) costs one hash lookup. An entry that is already stored is
//!   never overwritten, which keeps the policy of each group consistent (with `eps = 1` each
//!   stored step is the first step of an optimal plan from that state, and following stored steps
//!   stays optimal). `k` independent pairwise conflicts thus cost `k` small two-agent searches
//!   instead of one joint search over `2k` agents.
//! - **Operator decomposition (OD)**, used in the joint case: the agents are assigned their
//!   moves one at a time, in agent order; each partial assignment is an *intermediate* node with
//!   its own `f = g + eps · h` in the open list, so unpromising branches are pruned before the
//!   full `5^n` product is formed. Intermediate nodes are not shared between different standard
//!   parents (they are identified by their parent), which is correct but merges fewer duplicates
//!   than Standley's OD.
//! - **Inflation**: `h` is the sum of the agents' BFS distances to their goals, multiplied by
//!   [`OdrmConfig::eps`]; `eps = 1` gives an optimal plan.
//!
//! # Simplifications and limits
//!
//! - With `eps > 1` the sub-searches are inflated too, and a stored step is only the first step
//!   of *some* bounded-suboptimal plan from its state, not of an optimal one; the `eps` bound on
//!   the cost is the one claimed for inflated rM\* in the paper and is not proven for this code.
//!   With `eps = 1` every level is exact and the plan is optimal.
//! - A subproblem that a sub-search finds unsolvable (its open list empties) makes the node that
//!   asked for it a dead end; this is not cached. A sub-search that runs out of time ends the
//!   whole search with [`SolveOutcome::Timeout`].
//! - The memo is not shared between calls of [`solve`], and a sub-search's own nodes are freed
//!   when it ends (only the steps along its plan are kept).
//! - [`SolveReport::expanded`] counts the expansions (standard and intermediate nodes) of all
//!   searches, the sub-searches included.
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
//! [`SolveOutcome::NoSolution`] is returned when the open list does empty, and
//! [`SolveOutcome::InvalidInstance`] when the instance does not fit the grid ([`Instance::check`];
//! an instance made for this grid always fits, unreachable goals included).

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};
use std::time::Duration;

use alpha_core::{Cell, HostGrid, UNREACHABLE, descend};

use super::deadline::Deadline;
use super::{Plan, SolveOutcome, SolveReport};
use crate::instance::Instance;
use crate::policy::GoalFields;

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

/// Solves `instance` on `grid` with inflated ODrM\* (see the module docs). The plan, when found,
/// has every path of the same length, padded with the goals. [`SolveReport::elapsed`] is the
/// search time, taken before the search's memory is freed (after a search of millions of nodes,
/// freeing it adds up to a few tenths of a second).
pub fn solve(grid: &HostGrid, instance: &Instance, config: &OdrmConfig) -> SolveReport {
    let deadline = Deadline::after(config.time_limit);
    let prepared = match instance.check(grid) {
        Ok(()) => prepare(grid, instance),
        Err(error) => Err(SolveOutcome::InvalidInstance(error)),
    };
    let Prepared { fields, goals, starts } = match prepared {
        Ok(prepared) => prepared,
        Err(outcome) => {
            return SolveReport {
                outcome,
                elapsed: deadline.elapsed(),
                expanded: 0,
            };
        }
    };
    let mut memo = Memo {
        steps: HashMap::new(),
        expanded: 0,
        pops: 0,
        deadline,
    };
    let agents = starts.len();
    let pending = vec![0; agents];
    let mut search = Search::new(
        grid,
        config.eps.max(1.0),
        &fields,
        &goals,
        (0..agents).collect(),
        starts,
        pending,
    );
    let outcome = match search.run(&mut memo) {
        Found::Goal(node) => SolveOutcome::Solved(search.plan(node)),
        Found::Exhausted => SolveOutcome::NoSolution,
        Found::Timeout => SolveOutcome::Timeout,
    };
    // Measured before the search's memory is freed: after a long search, freeing millions of
    // nodes takes a further fraction of a second of the caller's time.
    let elapsed = deadline.elapsed();
    let expanded = memo.expanded;
    drop(search);
    drop(memo);
    SolveReport {
        outcome,
        elapsed,
        expanded,
    }
}

/// Per agent: its goal's distance field, its goal cell, its start cell (cell indices).
struct Prepared {
    fields: Vec<Vec<u16>>,
    goals: Vec<u16>,
    starts: Vec<u16>,
}

/// The [`Prepared`] data of every agent of `instance`, checked on `grid`. The error (not
/// reached for a checked instance) is [`SolveOutcome::NoSolution`].
fn prepare(grid: &HostGrid, instance: &Instance) -> Result<Prepared, SolveOutcome> {
    let fields = GoalFields::new(grid, instance.goals()).map_err(|_| SolveOutcome::NoSolution)?;
    let index = |cell: Cell| {
        grid.index(cell)
            .ok()
            .and_then(|i| u16::try_from(i).ok())
            .ok_or(SolveOutcome::NoSolution)
    };
    let mut goals = Vec::with_capacity(instance.agents());
    let mut starts = Vec::with_capacity(instance.agents());
    for (&start, &goal) in instance.starts().iter().zip(instance.goals()) {
        goals.push(index(goal)?);
        starts.push(index(start)?);
    }
    Ok(Prepared {
        fields: fields.into_fields(),
        goals,
        starts,
    })
}

/// State shared by the top-level search and all its recursive sub-searches.
struct Memo {
    /// `(global agent ids of a group, key(cells, wait counters) of the group)` → the group's
    /// next cells under its subproblem's plan.
    steps: HashMap<(Vec<usize>, Vec<u16>), Vec<u16>>,
    /// Expansions of all searches.
    expanded: u64,
    /// Pops of all searches (for the clock).
    pops: u64,
    deadline: Deadline,
}

impl Memo {
    /// Counts a pop; true when the time limit has run out.
    fn tick(&mut self) -> bool {
        self.pops += 1;
        self.pops % CLOCK_EVERY == 0 && self.deadline.expired()
    }
}

/// The time limit ran out inside a sub-search.
struct TimedOut;

/// How a search ended.
enum Found {
    Goal(usize),
    Exhausted,
    Timeout,
}

/// A collision set: disjoint groups of agents, each sorted, the groups sorted by first agent.
type Groups = Vec<Vec<usize>>;

/// Merges `group` into `groups`: every group sharing an agent with it, and `group` itself,
/// become one group.
fn merge_group(groups: &mut Groups, group: &[usize]) {
    let mut merged = group.to_vec();
    groups.retain(|g| {
        if g.iter().any(|a| group.contains(a)) {
            merged.extend_from_slice(g);
            false
        } else {
            true
        }
    });
    merged.sort_unstable();
    merged.dedup();
    groups.push(merged);
    groups.sort_unstable_by_key(|g| g.first().copied());
}

/// Merges every group of `other` into `groups`; true when `groups` changed.
fn merge_groups(groups: &mut Groups, other: &Groups) -> bool {
    let before = groups.clone();
    for group in other {
        merge_group(groups, group);
    }
    *groups != before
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
    collisions: Groups,
    /// Nodes this one was generated from (the back-propagation set).
    back: Vec<usize>,
    /// Bumped whenever `g` or the collision set changes; older open entries are stale.
    version: u32,
}

/// A partial joint move of a node whose collision set is the whole team: the first `assigned`
/// agents already have their next cell.
struct Intermediate {
    base: usize,
    base_version: u32,
    /// Agents (in order) whose move is assigned.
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

/// One (sub-)search over the agents `ids`; its agents are numbered `0..ids.len()` locally.
struct Search<'a> {
    grid: &'a HostGrid,
    eps: f64,
    /// Distance fields of all agents of the instance, by global id.
    all_fields: &'a [Vec<u16>],
    /// Goals of all agents of the instance, by global id.
    all_goals: &'a [u16],
    /// Global id of each local agent, ascending.
    ids: Vec<usize>,
    /// Goal of each local agent.
    goals: Vec<u16>,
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

/// Whether moves `a: from → to` and `b: from → to` collide: same new cell, or a swap.
fn collide(a_from: u16, a_to: u16, b_from: u16, b_to: u16) -> bool {
    a_to == b_to || (a_to == b_from && b_to == a_from)
}

impl<'a> Search<'a> {
    fn new(
        grid: &'a HostGrid,
        eps: f64,
        all_fields: &'a [Vec<u16>],
        all_goals: &'a [u16],
        ids: Vec<usize>,
        starts: Vec<u16>,
        pending: Vec<u16>,
    ) -> Self {
        let goals = ids.iter().map(|&id| all_goals.get(id).copied().unwrap_or(0)).collect();
        let mut search = Search {
            grid,
            eps,
            all_fields,
            all_goals,
            ids,
            goals,
            nodes: Vec::new(),
            index: HashMap::new(),
            open: BinaryHeap::new(),
        };
        let h = search.heuristic(&starts);
        search.index.insert(key(&starts, &pending), 0);
        search.nodes.push(Node {
            positions: starts,
            pending,
            g: 0,
            h,
            parent: None,
            collisions: Groups::new(),
            back: Vec::new(),
            version: 0,
        });
        search.push_standard(0);
        search
    }

    fn agents(&self) -> usize {
        self.ids.len()
    }

    fn field(&self, agent: usize) -> Option<&'a Vec<u16>> {
        self.ids.get(agent).and_then(|&id| self.all_fields.get(id))
    }

    fn distance(&self, agent: usize, cell: u16) -> u64 {
        self.field(agent)
            .and_then(|f| f.get(usize::from(cell)))
            .map_or(u64::from(UNREACHABLE), |d| u64::from(*d))
    }

    fn heuristic(&self, positions: &[u16]) -> u64 {
        positions.iter().enumerate().map(|(a, &c)| self.distance(a, c)).sum()
    }

    fn f(&self, g: u64, h: u64) -> f64 {
        g as f64 + self.eps * h as f64
    }

    /// Whether a collision set is one group holding every agent of this search.
    fn is_joint(&self, groups: &Groups) -> bool {
        matches!(groups.as_slice(), [only] if only.len() == self.agents())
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

    fn run(&mut self, memo: &mut Memo) -> Found {
        while let Some(Open { entry, .. }) = self.open.pop() {
            if memo.tick() {
                return Found::Timeout;
            }
            match entry {
                Entry::Standard { node, version } => {
                    let Some(n) = self.nodes.get(node) else { continue };
                    if n.version != version {
                        continue;
                    }
                    memo.expanded += 1;
                    if n.positions == self.goals {
                        return Found::Goal(node);
                    }
                    if self.expand_standard(node, memo).is_err() {
                        return Found::Timeout;
                    }
                }
                Entry::Intermediate(inter) => {
                    let current = self.nodes.get(inter.base).map(|n| n.version);
                    if current != Some(inter.base_version) {
                        continue;
                    }
                    memo.expanded += 1;
                    self.expand_intermediate(inter);
                }
            }
        }
        Found::Exhausted
    }

    /// Joint node: starts the one-agent-at-a-time expansion. Otherwise: the single successor in
    /// which agents outside the collision set follow their individual policies and each group
    /// follows its subproblem's plan.
    fn expand_standard(&mut self, node: usize, memo: &mut Memo) -> Result<(), TimedOut> {
        let Some(n) = self.nodes.get(node) else { return Ok(()) };
        let base = n.positions.clone();
        let pending = n.pending.clone();
        let (g, version) = (n.g, n.version);
        if self.is_joint(&n.collisions) {
            let inter = Intermediate {
                base: node,
                base_version: version,
                assigned: 0,
                positions: base,
                pending,
                g,
                h: n.h,
            };
            self.expand_intermediate(inter);
            return Ok(());
        }
        let groups = n.collisions.clone();
        let mut next = base.clone();
        for (agent, cell) in next.iter_mut().enumerate() {
            if !groups.iter().any(|group| group.contains(&agent)) {
                *cell = self.policy(agent, *cell);
            }
        }
        for group in &groups {
            // An unsolvable subproblem makes this node a dead end.
            let Some(cells) = self.group_step(memo, group, &base, &pending)? else {
                return Ok(());
            };
            for (&agent, cell) in group.iter().zip(cells) {
                if let Some(c) = next.get_mut(agent) {
                    *c = cell;
                }
            }
        }
        let mut hits = Groups::new();
        for (a, (&a_from, &a_to)) in base.iter().zip(&next).enumerate() {
            for (b, (&b_from, &b_to)) in base.iter().zip(&next).enumerate().skip(a + 1) {
                if collide(a_from, a_to, b_from, b_to) {
                    hits.push(vec![a, b]);
                }
            }
        }
        if !hits.is_empty() {
            // The only successor collides: grow the set (merging groups) and retry later.
            self.back_propagate(node, hits);
            return Ok(());
        }
        let mut cost = g;
        let mut new_pending = pending.clone();
        for (agent, w) in new_pending.iter_mut().enumerate() {
            let (Some(&goal), Some(&from), Some(&to)) = (self.goals.get(agent), base.get(agent), next.get(agent))
            else {
                return Ok(());
            };
            let (c, wait) = step_cost(goal, from, *w, to);
            cost += c;
            *w = wait;
        }
        let h = self.heuristic(&next);
        self.finish(Intermediate {
            base: node,
            base_version: version,
            assigned: 0,
            positions: next,
            pending: new_pending,
            g: cost,
            h,
        });
        Ok(())
    }

    /// The next cells of `group` (local agents) from `positions` / `pending`, following the plan
    /// of the group's own subproblem: from the memo, or from a recursive sub-search whose plan is
    /// then stored. `Ok(None)` when the subproblem has no solution.
    fn group_step(
        &self,
        memo: &mut Memo,
        group: &[usize],
        positions: &[u16],
        pending: &[u16],
    ) -> Result<Option<Vec<u16>>, TimedOut> {
        let ids: Vec<usize> = group.iter().filter_map(|&a| self.ids.get(a).copied()).collect();
        let cells: Vec<u16> = group.iter().filter_map(|&a| positions.get(a).copied()).collect();
        let waits: Vec<u16> = group.iter().filter_map(|&a| pending.get(a).copied()).collect();
        let goals: Vec<u16> = group.iter().filter_map(|&a| self.goals.get(a).copied()).collect();
        if cells == goals {
            return Ok(Some(cells));
        }
        let state = (ids, key(&cells, &waits));
        if let Some(step) = memo.steps.get(&state) {
            return Ok(Some(step.clone()));
        }
        let mut sub = Search::new(
            self.grid,
            self.eps,
            self.all_fields,
            self.all_goals,
            state.0.clone(),
            cells,
            waits,
        );
        match sub.run(memo) {
            Found::Timeout => Err(TimedOut),
            Found::Exhausted => Ok(None),
            Found::Goal(end) => {
                let chain = sub.chain(end);
                for pair in chain.windows(2) {
                    let (Some(from), Some(to)) = (
                        pair.first().and_then(|&i| sub.nodes.get(i)),
                        pair.get(1).and_then(|&i| sub.nodes.get(i)),
                    ) else {
                        continue;
                    };
                    memo.steps
                        .entry((state.0.clone(), key(&from.positions, &from.pending)))
                        .or_insert_with(|| to.positions.clone());
                }
                Ok(memo.steps.get(&state).cloned())
            }
        }
    }

    /// Branches the next agent over its five actions (joint case: every agent is in the set).
    fn expand_intermediate(&mut self, inter: Intermediate) {
        let agent = inter.assigned;
        let Some(base) = self.nodes.get(inter.base) else { return };
        let base_positions = base.positions.clone();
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
            // Agents `0..agent` already have their move; the collision set cannot grow (it is the
            // whole team), so a colliding move is simply dropped.
            let hit = (0..agent).any(|b| match (base_positions.get(b), inter.positions.get(b)) {
                (Some(&b_from), Some(&b_to)) => collide(from, to, b_from, b_to),
                _ => false,
            });
            if hit {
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
            if child.assigned == self.agents() {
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
                    collisions: Groups::new(),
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

    /// Merges `set` into `node`'s collision set and, where it changed, re-opens the node and
    /// passes its set on to every node it was generated from.
    fn back_propagate(&mut self, node: usize, set: Groups) {
        let mut work = vec![(node, set)];
        while let Some((id, set)) = work.pop() {
            let Some(n) = self.nodes.get_mut(id) else { continue };
            if !merge_groups(&mut n.collisions, &set) {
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
        let (Some(cell), Some(field)) = (self.grid.cell(usize::from(from)), self.field(agent)) else {
            return from;
        };
        let action = descend(self.grid, field, cell);
        self.grid
            .step(cell, action)
            .and_then(|c| self.grid.index(c).ok())
            .and_then(|i| u16::try_from(i).ok())
            .unwrap_or(from)
    }

    /// The nodes from the start to `goal`, following parents.
    fn chain(&self, goal: usize) -> Vec<usize> {
        let mut chain = Vec::new();
        let mut at = Some(goal);
        while let Some(id) = at {
            let Some(n) = self.nodes.get(id) else { break };
            chain.push(id);
            at = n.parent;
        }
        chain.reverse();
        chain
    }

    /// The joint plan ending at `goal`.
    fn plan(&self, goal: usize) -> Plan {
        let chain = self.chain(goal);
        let mut paths: Vec<Vec<Cell>> = vec![Vec::with_capacity(chain.len()); self.agents()];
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
