//! `alpha-core`: the part of the ALPHA multi-agent pathfinding policy that runs onboard a robot.
//!
//! `#![no_std]`, no heap: every buffer is either a fixed-capacity value whose size is a documented
//! constant or const generic, or a slice the caller provides. Every call that can fail on caller
//! input returns a typed error: [`Error`], [`BlobError`] for weight blobs, [`ConfigError`] for
//! network configurations.
//!
//! # Coordinates
//! A cell is `(row, col)`, row 0 at the top of the map, col 0 at the left. [`Action::Up`] moves to
//! `row − 1`, [`Action::Down`] to `row + 1`, [`Action::Left`] to `col − 1`, [`Action::Right`] to
//! `col + 1`. MovingAI files use `x = col`, `y = row`; the converters live host-side in `alpha-train`.
//!
//! # Layers, bottom up
//! Each layer uses only the layers below it, [`capacity`] and [`error`].
//! 1. [`world`]: the obstacle [`Grid`], [`Cell`] and [`Action`]; breadth-first
//!    [`distance_field`](fn@distance_field)s; the collision checker [`resolve_joint_move`] that turns a joint action
//!    into the next positions; [`valid_actions`](fn@valid_actions).
//! 2. [`map`]: once per map, the [`skeleton`](mod@map::skeleton) of the free space and the
//!    [`MapGraph`] of its nodes.
//! 3. [`observation`]: each step, one agent's [`static_graph`](fn@static_graph) features, the [`intent`](fn@intent) records
//!    of the dynamic graph, the [`local_view`], and [`observe`], which assembles them into the
//!    network's normalised [`NetworkInput`].
//! 4. [`network`]: the [`NetConfig`] and its tensor table, the weight [`Blob`], the layers of
//!    [`network::nn`] and the assembled [`Network`] (one forward pass).
//! 5. [`shield`]: [`pibt_step`], one step of PIBT over every agent's ranked actions, which turns
//!    them into a collision-free joint move, [`update_priorities`], PIBT's priority rule,
//!    [`ranked_actions`], a learned policy's preferences, and [`ShieldNode`], the same step as a
//!    message exchange between neighbouring robots, and [`plan_escape`], a small complete search
//!    (LaCAM) for a group of agents that one-step PIBT leaves stuck. Uses only [`world`].
//! 6. [`robot`]: [`Robot`], the per-robot decision API that runs the world, map, observation and
//!    network layers.
//!
//! 7. [`stream`]: the recorded stream of one robot's inputs, which the firmware example replays.
//!
//! Besides: [`capacity`], every fixed capacity and what it costs; [`error`], the error of the
//! lower layers (it depends on [`Cell`] alone).
#![no_std]
#![forbid(unsafe_code)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod capacity;
pub mod error;
pub mod map;
pub mod network;
pub mod observation;
pub mod robot;
pub mod shield;
pub mod stream;
pub mod world;

pub use error::Error;
pub use network::blob::BlobError;
pub use network::{Blob, ConfigError, LstmState, NetConfig, NetOutput, Network, Workspace};
pub use robot::Robot;

// The crate-root paths of the layer items (`alpha_core::Grid`, `alpha_core::grid::Grid`, ...):
// each name brings its module and, where one has the same name, its function.
pub use map::{MapGraph, SkeletonScratch, Thinning, map_graph, skeleton, skeletonize};
pub use network::{blob, config as net_config, nn};
pub use observation::{
    Intent, LocalView, NetworkInput, NodeFeature, Observation, StaticGraph, fov, intent, local_view, observe,
    path_ahead, static_graph,
};
pub use shield::{
    EscapeClaim, EscapeMessage, EscapeNode, EscapeOutcome, EscapePlan, EscapeRecord, EscapeRequest, EscapeRole,
    EscapeScratch, FirmwarePibtScratch, HOST_SEARCH_SLOTS, HostPibtScratch, PRIORITY_STEP, PibtScratch, PibtSlot,
    Preferences, PriorityTieBreak, SearchSlot, ShieldNode, ShieldRecord, Ties, distance_ranked, escape, free_first,
    pibt, pibt_step, plan_escape, ranked_actions, start_priorities, update_priorities,
};
pub use world::{
    Action, Blocked, Cell, CellSlot, FirmwareGrid, Grid, HostGrid, MAX_CELLS, Outcome, UNREACHABLE, ValidActions,
    descend, distance_at, distance_field, grid, joint_move, resolve_joint_move, valid_actions,
};
