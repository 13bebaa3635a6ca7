//! Running an episode, and its record: a JSON file that replays to the same states.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use alpha_core::{Action, Cell, CellSlot, HostGrid, Outcome, resolve_joint_move};
use serde::{Deserialize, Serialize};

use crate::file::{self, FileError};
use crate::instance::{Instance, InstanceError};
use crate::movingai::{FormatError, MovingAiMap};
use crate::policy::{Policy, PolicyError};
use crate::sim::{EpisodeMetrics, Simulator};

/// What is wrong with an episode record, or with reading or writing one.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// Reading or writing the record file failed.
    #[error(transparent)]
    Io(#[from] FileError),
    /// The file is not the JSON of an episode record.
    #[error("{}: not an episode record", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The JSON error (with its line and column).
        #[source]
        source: serde_json::Error,
    },
    /// The record could not be encoded as JSON.
    #[error("the episode record cannot be encoded as JSON")]
    Encode(#[source] serde_json::Error),
    /// The map embedded in the record is malformed.
    #[error("the map embedded in the record is malformed")]
    Map(#[source] FormatError),
    /// A recorded step cannot be replayed (an action list of the wrong length, a start off the map).
    #[error("step {step}: cannot be replayed")]
    Replay {
        /// The 0-based step.
        step: usize,
        /// The collision checker's error.
        #[source]
        source: alpha_core::Error,
    },
    /// Replaying a step gave other outcomes than the recorded ones.
    #[error("step {step}: replayed outcomes differ from the recorded ones")]
    OutcomesDiffer {
        /// The 0-based step.
        step: usize,
    },
}

/// Why [`run_episode`] stopped before the episode ended.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EpisodeError {
    /// The instance does not fit the grid.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// The simulator refused a joint move.
    #[error(transparent)]
    Simulator(#[from] alpha_core::Error),
    /// The policy could not choose the actions.
    #[error(transparent)]
    Policy(#[from] PolicyError),
}

/// One joint step as recorded: what each agent chose and what happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedStep {
    /// Each agent's chosen action.
    pub actions: Vec<Action>,
    /// Each agent's outcome.
    pub outcomes: Vec<Outcome>,
}

/// Everything needed to replay and draw an episode: the map itself (MovingAI rows), the
/// instance, every joint action with its outcomes, and the metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Name of the map (its file name when read from a file).
    pub map_name: String,
    /// The map's rows in MovingAI characters, row 0 first.
    pub map: Vec<String>,
    /// Start of each agent, `[row, col]`.
    pub starts: Vec<Cell>,
    /// Goal of each agent, `[row, col]`.
    pub goals: Vec<Cell>,
    /// Name of the policy that acted.
    pub policy: String,
    /// The joint steps, in order.
    pub steps: Vec<RecordedStep>,
    /// The episode's metrics.
    pub metrics: EpisodeMetrics,
}

impl EpisodeRecord {
    /// The map as a grid.
    pub fn grid(&self) -> Result<HostGrid, RecordError> {
        let text = format!(
            "type octile\nheight {}\nwidth {}\nmap\n{}\n",
            self.map.len(),
            self.map.first().map_or(0, String::len),
            self.map.join("\n")
        );
        MovingAiMap::parse(&text, Path::new(&self.map_name))
            .and_then(|map| map.grid())
            .map_err(RecordError::Map)
    }

    /// Replays the recorded actions through the collision checker from the starts and returns
    /// the states (`states[0]` = starts, one more per step); fails if an outcome differs from
    /// the recorded one.
    pub fn replay(&self) -> Result<Vec<Vec<Cell>>, RecordError> {
        let grid = self.grid()?;
        let n = self.starts.len();
        let mut scratch = vec![CellSlot::EMPTY; grid.cell_count()];
        let mut states = vec![self.starts.clone()];
        let mut next = vec![Cell::new(0, 0); n];
        let mut outcomes = vec![Outcome::Waited; n];
        for (t, step) in self.steps.iter().enumerate() {
            let here = states.last().map_or(&self.starts, |s| s);
            resolve_joint_move(
                &grid,
                here,
                &self.goals,
                &step.actions,
                &mut scratch,
                &mut next,
                &mut outcomes,
            )
            .map_err(|source| RecordError::Replay { step: t, source })?;
            if outcomes != step.outcomes {
                return Err(RecordError::OutcomesDiffer { step: t });
            }
            states.push(next.clone());
        }
        Ok(states)
    }

    /// Reads a record from a JSON file.
    pub fn read(path: &Path) -> Result<Self, RecordError> {
        let bytes = file::read(path)?;
        serde_json::from_slice(&bytes).map_err(|source| RecordError::Json {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Writes the record as JSON (to a temporary file first, then renamed into place).
    pub fn write(&self, path: &Path) -> Result<(), RecordError> {
        let text = serde_json::to_string(self).map_err(RecordError::Encode)?;
        Ok(file::write(path, text.as_bytes())?)
    }
}

/// The result of [`run_episode`].
#[derive(Debug, Clone)]
pub struct Episode {
    /// The metrics.
    pub metrics: EpisodeMetrics,
    /// Wall time per joint step, policy and simulator, in microseconds.
    pub step_time_us: f64,
    /// Of that, the policy's share (choosing the team's actions), in microseconds per step; the
    /// simulator's is [`EpisodeMetrics::sim_time_us`].
    pub policy_time_us: f64,
    /// The joint steps, when recording was asked for.
    pub steps: Option<Vec<RecordedStep>>,
}

/// Runs `policy` in a fresh simulator until success or `limit` steps.
pub fn run_episode(
    grid: &HostGrid,
    instance: &Instance,
    policy: &mut dyn Policy,
    limit: usize,
    record: bool,
) -> Result<Episode, EpisodeError> {
    let mut sim = Simulator::new(grid.clone(), instance, Default::default())?;
    let mut actions = vec![Action::Wait; instance.agents()];
    let mut steps = record.then(Vec::new);
    let start = Instant::now();
    let mut policy_time = Duration::ZERO;
    while !sim.solved() && sim.steps() < limit {
        let choosing = Instant::now();
        policy.act(&sim, &mut actions)?;
        policy_time += choosing.elapsed();
        let report = sim.step(&actions)?;
        if let Some(steps) = steps.as_mut() {
            steps.push(RecordedStep {
                actions: actions.clone(),
                outcomes: report.outcomes.to_vec(),
            });
        }
    }
    let metrics = sim.metrics(limit);
    let per_step = |time: Duration| time.as_secs_f64() * 1e6 / sim.steps().max(1) as f64;
    Ok(Episode {
        metrics,
        step_time_us: per_step(start.elapsed()),
        policy_time_us: per_step(policy_time),
        steps,
    })
}
