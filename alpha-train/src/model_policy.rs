//! The learned policy in the simulator, decentralized as on the robots: every agent is its own
//! [`alpha_core::robot::Robot`], and the simulator only plays the radio and the sensors.
//!
//! # One joint step ([`Policy::act`])
//! 1. Every robot computes its intent record at its current cell ([`Robot::intent`]): the
//!    broadcast of this step.
//! 2. Every robot decides ([`Robot::step`]) from its cell, the agents it senses (the others
//!    inside its `FOV_SIZE × FOV_SIZE` field of view, as (cell, goal)) and the records it
//!    receives: the other robots' broadcasts, nearest first by Manhattan distance, at most
//!    `MAX_AGENTS − 1` ([`received_records`], the rule the simulator's observations use).
//! 3. The [`Shield`] of [`ModelSettings`]: under [`Shield::Veto`] each robot's own collision
//!    checker may turn the chosen move into a wait (a veto, counted by [`ModelPolicy::vetoes`]);
//!    under [`Shield::None`] the chosen moves go to the simulator as they are; under
//!    [`Shield::Pibt`] (CS-PIBT) the robots' checkers are off, each robot's actions ranked by its
//!    policy ([`Decision::preferences`]: its chosen action, greedy or sampled, then the other valid
//!    actions by probability, invalid ones last; by distance for a robot out of patience,
//!    [`ModelSettings::patience`]) go through one [`pibt_step`](alpha_core::pibt_step) with PIBT's
//!    priorities, and each robot is told the move it executes ([`Robot::set_executed`]), so that
//!    its next previous-action feature is that move. The robots compute the same step by
//!    messages with [`alpha_core::ShieldNode`] (see [`crate::shield::exchange`]); the simulator
//!    runs the centralized form, which gives the same moves.
//!
//! Each robot keeps its own memory (LSTM state, its previous action and the cell it left): the
//! simulator's `previous_actions` and `previous_cells` are not used.
//!
//! # Ownership
//! The caller owns everything a robot borrows, for one episode: the map grid, the map's graph
//! nodes, the [`Network`] (itself borrowing the blob bytes) and the per-cell buffers
//! ([`TeamBuffers`]); a [`ModelPolicy`] borrows them and holds only the robots.
//!
//! ```ignore
//! let bytes = alpha_train::model::load(path)?;
//! let blob = Blob::read(&bytes)?;
//! let network = Network::new(&blob)?;
//! let map = MapFeatures::build(&grid, Thinning::MedialAxis)?;
//! let mut buffers = TeamBuffers::new(instance.agents(), grid.cell_count(), network.needs_full_layers());
//! let mut policy = ModelPolicy::new(&grid, map.graph.nodes(), &network, instance.goals(),
//!                                   ModelSettings::default(), &mut buffers)?;
//! let episode = run_episode(&grid, &instance, &mut policy, 512, false)?;
//! ```

use std::time::{Duration, Instant};

use alpha_core::capacity::DEFAULT_INTENT_HORIZON;
use alpha_core::network::Network;
use alpha_core::nn::Precision;
use alpha_core::nn::encoder::FullLayerScratch;
use alpha_core::robot::{ActionChoice, Decision, Fallback, Robot, RobotBuffers, RobotConfig, Unstick};
use alpha_core::{Action, Cell, HostGrid, Intent, MAX_CELLS, PriorityTieBreak, Ties};

use crate::features::{received_records, visible_agents};
use crate::policy::{Policy, PolicyError};
use crate::shield::{EscapeSettings, EscapeStats, PibtShield, Shield};
use crate::sim::Simulator;

/// A robot on a host-sized grid ([`HostGrid`]).
pub type HostRobot<'a> = Robot<'a, { MAX_CELLS / 64 }>;

/// Buffers per robot: goal field, BFS field and BFS queue.
const FIELDS_PER_ROBOT: usize = 3;

/// The per-cell buffers of a whole team (a robot's goal field, BFS field and BFS queue, 2 bytes
/// a cell each: 6 bytes a cell a robot), owned by the caller for the episode.
#[derive(Debug, Clone)]
pub struct TeamBuffers {
    agents: usize,
    cells: usize,
    storage: Vec<u16>,
    full_layers: Vec<FullLayerScratch>,
}

impl TeamBuffers {
    /// Buffers for `agents` robots on a map of `cells` cells; with `full_layers` (a network with
    /// more than one encoder layer, [`Network::needs_full_layers`]) also a [`FullLayerScratch`]
    /// per robot (52 KiB each).
    pub fn new(agents: usize, cells: usize, full_layers: bool) -> Self {
        TeamBuffers {
            agents,
            cells,
            storage: vec![0; agents * cells * FIELDS_PER_ROBOT],
            full_layers: if full_layers {
                vec![FullLayerScratch::new(); agents]
            } else {
                Vec::new()
            },
        }
    }

    /// Each robot's buffers, in agent order.
    fn split(&mut self) -> impl Iterator<Item = RobotBuffers<'_>> {
        let full = self
            .full_layers
            .iter_mut()
            .map(Some)
            .chain(std::iter::repeat_with(|| None));
        self.storage
            .chunks_exact_mut((self.cells * FIELDS_PER_ROBOT).max(1))
            .zip(full)
            .map(|(chunk, full_layers)| {
                let (goal_field, rest) = chunk.split_at_mut(chunk.len() / FIELDS_PER_ROBOT);
                let (agent_field, queue) = rest.split_at_mut(rest.len() / 2);
                RobotBuffers {
                    goal_field,
                    agent_field,
                    queue,
                    full_layers,
                }
            })
    }
}

/// How every robot of a [`ModelPolicy`] runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelSettings {
    /// Arithmetic of the forward pass (int8 needs an int8 network; f32 runs on either).
    pub precision: Precision,
    /// Greedy or seeded sampled actions (each robot mixes its id into the seed).
    pub choice: ActionChoice,
    /// Cells of the shortest path summarised by an intent record.
    pub horizon: usize,
    /// How proposals become moves (see the [module](self)): each robot's own collision checker
    /// runs only under [`Shield::Veto`].
    pub shield: Shield,
    /// Steps a robot may stand still off its goal before it ranks its actions by distance
    /// ([`RobotConfig::patience`]); 0: never.
    pub patience: u16,
    /// How each robot ranks its actions after its choice ([`RobotConfig::fallback`]).
    pub fallback: Fallback,
    /// How each robot's rankings by distance break ties ([`RobotConfig::ties`]).
    pub ties: Ties,
    /// The least probability of the policy's choice for it to lead; below, the robot ranks by
    /// distance that step ([`RobotConfig::confidence`]); 0: the policy always leads.
    pub confidence: f32,
    /// Draws from a flattened policy for a robot standing still off its goal
    /// ([`RobotConfig::unstick`]); [`Unstick::OFF`]: never.
    pub unstick: Unstick,
    /// Under [`Shield::Pibt`]: plan escapes for stuck robots ([`PibtShield::with_escape`]).
    pub escape: Option<EscapeSettings>,
    /// Under [`Shield::Pibt`]: how robots of equal PIBT priority are ordered
    /// ([`PibtShield::with_tie_break`]).
    pub priority: PriorityTieBreak,
}

impl Default for ModelSettings {
    /// Int8, greedy, the default intent horizon, the robots' veto: what the robot runs today.
    fn default() -> Self {
        ModelSettings {
            precision: Precision::Int8,
            choice: ActionChoice::Greedy,
            horizon: DEFAULT_INTENT_HORIZON,
            shield: Shield::Veto,
            patience: 0,
            fallback: Fallback::Policy,
            ties: Ties::Random,
            confidence: 0.0,
            unstick: Unstick::OFF,
            escape: None,
            priority: PriorityTieBreak::Index,
        }
    }
}

/// Why [`ModelPolicy::new`] could not build the team.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelPolicyError {
    /// The [`TeamBuffers`] were made for another team or map.
    #[error(
        "the team buffers are for {buffer_agents} agents on {buffer_cells} cells, but the team has \
         {agents} agents on {cells} cells"
    )]
    BufferSize {
        /// Agents the buffers hold.
        buffer_agents: usize,
        /// Cells the buffers hold.
        buffer_cells: usize,
        /// Agents of the team.
        agents: usize,
        /// Cells of the map.
        cells: usize,
    },
    /// More agents than 16-bit robot ids can name.
    #[error("{agents} agents: robot ids are 16-bit (at most 65536 robots)")]
    TooManyAgents {
        /// Agents of the team.
        agents: usize,
    },
    /// A robot could not be built.
    #[error("robot {robot} cannot be built")]
    Robot {
        /// The robot.
        robot: usize,
        /// The robot's error.
        #[source]
        source: alpha_core::Error,
    },
    /// The escape's goal fields could not be computed.
    #[error("the escape cannot be set up")]
    Escape(#[source] alpha_core::Error),
}

/// The learned policy, one [`Robot`] per agent; see the [module docs](self).
#[derive(Debug)]
pub struct ModelPolicy<'a> {
    robots: Vec<HostRobot<'a>>,
    broadcasts: Vec<Intent>,
    decisions: Vec<Decision>,
    received: Vec<Intent>,
    sensed: Vec<(Cell, Cell)>,
    vetoes: usize,
    distance_ranked: usize,
    drawn: usize,
    pibt: Option<PibtShield>,
    shield_time: Duration,
}

impl<'a> ModelPolicy<'a> {
    /// One robot per goal of `goals` (robot `i` has id `i`), on `grid` with the map's graph nodes
    /// `map_nodes`, running `network`; `buffers` must be [`TeamBuffers::new`]`(goals.len(),
    /// grid.cell_count(), network.needs_full_layers())`.
    ///
    /// Errors: more than 65 536 agents, buffers of the wrong size, or a robot that cannot be
    /// built (a goal off the map or on an obstacle, int8 on an f32 network, a horizon out of
    /// range), naming the robot.
    pub fn new(
        grid: &'a HostGrid,
        map_nodes: &'a [Cell],
        network: &'a Network<'a>,
        goals: &[Cell],
        settings: ModelSettings,
        buffers: &'a mut TeamBuffers,
    ) -> Result<Self, ModelPolicyError> {
        if buffers.agents != goals.len() || buffers.cells != grid.cell_count() {
            return Err(ModelPolicyError::BufferSize {
                buffer_agents: buffers.agents,
                buffer_cells: buffers.cells,
                agents: goals.len(),
                cells: grid.cell_count(),
            });
        }
        let mut robots = Vec::with_capacity(goals.len());
        for (i, (goal, robot_buffers)) in goals.iter().zip(buffers.split()).enumerate() {
            let id = u16::try_from(i).map_err(|_| ModelPolicyError::TooManyAgents { agents: goals.len() })?;
            let config = RobotConfig {
                id,
                precision: settings.precision,
                choice: settings.choice,
                horizon: settings.horizon,
                collision_checker: settings.shield == Shield::Veto,
                patience: settings.patience,
                fallback: settings.fallback,
                ties: settings.ties,
                confidence: settings.confidence,
                unstick: settings.unstick,
            };
            let robot = Robot::new(grid, map_nodes, network, *goal, config, robot_buffers)
                .map_err(|source| ModelPolicyError::Robot { robot: i, source })?;
            robots.push(robot);
        }
        Ok(ModelPolicy {
            robots,
            broadcasts: Vec::with_capacity(goals.len()),
            decisions: Vec::with_capacity(goals.len()),
            received: Vec::new(),
            sensed: Vec::new(),
            vetoes: 0,
            distance_ranked: 0,
            drawn: 0,
            pibt: match settings.shield {
                Shield::Pibt => {
                    let shield = PibtShield::new(goals.len(), grid.cell_count()).with_tie_break(settings.priority);
                    Some(match settings.escape {
                        Some(escape) => shield
                            .with_escape(grid, goals, escape)
                            .map_err(ModelPolicyError::Escape)?,
                        None => shield,
                    })
                }
                _ => None,
            },
            shield_time: Duration::ZERO,
        })
    }

    /// Wall time spent in the PIBT shield so far (ranking the actions, the PIBT steps and the
    /// priority updates); zero under the other shields.
    pub fn shield_time(&self) -> Duration {
        self.shield_time
    }

    /// What the shield's escapes did this episode (`None` without escapes).
    pub fn escape_stats(&self) -> Option<EscapeStats> {
        self.pibt.as_ref().and_then(PibtShield::escape_stats)
    }

    /// Moves the robots' own collision checkers turned into waits, summed over every robot and
    /// every step so far.
    pub fn vetoes(&self) -> usize {
        self.vetoes
    }

    /// The robot decisions that ranked the actions by distance instead of by the policy (out of
    /// patience or unsure, [`Decision::impatient`] / [`Decision::deferred`]), summed over every
    /// robot and every step so far, as [`vetoes`](Self::vetoes) are.
    pub fn distance_ranked(&self) -> usize {
        self.distance_ranked
    }

    /// The robot decisions drawn at the unstick temperature ([`Decision::drawn`]), summed as
    /// [`distance_ranked`](Self::distance_ranked) is.
    pub fn drawn(&self) -> usize {
        self.drawn
    }

    /// The intent records broadcast in the last step (index = robot id).
    pub fn broadcasts(&self) -> &[Intent] {
        &self.broadcasts
    }

    /// Every robot's decision of the last step (index = robot id).
    pub fn decisions(&self) -> &[Decision] {
        &self.decisions
    }

    /// The robots.
    pub fn robots(&self) -> &[HostRobot<'a>] {
        &self.robots
    }

    /// Forgets every robot's memory (LSTM state, last action and cell), the veto count, the
    /// shield's priorities and its time.
    pub fn reset(&mut self) {
        for robot in &mut self.robots {
            robot.reset();
        }
        self.broadcasts.clear();
        self.decisions.clear();
        self.vetoes = 0;
        self.distance_ranked = 0;
        self.drawn = 0;
        self.shield_time = Duration::ZERO;
        if let Some(pibt) = &mut self.pibt {
            pibt.reset();
        }
    }
}

impl Policy for ModelPolicy<'_> {
    fn act(&mut self, sim: &Simulator, actions: &mut [Action]) -> Result<(), PolicyError> {
        let (positions, goals) = (sim.positions(), sim.goals());
        let n = self.robots.len();
        if positions.len() != n || actions.len() != n {
            return Err(PolicyError::TeamSize {
                policy: n,
                agents: positions.len(),
                actions: actions.len(),
            });
        }
        self.broadcasts.clear();
        for (i, (robot, cell)) in self.robots.iter().zip(positions).enumerate() {
            if goals.get(i) != Some(&robot.goal()) {
                return Err(PolicyError::GoalMismatch {
                    robot: i,
                    goal: robot.goal(),
                    expected: goals.get(i).copied(),
                });
            }
            let record = robot.intent(*cell).map_err(|source| PolicyError::Robot {
                robot: i,
                stage: "intent",
                source,
            })?;
            self.broadcasts.push(record);
        }
        self.decisions.clear();
        for (i, ((robot, cell), action)) in self
            .robots
            .iter_mut()
            .zip(positions)
            .zip(actions.iter_mut())
            .enumerate()
        {
            received_records(&self.broadcasts, i, *cell, &mut self.received);
            visible_agents(positions, goals, i, *cell, &mut self.sensed);
            let decision = robot
                .step(*cell, &self.sensed, &self.received)
                .map_err(|source| PolicyError::Robot {
                    robot: i,
                    stage: "step",
                    source,
                })?;
            self.vetoes += usize::from(decision.vetoed);
            self.distance_ranked += usize::from(decision.impatient || decision.deferred);
            self.drawn += usize::from(decision.drawn);
            *action = decision.action;
            self.decisions.push(decision);
        }
        let Some(pibt) = &mut self.pibt else {
            return Ok(());
        };
        let start = Instant::now();
        for (preferences, d) in pibt.preferences_mut().iter_mut().zip(&self.decisions) {
            *preferences = d.preferences;
        }
        pibt.step(sim.grid(), positions, goals, actions)
            .map_err(PolicyError::Shield)?;
        for (action, robot) in actions.iter().zip(&mut self.robots) {
            robot.set_executed(*action);
        }
        self.shield_time += start.elapsed();
        Ok(())
    }
}
