//! A MAPF instance: one start and one goal per agent, checked against its map once, when it is
//! made ([`Instance::new`]), and [`sample_instance`] to draw one at random on a map.

use std::collections::HashMap;

use alpha_core::{Cell, HostGrid};

use crate::generate::{Canvas, seeded_rng, shuffle_prefix};

/// Starts and goals of a team of agents; agent `i` starts on `starts()[i]` and must reach
/// `goals()[i]`. Made only by [`Instance::new`] (or [`sample_instance`]), so on the grid it was
/// made for it always holds: as many goals as starts, every cell on the map and free, starts
/// distinct, goals distinct, and each goal reachable from its agent's start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Instance {
    starts: Vec<Cell>,
    goals: Vec<Cell>,
}

/// Why starts and goals do not make an instance on a grid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum InstanceError {
    /// Not one goal per start.
    #[error("{starts} starts but {goals} goals")]
    CountMismatch {
        /// Number of starts.
        starts: usize,
        /// Number of goals.
        goals: usize,
    },
    /// A start or goal lies off the map.
    #[error("agent {agent}: {which} {cell:?} is off the {height}x{width} map (rows x columns)")]
    OffMap {
        /// The agent.
        agent: usize,
        /// `start` or `goal`.
        which: &'static str,
        /// The cell.
        cell: Cell,
        /// Rows of the map.
        height: usize,
        /// Columns of the map.
        width: usize,
    },
    /// A start or goal lies on an obstacle.
    #[error("agent {agent}: {which} {cell:?} is an obstacle")]
    Blocked {
        /// The agent.
        agent: usize,
        /// `start` or `goal`.
        which: &'static str,
        /// The cell.
        cell: Cell,
    },
    /// Two agents share a start or a goal.
    #[error("agent {second}: {which} (row {}, col {}) is also agent {first}'s {which}", cell.row, cell.col)]
    Duplicate {
        /// `start` or `goal`.
        which: &'static str,
        /// The earlier agent.
        first: usize,
        /// The later agent.
        second: usize,
        /// The shared cell.
        cell: Cell,
    },
    /// A goal lies in another free region than its agent's start.
    #[error(
        "agent {agent}: goal (row {}, col {}) cannot be reached from start (row {}, col {})",
        goal.row, goal.col, start.row, start.col
    )]
    Unreachable {
        /// The agent.
        agent: usize,
        /// Its start.
        start: Cell,
        /// Its goal.
        goal: Cell,
    },
}

impl Instance {
    /// The instance of `starts` and `goals` on `grid`, checked with [`Instance::check`].
    pub fn new(grid: &HostGrid, starts: Vec<Cell>, goals: Vec<Cell>) -> Result<Self, InstanceError> {
        let instance = Instance { starts, goals };
        instance.check(grid)?;
        Ok(instance)
    }

    /// The one check of an instance against `grid`, made by [`Instance::new`], and again by a
    /// planner given the grid separately: as many goals as starts, every cell on the map and
    /// free, starts distinct, goals distinct, each goal in the 4-connected free region of its
    /// agent's start. Reports the first problem, in that order, agents in order.
    pub fn check(&self, grid: &HostGrid) -> Result<(), InstanceError> {
        if self.starts.len() != self.goals.len() {
            return Err(InstanceError::CountMismatch {
                starts: self.starts.len(),
                goals: self.goals.len(),
            });
        }
        for (which, cells) in [("start", &self.starts), ("goal", &self.goals)] {
            let mut first = HashMap::with_capacity(cells.len());
            for (agent, &cell) in cells.iter().enumerate() {
                if !grid.contains(cell) {
                    return Err(InstanceError::OffMap {
                        agent,
                        which,
                        cell,
                        height: grid.height(),
                        width: grid.width(),
                    });
                }
                if !grid.is_free(cell) {
                    return Err(InstanceError::Blocked { agent, which, cell });
                }
                if let Some(&earlier) = first.get(&cell) {
                    return Err(InstanceError::Duplicate {
                        which,
                        first: earlier,
                        second: agent,
                        cell,
                    });
                }
                first.insert(cell, agent);
            }
        }
        let canvas = Canvas::from_grid(grid);
        let components = canvas.components();
        let region = |cell: Cell| grid.index(cell).ok().map(|i| components.label[i]);
        for (agent, (&start, &goal)) in self.starts.iter().zip(&self.goals).enumerate() {
            if region(start) != region(goal) {
                return Err(InstanceError::Unreachable { agent, start, goal });
            }
        }
        Ok(())
    }

    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.starts.len()
    }

    /// Start cell of each agent.
    pub fn starts(&self) -> &[Cell] {
        &self.starts
    }

    /// Goal cell of each agent.
    pub fn goals(&self) -> &[Cell] {
        &self.goals
    }
}

/// Why [`sample_instance`] could not place the agents.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SampleError {
    /// Fewer usable free cells than agents.
    #[error(
        "cannot place {agents} agents: the map has only {usable} free cells in regions of at least \
         2 cells (each agent needs its own start and a different goal in the same region)"
    )]
    TooFewFreeCells {
        /// Agents asked for.
        agents: usize,
        /// Free cells that lie in a 4-connected free region of at least 2 cells.
        usable: usize,
    },
}

/// A random instance of `agents` agents on `grid`, the same for the same seed
/// (`ChaCha8Rng::seed_from_u64(seed)`).
///
/// - Starts are distinct, drawn uniformly from the free cells that lie in a 4-connected free region
///   of at least 2 cells (a lone free cell cannot hold an agent whose goal differs from its start).
/// - Agent `i`'s goal is drawn from the region of agent `i`'s start, so it is always reachable.
///   Goals are distinct, and no goal equals its own agent's start (it may be another agent's
///   start).
///
/// Errors with [`SampleError::TooFewFreeCells`] when there are fewer usable free cells than
/// agents. `agents = 0` gives the empty instance.
pub fn sample_instance(grid: &HostGrid, agents: usize, seed: u64) -> Result<Instance, SampleError> {
    let canvas = Canvas::from_grid(grid);
    let components = canvas.components();
    let region = |i: usize| components.label[i] as usize;
    let mut usable: Vec<usize> = (0..canvas.blocked.len())
        .filter(|&i| canvas.is_free(i) && components.sizes[region(i)] >= 2)
        .collect();
    if agents > usable.len() {
        return Err(SampleError::TooFewFreeCells {
            agents,
            usable: usable.len(),
        });
    }
    let mut rng = seeded_rng(seed);
    shuffle_prefix(&mut rng, &mut usable, agents);
    let starts = &usable[..agents];

    // Cells and agents of each region, in row-major and agent order.
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); components.count()];
    for i in (0..canvas.blocked.len()).filter(|&i| canvas.is_free(i)) {
        members[region(i)].push(i);
    }
    let mut team: Vec<Vec<usize>> = vec![Vec::new(); components.count()];
    for (agent, &start) in starts.iter().enumerate() {
        team[region(start)].push(agent);
    }

    let mut goals = vec![0; agents];
    for (cells, team) in members.iter_mut().zip(&team) {
        if team.is_empty() {
            continue;
        }
        // One spare cell for a lone agent whose drawn goal is its start (regions have ≥ 2 cells).
        shuffle_prefix(&mut rng, cells, team.len() + 1);
        for (k, &agent) in team.iter().enumerate() {
            goals[agent] = cells[k];
        }
        // Fix goal = start: swap with a teammate (both stay valid: goals are distinct, and the
        // teammate receives this agent's start, which differs from its own), or for a lone agent
        // take the spare cell.
        for (k, &agent) in team.iter().enumerate() {
            if goals[agent] != starts[agent] {
                continue;
            }
            if team.len() >= 2 {
                let mate = team[(k + 1) % team.len()];
                goals.swap(agent, mate);
            } else {
                goals[agent] = cells[1];
            }
        }
    }
    // Valid by construction (distinct free cells, each goal in its start's region): not checked
    // again.
    Ok(Instance {
        starts: starts.iter().map(|&i| canvas.cell(i)).collect(),
        goals: goals.into_iter().map(|i| canvas.cell(i)).collect(),
    })
}
