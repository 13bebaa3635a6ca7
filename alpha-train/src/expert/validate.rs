//! Plan validation, metrics and labels.
//!
//! [`validate`] checks a [`Plan`] against the simulator's rules (4-connected moves or waits,
//! no vertex or swap conflicts, following allowed); [`metrics`] gives its sum of costs and
//! makespan next to their single-agent lower bounds; [`action_labels`] turns it into the
//! per-step actions an imitation trainer consumes.

use std::collections::HashMap;

use alpha_core::{Action, Cell, HostGrid, distance_field};

use super::Plan;
use crate::instance::Instance;

/// Why a plan is not a valid solution of its instance. Time steps are plan times: `time` is
/// the index into `paths[i]`; a move or swap at `time` goes from `time` to `time + 1`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// The plan does not have one path per agent.
    #[error("the plan has {paths} paths for {agents} agents")]
    AgentCount {
        /// Agents of the instance.
        agents: usize,
        /// Paths in the plan.
        paths: usize,
    },
    /// An agent's path has no cells.
    #[error("agent {agent}: empty path")]
    EmptyPath {
        /// The agent.
        agent: usize,
    },
    /// An agent's path is not as long as agent 0's.
    #[error("agent {agent}: path of {len} cells, agent 0's has {expected}")]
    UnequalLength {
        /// The agent.
        agent: usize,
        /// Its path's length.
        len: usize,
        /// Agent 0's path length.
        expected: usize,
    },
    /// An agent's path does not begin on its start.
    #[error("agent {agent}: path begins on {cell:?}, its start is {start:?}")]
    WrongStart {
        /// The agent.
        agent: usize,
        /// The path's first cell.
        cell: Cell,
        /// The agent's start.
        start: Cell,
    },
    /// An agent's path does not end on its goal.
    #[error("agent {agent}: path ends on {cell:?}, its goal is {goal:?}")]
    WrongEnd {
        /// The agent.
        agent: usize,
        /// The path's last cell.
        cell: Cell,
        /// The agent's goal.
        goal: Cell,
    },
    /// A cell of a path lies off the map.
    #[error("agent {agent}, time {time}: {cell:?} is off the map")]
    OffMap {
        /// The agent.
        agent: usize,
        /// The time step.
        time: usize,
        /// The cell.
        cell: Cell,
    },
    /// A cell of a path is an obstacle.
    #[error("agent {agent}, time {time}: {cell:?} is an obstacle")]
    Obstacle {
        /// The agent.
        agent: usize,
        /// The time step.
        time: usize,
        /// The cell.
        cell: Cell,
    },
    /// A step is neither a wait nor a move to a 4-neighbour.
    #[error("agent {agent}, time {time}: jump from {from:?} to {to:?}")]
    Jump {
        /// The agent.
        agent: usize,
        /// The time step the jump starts from.
        time: usize,
        /// The cell at `time`.
        from: Cell,
        /// The cell at `time + 1`.
        to: Cell,
    },
    /// Two agents stand on one cell at the same time.
    #[error("agents {first} and {second}, time {time}: both on {cell:?}")]
    VertexConflict {
        /// The lower-numbered agent.
        first: usize,
        /// The higher-numbered agent.
        second: usize,
        /// The time step.
        time: usize,
        /// The shared cell.
        cell: Cell,
    },
    /// Two agents exchange cells between `time` and `time + 1`.
    #[error("agents {first} and {second}, time {time}: swap between {a:?} and {b:?}")]
    SwapConflict {
        /// The lower-numbered agent.
        first: usize,
        /// The higher-numbered agent.
        second: usize,
        /// The time step the swap starts from.
        time: usize,
        /// `first`'s cell at `time`.
        a: Cell,
        /// `second`'s cell at `time`.
        b: Cell,
    },
    /// A single-agent distance field could not be computed (only for an unvalidated map).
    #[error("distance field of agent {agent}: {source}")]
    Distance {
        /// The agent.
        agent: usize,
        /// The underlying error.
        source: alpha_core::Error,
    },
}

/// Checks that `plan` solves `instance` on `grid`: one path per agent, all non-empty and of the
/// same length, each from its start to its goal over free cells by waits and 4-neighbour moves,
/// and no two agents on one cell or swapping cells at any step. Following is allowed. Returns
/// the first problem found (path shape first, then conflicts in time order).
pub fn validate(grid: &HostGrid, instance: &Instance, plan: &Plan) -> Result<(), PlanError> {
    if plan.paths.len() != instance.agents() {
        return Err(PlanError::AgentCount {
            agents: instance.agents(),
            paths: plan.paths.len(),
        });
    }
    let len = check_shape(plan)?;
    for (agent, path) in plan.paths.iter().enumerate() {
        let (start, goal) = (instance.starts()[agent], instance.goals()[agent]);
        if let Some(&cell) = path.first().filter(|&&c| c != start) {
            return Err(PlanError::WrongStart { agent, cell, start });
        }
        if let Some(&cell) = path.last().filter(|&&c| c != goal) {
            return Err(PlanError::WrongEnd { agent, cell, goal });
        }
        for (time, &cell) in path.iter().enumerate() {
            if !grid.contains(cell) {
                return Err(PlanError::OffMap { agent, time, cell });
            }
            if !grid.is_free(cell) {
                return Err(PlanError::Obstacle { agent, time, cell });
            }
        }
        step_actions(agent, path)?;
    }
    let mut occupant: HashMap<Cell, usize> = HashMap::with_capacity(plan.paths.len());
    let mut moves: HashMap<(Cell, Cell), usize> = HashMap::with_capacity(plan.paths.len());
    for time in 0..len {
        occupant.clear();
        for (agent, path) in plan.paths.iter().enumerate() {
            let cell = path[time];
            if let Some(&first) = occupant.get(&cell) {
                return Err(PlanError::VertexConflict {
                    first,
                    second: agent,
                    time,
                    cell,
                });
            }
            occupant.insert(cell, agent);
        }
        if time + 1 == len {
            break;
        }
        moves.clear();
        for (agent, path) in plan.paths.iter().enumerate() {
            let (a, b) = (path[time], path[time + 1]);
            if a == b {
                continue;
            }
            if let Some(&first) = moves.get(&(b, a)) {
                return Err(PlanError::SwapConflict {
                    first,
                    second: agent,
                    time,
                    a: b,
                    b: a,
                });
            }
            moves.insert((a, b), agent);
        }
    }
    Ok(())
}

/// Quality of a plan next to single-agent lower bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanMetrics {
    /// Sum over agents of the time each last arrives at its goal (waiting there after is free).
    pub sum_of_costs: usize,
    /// The largest of those arrival times.
    pub makespan: usize,
    /// Sum over agents of the shortest-path distance from start to goal, ignoring the others.
    pub soc_lower_bound: usize,
    /// The largest of those distances.
    pub makespan_lower_bound: usize,
}

/// Validates `plan` and measures it: an agent's cost is the first time from which it stays on
/// its goal to the end of the plan; the lower bounds come from one BFS per agent.
pub fn metrics(grid: &HostGrid, instance: &Instance, plan: &Plan) -> Result<PlanMetrics, PlanError> {
    validate(grid, instance, plan)?;
    let mut out = PlanMetrics {
        sum_of_costs: 0,
        makespan: 0,
        soc_lower_bound: 0,
        makespan_lower_bound: 0,
    };
    let cells = grid.cell_count();
    let (mut field, mut queue) = (vec![0u16; cells], vec![0u16; cells]);
    for (agent, path) in plan.paths.iter().enumerate() {
        let goal = instance.goals()[agent];
        let cost = path.iter().rposition(|&c| c != goal).map_or(0, |t| t + 1);
        out.sum_of_costs += cost;
        out.makespan = out.makespan.max(cost);

        distance_field(grid, goal, &mut field, &mut queue).map_err(|source| PlanError::Distance { agent, source })?;
        let start = instance.starts()[agent];
        let index = grid
            .index(start)
            .map_err(|source| PlanError::Distance { agent, source })?;
        // A valid plan walks from start to goal, so the start is reachable.
        let distance = usize::from(field[index]);
        out.soc_lower_bound += distance;
        out.makespan_lower_bound = out.makespan_lower_bound.max(distance);
    }
    Ok(out)
}

/// The per-step action labels of a plan, time-major: `labels[t][i]` is the action agent `i`
/// takes from `paths[i][t]` to `paths[i][t + 1]`. There are `len − 1` rows of one action per
/// agent, `len` being the common path length (no rows for a plan of single-cell paths or of no
/// agents). Row `t` is the joint action an imitation trainer pairs with the state at time `t`.
///
/// Checks only what the labels need (equal, non-empty lengths, and waits or 4-neighbour moves);
/// run [`validate`] for the rest.
pub fn action_labels(plan: &Plan) -> Result<Vec<Vec<Action>>, PlanError> {
    let len = check_shape(plan)?;
    let mut labels = vec![Vec::with_capacity(plan.paths.len()); len.saturating_sub(1)];
    for (agent, path) in plan.paths.iter().enumerate() {
        for (row, action) in labels.iter_mut().zip(step_actions(agent, path)?) {
            row.push(action);
        }
    }
    Ok(labels)
}

/// The common path length; errors on an empty path or unequal lengths. 0 for no agents.
fn check_shape(plan: &Plan) -> Result<usize, PlanError> {
    let expected = plan.paths.first().map_or(0, Vec::len);
    for (agent, path) in plan.paths.iter().enumerate() {
        if path.is_empty() {
            return Err(PlanError::EmptyPath { agent });
        }
        if path.len() != expected {
            return Err(PlanError::UnequalLength {
                agent,
                len: path.len(),
                expected,
            });
        }
    }
    Ok(expected)
}

/// The actions along one path; errors on the first step that is neither a wait nor a move.
fn step_actions(agent: usize, path: &[Cell]) -> Result<Vec<Action>, PlanError> {
    path.windows(2)
        .enumerate()
        .map(|(time, w)| {
            Action::between(w[0], w[1]).ok_or(PlanError::Jump {
                agent,
                time,
                from: w[0],
                to: w[1],
            })
        })
        .collect()
}
