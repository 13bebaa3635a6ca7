//! The LSTM cell, PyTorch's gate layout (input, forget, cell, output) and one bias.

use tch::Tensor;

use super::Params;
use crate::train::TrainError;

/// `lstm.w_ih` `[4H, in]`, `lstm.w_hh` `[4H, H]`, `lstm.bias` `4H`.
#[derive(Debug)]
pub(crate) struct LstmCell {
    w_ih: Tensor,
    w_hh: Tensor,
    bias: Tensor,
}

impl LstmCell {
    /// The cell `name` of `params`.
    pub(crate) fn new(params: &Params, name: &str) -> Result<Self, TrainError> {
        Ok(LstmCell {
            w_ih: params.get(&format!("{name}.w_ih"))?,
            w_hh: params.get(&format!("{name}.w_hh"))?,
            bias: params.get(&format!("{name}.bias"))?,
        })
    }

    /// One step from the state `(h, c)` (each `[B, H]`) on `x` (`[B, in]`): the new `(h', c')`,
    /// `c' = σ(f)·c + σ(i)·tanh(g)`, `h' = σ(o)·tanh(c')`.
    pub(crate) fn forward(&self, x: &Tensor, h: &Tensor, c: &Tensor) -> (Tensor, Tensor) {
        let gates = x.linear(&self.w_ih, Some(&self.bias)) + h.linear::<&Tensor>(&self.w_hh, None);
        let parts = gates.chunk(4, -1);
        let [i, f, g, o] = [0, 1, 2, 3].map(|k| parts[k].shallow_clone());
        let c_new = f.sigmoid() * c + i.sigmoid() * g.tanh();
        let h_new = o.sigmoid() * c_new.tanh();
        (h_new, c_new)
    }
}
