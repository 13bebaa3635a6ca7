//! A MAPF instance: one start and one goal per agent.

use alpha_core::Cell;
use serde::{Deserialize, Serialize};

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
