//! Recording and replaying one robot's stream ([`alpha_core::stream`]): [`record`] runs a host
//! simulation of the whole team and keeps what one robot sensed and heard at each step, with its
//! decisions; [`replay`] runs a fresh [`Robot`] on a firmware-sized grid over a stream, as the
//! firmware example does on the microcontroller. [`decision_line`] is the text both print for a
//! decision, so that the outputs compare line by line.

use alpha_core::nn::Precision;
use alpha_core::robot::{Decision, Robot, RobotBuffers};
use alpha_core::stream::{STREAM_MAGIC, StreamError, StreamHeader, StreamStep, read_stream};
use alpha_core::{Action, Cell, FirmwareGrid, HostGrid, Network};

use crate::features::{received_records, visible_agents};
use crate::instance::{Instance, InstanceError};
use crate::model_policy::{ModelPolicy, ModelPolicyError, ModelSettings, TeamBuffers};
use crate::policy::{Policy, PolicyError};
use crate::shield::Shield;
use crate::sim::{Rewards, Simulator};

/// Why a stream cannot be recorded or replayed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotStreamError {
    /// The PIBT shield replaces the robots' actions from outside: a stream of what the robot
    /// senses and hears does not determine its next step.
    #[error("a robot stream cannot be recorded under the pibt shield (use none or veto)")]
    PibtShield,
    /// The recorded robot is not one of the team.
    #[error("robot {robot} is not one of the {agents} agents")]
    NoSuchRobot {
        /// The robot asked for.
        robot: usize,
        /// Agents of the team.
        agents: usize,
    },
    /// The map is larger than the firmware's 64 × 64 grid, or the recording exceeds a stream
    /// capacity.
    #[error("the stream cannot hold {0}")]
    Capacity(&'static str),
    /// The team could not be built.
    #[error(transparent)]
    Team(#[from] ModelPolicyError),
    /// The instance does not fit the map.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// A step of the team failed.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The simulator or a replayed robot refused a step.
    #[error("{0:?}")]
    Core(alpha_core::Error),
    /// The stream cannot be read.
    #[error("{0}")]
    Stream(StreamError),
    /// The stream could not be encoded.
    #[error("cannot encode the stream: {0}")]
    Encode(#[from] postcard::Error),
}

/// A recorded stream with the decisions the recorded robot made in the simulation.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The stream's bytes ([`alpha_core::stream`]'s format).
    pub stream: Vec<u8>,
    /// The robot's decision at each step.
    pub decisions: Vec<Decision>,
}

/// Runs `steps` simulator steps of the team of `instance` (every robot a [`Robot`] of
/// `network`, as in `alpha sim --policy model:`) and records robot `robot`'s inputs and
/// decisions. The episode runs on after the team is solved, so that a stream always has `steps`
/// steps.
///
/// Errors: the PIBT shield, a robot that is not in the team, a map or recording beyond the
/// stream's capacities, and the errors of the team and the simulator.
pub fn record(
    grid: &HostGrid,
    map_nodes: &[Cell],
    network: &Network<'_>,
    instance: &Instance,
    settings: ModelSettings,
    robot: usize,
    steps: usize,
) -> Result<Recording, RobotStreamError> {
    if settings.shield == Shield::Pibt {
        return Err(RobotStreamError::PibtShield);
    }
    let agents = instance.agents();
    let (Some(goal), Ok(id)) = (instance.goals().get(robot), u16::try_from(robot)) else {
        return Err(RobotStreamError::NoSuchRobot { robot, agents });
    };
    let header = StreamHeader {
        magic: STREAM_MAGIC,
        height: u16::try_from(grid.height()).map_err(|_| RobotStreamError::Capacity("the map"))?,
        width: u16::try_from(grid.width()).map_err(|_| RobotStreamError::Capacity("the map"))?,
        obstacles: obstacle_bits(grid)?,
        nodes: heapless::Vec::from_slice(map_nodes).map_err(|_| RobotStreamError::Capacity("the map nodes"))?,
        id,
        goal: *goal,
        horizon: u8::try_from(settings.horizon).map_err(|_| RobotStreamError::Capacity("the horizon"))?,
        collision_checker: settings.shield == Shield::Veto,
        patience: settings.patience,
        fallback: settings.fallback,
        ties: settings.ties,
        confidence: settings.confidence,
        unstick: settings.unstick,
        steps: u32::try_from(steps).map_err(|_| RobotStreamError::Capacity("the steps"))?,
    };
    let mut stream = postcard::to_allocvec(&header)?;
    let mut buffers = TeamBuffers::new(agents, grid.cell_count(), network.needs_full_layers());
    let mut policy = ModelPolicy::new(grid, map_nodes, network, instance.goals(), settings, &mut buffers)?;
    let mut sim = Simulator::new(grid.clone(), instance, Rewards::default())?;
    let mut actions = vec![Action::Wait; agents];
    let (mut sensed, mut received) = (Vec::new(), Vec::new());
    let mut decisions = Vec::with_capacity(steps);
    for _ in 0..steps {
        policy.act(&sim, &mut actions)?;
        let position = sim.positions()[robot];
        visible_agents(sim.positions(), sim.goals(), robot, position, &mut sensed);
        received_records(policy.broadcasts(), robot, position, &mut received);
        let step = StreamStep {
            position,
            sensed: heapless::Vec::from_slice(&sensed).map_err(|_| RobotStreamError::Capacity("the sensed agents"))?,
            received: heapless::Vec::from_slice(&received)
                .map_err(|_| RobotStreamError::Capacity("the received records"))?,
        };
        stream.extend_from_slice(&postcard::to_allocvec(&step)?);
        decisions.push(policy.decisions()[robot]);
        sim.step(&actions).map_err(RobotStreamError::Core)?;
    }
    Ok(Recording { stream, decisions })
}

/// The obstacle bitmap of a stream header (bit `i % 8` of byte `i / 8` is cell `i`).
fn obstacle_bits(
    grid: &HostGrid,
) -> Result<heapless::Vec<u8, { alpha_core::stream::MAX_MAP_BYTES }>, RobotStreamError> {
    let cells = grid.cell_count();
    let mut bits = heapless::Vec::new();
    bits.resize(cells.div_ceil(8), 0)
        .map_err(|_| RobotStreamError::Capacity("a map larger than 64 × 64 cells"))?;
    for index in (0..cells).filter(|i| !grid.is_free_index(*i)) {
        if let Some(byte) = bits.get_mut(index / 8) {
            *byte |= 1 << (index % 8);
        }
    }
    Ok(bits)
}

/// Replays `stream` through one [`Robot`] of `network` at `precision` on a [`FirmwareGrid`],
/// exactly as the firmware example does, and returns its decision at every step.
///
/// Errors: a stream that cannot be read, and the robot's errors.
pub fn replay(stream: &[u8], network: &Network<'_>, precision: Precision) -> Result<Vec<Decision>, RobotStreamError> {
    let (header, mut reader) = read_stream(stream).map_err(RobotStreamError::Stream)?;
    let grid: FirmwareGrid = header.grid().map_err(RobotStreamError::Stream)?;
    let cells = grid.cell_count();
    let (mut goal_field, mut agent_field, mut queue) = (vec![0; cells], vec![0; cells], vec![0; cells]);
    let buffers = RobotBuffers {
        goal_field: &mut goal_field,
        agent_field: &mut agent_field,
        queue: &mut queue,
        full_layers: None,
    };
    let mut robot = Robot::new(
        &grid,
        &header.nodes,
        network,
        header.goal,
        header.config(precision),
        buffers,
    )
    .map_err(RobotStreamError::Core)?;
    let mut decisions = Vec::new();
    while let Some(step) = reader.next_step().map_err(RobotStreamError::Stream)? {
        let decision = robot
            .step(step.position, &step.sensed, &step.received)
            .map_err(RobotStreamError::Core)?;
        decisions.push(decision);
    }
    Ok(decisions)
}

/// One decision as the firmware example logs it: `step K action A proposed P vetoed B logits
/// L0 L1 L2 L3 L4`, with the actions as their indices and the logits as the decimal bits of
/// their `f32`s, so that equal lines mean bit-identical decisions.
pub fn decision_line(step: usize, decision: &Decision) -> String {
    let logits: Vec<String> = decision.output.logits.iter().map(|l| l.to_bits().to_string()).collect();
    format!(
        "step {step} action {} proposed {} vetoed {} logits {}",
        decision.action.index(),
        decision.proposed.index(),
        decision.vetoed,
        logits.join(" ")
    )
}
