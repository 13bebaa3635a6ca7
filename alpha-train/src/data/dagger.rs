//! DAgger rollouts: the current weights drive the team (one alpha-core `Robot` per agent, f32,
//! under a shield), the expert labels every joint state the team visits, and the episodes are
//! written in the demonstration format, so the trainer learns what to do in the states its own
//! policy reaches (Ross et al., AISTATS 2011; the learner's policy alone acts, β = 0).
//!
//! # Consistent labels
//! The expert plans once from the instance's starts and keeps its plan while the team follows
//! it: a step whose executed joint move is the plan's next one advances the plan, any other
//! makes the expert plan again from the state reached (its time limit per plan). Replanning
//! only where the policy left the plan keeps consecutive labels from one plan, where planning
//! anew at every step would label neighbouring states from unrelated plans. A plan the
//! configured expert cannot find in time is made by LaCAM (complete, and fast on every team
//! size here); if that fails too, the rollout ends at that step and keeps what it recorded.
//!
//! # Determinism
//! A rollout depends on the weights, its instance's seed and the settings only: greedy
//! actions, or actions sampled from a generator seeded with the instance's seed; the expert's
//! tie-breaks are seeded with the instance's seed and the step. An expert that stops at its
//! time limit (ODrM\* timing out, LaCAM\*'s refinement) makes a file reproducible only where it
//! ends before the limit, as in [`generate_file`](super::generate_file).

use std::path::Path;
use std::time::{Duration, Instant};

use alpha_core::nn::Precision;
use alpha_core::robot::{ActionChoice, Fallback, RobotConfig, Unstick};
use alpha_core::{Action, Blob, Cell, HostGrid, Network, PriorityTieBreak, Ties};
use serde::{Deserialize, Serialize};

use super::format::DataHeader;
use super::generate::{
    Expert, GenConfig, GenError, GenReport, Generated, InstanceFailure, InstanceSpec, RolloutOutcome, Skip,
    StepRecorder, write_instances,
};
use crate::expert::validate::{action_labels, validate};
use crate::expert::{SolveOutcome, lacam};
use crate::features::MapFeatures;
use crate::generate::generate;
use crate::instance::{Instance, SampleError, sample_instance};
use crate::model_policy::{ModelPolicy, ModelSettings, TeamBuffers};
use crate::policy::Policy;
use crate::shield::{EscapeSettings, Shield};
use crate::sim::Simulator;

/// What a round of rollouts runs: the instance mix and the expert (the generator's settings),
/// how the policy acts, and for how long.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutConfig {
    /// Instances, expert, its time limit per plan, the labels' settings.
    pub generator: GenConfig,
    /// The shields the policy runs under, cycled over the instances (instance `id` runs under
    /// `shields[id % len]`).
    pub shields: Vec<Shield>,
    /// Sampled actions (seeded with the instance's seed) instead of greedy ones.
    pub sampled: bool,
    /// Steps of a rollout at most.
    pub step_limit: usize,
    /// The robots' settings beyond the shield.
    pub robots: RolloutRobots,
}

/// How the robots of a rollout rank their actions beyond the network's choice, as
/// [`ModelSettings`] has it: rolling out with the deployed robots' settings makes the expert
/// label the states those robots reach. Every field defaults to off.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RolloutRobots {
    /// [`ModelSettings::patience`].
    pub patience: u16,
    /// [`ModelSettings::fallback`].
    pub fallback: Fallback,
    /// [`ModelSettings::ties`] (`"random"` or `"free"`).
    pub ties: Ties,
    /// [`ModelSettings::confidence`], in [0, 1].
    pub confidence: f32,
    /// [`ModelSettings::escape`] (under the `pibt` shield).
    pub escape: Option<EscapeSettings>,
}

impl RolloutConfig {
    /// Refuses what [`GenConfig::check`] refuses, no shield and a step limit of 0.
    pub fn check(&self) -> Result<(), GenError> {
        self.generator.check()?;
        if self.shields.is_empty() || self.step_limit == 0 {
            return Err(GenError::Config(
                "a rollout needs at least one shield and a step limit of at least 1".to_owned(),
            ));
        }
        let robot = RobotConfig {
            horizon: self.generator.horizon,
            patience: self.robots.patience,
            fallback: self.robots.fallback,
            confidence: self.robots.confidence,
            ..RobotConfig::default()
        };
        robot.check().map_err(|e| {
            GenError::Config(format!(
                "the rollout robots (patience {}, confidence {}): {e:?}",
                self.robots.patience, self.robots.confidence
            ))
        })?;
        Ok(())
    }

    /// The shield of instance `id`.
    fn shield(&self, id: u64) -> Shield {
        let n = self.shields.len().max(1) as u64;
        self.shields.get((id % n) as usize).copied().unwrap_or(Shield::Pibt)
    }
}

/// Rolls the f32 network of `blob` out on every instance of `config` on `threads` worker threads
/// and writes the relabelled episodes to `path` (atomically, in instance order). `progress` is
/// called once per instance.
///
/// Errors: settings [`RolloutConfig::check`] refuses, a blob that is not a network, an instance
/// that fails (naming it), the file.
pub fn rollout_file(
    config: &RolloutConfig,
    blob: &[u8],
    threads: usize,
    path: &Path,
    progress: &(dyn Fn(&Generated) + Sync),
) -> Result<GenReport, GenError> {
    config.check()?;
    let blob = Blob::read(blob).map_err(|e| GenError::Config(format!("the rollout's weights: {e}")))?;
    let network = Network::new(&blob).map_err(|e| GenError::Config(format!("the rollout's weights: {e}")))?;
    let header = DataHeader {
        horizon: config.generator.horizon,
        thinning: config.generator.thinning,
        source: serde_json::json!({ "dagger": config }),
    };
    write_instances(&config.generator, &header, None, threads, path, progress, &|spec| {
        rollout_instance(config, &network, spec)
    })
}

/// One rollout on instance `spec` (see the [module docs](self)).
pub fn rollout_instance(config: &RolloutConfig, network: &Network, spec: InstanceSpec) -> Result<Generated, GenError> {
    rollout_inner(config, network, spec).map_err(|source| GenError::Instance { spec, source })
}

fn rollout_inner(config: &RolloutConfig, network: &Network, spec: InstanceSpec) -> Result<Generated, InstanceFailure> {
    let grid = generate(spec.kind, spec.size, spec.seed)?;
    let instance = match sample_instance(&grid, spec.agents, spec.seed) {
        Ok(instance) => instance,
        Err(SampleError::TooFewFreeCells { .. }) => {
            return Ok(Generated {
                spec,
                episode: Err(Skip::Unplaceable),
                stats: Default::default(),
                plan_time: Duration::ZERO,
                record_time: Duration::ZERO,
                soc_ratio: None,
                rollout: None,
            });
        }
    };
    let info = spec.episode_info(&grid);
    let generator = &config.generator;
    let features = MapFeatures::build(&grid, generator.thinning)?;
    let settings = ModelSettings {
        precision: Precision::F32,
        choice: if config.sampled {
            ActionChoice::sampled(spec.seed)
        } else {
            ActionChoice::Greedy
        },
        horizon: generator.horizon,
        shield: config.shield(spec.id),
        patience: config.robots.patience,
        fallback: config.robots.fallback,
        ties: config.robots.ties,
        confidence: config.robots.confidence,
        unstick: Unstick::OFF,
        escape: config.robots.escape,
        priority: PriorityTieBreak::Index,
    };
    let mut buffers = TeamBuffers::new(instance.agents(), grid.cell_count(), network.needs_full_layers());
    let mut policy = ModelPolicy::new(
        &grid,
        features.graph.nodes(),
        network,
        instance.goals(),
        settings,
        &mut buffers,
    )
    .map_err(InstanceFailure::Robots)?;
    let mut recorder = StepRecorder::new(generator, &info, &grid, &instance)?;
    let mut sim = Simulator::new(grid.clone(), &instance, recorder.rewards())?;
    let mut expert = Relabeller::new(generator.expert, generator.time_limit, spec.seed, instance.goals());
    let mut executed = vec![Action::Wait; instance.agents()];
    let start = Instant::now();
    while !sim.solved() && sim.steps() < config.step_limit {
        let Some(labels) = expert.labels(&grid, sim.positions(), sim.steps())? else {
            break;
        };
        policy.act(&sim, &mut executed)?;
        recorder.record(&mut sim, labels, &executed)?;
        expert.advance();
    }
    let (off_goal, agreed) = recorder.agreement();
    let outcome = RolloutOutcome {
        solved: sim.solved(),
        plans: expert.plans,
        fallbacks: expert.fallbacks,
        off_goal,
        agreed,
    };
    let (episode, stats) = recorder.finish();
    let elapsed = start.elapsed();
    Ok(Generated {
        spec,
        episode: Ok(episode),
        stats,
        plan_time: expert.plan_time,
        record_time: elapsed.saturating_sub(expert.plan_time),
        soc_ratio: None,
        rollout: Some(outcome),
    })
}

/// The expert's labels along a rollout: its current plan, followed while the team keeps to it,
/// made again from the state reached when the team leaves it.
struct Relabeller {
    expert: Expert,
    time_limit: Duration,
    seed: u64,
    goals: Vec<Cell>,
    /// The current plan's paths and its joint actions, row `t` leaving `paths[·][t]`.
    paths: Vec<Vec<Cell>>,
    actions: Vec<Vec<Action>>,
    /// The plan's time step the team stands at.
    t: usize,
    plans: usize,
    fallbacks: usize,
    plan_time: Duration,
}

impl Relabeller {
    fn new(expert: Expert, time_limit: Duration, seed: u64, goals: &[Cell]) -> Self {
        Relabeller {
            expert,
            time_limit,
            seed,
            goals: goals.to_vec(),
            paths: Vec::new(),
            actions: Vec::new(),
            t: 0,
            plans: 0,
            fallbacks: 0,
            plan_time: Duration::ZERO,
        }
    }

    /// Whether the team stands where the plan has it at its step `t`, with a joint action left.
    fn on_plan(&self, positions: &[Cell]) -> bool {
        self.t < self.actions.len()
            && self.paths.len() == positions.len()
            && self
                .paths
                .iter()
                .zip(positions)
                .all(|(path, cell)| path.get(self.t) == Some(cell))
    }

    /// The expert's joint action at `positions` (simulator step `step`), planning anew if the
    /// team has left the plan; `None` if no expert finds a plan.
    fn labels(
        &mut self,
        grid: &HostGrid,
        positions: &[Cell],
        step: usize,
    ) -> Result<Option<&[Action]>, InstanceFailure> {
        if !self.on_plan(positions) && !self.replan(grid, positions, step)? {
            return Ok(None);
        }
        Ok(self.actions.get(self.t).map(Vec::as_slice))
    }

    /// Moves the plan one step on: the next [`Relabeller::labels`] finds whether the team made
    /// the plan's move.
    fn advance(&mut self) {
        self.t += 1;
    }

    /// Plans from `positions`; returns whether a plan with a first joint action was found.
    fn replan(&mut self, grid: &HostGrid, positions: &[Cell], step: usize) -> Result<bool, InstanceFailure> {
        let instance = Instance::new(grid, positions.to_vec(), self.goals.clone())?;
        let seed = self.seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let start = Instant::now();
        self.plans += 1;
        let mut outcome = self.expert.solve(grid, &instance, self.time_limit, seed);
        if !matches!(outcome, SolveOutcome::Solved(_)) && self.expert != Expert::Lacam {
            self.fallbacks += 1;
            let config = lacam::LacamConfig::new(self.time_limit.max(Duration::from_millis(100)), seed);
            outcome = lacam::solve(grid, &instance, &config).outcome;
        }
        self.plan_time += start.elapsed();
        let plan = match outcome {
            SolveOutcome::Solved(plan) => plan,
            SolveOutcome::InvalidInstance(e) => return Err(e.into()),
            SolveOutcome::Timeout | SolveOutcome::NoSolution => return Ok(false),
        };
        validate(grid, &instance, &plan)?;
        self.actions = action_labels(&plan)?;
        self.paths = plan.paths;
        self.t = 0;
        Ok(!self.actions.is_empty())
    }
}
