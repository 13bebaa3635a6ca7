//! `alpha data gen`'s library side: instances from a generator mix, solved by an expert, replayed
//! in the simulator, every agent-step observed by [`TeamObserver`] and written with
//! [`DataWriter`].

use std::fmt;
use std::path::Path;
use std::time::{Duration, Instant};

use alpha_core::{Action, HostGrid, Outcome, Thinning};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::format::{DataError, DataHeader, DataWriter, EncodedEpisode, EpisodeEncoder, EpisodeInfo, Label};
use super::stats::LabelStats;
use crate::eval::run::Shard;
use crate::expert::plan_policy::PlanPolicy;
use crate::expert::validate::{PlanError, metrics};
use crate::expert::{Plan, SolveOutcome, SolveReport, lacam, lns, odrm};
use crate::features::{ObserveError, TeamObserver};
use crate::generate::{GenerateError, MapKind, generate};
use crate::instance::{Instance, InstanceError, SampleError, sample_instance};
use crate::policy::{Policy, PolicyError};
use crate::sim::{Rewards, Simulator};

/// The expert planner whose plans become the labels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Expert {
    /// LaCAM: the first plan found (deterministic for a seed).
    Lacam,
    /// LaCAM\*: LaCAM refined until the time limit (anytime: the plan depends on how far the
    /// refinement got, so files are reproducible only where the search ends before the limit).
    LacamStar,
    /// LaCAM's first plan refined by LNS until the time limit (anytime, as `LacamStar`).
    LacamLns,
    /// ODrM\* with heuristic inflation `eps` (deterministic).
    Odrm {
        /// Inflation, at least 1 (1 = optimal).
        eps: f64,
    },
}

impl Expert {
    /// Solves `instance` within `time_limit`; `seed` seeds LaCAM's tie-breaks.
    pub fn solve(&self, grid: &HostGrid, instance: &Instance, time_limit: Duration, seed: u64) -> SolveOutcome {
        self.plan(grid, instance, time_limit, seed).outcome
    }

    /// [`solve`](Self::solve) with the planner's whole report (its time, for the evaluation).
    pub fn plan(&self, grid: &HostGrid, instance: &Instance, time_limit: Duration, seed: u64) -> SolveReport {
        self.plan_with(grid, instance, time_limit, seed, None)
    }

    /// [`plan`](Self::plan) with LaCAM's successor generation set by `switches` (`None`: the
    /// planner's default, [`lacam::Switches::default`] or [`lns::DEFAULT_SWITCHES`]; ODrM\*
    /// ignores it).
    pub fn plan_with(
        &self,
        grid: &HostGrid,
        instance: &Instance,
        time_limit: Duration,
        seed: u64,
        switches: Option<lacam::Switches>,
    ) -> SolveReport {
        match *self {
            Expert::Odrm { eps } => odrm::solve(grid, instance, &odrm::OdrmConfig { eps, time_limit }),
            Expert::Lacam | Expert::LacamStar => {
                let mut config = lacam::LacamConfig::new(time_limit, seed);
                config.star = *self == Expert::LacamStar;
                config.switches = switches.unwrap_or(config.switches);
                lacam::solve(grid, instance, &config)
            }
            Expert::LacamLns => {
                let mut config = lns::LnsConfig::new(time_limit, seed);
                config.switches = switches.unwrap_or(config.switches);
                lns::solve(grid, instance, &config, &mut |_| {})
            }
        }
    }

    /// The successor generation this expert's LaCAM uses by default ([`Expert::Odrm`] has none:
    /// [`lacam::Switches::OFF`]).
    pub fn default_switches(&self) -> lacam::Switches {
        match self {
            Expert::Lacam | Expert::LacamStar => lacam::Switches::default(),
            Expert::LacamLns => lns::DEFAULT_SWITCHES,
            Expert::Odrm { .. } => lacam::Switches::OFF,
        }
    }
}

/// Which samples get a blocking label. The reference code's scope (the default): only an agent
/// idling on its own goal, and only in teams below 32 agents; the label is the simulator's
/// blocking count after the step ([`Simulator::blocking`]) above 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BlockingScope {
    /// Label only agents that wait on their own goal (else every agent that waits).
    pub on_goal_only: bool,
    /// Label only in teams of fewer agents than this (`None`: every team).
    pub below_agents: Option<usize>,
}

impl Default for BlockingScope {
    fn default() -> Self {
        BlockingScope {
            on_goal_only: true,
            below_agents: Some(32),
        }
    }
}

impl BlockingScope {
    /// Whether a team of `agents` gets any blocking label (the detector runs only then).
    pub fn team(&self, agents: usize) -> bool {
        self.below_agents.is_none_or(|limit| agents < limit)
    }

    /// Whether an agent of a labelled team that `waited` (on its goal or not) gets a label.
    pub fn agent(&self, waited: bool, on_goal: bool) -> bool {
        waited && (on_goal || !self.on_goal_only)
    }
}

/// What `alpha data gen` makes: the generator mix, the expert and the labels' settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenConfig {
    /// Map families of the mix.
    pub kinds: Vec<MapKind>,
    /// Map sides of the mix.
    pub sizes: Vec<usize>,
    /// Team sizes of the mix.
    pub agents: Vec<usize>,
    /// Instances in the whole run (all shards together).
    pub instances: usize,
    /// Seed of the run: every instance's map, agents and expert seed derive from it.
    pub seed: u64,
    /// The expert.
    pub expert: Expert,
    /// The expert's time limit per instance.
    pub time_limit: Duration,
    /// LaCAM's successor generation for the LaCAM experts (`None`, also when absent from a
    /// file: the expert's default).
    #[serde(default)]
    pub switches: Option<lacam::Switches>,
    /// Blocking labels' scope.
    pub blocking: BlockingScope,
    /// Cells of path ahead in each intent record.
    pub horizon: usize,
    /// Skeleton thinning of the static graph.
    pub thinning: Thinning,
}

/// One instance of a run: which cell of the mix, and its seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InstanceSpec {
    /// The instance's number in the run, `0..instances`: the episode id.
    pub id: u64,
    /// Map family.
    pub kind: MapKind,
    /// Map side.
    pub size: usize,
    /// Team size.
    pub agents: usize,
    /// Seed of the map, the agents' starts and goals, and the expert.
    pub seed: u64,
}

impl InstanceSpec {
    /// The header of this instance's episode on `grid` (its step count still 0).
    pub fn episode_info(&self, grid: &HostGrid) -> EpisodeInfo {
        EpisodeInfo {
            id: self.id,
            seed: self.seed,
            kind: self.kind,
            size: self.size,
            height: grid.height(),
            width: grid.width(),
            agents: self.agents,
            steps: 0,
        }
    }
}

impl fmt::Display for InstanceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "instance {} ({} {}x{}, {} agents, seed {})",
            self.id, self.kind, self.size, self.size, self.agents, self.seed
        )
    }
}

/// SplitMix64's finaliser: spreads consecutive inputs over all 64 bits. The one seed-derivation
/// step of alpha-train (instances, PPO's environments and updates).
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl GenConfig {
    /// Refuses an empty mix, a team of 0 and 0 instances.
    pub fn check(&self) -> Result<(), GenError> {
        let bad = |what: &str| Err(GenError::Config(what.to_owned()));
        if self.kinds.is_empty() || self.sizes.is_empty() || self.agents.is_empty() {
            return bad("the mix needs at least one map kind, one size and one team size");
        }
        if self.agents.contains(&0) || self.instances == 0 {
            return bad("team sizes and the instance count must be at least 1");
        }
        Ok(())
    }

    /// Instance `id` of the run. The mix cycles through kind × size × team size (team size
    /// fastest), so every cell gets `instances / cells` instances or one more; the seed is a
    /// hash of the run's seed and `id`, so the instances do not meet the evaluation suites'
    /// small seeds, and a larger run extends a smaller one.
    pub fn spec(&self, id: usize) -> InstanceSpec {
        let (na, ns) = (self.agents.len().max(1), self.sizes.len().max(1));
        let cell = id % (na * ns * self.kinds.len().max(1));
        InstanceSpec {
            id: id as u64,
            kind: self.kinds.get(cell / (na * ns)).copied().unwrap_or(MapKind::Room),
            size: self.sizes.get(cell / na % ns).copied().unwrap_or(0),
            agents: self.agents.get(cell % na).copied().unwrap_or(0),
            seed: mix(mix(self.seed) ^ id as u64),
        }
    }

    /// The instance numbers of `shard` (every instance without one): `id ≡ index (mod count)`.
    pub fn ids(&self, shard: Option<Shard>) -> Vec<usize> {
        let Shard { index, count } = shard.unwrap_or(Shard { index: 0, count: 1 });
        (index..self.instances).step_by(count.max(1)).collect()
    }

    /// The header of a file of this run's `shard`.
    pub fn header(&self, shard: Option<Shard>) -> DataHeader {
        DataHeader {
            horizon: self.horizon,
            thinning: self.thinning,
            source: serde_json::json!({ "generator": self, "shard": shard }),
        }
    }
}

/// Why an instance gave no episode (it is counted, not written).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    /// The map has fewer usable free cells than agents.
    Unplaceable,
    /// The expert's time limit ran out.
    Timeout,
    /// The expert proved that no plan exists.
    NoSolution,
}

/// One instance's result.
#[derive(Debug)]
pub struct Generated {
    /// The instance.
    pub spec: InstanceSpec,
    /// Its episode, or why there is none.
    pub episode: Result<EncodedEpisode, Skip>,
    /// Its labels.
    pub stats: LabelStats,
    /// Wall time of the expert.
    pub plan_time: Duration,
    /// Wall time of the replay: simulation, observations and encoding.
    pub record_time: Duration,
    /// The expert plan's sum of costs over its lower bound (`None`: no plan, or a DAgger
    /// rollout, whose executed moves are the policy's).
    pub soc_ratio: Option<f64>,
    /// What a DAgger rollout did (`None` for a demonstration).
    pub rollout: Option<RolloutOutcome>,
}

/// How a DAgger rollout of the policy went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RolloutOutcome {
    /// Every agent reached its goal within the step limit.
    pub solved: bool,
    /// Times the expert planned from the current state (the first plan included): the policy
    /// had left the expert's plan.
    pub plans: usize,
    /// Plans the configured expert could not find in time, made by LaCAM instead.
    pub fallbacks: usize,
    /// Agent-steps off the goal.
    pub off_goal: u64,
    /// Of them, those whose executed move was the expert's label.
    pub agreed: u64,
}

/// Why an instance could not be generated or recorded (a bug or a capacity, not a skip).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InstanceFailure {
    /// The map generator failed.
    #[error(transparent)]
    Map(#[from] GenerateError),
    /// The observer refused its input.
    #[error(transparent)]
    Observe(#[from] ObserveError),
    /// `alpha-core` refused its input (map graph, intent records, joint move).
    #[error(transparent)]
    Core(#[from] alpha_core::Error),
    /// The expert's plan is invalid.
    #[error("the expert's plan: {0}")]
    Plan(#[from] PlanError),
    /// The plan could not be replayed.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The instance does not fit the map.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// The robots of a rollout could not be built.
    #[error(transparent)]
    Robots(#[from] crate::model_policy::ModelPolicyError),
    /// The episode could not be encoded.
    #[error("encoding: {0}")]
    Encode(String),
}

/// Why `alpha data gen` failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GenError {
    /// The settings are unusable.
    #[error("invalid settings: {0}")]
    Config(String),
    /// One instance failed.
    #[error("{spec}: {source}")]
    Instance {
        /// The instance.
        spec: InstanceSpec,
        /// What went wrong.
        #[source]
        source: InstanceFailure,
    },
    /// Writing the file failed.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The worker threads could not start.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// The cause.
        message: String,
    },
}

/// Generates instance `spec`: map, team, expert plan, replay.
pub fn generate_instance(config: &GenConfig, spec: InstanceSpec) -> Result<Generated, GenError> {
    generate_inner(config, spec).map_err(|source| GenError::Instance { spec, source })
}

fn generate_inner(config: &GenConfig, spec: InstanceSpec) -> Result<Generated, InstanceFailure> {
    let grid = generate(spec.kind, spec.size, spec.seed)?;
    let skipped = |why, plan_time| Generated {
        spec,
        episode: Err(why),
        stats: LabelStats::default(),
        plan_time,
        record_time: Duration::ZERO,
        soc_ratio: None,
        rollout: None,
    };
    let instance = match sample_instance(&grid, spec.agents, spec.seed) {
        Ok(instance) => instance,
        Err(SampleError::TooFewFreeCells { .. }) => return Ok(skipped(Skip::Unplaceable, Duration::ZERO)),
    };
    let start = Instant::now();
    let outcome = config
        .expert
        .plan_with(&grid, &instance, config.time_limit, spec.seed, config.switches)
        .outcome;
    let plan_time = start.elapsed();
    let plan = match outcome {
        SolveOutcome::Solved(plan) => plan,
        SolveOutcome::Timeout => return Ok(skipped(Skip::Timeout, plan_time)),
        SolveOutcome::NoSolution => return Ok(skipped(Skip::NoSolution, plan_time)),
        SolveOutcome::InvalidInstance(e) => return Err(e.into()),
    };
    let start = Instant::now();
    let quality = metrics(&grid, &instance, &plan)?;
    let soc_ratio = quality.sum_of_costs as f64 / quality.soc_lower_bound.max(1) as f64;
    let info = spec.episode_info(&grid);
    let (episode, stats) = record_episode(config, &info, grid, &instance, plan)?;
    Ok(Generated {
        spec,
        episode: Ok(episode),
        stats,
        plan_time,
        record_time: start.elapsed(),
        soc_ratio: Some(soc_ratio),
        rollout: None,
    })
}

/// Replays `plan` (validated first) in the simulator from the instance's starts until every
/// agent stands on its goal, and encodes every agent-step: the observation built by
/// [`TeamObserver::observe`] and the plan's action with its flags and blocking label.
pub fn record_episode(
    config: &GenConfig,
    info: &EpisodeInfo,
    grid: HostGrid,
    instance: &Instance,
    plan: Plan,
) -> Result<(EncodedEpisode, LabelStats), InstanceFailure> {
    let mut policy = PlanPolicy::new(&grid, instance, plan)?;
    let steps = policy.plan().paths.first().map_or(0, |p| p.len().saturating_sub(1));
    let mut recorder = StepRecorder::new(config, info, &grid, instance)?;
    let mut sim = Simulator::new(grid, instance, recorder.rewards())?;
    let mut actions = vec![Action::Wait; instance.agents()];
    while sim.steps() < steps && !sim.solved() {
        policy.act(&sim, &mut actions)?;
        recorder.record(&mut sim, &actions, &actions)?;
    }
    Ok(recorder.finish())
}

/// Records an episode step by step: each agent's observation with a label, the executed joint
/// move, the blocking labels and the label statistics. The one recorder of the expert's
/// demonstrations ([`record_episode`]) and of the DAgger rollouts, whose executed moves are the
/// policy's and whose labels are the expert's.
pub struct StepRecorder {
    observer: TeamObserver,
    encoder: EpisodeEncoder,
    stats: LabelStats,
    blocking: BlockingScope,
    labelled_team: bool,
    goals: Vec<alpha_core::Cell>,
    occupied: Vec<bool>,
    width: usize,
    off_goal: u64,
    agreed: u64,
}

impl StepRecorder {
    /// A recorder of the episode `info` of `instance` on `grid`, with `config`'s blocking scope,
    /// intent horizon and thinning.
    pub fn new(
        config: &GenConfig,
        info: &EpisodeInfo,
        grid: &HostGrid,
        instance: &Instance,
    ) -> Result<Self, InstanceFailure> {
        let goals = instance.goals();
        Ok(StepRecorder {
            observer: TeamObserver::new(grid, goals, config.thinning, config.horizon)?,
            encoder: EpisodeEncoder::new(info, goals).map_err(InstanceFailure::Encode)?,
            stats: LabelStats::default(),
            blocking: config.blocking,
            labelled_team: config.blocking.team(instance.agents()),
            goals: goals.to_vec(),
            occupied: vec![false; grid.cell_count()],
            width: grid.width(),
            off_goal: 0,
            agreed: 0,
        })
    }

    /// The simulator's rewards for this recording: the blocking detector runs only for a team
    /// that gets blocking labels.
    pub fn rewards(&self) -> Rewards {
        Rewards {
            detect_blocking: self.labelled_team,
            ..Rewards::default()
        }
    }

    /// Labels every agent's observation at the simulator's state with `labels`, steps the
    /// simulator with `executed` and encodes the step.
    pub fn record(
        &mut self,
        sim: &mut Simulator,
        labels: &[Action],
        executed: &[Action],
    ) -> Result<(), InstanceFailure> {
        let records = self.observer.intents(sim)?;
        let width = self.width;
        let index = |c: alpha_core::Cell| usize::from(c.row) * width + usize::from(c.col);
        for cell in sim.positions() {
            self.occupied[index(*cell)] = true;
        }
        let mut rows = Vec::with_capacity(labels.len());
        for (agent, &action) in labels.iter().enumerate() {
            let obs = self.observer.observe(sim, &records, agent)?;
            let cell = sim.positions()[agent];
            let target = action.apply(cell).filter(|_| action != Action::Wait);
            let label = Label {
                action,
                valid: obs.valid.is_valid(action),
                follow: target.is_some_and(|t| sim.grid().index(t).is_ok() && self.occupied[index(t)]),
                back_step: target.is_some() && target == sim.previous_cells()[agent],
                blocking: None,
            };
            rows.push((obs, label));
        }
        for cell in sim.positions() {
            self.occupied[index(*cell)] = false;
        }
        let before = sim.positions().to_vec();
        let waited: Vec<bool> = sim
            .step(executed)?
            .outcomes
            .iter()
            .map(|o| *o == Outcome::Waited)
            .collect();
        for (agent, (_, label)) in rows.iter_mut().enumerate() {
            let on_goal = before[agent] == self.goals[agent];
            if !on_goal {
                self.off_goal += 1;
                self.agreed += u64::from(executed.get(agent) == Some(&label.action));
            }
            if self.labelled_team && self.blocking.agent(waited[agent], on_goal) {
                label.blocking = Some(sim.blocking()[agent] > 0);
            }
            self.stats.add(label, on_goal);
        }
        self.encoder.push_step(&records, &rows).map_err(InstanceFailure::Encode)
    }

    /// Agent-steps recorded off the goal, and of them those whose executed action was the label.
    pub fn agreement(&self) -> (u64, u64) {
        (self.off_goal, self.agreed)
    }

    /// The encoded episode and its label statistics.
    pub fn finish(self) -> (EncodedEpisode, LabelStats) {
        (self.encoder.finish(), self.stats)
    }
}

/// Totals of a generation run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GenReport {
    /// Instances attempted (this shard's).
    pub instances: usize,
    /// Episodes written.
    pub episodes: usize,
    /// Instances skipped: too few free cells for the team.
    pub unplaceable: usize,
    /// Instances skipped: the expert's time limit ran out.
    pub timeouts: usize,
    /// Instances skipped: no plan exists.
    pub no_solution: usize,
    /// The labels written.
    pub stats: LabelStats,
    /// Sum over instances of the expert's wall time (CPU time across threads).
    pub plan_time: Duration,
    /// Sum over instances of the replay's wall time: simulation, observations, encoding.
    pub record_time: Duration,
    /// Expert plans whose sum of costs over its lower bound was measured (every plan of a
    /// demonstration run; none of a DAgger run).
    pub rated_plans: usize,
    /// Sum of those plans' SoC / LB (see [`GenReport::mean_soc_ratio`]).
    pub soc_ratio_sum: f64,
    /// The largest of them (0 without any).
    pub soc_ratio_max: f64,
    /// DAgger rollouts that solved their instance.
    pub rollouts_solved: usize,
    /// Expert plans made during the DAgger rollouts ([`RolloutOutcome::plans`]).
    pub rollout_plans: usize,
    /// Of them, made by the LaCAM fallback.
    pub rollout_fallbacks: usize,
    /// Agent-steps of the DAgger rollouts off the goal.
    pub rollout_off_goal: u64,
    /// Of them, those whose executed move was the expert's label.
    pub rollout_agreed: u64,
    /// Size of the file.
    pub file_bytes: u64,
    /// Wall time of the whole run.
    pub wall_time: Duration,
}

impl GenReport {
    /// The mean SoC / LB of the expert plans of the run, `None` without any: how far the
    /// demonstrations are from the lower bound of their instances.
    pub fn mean_soc_ratio(&self) -> Option<f64> {
        (self.rated_plans > 0).then(|| self.soc_ratio_sum / self.rated_plans as f64)
    }

    fn add(&mut self, g: &Generated) {
        self.instances += 1;
        match g.episode {
            Ok(_) => self.episodes += 1,
            Err(Skip::Unplaceable) => self.unplaceable += 1,
            Err(Skip::Timeout) => self.timeouts += 1,
            Err(Skip::NoSolution) => self.no_solution += 1,
        }
        self.stats.merge(&g.stats);
        self.plan_time += g.plan_time;
        self.record_time += g.record_time;
        if let Some(ratio) = g.soc_ratio {
            self.rated_plans += 1;
            self.soc_ratio_sum += ratio;
            self.soc_ratio_max = self.soc_ratio_max.max(ratio);
        }
        if let Some(r) = g.rollout {
            self.rollouts_solved += usize::from(r.solved);
            self.rollout_plans += r.plans;
            self.rollout_fallbacks += r.fallbacks;
            self.rollout_off_goal += r.off_goal;
            self.rollout_agreed += r.agreed;
        }
    }
}

/// Instances solved per worker thread between two writes: bounds the episodes held in memory
/// to `BATCH_PER_THREAD × threads`.
const BATCH_PER_THREAD: usize = 16;

/// Generates `shard` of the run (all of it without one) on `threads` worker threads and writes
/// it to `path` atomically. Episodes are written in instance order whatever the thread count, so
/// the file depends only on the settings (and, for an expert that stops at its time limit, on
/// how far it got). `progress` is called from the workers once per instance.
pub fn generate_file(
    config: &GenConfig,
    shard: Option<Shard>,
    threads: usize,
    path: &Path,
    progress: &(dyn Fn(&Generated) + Sync),
) -> Result<GenReport, GenError> {
    write_instances(config, &config.header(shard), shard, threads, path, progress, &|spec| {
        generate_instance(config, spec)
    })
}

/// Makes the episode of every instance of `shard` of `config`'s run with `make`, on `threads`
/// worker threads, and writes them to `path` (with `header`) in instance order: the loop of
/// [`generate_file`] and of the DAgger rollouts.
pub fn write_instances(
    config: &GenConfig,
    header: &DataHeader,
    shard: Option<Shard>,
    threads: usize,
    path: &Path,
    progress: &(dyn Fn(&Generated) + Sync),
    make: &(dyn Fn(InstanceSpec) -> Result<Generated, GenError> + Sync),
) -> Result<GenReport, GenError> {
    config.check()?;
    let start = Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| GenError::Threads {
            threads,
            message: e.to_string(),
        })?;
    let mut writer = DataWriter::create(path, header)?;
    let mut report = GenReport::default();
    for batch in config.ids(shard).chunks(BATCH_PER_THREAD * threads.max(1)) {
        let results: Vec<Result<Generated, GenError>> = pool.install(|| {
            batch
                .par_iter()
                .map(|&id| {
                    let generated = make(config.spec(id))?;
                    progress(&generated);
                    Ok(generated)
                })
                .collect()
        });
        for generated in results {
            let generated = generated?;
            report.add(&generated);
            if let Ok(episode) = &generated.episode {
                writer.write_episode(episode)?;
            }
        }
    }
    report.file_bytes = writer.finish()?;
    report.wall_time = start.elapsed();
    Ok(report)
}
