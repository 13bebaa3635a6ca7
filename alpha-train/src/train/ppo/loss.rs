//! PPO's loss on a minibatch: the paper's five terms (appendix "RL Training") with the clipped
//! value loss of PPO2.
//!
//! `J = α J_π + β J_V + ι H + ζ J_B + η J_valid + κ J_anchor`, where
//! - J_π = −mean(min(r Â, clip(r, 1 − ε, 1 + ε) Â)), r = π(a|o) / π_old(a|o), and Â the
//!   advantages normalised over the minibatch (mean 0, standard deviation 1);
//! - J_V = mean(max((V − G)², (V_old + clip(V − V_old, −ε, ε) − G)²));
//! - H = mean(Σ_a π(a|o) log π(a|o)) over the valid actions: the negative entropy, so that a
//!   positive ι rewards exploration;
//! - J_B and J_valid as in imitation ([`blocking_loss`], [`valid_action_loss`]);
//! - J_anchor = mean(Σ_a π_0(a|o) (log π_0(a|o) − log π(a|o))) over the valid actions: KL(π_0 ‖ π)
//!   to an anchor policy π_0 (the phase's starting weights), our addition to the paper's five
//!   (0 without anchor logits).
//!
//! The log-probabilities are those of the masked softmax over the valid actions
//! ([`masked_log_softmax`]), the distribution the rollouts sampled from; the ratio's are taken at
//! each row's sampling temperature (1, or the unstick draws' temperature: the softmax of
//! logits / T), the entropy's and the anchor's at temperature 1.

use tch::{Kind, Tensor};

use crate::train::auxiliary::{blocking_loss, valid_action_loss};
use crate::train::masked_log_softmax;

/// Guard of the advantages' normalisation (a minibatch of equal advantages).
const NORM_EPS: f64 = 1e-8;

/// The weights of the five terms and the clip range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossWeights {
    /// α, the clipped policy loss.
    pub policy: f64,
    /// β, the value loss.
    pub value: f64,
    /// ι, the negative entropy.
    pub entropy: f64,
    /// ζ, the blocking loss.
    pub blocking: f64,
    /// η, the valid-action loss.
    pub valid: f64,
    /// κ, the KL to the anchor policy.
    pub anchor: f64,
    /// ε, of the ratio and of the value.
    pub clip: f64,
}

/// What the rollout recorded for a minibatch's rows, as tensors (`[B]` each).
#[derive(Debug)]
pub struct PpoTargets {
    /// The action taken, as [`Action::index`](alpha_core::Action::index) (i64).
    pub action: Tensor,
    /// The temperature it was sampled at (f32, positive).
    pub temperature: Tensor,
    /// Its log-probability under the rollout's weights.
    pub old_log_prob: Tensor,
    /// The critic's value under the rollout's weights.
    pub old_value: Tensor,
    /// The GAE advantage (not normalised).
    pub advantage: Tensor,
    /// The return G = advantage + old value.
    pub returns: Tensor,
    /// The blocking label (0 or 1).
    pub blocking: Tensor,
    /// 1 where the row has a blocking label.
    pub blocking_mask: Tensor,
}

/// The loss of a minibatch and its parts.
#[derive(Debug)]
pub struct PpoLoss {
    /// The weighted sum, to differentiate.
    pub total: Tensor,
    /// J_π.
    pub policy: f64,
    /// J_V.
    pub value: f64,
    /// H (the negative entropy; the entropy is −H).
    pub neg_entropy: f64,
    /// J_B.
    pub blocking: f64,
    /// J_valid.
    pub valid: f64,
    /// J_anchor (0 without anchor logits).
    pub anchor: f64,
    /// mean(log π_old − log π) of the taken actions: an estimate of KL(π_old ‖ π).
    pub approx_kl: f64,
    /// Fraction of rows whose ratio lies outside 1 ± ε.
    pub clip_fraction: f64,
}

/// PPO's loss of the network's outputs on a minibatch (`logits` `[B, 5]`, `value` and
/// `blocking_logits` `[B]`, `valid` `[B, 5]` bool) against the rollout's `targets`, and the anchor
/// policy's `anchor_logits` (`[B, 5]`, no gradient) where there is one; see the
/// [module docs](self).
pub fn ppo_loss(
    logits: &Tensor,
    value: &Tensor,
    blocking_logits: &Tensor,
    valid: &Tensor,
    targets: &PpoTargets,
    anchor_logits: Option<&Tensor>,
    weights: &LossWeights,
) -> Result<PpoLoss, tch::TchError> {
    let eps = weights.clip;
    let log_p = masked_log_softmax(logits, valid);
    let sampled_log_p = masked_log_softmax(&(logits / targets.temperature.unsqueeze(1)), valid);
    let new_log_prob = sampled_log_p
        .gather(1, &targets.action.unsqueeze(1), false)
        .squeeze_dim(1);
    let ratio = (&new_log_prob - &targets.old_log_prob).exp();
    let advantage = &targets.advantage - targets.advantage.mean(Kind::Float);
    let advantage = &advantage / (advantage.square().mean(Kind::Float).sqrt() + NORM_EPS);
    let unclipped = &ratio * &advantage;
    let clipped = ratio.clamp(1.0 - eps, 1.0 + eps) * &advantage;
    let policy = -unclipped.minimum(&clipped).mean(Kind::Float);
    let value_clipped = &targets.old_value + (value - &targets.old_value).clamp(-eps, eps);
    let value_loss = (value - &targets.returns)
        .square()
        .maximum(&(value_clipped - &targets.returns).square())
        .mean(Kind::Float);
    // Invalid actions have log π = −∞ and π = 0: their term is 0, and is computed as 0 · 0 so
    // that no 0 · ∞ reaches the gradient.
    let invalid = valid.logical_not();
    let finite_log_p = log_p.masked_fill(&invalid, 0.0);
    let p_log_p = log_p.exp() * &finite_log_p;
    let neg_entropy = p_log_p.sum_dim_intlist(1, false, Kind::Float).mean(Kind::Float);
    let anchor = match anchor_logits {
        Some(anchor_logits) => {
            // π_0 is 0 on the invalid actions, where both logs are set to 0 as in the entropy.
            let log_q = masked_log_softmax(anchor_logits, valid);
            (log_q.exp() * (log_q.masked_fill(&invalid, 0.0) - &finite_log_p))
                .sum_dim_intlist(1, false, Kind::Float)
                .mean(Kind::Float)
        }
        None => Tensor::zeros([], (Kind::Float, logits.device())),
    };
    let blocking = blocking_loss(blocking_logits, &targets.blocking, &targets.blocking_mask)?;
    let valid_loss = valid_action_loss(logits, valid)?;
    let total = &policy * weights.policy
        + &value_loss * weights.value
        + &neg_entropy * weights.entropy
        + &blocking * weights.blocking
        + &valid_loss * weights.valid
        + &anchor * weights.anchor;
    let (approx_kl, clip_fraction) = tch::no_grad(|| {
        let kl = (&targets.old_log_prob - &new_log_prob).mean(Kind::Float);
        let outside = (&ratio - 1.0).abs().gt(eps).to_kind(Kind::Float).mean(Kind::Float);
        (kl, outside)
    });
    Ok(PpoLoss {
        policy: f64::try_from(&policy)?,
        value: f64::try_from(&value_loss)?,
        neg_entropy: f64::try_from(&neg_entropy)?,
        blocking: f64::try_from(&blocking)?,
        valid: f64::try_from(&valid_loss)?,
        anchor: f64::try_from(&anchor)?,
        approx_kl: f64::try_from(&approx_kl)?,
        clip_fraction: f64::try_from(&clip_fraction)?,
        total,
    })
}
