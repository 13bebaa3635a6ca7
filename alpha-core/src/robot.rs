//! The decentralized decision API: one [`Robot`] per physical robot, built once from the map, a
//! network and the robot's goal; each step it turns what the robot knows (its position, the
//! agents it senses, the intent records it received) into an action and its own intent record.
//!
//! # One step
//! 1. [`Robot::intent`]: the robot's own intent record for its position, to broadcast. Call it
//!    first when all robots broadcast before they decide (the simulator does); [`Robot::step`]
//!    computes the same record again and returns it too.
//! 2. [`Robot::step`]: builds the observation with [`observe`] (the one builder the simulator
//!    and the trainer use), runs the [`Network`], keeps the LSTM state, and chooses the action:
//!    greedy (highest logit) or sampled from the softmax of the logits, in both cases over the
//!    valid actions only, and ranks its actions for a PIBT shield ([`Decision::preferences`]);
//!    a robot out of patience ([`RobotConfig::patience`]), or whose policy is less sure of its
//!    choice than [`RobotConfig::confidence`], ranks them by distance instead, and
//!    [`RobotConfig::fallback`] may rank the ones after the policy's choice by distance too.
//!    A robot standing still off its goal, or no longer coming closer to it, may draw from a
//!    flattened policy ([`RobotConfig::unstick`]), the way out of a jam where no shield moves it.
//! 3. The collision checker ([`veto`]) then turns a move into a wait when its target cell is
//!    occupied (by a sensed agent, or the `cell` of a received record), or when a robot with a
//!    lower id (or one it senses but has no record of) stands next to the target: of the robots
//!    that could enter a free cell, only the lowest-id one may. A swap always targets an
//!    occupied cell, so it is vetoed too. The moves left never collide, whatever the others do.
//!
//! The previous action and the back-step rule of the valid actions come from the robot's own
//! memory: the action it returned last step, and the cell it left if its position changed.
//!
//! # Memory (a 64 × 64 map, 50 nodes, 128 agents)
//! | what | bytes | where |
//! |---|---|---|
//! | `Robot<'_, 64>` itself: [`Workspace`] (43.3 KiB), LSTM state, references, memory of the last step and of its progress | 45 512 on x86-64 (`size_of`, see `tests/robot.rs`) | the robot |
//! | [`RobotBuffers`]: goal field, BFS field and queue, 2 bytes a cell each | 6 × 4 096 = 24 576 | the caller |
//! | the map: [`FirmwareGrid`](crate::FirmwareGrid) and [`MapGraph`](crate::MapGraph) nodes | 516 + 4 104 | the caller, shared by every robot of the process |
//! | the network | the blob's bytes | flash |
//!
//! | [`FullLayerScratch`], only for a network with more than one encoder layer | 52 480 | the caller |
//!
//! For the default network that is 74 712 bytes (73.0 KiB); `tests/robot.rs` adds these up and
//! checks the 128 KiB budget. A step also puts the
//! [`Observation`](crate::observation::Observation) and the [`NetworkInput`] on the stack
//! (6.3 + 6.8 KiB), and the choice of the nearest intent records 1.1 KiB while it builds the
//! input.

mod jam_clock;

pub use jam_clock::JamClock;

use serde::{Deserialize, Serialize};

use crate::capacity::DEFAULT_INTENT_HORIZON;
use crate::error::Error;
use crate::network::config::ACTIONS;
use crate::network::nn::Precision;
use crate::network::nn::encoder::FullLayerScratch;
use crate::network::nn::math;
use crate::network::nn::norm::softmax;
use crate::network::{LstmState, NetOutput, Network, Workspace};
use crate::observation::intent::{Intent, intent};
use crate::observation::{AgentState, NetworkInput, ObservationScratch, observe};
use crate::shield::{Preferences, Ties, distance_ranked, free_first, ranked_actions};
use crate::world::distance_field::{distance_at, distance_field};
use crate::world::grid::{Action, Cell, Grid};
use crate::world::random::splitmix64;
use crate::world::valid_actions::ValidActions;

/// How a robot picks its action from the policy logits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActionChoice {
    /// The valid action with the highest logit (the lowest index on a tie).
    Greedy,
    /// A draw from the softmax of the valid actions' logits divided by `temperature`, from a
    /// generator seeded with `seed` and the robot's id: the same seed gives the same actions.
    Sampled {
        /// Seed of the robot's generator.
        seed: u64,
        /// Divides the logits before the softmax: 1 draws from the policy's own distribution,
        /// below 1 sharpens it toward the greedy choice (fewer wasted moves, still a way out
        /// of a standstill), above 1 flattens it. Finite and positive ([`Robot::new`] checks).
        temperature: f32,
    },
}

impl ActionChoice {
    /// Sampled actions from the policy's own distribution (temperature 1).
    pub fn sampled(seed: u64) -> ActionChoice {
        ActionChoice::Sampled { seed, temperature: 1.0 }
    }
}

/// A robot's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotConfig {
    /// The robot's id, carried in its intent records.
    pub id: u16,
    /// Arithmetic of the forward pass.
    pub precision: Precision,
    /// Greedy or sampled actions.
    pub choice: ActionChoice,
    /// Cells of the shortest path summarised by the intent record.
    pub horizon: usize,
    /// Whether the collision checker ([`veto`]) runs on the proposed action. On for a robot;
    /// off only to reproduce the paper's environment, where the simulator alone settles
    /// conflicts (then [`Decision::vetoed`] is always false and `action == proposed`).
    pub collision_checker: bool,
    /// Steps the robot may stand still off its goal before it ranks its actions as plain PIBT
    /// does, by the shortest-path distance of the cell each leads to (ties at random), instead
    /// of by the policy, and keeps ranking so until it reaches its goal ([`Decision::impatient`]).
    /// A learned policy can wait forever behind a robot resting on its goal in a corridor, or
    /// walk a loop back to where it waited; ranked by distance, the robot asks the PIBT shield
    /// for the cells ahead, and priority inheritance pushes the resting robot aside. 0: never
    /// (the policy alone ranks).
    pub patience: u16,
    /// How the actions after the first choice are ranked for a PIBT shield.
    pub fallback: Fallback,
    /// How the robot's rankings by distance (out of patience, deferred, or its fallback by
    /// distance) order the actions whose cells lie equally far from its goal: at random, as
    /// plain PIBT, or the cells it senses free first ([`Ties::Free`]).
    pub ties: Ties,
    /// The least probability (the masked softmax of the valid actions) the policy's choice must
    /// have to lead: below it, the robot ranks its actions this step as plain PIBT does, by
    /// distance ([`Decision::deferred`]). A policy imitating an expert is least sure where it
    /// has no good reason to leave the shortest path; there the heuristic decides. In [0, 1];
    /// 0: the policy always leads.
    pub confidence: f32,
    /// Draws from a flattened policy for a robot that stands still off its goal, or no longer
    /// comes closer to it ([`Unstick`]); [`Unstick::OFF`] never does.
    pub unstick: Unstick,
}

/// A jammed robot's way out when nothing else moves it (the paper's protocol, no shield): after
/// standing still off its goal for `after` steps in a row, the robot draws its action from the
/// softmax of the valid actions' logits divided by `temperature`, greedy or not, until it moves;
/// and after `stalled` steps off its goal without coming closer to it, until it does.
/// An imitation policy is sure of the move that keeps it blocked (the expert's move, which the
/// expert's plan made free), so it keeps proposing that move, and sampling at temperature 1
/// rarely tries another; flattened draws try the others and dissolve the jam. The draws use the
/// robot's own generator, so the same seed gives the same actions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Unstick {
    /// Steps standing still off the goal, in a row, before the draws start (1: from the first
    /// step the robot did not move); 0: never.
    pub after: u16,
    /// The draws' temperature: finite and positive ([`RobotConfig::check`]); above 1 flattens
    /// the policy's distribution.
    pub temperature: f32,
    /// Steps off the goal without coming closer to it than the robot has been since it last
    /// stood on it (or since its first step) before it draws too, until it does: the way out
    /// of a livelock, two robots stepping round each other in a doorway that never stand still
    /// long enough for `after`. 0: never. A settings file without the field means 0.
    #[serde(default)]
    pub stalled: u16,
}

impl Unstick {
    /// Never draws: the robot keeps its [`ActionChoice`].
    pub const OFF: Unstick = Unstick {
        after: 0,
        temperature: 1.0,
        stalled: 0,
    };

    /// Whether the robot ever draws.
    pub fn is_on(&self) -> bool {
        self.after > 0 || self.stalled > 0
    }

    /// Refuses draws whose temperature is not finite and positive ([`Error::InvalidConfig`]);
    /// the temperature of draws that are off is not looked at.
    pub fn check(&self) -> Result<(), Error> {
        if self.is_on() && !usable_temperature(self.temperature) {
            return Err(Error::InvalidConfig(
                "the unstick temperature must be finite and positive",
            ));
        }
        Ok(())
    }
}

impl Default for Unstick {
    /// [`Unstick::OFF`].
    fn default() -> Self {
        Unstick::OFF
    }
}

/// How a robot ranks its actions after its first choice, the ones a PIBT shield falls back on
/// when the first choice is taken ([`Decision::preferences`]). Serialised as `"policy"` or
/// `"distance"` (the host's training settings name it so).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fallback {
    /// By the policy's probabilities (CS-PIBT, [`ranked_actions`]).
    #[default]
    Policy,
    /// By the goal distance of the cell each leads to, as plain PIBT ranks them (ties at random,
    /// [`distance_ranked`]): the policy picks the first choice, and the shield falls back as PIBT
    /// does.
    Distance,
}

impl RobotConfig {
    /// Refuses the settings no robot can run with, whatever its network and map: an intent
    /// horizon outside 1..=[`MAX_INTENT_HORIZON`](crate::capacity::MAX_INTENT_HORIZON), a
    /// sampling or unstick temperature that is not finite and positive, a confidence outside
    /// [0, 1].
    /// [`Robot::new`] checks them; a host checks them too before it starts a long run.
    ///
    /// Errors: [`Error::HorizonOutOfRange`], [`Error::InvalidConfig`].
    pub fn check(&self) -> Result<(), Error> {
        if self.horizon == 0 || self.horizon > crate::capacity::MAX_INTENT_HORIZON {
            return Err(Error::HorizonOutOfRange {
                horizon: self.horizon,
                max: crate::capacity::MAX_INTENT_HORIZON,
            });
        }
        if let ActionChoice::Sampled { temperature, .. } = self.choice {
            if !usable_temperature(temperature) {
                return Err(Error::InvalidConfig(
                    "the sampling temperature must be finite and positive",
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.confidence) {
            return Err(Error::InvalidConfig("the confidence must lie in [0, 1]"));
        }
        self.unstick.check()
    }
}

impl Default for RobotConfig {
    /// Robot 0, int8, greedy, the default horizon, the collision checker on, no patience limit,
    /// ties at random, the policy always leading, no unstick draws.
    fn default() -> Self {
        RobotConfig {
            id: 0,
            precision: Precision::Int8,
            choice: ActionChoice::Greedy,
            horizon: DEFAULT_INTENT_HORIZON,
            collision_checker: true,
            patience: 0,
            fallback: Fallback::Policy,
            ties: Ties::Random,
            confidence: 0.0,
            unstick: Unstick::OFF,
        }
    }
}

/// The per-cell buffers of a robot, each at least one entry per map cell.
#[derive(Debug)]
pub struct RobotBuffers<'a> {
    /// The distance field of the robot's goal, computed once in [`Robot::new`].
    pub goal_field: &'a mut [u16],
    /// The BFS distances from the robot, recomputed each step.
    pub agent_field: &'a mut [u16],
    /// The BFS queue.
    pub queue: &'a mut [u16],
    /// Working memory of the encoder layers before the last, for a network with more than one
    /// (52 KiB, see [`FullLayerScratch`]); `None` for the default network.
    pub full_layers: Option<&'a mut FullLayerScratch>,
}

/// What one step decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The action to execute.
    pub action: Action,
    /// The action the policy chose before the collision checker (the first of `preferences`).
    pub proposed: Action,
    /// The robot's five actions, most preferred first, for the PIBT shield: the policy's choice,
    /// then the others as [`RobotConfig::fallback`] ranks them, or the shortest-path ranking
    /// when `impatient` or `deferred`.
    pub preferences: Preferences,
    /// Whether the robot ranked its actions by distance instead of by the policy: it stood still
    /// off its goal for [`RobotConfig::patience`] steps and has not reached its goal since.
    pub impatient: bool,
    /// Whether the policy's choice was less likely than [`RobotConfig::confidence`], so that the
    /// robot ranked its actions by distance this step.
    pub deferred: bool,
    /// Whether the policy's choice was drawn at the [`RobotConfig::unstick`] temperature, the
    /// robot having stood still or gone without progress long enough, instead of chosen as its
    /// [`ActionChoice`] says.
    pub drawn: bool,
    /// Whether the collision checker turned `proposed` into a wait.
    pub vetoed: bool,
    /// The valid actions the policy chose from (the mask of its softmax).
    pub valid: ValidActions,
    /// The robot's intent record for this step, to broadcast.
    pub intent: Intent,
    /// The network's outputs.
    pub output: NetOutput,
}

/// One robot's policy; see the [module docs](self).
///
/// ```
/// use alpha_core::nn::Precision;
/// use alpha_core::robot::{Robot, RobotBuffers, RobotConfig};
/// use alpha_core::{Blob, Cell, HostGrid, Network, valid_actions};
/// # use alpha_core::blob::{self, BlobBody, TensorRecord};
/// # let config = alpha_core::NetConfig::default();
/// # let specs = config.tensors()?;
/// # let zeros = vec![0u8; specs.iter().map(|s| 4 * s.shape.len()).max().unwrap_or(0)];
/// # let tensors = specs
/// #     .iter()
/// #     .map(|s| TensorRecord::new(s.name.as_str(), s.shape, &[], &zeros[..4 * s.shape.len()]));
/// # let body = BlobBody {
/// #     config,
/// #     scales: Default::default(),
/// #     precision: Precision::F32,
/// #     tensors: tensors.collect::<Result<_, _>>()?,
/// # };
/// # let mut file = vec![0; blob::encoded_len(&body)?];
/// # blob::encode(&body, &mut file)?;
///
/// // `file` holds an f32 weight blob (here every weight zero, built as in `Blob::read`'s example).
/// let blob = Blob::read(&file)?;
/// let network = Network::new(&blob)?;
/// let grid = HostGrid::from_rows(&["....", ".@@.", "...."])?;
/// let nodes = [Cell::new(0, 0), Cell::new(2, 3)]; // the map's skeleton nodes
/// let cells = grid.cell_count();
/// let buffers = RobotBuffers {
///     goal_field: &mut vec![0; cells],
///     agent_field: &mut vec![0; cells],
///     queue: &mut vec![0; cells],
///     full_layers: None,
/// };
/// let config = RobotConfig { precision: Precision::F32, ..RobotConfig::default() };
/// let mut robot = Robot::new(&grid, &nodes, &network, Cell::new(2, 3), config, buffers)?;
///
/// // One step at (0, 0), with no other robot in sight and no intent record received.
/// let position = Cell::new(0, 0);
/// let decision = robot.step(position, &[], &[])?;
/// assert!(valid_actions(&grid, position, None)?.is_valid(decision.action));
/// assert_eq!(decision.intent, robot.intent(position)?);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Robot<'a, const W: usize> {
    grid: &'a Grid<W>,
    map_nodes: &'a [Cell],
    network: &'a Network<'a>,
    config: RobotConfig,
    goal: Cell,
    goal_field: &'a mut [u16],
    agent_field: &'a mut [u16],
    queue: &'a mut [u16],
    full_layers: Option<&'a mut FullLayerScratch>,
    lstm: LstmState,
    workspace: Workspace,
    last_position: Option<Cell>,
    last_action: Action,
    /// Steps standing still and without progress off the goal (patience, unstick draws).
    jam: JamClock,
    /// Out of patience: ranking by distance until the goal.
    impatient: bool,
    rng: u64,
}

impl<'a, const W: usize> Robot<'a, W> {
    /// Builds a robot for `goal` on `grid` with the map's skeleton nodes `map_nodes`; computes
    /// the goal's distance field into `buffers.goal_field`.
    ///
    /// Errors: a buffer shorter than the map ([`Error::BufferTooSmall`]), a goal off the map or
    /// on an obstacle, a horizon out of range, [`Error::NotQuantized`] for int8 on an f32
    /// network, or [`Error::InvalidConfig`] for a network with more than one encoder layer and
    /// no `full_layers` buffer.
    pub fn new(
        grid: &'a Grid<W>,
        map_nodes: &'a [Cell],
        network: &'a Network<'a>,
        goal: Cell,
        config: RobotConfig,
        buffers: RobotBuffers<'a>,
    ) -> Result<Self, Error> {
        if config.precision == Precision::Int8 && network.precision() == Precision::F32 {
            return Err(Error::NotQuantized("the network"));
        }
        config.check()?;
        if network.needs_full_layers() && buffers.full_layers.is_none() {
            return Err(Error::InvalidConfig(
                "more than one encoder layer: RobotBuffers::full_layers must be given",
            ));
        }
        let cells = grid.cell_count();
        for len in [buffers.agent_field.len(), buffers.queue.len()] {
            if len < cells {
                return Err(Error::BufferTooSmall {
                    needed: cells,
                    got: len,
                });
            }
        }
        distance_field(grid, goal, buffers.goal_field, buffers.queue)?;
        Ok(Robot {
            grid,
            map_nodes,
            network,
            config,
            goal,
            goal_field: buffers.goal_field,
            agent_field: buffers.agent_field,
            queue: buffers.queue,
            full_layers: buffers.full_layers,
            lstm: LstmState::default(),
            workspace: Workspace::default(),
            last_position: None,
            last_action: Action::Wait,
            jam: JamClock::NEW,
            impatient: false,
            rng: initial_rng(&config),
        })
    }

    /// The robot's goal.
    pub fn goal(&self) -> Cell {
        self.goal
    }

    /// The robot's settings.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// The robot's intent record at `position`, to broadcast.
    ///
    /// Errors: `position` off the map, or cut off from the goal.
    pub fn intent(&self, position: Cell) -> Result<Intent, Error> {
        intent(
            self.grid,
            self.goal_field,
            self.config.id,
            position,
            self.config.horizon,
        )
    }

    /// Forgets the previous steps: LSTM state, last action and last position, and restarts the
    /// action generator, so that an episode after a reset is the episode of a new robot.
    pub fn reset(&mut self) {
        self.rng = initial_rng(&self.config);
        self.lstm = LstmState::default();
        self.last_position = None;
        self.last_action = Action::Wait;
        self.jam = JamClock::NEW;
        self.impatient = false;
    }

    /// One decision at `position`. `sensed`: the (cell, goal) of the other agents the robot
    /// senses in its field of view; `received`: the intent records it received this step (its
    /// own, if present, is skipped; at most `MAX_AGENTS − 1` others). The network sees the
    /// nearest [`Network::intent_records`] of them, its own included; the collision checker
    /// uses all.
    ///
    /// Errors: those of [`observe`] and [`Network::forward`].
    pub fn step(&mut self, position: Cell, sensed: &[(Cell, Cell)], received: &[Intent]) -> Result<Decision, Error> {
        self.step_with(position, sensed, received, None)
            .map(|(decision, _)| decision)
    }

    /// [`step`](Self::step) for the trainer: also returns the [`NetworkInput`] the step built
    /// (the sample to store), and with `forced = Some(a)` executes `a` instead of the policy's
    /// choice (teacher forcing along a demonstration). The network still runs and advances the
    /// LSTM state; `proposed` is the policy's choice, `action` is `a` (not vetoed, not checked
    /// against the valid actions), and `a` is what the next step sees as the previous action.
    ///
    /// Errors: those of [`step`](Self::step).
    pub fn step_with(
        &mut self,
        position: Cell,
        sensed: &[(Cell, Cell)],
        received: &[Intent],
        forced: Option<Action>,
    ) -> Result<(Decision, NetworkInput), Error> {
        let own = self.intent(position)?;
        let state = AgentState {
            cell: position,
            goal: self.goal,
            previous_action: self.last_action,
            previous_cell: self.last_position.filter(|last| *last != position),
        };
        let mut scratch = ObservationScratch {
            agent_field: self.agent_field,
            queue: self.queue,
        };
        let observation = observe(
            self.grid,
            self.map_nodes,
            &state,
            self.goal_field,
            &own,
            received,
            sensed,
            &mut scratch,
        )?;
        let input = observation.normalise(self.network.feature_scales(), self.network.intent_records());
        let output = self.decide(&input)?;
        let distance = distance_at(self.grid, self.goal_field, position);
        self.jam
            .tick(position == self.goal, self.last_position == Some(position), distance);
        self.impatient = position != self.goal
            && (self.impatient || (self.config.patience > 0 && self.jam.still() >= self.config.patience));
        let impatient = self.impatient;
        let drawn = !impatient && self.jam.draws(&self.config.unstick);
        let first = (!impatient).then(|| self.choose(&output.logits, &input.valid, drawn));
        let deferred = first.is_some_and(|a| probability(a, &output.logits, &input.valid) < self.config.confidence);
        let preferences = match first {
            Some(first) if !deferred => match self.config.fallback {
                Fallback::Policy => ranked_actions(first, &output.logits, observation.valid),
                Fallback::Distance => first_then(first, self.distance_ranked(position, observation.valid, sensed)?),
            },
            _ => self.distance_ranked(position, observation.valid, sensed)?,
        };
        let proposed = preferences[0];
        let (action, vetoed) = match forced {
            Some(action) => (action, false),
            None => {
                let vetoed =
                    self.config.collision_checker && veto(position, proposed, self.config.id, sensed, received);
                (if vetoed { Action::Wait } else { proposed }, vetoed)
            }
        };
        self.last_position = Some(position);
        self.last_action = action;
        let decision = Decision {
            action,
            proposed,
            preferences,
            impatient,
            deferred,
            drawn,
            vetoed,
            valid: observation.valid,
            intent: own,
            output,
        };
        Ok((decision, input))
    }

    /// The LSTM state after the last step (zero after [`new`](Self::new) and
    /// [`reset`](Self::reset)): what the trainer stores with each sample.
    pub fn lstm_state(&self) -> &LstmState {
        &self.lstm
    }

    /// Runs the network on a prepared input, advancing the LSTM state.
    fn decide(&mut self, input: &NetworkInput) -> Result<NetOutput, Error> {
        let (p, lstm, ws) = (self.config.precision, &mut self.lstm, &mut self.workspace);
        match self.full_layers.as_deref_mut() {
            Some(full) => self.network.forward_with(p, input, lstm, ws, full),
            None => self.network.forward(p, input, lstm, ws),
        }
    }

    /// Picks among the valid actions (wait is always valid): as the [`ActionChoice`] says, or,
    /// when `unstick` (the robot stood still long enough), drawn at the [`Unstick`] temperature.
    fn choose(&mut self, logits: &[f32; ACTIONS], valid: &[bool; ACTIONS], unstick: bool) -> Action {
        let candidates = logits.iter().zip(valid).enumerate().filter(|(_, (_, ok))| **ok);
        let temperature = match self.config.choice {
            _ if unstick => Some(self.config.unstick.temperature),
            ActionChoice::Greedy => None,
            ActionChoice::Sampled { temperature, .. } => Some(temperature),
        };
        let index = match temperature {
            None => candidates
                .fold(None, |best: Option<(usize, f32)>, (i, (l, _))| match best {
                    Some((_, b)) if b >= *l => best,
                    _ => Some((i, *l)),
                })
                .map_or(0, |(i, _)| i),
            Some(temperature) => {
                let max = candidates.clone().fold(f32::NEG_INFINITY, |m, (_, (l, _))| m.max(*l));
                let mut weights = [0.0f32; ACTIONS];
                let mut total = 0.0;
                for (i, (l, _)) in candidates.clone() {
                    let w = math::exp((l - max) / temperature);
                    if let Some(slot) = weights.get_mut(i) {
                        *slot = w;
                    }
                    total += w;
                }
                let u = self.next_unit() * total;
                let mut acc = 0.0;
                let mut chosen = 0;
                for (i, w) in weights.iter().enumerate() {
                    if *w > 0.0 {
                        chosen = i;
                        acc += w;
                        if u < acc {
                            break;
                        }
                    }
                }
                chosen
            }
        };
        Action::from_index(index).unwrap_or(Action::Wait)
    }

    /// The five actions ranked as plain PIBT ranks them ([`distance_ranked`]), equal distances in
    /// a random order from the robot's generator (five draws), with [`Ties::Free`] the cells of
    /// the `sensed` agents after the free ones.
    ///
    /// Errors: a cell off the map (not for a position `observe` accepted).
    fn distance_ranked(
        &mut self,
        position: Cell,
        valid: ValidActions,
        sensed: &[(Cell, Cell)],
    ) -> Result<Preferences, Error> {
        let mut drawn = [(0.0f32, Action::Wait); ACTIONS];
        for (slot, action) in drawn.iter_mut().zip(Action::ALL) {
            *slot = (self.next_unit(), action);
        }
        drawn.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut order = Action::ALL;
        for (slot, (_, action)) in order.iter_mut().zip(drawn) {
            *slot = action;
        }
        if self.config.ties == Ties::Free {
            order = free_first(order, position, |cell| sensed.iter().any(|(other, _)| *other == cell));
        }
        distance_ranked(self.grid, self.goal_field, position, valid, order)
    }

    /// Tells the robot the action it executed when a shield outside it replaced its
    /// [`Decision::action`] (the simulator's PIBT shield, or a [`ShieldNode`](crate::ShieldNode)
    /// exchange): the next step's previous-action feature is this action. Call it after
    /// [`step`](Self::step) and before the next one; without a call the robot assumes it executed
    /// its decision.
    pub fn set_executed(&mut self, action: Action) {
        self.last_action = action;
    }

    /// A uniform draw in [0, 1) from the robot's SplitMix64 generator (24 random bits).
    fn next_unit(&mut self) -> f32 {
        (splitmix64(&mut self.rng) >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Whether `temperature` can divide logits: finite and positive.
fn usable_temperature(temperature: f32) -> bool {
    temperature.is_finite() && temperature > 0.0
}

/// The probability of `action` in the softmax of the `valid` actions' `logits` (temperature 1):
/// the network's own [`softmax`] over the logits with the invalid ones at −∞, so 0 for an
/// invalid action, and 0 when a NaN logit makes the softmax NaN. Error bound: the softmax's
/// (see [`norm`](crate::network::nn::norm)).
fn probability(action: Action, logits: &[f32; ACTIONS], valid: &[bool; ACTIONS]) -> f32 {
    let mut p = [f32::NEG_INFINITY; ACTIONS];
    for ((slot, logit), ok) in p.iter_mut().zip(logits).zip(valid) {
        if *ok {
            *slot = *logit;
        }
    }
    softmax(&mut p);
    p.get(action.index()).copied().filter(|v| !v.is_nan()).unwrap_or(0.0)
}

/// `ranked` with `first` moved to its front, the others kept in their order.
fn first_then(first: Action, ranked: Preferences) -> Preferences {
    let mut out = ranked;
    out[0] = first;
    let rest = ranked.iter().filter(|a| **a != first);
    for (slot, action) in out.iter_mut().skip(1).zip(rest) {
        *slot = *action;
    }
    out
}

/// The state of a robot's generator at the start: its seed mixed with its id, so that robots
/// with the same seed draw different actions.
fn initial_rng(config: &RobotConfig) -> u64 {
    let seed = match config.choice {
        ActionChoice::Greedy => 0,
        ActionChoice::Sampled { seed, .. } => seed,
    };
    seed ^ u64::from(config.id).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The robot-side collision checker: whether the move `action` from `position` must become a
/// wait. It must when the target cell is occupied (by a sensed agent or the current cell of a
/// record in `received`), or when another robot stands next to the target and has a lower id
/// than `id`, or an unknown one (sensed, but no record of it received). Records carrying `id`
/// are the robot's own and are skipped. A wait is never vetoed.
///
/// Only the lowest-id neighbour of a free cell may enter it, so two robots never enter one cell
/// and no robot enters a cell that another one leaves (no swap, no following): the moves left
/// are collision-free whatever the other robots decide, with one broadcast round and no
/// knowledge of their actions. (A lower id's *announced* next cell is not enough: a robot's
/// action need not be the shortest-path step its record announces.) The price is caution: a
/// robot waits for a lower-id neighbour of its target even when that one goes elsewhere.
pub fn veto(position: Cell, action: Action, id: u16, sensed: &[(Cell, Cell)], received: &[Intent]) -> bool {
    if action == Action::Wait {
        return false;
    }
    let Some(target) = action.apply(position) else {
        return false;
    };
    let others = received.iter().filter(|r| r.agent != id);
    if sensed.iter().any(|(cell, _)| *cell == target) || others.clone().any(|r| r.cell == target) {
        return true;
    }
    let beside_target = |cell: Cell| cell != position && cell.manhattan(target) == 1;
    let lower_id_beside = others.clone().any(|r| beside_target(r.cell) && r.agent < id);
    let unknown_beside = sensed
        .iter()
        .any(|(cell, _)| beside_target(*cell) && !others.clone().any(|r| r.cell == *cell));
    lower_id_beside || unknown_beside
}
