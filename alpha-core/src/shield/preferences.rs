//! Preference lists for the shield: a learned policy's actions ranked by its probabilities
//! (CS-PIBT, Veerapaneni et al., "Improving Learnt Local MAPF Policies with Heuristic Search",
//! ICAPS 2024), plain PIBT's ranking by the distance to the goal, and the order of that
//! ranking's ties.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::shield::pibt::Preferences;
use crate::world::distance_field::distance_at;
use crate::world::grid::{Action, Cell, Grid};
use crate::world::valid_actions::ValidActions;

/// Plain PIBT's preference list on `cell`: the actions of `order` (the caller's tie order, e.g.
/// a random permutation) sorted by the goal distance (`goal_field`, row-major) of the cell each
/// leads to, keeping `order` among equals. A wait ranks by the distance of `cell` itself, a
/// cell cut off from the goal after every reachable one, and the actions outside `valid` last.
/// Used by the shortest-path baseline and by a robot out of patience.
///
/// ```
/// use alpha_core::shield::distance_ranked;
/// use alpha_core::{Action, Cell, HostGrid, distance_field, valid_actions};
///
/// let grid = HostGrid::from_rows(&["..."])?;
/// let (mut field, mut queue) = (vec![0; 3], vec![0; 3]);
/// distance_field(&grid, Cell::new(0, 2), &mut field, &mut queue)?; // the goal
/// let valid = valid_actions(&grid, Cell::new(0, 1), None)?; // wait, left, right
/// let ranked = distance_ranked(&grid, &field, Cell::new(0, 1), valid, Action::ALL)?;
/// assert_eq!(ranked, [Action::Right, Action::Wait, Action::Left, Action::Up, Action::Down]);
/// # Ok::<(), alpha_core::Error>(())
/// ```
///
/// Errors: `cell` off the map.
pub fn distance_ranked<const W: usize>(
    grid: &Grid<W>,
    goal_field: &[u16],
    cell: Cell,
    valid: ValidActions,
    order: Preferences,
) -> Result<Preferences, Error> {
    grid.index(cell)?;
    let mut keyed = [(0u32, 0usize, Action::Wait); 5];
    for (rank, (slot, action)) in keyed.iter_mut().zip(order).enumerate() {
        let distance = match action.apply(cell).filter(|_| valid.is_valid(action)) {
            Some(target) => u32::from(distance_at(grid, goal_field, target)),
            None => u32::MAX,
        };
        *slot = (distance, rank, action);
    }
    keyed.sort_unstable_by_key(|(distance, rank, _)| (*distance, *rank));
    let mut ranked = order;
    for (slot, (.., action)) in ranked.iter_mut().zip(keyed) {
        *slot = action;
    }
    Ok(ranked)
}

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

/// How a ranking by distance ([`distance_ranked`]) orders the actions whose cells lie equally
/// far from the goal. Serialised as `"random"` or `"free"` (the host's settings name it so).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ties {
    /// In a random order, as plain PIBT breaks them.
    #[default]
    Random,
    /// The moves into a cell no other robot stands on first, then the moves into a cell one
    /// stands on, in a random order within each ([`free_first`]). Under a PIBT shield a robot
    /// then pushes another (priority inheritance moves the one standing there) only where no
    /// free cell brings it as close, and a pushed robot steps into a free cell before it pushes
    /// a third.
    Free,
}

/// `order` with the moves from `cell` into a cell that `occupied` says another robot stands on
/// after the other actions, keeping `order` within each part: given to [`distance_ranked`] as
/// the tie order, equal distances rank the free cells first ([`Ties::Free`]). Waiting keeps the
/// robot on `cell`, so it counts as free; a move off the map counts as free too (the ranking
/// puts it last anyway).
///
/// ```
/// use alpha_core::shield::free_first;
/// use alpha_core::{Action, Cell};
///
/// let occupied = |c: Cell| c == Cell::new(0, 1); // a robot stands above (1, 1)
/// let order = [Action::Up, Action::Right, Action::Wait, Action::Down, Action::Left];
/// let tied = free_first(order, Cell::new(1, 1), occupied);
/// assert_eq!(tied, [Action::Right, Action::Wait, Action::Down, Action::Left, Action::Up]);
/// ```
pub fn free_first(order: Preferences, cell: Cell, occupied: impl Fn(Cell) -> bool) -> Preferences {
    let taken = |action: &&Action| {
        action
            .apply(cell)
            .is_some_and(|target| target != cell && occupied(target))
    };
    let free = order.iter().filter(|a| !taken(a));
    let mut tied = order;
    for (slot, action) in tied.iter_mut().zip(free.chain(order.iter().filter(|a| taken(a)))) {
        *slot = *action;
    }
    tied
}
