//! The collision checker: turns every agent's chosen action into the next joint state, exactly as
//! the paper's environment does.
//!
//! Rules, applied in this order:
//! 1. A move off the map or into an obstacle fails: the agent stays ([`Blocked::MapEdge`],
//!    [`Blocked::Obstacle`]).
//! 2. Vertex conflicts (two or more agents ending on one cell, a waiting agent included) and swap
//!    conflicts (two agents exchanging cells) are resolved by keeping every moving agent involved
//!    in place ([`Blocked::Agent`]). An agent kept in place may create a new conflict with an agent
//!    that wanted its cell, so step 2 repeats until no conflict remains (at most one round per
//!    agent). Following an agent into the cell it leaves, and rotations of three or more agents,
//!    are allowed, as in standard MAPF.
//!
//! The outcome labels say what happened to each agent. The same function serves the simulator,
//! the expert's plan executor and the robot: one implementation.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::world::grid::{Action, Cell, Grid};

/// Why a move did not happen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Blocked {
    /// The move would have left the map.
    MapEdge,
    /// The target cell is an obstacle.
    Obstacle,
    /// Another agent ends the step on the target cell, or the two agents would swap.
    Agent,
}

/// What happened to one agent in one joint step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The agent chose to wait and stayed.
    Waited,
    /// The agent moved to a cell that is not its goal, from a cell that was not its goal.
    Moved,
    /// The agent moved onto its goal.
    ReachedGoal,
    /// The agent moved away from its goal.
    LeftGoal,
    /// The agent tried to move and stayed.
    Blocked(Blocked),
}

impl Outcome {
    /// Whether the agent changed cell.
    pub fn moved(self) -> bool {
        matches!(self, Outcome::Moved | Outcome::ReachedGoal | Outcome::LeftGoal)
    }

    /// Whether a move was attempted and failed (the paper's "collision").
    pub fn collided(self) -> bool {
        matches!(self, Outcome::Blocked(_))
    }
}

/// Per-cell scratch entry of [`resolve_joint_move`]: who stands on the cell and how many agents
/// want to end the step there. 4 bytes a cell. Its contents between calls carry no meaning:
/// the resolver resets every entry it reads, so one buffer can be reused for every step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellSlot {
    occupant: u16,
    claims: u16,
}

impl CellSlot {
    /// An empty slot, to fill a new scratch buffer with.
    pub const EMPTY: CellSlot = CellSlot {
        occupant: NONE,
        claims: 0,
    };
}

const NONE: u16 = u16::MAX;

/// Largest number of agents in one joint step (agent indices fit `u16` with one value spare).
pub const MAX_JOINT_AGENTS: usize = u16::MAX as usize;

/// Resolves one synchronous joint step.
///
/// Inputs, one entry per agent: `positions` (free, distinct cells), `goals` (used only for the
/// labels) and `actions`. Outputs: `next` positions and `outcomes`. `scratch` needs at least
/// `grid.cell_count()` slots (`vec![CellSlot::EMPTY; n]` on a host; 16 KiB for 64 × 64).
///
/// Cost: O(agents × rounds), rounds ≤ agents + 1 and in practice 1–3; only the slots of the
/// agents' current and target cells are touched.
///
/// Errors: mismatched slice lengths, a scratch buffer that is too short, more than
/// [`MAX_JOINT_AGENTS`] agents, a position off the map or on an obstacle, two agents on one cell.
/// On error `next` and `outcomes` hold no meaningful values.
///
/// ```
/// use alpha_core::{Action, Blocked, Cell, CellSlot, HostGrid, Outcome, resolve_joint_move};
///
/// let grid = HostGrid::from_rows(&["....", "...."])?;
/// let mut scratch = vec![CellSlot::EMPTY; grid.cell_count()];
/// // Agents 0 and 1 try to swap cells; agent 2 follows agent 3, which moves away.
/// let positions = [Cell::new(0, 0), Cell::new(0, 1), Cell::new(1, 1), Cell::new(1, 2)];
/// let actions = [Action::Right, Action::Left, Action::Right, Action::Right];
/// let goals = [Cell::new(0, 3); 4];
/// let mut next = [Cell::new(0, 0); 4];
/// let mut outcomes = [Outcome::Waited; 4];
/// resolve_joint_move(&grid, &positions, &goals, &actions, &mut scratch, &mut next, &mut outcomes)?;
///
/// // The swap is a conflict: both agents stay where they are.
/// assert_eq!(next[..2], positions[..2]);
/// assert_eq!(outcomes[..2], [Outcome::Blocked(Blocked::Agent); 2]);
/// // Moving into the cell that another agent leaves is allowed.
/// assert_eq!(next[2..], [Cell::new(1, 2), Cell::new(1, 3)]);
/// assert_eq!(outcomes[2..], [Outcome::Moved; 2]);
/// # Ok::<(), alpha_core::Error>(())
/// ```
pub fn resolve_joint_move<const W: usize>(
    grid: &Grid<W>,
    positions: &[Cell],
    goals: &[Cell],
    actions: &[Action],
    scratch: &mut [CellSlot],
    next: &mut [Cell],
    outcomes: &mut [Outcome],
) -> Result<(), Error> {
    let n = positions.len();
    for len in [goals.len(), actions.len(), next.len(), outcomes.len()] {
        if len != n {
            return Err(Error::LengthMismatch { agents: n, got: len });
        }
    }
    if n > MAX_JOINT_AGENTS {
        return Err(Error::TooManyAgents {
            agents: n,
            capacity: MAX_JOINT_AGENTS,
        });
    }
    if scratch.len() < grid.cell_count() {
        return Err(Error::BufferTooSmall {
            needed: grid.cell_count(),
            got: scratch.len(),
        });
    }

    // Rule 1, and validation of the positions.
    for i in 0..n {
        let here = positions[i];
        if !grid.contains(here) {
            return Err(Error::CellOutOfMap(here));
        }
        if !grid.is_free(here) {
            return Err(Error::CellBlocked(here));
        }
        let (target, outcome) = match grid.step(here, actions[i]) {
            None => (here, Outcome::Blocked(Blocked::MapEdge)),
            Some(c) if !grid.is_free(c) => (here, Outcome::Blocked(Blocked::Obstacle)),
            Some(c) if c == here => (here, Outcome::Waited),
            Some(c) => (c, Outcome::Moved),
        };
        next[i] = target;
        outcomes[i] = outcome;
    }

    // Reset the slots this step reads, then record occupants and claims.
    for i in 0..n {
        scratch[grid.index(positions[i])?] = CellSlot::EMPTY;
        scratch[grid.index(next[i])?] = CellSlot::EMPTY;
    }
    for i in 0..n {
        let slot = &mut scratch[grid.index(positions[i])?];
        if slot.occupant != NONE {
            return Err(Error::DuplicatePosition {
                first: usize::from(slot.occupant),
                second: i,
            });
        }
        // i < MAX_JOINT_AGENTS = u16::MAX, checked above.
        slot.occupant = i as u16;
    }
    for target in next.iter() {
        scratch[grid.index(*target)?].claims += 1;
    }

    // Rule 2: mark every moving agent in a conflict, then keep all marked agents in place; repeat.
    loop {
        let mut any = false;
        for i in 0..n {
            if next[i] == positions[i] {
                continue;
            }
            let target = scratch[grid.index(next[i])?];
            let vertex = target.claims > 1;
            let swap = target.occupant != NONE && {
                let j = usize::from(target.occupant);
                next[j] == positions[i] && positions[j] != next[j]
            };
            if vertex || swap {
                outcomes[i] = Outcome::Blocked(Blocked::Agent);
                any = true;
            }
        }
        if !any {
            break;
        }
        for i in 0..n {
            if outcomes[i] == Outcome::Blocked(Blocked::Agent) && next[i] != positions[i] {
                scratch[grid.index(next[i])?].claims -= 1;
                next[i] = positions[i];
                scratch[grid.index(next[i])?].claims += 1;
            }
        }
    }

    // Goal labels for the agents that moved.
    for i in 0..n {
        if outcomes[i] == Outcome::Moved {
            if next[i] == goals[i] {
                outcomes[i] = Outcome::ReachedGoal;
            } else if positions[i] == goals[i] {
                outcomes[i] = Outcome::LeftGoal;
            }
        }
    }
    Ok(())
}
