//! `episodes.csv`: one row per finished episode, appended the moment it finishes, so that a
//! killed run loses at most the episodes in flight.

use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::file::{self, FileError};

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EpisodeOutcome {
    /// Every agent stood on its goal within the step limit.
    Solved,
    /// The step limit came first.
    Failed,
    /// An `expert:` planner ran out of time before a plan: a failure, counted apart.
    PlannerTimeout,
    /// An `expert:` planner proved there is no plan (every agent waited).
    PlannerNoSolution,
    /// The policy cannot run this episode (a model on more agents or map nodes than alpha-core
    /// holds); left out of the means, reported as `n/a`.
    Unsupported,
}

impl EpisodeOutcome {
    /// Whether the episode counts in the means (everything but [`EpisodeOutcome::Unsupported`]).
    pub fn counts(self) -> bool {
        self != EpisodeOutcome::Unsupported
    }
}

/// One row of `episodes.csv`: the instance's identity, the policy's identity and every metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Position of the episode in the suite ([`super::Suite::episodes`]).
    pub episode: usize,
    /// The suite's name.
    pub suite: String,
    /// The block (map family and size, or map file).
    pub block: String,
    /// The instance within the block: `seed N` or the scenario file.
    pub instance: String,
    /// Team size.
    pub agents: usize,
    /// Step limit.
    pub step_limit: usize,
    /// The policy's canonical `--policy` spelling.
    pub policy: String,
    /// CRC-32 of a model's blob file (empty for other policies).
    pub checksum: String,
    /// A planner's time limit in seconds (0 for a policy that does not plan).
    pub time_limit_s: f64,
    /// How it ended.
    pub outcome: EpisodeOutcome,
    /// SR: all agents on their goals within the limit.
    pub success: bool,
    /// MS: steps until all were on their goals, the step limit on failure.
    pub makespan: usize,
    /// Joint steps simulated.
    pub steps: usize,
    /// AR: fraction of agents on their goals at the end.
    pub arrival_rate: f64,
    /// Sum of costs (see [`crate::sim::EpisodeMetrics::sum_of_costs`]).
    pub sum_of_costs: usize,
    /// Lower bound of the sum of costs: the sum of the agents' shortest-path lengths.
    pub lower_bound: usize,
    /// `sum_of_costs / lower_bound` (1 when the bound is 0).
    pub soc_ratio: f64,
    /// Moves the simulator refused (obstacles, map edges, other agents).
    pub attempted_collisions: usize,
    /// Of those, the moves refused because of another agent: the resolver's stops.
    pub agent_stops: usize,
    /// Collisions in executed states: must be 0.
    pub executed_collisions: usize,
    /// Moves the robots' own collision checker turned into waits.
    pub vetoes: usize,
    /// `vetoes / (agents × steps)`.
    pub vetoes_per_agent_step: f64,
    /// Wall time of the policy per agent-step, microseconds (varies between runs).
    pub policy_us_per_agent_step: f64,
    /// Wall time of the simulator per agent-step, microseconds (varies between runs).
    pub sim_us_per_agent_step: f64,
    /// Wall time of the PIBT shield per agent-step, microseconds, part of the policy's (0 for
    /// the other shields; varies between runs; absent in the rows of earlier runs).
    #[serde(default)]
    pub shield_us_per_agent_step: f64,
    /// Wall time of an expert's planner, seconds (0 for other policies; varies between runs).
    pub planner_s: f64,
    /// Why an episode is unsupported or a planner failed; for a model the share of its
    /// decisions ranked by distance (patience, confidence) and for a PIBT shield its escapes;
    /// empty otherwise.
    pub note: String,
}

impl EpisodeRow {
    /// The row with its wall times zeroed: what must be equal between two runs of one suite.
    pub fn without_timings(&self) -> EpisodeRow {
        EpisodeRow {
            policy_us_per_agent_step: 0.0,
            sim_us_per_agent_step: 0.0,
            shield_us_per_agent_step: 0.0,
            planner_s: 0.0,
            ..self.clone()
        }
    }
}

/// Why `episodes.csv` could not be read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EpisodesError {
    /// Reading or writing failed.
    #[error(transparent)]
    File(#[from] FileError),
    /// A row is malformed.
    #[error("{}:{line}: {message}", path.display())]
    Row {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// The rows of an `episodes.csv`. A last line without its newline is the row a killed run was
/// writing: it is dropped (the episode runs again). Any other malformed row is an error.
pub fn read_rows(path: &Path) -> Result<Vec<EpisodeRow>, EpisodesError> {
    let bytes = file::read(path)?;
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(end) => &bytes[..=end],
        None => &bytes[..0],
    };
    let mut reader = csv::Reader::from_reader(complete);
    let mut rows = Vec::new();
    for (k, record) in reader.deserialize().enumerate() {
        let row: EpisodeRow = record.map_err(|e| EpisodesError::Row {
            path: path.to_path_buf(),
            line: k + 2,
            message: e.to_string(),
        })?;
        rows.push(row);
    }
    Ok(rows)
}

/// The CSV text of `rows`, header first.
pub fn to_csv(rows: &[EpisodeRow]) -> Result<Vec<u8>, EpisodesError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer
            .serialize(row)
            .map_err(|e| csv_error(e, Path::new("episodes.csv")))?;
    }
    writer
        .into_inner()
        .map_err(|e| csv_error(e.into_error().into(), Path::new("episodes.csv")))
}

/// Writes `rows` to `path` at once (a temporary file renamed over it).
pub fn write_rows(path: &Path, rows: &[EpisodeRow]) -> Result<(), EpisodesError> {
    Ok(file::write(path, &to_csv(rows)?)?)
}

/// Appends one row to `path` (an existing file; the header goes first when it is empty) and
/// flushes it to the file.
pub fn append_row(path: &Path, row: &EpisodeRow) -> Result<(), EpisodesError> {
    let io = |source| {
        EpisodesError::File(FileError {
            path: path.to_path_buf(),
            op: "append to",
            source,
        })
    };
    let mut file = OpenOptions::new().append(true).open(path).map_err(io)?;
    let empty = file.metadata().map_err(io)?.len() == 0;
    let mut writer = csv::WriterBuilder::new().has_headers(empty).from_writer(Vec::new());
    writer.serialize(row).map_err(|e| csv_error(e, path))?;
    let line = writer
        .into_inner()
        .map_err(|e| csv_error(e.into_error().into(), path))?;
    file.write_all(&line).map_err(io)?;
    file.flush().map_err(io)
}

fn csv_error(e: csv::Error, path: &Path) -> EpisodesError {
    EpisodesError::Row {
        path: path.to_path_buf(),
        line: e.position().map_or(0, |p| p.line() as usize),
        message: e.to_string(),
    }
}
