//! The settings of `alpha train`, read from a TOML file ([`TrainConfig::parse`]).
//!
//! ```toml
//! seed = 1
//! init = "fixtures/models/alpha-room-f32.blob"   # optional: fine-tune these weights
//! steps = 20000            # optimizer steps (the learning-rate schedule spans them)
//! batch_size = 512         # rows per step: agents of the episodes walked together
//! learning_rate = 1e-3
//! horizon = 10             # intent horizon of the demonstrations and validation (default 10)
//!
//! [[data]]                 # demonstrations generated at the start (or `file = "x.demo"`)
//! kinds = ["room"]
//! sizes = [10, 20, 30, 40]
//! agents = [8, 16, 32, 64]
//! instances = 400
//! expert = "lacam"
//!
//! [dagger]                 # optional: rollouts of the current weights, relabelled by the expert
//! rounds = 4
//! every_steps = 2500
//! kinds = ["room"]
//! sizes = [20, 40]
//! agents = [8, 32]
//! instances = 100
//! expert = { odrm = { eps = 2.0 } }
//! time_limit_s = 0.02      # per plan; LaCAM plans where the expert cannot in time
//!
//! [dagger.robots]          # optional: the rollout robots' settings (each off by default)
//! patience = 1
//! fallback = "distance"
//! confidence = 0.9
//! escape = { after = 128, radius = 24, still = 32, period = 32 }   # still, period: 0 when left out
//!
//! [network]                # optional: NetConfig's fields, each defaulting to NetConfig::default()
//! max_agents = 8           # K: the network sees its own intent record and the 7 nearest others
//! ```
//!
//! `mode = "ppo"` (no `[[data]]` needed) or `mode = "il+ppo"` adds PPO ([`PpoSpec`], every field
//! defaulting to the paper's settings):
//!
//! ```toml
//! mode = "ppo"
//! [ppo]
//! init = "fixtures/models/alpha-room-f32.blob"   # fine-tune these weights (fresh ones without)
//! learning_rate = 3e-5
//! agents = [8, 16]
//! ```

use std::path::PathBuf;
use std::time::Duration;

use alpha_core::capacity::{DEFAULT_INTENT_HORIZON, MAX_INTENT_HORIZON};
use alpha_core::robot::Unstick;
use alpha_core::{NetConfig, Thinning};
use serde::{Deserialize, Serialize};

use crate::data::{BlockingScope, Expert, GenConfig, RolloutConfig, RolloutRobots};
use crate::generate::MapKind;
use crate::shield::Shield;

/// What a run trains: imitation, PPO, or imitation then PPO from its last weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Mode {
    /// Behaviour cloning of `[[data]]` (and DAgger with `[dagger]`).
    #[default]
    #[serde(rename = "il")]
    Imitation,
    /// PPO (`[ppo]`) from `[ppo] init`, or from fresh weights without it.
    #[serde(rename = "ppo")]
    Ppo,
    /// Imitation for `steps`, then PPO from the imitation's last weights.
    #[serde(rename = "il+ppo")]
    ImitationThenPpo,
}

/// Everything a training run needs; every field but `data` (`[ppo]` for the PPO modes) has a
/// default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Imitation, PPO or both ([`Mode`]; `"il"` by default).
    pub mode: Mode,
    /// Weights the imitation starts from (an f32 or int8 blob of the same network); fresh
    /// weights seeded with `seed` without. The PPO phase has its own, `[ppo] init`.
    pub init: Option<PathBuf>,
    /// Seed of the initial weights and of the episode order.
    pub seed: u64,
    /// The demonstrations, in order.
    pub data: Vec<DataSpec>,
    /// Every `held_out`-th episode (by position in the data) is kept out of training and
    /// measures held-out loss and accuracy; 0 keeps none out.
    pub held_out: usize,
    /// Optimizer steps of the run (the learning-rate schedule spans them).
    pub steps: u64,
    /// Wall-time budget in minutes: the run stops there even before `steps`.
    pub time_budget_min: f64,
    /// Rows per optimizer step, at least: episodes are added to the walked set until their
    /// agents reach it.
    pub batch_size: usize,
    /// Adam's peak learning rate.
    pub learning_rate: f64,
    /// Linear warm-up steps of the learning rate, then a cosine decay to
    /// `final_lr_fraction × learning_rate` at `steps`.
    pub warmup_steps: u64,
    /// The learning rate at the last step, as a fraction of the peak.
    pub final_lr_fraction: f64,
    /// Global gradient-norm clip.
    pub grad_clip: f64,
    /// Weight of the blocking loss.
    pub blocking_weight: f64,
    /// Weight of the valid-action loss.
    pub valid_weight: f64,
    /// Weight in the action loss of an agent resting on its goal (the expert waits): about half
    /// of all samples, and rarely where coordination happens.
    pub on_goal_weight: f64,
    /// Weight in the action loss of a label the robot cannot carry out (invalid or a follow
    /// move; see [`Label::executable`](crate::data::Label::executable)); 0 skips them.
    pub non_executable_weight: f64,
    /// Minutes between two validations, log lines and checkpoints.
    pub validate_every_min: f64,
    /// The validation set.
    pub validation: ValidationSpec,
    /// DAgger rounds during the run (none without the table).
    pub dagger: Option<DaggerSpec>,
    /// The PPO phase (the `"ppo"` and `"il+ppo"` modes need it).
    pub ppo: Option<PpoSpec>,
    /// The network trained: its sizes and switches, and K (`max_agents`), the intent records it
    /// sees (the own and the K − 1 nearest). Stored in every exported blob, so the robot sees
    /// the K records the network was trained on.
    pub network: NetConfig,
    /// Cells of the shortest path an intent record summarises (the paper's intent horizon):
    /// the demonstrations generated for the run use it, every data file must have been made
    /// with it, and the validation robots run with it. The blob does not hold it: evaluate
    /// such a model with `@horizon:N`. DAgger and PPO run with the default only.
    pub horizon: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            mode: Mode::Imitation,
            init: None,
            seed: 1,
            data: Vec::new(),
            held_out: 20,
            steps: 10_000,
            time_budget_min: 60.0,
            batch_size: 512,
            learning_rate: 1e-3,
            warmup_steps: 200,
            final_lr_fraction: 0.05,
            grad_clip: 10.0,
            blocking_weight: 0.5,
            valid_weight: 0.5,
            on_goal_weight: 0.25,
            non_executable_weight: 0.0,
            validate_every_min: 5.0,
            validation: ValidationSpec::default(),
            dagger: None,
            ppo: None,
            network: NetConfig::default(),
            horizon: DEFAULT_INTENT_HORIZON,
        }
    }
}

/// One source of demonstrations: a file of `alpha data gen`, or a generator mix solved at the
/// start of the run into the run's folder (reused on `--resume`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, untagged)]
pub enum DataSpec {
    /// An existing demonstration file.
    File {
        /// Its path (relative to the working directory).
        file: PathBuf,
    },
    /// A generator mix, as `alpha data gen` takes it.
    Generate {
        /// Map families.
        kinds: Vec<MapKind>,
        /// Map sides.
        sizes: Vec<usize>,
        /// Team sizes.
        agents: Vec<usize>,
        /// Instances.
        instances: usize,
        /// Seed of the instances.
        #[serde(default = "one")]
        seed: u64,
        /// The expert (`"lacam"`, `"lacam-star"`, `"lacam-lns"`, `{ odrm = { eps = 2.0 } }`).
        expert: Expert,
        /// The expert's time limit per instance, seconds.
        #[serde(default = "one_f64")]
        time_limit_s: f64,
    },
}

fn one() -> u64 {
    1
}

fn one_f64() -> f64 {
    1.0
}

impl DataSpec {
    /// The generator settings of a [`DataSpec::Generate`] with intent horizon `horizon`
    /// (`None` for a file).
    pub fn gen_config(&self, horizon: usize) -> Option<GenConfig> {
        match self {
            DataSpec::File { .. } => None,
            DataSpec::Generate {
                kinds,
                sizes,
                agents,
                instances,
                seed,
                expert,
                time_limit_s,
            } => Some(GenConfig {
                horizon,
                ..generator(kinds, sizes, agents, *instances, *seed, *expert, *time_limit_s)
            }),
        }
    }
}

/// The generator settings of a mix, with the labels every training run uses: the default
/// blocking scope, intent horizon and thinning (those the robot runs with).
fn generator(
    kinds: &[MapKind],
    sizes: &[usize],
    agents: &[usize],
    instances: usize,
    seed: u64,
    expert: Expert,
    time_limit_s: f64,
) -> GenConfig {
    GenConfig {
        kinds: kinds.to_vec(),
        sizes: sizes.to_vec(),
        agents: agents.to_vec(),
        instances,
        seed,
        expert,
        time_limit: Duration::from_secs_f64(time_limit_s.max(0.0)),
        switches: None,
        blocking: BlockingScope::default(),
        horizon: DEFAULT_INTENT_HORIZON,
        thinning: Thinning::MedialAxis,
    }
}

/// DAgger (`[dagger]`): after every `every_steps` optimizer steps, up to `rounds` times, the
/// current weights roll out on `instances` fresh instances of the mix (round `r` seeds them with
/// `seed + r`), the expert relabels every visited joint state ([`crate::data::dagger`]), and the
/// episodes join the training set for the rest of the run (a new epoch starts over the grown
/// set). Each round's file is `dagger-R.demo` in the run folder.
///
/// The buffer keeps every round: its bound is `rounds × instances × max(agents) × step_limit`
/// samples of about [`SAMPLE_MEMORY_BYTES`] each in memory, which must stay within
/// [`DAGGER_MEMORY_BYTES`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaggerSpec {
    /// Rounds in the run.
    pub rounds: usize,
    /// Optimizer steps before each round (round r runs at step `(r + 1) × every_steps`).
    pub every_steps: u64,
    /// Map families of the rollouts.
    pub kinds: Vec<MapKind>,
    /// Map sides.
    pub sizes: Vec<usize>,
    /// Team sizes.
    pub agents: Vec<usize>,
    /// Rollouts per round.
    pub instances: usize,
    /// Seed of round 0's instances.
    #[serde(default = "one")]
    pub seed: u64,
    /// The relabelling expert (LaCAM takes over a plan it cannot find in time).
    pub expert: Expert,
    /// The expert's time limit per plan, seconds.
    #[serde(default = "tenth")]
    pub time_limit_s: f64,
    /// Shields of the rollouts, cycled over the instances.
    #[serde(default = "pibt_and_none")]
    pub shields: Vec<Shield>,
    /// Sampled actions instead of greedy ones.
    #[serde(default)]
    pub sampled: bool,
    /// Steps of a rollout at most.
    #[serde(default = "rollout_steps")]
    pub step_limit: usize,
    /// The robots' settings in the rollouts, so that they visit the states the deployed robots
    /// reach: patience, fallback, confidence and escapes as
    /// [`ModelSettings`](crate::model_policy::ModelSettings) has them (each off by default).
    #[serde(default)]
    pub robots: RolloutRobots,
    /// Worker threads of the rollouts (0: every core; libtorch idles meanwhile).
    #[serde(default)]
    pub threads: usize,
}

/// The in-memory size of one decoded sample, about (the 9 × 9 view as bytes, 30 graph tokens,
/// the label): the unit of the DAgger buffer's bound.
pub const SAMPLE_MEMORY_BYTES: usize = 720;
/// The most memory the DAgger buffer may take (the trainer issue's bound).
pub const DAGGER_MEMORY_BYTES: usize = 4 << 30;

fn tenth() -> f64 {
    0.1
}

fn pibt_and_none() -> Vec<Shield> {
    vec![Shield::Pibt, Shield::None]
}

fn rollout_steps() -> usize {
    256
}

impl DaggerSpec {
    /// The rollouts of round `round` (0 first).
    pub fn round(&self, round: usize) -> RolloutConfig {
        RolloutConfig {
            generator: generator(
                &self.kinds,
                &self.sizes,
                &self.agents,
                self.instances,
                self.seed.wrapping_add(round as u64),
                self.expert,
                self.time_limit_s,
            ),
            shields: self.shields.clone(),
            sampled: self.sampled,
            step_limit: self.step_limit,
            robots: self.robots,
        }
    }

    /// Refuses a round's unusable settings, `every_steps` 0 and a buffer past its bound.
    pub fn check(&self) -> Result<(), String> {
        if self.every_steps == 0 {
            return Err("[dagger] every_steps must be at least 1".to_owned());
        }
        if !self.time_limit_s.is_finite() || self.time_limit_s <= 0.0 {
            return Err("[dagger] time_limit_s must be positive".to_owned());
        }
        self.round(0).check().map_err(|e| format!("[dagger] {e}"))?;
        let agents = self.agents.iter().copied().max().unwrap_or(0);
        let bytes = (self.rounds as u128)
            * (self.instances as u128)
            * (agents as u128)
            * (self.step_limit as u128)
            * SAMPLE_MEMORY_BYTES as u128;
        if bytes > DAGGER_MEMORY_BYTES as u128 {
            return Err(format!(
                "[dagger] rounds × instances × max(agents) × step_limit samples take up to {} MiB, more than \
                 the buffer's {} MiB: fewer rounds, instances or steps",
                bytes >> 20,
                DAGGER_MEMORY_BYTES >> 20
            ));
        }
        Ok(())
    }
}

/// The PPO phase (`[ppo]`): rollouts of the current weights under the paper's protocol (the
/// simulator's resolver, the sampled action executed), the paper's Table I rewards with the
/// blocking term in the scope of the blocking labels, GAE, and the clipped PPO update with the
/// paper's five losses; with probability `imitation_probability` an update is instead an
/// imitation pass over fresh expert demonstrations of the same mix. See [`super::ppo`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoSpec {
    /// Initial weights of mode `"ppo"`, an f32 blob of the `[network]` configuration (e.g.
    /// `fixtures/models/alpha-room-f32.blob`); fresh weights of `seed` without it. Mode `"il+ppo"` starts from the imitation's weights.
    pub init: Option<PathBuf>,
    /// Updates of the phase (one rollout and its optimisation each).
    pub updates: u64,
    /// Wall-time budget of the phase in minutes: it stops at the first update past it.
    pub time_budget_min: f64,
    /// Map families of the rollouts and demonstrations.
    pub kinds: Vec<MapKind>,
    /// Map sides.
    pub sizes: Vec<usize>,
    /// Team sizes.
    pub agents: Vec<usize>,
    /// Seed of the instances: update u's environment e is instance `u × envs + e` of the mix.
    pub seed: u64,
    /// Environments of one rollout, stepped together (every agent of every environment in one
    /// batched forward pass).
    pub envs: usize,
    /// Steps of a rollout episode at most (the paper: 256); an episode ends earlier when every
    /// agent stands on its goal.
    pub step_limit: usize,
    /// How the rollouts' sampled actions become moves: `"none"` (the paper's protocol, the
    /// default) or `"pibt"` (CS-PIBT, as the robots are deployed).
    pub shield: Shield,
    /// Discount γ.
    pub gamma: f64,
    /// GAE's λ.
    pub lambda: f64,
    /// The clip range ε of the ratio and of the value.
    pub clip: f64,
    /// Passes over a rollout's agent-steps.
    pub epochs: usize,
    /// Agent-steps per minibatch (the paper: 256).
    pub minibatch: usize,
    /// Adam's learning rate (constant over the phase).
    pub learning_rate: f64,
    /// Global gradient-norm clip.
    pub grad_clip: f64,
    /// Weight α of the clipped policy loss.
    pub policy_weight: f64,
    /// Weight β of the value loss.
    pub value_weight: f64,
    /// Weight ι of the negative entropy (an entropy bonus).
    pub entropy_weight: f64,
    /// Weight ζ of the blocking loss.
    pub blocking_weight: f64,
    /// Weight η of the valid-action loss.
    pub valid_weight: f64,
    /// Weight κ of KL(π_0 ‖ π), the policy's distance from the phase's starting weights π_0 (the
    /// imitation model), on every minibatch: an anchor that keeps PPO's noisy steps near the
    /// imitation optimum. 0 (the default, the paper) leaves the term and the anchor's forward
    /// pass out.
    pub anchor_weight: f64,
    /// First updates that train the value head alone (the other gradients zeroed): an imitation
    /// model's critic was never trained, its first advantages are noise, and its errors through
    /// the shared layers would undo the imitation.
    pub value_warmup_updates: u64,
    /// Probability that an update is an imitation pass instead (the paper: 0.1).
    pub imitation_probability: f64,
    /// Instances solved by the expert for one imitation pass.
    pub imitation_instances: usize,
    /// The expert of the imitation passes.
    pub expert: Expert,
    /// Its time limit per instance, seconds.
    pub time_limit_s: f64,
    /// Worker threads of the rollouts' observations (0: every core).
    pub threads: usize,
    /// Minutes between two validations, log lines and checkpoints (a checkpoint also ends the
    /// phase).
    pub validate_every_min: f64,
    /// The robots' unstick draws inside the rollouts (`alpha eval`'s `@unstick:K:T:M`): an
    /// agent that stood still off its goal for `after` steps, or went `stalled` steps without
    /// progress, samples at `temperature`, and the loss's ratio uses the same tempered
    /// distribution for its row, so PPO optimises the policy the robots run with the draws.
    /// Off (the default, the paper): every row is sampled at temperature 1.
    pub unstick: Unstick,
}

impl Default for PpoSpec {
    /// The paper's settings on its training mix (room-like maps of side 10–40, 8 agents), 16
    /// environments a rollout, a value warm-up of 2 updates, learning rate 1e-4.
    fn default() -> Self {
        PpoSpec {
            init: None,
            updates: 100,
            time_budget_min: 90.0,
            kinds: vec![MapKind::Room],
            sizes: vec![10, 20, 30, 40],
            agents: vec![8],
            seed: 1,
            envs: 16,
            step_limit: 256,
            shield: Shield::None,
            gamma: 0.95,
            lambda: 0.95,
            clip: 0.2,
            epochs: 10,
            minibatch: 256,
            learning_rate: 1e-4,
            grad_clip: 10.0,
            policy_weight: 1.0,
            value_weight: 0.08,
            entropy_weight: 0.01,
            blocking_weight: 0.5,
            valid_weight: 0.5,
            anchor_weight: 0.0,
            value_warmup_updates: 2,
            imitation_probability: 0.1,
            imitation_instances: 32,
            expert: Expert::Odrm { eps: 2.0 },
            time_limit_s: 1.0,
            threads: 0,
            validate_every_min: 5.0,
            unstick: Unstick::OFF,
        }
    }
}

impl PpoSpec {
    /// The generator settings of the mix (its expert labels the imitation passes), with `seed`.
    pub fn gen_config(&self, instances: usize, seed: u64) -> GenConfig {
        generator(
            &self.kinds,
            &self.sizes,
            &self.agents,
            instances,
            seed,
            self.expert,
            self.time_limit_s,
        )
    }

    /// Refuses settings the phase cannot use.
    pub fn check(&self) -> Result<(), String> {
        if self.updates == 0 || self.envs == 0 || self.step_limit == 0 || self.epochs == 0 || self.minibatch == 0 {
            return Err("[ppo] updates, envs, step_limit, epochs and minibatch must be at least 1".to_owned());
        }
        let unit = [self.gamma, self.lambda, self.imitation_probability];
        if unit.iter().any(|x| !(0.0..=1.0).contains(x)) {
            return Err("[ppo] gamma, lambda and imitation_probability must lie in 0..=1".to_owned());
        }
        let positive = [
            self.clip,
            self.learning_rate,
            self.grad_clip,
            self.time_budget_min,
            self.validate_every_min,
            self.time_limit_s,
        ];
        if positive.iter().any(|x| !x.is_finite() || *x <= 0.0) {
            return Err(
                "[ppo] clip, learning_rate, grad_clip, time_budget_min, validate_every_min and time_limit_s \
                 must be positive"
                    .to_owned(),
            );
        }
        let weights = [
            self.policy_weight,
            self.value_weight,
            self.entropy_weight,
            self.blocking_weight,
            self.valid_weight,
            self.anchor_weight,
        ];
        if weights.iter().any(|w| !w.is_finite() || *w < 0.0) {
            return Err("[ppo] loss weights must be finite and not negative".to_owned());
        }
        if self.shield == Shield::Veto {
            return Err("[ppo] shield must be \"none\" or \"pibt\"".to_owned());
        }
        if self.imitation_probability > 0.0 && self.imitation_instances == 0 {
            return Err("[ppo] imitation_instances must be at least 1 when imitation_probability > 0".to_owned());
        }
        self.unstick.check().map_err(|e| format!("[ppo] unstick: {e}"))?;
        self.gen_config(self.envs, self.seed)
            .check()
            .map_err(|e| format!("[ppo] {e}"))
    }
}

/// The validation set: room maps of each side × each team size × `instances`, run by the
/// current weights (f32, greedy) under the `pibt` shield.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValidationSpec {
    /// Map sides.
    pub sizes: Vec<usize>,
    /// Team sizes.
    pub agents: Vec<usize>,
    /// Instances per (side, team size); 0 skips the closed-loop validation.
    pub instances: usize,
    /// Seed of instance 0 (apart from the evaluation suites' seeds).
    pub seed: u64,
    /// Step limit of an episode.
    pub step_limit: usize,
}

impl Default for ValidationSpec {
    /// 20 instances: sides 20 and 40, 8 and 32 agents, 5 each, 256 steps.
    fn default() -> Self {
        ValidationSpec {
            sizes: vec![20, 40],
            agents: vec![8, 32],
            instances: 5,
            seed: 7_000_000,
            step_limit: 256,
        }
    }
}

impl TrainConfig {
    /// Parses the TOML text of a configuration and checks it.
    ///
    /// Errors: the parser's message (it names the line and the field), or what is unusable.
    pub fn parse(text: &str) -> Result<TrainConfig, String> {
        let config: TrainConfig = toml::from_str(text).map_err(|e| e.to_string())?;
        config.check()?;
        Ok(config)
    }

    /// Refuses settings a run cannot use.
    ///
    /// Errors: what is wrong, in words.
    pub fn check(&self) -> Result<(), String> {
        if self.mode != Mode::Ppo && self.data.is_empty() {
            return Err("no [[data]]: name a demonstration file or a generator mix".to_owned());
        }
        match (&self.ppo, self.mode) {
            (None, Mode::Ppo | Mode::ImitationThenPpo) => {
                return Err("mode \"ppo\" and \"il+ppo\" need a [ppo] table".to_owned());
            }
            (Some(ppo), _) => ppo.check()?,
            (None, Mode::Imitation) => {}
        }
        if self.batch_size == 0 || self.steps == 0 {
            return Err("batch_size and steps must be at least 1".to_owned());
        }
        let rates = [
            self.learning_rate,
            self.grad_clip,
            self.time_budget_min,
            self.validate_every_min,
        ];
        if rates.iter().any(|r| !r.is_finite() || *r <= 0.0) {
            return Err("learning_rate, grad_clip, time_budget_min and validate_every_min must be positive".to_owned());
        }
        let weights = [
            self.blocking_weight,
            self.valid_weight,
            self.on_goal_weight,
            self.non_executable_weight,
            self.final_lr_fraction,
        ];
        if weights.iter().any(|w| !w.is_finite() || *w < 0.0) {
            return Err("loss weights and final_lr_fraction must be finite and not negative".to_owned());
        }
        self.network.validate().map_err(|e| format!("[network]: {e}"))?;
        for spec in &self.data {
            if let Some(gen_config) = spec.gen_config(self.horizon) {
                gen_config.check().map_err(|e| e.to_string())?;
            }
        }
        if !(1..=MAX_INTENT_HORIZON).contains(&self.horizon) {
            return Err(format!(
                "horizon = {}: an intent record summarises 1 to {MAX_INTENT_HORIZON} cells",
                self.horizon
            ));
        }
        if self.horizon != DEFAULT_INTENT_HORIZON && (self.dagger.is_some() || self.mode != Mode::Imitation) {
            return Err(format!(
                "horizon = {}: DAgger and PPO run with the default intent horizon ({DEFAULT_INTENT_HORIZON}) only",
                self.horizon
            ));
        }
        if self.init.is_some() && self.mode == Mode::Ppo {
            return Err("init starts the imitation; mode \"ppo\" starts from [ppo] init".to_owned());
        }
        if let Some(dagger) = &self.dagger {
            dagger.check()?;
        }
        Ok(())
    }

    /// The learning rate of optimizer step `step` (0 first): linear warm-up, then cosine decay.
    pub fn learning_rate_at(&self, step: u64) -> f64 {
        if step < self.warmup_steps {
            return self.learning_rate * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let span = self.steps.saturating_sub(self.warmup_steps).max(1) as f64;
        let progress = ((step - self.warmup_steps) as f64 / span).min(1.0);
        let low = self.final_lr_fraction;
        self.learning_rate * (low + (1.0 - low) * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos()))
    }
}
