//! The multi-agent simulator: the paper's environment (section III.B and appendix A).
//!
//! N agents on a 4-connected grid take synchronous joint steps; every joint step goes through
//! `alpha_core::resolve_joint_move`, the same collision checker the robot runs. An episode ends in
//! success when all agents stand on their goals at the end of a step, or in failure at the step
//! limit ([`TRAINING_STEP_LIMIT`], [`EVALUATION_STEP_LIMIT`]).

use std::time::{Duration, Instant};

use alpha_core::{Action, Blocked, Cell, CellSlot, HostGrid, Outcome, resolve_joint_move};
use serde::{Deserialize, Serialize};

use crate::blocking::BlockingDetector;
use crate::instance::{Instance, InstanceError};

/// Step limit of a training episode (paper, appendix "Details & Settings").
pub const TRAINING_STEP_LIMIT: usize = 256;
/// Step limit of an evaluation episode (DESIGN.md, evaluation protocol).
pub const EVALUATION_STEP_LIMIT: usize = 512;

/// Per-agent, per-step rewards of the paper's Table I, with its blocking term: an agent that
/// chose to wait ([`Outcome::Waited`], the appendix's "agents that choose to stay idle"; not an
/// agent whose move failed) gets `blocking × η` on top, where `η` is the number of agents it
/// blocks in the state after the step (see [`crate::blocking`]).
///
/// The blocking detector costs a component labelling of the map plus a few A* searches per step
/// (≈ 0.1 ms for 128 agents on a 64 × 64 room map), so it runs only when
/// [`Rewards::detect_blocking`] is on: off in [`Rewards::default`] (evaluation needs no
/// rewards, and episodes of a thousand agents would pay for it), on in [`Rewards::training`].
/// Fields missing from a serialized value take their default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Rewards {
    /// Reward of a successful move.
    pub moved: f32,
    /// Reward of waiting off the goal.
    pub idle_off_goal: f32,
    /// Reward of waiting on the goal.
    pub idle_on_goal: f32,
    /// Reward of a move that failed: into an obstacle, off the map, or into a conflict.
    pub collision: f32,
    /// Reward per agent blocked, added when the agent waited (Table I: −1 × η).
    pub blocking: f32,
    /// Tolerance τ of the blocking rule, in steps ([`crate::blocking::DEFAULT_TAU`]).
    pub blocking_tau: usize,
    /// Whether the simulator runs the blocking detector each step: the blocking term and
    /// [`Simulator::blocking`] (the label of the network's blocking head) need it. Off by default.
    pub detect_blocking: bool,
}

impl Default for Rewards {
    fn default() -> Self {
        Rewards {
            moved: -0.3,
            idle_off_goal: -0.3,
            idle_on_goal: 0.0,
            collision: -2.0,
            blocking: -1.0,
            blocking_tau: crate::blocking::DEFAULT_TAU,
            detect_blocking: false,
        }
    }
}

impl Rewards {
    /// Table I with the blocking detector on: the rewards of training.
    pub fn training() -> Self {
        Rewards {
            detect_blocking: true,
            ..Rewards::default()
        }
    }

    /// The blocking term of an agent whose step ended with `outcome` and that blocks `blocked`
    /// agents: `blocking × blocked` after a wait, else 0.
    pub fn blocking_term(&self, outcome: Outcome, blocked: usize) -> f32 {
        if outcome == Outcome::Waited && blocked > 0 {
            self.blocking * blocked as f32
        } else {
            0.0
        }
    }

    /// The reward of one agent whose step ended with `outcome`, standing on `cell` with goal `goal`.
    pub fn of(&self, outcome: Outcome, cell: Cell, goal: Cell) -> f32 {
        match outcome {
            Outcome::Blocked(_) => self.collision,
            Outcome::Waited if cell == goal => self.idle_on_goal,
            Outcome::Waited => self.idle_off_goal,
            Outcome::Moved | Outcome::ReachedGoal | Outcome::LeftGoal => self.moved,
        }
    }
}

/// What one joint step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport<'a> {
    /// Outcome of each agent.
    pub outcomes: &'a [Outcome],
    /// Reward of each agent.
    pub rewards: &'a [f32],
}

/// The simulator's state: the map, the team and the clock.
#[derive(Debug, Clone)]
pub struct Simulator {
    grid: Box<HostGrid>,
    goals: Vec<Cell>,
    positions: Vec<Cell>,
    previous_actions: Vec<Action>,
    previous_cells: Vec<Option<Cell>>,
    rewards: Rewards,
    scratch: Vec<CellSlot>,
    next: Vec<Cell>,
    outcomes: Vec<Outcome>,
    step_rewards: Vec<f32>,
    blocking: Vec<usize>,
    detector: BlockingDetector,
    steps: usize,
    executed_collisions: usize,
    attempted_collisions: usize,
    agent_stops: usize,
    costs: Vec<usize>,
    elapsed: Duration,
}

impl Simulator {
    /// A simulator with every agent on its start. Fails if `instance` does not fit `grid`
    /// ([`Instance::check`]: it was made for another map).
    pub fn new(grid: HostGrid, instance: &Instance, rewards: Rewards) -> Result<Self, InstanceError> {
        instance.check(&grid)?;
        let n = instance.agents();
        let cells = grid.cell_count();
        Ok(Simulator {
            grid: Box::new(grid),
            goals: instance.goals().to_vec(),
            positions: instance.starts().to_vec(),
            previous_actions: vec![Action::Wait; n],
            previous_cells: vec![None; n],
            rewards,
            scratch: vec![CellSlot::EMPTY; cells],
            next: vec![Cell::new(0, 0); n],
            outcomes: vec![Outcome::Waited; n],
            step_rewards: vec![0.0; n],
            blocking: vec![0; n],
            detector: BlockingDetector::new(rewards.blocking_tau),
            steps: 0,
            executed_collisions: 0,
            attempted_collisions: 0,
            agent_stops: 0,
            costs: vec![0; n],
            elapsed: Duration::ZERO,
        })
    }

    /// The map.
    pub fn grid(&self) -> &HostGrid {
        &self.grid
    }

    /// Current cell of each agent.
    pub fn positions(&self) -> &[Cell] {
        &self.positions
    }

    /// Goal of each agent.
    pub fn goals(&self) -> &[Cell] {
        &self.goals
    }

    /// Action each agent chose in the previous step (wait before the first).
    pub fn previous_actions(&self) -> &[Action] {
        &self.previous_actions
    }

    /// The cell each agent left in the previous step; `None` at the start and for an agent that
    /// did not move (the back-step rule of the valid actions).
    pub fn previous_cells(&self) -> &[Option<Cell>] {
        &self.previous_cells
    }

    /// For each agent, the number of agents it blocked after the last step, whatever its
    /// action (all 0 before the first step and when [`Rewards::detect_blocking`] is off). The
    /// training label of the network's blocking head is `blocking()[i] > 0`; a trainer that wants
    /// it only where the penalty applies masks it with the outcomes ([`Outcome::Waited`]).
    pub fn blocking(&self) -> &[usize] {
        &self.blocking
    }

    /// Joint steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Number of agents standing on their goal.
    pub fn arrived(&self) -> usize {
        self.positions.iter().zip(&self.goals).filter(|(p, g)| p == g).count()
    }

    /// Whether every agent stands on its goal.
    pub fn solved(&self) -> bool {
        self.arrived() == self.positions.len()
    }

    /// Applies one joint action (one per agent) through the collision checker.
    pub fn step(&mut self, actions: &[Action]) -> Result<StepReport<'_>, alpha_core::Error> {
        let start = Instant::now();
        resolve_joint_move(
            &self.grid,
            &self.positions,
            &self.goals,
            actions,
            &mut self.scratch,
            &mut self.next,
            &mut self.outcomes,
        )?;
        self.executed_collisions += count_executed_collisions(&self.positions, &self.next);
        for i in 0..self.positions.len() {
            self.step_rewards[i] = self.rewards.of(self.outcomes[i], self.next[i], self.goals[i]);
        }
        if self.rewards.detect_blocking {
            // Who blocks whom in the state after the step, where a waiting agent still stands.
            self.detector
                .count_all(&self.grid, &self.next, &self.goals, &mut self.blocking)?;
            for i in 0..self.positions.len() {
                self.step_rewards[i] += self.rewards.blocking_term(self.outcomes[i], self.blocking[i]);
            }
        }
        self.attempted_collisions += self.outcomes.iter().filter(|o| o.collided()).count();
        self.agent_stops += self
            .outcomes
            .iter()
            .filter(|o| **o == Outcome::Blocked(Blocked::Agent))
            .count();
        // An agent's cost is the last step it was off its goal, before or after the step.
        let step = self.steps + 1;
        for (((cost, before), after), goal) in self
            .costs
            .iter_mut()
            .zip(&self.positions)
            .zip(&self.next)
            .zip(&self.goals)
        {
            if before != goal || after != goal {
                *cost = step;
            }
        }
        for ((previous, before), after) in self.previous_cells.iter_mut().zip(&self.positions).zip(&self.next) {
            *previous = (before != after).then_some(*before);
        }
        std::mem::swap(&mut self.positions, &mut self.next);
        self.previous_actions.copy_from_slice(actions);
        self.steps += 1;
        self.elapsed += start.elapsed();
        Ok(StepReport {
            outcomes: &self.outcomes,
            rewards: &self.step_rewards,
        })
    }

    /// The metrics of the episode so far, with `limit` the episode's step limit.
    pub fn metrics(&self, limit: usize) -> EpisodeMetrics {
        let n = self.positions.len().max(1);
        let success = self.solved();
        EpisodeMetrics {
            agents: self.positions.len(),
            makespan: if success { self.steps } else { limit },
            steps: self.steps,
            success,
            arrival_rate: self.arrived() as f64 / n as f64,
            attempted_collisions: self.attempted_collisions,
            agent_stops: self.agent_stops,
            executed_collisions: self.executed_collisions,
            sum_of_costs: self.costs.iter().sum(),
            sim_time_us: if self.steps == 0 {
                0.0
            } else {
                self.elapsed.as_secs_f64() * 1e6 / self.steps as f64
            },
        }
    }
}

/// Pairs of agents that share a cell or swap cells between `before` and `after`. The resolver
/// guarantees none; the simulator counts them independently as a check.
pub fn count_executed_collisions(before: &[Cell], after: &[Cell]) -> usize {
    let mut cells: Vec<(Cell, usize)> = after.iter().copied().zip(0..).collect();
    cells.sort_unstable();
    let vertex = cells.windows(2).filter(|w| w[0].0 == w[1].0).count();
    let mut moves: Vec<(Cell, Cell)> = before
        .iter()
        .copied()
        .zip(after.iter().copied())
        .filter(|(a, b)| a != b)
        .collect();
    moves.sort_unstable();
    let swaps = moves
        .iter()
        .filter(|(a, b)| a < b && moves.binary_search(&(*b, *a)).is_ok())
        .count();
    vertex + swaps
}

/// The metrics of one episode, as the paper's appendix defines them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Number of agents.
    pub agents: usize,
    /// MS: steps until every agent stood on its goal, or the step limit on failure.
    pub makespan: usize,
    /// Joint steps actually simulated.
    pub steps: usize,
    /// SR contribution: whether all agents stood on their goals at the end of a step.
    pub success: bool,
    /// AR contribution: fraction of agents on their goal at the end of the episode.
    pub arrival_rate: f64,
    /// Moves that the collision checker refused (obstacle, map edge or agent conflict).
    pub attempted_collisions: usize,
    /// Of those, the moves refused because of another agent (vertex or swap conflict): how often
    /// the simulator's resolver had to stop a collision. 0 when every robot's own collision
    /// checker is on and correct.
    #[serde(default)]
    pub agent_stops: usize,
    /// Collisions that happened in the executed states (always 0 unless the checker is broken).
    pub executed_collisions: usize,
    /// Sum of costs: for each agent, the last step after which it arrived on its goal and
    /// stayed (0 for an agent that started there and never left); an agent off its goal at the
    /// end counts every step of the episode.
    #[serde(default)]
    pub sum_of_costs: usize,
    /// Wall time of the simulator's joint step alone (resolver and bookkeeping, not the policy),
    /// microseconds per step.
    #[serde(alias = "step_time_us")]
    pub sim_time_us: f64,
}

/// Means over several episodes: the paper's MS, AR and SR columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of episodes.
    pub episodes: usize,
    /// Mean makespan (failures count as the step limit).
    pub makespan: f64,
    /// Mean arrival rate.
    pub arrival_rate: f64,
    /// Fraction of episodes solved.
    pub success_rate: f64,
    /// Sum of executed collisions (must be 0).
    pub executed_collisions: usize,
    /// Mean wall time per joint step, policy included, in microseconds.
    pub step_time_us: f64,
}

impl Summary {
    /// Aggregates episode metrics; `step_time_us[i]` is episode i's wall time per step, policy
    /// included.
    pub fn of(episodes: &[EpisodeMetrics], step_time_us: &[f64]) -> Summary {
        let n = episodes.len().max(1) as f64;
        Summary {
            episodes: episodes.len(),
            makespan: episodes.iter().map(|e| e.makespan as f64).sum::<f64>() / n,
            arrival_rate: episodes.iter().map(|e| e.arrival_rate).sum::<f64>() / n,
            success_rate: episodes.iter().filter(|e| e.success).count() as f64 / n,
            executed_collisions: episodes.iter().map(|e| e.executed_collisions).sum(),
            step_time_us: step_time_us.iter().sum::<f64>() / n,
        }
    }
}
