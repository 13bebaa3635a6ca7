//! Layer 4, the ALPHA network: its [`config`] (sizes and the tensor table), the weight
//! [`blob`] that carries it, the [`nn`] layers (one per file, f32 and int8) and the [`model`]
//! assembled from a blob, one decision's forward pass.

pub mod blob;
pub mod config;
pub mod model;
pub mod nn;

pub use blob::Blob;
pub use config::NetConfig;
pub use model::{LstmState, NetOutput, Network, Workspace};
