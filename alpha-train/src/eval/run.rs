//! Running a suite: every (episode, policy) job once, in parallel, each finished row appended
//! to `episodes.csv` at once; `--resume` skips what is there, `--shard I/N` takes every N-th job.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use alpha_core::capacity::MAX_AGENTS;
use alpha_core::{Blob, HostGrid, Network, Thinning};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::episodes::{self, EpisodeOutcome, EpisodeRow, EpisodesError};
use super::policy::{LoadedPolicy, PolicySpec};
use super::suite::{EpisodeSpec, Suite, SuiteError};
use crate::episode::{Episode, EpisodeError, RecordedStep, run_episode};
use crate::expert::SolveOutcome;
use crate::expert::plan_policy::PlanPolicy;
use crate::features::MapFeatures;
use crate::file::{self, FileError};
use crate::instance::Instance;
use crate::model_policy::{ModelPolicy, ModelSettings, TeamBuffers};
use crate::policy::{GoalFields, Pibt, Policy, ShortestPath, Stay};
use crate::shield::{EscapeStats, Shield};
use crate::sim::EpisodeMetrics;

/// `episodes.csv` in a run's folder.
pub const EPISODES_FILE: &str = "episodes.csv";
/// `run.json` in a run's folder: the suite and policies the rows belong to.
pub const RUN_FILE: &str = "run.json";

/// Every N-th job of a run: `--shard I/N` runs the jobs whose number is `I` modulo `N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

/// What a run's folder holds besides its rows: what they were made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The suite.
    pub suite: Suite,
    /// The policies, by label, with their blob checksums and planner time limits.
    pub policies: Vec<PolicyInfo>,
    /// The shard of this folder, if it holds one.
    pub shard: Option<Shard>,
}

/// A policy's identity in [`RunInfo`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyInfo {
    /// Canonical `--policy` spelling.
    pub label: String,
    /// CRC-32 of a model's blob file.
    pub checksum: String,
    /// A planner's time limit in seconds (0 for the others).
    pub time_limit_s: f64,
}

impl PolicyInfo {
    /// The identity of a loaded policy.
    pub fn of(policy: &LoadedPolicy) -> PolicyInfo {
        PolicyInfo {
            label: policy.label.clone(),
            checksum: policy.checksum.clone(),
            time_limit_s: policy.time_limit.map_or(0.0, |t| t.as_secs_f64()),
        }
    }
}

impl RunInfo {
    /// Reads `run.json` of a run folder.
    pub fn read(dir: &Path) -> Result<RunInfo, EvalError> {
        let path = dir.join(RUN_FILE);
        let bytes = file::read(&path)?;
        serde_json::from_slice(&bytes).map_err(|e| EvalError::RunFile {
            path,
            message: e.to_string(),
        })
    }

    /// Writes `run.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| EvalError::RunFile {
            path: dir.join(RUN_FILE),
            message: e.to_string(),
        })?;
        Ok(file::write(&dir.join(RUN_FILE), text.as_bytes())?)
    }
}

/// How a run goes.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The run's folder.
    pub out: PathBuf,
    /// Worker threads (at least 1).
    pub threads: usize,
    /// Continue the run in `out`, skipping its finished rows.
    pub resume: bool,
    /// Run only this shard of the jobs.
    pub shard: Option<Shard>,
    /// Draw a progress bar on standard error.
    pub progress: bool,
}

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The suite or one of its episodes is broken.
    #[error(transparent)]
    Suite(#[from] SuiteError),
    /// A file of the run could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// A map or scenario file could not be written.
    #[error(transparent)]
    Format(#[from] crate::movingai::FormatError),
    /// `episodes.csv` is malformed.
    #[error(transparent)]
    Episodes(#[from] EpisodesError),
    /// `run.json` is malformed.
    #[error("{}: {message}", path.display())]
    RunFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// `--out` already holds a run, or `--resume` was asked of a folder with another run.
    #[error("{}: {message}", dir.display())]
    Folder {
        /// The run folder.
        dir: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An episode failed for a reason that is not the policy's performance (a bug or a broken
    /// blob).
    #[error("episode {episode} ({block}, {instance}, {agents} agents), policy {policy}: {source}")]
    Episode {
        /// The episode.
        episode: usize,
        /// Its block.
        block: String,
        /// Its instance.
        instance: String,
        /// Its team size.
        agents: usize,
        /// The policy.
        policy: String,
        /// Why.
        #[source]
        source: anyhow::Error,
    },
    /// A model's blob does not make a network.
    #[error("policy {policy}: the model blob: {source}")]
    Model {
        /// The policy.
        policy: String,
        /// Why.
        #[source]
        source: alpha_core::BlobError,
    },
    /// The worker threads could not be started.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// Why.
        message: String,
    },
}

/// A policy ready for episodes: a model's network is built once and shared by all threads.
struct Runner<'a> {
    policy: &'a LoadedPolicy,
    network: Option<Network<'a>>,
}

/// One (episode, policy) job.
#[derive(Debug, Clone, Copy)]
struct Job {
    spec: EpisodeSpec,
    policy: usize,
}

/// Runs every job of `suite` × `policies` not yet in `options.out` and returns all rows of the
/// run folder, sorted by episode and then policy.
pub fn run(suite: &Suite, policies: &[LoadedPolicy], options: &RunOptions) -> Result<Vec<EpisodeRow>, EvalError> {
    let info = RunInfo {
        suite: suite.clone(),
        policies: policies.iter().map(PolicyInfo::of).collect(),
        shard: options.shard,
    };
    let csv = options.out.join(EPISODES_FILE);
    let finished = prepare_folder(&options.out, &info, options.resume)?;
    let done: HashSet<(usize, String)> = finished.iter().map(|r| (r.episode, r.policy.clone())).collect();
    let jobs: Vec<Job> = suite
        .episodes()
        .into_iter()
        .flat_map(|spec| (0..policies.len()).map(move |policy| Job { spec, policy }))
        .enumerate()
        .filter(|(j, _)| options.shard.is_none_or(|s| j % s.count == s.index))
        .map(|(_, job)| job)
        .filter(|job| !done.contains(&(job.spec.index, policies[job.policy].label.clone())))
        .collect();
    let blobs = policies.iter().map(read_blob).collect::<Result<Vec<_>, _>>()?;
    let runners = policies
        .iter()
        .zip(&blobs)
        .map(|(policy, blob)| Runner::new(policy, blob.as_ref()))
        .collect::<Result<Vec<_>, _>>()?;
    let bar = progress_bar(jobs.len(), options.progress);
    let solved = Mutex::new((0usize, 0usize));
    let writer = Mutex::new(());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.max(1))
        .build()
        .map_err(|e| EvalError::Threads {
            threads: options.threads,
            message: e.to_string(),
        })?;
    let new_rows: Vec<EpisodeRow> = pool.install(|| {
        jobs.par_iter()
            .map(|job| {
                let (row, _) = run_job(suite, job.spec, &runners[job.policy], false)?;
                {
                    let _guard = writer.lock().unwrap_or_else(|e| e.into_inner());
                    episodes::append_row(&csv, &row)?;
                }
                let mut counts = solved.lock().unwrap_or_else(|e| e.into_inner());
                counts.0 += usize::from(row.success);
                counts.1 += usize::from(row.outcome.counts());
                bar.set_message(format!("SR so far {:.3}", counts.0 as f64 / counts.1.max(1) as f64));
                bar.inc(1);
                Ok(row)
            })
            .collect::<Result<Vec<_>, EvalError>>()
    })?;
    bar.finish_and_clear();
    let mut rows = finished;
    rows.extend(new_rows);
    let labels: Vec<&str> = policies.iter().map(|p| p.label.as_str()).collect();
    sort_rows(&mut rows, &labels);
    episodes::write_rows(&csv, &rows)?;
    Ok(rows)
}

/// Sorts rows by episode, then in the order of the policy `labels`.
pub fn sort_rows(rows: &mut [EpisodeRow], labels: &[&str]) {
    let order = |label: &str| labels.iter().position(|l| *l == label).unwrap_or(usize::MAX);
    rows.sort_by_key(|r| (r.episode, order(&r.policy)));
}

/// Makes the run folder, or checks it for `--resume`; returns the rows already finished there.
fn prepare_folder(dir: &Path, info: &RunInfo, resume: bool) -> Result<Vec<EpisodeRow>, EvalError> {
    let folder = |message: String| EvalError::Folder {
        dir: dir.to_path_buf(),
        message,
    };
    let csv = dir.join(EPISODES_FILE);
    if dir.join(RUN_FILE).exists() {
        if !resume {
            return Err(folder(
                "already holds a run: continue it with --resume, or give another --out".to_owned(),
            ));
        }
        let before = RunInfo::read(dir)?;
        if before.suite != info.suite {
            return Err(folder(format!(
                "holds a run of another suite ({}) or of other blocks, team sizes or instances",
                before.suite.name
            )));
        }
        if before.shard != info.shard {
            return Err(folder(format!(
                "holds shard {:?}, not {:?}",
                before.shard.map(|s| format!("{}/{}", s.index, s.count)),
                info.shard.map(|s| format!("{}/{}", s.index, s.count))
            )));
        }
        for policy in &info.policies {
            if let Some(old) = before.policies.iter().find(|p| p.label == policy.label)
                && old != policy
            {
                return Err(folder(format!(
                    "policy {} ran there with another blob or time limit ({} / {} s, now {} / {} s)",
                    policy.label, old.checksum, old.time_limit_s, policy.checksum, policy.time_limit_s
                )));
            }
        }
        let mut merged = before.clone();
        for policy in &info.policies {
            if !merged.policies.iter().any(|p| p.label == policy.label) {
                merged.policies.push(policy.clone());
            }
        }
        let rows = if csv.exists() {
            episodes::read_rows(&csv)?
        } else {
            Vec::new()
        };
        // Rewrite the rows without a half-written last line before appending to them.
        episodes::write_rows(&csv, &rows)?;
        merged.write(dir)?;
        return Ok(rows);
    }
    if resume {
        return Err(folder("holds no run to resume (no run.json)".to_owned()));
    }
    std::fs::create_dir_all(dir).map_err(|source| FileError {
        path: dir.to_path_buf(),
        op: "create",
        source,
    })?;
    info.write(dir)?;
    episodes::write_rows(&csv, &[])?;
    Ok(Vec::new())
}

/// A model policy's blob, parsed (`None` for other policies).
fn read_blob(policy: &LoadedPolicy) -> Result<Option<Blob<'_>>, EvalError> {
    policy
        .blob
        .as_deref()
        .map(Blob::read)
        .transpose()
        .map_err(|source| EvalError::Model {
            policy: policy.label.clone(),
            source,
        })
}

impl<'a> Runner<'a> {
    /// The runner of `policy`, with the network of its parsed blob.
    fn new(policy: &'a LoadedPolicy, blob: Option<&Blob<'a>>) -> Result<Self, EvalError> {
        let network = blob.map(Network::new).transpose().map_err(|source| EvalError::Model {
            policy: policy.label.clone(),
            source,
        })?;
        Ok(Runner { policy, network })
    }
}

fn progress_bar(len: usize, visible: bool) -> ProgressBar {
    if !visible {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len as u64);
    let template = "{bar:40} {pos}/{len} episodes, {elapsed} elapsed, eta {eta}, {msg}";
    bar.set_style(ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    bar
}

/// One episode with one policy; with `record`, also its joint steps and its map and instance.
fn run_job(
    suite: &Suite,
    spec: EpisodeSpec,
    runner: &Runner<'_>,
    record: bool,
) -> Result<(EpisodeRow, Option<Recorded>), EvalError> {
    let block = &suite.blocks[spec.block];
    let policy = runner.policy;
    let episode_error = |source: anyhow::Error| EvalError::Episode {
        episode: spec.index,
        block: block.name.clone(),
        instance: spec.instance_name(suite),
        agents: spec.agents,
        policy: policy.label.clone(),
        source,
    };
    let (grid, instance) = spec.build(suite)?;
    let fields = GoalFields::new(&grid, instance.goals()).map_err(|e| episode_error(e.into()))?;
    let lower_bound: usize = fields
        .path_lengths(&grid, instance.starts())
        .into_iter()
        .map(usize::from)
        .sum();
    let mut row = EpisodeRow {
        episode: spec.index,
        suite: suite.name.clone(),
        block: block.name.clone(),
        instance: spec.instance_name(suite),
        agents: spec.agents,
        step_limit: block.step_limit,
        policy: policy.label.clone(),
        checksum: policy.checksum.clone(),
        time_limit_s: policy.time_limit.map_or(0.0, |t| t.as_secs_f64()),
        outcome: EpisodeOutcome::Unsupported,
        success: false,
        makespan: block.step_limit,
        steps: 0,
        arrival_rate: 0.0,
        sum_of_costs: 0,
        lower_bound,
        soc_ratio: 0.0,
        attempted_collisions: 0,
        agent_stops: 0,
        executed_collisions: 0,
        vetoes: 0,
        vetoes_per_agent_step: 0.0,
        policy_us_per_agent_step: 0.0,
        sim_us_per_agent_step: 0.0,
        shield_us_per_agent_step: 0.0,
        planner_s: 0.0,
        note: String::new(),
    };
    let limit = block.step_limit;
    let mut planner_failure = None;
    let result: Option<(Episode, usize, Duration)> = match &policy.spec {
        PolicySpec::ShortestPath(Shield::Pibt) => {
            let mut p = Pibt::new(&grid, instance.goals(), spec.index as u64).map_err(|e| episode_error(e.into()))?;
            let episode = episode(&grid, &instance, &mut p, limit, record).map_err(episode_error)?;
            Some((episode, 0, p.shield_time()))
        }
        PolicySpec::Pibt(options) => {
            let mut p = Pibt::new(&grid, instance.goals(), spec.index as u64)
                .map(|p| p.with_ties(options.ties).with_tie_break(options.priority))
                .map_err(|e| episode_error(e.into()))?;
            if let Some(escape) = options.escape {
                p = p.with_escape(&grid, escape).map_err(|e| episode_error(e.into()))?;
            }
            let episode = episode(&grid, &instance, &mut p, limit, record).map_err(episode_error)?;
            row.note = escape_note(p.escape_stats()).unwrap_or_default();
            Some((episode, 0, p.shield_time()))
        }
        PolicySpec::ShortestPath(shield) => {
            let mut p = match shield {
                Shield::Veto => ShortestPath::with_veto(&grid, instance.goals()),
                _ => ShortestPath::new(&grid, instance.goals()),
            }
            .map_err(|e| episode_error(e.into()))?;
            let episode = episode(&grid, &instance, &mut p, limit, record).map_err(episode_error)?;
            Some((episode, p.vetoes(), Duration::ZERO))
        }
        PolicySpec::Expert(expert) => {
            let time_limit = policy.time_limit.unwrap_or_default();
            let report = expert.planner().plan(&grid, &instance, time_limit, 0);
            row.planner_s = report.elapsed.as_secs_f64();
            let mut p: Box<dyn Policy> = match report.outcome {
                SolveOutcome::Solved(plan) => {
                    Box::new(PlanPolicy::new(&grid, &instance, plan).map_err(|e| episode_error(e.into()))?)
                }
                SolveOutcome::Timeout => {
                    planner_failure = Some((EpisodeOutcome::PlannerTimeout, format!("no plan within {time_limit:?}")));
                    Box::new(Stay)
                }
                SolveOutcome::NoSolution => {
                    planner_failure = Some((EpisodeOutcome::PlannerNoSolution, "no solution exists".to_owned()));
                    Box::new(Stay)
                }
                SolveOutcome::InvalidInstance(e) => return Err(episode_error(e.into())),
            };
            Some((
                episode(&grid, &instance, p.as_mut(), limit, record).map_err(episode_error)?,
                0,
                Duration::ZERO,
            ))
        }
        PolicySpec::Model(model) => match (&runner.network, unsupported(&grid, &instance)) {
            (_, Err(why)) => {
                row.note = why;
                None
            }
            (None, _) => return Err(episode_error(anyhow::anyhow!("the model's network was not built"))),
            (Some(network), Ok(features)) => {
                let settings = ModelSettings {
                    precision: model.precision,
                    choice: model.choice,
                    shield: model.shield,
                    patience: model.patience,
                    fallback: model.fallback,
                    ties: model.ties,
                    confidence: model.confidence,
                    unstick: model.unstick,
                    horizon: model.horizon,
                    escape: model.escape,
                    priority: model.priority,
                };
                let mut buffers = TeamBuffers::new(instance.agents(), grid.cell_count(), network.needs_full_layers());
                let mut p = ModelPolicy::new(
                    &grid,
                    features.graph.nodes(),
                    network,
                    instance.goals(),
                    settings,
                    &mut buffers,
                )
                .map_err(|e| episode_error(e.into()))?;
                let episode = episode(&grid, &instance, &mut p, limit, record).map_err(episode_error)?;
                row.note = model_note(&p, instance.agents() * episode.metrics.steps);
                Some((episode, p.vetoes(), p.shield_time()))
            }
        },
    };
    let Some((episode, vetoes, shield_time)) = result else {
        return Ok((row, None));
    };
    let m = &episode.metrics;
    let agent_steps = (spec.agents * m.steps).max(1) as f64;
    row.outcome = match planner_failure {
        Some((outcome, note)) => {
            row.note = note;
            outcome
        }
        None if m.success => EpisodeOutcome::Solved,
        None => EpisodeOutcome::Failed,
    };
    row.success = m.success;
    row.makespan = m.makespan;
    row.steps = m.steps;
    row.arrival_rate = m.arrival_rate;
    row.sum_of_costs = m.sum_of_costs;
    row.soc_ratio = if lower_bound == 0 {
        1.0
    } else {
        m.sum_of_costs as f64 / lower_bound as f64
    };
    row.attempted_collisions = m.attempted_collisions;
    row.agent_stops = m.agent_stops;
    row.executed_collisions = m.executed_collisions;
    row.vetoes = vetoes;
    row.vetoes_per_agent_step = vetoes as f64 / agent_steps;
    row.policy_us_per_agent_step = episode.policy_time_us / spec.agents.max(1) as f64;
    row.sim_us_per_agent_step = m.sim_time_us / spec.agents.max(1) as f64;
    row.shield_us_per_agent_step = shield_time.as_secs_f64() * 1e6 / agent_steps;
    let metrics = episode.metrics;
    let recorded = episode.steps.map(|steps| Recorded {
        grid,
        instance,
        steps,
        metrics,
    });
    Ok((row, recorded))
}

/// An episode's joint steps with its map and instance, for a picture.
pub struct Recorded {
    /// The map.
    pub grid: HostGrid,
    /// The instance.
    pub instance: Instance,
    /// The joint steps.
    pub steps: Vec<RecordedStep>,
    /// The episode's metrics.
    pub metrics: EpisodeMetrics,
}

/// The episodes table's note on a shield's escapes: none without escapes.
fn escape_note(stats: Option<EscapeStats>) -> Option<String> {
    stats.map(|s| format!("escapes: {s}"))
}

/// The episodes table's note on a model that made `decisions` (agents × steps): the share of
/// them ranked by distance, when any setting ranks so (patience or confidence), the share drawn
/// at the unstick temperature, and the escapes; each only where there is one.
fn model_note(p: &ModelPolicy, decisions: usize) -> String {
    let share = |n: usize| n as f64 / decisions.max(1) as f64;
    let ranked = (p.distance_ranked() > 0)
        .then(|| format!("ranked by distance: {:.3} of decisions", share(p.distance_ranked())));
    let drawn = (p.drawn() > 0).then(|| format!("unstick draws: {:.3} of decisions", share(p.drawn())));
    [ranked, drawn, escape_note(p.escape_stats())]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>()
        .join("; ")
}

/// [`run_episode`] with its error as `anyhow`.
fn episode(
    grid: &HostGrid,
    instance: &Instance,
    policy: &mut dyn Policy,
    limit: usize,
    record: bool,
) -> anyhow::Result<Episode> {
    run_episode(grid, instance, policy, limit, record).map_err(|e: EpisodeError| e.into())
}

/// The map's graph nodes for a model, or why the model cannot run this episode.
fn unsupported(grid: &HostGrid, instance: &Instance) -> Result<MapFeatures, String> {
    if instance.agents() > MAX_AGENTS {
        return Err(format!(
            "{} agents: alpha-core's robots hear at most {MAX_AGENTS}",
            instance.agents()
        ));
    }
    MapFeatures::build(grid, Thinning::MedialAxis).map_err(|e| format!("the map's graph: {e}"))
}

/// Runs one job again with its joint steps recorded (for the GIFs of failed episodes).
pub fn record_episode(
    suite: &Suite,
    spec: EpisodeSpec,
    policy: &LoadedPolicy,
) -> Result<(EpisodeRow, Option<Recorded>), EvalError> {
    let blob = read_blob(policy)?;
    run_job(suite, spec, &Runner::new(policy, blob.as_ref())?, true)
}
