//! A learned policy's preference list for the shield (CS-PIBT, Veerapaneni et al., "Improving
//! Learnt Local MAPF Policies with Heuristic Search", ICAPS 2024): its actions ranked by the
//! policy's probabilities.

use crate::shield::pibt::Preferences;
use crate::world::grid::Action;
use crate::world::valid_actions::ValidActions;

/// The preference list of a policy that chose `first` from the masked softmax of `logits` over
/// the `valid` actions: `first`, then the other valid actions by decreasing probability (the
/// softmax is monotone, so by decreasing logit; ties and NaN logits by action index), then the
/// invalid actions in index order.
///
/// With greedy actions `first` is the most likely valid action, so the list is the order of the
/// probabilities; with sampled actions only the first choice is random (our reading of CS-PIBT's
/// sampled ordering: the policy's own draw leads, the shield's fallbacks are the most likely
/// alternatives). A `first` outside `valid` still leads.
///
/// ```
/// use alpha_core::shield::ranked_actions;
/// use alpha_core::{Action, HostGrid, valid_actions};
///
/// let grid = HostGrid::from_rows(&["..."])?;
/// let valid = valid_actions(&grid, alpha_core::Cell::new(0, 1), None)?; // wait, left, right
/// let logits = [0.0, 9.0, 9.0, 1.0, 2.0]; // wait, up, down, left, right
/// let ranked = ranked_actions(Action::Left, &logits, valid);
/// assert_eq!(ranked, [Action::Left, Action::Right, Action::Wait, Action::Up, Action::Down]);
/// # Ok::<(), alpha_core::Error>(())
/// ```
pub fn ranked_actions(first: Action, logits: &[f32; 5], valid: ValidActions) -> Preferences {
    let mut ranked = Action::ALL;
    let key = |a: &Action| {
        let logit = logits.get(a.index()).copied().unwrap_or(f32::NAN);
        let logit = if logit.is_nan() { f32::NEG_INFINITY } else { logit };
        (*a != first, !valid.is_valid(*a), logit, a.index())
    };
    ranked.sort_unstable_by(|a, b| {
        let (ka, kb) = (key(a), key(b));
        (ka.0, ka.1)
            .cmp(&(kb.0, kb.1))
            .then(kb.2.total_cmp(&ka.2))
            .then(ka.3.cmp(&kb.3))
    });
    ranked
}
