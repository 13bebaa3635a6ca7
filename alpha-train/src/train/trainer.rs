//! `alpha train`'s loop: behaviour cloning of expert demonstrations with the recurrent state
//! carried along each episode, Adam with a warm-up and cosine schedule and gradient clipping,
//! and every few minutes a held-out measurement, a closed-loop validation, a line in `log.csv`,
//! the plot `curves.svg` and a checkpoint that `--resume` continues from exactly.
//!
//! # Batches and the recurrent state
//! The trainer walks a set of episodes at once, one step of each per optimizer step: a batch is
//! every agent of every walked episode at that episode's current step
//! ([`Episode::step_samples`]), and episodes join the set (in a seeded random order, epoch after
//! epoch) until the batch holds [`TrainConfig::batch_size`] rows. Each row's LSTM state is the
//! one the network produced for that agent at the previous step (zero at step 0) and carries no
//! gradient: the reference code's one-step truncation, with the state of the weights of one
//! optimizer step before.
//!
//! # Losses
//! - Action: cross-entropy of the masked log-softmax over the valid actions
//!   ([`masked_log_softmax`]) against the expert's action, weighted per row (see
//!   [`TrainConfig::on_goal_weight`], [`TrainConfig::non_executable_weight`]); an invalid label
//!   always has weight 0 (the masked softmax gives it probability 0).
//! - Blocking: binary cross-entropy of the blocking logit on the rows with a blocking label.
//! - Valid action: binary cross-entropy of each logit's sigmoid against the valid-action mask.
//!
//! # DAgger
//! With a `[dagger]` table ([`DaggerSpec`]) the loop stops after every `every_steps` optimizer
//! steps, rolls the current weights out and has the expert relabel the visited states
//! ([`rollout_file`]); the episodes join the training set and a new epoch starts over it. The
//! walked episodes keep their place and state. A checkpoint records the rounds done; `--resume`
//! reads their files back in order, so the training set is the one the run had.
//!
//! # Run folder
//! `config.json` ([`CONFIG_FILE`]), `data-K.demo` (generated demonstrations), `dagger-R.demo` and
//! `dagger.csv` (DAgger round R's episodes and a line per round), `log.csv`, `curves.svg`,
//! `validation/step-N/` (the validation episodes) and `checkpoints/step-N/` with `weights.blob`
//! (f32), `state.ot` (Adam's moments, the walked episodes' LSTM states) and `state.json` (step,
//! epoch, data position, elapsed time).

use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use alpha_core::nn::Precision;
use alpha_core::observation::FeatureScales;
use alpha_core::robot::{ActionChoice, Fallback, Unstick};
use alpha_core::{Action, PriorityTieBreak, Ties};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn};

use super::adam::Adam;
use super::auxiliary::{blocking_loss, valid_action_loss};
use super::config::{DaggerSpec, DataSpec, TrainConfig, ValidationSpec};
use super::{AlphaNet, Batch, LstmBatch, TrainError, greedy_actions, masked_log_softmax};
use crate::data::{DataError, DataReader, Episode, GenError, generate_file, rollout_file};
use crate::eval::policy::{LoadError, LoadedPolicy, ModelSpec, PolicySpec};
use crate::eval::run::{EvalError, RunOptions};
use crate::eval::suite::{Block, MapSource, Suite};
use crate::generate::MapKind;
use crate::model::{self, ModelError};
use crate::plot::{self, Figure, Panel, PlotError, PlotOptions, Series};
use crate::run_folder::{STATE_FILE, WEIGHTS_FILE, checkpoint_dir, checkpoints, checkpoints_dir};
use crate::shield::Shield;

/// The run folder's copy of the configuration (JSON): what `--resume` reads.
pub const CONFIG_FILE: &str = "config.json";
/// Held-out episodes measured at each validation, at most (bounds its time).
const HELD_OUT_MEASURED: usize = 24;

/// What can go wrong in a training run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainerError {
    /// The network or libtorch failed.
    #[error(transparent)]
    Net(#[from] TrainError),
    /// libtorch failed.
    #[error(transparent)]
    Torch(#[from] tch::TchError),
    /// A demonstration file could not be read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// Demonstrations could not be generated.
    #[error(transparent)]
    Gen(#[from] GenError),
    /// `alpha-core` refused a stored sample.
    #[error("a stored sample: {0}")]
    Sample(#[from] alpha_core::Error),
    /// A blob could not be written or read.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The validation's policy could not be loaded.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The validation could not run.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// A PPO rollout failed.
    #[error(transparent)]
    Rollout(#[from] super::ppo::rollout::RolloutError),
    /// The plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file of the run folder could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The settings are unusable, or the data holds no sample.
    #[error("{0}")]
    Config(String),
    /// `--resume` found no checkpoint, or one that does not fit the run.
    #[error("{path}: {message}")]
    Checkpoint {
        /// The run folder or checkpoint.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// How a run goes, besides its configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// Continue from the last checkpoint of the run folder.
    pub resume: bool,
    /// libtorch's and the data generator's threads.
    pub threads: usize,
    /// Draw a progress bar on standard error.
    pub progress: bool,
    /// Stop (with a checkpoint) once this many optimizer steps are done, before
    /// [`TrainConfig::steps`]: an interrupted run, for tests.
    pub stop_after: Option<u64>,
    /// The same for the PPO phase, in updates ([`PpoSpec::updates`](super::PpoSpec::updates)).
    pub stop_after_updates: Option<u64>,
}

/// One line of `log.csv`: the state of the run at a validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogRow {
    /// Wall time of training so far (resumed runs included), seconds.
    pub time_s: f64,
    /// Optimizer steps done.
    pub step: u64,
    /// Rows trained on so far.
    pub samples: u64,
    /// Epochs started over the training episodes.
    pub epoch: u64,
    /// The learning rate of the last step.
    pub learning_rate: f64,
    /// Rows per second since the last line.
    pub samples_per_s: f64,
    /// Mean total loss over the steps since the last line.
    pub loss: f64,
    /// Mean action loss since the last line.
    pub action_loss: f64,
    /// Mean blocking loss since the last line.
    pub blocking_loss: f64,
    /// Mean valid-action loss since the last line.
    pub valid_loss: f64,
    /// Greedy accuracy on the executable labels since the last line.
    pub accuracy: f64,
    /// The same, on agents not standing on their goal.
    pub off_goal_accuracy: f64,
    /// Total loss on the held-out episodes (NaN without any).
    pub held_out_loss: f64,
    /// Greedy accuracy on their executable labels.
    pub held_out_accuracy: f64,
    /// The same, on agents not standing on their goal.
    pub held_out_off_goal_accuracy: f64,
    /// Validation SR under the `pibt` shield (NaN when validation is off).
    pub val_sr: f64,
    /// Validation AR.
    pub val_ar: f64,
    /// Validation MS.
    pub val_ms: f64,
}

/// What a finished (or stopped) run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// Optimizer steps done in all sessions.
    pub steps: u64,
    /// The total loss of each step of this session, in order.
    pub losses: Vec<f64>,
    /// The last line of `log.csv`.
    pub last: LogRow,
    /// The last checkpoint's folder.
    pub checkpoint: PathBuf,
}

/// A walked episode: which, its next step, and its agents' LSTM states.
struct Cursor {
    episode: usize,
    step: usize,
    h: Tensor,
    c: Tensor,
}

/// The data position: the epoch's episode order, the next episode in it, the walked set.
struct Walk {
    epoch: u64,
    order: Vec<usize>,
    next: usize,
    cursors: Vec<Cursor>,
}

/// The part of a checkpoint that is not tensors.
#[derive(Debug, Serialize, Deserialize)]
struct CheckpointState {
    step: u64,
    samples: u64,
    elapsed_s: f64,
    epoch: u64,
    next: usize,
    cursors: Vec<(usize, usize)>,
    /// DAgger rounds whose episodes are in the training set.
    #[serde(default)]
    dagger_rounds: usize,
}

/// The partial losses and the accuracy counts of one batch, or their sums over a stretch.
#[derive(Debug, Clone, Copy, Default)]
struct Figures {
    action: f64,
    blocking: f64,
    valid: f64,
    correct: f64,
    counted: f64,
    off_correct: f64,
    off_counted: f64,
}

/// Sums of a stretch of steps, for a log line.
#[derive(Default)]
struct Sums {
    steps: u64,
    rows: u64,
    loss: f64,
    figures: Figures,
}

/// The losses and counts of one batch.
struct BatchLoss {
    total: Tensor,
    figures: Figures,
}

/// The labels of a batch, as tensors.
struct Targets {
    action: Tensor,
    weight: Tensor,
    executable: Tensor,
    off_goal: Tensor,
    blocking: Tensor,
    blocking_mask: Tensor,
}

/// A run: the network, the data and the optimizer.
struct Trainer<'a> {
    config: &'a TrainConfig,
    out: &'a Path,
    options: &'a TrainOptions,
    net: AlphaNet,
    vars: Vec<Tensor>,
    adam: Adam,
    train: Vec<Episode>,
    held_out: Vec<Episode>,
    walk: Walk,
    step: u64,
    samples: u64,
    log: Vec<LogRow>,
    /// DAgger rounds done (their episodes appended to `train`).
    dagger_rounds: usize,
}

/// Trains the network of a run folder `out` as `config` says; see the [module docs](self).
///
/// Errors: unusable settings, an unreadable or ungeneratable data source, a run folder that
/// already holds a run (without `resume`) or no checkpoint (with it), libtorch's.
pub fn train(config: &TrainConfig, out: &Path, options: &TrainOptions) -> Result<TrainReport, TrainerError> {
    config.check().map_err(TrainerError::Config)?;
    tch::set_num_threads(options.threads.max(1) as i32);
    tch::manual_seed(config.seed as i64);
    if !options.resume && checkpoints_dir(out).exists() {
        return Err(TrainerError::Checkpoint {
            path: out.to_path_buf(),
            message: "already holds a run: continue it with --resume, or give another --out".to_owned(),
        });
    }
    create_dir(out)?;
    let json = serde_json::to_vec_pretty(config).map_err(|e| TrainerError::Config(e.to_string()))?;
    write_file(&out.join(CONFIG_FILE), &json)?;
    let (train, held_out) = load_data(config, out, options)?;
    let vs = nn::VarStore::new(Device::Cpu);
    let mut net = AlphaNet::new(&vs.root(), &config.network, config.seed)?;
    if let Some(path) = &config.init {
        net.load_blob(&model::load(path)?)?;
    }
    let vars: Vec<Tensor> = net.variables().map(|(_, t)| t.shallow_clone()).collect();
    let adam = Adam::new(&vars);
    let walk = Walk {
        epoch: 0,
        order: episode_order(config.seed, 0, train.len()),
        next: 0,
        cursors: Vec::new(),
    };
    let mut trainer = Trainer {
        config,
        out,
        options,
        net,
        vars,
        adam,
        train,
        held_out,
        walk,
        step: 0,
        samples: 0,
        log: Vec::new(),
        dagger_rounds: 0,
    };
    let elapsed = if options.resume { trainer.resume()? } else { 0.0 };
    trainer.run(elapsed)
}

/// The episodes of every data source (generating missing ones into `out`), split into the
/// training and the held-out episodes.
fn load_data(
    config: &TrainConfig,
    out: &Path,
    options: &TrainOptions,
) -> Result<(Vec<Episode>, Vec<Episode>), TrainerError> {
    let mut episodes = Vec::new();
    for (k, spec) in config.data.iter().enumerate() {
        let path = match (spec, spec.gen_config(config.horizon)) {
            (DataSpec::File { file }, _) => file.clone(),
            (_, Some(gen_config)) => {
                let path = out.join(format!("data-{k}.demo"));
                if !path.exists() {
                    let bar = bar(options.progress, gen_config.instances as u64, "instances solved");
                    generate_file(&gen_config, None, options.threads, &path, &|_| bar.inc(1))?;
                    bar.finish_and_clear();
                }
                path
            }
            (_, None) => continue,
        };
        episodes.extend(read_episodes(&path, config.horizon)?);
    }
    let (mut train, mut held_out) = (Vec::new(), Vec::new());
    for (i, episode) in episodes.into_iter().enumerate() {
        if config.held_out > 0 && i % config.held_out == config.held_out - 1 {
            held_out.push(episode);
        } else {
            train.push(episode);
        }
    }
    if train.is_empty() {
        return Err(TrainerError::Config(
            "the data holds no training episode with a step".to_owned(),
        ));
    }
    Ok((train, held_out))
}

/// The episodes of a demonstration file that have at least one step; the file must have been
/// made with intent horizon `horizon` (the configuration's), or it is refused with its name.
pub(super) fn read_episodes(path: &Path, horizon: usize) -> Result<Vec<Episode>, TrainerError> {
    let mut reader = DataReader::open(path)?;
    let made_with = reader.header().horizon;
    if made_with != horizon {
        return Err(TrainerError::Config(format!(
            "{}: the demonstrations were made with intent horizon {made_with}, the configuration's horizon is {horizon}",
            path.display()
        )));
    }
    let mut episodes = Vec::new();
    while let Some(episode) = reader.next_episode()? {
        if episode.info.steps > 0 {
            episodes.push(episode);
        }
    }
    Ok(episodes)
}

/// The file of DAgger round `round` in the run folder `out`.
fn dagger_file(out: &Path, round: usize) -> PathBuf {
    out.join(format!("dagger-{round}.demo"))
}

/// The order of the training episodes in `epoch`: a shuffle seeded by the run's seed and the
/// epoch.
fn episode_order(seed: u64, epoch: u64, episodes: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..episodes).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ epoch.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    order.shuffle(&mut rng);
    order
}

/// A progress bar of `len` steps (hidden unless `show`).
pub(super) fn bar(show: bool, len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(len),
        if show {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    let template = format!("{{bar:30}} {{pos}}/{{len}} {what} {{msg}}, {{elapsed}} elapsed, eta {{eta}}");
    bar.set_style(ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    bar
}

/// Creates a folder and its parents.
pub(super) fn create_dir(path: &Path) -> Result<(), TrainerError> {
    fs::create_dir_all(path).map_err(|e| TrainerError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Writes a file atomically.
pub(super) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), TrainerError> {
    crate::atomic_file::write(path, bytes).map_err(|e| TrainerError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Reads a file.
pub(super) fn read_file(path: &Path) -> Result<Vec<u8>, TrainerError> {
    fs::read(path).map_err(|e| TrainerError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

impl Trainer<'_> {
    /// Restores the last checkpoint; returns the training time before it, in seconds.
    fn resume(&mut self) -> Result<f64, TrainerError> {
        let Some((_, dir)) = checkpoints(self.out).pop() else {
            return Err(TrainerError::Checkpoint {
                path: self.out.to_path_buf(),
                message: "no checkpoint to resume from".to_owned(),
            });
        };
        let bad = |message: String| TrainerError::Checkpoint {
            path: dir.clone(),
            message,
        };
        let state: CheckpointState =
            serde_json::from_slice(&read_file(&dir.join(STATE_FILE))?).map_err(|e| bad(format!("state.json: {e}")))?;
        self.net.load_blob(&read_file(&dir.join(WEIGHTS_FILE))?)?;
        let tensors = Tensor::load_multi(dir.join("state.ot"))?;
        let find = |name: String| -> Result<Tensor, TrainerError> {
            tensors
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, t)| t.shallow_clone())
                .ok_or_else(|| bad(format!("state.ot has no tensor {name}")))
        };
        self.adam
            .restore(&tensors)
            .map_err(|name| bad(format!("state.ot has no tensor {name}")))?;
        for round in 0..state.dagger_rounds {
            self.train
                .extend(read_episodes(&dagger_file(self.out, round), self.config.horizon)?);
        }
        self.dagger_rounds = state.dagger_rounds;
        if state.cursors.iter().any(|(e, _)| *e >= self.train.len()) {
            return Err(bad("an episode beyond the data: another data set".to_owned()));
        }
        self.walk = Walk {
            epoch: state.epoch,
            order: episode_order(self.config.seed, state.epoch, self.train.len()),
            next: state.next,
            cursors: state
                .cursors
                .iter()
                .enumerate()
                .map(|(k, &(episode, step))| {
                    Ok(Cursor {
                        episode,
                        step,
                        h: find(format!("h.{k}"))?,
                        c: find(format!("c.{k}"))?,
                    })
                })
                .collect::<Result<_, TrainerError>>()?,
        };
        self.step = state.step;
        self.samples = state.samples;
        self.log = read_log::<LogRow>(&self.out.join("log.csv"))?
            .into_iter()
            .filter(|r| r.step <= state.step)
            .collect();
        Ok(state.elapsed_s)
    }

    /// The training loop, from `elapsed` seconds of earlier sessions.
    fn run(&mut self, elapsed: f64) -> Result<TrainReport, TrainerError> {
        let config = self.config;
        let budget = config.time_budget_min * 60.0;
        let every = Duration::from_secs_f64(config.validate_every_min * 60.0);
        let end = self.options.stop_after.map_or(config.steps, |s| s.min(config.steps));
        let start = Instant::now();
        let progress = bar(self.options.progress, config.steps, "steps");
        progress.set_position(self.step);
        let mut sums = Sums::default();
        let mut losses = Vec::new();
        let mut last_log = Instant::now();
        let mut checkpoint = None;
        while self.step < end && elapsed + start.elapsed().as_secs_f64() < budget {
            if let Some(dagger) = config.dagger.as_ref().filter(|d| self.dagger_due(d)) {
                progress.suspend(|| self.dagger_round(dagger, elapsed + start.elapsed().as_secs_f64()))?;
            }
            let lr = config.learning_rate_at(self.step);
            let (loss, rows) = self.train_step(lr, &mut sums)?;
            losses.push(loss);
            self.step += 1;
            self.samples += rows;
            let rate = sums.rows as f64 / last_log.elapsed().as_secs_f64().max(1e-9);
            progress.set_position(self.step);
            progress.set_message(format!(
                "{rate:.0} samples/s, loss {:.3}, acc {:.3}",
                sums.loss / sums.steps.max(1) as f64,
                sums.accuracy()
            ));
            if last_log.elapsed() >= every {
                let time = elapsed + start.elapsed().as_secs_f64();
                checkpoint = Some(self.log_and_checkpoint(&sums, last_log.elapsed(), time, lr)?);
                sums = Sums::default();
                last_log = Instant::now();
            }
        }
        let done_at = self.log.last().map(|r| r.step);
        let checkpoint = match checkpoint {
            Some(c) if done_at == Some(self.step) => c,
            _ => {
                let time = elapsed + start.elapsed().as_secs_f64();
                let lr = config.learning_rate_at(self.step.saturating_sub(1));
                self.log_and_checkpoint(&sums, last_log.elapsed(), time, lr)?
            }
        };
        progress.finish_and_clear();
        let last = self
            .log
            .last()
            .cloned()
            .ok_or_else(|| TrainerError::Config("no log line".to_owned()))?;
        Ok(TrainReport {
            steps: self.step,
            losses,
            last,
            checkpoint,
        })
    }

    /// One optimizer step on the walked episodes' current steps; returns the total loss and the
    /// rows.
    fn train_step(&mut self, lr: f64, sums: &mut Sums) -> Result<(f64, u64), TrainerError> {
        self.fill();
        let scales = *self.net.feature_scales();
        let (batch, targets) = rows(&self.train, &self.walk.cursors, &scales, self.config)?;
        let state = cursor_state(&self.walk.cursors);
        let forward = self.net.forward(&batch, &state)?;
        let loss = batch_loss(self.config, &forward.logits, &forward.blocking, &batch, &targets)?;
        for var in &mut self.vars {
            var.zero_grad();
        }
        loss.total.f_backward()?;
        self.adam_step(lr)?;
        let total = f64::try_from(&loss.total)?;
        let rows = batch.len() as u64;
        sums.add(total, rows, &loss);
        advance(&mut self.walk.cursors, &self.train, &forward.state);
        Ok((total, rows))
    }

    /// Whether DAgger round `self.dagger_rounds` is due at this step.
    fn dagger_due(&self, dagger: &DaggerSpec) -> bool {
        self.dagger_rounds < dagger.rounds && self.step >= dagger.every_steps * (self.dagger_rounds as u64 + 1)
    }

    /// One DAgger round: the current weights roll out, the expert relabels, the episodes join
    /// the training set, a new epoch starts over it, and a line goes to `dagger.csv`.
    fn dagger_round(&mut self, dagger: &DaggerSpec, time: f64) -> Result<(), TrainerError> {
        let round = self.dagger_rounds;
        let rollouts = dagger.round(round);
        let path = dagger_file(self.out, round);
        let blob = self.net.to_blob()?;
        let bar = bar(
            self.options.progress,
            rollouts.generator.instances as u64,
            &format!("DAgger round {} rollouts", round + 1),
        );
        let threads = if dagger.threads == 0 {
            std::thread::available_parallelism().map_or(1, usize::from)
        } else {
            dagger.threads
        };
        let report = rollout_file(&rollouts, &blob, threads, &path, &|_| bar.inc(1))?;
        bar.finish_and_clear();
        let episodes = read_episodes(&path, self.config.horizon)?;
        let row = DaggerRow {
            round,
            step: self.step,
            time_s: time,
            rollouts: report.instances,
            solved: report.rollouts_solved,
            samples: episodes.iter().map(|e| e.samples.len()).sum(),
            plans: report.rollout_plans,
            fallbacks: report.rollout_fallbacks,
            off_goal_agreement: report.rollout_agreed as f64 / report.rollout_off_goal.max(1) as f64,
            wall_s: report.wall_time.as_secs_f64(),
        };
        self.train.extend(episodes);
        self.dagger_rounds += 1;
        self.walk.epoch += 1;
        self.walk.order = episode_order(self.config.seed, self.walk.epoch, self.train.len());
        self.walk.next = 0;
        let log = self.out.join("dagger.csv");
        let mut rows: Vec<DaggerRow> = read_log(&log)?;
        rows.retain(|r| r.round < round);
        rows.push(row);
        write_log(&log, &rows)
    }

    /// Adds episodes to the walked set, in the epoch's order, until their agents reach the
    /// batch size.
    fn fill(&mut self) {
        let hidden = i64::from(self.net.config().hidden);
        let mut rows: usize = self
            .walk
            .cursors
            .iter()
            .map(|c| self.train[c.episode].info.agents)
            .sum();
        while rows < self.config.batch_size {
            if self.walk.next >= self.walk.order.len() {
                self.walk.epoch += 1;
                self.walk.order = episode_order(self.config.seed, self.walk.epoch, self.train.len());
                self.walk.next = 0;
            }
            let episode = self.walk.order[self.walk.next];
            self.walk.next += 1;
            let n = self.train[episode].info.agents as i64;
            let zeros = LstmBatch::zeros(n, hidden, Device::Cpu);
            self.walk.cursors.push(Cursor {
                episode,
                step: 0,
                h: zeros.h,
                c: zeros.c,
            });
            rows += n as usize;
        }
    }

    /// Adam with the global gradient norm clipped to [`TrainConfig::grad_clip`].
    fn adam_step(&mut self, lr: f64) -> Result<(), TrainerError> {
        let t = (self.step + 1) as i32;
        self.adam.step(&mut self.vars, t, lr, self.config.grad_clip)?;
        Ok(())
    }

    /// Measures the held-out episodes, runs the validation, appends the log line, redraws the
    /// plot and writes a checkpoint; returns the checkpoint's folder.
    fn log_and_checkpoint(
        &mut self,
        sums: &Sums,
        since: Duration,
        time: f64,
        lr: f64,
    ) -> Result<PathBuf, TrainerError> {
        let held = self.held_out_measure()?;
        let val = validate(
            &self.net,
            &self.config.validation,
            self.config.horizon,
            self.out,
            self.step,
            self.options.threads,
        )?;
        let n = sums.steps.max(1) as f64;
        let row = LogRow {
            time_s: time,
            step: self.step,
            samples: self.samples,
            epoch: self.walk.epoch,
            learning_rate: lr,
            samples_per_s: sums.rows as f64 / since.as_secs_f64().max(1e-9),
            loss: sums.loss / n,
            action_loss: sums.figures.action / n,
            blocking_loss: sums.figures.blocking / n,
            valid_loss: sums.figures.valid / n,
            accuracy: sums.accuracy(),
            off_goal_accuracy: sums.off_goal_accuracy(),
            held_out_loss: held.0,
            held_out_accuracy: held.1,
            held_out_off_goal_accuracy: held.2,
            val_sr: val.0,
            val_ar: val.1,
            val_ms: val.2,
        };
        self.log.push(row);
        write_log(&self.out.join("log.csv"), &self.log)?;
        write_file(&self.out.join("curves.svg"), curves(&self.log)?.as_bytes())?;
        self.checkpoint(time)
    }

    /// The held-out episodes' mean loss, accuracy and off-goal accuracy, the LSTM state carried
    /// along each (NaN without held-out episodes).
    fn held_out_measure(&self) -> Result<(f64, f64, f64), TrainerError> {
        if self.held_out.is_empty() {
            return Ok((f64::NAN, f64::NAN, f64::NAN));
        }
        let hidden = i64::from(self.net.config().hidden);
        let scales = *self.net.feature_scales();
        let mut sums = Sums::default();
        tch::no_grad(|| -> Result<(), TrainerError> {
            let measured = &self.held_out[..self.held_out.len().min(HELD_OUT_MEASURED)];
            for group in measured.chunks(8) {
                let mut cursors: Vec<Cursor> = (0..group.len())
                    .map(|episode| {
                        let zeros = LstmBatch::zeros(group[episode].info.agents as i64, hidden, Device::Cpu);
                        Cursor {
                            episode,
                            step: 0,
                            h: zeros.h,
                            c: zeros.c,
                        }
                    })
                    .collect();
                while !cursors.is_empty() {
                    let (batch, targets) = rows(group, &cursors, &scales, self.config)?;
                    let state = cursor_state(&cursors);
                    let forward = self.net.forward(&batch, &state)?;
                    let loss = batch_loss(self.config, &forward.logits, &forward.blocking, &batch, &targets)?;
                    sums.add(f64::try_from(&loss.total)?, batch.len() as u64, &loss);
                    advance(&mut cursors, group, &forward.state);
                }
            }
            Ok(())
        })?;
        Ok((
            sums.loss / sums.steps.max(1) as f64,
            sums.accuracy(),
            sums.off_goal_accuracy(),
        ))
    }

    /// Writes `checkpoints/step-N/` (through a temporary folder renamed into place).
    fn checkpoint(&self, time: f64) -> Result<PathBuf, TrainerError> {
        let mut named = self.adam.named();
        for (k, cursor) in self.walk.cursors.iter().enumerate() {
            named.push((format!("h.{k}"), cursor.h.shallow_clone()));
            named.push((format!("c.{k}"), cursor.c.shallow_clone()));
        }
        let state = CheckpointState {
            step: self.step,
            samples: self.samples,
            elapsed_s: time,
            epoch: self.walk.epoch,
            next: self.walk.next,
            cursors: self.walk.cursors.iter().map(|c| (c.episode, c.step)).collect(),
            dagger_rounds: self.dagger_rounds,
        };
        write_checkpoint(
            &checkpoint_dir(self.out, self.step),
            &self.net.to_blob()?,
            &named,
            &state,
        )
    }
}

/// Writes a checkpoint folder `dir` (imitation's and PPO's): `weights` as [`WEIGHTS_FILE`],
/// `tensors` as `state.ot` and `state` as [`STATE_FILE`], last, through a temporary folder
/// renamed into place, so that a killed run leaves no half-written checkpoint.
pub(super) fn write_checkpoint(
    dir: &Path,
    weights: &[u8],
    tensors: &[(String, Tensor)],
    state: &impl Serialize,
) -> Result<PathBuf, TrainerError> {
    let remove = |path: &Path| {
        fs::remove_dir_all(path).map_err(|e| TrainerError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    };
    let tmp = dir.with_extension("tmp");
    if tmp.exists() {
        remove(&tmp)?;
    }
    create_dir(&tmp)?;
    model::write(&tmp.join(WEIGHTS_FILE), weights)?;
    Tensor::save_multi(tensors, tmp.join("state.ot"))?;
    let json = serde_json::to_vec_pretty(state).map_err(|e| TrainerError::Config(e.to_string()))?;
    write_file(&tmp.join(STATE_FILE), &json)?;
    if dir.exists() {
        remove(dir)?;
    }
    fs::rename(&tmp, dir).map_err(|e| TrainerError::File {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(dir.to_path_buf())
}

impl Sums {
    /// Adds one batch.
    fn add(&mut self, total: f64, rows: u64, loss: &BatchLoss) {
        let (sum, batch) = (&mut self.figures, &loss.figures);
        self.steps += 1;
        self.rows += rows;
        self.loss += total;
        sum.action += batch.action;
        sum.blocking += batch.blocking;
        sum.valid += batch.valid;
        sum.correct += batch.correct;
        sum.counted += batch.counted;
        sum.off_correct += batch.off_correct;
        sum.off_counted += batch.off_counted;
    }

    /// Greedy accuracy on the executable labels.
    fn accuracy(&self) -> f64 {
        self.figures.correct / self.figures.counted.max(1.0)
    }

    /// The same, off the goal.
    fn off_goal_accuracy(&self) -> f64 {
        self.figures.off_correct / self.figures.off_counted.max(1.0)
    }
}

/// The walked episodes' LSTM states, stacked in cursor order: the state input of their batch.
fn cursor_state(cursors: &[Cursor]) -> LstmBatch {
    LstmBatch {
        h: Tensor::cat(&cursors.iter().map(|c| &c.h).collect::<Vec<_>>(), 0),
        c: Tensor::cat(&cursors.iter().map(|c| &c.c).collect::<Vec<_>>(), 0),
    }
}

/// Moves every cursor one step on, each keeping its agents' rows of the new `state` (without
/// gradient), and drops the cursors whose episode has ended.
fn advance(cursors: &mut Vec<Cursor>, episodes: &[Episode], state: &LstmBatch) {
    let (h, c) = (state.h.detach(), state.c.detach());
    let mut offset = 0;
    for cursor in cursors.iter_mut() {
        let n = episodes[cursor.episode].info.agents as i64;
        cursor.h = h.narrow(0, offset, n).copy();
        cursor.c = c.narrow(0, offset, n).copy();
        cursor.step += 1;
        offset += n;
    }
    cursors.retain(|c| c.step < episodes[c.episode].info.steps);
}

/// The batch of the cursors' current steps and its labels.
fn rows(
    episodes: &[Episode],
    cursors: &[Cursor],
    scales: &FeatureScales,
    config: &TrainConfig,
) -> Result<(Batch, Targets), TrainerError> {
    let records = config
        .network
        .intent_records()
        .map_err(|e| TrainerError::Config(e.to_string()))?;
    let mut inputs = Vec::new();
    let (mut action, mut weight, mut executable, mut off_goal) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut blocking, mut blocking_mask) = (Vec::new(), Vec::new());
    for cursor in cursors {
        let episode = &episodes[cursor.episode];
        for sample in episode.step_samples(cursor.step) {
            inputs.push(episode.input(sample, scales, records)?);
            let label = &sample.label;
            let on_goal = sample.cell == sample.goal;
            let w = if !label.valid {
                0.0
            } else if !label.executable() {
                config.non_executable_weight
            } else if on_goal && label.action == Action::Wait {
                config.on_goal_weight
            } else {
                1.0
            };
            action.push(label.action.index() as i64);
            weight.push(w as f32);
            executable.push(label.executable());
            off_goal.push(!on_goal);
            blocking.push(f32::from(u8::from(label.blocking == Some(true))));
            blocking_mask.push(f32::from(u8::from(label.blocking.is_some())));
        }
    }
    let batch = Batch::new(&inputs, Device::Cpu)?;
    let targets = Targets {
        action: Tensor::from_slice(&action),
        weight: Tensor::from_slice(&weight),
        executable: Tensor::from_slice(&executable),
        off_goal: Tensor::from_slice(&off_goal),
        blocking: Tensor::from_slice(&blocking),
        blocking_mask: Tensor::from_slice(&blocking_mask),
    };
    Ok((batch, targets))
}

/// The losses of a batch; see the [module docs](self).
fn batch_loss(
    config: &TrainConfig,
    logits: &Tensor,
    blocking_logits: &Tensor,
    batch: &Batch,
    targets: &Targets,
) -> Result<BatchLoss, TrainerError> {
    let log_p = masked_log_softmax(logits, &batch.valid);
    let picked = log_p
        .gather(1, &targets.action.unsqueeze(1), false)
        .squeeze_dim(1)
        .masked_fill(&targets.weight.eq(0.0), 0.0);
    let action = -(picked * &targets.weight).sum(Kind::Float) / targets.weight.sum(Kind::Float).clamp_min(1e-8);
    let valid = valid_action_loss(logits, &batch.valid)?;
    let blocking = blocking_loss(blocking_logits, &targets.blocking, &targets.blocking_mask)?;
    let total = &action + &blocking * config.blocking_weight + &valid * config.valid_weight;
    let hit = greedy_actions(logits, &batch.valid)
        .eq_tensor(&targets.action)
        .logical_and(&targets.executable);
    let off_hit = hit.logical_and(&targets.off_goal);
    let count = |t: &Tensor| f64::try_from(&t.to_kind(Kind::Float).sum(Kind::Float));
    Ok(BatchLoss {
        figures: Figures {
            action: f64::try_from(&action)?,
            blocking: f64::try_from(&blocking)?,
            valid: f64::try_from(&valid)?,
            correct: count(&hit)?,
            counted: count(&targets.executable)?,
            off_correct: count(&off_hit)?,
            off_counted: count(&targets.executable.logical_and(&targets.off_goal))?,
        },
        total,
    })
}

/// One imitation pass over `episodes` (PPO's imitation updates): all walked together from a
/// zero LSTM state, one Adam step (`adam`, its step count `t`, learning rate and gradient-norm
/// clip `(lr, clip)`) per time step on every agent of the episodes still running, with
/// `config`'s imitation losses and weights. Returns the mean total loss and the rows trained on.
pub(super) fn imitation_pass(
    net: &AlphaNet,
    vars: &mut [Tensor],
    adam: &mut Adam,
    t: &mut u64,
    episodes: &[Episode],
    config: &TrainConfig,
    (lr, clip): (f64, f64),
) -> Result<(f64, u64), TrainerError> {
    let hidden = i64::from(net.config().hidden);
    let scales = *net.feature_scales();
    let mut cursors: Vec<Cursor> = episodes
        .iter()
        .enumerate()
        .filter(|(_, e)| e.info.steps > 0)
        .map(|(episode, e)| {
            let zeros = LstmBatch::zeros(e.info.agents as i64, hidden, Device::Cpu);
            Cursor {
                episode,
                step: 0,
                h: zeros.h,
                c: zeros.c,
            }
        })
        .collect();
    let (mut loss_sum, mut passes, mut trained) = (0.0, 0u64, 0u64);
    while !cursors.is_empty() {
        let (batch, targets) = rows(episodes, &cursors, &scales, config)?;
        let state = cursor_state(&cursors);
        let forward = net.forward(&batch, &state)?;
        let loss = batch_loss(config, &forward.logits, &forward.blocking, &batch, &targets)?;
        for var in vars.iter_mut() {
            var.zero_grad();
        }
        loss.total.f_backward()?;
        *t += 1;
        adam.step(vars, *t as i32, lr, clip)?;
        loss_sum += f64::try_from(&loss.total)?;
        passes += 1;
        trained += batch.len() as u64;
        advance(&mut cursors, episodes, &forward.state);
    }
    Ok((loss_sum / passes.max(1) as f64, trained))
}

/// SR, AR and MS of the network (f32, greedy, `pibt` shield, robots with intent horizon
/// `horizon`) on the validation set; NaN when validation is off.
pub(super) fn validate(
    net: &AlphaNet,
    spec: &ValidationSpec,
    horizon: usize,
    out: &Path,
    step: u64,
    threads: usize,
) -> Result<(f64, f64, f64), TrainerError> {
    if spec.instances == 0 || spec.sizes.is_empty() || spec.agents.is_empty() {
        return Ok((f64::NAN, f64::NAN, f64::NAN));
    }
    let dir = out.join("validation").join(format!("step-{step:08}"));
    if dir.exists() {
        fs::remove_dir_all(&dir).map_err(|e| TrainerError::File {
            path: dir.clone(),
            message: e.to_string(),
        })?;
    }
    create_dir(&dir)?;
    let blob = dir.join("model.blob");
    model::write(&blob, &net.to_blob()?)?;
    let suite = Suite {
        name: "validation".to_owned(),
        blocks: spec
            .sizes
            .iter()
            .map(|&size| Block {
                name: format!("room {size}x{size}"),
                maps: MapSource::Generated {
                    kind: MapKind::Room,
                    size,
                    seed: spec.seed + size as u64 * 1000,
                    instances: spec.instances,
                },
                agents: spec.agents.clone(),
                step_limit: spec.step_limit,
            })
            .collect(),
    };
    let policy = LoadedPolicy::load(
        PolicySpec::Model(ModelSpec {
            path: blob,
            precision: Precision::F32,
            choice: ActionChoice::Greedy,
            shield: Shield::Pibt,
            patience: 0,
            fallback: Fallback::Policy,
            ties: Ties::Random,
            confidence: 0.0,
            unstick: Unstick::OFF,
            horizon,
            escape: None,
            priority: PriorityTieBreak::Index,
        }),
        Duration::ZERO,
    )?;
    let options = RunOptions {
        out: dir,
        threads,
        resume: false,
        shard: None,
        progress: false,
    };
    let rows = crate::eval::run::run(&suite, &[policy], &options)?;
    let n = rows.len().max(1) as f64;
    Ok((
        rows.iter().filter(|r| r.success).count() as f64 / n,
        rows.iter().map(|r| r.arrival_rate).sum::<f64>() / n,
        rows.iter().map(|r| r.makespan as f64).sum::<f64>() / n,
    ))
}

/// One line of `dagger.csv`: a DAgger round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DaggerRow {
    /// The round, 0 first.
    pub round: usize,
    /// The optimizer step it ran at.
    pub step: u64,
    /// Training wall time when it started, seconds.
    pub time_s: f64,
    /// Rollouts run.
    pub rollouts: usize,
    /// Of them, solved within the step limit: the policy's closed-loop SR on the mix.
    pub solved: usize,
    /// Samples recorded.
    pub samples: usize,
    /// Expert plans made (a new plan each time the team left the current one).
    pub plans: usize,
    /// Of them, made by LaCAM because the expert could not in time.
    pub fallbacks: usize,
    /// Off the goal, the fraction of the policy's executed moves that equal the expert's label.
    pub off_goal_agreement: f64,
    /// Wall time of the round, seconds.
    pub wall_s: f64,
}

/// Reads a CSV log of the run folder, `log.csv` or `dagger.csv` (no file: no rows).
pub(super) fn read_log<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, TrainerError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let bad = |e: csv::Error| TrainerError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut reader = csv::Reader::from_path(path).map_err(bad)?;
    reader.deserialize().collect::<Result<Vec<T>, _>>().map_err(bad)
}

/// Writes `log.csv`.
pub(super) fn write_log<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), TrainerError> {
    let bad = |message: String| TrainerError::File {
        path: path.to_path_buf(),
        message,
    };
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer.serialize(row).map_err(|e| bad(e.to_string()))?;
    }
    let bytes = writer.into_inner().map_err(|e| bad(e.to_string()))?;
    write_file(path, &bytes)
}

/// The training curves against minutes: losses, accuracies, validation SR.
fn curves(rows: &[LogRow]) -> Result<String, TrainerError> {
    let series = |label: &str, y: fn(&LogRow) -> f64| Series {
        label: label.to_owned(),
        points: rows
            .iter()
            .map(|r| (r.time_s / 60.0, y(r)))
            .filter(|(_, y)| y.is_finite())
            .collect(),
    };
    let figure = Figure {
        x_label: "training time (min)".to_owned(),
        y_label: String::new(),
        panels: vec![
            Panel {
                title: "loss".to_owned(),
                series: vec![series("train", |r| r.loss), series("held out", |r| r.held_out_loss)],
            },
            Panel {
                title: "greedy accuracy".to_owned(),
                series: vec![
                    series("train", |r| r.accuracy),
                    series("held out", |r| r.held_out_accuracy),
                    series("held out, off goal", |r| r.held_out_off_goal_accuracy),
                ],
            },
            Panel {
                title: "validation SR (pibt shield)".to_owned(),
                series: vec![series("SR", |r| r.val_sr)],
            },
        ],
    };
    Ok(plot::svg(&figure, &PlotOptions::default())?)
}
