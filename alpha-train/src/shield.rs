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

use alpha_core::{
    Action, Cell, HostGrid, HostPibtScratch, PibtSlot, Preferences, ShieldNode, ShieldRecord, pibt_step,
    update_priorities,
};
use serde::{Deserialize, Serialize};

/// The centralized PIBT shield of a team across the steps of an episode: each agent's ranked
/// actions ([`PibtShield::preferences_mut`]) go through one [`pibt_step`] with PIBT's priorities,
/// which [`update_priorities`] then moves on to the cells the agents step to (every priority
/// starts at 0). The one host form of the step, for plain PIBT, the model policy and PPO's
/// rollouts.
#[derive(Debug, Clone)]
pub struct PibtShield {
    priorities: Vec<u32>,
    preferences: Vec<Preferences>,
    next: Vec<Cell>,
    cells: Vec<PibtSlot>,
    scratch: Box<HostPibtScratch>,
}

impl PibtShield {
    /// A shield for `agents` agents on a map of `cells` cells.
    pub fn new(agents: usize, cells: usize) -> Self {
        PibtShield {
            priorities: vec![0; agents],
            preferences: vec![Action::ALL; agents],
            next: vec![Cell::new(0, 0); agents],
            cells: vec![PibtSlot::EMPTY; cells],
            scratch: Box::new(HostPibtScratch::new()),
        }
    }

    /// Each agent's ranked actions for the next [`PibtShield::step`].
    pub fn preferences_mut(&mut self) -> &mut [Preferences] {
        &mut self.preferences
    }

    /// The agents' PIBT priorities after the last step (see [`pibt_step`] for the order).
    pub fn priorities(&self) -> &[u32] {
        &self.priorities
    }

    /// Every priority back to 0, for a new episode.
    pub fn reset(&mut self) {
        self.priorities.fill(0);
    }

    /// One PIBT step of the agents on `positions` (goals `goals`) over their preferences: writes
    /// the collision-free moves into `actions` and updates the priorities.
    ///
    /// Errors: alpha-core's, for lengths that differ from the team's or a map larger than the
    /// shield's cells.
    pub fn step(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        actions: &mut [Action],
    ) -> Result<(), alpha_core::Error> {
        pibt_step(
            grid,
            positions,
            &self.preferences,
            &self.priorities,
            &mut self.cells,
            &mut self.scratch,
            actions,
        )?;
        for ((next, cell), action) in self.next.iter_mut().zip(positions).zip(actions.iter()) {
            *next = grid.step(*cell, *action).unwrap_or(*cell);
        }
        update_priorities(&self.next, goals, &mut self.priorities)
    }
}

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
