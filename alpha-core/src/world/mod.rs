//! Layer 1, the world: cells and actions, the obstacle grid, breadth-first distance fields, the joint-move
//! collision checker and the valid actions of one agent. Everything above builds on these.

pub mod cell;
pub mod distance_field;
pub mod grid;
pub mod joint_move;
pub(crate) mod random;
pub mod valid_actions;

pub use cell::{Action, Cell};
pub use distance_field::{UNREACHABLE, descend, distance_at, distance_field};
pub use grid::{FirmwareGrid, Grid, HostGrid, MAX_CELLS};
pub use joint_move::{Blocked, CellSlot, Outcome, resolve_joint_move};
pub use valid_actions::{ValidActions, valid_actions};
