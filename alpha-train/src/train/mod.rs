//! The trainer's side of the network, in tch (libtorch): the mirror of `alpha-core`'s
//! [`NetConfig`](alpha_core::NetConfig), batched, with gradients. Behind the `torch` feature.
//!
//! - [`AlphaNet`] holds every tensor of [`NetConfig::tensors`](alpha_core::NetConfig::tensors)
//!   as a variable of a [`tch::nn::VarStore`] under the blob's dotted name and stored shape (the
//!   graph embeddings transposed, `[features, d]`; convolution kernels as the matrix
//!   `[out, in · kh · kw]`), so that export ([`AlphaNet::to_blob`]) and import
//!   ([`AlphaNet::from_blob`], [`AlphaNet::load_blob`]) are copies through
//!   [`model::f32_blob`](crate::model::f32_blob) and [`model::blob_tensors`](crate::model::blob_tensors).
//! - [`Batch`] is a batch of `alpha-core` [`NetworkInput`](alpha_core::observation::NetworkInput)s,
//!   each graph padded to the batch's longest with a mask of the real tokens: the focusing and
//!   encoder layers attend over real tokens only, as `alpha-core` does.
//! - [`LstmBatch`] is the recurrent state, an input of the forward pass and part of its output.
//! - [`train`] ([`trainer`]) is `alpha train`: behaviour cloning and DAgger rounds
//!   ([`crate::data::dagger`]) with checkpoints, configured
//!   by a [`TrainConfig`] ([`config`]).
//! - [`masked_log_softmax`] and [`greedy_actions`] are the action choice of
//!   [`Robot`](alpha_core::Robot): over the valid actions only.
//!
//! The layers, one per file in `net/`, compute what `alpha-core`'s `nn` layers compute (the same
//! formulas; the summation order differs, so f32 results agree to rounding, which the parity
//! test bounds).

mod adam;
mod auxiliary;
mod batch;
pub mod config;
mod net;
mod policy;
pub mod ppo;
pub mod trainer;

pub use batch::{Batch, LstmBatch};
pub use config::{DaggerSpec, DataSpec, Mode, PpoSpec, TrainConfig, ValidationSpec};
pub use net::{AlphaNet, NetForward};
pub use policy::{greedy_actions, masked_log_softmax};
pub use ppo::{PpoReport, PpoRow, train_ppo};
pub use trainer::{LogRow, TrainOptions, TrainReport, TrainerError, train};

use crate::model::ModelError;

/// What can go wrong building, running, importing or exporting the tch network.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// A blob could not be built or read.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// `alpha-core` refused the network configuration.
    #[error(transparent)]
    Config(#[from] alpha_core::ConfigError),
    /// libtorch failed.
    #[error(transparent)]
    Torch(#[from] tch::TchError),
    /// A batch of no input.
    #[error("an empty batch")]
    EmptyBatch,
    /// An input of a batch is inconsistent (token counts, ego index).
    #[error("input {index} of the batch: {what}")]
    Input {
        /// Its position in the batch.
        index: usize,
        /// What is wrong.
        what: &'static str,
    },
    /// A tensor has another shape than the network needs.
    #[error("{what}: expected shape {expected:?}, got {got:?}")]
    Shape {
        /// Which tensor.
        what: &'static str,
        /// The shape needed.
        expected: Vec<i64>,
        /// The shape given.
        got: Vec<i64>,
    },
    /// A blob's configuration differs from the network's ([`AlphaNet::load_blob`]).
    #[error("the blob's network configuration differs from this network's")]
    ConfigMismatch,
    /// A tensor the layers read is not among the network's variables.
    #[error("tensor {0} is not in the network")]
    MissingTensor(String),
}
