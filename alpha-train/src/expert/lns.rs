//! LaCAM + LNS: LaCAM's first plan, refined by large neighbourhood search until the time limit.
//!
//! Written from the published algorithm (Li, Chen, Harabor, Stuckey, Koenig, "Anytime
//! Multi-Agent Path Finding via Large Neighborhood Search", IJCAI-21). Each iteration destroys a
//! neighbourhood of agents (removes their paths), replans them one at a time in random order by
//! space-time A\* or SIPP ([`Replanner`]) against every other path (prioritized planning), and
//! keeps the result only when the sum of costs drops; otherwise the old paths come back. Three
//! destroy heuristics, chosen adaptively (each one's weight follows the improvements it has
//! brought):
//!
//! - **random**: agents drawn uniformly;
//! - **agent-based**: the most delayed agent (its cost over its distance; one not picked since the
//!   last reset), and the agents met by random walks along space-time points from which it could
//!   still arrive sooner: the agents in its way;
//! - **map-based**: the agents whose paths visit cells near a random intersection (a cell of three
//!   or more free neighbours), nearest cells first.
//!
//! Paths end at the agent's arrival (its cost: the time from which it stays on its goal), and an
//! arrived agent rests on its goal for the rest of time: a replanned agent may not enter a cell
//! where another rests from then on, and may arrive only after the last time another path visits
//! its goal. A search never looks past the time at which the neighbourhood could still improve:
//! its agent's cost is bounded by the neighbourhood's old cost, less what the agents planned before
//! it cost and the distances of those after it, less one. That bound is also what makes every
//! search finite.
//!
//! Determinism: the same seed gives the same plan when the refinement is stopped by
//! [`LnsConfig::iterations`] (or ends because the plan reached the lower bound) before the time
//! limit; stopped by the time limit, the plan depends on how far the refinement got, as with
//! LaCAM\*. The time limit is checked between iterations and every 256 expansions of a search.
//!
//! With [`LnsConfig::threads`] above 1 the iterations run in rounds: each thread repairs one
//! neighbourhood on its own copy of the plan, and the repairs are then applied in thread order,
//! each that still fits the plan as it stands (no conflict with the paths applied before it) and
//! still lowers the sum of costs. Every choice is made on one thread, so the same seed, thread
//! count and iteration count give the same plan, whatever the threads' timing; one thread is the
//! loop above, and another thread count gives another plan.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use alpha_core::{HostGrid, UNREACHABLE};
use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::deadline::Deadline;
use super::graph::{adjacency, cell_of, indices};
use super::lacam::{self, LacamConfig, Switches};
use super::sipp::Sipp;
use super::validate::{PlanError, metrics, validate};
use super::{Improvement, Plan, SolveOutcome, SolveReport};
use crate::instance::Instance;
use crate::policy::GoalFields;

/// Agents per neighbourhood by default (MAPF-LNS's usual size).
pub const DEFAULT_NEIGHBOURHOOD: usize = 8;

/// Settings of [`solve`] and [`refine`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LnsConfig {
    /// Wall-clock budget of the whole solve, LaCAM's first solution included.
    pub time_limit: Duration,
    /// Seed of LaCAM and of every choice of the refinement: same seed, same search.
    pub seed: u64,
    /// Stop after this many destroy-and-repair iterations (`None`: refine until the time
    /// limit). Stopping by count makes the plan independent of the machine's speed.
    pub iterations: Option<u64>,
    /// Agents destroyed and replanned per iteration (at least 1; capped at the team size).
    pub neighbourhood: usize,
    /// LaCAM's successor generation for the first plan ([`DEFAULT_SWITCHES`] by default).
    pub switches: Switches,
    /// After a first plan without scattering, LaCAM once more with it, in the time left (the
    /// scattering takes at most half of it); the refinement starts from the cheaper of the two
    /// plans. The first plan comes as soon as plain LaCAM's, and where every shortest path runs
    /// through the same corridors (the MovingAI warehouse) the refinement starts from a plan
    /// 0.5 × the lower bound cheaper. On by default.
    pub scatter_second: bool,
    /// The single-agent search that replans each agent of a neighbourhood.
    pub replanner: Replanner,
    /// Threads of the refinement (at least 1; 1 by default): each round repairs one
    /// neighbourhood per thread (module documentation). A thread the system cannot start is left
    /// out.
    pub threads: usize,
}

/// The single-agent search of the repair step: both find a cheapest path against the other
/// paths, so they differ only in which of several equally cheap paths they return and in speed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Replanner {
    /// Space-time A\*: one state per cell and time step.
    #[default]
    SpaceTimeAstar,
    /// Safe-interval path planning ([`super::sipp`]): one state per cell and safe interval.
    Sipp,
}

impl Replanner {
    /// `astar` or `sipp`, the spelling of `--replanner`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Replanner::SpaceTimeAstar => "astar",
            Replanner::Sipp => "sipp",
        }
    }
}

impl std::str::FromStr for Replanner {
    type Err = String;

    /// `astar` or `sipp`.
    fn from_str(s: &str) -> Result<Replanner, String> {
        match s {
            "astar" => Ok(Replanner::SpaceTimeAstar),
            "sipp" => Ok(Replanner::Sipp),
            _ => Err(format!("'{s}' is not a replanner: use astar or sipp")),
        }
    }
}

/// [`LnsConfig::scatter_second`] by default: on (README, "Expert planners": on warehouse it
/// lowers the plan at 1 s from 1.04–1.16 to 1.02–1.04 × the lower bound, elsewhere it changes
/// little).
pub const DEFAULT_SCATTER_SECOND: bool = true;

/// [`LnsConfig::switches`] by default: both techniques off, measured best for the refined plan
/// on the trainer's room mix at 1 s (the refinement makes up for the first plan there, and the
/// scattering's time is the refinement's; README, "Expert planners").
pub const DEFAULT_SWITCHES: Switches = Switches::OFF;

impl LnsConfig {
    /// Refinement until `time_limit` with neighbourhoods of [`DEFAULT_NEIGHBOURHOOD`] agents.
    pub fn new(time_limit: Duration, seed: u64) -> Self {
        LnsConfig {
            time_limit,
            seed,
            iterations: None,
            neighbourhood: DEFAULT_NEIGHBOURHOOD,
            switches: DEFAULT_SWITCHES,
            scatter_second: DEFAULT_SCATTER_SECOND,
            replanner: Replanner::default(),
            threads: 1,
        }
    }
}

/// What [`refine`] returns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refined {
    /// The best plan: never of a higher sum of costs than the plan refined.
    pub plan: Plan,
    /// Destroy-and-repair iterations run.
    pub iterations: u64,
    /// Iterations whose result was kept (each lowered the sum of costs).
    pub accepted: u64,
    /// Nodes the replanner expanded (space-time states, or SIPP's interval states).
    pub expanded: u64,
}

/// Solves `instance` with LaCAM (first solution, [`lacam::solve`] with `config.seed` and
/// `config.switches`; then, with [`LnsConfig::scatter_second`], LaCAM with scattering) and
/// refines the cheaper plan with [`refine`] for the rest of `config.time_limit`. `observer` hears
/// the first solution and then every improvement. The outcome is LaCAM's when it finds no plan;
/// `expanded` adds LaCAM's low-level nodes and the refinement's A\* nodes.
pub fn solve(
    grid: &HostGrid,
    instance: &Instance,
    config: &LnsConfig,
    observer: &mut dyn FnMut(Improvement),
) -> SolveReport {
    let clock = Deadline::after(config.time_limit);
    let first = lacam::solve_observed(
        grid,
        instance,
        &LacamConfig {
            switches: config.switches,
            ..LacamConfig::new(config.time_limit, config.seed)
        },
        observer,
    );
    let mut expanded = first.expanded;
    let outcome = match first.outcome {
        SolveOutcome::Solved(mut plan) => {
            if config.scatter_second && !config.switches.scatter {
                plan = cheaper_scattered(grid, instance, plan, config, &clock, &mut expanded, observer);
            }
            // LaCAM's plans pass the validator, so `refine` accepts them; were one not to, it is
            // returned unrefined for the caller's validator to report.
            match refine(grid, instance, &plan, config, &clock, observer) {
                Ok(refined) => {
                    expanded += refined.expanded;
                    SolveOutcome::Solved(refined.plan)
                }
                Err(_) => SolveOutcome::Solved(plan),
            }
        }
        other => other,
    };
    SolveReport {
        outcome,
        elapsed: clock.elapsed(),
        expanded,
    }
}

/// `plan`, or LaCAM's plan with scattering (`config`'s seed and Monte-Carlo count, the time left
/// on `clock`) when that one costs less; `observer` hears it then. `expanded` adds its nodes.
fn cheaper_scattered(
    grid: &HostGrid,
    instance: &Instance,
    plan: Plan,
    config: &LnsConfig,
    clock: &Deadline,
    expanded: &mut u64,
    observer: &mut dyn FnMut(Improvement),
) -> Plan {
    let scattered = lacam::solve(
        grid,
        instance,
        &LacamConfig {
            switches: Switches {
                scatter: true,
                ..config.switches
            },
            ..LacamConfig::new(clock.remaining(), config.seed)
        },
    );
    *expanded += scattered.expanded;
    let SolveOutcome::Solved(scattered) = scattered.outcome else {
        return plan;
    };
    let cost = |plan: &Plan| metrics(grid, instance, plan).map_or(usize::MAX, |m| m.sum_of_costs);
    let sum_of_costs = cost(&scattered);
    if sum_of_costs >= cost(&plan) {
        return plan;
    }
    observer(Improvement {
        elapsed: clock.elapsed(),
        sum_of_costs,
    });
    scattered
}

/// Refines the valid plan `plan` of `instance` by LNS until `clock` expires, `config.iterations`
/// have run or the plan's sum of costs reaches its lower bound (`config.time_limit` is not read:
/// `clock` is the budget), on `config.threads` threads (module documentation). `observer` hears
/// every improvement. Errors when `plan` does not pass [`validate`].
pub fn refine(
    grid: &HostGrid,
    instance: &Instance,
    plan: &Plan,
    config: &LnsConfig,
    clock: &Deadline,
    observer: &mut dyn FnMut(Improvement),
) -> Result<Refined, PlanError> {
    validate(grid, instance, plan)?;
    let fields = GoalFields::new(grid, instance.goals()).map_err(|source| PlanError::Distance { agent: 0, source })?;
    let mut lns = Lns::new(
        grid,
        instance,
        plan,
        fields.into_fields(),
        config.seed,
        config.replanner,
    );
    let size = config.neighbourhood.clamp(1, instance.agents().max(1));
    let mut copies: Vec<Lns> = (1..config.threads.max(1)).map(|_| lns.clone()).collect();
    let (iterations, accepted) = std::thread::scope(|scope| {
        let workers = copies
            .iter_mut()
            .filter_map(|copy| {
                let (tasks, received) = mpsc::channel::<Task>();
                let (results, finished) = mpsc::channel();
                let work = move || {
                    for task in received {
                        for repair in task.applied.iter() {
                            copy.apply(repair);
                        }
                        if results.send(copy.replan(&task.agents, clock)).is_err() {
                            break;
                        }
                    }
                };
                // A thread the system cannot start is left out: the refinement runs on fewer.
                let started = std::thread::Builder::new().spawn_scoped(scope, work).is_ok();
                started.then_some(Worker { tasks, finished })
            })
            .collect();
        rounds(&mut lns, workers, size, config.iterations, clock, observer)
    });
    Ok(Refined {
        plan: lns.plan(grid),
        iterations,
        accepted,
        expanded: std::iter::once(&lns)
            .chain(&copies)
            .map(|copy| copy.astar.expanded + copy.sipp.expanded)
            .sum(),
    })
}

/// New paths for a neighbourhood: `paths[k]` is `agents[k]`'s.
#[derive(Debug, Clone)]
struct Repair {
    agents: Vec<u32>,
    paths: Vec<Vec<u32>>,
}

/// What a worker thread gets each round: the repairs applied since its last task, in order, and
/// the neighbourhood it is to repair.
struct Task {
    applied: Arc<Vec<Repair>>,
    agents: Vec<u32>,
}

/// The caller's ends of a worker thread's channels.
struct Worker {
    tasks: mpsc::Sender<Task>,
    /// The new paths of each task's neighbourhood (`None`: no cheaper ones found).
    finished: mpsc::Receiver<Option<Vec<Vec<u32>>>>,
}

/// The refinement's loop: rounds of one neighbourhood for the calling thread and one for each
/// worker, all chosen here (destroy heuristics, their weights and the generator live in `lns`
/// alone), repaired side by side, and applied here in that order; each worker is sent the
/// repairs applied with its next task, so its copy stays `lns`'s. Returns the iterations run and
/// the kept ones.
fn rounds(
    lns: &mut Lns,
    workers: Vec<Worker>,
    size: usize,
    limit: Option<u64>,
    clock: &Deadline,
    observer: &mut dyn FnMut(Improvement),
) -> (u64, u64) {
    let (mut iterations, mut accepted) = (0, 0);
    let mut applied = Arc::new(Vec::new());
    while limit.is_none_or(|limit| iterations < limit) && lns.soc > lns.lower_bound && !clock.expired() {
        let wanted = limit.map_or(workers.len() + 1, |limit| {
            (limit - iterations).min(workers.len() as u64 + 1) as usize
        });
        let mut hoods = Vec::with_capacity(wanted);
        while hoods.len() < wanted
            && let Some(hood) = lns.choose(size)
        {
            hoods.push(hood);
        }
        let Some(((_, first), others)) = hoods.split_first() else {
            break; // no agent is delayed: the plan is optimal
        };
        for (worker, (_, agents)) in workers.iter().zip(others) {
            let task = Task {
                applied: Arc::clone(&applied),
                agents: agents.clone(),
            };
            if worker.tasks.send(task).is_err() {
                return (iterations, accepted); // the worker panicked: the scope raises it
            }
        }
        let mut repaired = vec![lns.replan(first, clock)];
        for worker in &workers[..others.len()] {
            let Ok(paths) = worker.finished.recv() else {
                return (iterations, accepted);
            };
            repaired.push(paths);
        }
        let mut kept = Vec::new();
        for ((which, agents), paths) in hoods.into_iter().zip(repaired) {
            let repair = paths.map(|paths| Repair { agents, paths });
            let gain = repair.as_ref().map_or(0, |repair| lns.apply(repair));
            lns.reward(which, gain);
            iterations += 1;
            if let Some(repair) = repair.filter(|_| gain > 0) {
                accepted += 1;
                observer(Improvement {
                    elapsed: clock.elapsed(),
                    sum_of_costs: lns.soc,
                });
                kept.push(repair);
            }
        }
        applied = Arc::new(kept);
    }
    (iterations, accepted)
}

/// No agent.
pub(super) const NONE: u32 = u32::MAX;

/// How much of an improvement a destroy heuristic's weight takes in (the rest is its old weight).
const REACTION: f64 = 0.1;

/// The smallest weight of a destroy heuristic, so that every heuristic keeps being tried.
const MIN_WEIGHT: f64 = 0.01;

/// Random walks the agent-based heuristic tries per agent wanted.
const WALKS_PER_AGENT: usize = 4;

/// Cells the map-based heuristic looks at, at most, around its intersection.
const MAP_CELLS: usize = 256;

/// The destroy heuristics, in the order of their weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Destroy {
    Random,
    Agent,
    Map,
}

const DESTROYS: [Destroy; 3] = [Destroy::Random, Destroy::Agent, Destroy::Map];

/// The space-time occupancy of every planned path.
#[derive(Clone)]
pub(super) struct Table {
    cells: usize,
    /// `occupant[t * cells + v]`: the agent on cell `v` at time `t`, up to its arrival.
    occupant: Vec<u32>,
    /// Per cell: the times at which a path stands on it up to its arrival, in order.
    visits: Vec<Vec<u32>>,
    /// Per cell: the time from which an arrived agent rests there, and that agent.
    resting: Vec<(u32, u32)>,
}

impl Table {
    fn new(cells: usize) -> Self {
        Table {
            cells,
            occupant: Vec::new(),
            visits: vec![Vec::new(); cells],
            resting: vec![(u32::MAX, NONE); cells],
        }
    }

    fn horizon(&self) -> u32 {
        (self.occupant.len() / self.cells.max(1)) as u32
    }

    /// The agent whose path is on `v` at `t` before or at its arrival.
    pub(super) fn moving(&self, v: u32, t: u32) -> u32 {
        self.occupant
            .get(t as usize * self.cells + v as usize)
            .copied()
            .unwrap_or(NONE)
    }

    /// The agent on `v` at `t`, moving or resting.
    fn at(&self, v: u32, t: u32) -> u32 {
        match self.moving(v, t) {
            NONE => {
                let (from, agent) = self.resting[v as usize];
                if from <= t { agent } else { NONE }
            }
            agent => agent,
        }
    }

    fn insert(&mut self, agent: u32, path: &[u32]) {
        let needed = path.len() * self.cells;
        if self.occupant.len() < needed {
            self.occupant.resize(needed, NONE);
        }
        for (t, &v) in path.iter().enumerate() {
            self.occupant[t * self.cells + v as usize] = agent;
            let visits = &mut self.visits[v as usize];
            let at = visits.partition_point(|&s| s < t as u32);
            visits.insert(at, t as u32);
        }
        if let Some(&goal) = path.last() {
            self.resting[goal as usize] = ((path.len() - 1) as u32, agent);
        }
    }

    fn remove(&mut self, path: &[u32]) {
        for (t, &v) in path.iter().enumerate() {
            self.occupant[t * self.cells + v as usize] = NONE;
            let visits = &mut self.visits[v as usize];
            if let Ok(at) = visits.binary_search(&(t as u32)) {
                visits.remove(at);
            }
        }
        if let Some(&goal) = path.last() {
            self.resting[goal as usize] = (u32::MAX, NONE);
        }
    }

    /// Whether a move from `v` at `t` to `u` at `t + 1` swaps with a path going from `u` to `v`.
    pub(super) fn swaps(&self, v: u32, u: u32, t: u32) -> bool {
        let other = self.moving(u, t);
        other != NONE && self.moving(v, t + 1) == other
    }

    /// The times at which a path stands on `v` up to its arrival, in order.
    pub(super) fn visits(&self, v: u32) -> &[u32] {
        &self.visits[v as usize]
    }

    /// The time from which an arrived agent rests on `v` (`u32::MAX`: none), and that agent.
    pub(super) fn resting(&self, v: u32) -> (u32, u32) {
        self.resting[v as usize]
    }

    /// The first time at which an agent may arrive at `goal` and rest there: after the last
    /// visit of any path in the table.
    pub(super) fn earliest_rest(&self, goal: u32) -> u32 {
        self.visits[goal as usize].last().map_or(0, |&t| t + 1)
    }

    /// Whether `path` (ending at its arrival) conflicts with no path of the table: no cell held
    /// by another at the same time (resting agents included), no swap, and no visit of its goal
    /// after its arrival. What the searches guarantee for the paths they return.
    fn admits(&self, path: &[u32]) -> bool {
        let free = path.iter().zip(0..).all(|(&v, t)| self.at(v, t) == NONE);
        let no_swap = path
            .windows(2)
            .zip(0..)
            .all(|(pair, t)| pair[0] == pair[1] || !self.swaps(pair[0], pair[1], t));
        let rests = path
            .last()
            .is_some_and(|&goal| (self.earliest_rest(goal) as usize) < path.len());
        free && no_swap && rests
    }
}

/// Space-time A\* for one agent against a [`Table`], with its scratch space kept between searches.
#[derive(Clone, Default)]
struct Astar {
    /// `seen[t * cells + v] == stamp`: the state was generated in this search.
    seen: Vec<u32>,
    stamp: u32,
    /// Generated states: cell, time, parent (index into `nodes`).
    nodes: Vec<(u32, u32, u32)>,
    /// [`open_key`]s, smallest first.
    open: BinaryHeap<Reverse<u64>>,
    expanded: u64,
}

/// The latest arrival a search considers (times and f-values fit 16 bits of an [`open_key`]).
pub(super) const MAX_TIME: u32 = 0xFFFF;

/// The open list's order of a state: lowest `f` first, then the latest time (the deepest state,
/// nearest its goal), then the first generated. `f` and `time` are at most [`MAX_TIME`].
fn open_key(f: u32, time: u32, node: u32) -> u64 {
    (u64::from(f) << 48) | (u64::from(MAX_TIME - time) << 32) | u64::from(node)
}

/// Why a search found no path.
pub(super) enum NoPath {
    /// No path within the bound.
    Bound,
    /// The clock ran out.
    Timeout,
}

/// One single-agent search: the map, the agent's distances, its endpoints and its cost bound.
pub(super) struct Query<'a> {
    pub(super) adj: &'a [Vec<u32>],
    pub(super) dist: &'a [u16],
    pub(super) start: u32,
    pub(super) goal: u32,
    /// The largest arrival time accepted.
    pub(super) bound: u32,
}

/// What bounds one search of a [`Query`].
pub(super) struct Limits {
    /// The earliest arrival at the goal from which the agent can rest there.
    pub(super) earliest: u32,
    /// The largest arrival accepted, at most [`MAX_TIME`].
    pub(super) bound: u32,
    /// The start's f-value: its distance, or the earliest arrival if later.
    pub(super) start_f: u32,
}

impl Query<'_> {
    /// The heuristic of cell `v`: its distance to the goal.
    pub(super) fn h(&self, v: u32) -> u32 {
        u32::from(self.dist[v as usize])
    }

    /// The search's limits against `table`; `None` when no path can arrive within the bound.
    pub(super) fn limits(&self, table: &Table) -> Option<Limits> {
        let earliest = table.earliest_rest(self.goal);
        let bound = self.bound.min(MAX_TIME);
        let start_f = self.h(self.start).max(earliest);
        (start_f <= bound && self.dist[self.start as usize] != UNREACHABLE).then_some(Limits {
            earliest,
            bound,
            start_f,
        })
    }
}

impl Astar {
    /// The cheapest path of `query`'s agent that avoids every path of `table` (vertex and swap
    /// conflicts, resting agents included) and arrives within the bound, ending on its goal at its
    /// arrival.
    fn search(&mut self, query: &Query, table: &Table, clock: &Deadline) -> Result<Vec<u32>, NoPath> {
        let cells = table.cells;
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.seen.fill(0);
            self.stamp = 1;
        }
        self.nodes.clear();
        self.open.clear();
        let Limits {
            earliest,
            bound,
            start_f,
        } = query.limits(table).ok_or(NoPath::Bound)?;
        self.mark(query.start as usize);
        self.nodes.push((query.start, 0, NONE));
        self.open.push(Reverse(open_key(start_f, 0, 0)));
        while let Some(Reverse(entry)) = self.open.pop() {
            let id = entry as u32; // the low 32 bits: the node
            self.expanded += 1;
            if self.expanded % 256 == 0 && clock.expired() {
                return Err(NoPath::Timeout);
            }
            let (v, t, _) = self.nodes[id as usize];
            if v == query.goal && t >= earliest {
                return Ok(self.path(id));
            }
            let t1 = t + 1;
            let wait = std::iter::once(v);
            for u in query.adj[v as usize].iter().copied().chain(wait) {
                if query.dist[u as usize] == UNREACHABLE {
                    continue;
                }
                let f = (t1 + query.h(u)).max(earliest);
                let key = t1 as usize * cells + u as usize;
                if f > bound || self.seen.get(key) == Some(&self.stamp) || table.at(u, t1) != NONE {
                    continue;
                }
                if u != v && table.swaps(v, u, t) {
                    continue;
                }
                self.mark(key);
                let node = self.nodes.len() as u32;
                self.nodes.push((u, t1, id));
                self.open.push(Reverse(open_key(f, t1, node)));
            }
        }
        Err(NoPath::Bound)
    }

    fn mark(&mut self, key: usize) {
        if self.seen.len() <= key {
            self.seen.resize(key + 1, 0);
        }
        self.seen[key] = self.stamp;
    }

    /// The cells from the start to node `id`.
    fn path(&self, mut id: u32) -> Vec<u32> {
        let mut path = Vec::with_capacity(self.nodes[id as usize].1 as usize + 1);
        while id != NONE {
            let (v, _, parent) = self.nodes[id as usize];
            path.push(v);
            id = parent;
        }
        path.reverse();
        path
    }
}

/// The refinement's state: the paths, their table, and the destroy heuristics' state. A worker
/// thread repairs on a clone of it (whose destroy state goes unused).
#[derive(Clone)]
struct Lns {
    adj: Vec<Vec<u32>>,
    /// `dist[i][v]`: distance from cell `v` to agent i's goal.
    dist: Vec<Vec<u16>>,
    starts: Vec<u32>,
    goals: Vec<u32>,
    /// Per agent: its path up to its arrival.
    paths: Vec<Vec<u32>>,
    table: Table,
    replanner: Replanner,
    astar: Astar,
    sipp: Sipp,
    soc: usize,
    lower_bound: usize,
    /// Cells of three or more free neighbours (every free cell on a map without any).
    intersections: Vec<u32>,
    weights: [f64; 3],
    /// Agents the agent-based heuristic picked since its last reset.
    tabu: Vec<bool>,
    /// Scratch: agents in the neighbourhood being built.
    chosen: Vec<bool>,
    rng: ChaCha8Rng,
}

impl Lns {
    fn new(
        grid: &HostGrid,
        instance: &Instance,
        plan: &Plan,
        dist: Vec<Vec<u16>>,
        seed: u64,
        replanner: Replanner,
    ) -> Self {
        let adj = adjacency(grid);
        let goals = indices(grid, instance.goals());
        let starts = indices(grid, instance.starts());
        let n = goals.len();
        let mut table = Table::new(grid.cell_count());
        let paths: Vec<Vec<u32>> = plan
            .paths
            .iter()
            .zip(&goals)
            .map(|(path, &goal)| {
                let mut path = indices(grid, path);
                let arrival = path.iter().rposition(|&v| v != goal).map_or(0, |t| t + 1);
                path.truncate(arrival + 1);
                path
            })
            .collect();
        for (i, path) in paths.iter().enumerate() {
            table.insert(i as u32, path);
        }
        let soc = paths.iter().map(|p| p.len() - 1).sum();
        let lower_bound = (0..n).map(|i| usize::from(dist[i][starts[i] as usize])).sum();
        let mut intersections: Vec<u32> = (0..adj.len() as u32).filter(|&v| adj[v as usize].len() >= 3).collect();
        if intersections.is_empty() {
            intersections = (0..adj.len() as u32).filter(|&v| !adj[v as usize].is_empty()).collect();
        }
        Lns {
            adj,
            dist,
            starts,
            goals,
            paths,
            table,
            replanner,
            astar: Astar::default(),
            sipp: Sipp::default(),
            soc,
            lower_bound,
            intersections,
            weights: [1.0; 3],
            tabu: vec![false; n],
            chosen: vec![false; n],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn cost(&self, agent: usize) -> u32 {
        (self.paths[agent].len() - 1) as u32
    }

    fn lower(&self, agent: usize) -> u32 {
        u32::from(self.dist[agent][self.starts[agent] as usize])
    }

    /// A neighbourhood of about `size` agents, in the order to replan them, and the destroy
    /// heuristic that chose it (an index into [`DESTROYS`]); `None` when no agent is delayed.
    fn choose(&mut self, size: usize) -> Option<(usize, Vec<u32>)> {
        let total: f64 = self.weights.iter().sum();
        let mut pick = self.rng.random::<f64>() * total;
        let mut which = DESTROYS.len() - 1;
        for (k, &w) in self.weights.iter().enumerate() {
            if pick < w {
                which = k;
                break;
            }
            pick -= w;
        }
        let mut agents = match DESTROYS[which] {
            Destroy::Random => rand::seq::index::sample(&mut self.rng, self.paths.len(), size)
                .into_iter()
                .map(|i| i as u32)
                .collect(),
            Destroy::Agent => self.agent_based(size)?,
            Destroy::Map => self.map_based(size),
        };
        agents.shuffle(&mut self.rng);
        Some((which, agents))
    }

    /// Moves destroy heuristic `which`'s weight towards the drop `gain` its neighbourhood brought.
    fn reward(&mut self, which: usize, gain: usize) {
        let w = &mut self.weights[which];
        *w = ((1.0 - REACTION) * *w + REACTION * gain as f64).max(MIN_WEIGHT);
    }

    /// Replans `agents` in order against the others; returns their new paths if these cost less
    /// than the old ones (`None` otherwise, or when the clock runs out). The plan is left as it
    /// was: [`Lns::apply`] takes the new paths in.
    fn replan(&mut self, agents: &[u32], clock: &Deadline) -> Option<Vec<Vec<u32>>> {
        let old: Vec<Vec<u32>> = agents
            .iter()
            .map(|&i| std::mem::take(&mut self.paths[i as usize]))
            .collect();
        for path in &old {
            self.table.remove(path);
        }
        let old_cost: u32 = old.iter().map(|p| (p.len() - 1) as u32).sum();
        let mut later: u32 = agents.iter().map(|&i| self.lower(i as usize)).sum();
        let mut new_cost = 0;
        let mut planned = 0;
        for &i in agents {
            let i = i as usize;
            later -= self.lower(i);
            // The neighbourhood must end at least one below its old cost.
            let Some(bound) = old_cost.checked_sub(1 + new_cost + later) else {
                break;
            };
            let query = Query {
                adj: &self.adj,
                dist: &self.dist[i],
                start: self.starts[i],
                goal: self.goals[i],
                bound,
            };
            let found = match self.replanner {
                Replanner::SpaceTimeAstar => self.astar.search(&query, &self.table, clock),
                Replanner::Sipp => self.sipp.search(&query, &self.table, clock),
            };
            let Ok(path) = found else {
                break;
            };
            new_cost += (path.len() - 1) as u32;
            self.table.insert(i as u32, &path);
            self.paths[i] = path;
            planned += 1;
        }
        // Every new path leaves the table before the first old one comes back (an old path may
        // hold what a new one of another agent held).
        let mut new = Vec::with_capacity(planned);
        for (k, (&i, path)) in agents.iter().zip(old).enumerate() {
            let replanned = std::mem::replace(&mut self.paths[i as usize], path);
            if k < planned {
                self.table.remove(&replanned);
                new.push(replanned);
            }
        }
        for &i in agents {
            self.table.insert(i, &self.paths[i as usize]);
        }
        (planned == agents.len()).then_some(new)
    }

    /// Gives the repair's agents its paths when these fit the plan as it stands (checked against
    /// every other path) and cost less than the agents' current paths; returns the drop of the
    /// sum of costs (0: the plan is left as it was).
    fn apply(&mut self, repair: &Repair) -> usize {
        let current: usize = repair.agents.iter().map(|&i| self.paths[i as usize].len() - 1).sum();
        let new: usize = repair.paths.iter().map(|p| p.len() - 1).sum();
        if new >= current {
            return 0;
        }
        for &i in &repair.agents {
            self.table.remove(&self.paths[i as usize]);
        }
        let mut fitted = 0;
        for (&i, path) in repair.agents.iter().zip(&repair.paths) {
            if !self.table.admits(path) {
                break;
            }
            self.table.insert(i, path);
            fitted += 1;
        }
        if fitted < repair.agents.len() {
            for path in &repair.paths[..fitted] {
                self.table.remove(path);
            }
            for &i in &repair.agents {
                self.table.insert(i, &self.paths[i as usize]);
            }
            return 0;
        }
        for (&i, path) in repair.agents.iter().zip(&repair.paths) {
            self.paths[i as usize].clone_from(path);
        }
        self.soc -= current - new;
        current - new
    }

    /// The most delayed agent not picked since the last reset (the tabu list resets when every
    /// delayed agent has been picked), and the agents in its way; `None` when none is delayed.
    fn agent_based(&mut self, size: usize) -> Option<Vec<u32>> {
        let delayed = |lns: &Lns, i: usize| lns.cost(i) > lns.lower(i);
        let most_delayed = |lns: &Lns| {
            (0..lns.paths.len())
                .filter(|&i| !lns.tabu[i] && delayed(lns, i))
                .max_by_key(|&i| (lns.cost(i) - lns.lower(i), Reverse(i)))
        };
        let agent = match most_delayed(self) {
            Some(agent) => agent,
            None => {
                self.tabu.fill(false);
                most_delayed(self)?
            }
        };
        self.tabu[agent] = true;
        let cost = self.cost(agent);
        let mut agents = vec![agent as u32];
        self.chosen[agent] = true;
        let mut options = Vec::with_capacity(5);
        for _ in 0..size * WALKS_PER_AGENT {
            if agents.len() >= size {
                break;
            }
            // A walk through points from which the agent could still arrive before `cost`.
            let mut t = self.rng.random_range(0..cost);
            let mut v = self.paths[agent][t as usize];
            while t < cost && agents.len() < size {
                options.clear();
                let wait = std::iter::once(v);
                options.extend(
                    self.adj[v as usize]
                        .iter()
                        .copied()
                        .chain(wait)
                        .filter(|&u| t + 1 + u32::from(self.dist[agent][u as usize]) < cost),
                );
                let Some(&u) = options.choose(&mut self.rng) else {
                    break;
                };
                (v, t) = (u, t + 1);
                let other = self.table.at(v, t);
                if other != NONE && !self.chosen[other as usize] {
                    self.chosen[other as usize] = true;
                    agents.push(other);
                }
            }
        }
        for &i in &agents {
            self.chosen[i as usize] = false;
        }
        Some(agents)
    }

    /// The agents visiting the cells nearest a random intersection, nearest cells first (in time
    /// order on each cell), up to `size`.
    fn map_based(&mut self, size: usize) -> Vec<u32> {
        let mut agents = Vec::with_capacity(size);
        let Some(&centre) = self.intersections.choose(&mut self.rng) else {
            return agents;
        };
        let mut queue = VecDeque::from([centre]);
        let mut visited = vec![centre];
        while let Some(v) = queue.pop_front() {
            let resting = self.table.resting[v as usize].1;
            let visitors = (0..self.table.horizon())
                .map(|t| self.table.moving(v, t))
                .chain(std::iter::once(resting));
            for other in visitors {
                if other != NONE && !self.chosen[other as usize] && agents.len() < size {
                    self.chosen[other as usize] = true;
                    agents.push(other);
                }
            }
            if agents.len() >= size {
                break;
            }
            for &u in &self.adj[v as usize] {
                if visited.len() < MAP_CELLS && !visited.contains(&u) {
                    visited.push(u);
                    queue.push_back(u);
                }
            }
        }
        for &i in &agents {
            self.chosen[i as usize] = false;
        }
        agents
    }

    /// The paths as a plan, each padded with its goal to the longest one's length.
    fn plan(&self, grid: &HostGrid) -> Plan {
        let len = self.paths.iter().map(Vec::len).max().unwrap_or(1);
        let paths = self
            .paths
            .iter()
            .zip(&self.goals)
            .map(|(path, &goal)| {
                path.iter()
                    .copied()
                    .chain(std::iter::repeat(goal))
                    .take(len)
                    .map(|v| cell_of(grid, v))
                    .collect()
            })
            .collect();
        Plan { paths }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{MapKind, generate};
    use crate::instance::sample_instance;

    /// Every agent of LaCAM plans on dense room maps, replanned against the others' paths by
    /// both searches: SIPP's path is as cheap as space-time A\*'s, and it is free (one cell or
    /// a wait per step, no other path on its cells, no swap, resting on the goal after every
    /// other visit).
    #[test]
    fn sipp_paths_are_as_cheap_as_space_time_astar_and_free() {
        let clock = Deadline::after(Duration::from_secs(600));
        let mut compared = 0;
        for seed in 0..8 {
            let grid = generate(MapKind::Room, 20, seed).unwrap();
            let instance = sample_instance(&grid, 32, seed).unwrap();
            let SolveOutcome::Solved(plan) =
                lacam::solve(&grid, &instance, &LacamConfig::new(Duration::from_secs(5), seed)).outcome
            else {
                continue;
            };
            let fields = GoalFields::new(&grid, instance.goals()).unwrap();
            let mut lns = Lns::new(&grid, &instance, &plan, fields.into_fields(), seed, Replanner::Sipp);
            for i in 0..instance.agents() {
                let old = std::mem::take(&mut lns.paths[i]);
                lns.table.remove(&old);
                let query = Query {
                    adj: &lns.adj,
                    dist: &lns.dist[i],
                    start: lns.starts[i],
                    goal: lns.goals[i],
                    bound: MAX_TIME,
                };
                let astar = lns.astar.search(&query, &lns.table, &clock).ok().unwrap();
                let sipp = lns.sipp.search(&query, &lns.table, &clock).ok().unwrap();
                assert_eq!(sipp.len(), astar.len(), "seed {seed}, agent {i}");
                assert_eq!((sipp[0], *sipp.last().unwrap()), (lns.starts[i], lns.goals[i]));
                for (t, pair) in sipp.windows(2).enumerate() {
                    let (v, u, t) = (pair[0], pair[1], t as u32);
                    assert!(
                        u == v || lns.adj[v as usize].contains(&u),
                        "seed {seed}, agent {i}, t {t}"
                    );
                    assert_eq!(lns.table.at(u, t + 1), NONE, "seed {seed}, agent {i}, t {}", t + 1);
                    assert!(u == v || !lns.table.swaps(v, u, t), "swap at {t}");
                }
                assert!(sipp.len() as u32 > lns.table.earliest_rest(lns.goals[i]));
                lns.table.insert(i as u32, &old);
                lns.paths[i] = old;
                compared += 1;
            }
        }
        assert!(compared >= 100, "{compared} searches compared");
    }
}
