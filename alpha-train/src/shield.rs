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
//!
//! Under [`Shield::Pibt`] a [`PibtShield`] can also plan escapes ([`EscapeSettings`],
//! [`PibtShield::with_escape`]): an agent that has not come closer to its goal for a while, or
//! that has stood still off its goal for a while (a frozen deadlock), or whose moves repeat
//! themselves off its goal (a livelock), gets a short joint plan
//! for itself and the agents around it ([`alpha_core::plan_escape`]), which they follow with
//! the highest PIBT priority. The shield plans them one stuck agent after the
//! other, or, with [`PibtShield::with_escape_exchange`], as the robots do: by the messages of
//! [`alpha_core::EscapeNode`] over a simulated radio, with the same plans.

use std::collections::VecDeque;
use std::fmt;
use std::str::FromStr;

use alpha_core::{
    Action, Cell, EscapeMessage, EscapeNode, EscapeOutcome, EscapePlan, EscapeRecord, EscapeRequest, EscapeRole,
    EscapeScratch, HOST_SEARCH_SLOTS, HostGrid, HostPibtScratch, PibtSlot, Preferences, PriorityTieBreak, SearchSlot,
    ShieldNode, ShieldRecord, UNREACHABLE, pibt_step, plan_escape, start_priorities, update_priorities,
};
use serde::{Deserialize, Serialize};

use crate::policy::GoalFields;

/// The centralized PIBT shield of a team across the steps of an episode: each agent's ranked
/// actions ([`PibtShield::preferences_mut`]) go through one [`pibt_step`] with PIBT's priorities,
/// which [`update_priorities`] then moves on to the cells the agents step to (every priority
/// starts at its tie-break, [`PibtShield::with_tie_break`]). The one host form of the step, for
/// plain PIBT, the model policy and PPO's rollouts.
#[derive(Debug, Clone)]
pub struct PibtShield {
    priorities: Vec<u32>,
    preferences: Vec<Preferences>,
    next: Vec<Cell>,
    cells: Vec<PibtSlot>,
    scratch: Box<HostPibtScratch>,
    escape: Option<Escapes>,
    order: Vec<u32>,
    tie_break: PriorityTieBreak,
    /// Whether this episode's first step set the priorities ([`start_priorities`]).
    started: bool,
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
            escape: None,
            order: vec![0; agents],
            tie_break: PriorityTieBreak::Index,
            started: false,
        }
    }

    /// The same shield ordering agents of equal priority by `tie_break`
    /// ([`PriorityTieBreak::StartDistance`]: the agent whose goal is farther at the episode's
    /// first step goes first, as LaCAM orders them; by index by default, as plain PIBT).
    pub fn with_tie_break(mut self, tie_break: PriorityTieBreak) -> Self {
        self.tie_break = tie_break;
        self
    }

    /// The same shield planning escapes for the agents of `goals` on `grid` (one goal field an
    /// agent, computed here). Errors: a goal off the map or on an obstacle.
    pub fn with_escape(
        mut self,
        grid: &HostGrid,
        goals: &[Cell],
        settings: EscapeSettings,
    ) -> Result<Self, alpha_core::Error> {
        self.escape = Some(Escapes::new(grid, goals, settings)?);
        Ok(self)
    }

    /// The same shield with its escapes planned as the robots plan them: by the message
    /// exchange of [`alpha_core::EscapeNode`] over a simulated radio, instead of one search
    /// after the other here. The plans are the same; [`escape_exchange_cost`](Self::escape_exchange_cost)
    /// counts what the radio carried. Without escapes it changes nothing.
    pub fn with_escape_exchange(mut self) -> Self {
        if let Some(escape) = &mut self.escape {
            escape.radio = Some(EscapeRadio::new(escape.busy.len()));
        }
        self
    }

    /// What the escapes did so far this episode (`None` without escapes).
    pub fn escape_stats(&self) -> Option<EscapeStats> {
        self.escape.as_ref().map(|e| e.stats)
    }

    /// What the escape exchange carried so far this episode (`None` unless the escapes are
    /// planned by messages).
    pub fn escape_exchange_cost(&self) -> Option<EscapeExchangeCost> {
        self.escape.as_ref().and_then(|e| e.radio.as_ref()).map(|r| r.cost)
    }

    /// Each agent's ranked actions for the next [`PibtShield::step`].
    pub fn preferences_mut(&mut self) -> &mut [Preferences] {
        &mut self.preferences
    }

    /// The agents' PIBT priorities after the last step (see [`pibt_step`] for the order).
    pub fn priorities(&self) -> &[u32] {
        &self.priorities
    }

    /// Every priority back to its start, for a new episode (set again at its first step).
    pub fn reset(&mut self) {
        self.priorities.fill(0);
        self.started = false;
        if let Some(escape) = &mut self.escape {
            escape.reset();
        }
    }

    /// One PIBT step of the agents on `positions` (goals `goals`) over their preferences: writes
    /// the collision-free moves into `actions` and updates the priorities. The first step of an
    /// episode sets the priorities' tie-breaks from `positions`, the agents' starts.
    ///
    /// Errors: alpha-core's, for lengths that differ from the team's, a map larger than the
    /// shield's cells, or a goal off the map or on an obstacle.
    pub fn step(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        actions: &mut [Action],
    ) -> Result<(), alpha_core::Error> {
        if !self.started {
            let distances = match self.tie_break {
                PriorityTieBreak::Index => vec![0; goals.len()],
                PriorityTieBreak::StartDistance => GoalFields::new(grid, goals)?.path_lengths(grid, positions),
            };
            start_priorities(self.tie_break, &distances, &mut self.priorities)?;
            self.started = true;
        }
        let order = match &mut self.escape {
            Some(escape) => {
                escape.prepare(grid, positions, goals, &mut self.preferences)?;
                escape.order(&self.priorities, &mut self.order);
                &self.order
            }
            None => &self.priorities,
        };
        pibt_step(
            grid,
            positions,
            &self.preferences,
            order,
            &mut self.cells,
            &mut self.scratch,
            actions,
        )?;
        for ((next, cell), action) in self.next.iter_mut().zip(positions).zip(actions.iter()) {
            *next = grid.step(*cell, *action).unwrap_or(*cell);
        }
        if let Some(escape) = &mut self.escape {
            escape.advance(grid, positions, &self.next);
        }
        update_priorities(&self.next, goals, &mut self.priorities)
    }
}

/// When an agent counts as stuck, and how far around it an escape plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct EscapeSettings {
    /// Steps an agent off its goal may go without coming closer to it than ever before before
    /// it is stuck. The count goes on across short visits to the goal (an agent pushed on and off
    /// its goal by a neighbour it keeps meeting is stuck too) and starts again once the agent
    /// has stood on its goal for as many steps.
    pub after: u16,
    /// How far the window the escape plans in reaches from the stuck agent, in steps (at most
    /// [`alpha_core::shield::escape::MAX_ESCAPE_RADIUS`]).
    pub radius: u16,
    /// Steps an agent off its goal may stand on one cell in a row before it is stuck, however
    /// recently it came closer: a deadlock (two robots in a dead end in the wrong order, each
    /// waiting for the other) stays frozen under PIBT, where a team that keeps moving may free
    /// itself. 0: only `after` counts. A settings file without the field means 0, as files
    /// written before it existed ran; the command lines' default is [`DEFAULT_ESCAPE_STILL`].
    #[serde(default)]
    pub still: u16,
    /// The longest period of a livelock, in steps: an agent off its goal whose cells over the
    /// last max(2p, `period`) steps repeat with a period p from 2 to `period`, and that moved
    /// within the period, is stuck. Two robots pushing each other back and forth along a
    /// corridor, each reaching its goal in turn and pushed off it again, come closer to their
    /// goals on every lap, so `after` never sees them, and PIBT repeats itself there forever.
    /// Each agent keeps its last 2 × `period` cells. 0: off. A settings file without the field
    /// means 0, as files written before it existed ran; the command lines' default is
    /// [`DEFAULT_ESCAPE_PERIOD`].
    #[serde(default)]
    pub period: u16,
}

/// The escape window's radius when none is given, in steps: room for the way round a loop of
/// 48 cells.
pub const DEFAULT_ESCAPE_RADIUS: u16 = 24;

/// Steps an agent may stand still off its goal before it is stuck when none is given
/// ([`EscapeSettings::still`]): on `paper-room` it keeps plain PIBT's sum of costs within
/// 0.3 % of its sum without the trigger, where 16 cost up to 1.2 % and 8 up to 6 %, and it
/// frees the learned policy's frozen dead ends up to 200 steps sooner (README, "Escapes").
pub const DEFAULT_ESCAPE_STILL: u16 = 32;

/// The longest livelock period when none is given ([`EscapeSettings::period`]): on
/// `paper-room` it moves plain PIBT's sum of costs by at most 0.3 % and brings the learned
/// policy's side-20 livelocks to an end about a hundred steps sooner (README, "Escapes").
pub const DEFAULT_ESCAPE_PERIOD: u16 = 32;

/// The longest livelock period a setting may ask for ([`EscapeSettings::period`]): a trail of
/// 2 × 256 cells an agent, and up to 256 × 512 comparisons an agent and step in the worst case.
pub const MAX_ESCAPE_PERIOD: u16 = 256;

/// Most doublings of the wait before a stuck agent is searched for again: after four searches
/// without a plan it waits 16 × [`EscapeSettings::after`] steps between searches.
const MAX_BACKOFF: u8 = 4;

/// What a shield's escapes did in one episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EscapeStats {
    /// Plans made.
    pub planned: usize,
    /// Plans carried out to their end.
    pub finished: usize,
    /// Plans given up because a member could not make its planned move.
    pub broken: usize,
    /// Stuck agents for which no plan was found (no solution in the window, or out of memory).
    pub unplanned: usize,
    /// Plan steps the members followed, summed over plans.
    pub steps: usize,
}

impl fmt::Display for EscapeStats {
    /// The counts in words, as `alpha sim` prints them and `alpha eval` notes them.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} planned, {} carried out, {} broken off, {} stuck agents without a plan, {} plan steps",
            self.planned, self.finished, self.broken, self.unplanned, self.steps
        )
    }
}

impl std::ops::AddAssign for EscapeStats {
    fn add_assign(&mut self, other: EscapeStats) {
        self.planned += other.planned;
        self.finished += other.finished;
        self.broken += other.broken;
        self.unplanned += other.unplanned;
        self.steps += other.steps;
    }
}

/// The escape state of a team: progress, the plans under way and the search's memory.
#[derive(Debug, Clone)]
struct Escapes {
    settings: EscapeSettings,
    fields: GoalFields,
    /// Smallest goal distance since the episode began.
    best: Vec<u16>,
    /// Steps off the goal since `best` last fell (see [`EscapeSettings::after`]).
    stalled: Vec<u16>,
    /// Steps the agent has stood on its goal in a row.
    settled: Vec<u16>,
    /// Steps the agent has stood off its goal on one cell in a row (see [`EscapeSettings::still`]).
    standing: Vec<u16>,
    /// The agent's last cells, oldest first, at most 2 × [`EscapeSettings::period`]; emptied
    /// while it is a member of a plan. It repeats itself in a livelock
    /// ([`EscapeSettings::period`]).
    trail: Vec<VecDeque<Cell>>,
    /// Steps before a stuck agent without a plan is searched for again.
    cooldown: Vec<u16>,
    /// Searches in a row that found no plan for the agent since it last came closer: each one
    /// doubles the wait before the next (up to [`MAX_BACKOFF`] doublings).
    failures: Vec<u8>,
    /// Members of a plan under way.
    busy: Vec<bool>,
    active: Vec<ActiveEscape>,
    scratch: Box<EscapeScratch>,
    /// The robots' exchange, when the escapes are planned by messages
    /// ([`PibtShield::with_escape_exchange`]) instead of in turn here.
    radio: Option<EscapeRadio>,
    /// The search's memory, [`HOST_SEARCH_SLOTS`] slots on the heap.
    memory: Vec<SearchSlot>,
    plan: Box<EscapePlan>,
    step: u64,
    stats: EscapeStats,
}

/// A plan under way and the next step to make.
#[derive(Debug, Clone)]
struct ActiveEscape {
    plan: Box<EscapePlan>,
    step: usize,
}

impl Escapes {
    fn new(grid: &HostGrid, goals: &[Cell], settings: EscapeSettings) -> Result<Self, alpha_core::Error> {
        let n = goals.len();
        Ok(Escapes {
            settings,
            fields: GoalFields::new(grid, goals)?,
            best: vec![UNREACHABLE; n],
            stalled: vec![0; n],
            settled: vec![0; n],
            standing: vec![0; n],
            trail: vec![VecDeque::with_capacity(2 * usize::from(settings.period)); n],
            cooldown: vec![0; n],
            failures: vec![0; n],
            busy: vec![false; n],
            active: Vec::new(),
            scratch: Box::new(EscapeScratch::new()),
            radio: None,
            memory: vec![SearchSlot::EMPTY; HOST_SEARCH_SLOTS],
            plan: Box::new(EscapePlan::new()),
            step: 0,
            stats: EscapeStats::default(),
        })
    }

    fn reset(&mut self) {
        self.best.fill(UNREACHABLE);
        self.stalled.fill(0);
        self.settled.fill(0);
        self.standing.fill(0);
        self.trail.iter_mut().for_each(VecDeque::clear);
        self.cooldown.fill(0);
        self.failures.fill(0);
        self.busy.fill(false);
        self.active.clear();
        self.step = 0;
        self.stats = EscapeStats::default();
        if let Some(radio) = &mut self.radio {
            radio.cost = EscapeExchangeCost::default();
        }
    }

    /// Before a step: plans for the agents that are stuck (most stalled first), and gives every
    /// member of a plan its planned move as its only choice.
    fn prepare(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        preferences: &mut [Preferences],
    ) -> Result<(), alpha_core::Error> {
        let n = self.busy.len();
        for len in [positions.len(), goals.len(), preferences.len()] {
            if len != n {
                return Err(alpha_core::Error::LengthMismatch { agents: n, got: len });
            }
        }
        let mut stuck: Vec<usize> = (0..n)
            .filter(|&i| {
                !self.busy[i]
                    && self.cooldown[i] == 0
                    && positions[i] != goals[i]
                    && (self.stalled[i] >= self.settings.after
                        || (self.settings.still > 0 && self.standing[i] >= self.settings.still)
                        || repeats(&self.trail[i], usize::from(self.settings.period)))
            })
            .collect();
        stuck.sort_by_key(|&i| (std::cmp::Reverse(self.stalled[i]), i));
        if self.radio.is_some() {
            self.search_by_messages(grid, positions, goals, &stuck)?;
        } else {
            self.search_in_turn(grid, positions, goals, &stuck)?;
        }

        for active in &self.active {
            let moves = active.plan.moves(active.step).unwrap_or(&[]);
            for (&m, &action) in active.plan.members().iter().zip(moves) {
                preferences[usize::from(m)] = [action, Action::Wait, Action::Wait, Action::Wait, Action::Wait];
            }
        }
        Ok(())
    }

    /// The centralized searches: one for each `stuck` agent (ranked) that no plan before it
    /// made busy.
    fn search_in_turn(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        stuck: &[usize],
    ) -> Result<(), alpha_core::Error> {
        for &agent in stuck {
            if self.busy[agent] {
                continue;
            }
            let request = EscapeRequest {
                positions,
                goals,
                busy: &self.busy,
                stuck: agent,
                stuck_field: self.fields.field(agent).unwrap_or(&[]),
                radius: self.settings.radius,
                seed: search_seed(self.step, agent),
            };
            let outcome = plan_escape(grid, &request, &mut self.scratch, &mut self.memory, &mut self.plan)?;
            let plan = (outcome == EscapeOutcome::Planned).then(|| self.plan.clone());
            self.register(agent, plan);
        }
        Ok(())
    }

    /// The same searches as the robots make them: one exchange of [`EscapeNode`]s, each
    /// broadcast carried to the robots that [`EscapeNode::hears`]. Does nothing without the
    /// radio or without a stuck agent.
    fn search_by_messages(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        goals: &[Cell],
        stuck: &[usize],
    ) -> Result<(), alpha_core::Error> {
        let radius = self.settings.radius;
        let Some(radio) = self.radio.as_mut().filter(|_| !stuck.is_empty()) else {
            return Ok(());
        };
        for (i, node) in radio.nodes.iter_mut().enumerate() {
            let record = EscapeRecord {
                id: agent_id(i, positions.len())?,
                cell: positions[i],
                goal: goals[i],
                busy: self.busy[i],
            };
            node.start(record, radius, stuck.contains(&i).then(|| self.stalled[i]));
        }
        let mut rounds = 0;
        let mut sent: Vec<(usize, EscapeMessage)> = Vec::new();
        while !radio.nodes.iter().all(EscapeNode::is_done) {
            rounds += 1;
            sent.clear();
            sent.extend(
                radio
                    .nodes
                    .iter()
                    .enumerate()
                    .filter_map(|(i, node)| node.message().map(|m| (i, m))),
            );
            radio.cost.messages += sent.len();
            for (i, node) in radio.nodes.iter_mut().enumerate() {
                for (from, message) in &sent {
                    if *from != i && EscapeNode::hears(positions[*from], positions[i], radius) {
                        node.receive(message)?;
                    }
                }
                let field = self.fields.field(i).unwrap_or(&[]);
                node.end_round(
                    grid,
                    field,
                    search_seed(self.step, i),
                    &mut self.scratch,
                    &mut self.memory,
                )?;
            }
        }
        radio.cost.exchanges += 1;
        radio.cost.rounds += rounds;
        radio.cost.max_rounds = radio.cost.max_rounds.max(rounds);
        // The searches made (in rank order): a claimant that planned, or that found nothing.
        let searches: Vec<(usize, Option<Box<EscapePlan>>)> = stuck
            .iter()
            .filter_map(|&agent| {
                let node = &radio.nodes[agent];
                match node.role() {
                    EscapeRole::Member { leader } if usize::from(leader) == agent => {
                        Some((agent, Some(Box::new(node.plan().clone()))))
                    }
                    _ if node.searched_in_vain() => Some((agent, None)),
                    _ => None,
                }
            })
            .collect();
        for (agent, plan) in searches {
            self.register(agent, plan);
        }
        Ok(())
    }

    /// Takes in the result of `agent`'s search: its plan (members busy, the plan under way) or
    /// none (the agent waits before its next search, twice as long as the last time).
    fn register(&mut self, agent: usize, plan: Option<Box<EscapePlan>>) {
        match plan {
            Some(plan) => {
                for &m in plan.members() {
                    self.busy[usize::from(m)] = true;
                }
                self.active.push(ActiveEscape { plan, step: 0 });
                self.stats.planned += 1;
            }
            None => {
                let doublings = self.failures[agent].min(MAX_BACKOFF);
                self.cooldown[agent] = self.settings.after.saturating_mul(1 << doublings);
                self.failures[agent] = self.failures[agent].saturating_add(1);
                self.stats.unplanned += 1;
            }
        }
    }

    /// The priorities the PIBT step orders the agents by: PIBT's own, and the highest for the
    /// members of a plan.
    fn order(&self, priorities: &[u32], order: &mut [u32]) {
        order.copy_from_slice(priorities);
        for (slot, busy) in order.iter_mut().zip(&self.busy) {
            if *busy {
                *slot = u32::MAX;
            }
        }
    }

    /// After a step from `positions` to `next`: updates each agent's progress, moves every plan
    /// on, and ends the plans that are done or broken (a member did not make its planned move).
    fn advance(&mut self, grid: &HostGrid, positions: &[Cell], next: &[Cell]) {
        for (agent, cell) in next.iter().enumerate() {
            let distance = self.fields.distance(grid, agent, *cell);
            if distance == 0 {
                self.settled[agent] = self.settled[agent].saturating_add(1);
                if self.settled[agent] >= self.settings.after {
                    self.stalled[agent] = 0;
                    self.failures[agent] = 0;
                }
            } else {
                self.settled[agent] = 0;
            }
            if distance < self.best[agent] {
                self.best[agent] = distance;
                self.stalled[agent] = 0;
                self.failures[agent] = 0;
            } else if distance > 0 && !self.busy[agent] {
                self.stalled[agent] = self.stalled[agent].saturating_add(1);
            }
            if distance > 0 && !self.busy[agent] && positions.get(agent) == Some(cell) {
                self.standing[agent] = self.standing[agent].saturating_add(1);
            } else {
                self.standing[agent] = 0;
            }
            self.cooldown[agent] = self.cooldown[agent].saturating_sub(1);
            let period = usize::from(self.settings.period);
            let trail = &mut self.trail[agent];
            if period == 0 || self.busy[agent] {
                trail.clear();
            } else {
                if trail.len() == 2 * period {
                    trail.pop_front();
                }
                trail.push_back(*cell);
            }
        }
        let (busy, stalled, failures, stats) = (&mut self.busy, &mut self.stalled, &mut self.failures, &mut self.stats);
        self.active.retain_mut(|active| {
            let members = active.plan.members().iter().map(|&m| usize::from(m));
            let moves = active.plan.moves(active.step).unwrap_or(&[]);
            let broken = members.clone().zip(moves).any(|(m, &action)| {
                let planned = grid.step(positions[m], action).unwrap_or(positions[m]);
                next.get(m) != Some(&planned)
            });
            active.step += 1;
            stats.steps += 1;
            let done = active.step >= active.plan.steps();
            if !(broken || done) {
                return true;
            }
            for m in members {
                busy[m] = false;
                if done {
                    stalled[m] = 0;
                    failures[m] = 0;
                }
            }
            if broken {
                stats.broken += 1;
            } else {
                stats.finished += 1;
            }
            false
        });
        self.step += 1;
    }
}

/// Whether the last max(2p, `longest`) cells of `trail` (oldest first) repeat with a period p
/// from 2 to `longest`, and the agent moved within the period: a livelock
/// ([`EscapeSettings::period`]). Cost: for each period, comparisons until the first mismatch,
/// usually one; at most `longest` × 2 `longest`.
fn repeats(trail: &VecDeque<Cell>, longest: usize) -> bool {
    let len = trail.len();
    let back = |k: usize| trail.get(len - 1 - k);
    (2..=longest).any(|p| {
        let span = (2 * p).max(longest);
        span <= len && (0..span - p).all(|k| back(k) == back(k + p)) && (1..p).any(|k| back(k) != back(0))
    })
}

/// The seed of the search for stuck agent `agent` at step `step`.
fn search_seed(step: u64, agent: usize) -> u64 {
    step.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ agent as u64
}

/// What the escape exchange carried in one episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EscapeExchangeCost {
    /// Steps in which some robot was stuck and the exchange ran.
    pub exchanges: usize,
    /// Rounds over those steps.
    pub rounds: usize,
    /// The most rounds in one step.
    pub max_rounds: usize,
    /// Messages broadcast.
    pub messages: usize,
}

/// The robots' escape exchange, simulated: one [`EscapeNode`] a robot, and what the radio
/// carried (see [`Escapes::search_by_messages`]).
#[derive(Debug, Clone)]
struct EscapeRadio {
    nodes: Vec<EscapeNode>,
    cost: EscapeExchangeCost,
}

impl EscapeRadio {
    fn new(agents: usize) -> Self {
        EscapeRadio {
            nodes: vec![EscapeNode::new(); agents],
            cost: EscapeExchangeCost::default(),
        }
    }
}

/// Agent index `i` of a team of `agents` as a robot id.
fn agent_id(i: usize, agents: usize) -> Result<u16, alpha_core::Error> {
    u16::try_from(i).map_err(|_| alpha_core::Error::TooManyAgents {
        agents,
        capacity: usize::from(u16::MAX),
    })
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
        let id = agent_id(i, n)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A trail along row 0 through the columns `cols`.
    fn trail(cols: impl IntoIterator<Item = u16>) -> VecDeque<Cell> {
        cols.into_iter().map(|c| Cell::new(0, c)).collect()
    }

    /// Columns 0..=4 and back, `laps` times: a period of 8 steps.
    fn back_and_forth(laps: usize) -> Vec<u16> {
        [0, 1, 2, 3, 4, 3, 2, 1].repeat(laps)
    }

    #[test]
    fn a_trail_that_goes_back_and_forth_repeats_once_it_has_for_the_span() {
        // Periods up to 32 are seen over 32 steps at least: 4 laps of 8, not 3.
        assert!(repeats(&trail(back_and_forth(4)), 32));
        assert!(!repeats(&trail(back_and_forth(3)), 32));
        // Periods up to 8 over 16 steps: two laps are enough.
        assert!(repeats(&trail(back_and_forth(2)), 8));
        // A period longer than the longest asked for is not seen.
        assert!(!repeats(&trail(back_and_forth(4)), 7));
    }

    #[test]
    fn a_trail_that_makes_progress_or_stands_still_does_not_repeat() {
        assert!(!repeats(&trail(0..64), 32), "a straight walk");
        assert!(
            !repeats(&trail([5; 64]), 32),
            "standing still is the stand-still trigger's"
        );
        let mut broken = back_and_forth(4);
        broken[20] = 9;
        assert!(!repeats(&trail(broken), 32), "one step off the pattern");
        assert!(!repeats(&trail(back_and_forth(8)), 0), "the trigger off");
    }
}
