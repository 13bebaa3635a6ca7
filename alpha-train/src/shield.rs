//! The collision shields: what turns the actions a policy proposes into the moves its agents
//! execute, and the simulated radio of alpha-core's decentralized PIBT shield.
//!
//! - [`Shield::None`], the paper's environment: every proposal goes to the simulator, whose
//!   resolver keeps colliding agents in place (no robot can rely on that physically).
//! - [`Shield::Veto`], the robots' own checker: a move into a cell that another agent occupies,
//!   or that a lower-id agent announced, becomes a wait. Safe, but a robot may not follow one
//!   that is leaving, so convoys meeting in a corridor deadlock.
//! - [`Shield::Pibt`], CS-PIBT (Veerapaneni et al., ICAPS 2024): each agent's actions ranked by
//!   its policy ([`alpha_core::ranked_actions`] for a model, shortest-path distances for the
//!   baseline) go through one PIBT step ([`alpha_core::pibt_step`]), which returns
//!   collision-free moves. Robots run the same step by messages ([`exchange`]).

use std::fmt;
use std::str::FromStr;

use alpha_core::{Action, Cell, HostGrid, PibtSlot, Preferences, ShieldNode, ShieldRecord};
use serde::{Deserialize, Serialize};

/// How proposals become moves; see the [module](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shield {
    /// The paper's environment: the simulator's resolver settles conflicts.
    None,
    /// Each robot's own collision checker turns a conflicting move into a wait.
    Veto,
    /// CS-PIBT: one PIBT step over the policy's ranked actions.
    Pibt,
}

impl Shield {
    /// `none`, `veto` or `pibt`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Shield::None => "none",
            Shield::Veto => "veto",
            Shield::Pibt => "pibt",
        }
    }
}

impl fmt::Display for Shield {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Shield {
    type Err = String;

    /// `none`, `veto` or `pibt`.
    fn from_str(s: &str) -> Result<Shield, String> {
        match s {
            "none" => Ok(Shield::None),
            "veto" => Ok(Shield::Veto),
            "pibt" => Ok(Shield::Pibt),
            _ => Err(format!("'{s}' is not a shield: use none, veto or pibt")),
        }
    }
}

/// What one decentralized step cost on the radio.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExchangeCost {
    /// Rounds until every robot was done.
    pub rounds: usize,
    /// Messages broadcast (a robot with nothing new sends none).
    pub messages: usize,
    /// Records those messages held.
    pub records: usize,
}

/// One decentralized PIBT step: robot `i` (id `i`) runs `nodes[i]` from its record, and each
/// round the simulated radio delivers every robot's message to the robots within `radius` cells
/// (Manhattan distance) of it, until every robot is done; then every robot decides. Fills
/// `actions` (the moves of [`alpha_core::pibt_step`] on the same inputs) and returns the cost.
///
/// `nodes` needs one node per robot, `cells` a slot per map cell (shared here: each robot's
/// decision resets the slots it reads). Errors: those of [`ShieldNode::receive`] and
/// [`ShieldNode::decide`], and mismatched lengths.
#[allow(clippy::too_many_arguments)]
pub fn exchange(
    grid: &HostGrid,
    positions: &[Cell],
    preferences: &[Preferences],
    priorities: &[u32],
    radius: u16,
    nodes: &mut [ShieldNode],
    cells: &mut [PibtSlot],
    actions: &mut [Action],
) -> Result<ExchangeCost, alpha_core::Error> {
    let n = positions.len();
    for len in [preferences.len(), priorities.len(), nodes.len(), actions.len()] {
        if len != n {
            return Err(alpha_core::Error::LengthMismatch { agents: n, got: len });
        }
    }
    let mut records = Vec::with_capacity(n);
    for (i, node) in nodes.iter_mut().enumerate() {
        let id = u16::try_from(i).map_err(|_| alpha_core::Error::TooManyAgents {
            agents: n,
            capacity: usize::from(u16::MAX),
        })?;
        let record = ShieldRecord {
            id,
            cell: positions[i],
            priority: priorities[i],
            preferences: preferences[i],
        };
        node.start(record);
        records.push(record);
    }
    let mut cost = ExchangeCost::default();
    let mut sent: Vec<Vec<ShieldRecord>> = vec![Vec::new(); n];
    while !nodes.iter().all(ShieldNode::is_done) {
        cost.rounds += 1;
        for (message, node) in sent.iter_mut().zip(nodes.iter()) {
            message.clear();
            message.extend_from_slice(node.message());
            cost.messages += usize::from(!message.is_empty());
            cost.records += message.len();
        }
        for (i, node) in nodes.iter_mut().enumerate() {
            for (j, message) in sent.iter().enumerate() {
                if j != i && !message.is_empty() && records[j].within(positions[i], radius) {
                    node.receive(message)?;
                }
            }
            node.end_round();
        }
    }
    for (action, node) in actions.iter_mut().zip(nodes.iter_mut()) {
        *action = node.decide(grid, cells)?;
    }
    Ok(cost)
}
