//! The auxiliary losses that imitation and PPO share: the valid-action loss and the blocking
//! loss (paper, appendix "RL Training").

use tch::{Kind, Reduction, Tensor};

/// Binary cross-entropy of each action logit's sigmoid against the valid-action mask (`valid`,
/// `[B, 5]` bool), the mean over every row and action.
pub fn valid_action_loss(logits: &Tensor, valid: &Tensor) -> Result<Tensor, tch::TchError> {
    logits.f_binary_cross_entropy_with_logits::<Tensor>(&valid.to_kind(Kind::Float), None, None, Reduction::Mean)
}

/// Binary cross-entropy of the blocking logit (`[B]`) against the label (`[B]`, 0 or 1), the
/// mean over the rows whose `mask` is 1 (0 without any).
pub fn blocking_loss(blocking_logits: &Tensor, label: &Tensor, mask: &Tensor) -> Result<Tensor, tch::TchError> {
    let per_row = blocking_logits.f_binary_cross_entropy_with_logits::<Tensor>(label, None, None, Reduction::None)?;
    Ok((per_row * mask).sum(Kind::Float) / mask.sum(Kind::Float).clamp_min(1.0))
}
