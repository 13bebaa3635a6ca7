//! Layer 5, the shield: turns every agent's ranked actions into a collision-free joint move.
//!
//! A learned policy proposes moves that collide. Where the world's
//! [`resolve_joint_move`](crate::resolve_joint_move) keeps colliding agents in place (the paper's
//! environment), the shield plans the joint move so that no collision arises: [`pibt_step`] is one
//! step of PIBT (priority inheritance with backtracking, Okumura et al., IJCAI 2019) over the
//! agents' preference lists, and [`update_priorities`] is PIBT's priority rule (with
//! [`start_priorities`], its tie-break: by index or [`PriorityTieBreak::StartDistance`]).
//! [`ranked_actions`] makes a learned policy's preference list from its probabilities (CS-PIBT),
//! and [`distributed`] runs the same step as a message exchange between neighbouring robots
//! ([`ShieldNode`]). [`escape`] plans a short joint way out for a group of agents that the
//! one-step shield leaves stuck, and [`escape_exchange`] lets the robots plan those escapes
//! by messages ([`EscapeNode`]). Depends only on [`world`](crate::world).

pub mod distributed;
pub mod escape;
pub mod escape_exchange;
pub mod pibt;
pub mod preferences;

pub use distributed::{MIN_RADIUS, ShieldNode, ShieldRecord};
pub use escape::{EscapeOutcome, EscapePlan, EscapeRequest, EscapeScratch, HOST_SEARCH_SLOTS, SearchSlot, plan_escape};
pub use escape_exchange::{EscapeClaim, EscapeMessage, EscapeNode, EscapeRecord, EscapeRole};
pub use pibt::{
    FirmwarePibtScratch, HostPibtScratch, PRIORITY_STEP, PibtScratch, PibtSlot, Preferences, PriorityTieBreak,
    pibt_step, start_priorities, update_priorities,
};
pub use preferences::{Ties, distance_ranked, free_first, ranked_actions};
