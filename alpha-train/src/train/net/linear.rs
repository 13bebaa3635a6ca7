//! Fully connected layers: [`Linear`] (`[out, in]`, as the blob stores every matrix but the
//! embeddings) and [`Embedding`] (stored transposed, `[features, d]`).

use tch::Tensor;

use super::Params;
use crate::train::TrainError;

/// `y = W x + b`, `W` `[out, in]` from `{name}.weight`, `b` from `{name}.bias`.
#[derive(Debug)]
pub(crate) struct Linear {
    weight: Tensor,
    bias: Tensor,
}

impl Linear {
    /// The layer `name` of `params`.
    pub(crate) fn new(params: &Params, name: &str) -> Result<Self, TrainError> {
        Ok(Linear {
            weight: params.get(&format!("{name}.weight"))?,
            bias: params.get(&format!("{name}.bias"))?,
        })
    }

    /// Applies the layer to the last dimension of `x`.
    pub(crate) fn forward(&self, x: &Tensor) -> Tensor {
        x.linear(&self.weight, Some(&self.bias))
    }
}

/// A graph's token embedding `u = Eᵀ x + b`, `E` stored `[features, d]` as in the blob (so
/// `u = x E + b` on row vectors).
#[derive(Debug)]
pub(crate) struct Embedding {
    weight: Tensor,
    bias: Tensor,
}

impl Embedding {
    /// The embedding `{prefix}.embed` of `params`.
    pub(crate) fn new(params: &Params, prefix: &str) -> Result<Self, TrainError> {
        Ok(Embedding {
            weight: params.get(&format!("{prefix}.embed.weight"))?,
            bias: params.get(&format!("{prefix}.embed.bias"))?,
        })
    }

    /// Embeds the tokens `x`, `[B, N, features]` → `[B, N, d]`.
    pub(crate) fn forward(&self, x: &Tensor) -> Tensor {
        x.matmul(&self.weight) + &self.bias
    }
}
