//! `alpha-core`: the part of the ALPHA multi-agent pathfinding policy that runs onboard a robot.
//!
//! `#![no_std]`, no heap: every buffer is either a fixed-capacity value whose size is a documented
//! constant or const generic, or a slice the caller provides. Every call that can fail on caller
//! input returns [`Error`].
//!
//! # Coordinates
//! A cell is `(row, col)`, row 0 at the top of the map, col 0 at the left. [`Action::Up`] moves to
//! `row − 1`, [`Action::Down`] to `row + 1`, [`Action::Left`] to `col − 1`, [`Action::Right`] to
//! `col + 1`. MovingAI files use `x = col`, `y = row`; the converters live host-side in `alpha-train`.
//!
//! # Modules
//! - [`grid`]: the obstacle map, [`Cell`] and [`Action`].
//! - [`mod@distance_field`]: breadth-first distances from one cell into a caller buffer.
//! - [`joint_move`]: the collision checker that turns a joint action into the next positions.
#![no_std]
#![forbid(unsafe_code)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod blob;
pub mod capacity;
pub mod distance_field;
pub mod error;
pub mod fov;
pub mod grid;
pub mod intent;
pub mod joint_move;
pub mod map_graph;
pub mod net_config;
pub mod network;
pub mod nn;
pub mod observation;
pub mod robot;
pub mod skeleton;
pub mod static_graph;
pub mod valid_actions;

pub use distance_field::{UNREACHABLE, descend, distance_field};
pub use error::Error;
pub use fov::{LocalView, local_view};
pub use grid::{Action, Cell, FirmwareGrid, Grid, HostGrid, MAX_CELLS};
pub use intent::{Intent, intent, path_ahead};
pub use joint_move::{Blocked, CellSlot, Outcome, resolve_joint_move};
pub use map_graph::MapGraph;
pub use skeleton::{SkeletonScratch, Thinning, skeletonize};
pub use static_graph::{NodeFeature, StaticGraph, static_graph};
pub use valid_actions::{ValidActions, valid_actions};
