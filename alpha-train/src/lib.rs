//! `alpha-train`: the host side of alpha-rs.
//!
//! Map files and generators, instance sampling, the multi-agent simulator, pictures, weight
//! blobs ([`model`]) and the learned policy in the simulator ([`model_policy`]), SVG line charts
//! of evaluation results ([`plot`]), and the `alpha` command. Every observation and every joint
//! move goes through `alpha-core`.

#![deny(clippy::unwrap_used, clippy::expect_used)]

pub mod atomic_file;
pub mod blocking;
pub mod data;
pub mod episode;
pub mod eval;
pub mod expert;
pub mod features;
pub mod file;
pub mod generate;
pub mod instance;
pub mod model;
pub mod model_policy;
pub mod movingai;
pub mod plot;
pub mod policy;
pub mod render;
pub mod robot_stream;
pub mod run_folder;
pub mod shield;
pub mod sim;
#[cfg(feature = "torch")]
pub mod train;
