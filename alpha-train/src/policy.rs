//! Policies: what every agent chooses to do at each step.

use alpha_core::{Action, Cell, HostGrid, UNREACHABLE, descend, distance_field};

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
        let field = self.fields.get(agent);
        grid.index(cell)
            .ok()
            .and_then(|i| field?.get(i).copied())
            .unwrap_or(UNREACHABLE)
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

/// The naive baseline: every agent steps along its own shortest path and ignores the others;
/// when the collision checker blocks it, it simply stays that step.
#[derive(Debug, Clone)]
pub struct ShortestPath {
    fields: GoalFields,
}

impl ShortestPath {
    /// Precomputes every agent's goal field.
    pub fn new(grid: &HostGrid, goals: &[Cell]) -> Result<Self, alpha_core::Error> {
        Ok(ShortestPath {
            fields: GoalFields::new(grid, goals)?,
        })
    }
}

impl Policy for ShortestPath {
    fn act(&mut self, sim: &Simulator, actions: &mut [Action]) -> Result<(), PolicyError> {
        for (i, (action, cell)) in actions.iter_mut().zip(sim.positions()).enumerate() {
            *action = shortest_path_action(sim.grid(), &self.fields, i, *cell);
        }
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
