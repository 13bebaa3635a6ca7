//! Expert planners: centralized MAPF solvers whose plans the policy imitates and is compared
//! against (paper, appendix "IL Training" and Table "Experimental results").
//!
//! - [`odrm`]: ODrM\* (M\* with operator decomposition and recursive collision sets), inflated.
//! - [`lacam`]: LaCAM and LaCAM\* (configuration search over PIBT successors, anytime refinement).
//! - `scatter`: space-utilisation scattering, the single-agent paths LaCAM's PIBT may follow.
//! - [`lns`]: LaCAM's first plan refined by large neighbourhood search (MAPF-LNS), anytime.
//! - `sipp`: safe-interval path planning, one of the two searches LNS replans agents with.
//! - [`validate`]: the plan validator every solver's output goes through, the plan metrics and
//!   lower bounds, and the per-step action labels for imitation.
//!
//! Semantics are the simulator's: 4-connected moves or waits, vertex and swap conflicts
//! forbidden, following allowed. Cost: 1 per agent per step, except waiting on the own goal
//! (an agent's cost is the time it last arrives at its goal).

pub mod deadline;
mod graph;
pub mod lacam;
pub mod lns;
pub mod odrm;
pub mod plan_policy;
mod scatter;
mod sipp;
pub mod validate;

use std::time::Duration;

use alpha_core::Cell;
use serde::{Deserialize, Serialize};

use crate::instance::InstanceError;

/// A joint plan: `paths[i][t]` is agent i's cell at time t. Every path has the same length
/// (makespan + 1), padded with the agent's goal; `paths[i][0]` is its start.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Plan {
    /// One path per agent, one cell per time step.
    pub paths: Vec<Vec<Cell>>,
}

/// How a solver run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SolveOutcome {
    /// A plan was found (for anytime solvers: the best within the time limit).
    Solved(Plan),
    /// The search space was exhausted: the instance has no solution.
    NoSolution,
    /// The time limit ran out before a plan was found.
    Timeout,
    /// The instance does not fit the grid the solver was given (it was made for another map).
    InvalidInstance(InstanceError),
}

/// A better plan found by an anytime solver: when, and its sum of costs (as
/// [`validate::metrics`] counts it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Improvement {
    /// Time since the solve started.
    pub elapsed: Duration,
    /// The plan's sum of costs.
    pub sum_of_costs: usize,
}

/// What a solver reports besides its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveReport {
    /// The outcome.
    pub outcome: SolveOutcome,
    /// Wall time of the solve.
    pub elapsed: Duration,
    /// Search nodes expanded (solver-specific meaning, for comparison between runs).
    pub expanded: u64,
}
