//! LaCAM and LaCAM\*: search over configurations with PIBT successors.
//!
//! Written from the published algorithm (Okumura, "LaCAM: Search-Based Algorithm for Quick
//! Multi-Agent Pathfinding", AAAI-23, and "Improving LaCAM for Scalable Eventually Optimal
//! Multi-Agent Pathfinding", IJCAI-23).
//!
//! The high level is a depth-first search over configurations (one cell per agent). Each
//! high-level node carries a lazily grown constraint tree: a low-level node fixes where the first
//! `d` agents (in the node's priority order) go next. Popping a low-level node grows its children
//! (the next agent's moves and wait, shuffled) and asks PIBT for a successor configuration that
//! obeys its constraints. Every configuration is stored once, in the explored table; the search is
//! complete: when every constraint of every node has been tried without reaching the goals, the
//! instance has no solution.
//!
//! LaCAM\* keeps searching after the first solution until the time limit: nodes carry g-costs (sum
//! of costs; an agent pays 1 per step unless it is on its goal and stays there), a cheaper parent
//! found for a known configuration is propagated to its descendants (Dijkstra), and nodes whose
//! `f = g + h` (h: sum of goal distances) cannot beat the best solution are pruned.
//!
//! Two techniques of lacam3 (Okumura, "Engineering LaCAM\*", AAMAS 2024), each a switch of
//! [`Switches`] ([`LacamConfig::switches`]), change how PIBT makes a successor:
//!
//! - **scattering** ([`Switches::scatter`]): before the search, every agent gets a
//!   single-agent path that avoids the other agents' paths (space-utilisation optimisation, see
//!   `scatter.rs`); PIBT tries the next cell of that path first whenever the agent is on it, and
//!   the other cells by distance.
//! - **Monte-Carlo generation** ([`Switches::monte_carlo`]): PIBT runs that many times per
//!   low-level node (each with its own random tie-breaks) and the successor of the lowest sum of
//!   goal distances is kept (the first of those tied).

use std::collections::{HashMap, VecDeque};
use std::time::Duration;

use alpha_core::{Cell, HostGrid};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::deadline::Deadline;
use super::graph::{adjacency, cell_of, indices};
use super::scatter::Scatter;
use super::{Improvement, Plan, SolveOutcome, SolveReport};
use crate::instance::{Instance, InstanceError};
use crate::policy::GoalFields;

/// Settings of [`solve`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LacamConfig {
    /// LaCAM\*: keep refining the plan after the first solution until the time limit (or until
    /// the search space is exhausted, which proves the plan optimal for the g-cost).
    pub star: bool,
    /// Wall-clock budget of the whole solve, set-up included.
    pub time_limit: Duration,
    /// Seed of every random choice (tie-breaks, shuffles, restarts, the scattering's planning
    /// order): same seed, same search.
    pub seed: u64,
    /// How PIBT makes successors: scattering and Monte-Carlo generation.
    pub switches: Switches,
}

impl LacamConfig {
    /// LaCAM (first solution) within `time_limit`, with [`Switches::default`].
    pub fn new(time_limit: Duration, seed: u64) -> Self {
        LacamConfig {
            star: false,
            time_limit,
            seed,
            switches: Switches::default(),
        }
    }
}

/// The two lacam3 techniques of successor generation, each a switch (both off: the LaCAM of the
/// AAAI-23 and IJCAI-23 papers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Switches {
    /// Scattering: guide PIBT along single-agent paths that spread the agents over the map
    /// (computed before the search, in at most half the time left). Fewer agents queue in the
    /// same corridors, at the price of the scattering's time before the first solution. The
    /// search stays deterministic for a seed as long as the scattering ends within its budget
    /// (milliseconds on the trainer's maps, up to 0.2 s of CPU on the larger MovingAI ones).
    pub scatter: bool,
    /// Monte-Carlo generation: PIBT successors tried per low-level node, the one of the lowest
    /// sum of goal distances kept (1: plain LaCAM; 0 counts as 1). An expansion costs that many
    /// PIBT runs.
    pub monte_carlo: usize,
}

impl Switches {
    /// Both techniques off: plain LaCAM's successors.
    pub const OFF: Switches = Switches {
        scatter: false,
        monte_carlo: 1,
    };
}

impl Default for Switches {
    /// Both off: plain LaCAM, the fastest first solution and the planner behind every
    /// `expert:lacam` row, DAgger fallback and LaCAM training mix measured so far. Both on (4 PIBT
    /// runs per node) gives far better first plans at 3–9× their time (README, "Expert
    /// planners"); ask for it with `--scatter on --monte-carlo 4`.
    fn default() -> Self {
        Switches::OFF
    }
}

/// Probability of a random restart from the initial configuration when a known configuration is
/// met again (as in the IJCAI-23 paper).
const RESTART_RATE: f64 = 0.001;

/// No agent / no cell.
const NONE: u32 = u32::MAX;

/// One cell index per agent.
type Config = Vec<u32>;

/// Low-level node: agent `who[k]` must move to cell `to[k]`.
#[derive(Debug, Default, Clone)]
struct Constraint {
    who: Vec<u32>,
    to: Vec<u32>,
}

/// High-level node: a configuration, its search tree of constraints and its costs.
#[derive(Debug)]
struct Node {
    config: Config,
    parent: Option<usize>,
    /// Known successor configurations with the edge cost (LaCAM\* rewiring).
    successors: Vec<(usize, u64)>,
    priorities: Vec<f64>,
    order: Vec<u32>,
    tree: VecDeque<Constraint>,
    g: u64,
    h: u64,
}

impl Node {
    fn f(&self) -> u64 {
        self.g + self.h
    }
}

/// Solves `instance` on `grid` with LaCAM (or LaCAM\* when `config.star`).
///
/// Returns [`SolveOutcome::Solved`] with a valid plan (padded with goals), [`SolveOutcome::
/// NoSolution`] when the search space is exhausted without reaching the goals,
/// [`SolveOutcome::Timeout`] when the time limit ran out before any solution, or
/// [`SolveOutcome::InvalidInstance`] when `instance` does not fit `grid` ([`Instance::check`]).
/// `expanded` counts low-level nodes popped.
pub fn solve(grid: &HostGrid, instance: &Instance, config: &LacamConfig) -> SolveReport {
    solve_observed(grid, instance, config, &mut |_| {})
}

/// [`solve`], with `observer` hearing the first solution and, for LaCAM\*, every plan of a lower
/// sum of costs the refinement finds.
pub fn solve_observed(
    grid: &HostGrid,
    instance: &Instance,
    config: &LacamConfig,
    observer: &mut dyn FnMut(Improvement),
) -> SolveReport {
    let clock = Deadline::after(config.time_limit);
    let mut expanded = 0;
    let outcome = match Search::setup(grid, instance, config, &clock) {
        Setup::Ready(mut search) => {
            let mut heard = Heard {
                observer,
                g: u64::MAX,
                sum_of_costs: usize::MAX,
                chain: Vec::new(),
            };
            let outcome = search.run(grid, config.star, &clock, &mut expanded, &mut heard);
            // Freeing a long LaCAM* search (millions of small allocations) takes ~0.1 s: do it
            // off the caller's clock so the time limit holds (inline if no thread can start).
            let _ = std::thread::Builder::new().spawn(move || drop(search));
            outcome
        }
        Setup::Invalid(error) => SolveOutcome::InvalidInstance(error),
        Setup::NoSolution => SolveOutcome::NoSolution,
        Setup::Timeout => SolveOutcome::Timeout,
    };
    SolveReport {
        outcome,
        elapsed: clock.elapsed(),
        expanded,
    }
}

/// The first successor of the starts that LaCAM's search generates (its root's PIBT step under
/// no constraint), made with `config`'s scattering and Monte-Carlo count: one expansion, to see
/// what the successor generation does. `Ok(None)` when PIBT finds no successor or the time limit
/// ran out before; an error when `instance` does not fit `grid`.
pub fn first_successor(
    grid: &HostGrid,
    instance: &Instance,
    config: &LacamConfig,
) -> Result<Option<Vec<Cell>>, InstanceError> {
    let clock = Deadline::after(config.time_limit);
    match Search::setup(grid, instance, config, &clock) {
        Setup::Ready(mut search) => {
            let starts = search.starts.clone();
            let root = search.add_node(starts, None, 0);
            let constraint = search.nodes[root].tree.pop_front().unwrap_or_default();
            let found = search.successor(root, &constraint);
            Ok(found.then(|| search.pibt.to.iter().map(|&v| cell_of(grid, v)).collect()))
        }
        Setup::Invalid(error) => Err(error),
        Setup::NoSolution | Setup::Timeout => Ok(None),
    }
}

/// The best plan of a solve and its observer: the g-cost and the sum of costs of the last plan
/// reported, and its chain of nodes, root first. A plan of a lower g-cost may cost more (g counts
/// a wait on the goal as free even when the agent leaves it later), so the solve returns this
/// chain, not the last one found; the g-cost lets it skip plans that cannot be better.
struct Heard<'a> {
    observer: &'a mut dyn FnMut(Improvement),
    g: u64,
    sum_of_costs: usize,
    chain: Vec<usize>,
}

enum Setup {
    Ready(Box<Search>),
    Invalid(InstanceError),
    NoSolution,
    Timeout,
}

/// The map as adjacency lists plus per-agent goal distances, and PIBT's scratch space.
struct Pibt {
    /// Free 4-neighbours of every cell index.
    adj: Vec<Vec<u32>>,
    /// `dist[i][v]`: distance from cell `v` to agent i's goal.
    dist: Vec<Vec<u16>>,
    /// Agent on each cell now / reserved for next step.
    now: Vec<u32>,
    next: Vec<u32>,
    /// Cells whose `next` entry was written.
    touched: Vec<u32>,
    /// The successor configuration being built.
    to: Config,
    /// Every agent's goal cell.
    goals: Config,
    /// Scattered paths to follow, when [`Switches::scatter`] is on.
    scatter: Option<Scatter>,
    /// The best successor so far of a Monte-Carlo generation.
    best: Config,
}

impl Pibt {
    fn distance(&self, agent: usize, cell: u32) -> u16 {
        self.dist[agent][cell as usize]
    }

    /// The best of `samples` PIBT successors of `from` respecting `constraint` (the lowest sum of
    /// goal distances, the first of those tied), left in `self.to`; false if every run failed.
    fn sample(
        &mut self,
        from: &[u32],
        order: &[u32],
        constraint: &Constraint,
        samples: usize,
        rng: &mut ChaCha8Rng,
    ) -> bool {
        if samples <= 1 {
            return self.generate(from, order, constraint, rng);
        }
        let mut best = u64::MAX;
        for _ in 0..samples {
            if self.generate(from, order, constraint, rng) {
                let score = self.sum_of_distances(&self.to);
                if score < best {
                    best = score;
                    std::mem::swap(&mut self.best, &mut self.to);
                }
            }
        }
        if best == u64::MAX {
            return false;
        }
        std::mem::swap(&mut self.best, &mut self.to);
        true
    }

    /// Sum over agents of the distance from their cell in `config` to their goal.
    fn sum_of_distances(&self, config: &[u32]) -> u64 {
        config
            .iter()
            .enumerate()
            .map(|(i, &v)| u64::from(self.distance(i, v)))
            .sum()
    }

    /// A successor of `from` respecting `constraint`, left in `self.to`; false if none found.
    fn generate(&mut self, from: &[u32], order: &[u32], constraint: &Constraint, rng: &mut ChaCha8Rng) -> bool {
        self.to.clear();
        self.to.resize(from.len(), NONE);
        for (i, &v) in from.iter().enumerate() {
            self.now[v as usize] = i as u32;
        }
        let ok = self.fill(from, order, constraint, rng);
        for &v in from {
            self.now[v as usize] = NONE;
        }
        for &v in &self.touched {
            self.next[v as usize] = NONE;
        }
        self.touched.clear();
        ok
    }

    fn reserve(&mut self, agent: u32, cell: u32) {
        self.next[cell as usize] = agent;
        self.touched.push(cell);
        self.to[agent as usize] = cell;
    }

    fn fill(&mut self, from: &[u32], order: &[u32], constraint: &Constraint, rng: &mut ChaCha8Rng) -> bool {
        for (&i, &u) in constraint.who.iter().zip(&constraint.to) {
            if self.next[u as usize] != NONE {
                return false;
            }
            let j = self.now[u as usize];
            if j != NONE && j != i && self.to[j as usize] == from[i as usize] {
                return false;
            }
            self.reserve(i, u);
        }
        for &i in order {
            if self.to[i as usize] == NONE && !self.push(i, from, rng) {
                return false;
            }
        }
        true
    }

    /// PIBT for agent `i`: best free cell first, pushing (priority inheritance) the agent on it,
    /// backtracking if that agent cannot move. With the swap technique of the IJCAI-23 paper:
    /// when `i` and the agent on its best cell must pass each other in a corridor, `i` tries its
    /// worst cell first and pulls that agent behind it.
    fn push(&mut self, i: u32, from: &[u32], rng: &mut ChaCha8Rng) -> bool {
        let v = from[i as usize];
        let mut candidates = [v; 5];
        let neighbours = &self.adj[v as usize];
        let len = neighbours.len() + 1;
        candidates[..neighbours.len()].copy_from_slice(neighbours);
        let candidates = &mut candidates[..len];
        candidates.shuffle(rng);
        candidates.sort_by_key(|&u| self.distance(i as usize, u));
        if let Some(guide) = self.scatter.as_ref().and_then(|s| s.next(i as usize, v)) {
            if let Some(k) = candidates.iter().position(|&u| u == guide) {
                candidates[..=k].rotate_right(1);
            }
        }
        let partner = self.swap_partner(i, candidates[0], from);
        if partner.is_some() {
            candidates.reverse();
        }
        let first = candidates[0];
        for &u in candidates.iter() {
            if self.next[u as usize] != NONE {
                continue;
            }
            let j = self.now[u as usize];
            if j != NONE && self.to[j as usize] == v {
                continue; // swap conflict
            }
            self.reserve(i, u);
            if j != NONE && j != i && self.to[j as usize] == NONE && !self.push(j, from, rng) {
                continue;
            }
            if let Some(k) = partner
                && u == first
                && self.to[k as usize] == NONE
                && self.next[v as usize] == NONE
                && from[k as usize] != u
            {
                self.reserve(k, v);
            }
            return true;
        }
        self.reserve(i, v);
        false
    }

    /// The agent `i` should swap with: the unplanned agent on `best` (`i`'s preferred cell), if
    /// they must pass each other and a branch behind `i` lets them.
    fn swap_partner(&self, i: u32, best: u32, from: &[u32]) -> Option<u32> {
        let v = from[i as usize];
        if best == v {
            return None;
        }
        let j = self.now[best as usize];
        if j != NONE
            && self.to[j as usize] == NONE
            && self.swap_required(i as usize, j as usize, v, best)
            && self.swap_possible(best, v)
        {
            return Some(j);
        }
        // Clearing: a neighbour that must pass through `v` towards `best`.
        self.adj[v as usize].iter().find_map(|&u| {
            let k = self.now[u as usize];
            (k != NONE
                && u != best
                && self.swap_required(k as usize, i as usize, v, best)
                && self.swap_possible(best, v))
            .then_some(k)
        })
    }

    /// The neighbours of `cell` other than `back` an agent could step to: dead ends held by an
    /// agent on its own goal do not count. Returns their number and one of them.
    fn exits(&self, cell: u32, back: u32, goals: impl Fn(u32) -> bool) -> (usize, u32) {
        let mut count = 0;
        let mut any = NONE;
        for &u in &self.adj[cell as usize] {
            let parked = self.adj[u as usize].len() == 1 && goals(u);
            if u != back && !parked {
                count += 1;
                any = u;
            }
        }
        (count, any)
    }

    /// Whether `pusher` (on `pusher_at`) heading to its goal through `puller_at` and `puller`
    /// heading the other way must swap: the way ahead has no branch to step aside into.
    fn swap_required(&self, pusher: usize, puller: usize, pusher_at: u32, puller_at: u32) -> bool {
        let (mut back, mut ahead) = (pusher_at, puller_at);
        for _ in 0..self.adj.len() {
            if self.distance(pusher, ahead) >= self.distance(pusher, back) {
                break;
            }
            let (count, next) = self.exits(ahead, back, |u| self.parked(u));
            if count >= 2 {
                return false;
            }
            if count == 0 {
                break;
            }
            (back, ahead) = (ahead, next);
        }
        self.distance(puller, back) < self.distance(puller, ahead)
            && (self.distance(pusher, back) == 0 || self.distance(pusher, ahead) < self.distance(pusher, back))
    }

    /// Whether walking back from `start` (away from `origin`) reaches a branch where two agents
    /// can pass each other.
    fn swap_possible(&self, origin: u32, start: u32) -> bool {
        let (mut back, mut ahead) = (origin, start);
        for _ in 0..self.adj.len() {
            if ahead == origin {
                return false;
            }
            let (count, next) = self.exits(ahead, back, |u| self.parked(u));
            if count >= 2 {
                return true;
            }
            if count == 0 {
                return false;
            }
            (back, ahead) = (ahead, next);
        }
        false
    }

    /// Whether an agent sits on its goal at `cell` now.
    fn parked(&self, cell: u32) -> bool {
        let a = self.now[cell as usize];
        a != NONE && self.goals[a as usize] == cell
    }
}

struct Search {
    pibt: Pibt,
    starts: Config,
    goals: Config,
    nodes: Vec<Node>,
    explored: HashMap<Config, usize>,
    /// Per-agent random tie-break of priorities, in [0, 1).
    tiebreak: Vec<f64>,
    /// PIBT runs per low-level node ([`Switches::monte_carlo`], at least 1).
    samples: usize,
    rng: ChaCha8Rng,
}

impl Search {
    fn setup(grid: &HostGrid, instance: &Instance, config: &LacamConfig, clock: &Deadline) -> Setup {
        if let Err(error) = instance.check(grid) {
            return Setup::Invalid(error);
        }
        let n = instance.agents();
        let cells = grid.cell_count();
        // Checked: every cell is on the map.
        let (starts, goals) = (indices(grid, instance.starts()), indices(grid, instance.goals()));
        let adj = adjacency(grid);
        let Ok(fields) = GoalFields::new(grid, instance.goals()) else {
            // Not reached: the check put every goal on a free cell of `grid`.
            return Setup::NoSolution;
        };
        if clock.expired() {
            return Setup::Timeout;
        }
        let dist = fields.into_fields();
        let scatter = config.switches.scatter.then(|| {
            let budget = Deadline::after(clock.remaining() / 2);
            Scatter::build(&adj, &dist, &starts, &goals, config.seed, &budget)
        });
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let tiebreak = (0..n).map(|_| rng.random::<f64>()).collect();
        Setup::Ready(Box::new(Search {
            pibt: Pibt {
                adj,
                dist,
                now: vec![NONE; cells],
                next: vec![NONE; cells],
                touched: Vec::new(),
                to: Vec::with_capacity(n),
                goals: goals.clone(),
                scatter,
                best: Vec::with_capacity(n),
            },
            starts,
            goals,
            nodes: Vec::new(),
            explored: HashMap::new(),
            tiebreak,
            samples: config.switches.monte_carlo.max(1),
            rng,
        }))
    }

    /// Sum of costs of the move `from → to`: 1 per agent, except one staying on its goal.
    fn edge_cost(&self, from: &[u32], to: &[u32]) -> u64 {
        let staying = |i: usize| from[i] == self.goals[i] && to[i] == self.goals[i];
        (0..from.len()).filter(|&i| !staying(i)).count() as u64
    }

    fn add_node(&mut self, config: Config, parent: Option<usize>, g: u64) -> usize {
        let n = config.len();
        let priorities: Vec<f64> = (0..n)
            .map(|i| {
                let at_goal = config[i] == self.goals[i];
                match parent {
                    None => {
                        let d = f64::from(self.pibt.distance(i, config[i]));
                        (d + self.tiebreak[i]) / (n as f64 + 1.0)
                    }
                    Some(p) if at_goal => self.nodes[p].priorities[i].fract(),
                    Some(p) => self.nodes[p].priorities[i] + 1.0,
                }
            })
            .collect();
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_by(|&a, &b| priorities[b as usize].total_cmp(&priorities[a as usize]));
        let h = (0..n).map(|i| u64::from(self.pibt.distance(i, config[i]))).sum();
        let id = self.nodes.len();
        self.explored.insert(config.clone(), id);
        self.nodes.push(Node {
            config,
            parent,
            successors: Vec::new(),
            priorities,
            order,
            tree: VecDeque::from([Constraint::default()]),
            g,
            h,
        });
        id
    }

    /// Grows the constraint tree of node `id` below `constraint`: the next agent in the node's
    /// order goes to each of its neighbours or stays.
    fn expand_low(&mut self, id: usize, constraint: &Constraint) {
        let node = &mut self.nodes[id];
        let depth = constraint.who.len();
        let Some(&agent) = node.order.get(depth) else {
            return;
        };
        let v = node.config[agent as usize];
        let mut cells = self.pibt.adj[v as usize].clone();
        cells.push(v);
        cells.shuffle(&mut self.rng);
        for u in cells {
            let mut child = constraint.clone();
            child.who.push(agent);
            child.to.push(u);
            node.tree.push_back(child);
        }
    }

    /// Grows node `top`'s constraint tree below `constraint` and generates the successor of
    /// `top` that obeys `constraint`, left in `self.pibt.to`; false if PIBT found none.
    fn successor(&mut self, top: usize, constraint: &Constraint) -> bool {
        self.expand_low(top, constraint);
        let node = &self.nodes[top];
        self.pibt
            .sample(&node.config, &node.order, constraint, self.samples, &mut self.rng)
    }

    /// LaCAM\*: `from → to` is a (new) edge; propagate cheaper g-costs from `from` onwards.
    fn rewrite(&mut self, from: usize, to: usize, best: Option<usize>, open: &mut Vec<usize>, clock: &Deadline) {
        let cost = self.edge_cost(&self.nodes[from].config, &self.nodes[to].config);
        if !self.nodes[from].successors.iter().any(|&(s, _)| s == to) {
            self.nodes[from].successors.push((to, cost));
        }
        let mut queue = VecDeque::from([from]);
        while let Some(a) = queue.pop_front() {
            if clock.expired() {
                return; // costs stay upper bounds: plans remain valid
            }
            for k in 0..self.nodes[a].successors.len() {
                let (b, cost) = self.nodes[a].successors[k];
                let g = self.nodes[a].g + cost;
                if g < self.nodes[b].g {
                    self.nodes[b].g = g;
                    self.nodes[b].parent = Some(a);
                    queue.push_back(b);
                    if best.is_some_and(|best| self.nodes[b].f() < self.nodes[best].f()) {
                        open.push(b);
                    }
                }
            }
        }
    }

    /// Reports the plan ending at node `goal` to `heard`, and keeps its chain there, if its
    /// g-cost dropped and its sum of costs with it.
    fn report(&self, goal: usize, clock: &Deadline, heard: &mut Heard) {
        let g = self.nodes[goal].g;
        if g >= heard.g {
            return;
        }
        heard.g = g;
        let chain = self.chain(goal);
        let sum_of_costs = (0..self.goals.len())
            .map(|i| {
                chain
                    .iter()
                    .rposition(|&id| self.nodes[id].config[i] != self.goals[i])
                    .map_or(0, |t| t + 1)
            })
            .sum();
        if sum_of_costs < heard.sum_of_costs {
            heard.sum_of_costs = sum_of_costs;
            heard.chain = chain;
            (heard.observer)(Improvement {
                elapsed: clock.elapsed(),
                sum_of_costs,
            });
        }
    }

    fn run(
        &mut self,
        grid: &HostGrid,
        star: bool,
        clock: &Deadline,
        expanded: &mut u64,
        heard: &mut Heard,
    ) -> SolveOutcome {
        let root = self.add_node(self.starts.clone(), None, 0);
        let mut open = vec![root];
        let mut best: Option<usize> = None;
        let mut timed_out = false;
        while let Some(&top) = open.last() {
            if clock.expired() {
                timed_out = true;
                break;
            }
            let best_f = best.map(|b| self.nodes[b].f());
            if best_f.is_some_and(|f| self.nodes[top].f() >= f) {
                open.pop();
                continue;
            }
            if best.is_none() && self.nodes[top].config == self.goals {
                best = Some(top);
                self.report(top, clock, heard);
                if !star {
                    break;
                }
                continue;
            }
            let Some(constraint) = self.nodes[top].tree.pop_front() else {
                open.pop();
                continue;
            };
            *expanded += 1;
            if !self.successor(top, &constraint) {
                continue;
            }
            let next = std::mem::take(&mut self.pibt.to);
            if let Some(&known) = self.explored.get(&next) {
                self.pibt.to = next;
                if star {
                    self.rewrite(top, known, best, &mut open, clock);
                    if let Some(goal) = best {
                        self.report(goal, clock, heard);
                    }
                }
                let insert = if self.rng.random::<f64>() >= RESTART_RATE {
                    known
                } else {
                    root
                };
                if best.is_none_or(|b| self.nodes[insert].f() < self.nodes[b].f()) {
                    open.push(insert);
                }
            } else {
                let cost = self.edge_cost(&self.nodes[top].config, &next);
                let g = self.nodes[top].g + cost;
                let id = self.add_node(next, Some(top), g);
                self.nodes[top].successors.push((id, cost));
                if best.is_none_or(|b| self.nodes[id].f() < self.nodes[b].f()) {
                    open.push(id);
                }
            }
        }
        match best {
            Some(_) => SolveOutcome::Solved(self.plan(grid, &heard.chain)),
            None if timed_out => SolveOutcome::Timeout,
            None => SolveOutcome::NoSolution,
        }
    }

    /// The nodes from the root to node `goal`, by backtracking parents.
    fn chain(&self, goal: usize) -> Vec<usize> {
        let mut chain = vec![goal];
        let mut current = goal;
        while let Some(p) = self.nodes[current].parent {
            chain.push(p);
            current = p;
        }
        chain.reverse();
        chain
    }

    /// The plan of a chain of nodes, root first.
    fn plan(&self, grid: &HostGrid, chain: &[usize]) -> Plan {
        let n = self.goals.len();
        let paths = (0..n)
            .map(|i| {
                chain
                    .iter()
                    .map(|&id| cell_of(grid, self.nodes[id].config[i]))
                    .collect()
            })
            .collect();
        Plan { paths }
    }
}
