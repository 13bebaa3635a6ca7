//! A MAPF instance: one start and one goal per agent, and [`sample_instance`] to draw one at
//! random on a map.

use alpha_core::{Cell, HostGrid};
use serde::{Deserialize, Serialize};

use crate::generate::{Canvas, seeded_rng, shuffle_prefix};

/// Starts and goals of a team of agents; agent `i` starts on `starts[i]` and must reach
/// `goals[i]`. Starts are distinct, goals are distinct.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Instance {
    /// Start cell of each agent.
    pub starts: Vec<Cell>,
    /// Goal cell of each agent.
    pub goals: Vec<Cell>,
}

impl Instance {
    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.starts.len()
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
    Ok(Instance {
        starts: starts.iter().map(|&i| canvas.cell(i)).collect(),
        goals: goals.into_iter().map(|i| canvas.cell(i)).collect(),
    })
}
