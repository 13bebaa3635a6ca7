//! The action choice of [`Robot`](alpha_core::Robot) on batched logits: only valid actions count.

use tch::{Kind, Tensor};

/// Log-probabilities of the softmax over the valid actions (`valid`, `[B, 5]` bool): invalid
/// actions get `−∞` (probability 0), the valid ones the log-softmax of their logits alone, the
/// distribution a sampling [`Robot`](alpha_core::Robot) draws from. Wait is always valid, so no
/// row is all `−∞`.
pub fn masked_log_softmax(logits: &Tensor, valid: &Tensor) -> Tensor {
    logits
        .masked_fill(&valid.logical_not(), f64::NEG_INFINITY)
        .log_softmax(-1, Kind::Float)
}

/// The greedy action of each row, as [`Action::index`](alpha_core::Action::index) (`[B]` i64):
/// the valid action with the highest logit, the lowest index on a tie, as
/// [`ActionChoice::Greedy`](alpha_core::robot::ActionChoice::Greedy) chooses.
pub fn greedy_actions(logits: &Tensor, valid: &Tensor) -> Tensor {
    // `argmax` returns the first of equal maxima.
    logits
        .masked_fill(&valid.logical_not(), f64::NEG_INFINITY)
        .argmax(-1, false)
}
