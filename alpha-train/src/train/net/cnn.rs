//! The VGG-like CNN on the local view (`alpha-core`'s `config` module docs, layer 1).

use tch::Tensor;

use super::Params;
use crate::train::TrainError;

/// `conv1 … conv5`: four 3×3 convolutions (padding 1) with a 2×2 max-pool after the second and
/// the fourth, then a 2×2 convolution (no padding) to `1 × 1`; ReLU after every convolution.
/// Kernels are stored as the matrix `[out, in · k · k]` (column `ic·k·k + kr·k + kc`, PyTorch's
/// `[out, in, k, k]` flattened) and viewed as `[out, in, k, k]` here.
#[derive(Debug)]
pub(crate) struct Cnn {
    convs: Vec<(Tensor, Tensor)>,
}

/// Kernel side, padding and whether a max-pool follows, per convolution.
const LAYERS: [(i64, i64, bool); 5] = [(3, 1, false), (3, 1, true), (3, 1, false), (3, 1, true), (2, 0, false)];

impl Cnn {
    /// `cnn.conv1 … cnn.conv5` of `params`.
    pub(crate) fn new(params: &Params) -> Result<Self, TrainError> {
        let convs = (1..=LAYERS.len())
            .map(|i| {
                Ok((
                    params.get(&format!("cnn.conv{i}.weight"))?,
                    params.get(&format!("cnn.conv{i}.bias"))?,
                ))
            })
            .collect::<Result<_, TrainError>>()?;
        Ok(Cnn { convs })
    }

    /// `[B, 4, 9, 9]` views → `[B, cnn_out]` features.
    pub(crate) fn forward(&self, fov: &Tensor) -> Tensor {
        let mut x = fov.shallow_clone();
        for ((weight, bias), (k, pad, pool)) in self.convs.iter().zip(LAYERS) {
            let out = weight.size().first().copied().unwrap_or(0);
            let kernel = weight.view([out, -1, k, k]);
            x = x.conv2d(&kernel, Some(bias), [1, 1], [pad, pad], [1, 1], 1).relu();
            if pool {
                x = x.max_pool2d([2, 2], [2, 2], [0, 0], [1, 1], false);
            }
        }
        x.flatten(1, -1)
    }
}
