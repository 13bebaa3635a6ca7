//! The PPO phase of `alpha train` (modes `"ppo"` and `"il+ppo"`, settings [`PpoSpec`]).
//!
//! # One update
//! With probability `imitation_probability` (drawn from the run's seed and the update) the
//! update is an imitation pass: the expert solves `imitation_instances` fresh instances of the
//! mix and the network imitates them ([`imitation_pass`], the imitation trainer's losses).
//! Otherwise:
//! 1. a rollout of the current weights ([`rollout::collect`]: `envs` environments, batched,
//!    the paper's protocol or the `pibt` shield, the paper's rewards, GAE);
//! 2. `epochs` passes over its agent-steps in a seeded random order, in minibatches of
//!    `minibatch` rows, each an Adam step on [`loss::ppo_loss`]. A row's LSTM state is the one it
//!    was decided with in the rollout, without gradient: the one-step truncation of the
//!    imitation trainer and of the reference code.
//!
//! With `anchor_weight` above 0 every minibatch also pays KL(π_0 ‖ π) to the policy π_0 of the
//! phase's starting weights (a frozen copy, run on the row's observation and the LSTM state the
//! rollout decided it with).
//!
//! The first `value_warmup_updates` updates train the value head alone (every other gradient is
//! zeroed): an imitation model's critic was never trained, and its errors would otherwise reach
//! the shared layers through the value loss and undo the imitation before PPO starts.
//!
//! # Run folder
//! Mode `"ppo"` uses the run folder itself; mode `"il+ppo"` runs the imitation in the run
//! folder and the PPO phase in its `ppo/` folder, from the imitation's last checkpoint. A PPO
//! folder holds `log.csv` (a [`PpoRow`] per update), `curves.svg`, `validation/step-N/`,
//! `imitation-N.demo` while update N imitates, and `checkpoints/step-N/` (N: updates done) with
//! `weights.blob`, `state.ot` (Adam's moments) and `state.json`; `alpha export` reads it like an
//! imitation run's. Every random choice of update N derives from the seeds and N, so `--resume`
//! from checkpoint N continues as the uninterrupted run would.

pub mod gae;
pub mod loss;
pub mod rollout;

use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor, nn};

use self::loss::{LossWeights, PpoTargets, ppo_loss};
use self::rollout::{Rollout, RolloutSettings, RolloutStats, collect};
use super::adam::Adam;
use super::config::{Mode, PpoSpec, TrainConfig};
use super::trainer::{
    CONFIG_FILE, TrainOptions, TrainerError, bar, create_dir, imitation_pass, read_episodes, read_file, read_log,
    train, validate, write_checkpoint, write_file, write_log,
};
use super::{AlphaNet, Batch, LstmBatch};
use crate::data::generate::mix;
use crate::data::generate_file;
use crate::model;
use crate::plot::{self, Figure, Panel, PlotOptions, Series};
use crate::run_folder::{STATE_FILE, WEIGHTS_FILE, checkpoint_dir, checkpoints, checkpoints_dir};

/// The PPO phase's folder inside an `"il+ppo"` run folder.
pub const PPO_DIR: &str = "ppo";

/// One line of a PPO folder's `log.csv`: an update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoRow {
    /// Updates done (this one included).
    pub update: u64,
    /// Wall time of the phase so far (resumed sessions included), seconds.
    pub time_s: f64,
    /// Whether this update was an imitation pass.
    pub imitation: bool,
    /// Rollout agent-steps so far.
    pub agent_steps: u64,
    /// This rollout's agent-steps per second (observations, forward passes, simulation).
    pub rollout_steps_per_s: f64,
    /// Fraction of this rollout's environments solved (paper protocol, sampled actions).
    pub rollout_sr: f64,
    /// Fraction of this rollout's agent-steps drawn at the unstick temperature (0 without the
    /// draws; absent from older logs).
    #[serde(default)]
    pub drawn_share: f64,
    /// Mean undiscounted return of an agent's episode in this rollout.
    pub mean_return: f64,
    /// Mean clipped policy loss over the update's minibatches.
    pub policy_loss: f64,
    /// Mean value loss.
    pub value_loss: f64,
    /// Mean entropy of the policy (nats).
    pub entropy: f64,
    /// Mean blocking loss.
    pub blocking_loss: f64,
    /// Mean valid-action loss.
    pub valid_loss: f64,
    /// Mean KL(π_0 ‖ π) to the anchor policy (0 without one; absent from older logs).
    #[serde(default)]
    pub anchor_kl: f64,
    /// Mean approximate KL(old ‖ new).
    pub approx_kl: f64,
    /// Mean fraction of clipped ratios.
    pub clip_fraction: f64,
    /// Mean imitation loss of an imitation update (NaN otherwise).
    pub imitation_loss: f64,
    /// Validation SR under the `pibt` shield (NaN except at a checkpoint).
    pub val_sr: f64,
    /// Validation AR.
    pub val_ar: f64,
    /// Validation MS.
    pub val_ms: f64,
}

/// What a finished (or stopped) PPO phase reports.
#[derive(Debug, Clone, PartialEq)]
pub struct PpoReport {
    /// Updates done in all sessions.
    pub updates: u64,
    /// This session's rollouts' mean returns, in order (imitation updates have none).
    pub returns: Vec<f64>,
    /// The last line of `log.csv`.
    pub last: PpoRow,
    /// The last checkpoint's folder.
    pub checkpoint: PathBuf,
    /// The PPO folder.
    pub folder: PathBuf,
}

/// The part of a PPO checkpoint that is not tensors.
#[derive(Debug, Serialize, Deserialize)]
struct PpoState {
    update: u64,
    optimizer_steps: u64,
    agent_steps: u64,
    elapsed_s: f64,
}

/// Sums over an update's minibatches.
#[derive(Debug, Default)]
struct UpdateSums {
    minibatches: f64,
    policy: f64,
    value: f64,
    neg_entropy: f64,
    blocking: f64,
    valid: f64,
    anchor: f64,
    approx_kl: f64,
    clip_fraction: f64,
}

/// The PPO phase in progress.
struct Phase<'a> {
    config: &'a TrainConfig,
    spec: &'a PpoSpec,
    dir: PathBuf,
    options: &'a TrainOptions,
    net: AlphaNet,
    vars: Vec<Tensor>,
    /// Which of `vars` are the value head's (the only ones the warm-up trains).
    value_head: Vec<bool>,
    adam: Adam,
    /// The frozen policy of the phase's starting weights, when `anchor_weight` is above 0.
    anchor: Option<AlphaNet>,
    update: u64,
    optimizer_steps: u64,
    agent_steps: u64,
    log: Vec<PpoRow>,
}

/// Runs a `"ppo"` or `"il+ppo"` configuration in the run folder `out` (the imitation first for
/// `"il+ppo"`, skipped when its folder already holds a PPO checkpoint); see the
/// [module docs](self).
///
/// Errors: mode `"il"` (use [`train`]), unusable settings, an unreadable `init` blob or one of
/// another network, a run folder that already holds a run (without `resume`), libtorch's.
pub fn train_ppo(config: &TrainConfig, out: &Path, options: &TrainOptions) -> Result<PpoReport, TrainerError> {
    config.check().map_err(TrainerError::Config)?;
    let Some(spec) = config.ppo.as_ref() else {
        return Err(TrainerError::Config("no [ppo] table".to_owned()));
    };
    let (dir, init) = match config.mode {
        Mode::Imitation => {
            return Err(TrainerError::Config(
                "mode \"il\" has no PPO phase: set mode = \"ppo\" or \"il+ppo\"".to_owned(),
            ));
        }
        Mode::Ppo => {
            let init = spec.init.as_ref().map(|path| model::load(path)).transpose()?;
            (out.to_path_buf(), init)
        }
        Mode::ImitationThenPpo => {
            let dir = out.join(PPO_DIR);
            if checkpoints(&dir).is_empty() {
                let il = TrainOptions {
                    resume: options.resume && !checkpoints(out).is_empty(),
                    ..options.clone()
                };
                train(config, out, &il)?;
            }
            let Some((_, last)) = checkpoints(out).pop() else {
                return Err(TrainerError::Checkpoint {
                    path: out.to_path_buf(),
                    message: "the imitation left no checkpoint".to_owned(),
                });
            };
            (dir, Some(model::load(&last.join(WEIGHTS_FILE))?))
        }
    };
    tch::set_num_threads(options.threads.max(1) as i32);
    tch::manual_seed(config.seed as i64);
    if !options.resume && checkpoints_dir(&dir).exists() {
        return Err(TrainerError::Checkpoint {
            path: dir,
            message: "already holds a run: continue it with --resume, or give another --out".to_owned(),
        });
    }
    create_dir(&dir)?;
    if config.mode == Mode::Ppo {
        let json = serde_json::to_vec_pretty(config).map_err(|e| TrainerError::Config(e.to_string()))?;
        write_file(&dir.join(CONFIG_FILE), &json)?;
    }
    let vs = nn::VarStore::new(Device::Cpu);
    let mut net = AlphaNet::new(&vs.root(), &config.network, config.seed)?;
    if let Some(bytes) = init {
        net.load_blob(&bytes)?;
    }
    let vars: Vec<Tensor> = net.variables().map(|(_, t)| t.shallow_clone()).collect();
    let value_head: Vec<bool> = net.variables().map(|(name, _)| name.starts_with("value.")).collect();
    if !value_head.contains(&true) {
        return Err(TrainerError::Config("the network has no value.* tensor".to_owned()));
    }
    let adam = Adam::new(&vars);
    let anchor = if spec.anchor_weight > 0.0 {
        // The network's tensors outlive their store (libtorch counts their references).
        let store = nn::VarStore::new(Device::Cpu);
        Some(AlphaNet::from_blob(&store.root(), &net.to_blob()?)?)
    } else {
        None
    };
    let mut phase = Phase {
        config,
        spec,
        dir,
        options,
        net,
        vars,
        value_head,
        adam,
        anchor,
        update: 0,
        optimizer_steps: 0,
        agent_steps: 0,
        log: Vec::new(),
    };
    let elapsed = if options.resume && !checkpoints(&phase.dir).is_empty() {
        phase.resume()?
    } else {
        0.0
    };
    phase.run(elapsed)
}

impl Phase<'_> {
    /// Restores the last checkpoint; returns the phase's time before it, in seconds.
    fn resume(&mut self) -> Result<f64, TrainerError> {
        let Some((_, dir)) = checkpoints(&self.dir).pop() else {
            return Ok(0.0);
        };
        let bad = |message: String| TrainerError::Checkpoint {
            path: dir.clone(),
            message,
        };
        let state: PpoState =
            serde_json::from_slice(&read_file(&dir.join(STATE_FILE))?).map_err(|e| bad(format!("state.json: {e}")))?;
        self.net.load_blob(&read_file(&dir.join(WEIGHTS_FILE))?)?;
        let tensors = Tensor::load_multi(dir.join("state.ot"))?;
        self.adam
            .restore(&tensors)
            .map_err(|name| bad(format!("state.ot has no tensor {name}")))?;
        self.update = state.update;
        self.optimizer_steps = state.optimizer_steps;
        self.agent_steps = state.agent_steps;
        self.log = read_log::<PpoRow>(&self.dir.join("log.csv"))?
            .into_iter()
            .filter(|r| r.update <= state.update)
            .collect();
        Ok(state.elapsed_s)
    }

    /// The updates, from `elapsed` seconds of earlier sessions.
    fn run(&mut self, elapsed: f64) -> Result<PpoReport, TrainerError> {
        let spec = self.spec;
        let budget = spec.time_budget_min * 60.0;
        let every = Duration::from_secs_f64(spec.validate_every_min * 60.0);
        let end = self
            .options
            .stop_after_updates
            .map_or(spec.updates, |s| s.min(spec.updates));
        let start = Instant::now();
        let progress = bar(self.options.progress, spec.updates, "PPO updates");
        progress.set_position(self.update);
        let mut returns = Vec::new();
        let mut last_checkpoint = Instant::now();
        let mut checkpoint = None;
        while self.update < end && elapsed + start.elapsed().as_secs_f64() < budget {
            let mut row = self.one_update(&progress)?;
            if row.imitation {
                progress.set_message(format!("imitation loss {:.3}", row.imitation_loss));
            } else {
                returns.push(row.mean_return);
                progress.set_message(format!(
                    "{:.0} agent-steps/s, return {:.2}, rollout SR {:.2}, entropy {:.2}",
                    row.rollout_steps_per_s, row.mean_return, row.rollout_sr, row.entropy
                ));
            }
            progress.set_position(self.update);
            row.time_s = elapsed + start.elapsed().as_secs_f64();
            let due = last_checkpoint.elapsed() >= every;
            let last = self.update >= end || row.time_s >= budget;
            if due || last {
                let val = validate(
                    &self.net,
                    &self.config.validation,
                    self.config.horizon,
                    &self.dir,
                    self.update,
                    self.options.threads,
                )?;
                (row.val_sr, row.val_ar, row.val_ms) = val;
            }
            self.log.push(row);
            write_log(&self.dir.join("log.csv"), &self.log)?;
            if due || last {
                write_file(&self.dir.join("curves.svg"), curves(&self.log)?.as_bytes())?;
                checkpoint = Some(self.checkpoint(elapsed + start.elapsed().as_secs_f64())?);
                last_checkpoint = Instant::now();
            }
        }
        let checkpoint = match checkpoint {
            Some(c) => c,
            None => self.checkpoint(elapsed + start.elapsed().as_secs_f64())?,
        };
        progress.finish_and_clear();
        let last = self
            .log
            .last()
            .cloned()
            .ok_or_else(|| TrainerError::Config("no PPO update ran (the time budget is spent)".to_owned()))?;
        Ok(PpoReport {
            updates: self.update,
            returns,
            last,
            checkpoint,
            folder: self.dir.clone(),
        })
    }

    /// One update (an imitation pass or a rollout and its optimisation); its log line without
    /// the time and the validation.
    fn one_update(&mut self, progress: &indicatif::ProgressBar) -> Result<PpoRow, TrainerError> {
        let spec = self.spec;
        let u = self.update;
        let mut draw = ChaCha8Rng::seed_from_u64(mix(self.config.seed ^ mix(u)));
        let imitate = spec.imitation_probability > 0.0 && draw.random::<f64>() < spec.imitation_probability;
        let nan = f64::NAN;
        let mut row = PpoRow {
            update: u + 1,
            time_s: 0.0,
            imitation: imitate,
            agent_steps: self.agent_steps,
            rollout_steps_per_s: nan,
            rollout_sr: nan,
            drawn_share: nan,
            mean_return: nan,
            policy_loss: nan,
            value_loss: nan,
            entropy: nan,
            blocking_loss: nan,
            valid_loss: nan,
            anchor_kl: nan,
            approx_kl: nan,
            clip_fraction: nan,
            imitation_loss: nan,
            val_sr: nan,
            val_ar: nan,
            val_ms: nan,
        };
        if imitate {
            let path = self.dir.join(format!("imitation-{}.demo", u + 1));
            let gen_config = spec.gen_config(spec.imitation_instances, mix(spec.seed ^ 0x494C ^ mix(u)));
            progress.suspend(|| generate_file(&gen_config, None, self.threads(), &path, &|_| {}))?;
            let episodes = read_episodes(&path, self.config.horizon)?;
            let (loss, _) = imitation_pass(
                &self.net,
                &mut self.vars,
                &mut self.adam,
                &mut self.optimizer_steps,
                &episodes,
                self.config,
                (spec.learning_rate, spec.grad_clip),
            )?;
            fs::remove_file(&path).map_err(|e| TrainerError::File {
                path: path.clone(),
                message: e.to_string(),
            })?;
            row.imitation_loss = loss;
        } else {
            let settings = RolloutSettings {
                mix: spec.gen_config(spec.envs, spec.seed),
                update: u,
                envs: spec.envs,
                step_limit: spec.step_limit,
                gamma: spec.gamma,
                lambda: spec.lambda,
                threads: self.threads(),
                shield: spec.shield,
                unstick: spec.unstick,
            };
            let rollout = collect(&self.net, &settings)?;
            let stats: RolloutStats = rollout.stats.clone();
            let sums = self.optimise(&rollout, u)?;
            let n = sums.minibatches.max(1.0);
            self.agent_steps += stats.agent_steps as u64;
            row.agent_steps = self.agent_steps;
            row.rollout_steps_per_s = stats.agent_steps as f64 / stats.wall.as_secs_f64().max(1e-9);
            row.rollout_sr = stats.solved as f64 / stats.envs.max(1) as f64;
            row.drawn_share = stats.drawn as f64 / stats.agent_steps.max(1) as f64;
            row.mean_return = stats.mean_return;
            row.policy_loss = sums.policy / n;
            row.value_loss = sums.value / n;
            row.entropy = -sums.neg_entropy / n;
            row.blocking_loss = sums.blocking / n;
            row.valid_loss = sums.valid / n;
            row.anchor_kl = sums.anchor / n;
            row.approx_kl = sums.approx_kl / n;
            row.clip_fraction = sums.clip_fraction / n;
        }
        self.update += 1;
        Ok(row)
    }

    /// The rollouts' and the expert's worker threads.
    fn threads(&self) -> usize {
        if self.spec.threads == 0 {
            std::thread::available_parallelism().map_or(1, usize::from)
        } else {
            self.spec.threads
        }
    }

    /// `epochs` passes of minibatch Adam steps over the rollout of update `u`.
    fn optimise(&mut self, rollout: &Rollout, u: u64) -> Result<UpdateSums, TrainerError> {
        let spec = self.spec;
        let warm = u < spec.value_warmup_updates;
        let weights = LossWeights {
            policy: if warm { 0.0 } else { spec.policy_weight },
            value: spec.value_weight,
            entropy: if warm { 0.0 } else { spec.entropy_weight },
            blocking: spec.blocking_weight,
            valid: spec.valid_weight,
            anchor: spec.anchor_weight,
            clip: spec.clip,
        };
        let rows = rollout.inputs.len();
        let mut order: Vec<usize> = (0..rows).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(self.config.seed ^ 0x5050 ^ mix(u)));
        let mut sums = UpdateSums::default();
        for _ in 0..spec.epochs {
            order.shuffle(&mut rng);
            for chunk in order.chunks(spec.minibatch) {
                let index: Vec<i64> = chunk.iter().map(|&r| r as i64).collect();
                let index = Tensor::from_slice(&index);
                let batch = Batch::new(chunk.iter().map(|&r| &rollout.inputs[r]), Device::Cpu)?;
                let state = LstmBatch {
                    h: rollout.h.index_select(0, &index),
                    c: rollout.c.index_select(0, &index),
                };
                let pick = |v: &[f32]| Tensor::from_slice(&chunk.iter().map(|&r| v[r]).collect::<Vec<f32>>());
                let targets = PpoTargets {
                    action: Tensor::from_slice(&chunk.iter().map(|&r| rollout.actions[r]).collect::<Vec<i64>>()),
                    temperature: pick(&rollout.temperatures),
                    old_log_prob: pick(&rollout.log_probs),
                    old_value: pick(&rollout.values),
                    advantage: pick(&rollout.advantages),
                    returns: pick(&rollout.returns),
                    blocking: Tensor::from_slice(
                        &chunk
                            .iter()
                            .map(|&r| f32::from(u8::from(rollout.blocking[r] == Some(true))))
                            .collect::<Vec<f32>>(),
                    ),
                    blocking_mask: Tensor::from_slice(
                        &chunk
                            .iter()
                            .map(|&r| f32::from(u8::from(rollout.blocking[r].is_some())))
                            .collect::<Vec<f32>>(),
                    ),
                };
                let out = self.net.forward(&batch, &state)?;
                let anchor_logits = match &self.anchor {
                    Some(anchor) => Some(tch::no_grad(|| anchor.forward(&batch, &state))?.logits),
                    None => None,
                };
                let loss = ppo_loss(
                    &out.logits,
                    &out.value,
                    &out.blocking,
                    &batch.valid,
                    &targets,
                    anchor_logits.as_ref(),
                    &weights,
                )?;
                for var in &mut self.vars {
                    var.zero_grad();
                }
                loss.total.f_backward()?;
                if warm {
                    for (var, _) in self.vars.iter().zip(&self.value_head).filter(|(_, head)| !**head) {
                        let mut grad = var.grad();
                        if grad.defined() {
                            let _ = grad.f_zero_()?;
                        }
                    }
                }
                self.optimizer_steps += 1;
                self.adam.step(
                    &mut self.vars,
                    self.optimizer_steps as i32,
                    spec.learning_rate,
                    spec.grad_clip,
                )?;
                sums.minibatches += 1.0;
                sums.policy += loss.policy;
                sums.value += loss.value;
                sums.neg_entropy += loss.neg_entropy;
                sums.blocking += loss.blocking;
                sums.valid += loss.valid;
                sums.anchor += loss.anchor;
                sums.approx_kl += loss.approx_kl;
                sums.clip_fraction += loss.clip_fraction;
            }
        }
        Ok(sums)
    }

    /// Writes `checkpoints/step-N/` (N: updates done).
    fn checkpoint(&self, time: f64) -> Result<PathBuf, TrainerError> {
        let state = PpoState {
            update: self.update,
            optimizer_steps: self.optimizer_steps,
            agent_steps: self.agent_steps,
            elapsed_s: time,
        };
        write_checkpoint(
            &checkpoint_dir(&self.dir, self.update),
            &self.net.to_blob()?,
            &self.adam.named(),
            &state,
        )
    }
}

/// The PPO curves against minutes: return, SRs, losses, entropy.
fn curves(rows: &[PpoRow]) -> Result<String, TrainerError> {
    let series = |label: &str, y: fn(&PpoRow) -> f64| Series {
        label: label.to_owned(),
        points: rows
            .iter()
            .map(|r| (r.time_s / 60.0, y(r)))
            .filter(|(_, y)| y.is_finite())
            .collect(),
    };
    let figure = Figure {
        x_label: "PPO time (min)".to_owned(),
        y_label: String::new(),
        panels: vec![
            Panel {
                title: "mean return of an agent's episode".to_owned(),
                series: vec![series("rollouts", |r| r.mean_return)],
            },
            Panel {
                title: "SR".to_owned(),
                series: vec![
                    series("rollouts (paper protocol, sampled)", |r| r.rollout_sr),
                    series("validation (pibt shield, greedy)", |r| r.val_sr),
                ],
            },
            Panel {
                title: "losses".to_owned(),
                series: vec![
                    series("policy", |r| r.policy_loss),
                    series("value", |r| r.value_loss),
                    series("imitation", |r| r.imitation_loss),
                ],
            },
            Panel {
                title: "entropy and KL".to_owned(),
                series: vec![
                    series("entropy", |r| r.entropy),
                    series("approx KL", |r| r.approx_kl),
                    series("KL to the anchor", |r| r.anchor_kl),
                ],
            },
        ],
    };
    Ok(plot::svg(&figure, &PlotOptions::default())?)
}
