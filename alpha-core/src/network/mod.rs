//! Layer 4, the ALPHA network, bottom up: its [`config`] (sizes and switches), the [`nn`]
//! layers (one per file, f32 and int8), the [`weights`] each layer declares (and so the tensor
//! table), the weight [`blob`] that carries them, and the [`model`] assembled from a blob, one
//! decision's forward pass.

pub mod blob;
pub mod config;
pub mod model;
pub mod nn;
pub mod weights;

pub use blob::Blob;
pub use config::{ConfigError, NetConfig};
pub use model::{LstmState, NetOutput, Network, Workspace};
