//! Policies: what every agent chooses to do at each step.

use std::time::{Duration, Instant};

use alpha_core::robot::veto;
use alpha_core::{
    Action, Cell, HostGrid, Intent, Preferences, PriorityTieBreak, Ties, UNREACHABLE, descend, distance_at,
    distance_field, distance_ranked, free_first, valid_actions,
};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::generate::shuffle_prefix;
use crate::shield::{EscapeExchangeCost, EscapeSettings, EscapeStats, PibtShield};
use crate::sim::Simulator;

/// A decision rule for the whole team, called once per joint step.
pub trait Policy {
    /// Fills `actions[i]` with agent i's action for the simulator's current state.
    fn act(&mut self, sim: &Simulator, actions: &mut [Action]) -> Result<(), PolicyError>;
}

/// Why a [`Policy`] could not choose the team's actions.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// The policy was built for another team size than the simulator's, or `actions` has
    /// another length.
    #[error("the policy drives {policy} agents, but the simulator has {agents} agents and {actions} actions")]
    TeamSize {
        /// Agents the policy drives.
        policy: usize,
        /// Agents in the simulator.
        agents: usize,
        /// Length of the action slice.
        actions: usize,
    },
    /// A plan-executing policy found an agent where its plan does not have it.
    #[error("step {step}: agent {agent} is on {cell:?}, the plan has it on {planned:?}")]
    OffPlan {
        /// The simulator step.
        step: usize,
        /// The agent.
        agent: usize,
        /// Where the agent is.
        cell: Cell,
        /// Where the plan has it (`None`: the plan's path is empty).
        planned: Option<Cell>,
    },
    /// A robot's goal is not the simulator's goal of the same agent.
    #[error("robot {robot}: its goal {goal:?} differs from the simulator's goal {expected:?} of agent {robot}")]
    GoalMismatch {
        /// The robot (= agent).
        robot: usize,
        /// The robot's goal.
        goal: Cell,
        /// The simulator's goal of the agent (`None`: the simulator has no such agent).
        expected: Option<Cell>,
    },
    /// The PIBT shield refused the team's state.
    #[error("the PIBT shield failed")]
    Shield(#[source] alpha_core::Error),
    /// A robot's decision failed.
    #[error("robot {robot}: {stage} failed")]
    Robot {
        /// The robot.
        robot: usize,
        /// What it was doing: `intent` or `step`.
        stage: &'static str,
        /// The robot's error.
        #[source]
        source: alpha_core::Error,
    },
}

/// The distance field of every agent's goal: `fields[i][cell]` is the length of a shortest path
/// from `cell` to agent i's goal. Computed once per episode, 2 bytes per cell per agent.
#[derive(Debug, Clone)]
pub struct GoalFields {
    fields: Vec<Vec<u16>>,
}

impl GoalFields {
    /// One BFS per goal.
    pub fn new(grid: &HostGrid, goals: &[Cell]) -> Result<Self, alpha_core::Error> {
        let cells = grid.cell_count();
        let mut queue = vec![0; cells];
        let mut fields = Vec::with_capacity(goals.len());
        for goal in goals {
            let mut field = vec![0; cells];
            distance_field(grid, *goal, &mut field, &mut queue)?;
            fields.push(field);
        }
        Ok(GoalFields { fields })
    }

    /// Distance from `cell` of `grid` (the grid the fields were computed on) to agent `agent`'s
    /// goal ([`UNREACHABLE`] if none, or for a cell off the map).
    pub fn distance(&self, grid: &HostGrid, agent: usize, cell: Cell) -> u16 {
        self.fields
            .get(agent)
            .map_or(UNREACHABLE, |field| distance_at(grid, field, cell))
    }

    /// The length of a shortest path from each agent's cell in `cells` (its start, say) to its
    /// goal: the single-agent lower bounds, [`UNREACHABLE`] where there is none.
    pub fn path_lengths(&self, grid: &HostGrid, cells: &[Cell]) -> Vec<u16> {
        cells
            .iter()
            .enumerate()
            .map(|(agent, cell)| self.distance(grid, agent, *cell))
            .collect()
    }

    /// Agent `agent`'s field, indexed by row-major cell index.
    pub fn field(&self, agent: usize) -> Option<&[u16]> {
        self.fields.get(agent).map(Vec::as_slice)
    }

    /// The fields themselves, one per agent, for a solver that keeps them in its own tables.
    pub fn into_fields(self) -> Vec<Vec<u16>> {
        self.fields
    }
}

/// The first move of a shortest path from `cell` to agent `agent`'s goal (see
/// [`alpha_core::descend`] for the tie-break); wait on the goal or where no path exists.
pub fn shortest_path_action(grid: &HostGrid, fields: &GoalFields, agent: usize, cell: Cell) -> Action {
    fields
        .field(agent)
        .map_or(Action::Wait, |field| descend(grid, field, cell))
}

/// The naive baseline: every agent steps along its own shortest path and ignores the others.
/// Without a veto the simulator's collision checker keeps a blocked agent in place that step
/// (shield `none`); with the veto (shield `veto`) every move goes through the robots' own
/// checker, [`alpha_core::robot::veto`], which knows every agent's cell and id.
#[derive(Debug, Clone)]
pub struct ShortestPath {
    fields: GoalFields,
    veto: bool,
    vetoes: usize,
    records: Vec<Intent>,
}

impl ShortestPath {
    /// Precomputes every agent's goal field; the simulator settles conflicts (shield `none`).
    pub fn new(grid: &HostGrid, goals: &[Cell]) -> Result<Self, alpha_core::Error> {
        Ok(ShortestPath {
            fields: GoalFields::new(grid, goals)?,
            veto: false,
            vetoes: 0,
            records: Vec::new(),
        })
    }

    /// As [`ShortestPath::new`], with the robots' veto (shield `veto`).
    pub fn with_veto(grid: &HostGrid, goals: &[Cell]) -> Result<Self, alpha_core::Error> {
        Ok(ShortestPath {
            veto: true,
            ..ShortestPath::new(grid, goals)?
        })
    }

    /// Moves the veto turned into waits, summed over every agent and step so far.
    pub fn vetoes(&self) -> usize {
        self.vetoes
    }
}

impl Policy for ShortestPath {
    fn act(&mut self, sim: &Simulator, actions: &mut [Action]) -> Result<(), PolicyError> {
        let (grid, positions) = (sim.grid(), sim.positions());
        for (i, (action, cell)) in actions.iter_mut().zip(positions).enumerate() {
            *action = shortest_path_action(grid, &self.fields, i, *cell);
        }
        if !self.veto {
            return Ok(());
        }
        // Each agent's record as its robot would broadcast it (the checker reads cells and ids).
        self.records.clear();
        self.records.extend(
            positions
                .iter()
                .enumerate()
                .map(|(i, cell)| Intent::resting(u16::try_from(i).unwrap_or(u16::MAX), *cell)),
        );
        for ((action, cell), record) in actions.iter_mut().zip(positions).zip(&self.records) {
            if veto(*cell, *action, record.agent, &[], &self.records) {
                *action = Action::Wait;
                self.vetoes += 1;
            }
        }
        Ok(())
    }
}

/// Agent `agent`'s five actions on `cell` ranked by the distance of the cell each leads to from
/// the agent's goal, shortest first: waiting is ranked by the distance of `cell` itself, like any
/// other candidate cell, a cell cut off from the goal comes after every reachable one, and a move
/// off the map or into an obstacle comes last. Ties are broken by a uniformly random order of the
/// five actions, drawn from `rng` (five draws a call), the moves into a cell for which `taken`
/// says yes after the others ([`free_first`]; `|_| false` for plain PIBT's ties).
pub fn shortest_path_preferences(
    grid: &HostGrid,
    fields: &GoalFields,
    agent: usize,
    cell: Cell,
    rng: &mut ChaCha8Rng,
    taken: impl Fn(Cell) -> bool,
) -> Preferences {
    let mut order = Action::ALL;
    shuffle_prefix(rng, &mut order, Action::ALL.len());
    let order = free_first(order, cell, taken);
    let field = fields.field(agent).unwrap_or(&[]);
    // An agent stands on a free cell of the map; were it not, the random order stands.
    valid_actions(grid, cell, None)
        .and_then(|valid| distance_ranked(grid, field, cell, valid, order))
        .unwrap_or(order)
}

/// Plain PIBT with shortest-path preferences (shortest-path under shield `pibt`): the classical
/// decentralized baseline that every learned policy must beat. Each step every agent ranks its actions with
/// [`shortest_path_preferences`] (ties in a random order from a ChaCha8 stream seeded once per
/// episode: the same seed gives the same episode), alpha-core's [`pibt_step`](alpha_core::pibt_step) turns the rankings
/// into a collision-free joint move, and [`update_priorities`](alpha_core::update_priorities) applies PIBT's priority rule to the
/// cells the agents move to (every priority starts at 0).
#[derive(Debug, Clone)]
pub struct Pibt {
    fields: GoalFields,
    goals: Vec<Cell>,
    rng: ChaCha8Rng,
    ties: Ties,
    /// With [`Ties::Free`]: whether an agent stands on each cell this step (row-major).
    occupied: Vec<bool>,
    shield: PibtShield,
    shield_time: Duration,
}

impl Pibt {
    /// Precomputes every agent's goal field; `seed` seeds the tie-breaks of the episode.
    pub fn new(grid: &HostGrid, goals: &[Cell], seed: u64) -> Result<Self, alpha_core::Error> {
        let n = goals.len();
        Ok(Pibt {
            fields: GoalFields::new(grid, goals)?,
            goals: goals.to_vec(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            ties: Ties::Random,
            occupied: Vec::new(),
            shield: PibtShield::new(n, grid.cell_count()),
            shield_time: Duration::ZERO,
        })
    }

    /// The same PIBT with its ties ordered by `ties`: with [`Ties::Free`] an agent ranks the
    /// cells another agent stands on after the free ones of equal distance, as a robot with
    /// [`RobotConfig::ties`](alpha_core::robot::RobotConfig::ties) does (the tie draws stay
    /// those of plain PIBT).
    pub fn with_ties(mut self, ties: Ties) -> Self {
        self.ties = ties;
        self
    }

    /// The same PIBT ordering agents of equal priority by `tie_break`
    /// ([`PibtShield::with_tie_break`]; by index by default, as plain PIBT).
    pub fn with_tie_break(mut self, tie_break: PriorityTieBreak) -> Self {
        self.shield = self.shield.with_tie_break(tie_break);
        self
    }

    /// The same PIBT planning escapes for stuck agents ([`PibtShield::with_escape`]). Errors:
    /// those of the goal fields.
    pub fn with_escape(mut self, grid: &HostGrid, settings: EscapeSettings) -> Result<Self, alpha_core::Error> {
        self.shield = self.shield.with_escape(grid, &self.goals, settings)?;
        Ok(self)
    }

    /// The same PIBT with its escapes planned by the robots' message exchange
    /// ([`PibtShield::with_escape_exchange`]).
    pub fn with_escape_exchange(mut self) -> Self {
        self.shield = self.shield.with_escape_exchange();
        self
    }

    /// What the escapes did this episode (`None` without escapes).
    pub fn escape_stats(&self) -> Option<EscapeStats> {
        self.shield.escape_stats()
    }

    /// What the escape exchange carried this episode (`None` unless it runs).
    pub fn escape_exchange_cost(&self) -> Option<EscapeExchangeCost> {
        self.shield.escape_exchange_cost()
    }

    /// The agents' PIBT priorities after the last step (see [`pibt_step`](alpha_core::pibt_step) for the order).
    pub fn priorities(&self) -> &[u32] {
        self.shield.priorities()
    }

    /// Wall time spent in the shield so far: the PIBT steps and the priority updates (not the
    /// preferences).
    pub fn shield_time(&self) -> Duration {
        self.shield_time
    }
}

impl Policy for Pibt {
    fn act(&mut self, sim: &Simulator, actions: &mut [Action]) -> Result<(), PolicyError> {
        let positions = sim.positions();
        let n = self.goals.len();
        if positions.len() != n || actions.len() != n {
            return Err(PolicyError::TeamSize {
                policy: n,
                agents: positions.len(),
                actions: actions.len(),
            });
        }
        let grid = sim.grid();
        if self.ties == Ties::Free {
            self.occupied.clear();
            self.occupied.resize(grid.cell_count(), false);
            for cell in positions {
                if let Some(slot) = grid.index(*cell).ok().and_then(|i| self.occupied.get_mut(i)) {
                    *slot = true;
                }
            }
        }
        let occupied = &self.occupied;
        let taken = |cell: Cell| grid.index(cell).ok().and_then(|i| occupied.get(i)).is_some_and(|o| *o);
        for (agent, (preferences, cell)) in self.shield.preferences_mut().iter_mut().zip(positions).enumerate() {
            *preferences = shortest_path_preferences(grid, &self.fields, agent, *cell, &mut self.rng, taken);
        }
        let start = Instant::now();
        self.shield
            .step(grid, positions, &self.goals, actions)
            .map_err(PolicyError::Shield)?;
        self.shield_time += start.elapsed();
        Ok(())
    }
}

/// Every agent waits, always: what a plan-executing policy falls back to when its planner found
/// no plan, so that the episode is reported as the failure it is.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stay;

impl Policy for Stay {
    fn act(&mut self, _sim: &Simulator, actions: &mut [Action]) -> Result<(), PolicyError> {
        actions.fill(Action::Wait);
        Ok(())
    }
}
