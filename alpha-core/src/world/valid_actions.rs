//! The valid-action list of the paper's appendix ("Action Space"): the actions an agent may
//! choose from, during training and execution alike.
//!
//! - [`Action::Wait`] is always valid.
//! - A move off the map or into an obstacle is invalid.
//! - A move straight back onto the cell the agent stood on before its last move is invalid (no
//!   oscillation, no live-lock).
//!
//! Other agents do not make a move invalid: agents learn to coordinate, and the collision
//! checker ([`resolve_joint_move`](crate::resolve_joint_move)) resolves the conflicts. An agent
//! that picks an invalid action executes a wait instead ([`ValidActions::or_wait`]).

use crate::error::Error;
use crate::world::grid::{Action, Cell, Grid};

/// A set of valid actions, one bit per [`Action::index`] (bit 0 = wait, always set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ValidActions(u8);

impl ValidActions {
    /// The set that holds only [`Action::Wait`].
    pub const ONLY_WAIT: ValidActions = ValidActions(1 << Action::Wait.index());

    /// The set as bits, bit `i` for the action of index `i`.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Whether `action` is valid.
    pub const fn is_valid(self, action: Action) -> bool {
        self.0 & (1 << action.index()) != 0
    }

    /// The set as one flag per action, indexed by [`Action::index`] (the policy's output order).
    pub fn to_array(self) -> [bool; 5] {
        Action::ALL.map(|a| self.is_valid(a))
    }

    /// Number of valid actions (1 to 5).
    pub const fn count(self) -> usize {
        self.0.count_ones() as usize
    }

    /// The valid actions, in index order.
    pub fn iter(self) -> impl Iterator<Item = Action> {
        Action::ALL.into_iter().filter(move |a| self.is_valid(*a))
    }

    /// `action` if it is valid, else [`Action::Wait`] (what the paper's agents execute).
    pub const fn or_wait(self, action: Action) -> Action {
        if self.is_valid(action) { action } else { Action::Wait }
    }

    const fn with(self, action: Action) -> ValidActions {
        ValidActions(self.0 | (1 << action.index()))
    }
}

/// The valid actions of an agent on `cell`. `previous` is the cell it stood on before its last
/// move: `None` at the start of an episode and after a step in which it did not move (it
/// waited, or its move was blocked), so that after a wait every free neighbour is allowed
/// again. A `previous` that is not a 4-neighbour of `cell` forbids nothing.
///
/// Cost: 4 cell look-ups.
///
/// Errors: `cell` off the map ([`Error::CellOutOfMap`]) or on an obstacle
/// ([`Error::CellBlocked`]).
pub fn valid_actions<const W: usize>(
    grid: &Grid<W>,
    cell: Cell,
    previous: Option<Cell>,
) -> Result<ValidActions, Error> {
    grid.index(cell)?;
    if !grid.is_free(cell) {
        return Err(Error::CellBlocked(cell));
    }
    let mut valid = ValidActions::ONLY_WAIT;
    for action in Action::MOVES {
        let allowed = grid
            .step(cell, action)
            .is_some_and(|next| grid.is_free(next) && Some(next) != previous);
        if allowed {
            valid = valid.with(action);
        }
    }
    Ok(valid)
}
