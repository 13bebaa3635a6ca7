//! PPO's rollouts: many environments stepped together by the current weights.
//!
//! # One rollout ([`collect`])
//! Update `u` runs `envs` environments, environment `e` on instance `u × envs + e` of the mix
//! ([`GenConfig::spec`]: its map, starts and goals), each for at most `step_limit` steps. At
//! every step:
//! 1. every agent of every running environment gets its observation from `alpha-core`'s
//!    `observe` ([`TeamObserver`], the one observation code), on worker threads, an environment
//!    per task;
//! 2. one batched forward pass of every agent of every running environment gives the logits, the
//!    values and the new LSTM states (each agent's state starts at zero with its episode);
//! 3. each agent samples its action from the masked softmax over its valid actions
//!    ([`masked_log_softmax`]), with the environment's own seeded generator, so the rollout does
//!    not depend on the threads; with [`RolloutSettings::unstick`] on, an agent whose
//!    [`JamClock`] fires (the robot's own counts) samples at the unstick temperature instead, and
//!    its row keeps that temperature;
//! 4. under [`Shield::None`] (the paper's protocol) the simulator executes the sampled actions
//!    through its resolver (colliding agents stay); under [`Shield::Pibt`] (CS-PIBT, as the
//!    robots are deployed) each agent's actions ranked by [`ranked_actions`] (the sampled one,
//!    then the others by probability) go through one [`pibt_step`] with PIBT's priorities, and
//!    the simulator executes its moves. Either way the row's action is the sampled one: the
//!    shield is part of the environment. The simulator pays the paper's Table I rewards; the
//!    blocking term (−1 per agent blocked) and the blocking label go to the agents in the
//!    blocking labels' scope ([`BlockingScope`]: an agent waiting on its own goal, in teams
//!    below 32).
//!
//! An environment stops when every agent stands on its goal (its last value is 0) or at the step
//! limit (its last value is the critic's, from one more forward pass). Then GAE
//! ([`advantages`]) runs along each agent's trajectory.
//!
//! Every agent-step is a row: its network input, the LSTM state it was decided with, the
//! action, its temperature and its log-probability at that temperature, its value, the reward,
//! the blocking label, the advantage and the return, in the order (step, environment, agent).

use std::time::{Duration, Instant};

use alpha_core::observation::{FeatureScales, IntentRecords, NetworkInput};
use alpha_core::robot::{JamClock, Unstick};
use alpha_core::shield::ranked_actions;
use alpha_core::{Action, Cell, Outcome, ValidActions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Device, Tensor};

use super::gae::{Step, advantages};
use crate::data::generate::mix;
use crate::data::{BlockingScope, GenConfig};
use crate::features::{ObserveError, TeamObserver};
use crate::generate::{GenerateError, generate};
use crate::instance::{InstanceError, sample_instance};
use crate::shield::{PibtShield, Shield};
use crate::sim::{Rewards, Simulator};
use crate::train::{AlphaNet, Batch, LstmBatch, TrainError, masked_log_softmax};

/// Why a rollout failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RolloutError {
    /// A map could not be generated.
    #[error("rollout instance {id}: {source}")]
    Map {
        /// The instance.
        id: usize,
        /// The generator's error.
        #[source]
        source: GenerateError,
    },
    /// An instance does not fit its map.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// An observation could not be built.
    #[error(transparent)]
    Observe(#[from] ObserveError),
    /// `alpha-core` refused its input (map graph, intent records, joint move).
    #[error(transparent)]
    Core(#[from] alpha_core::Error),
    /// The network failed.
    #[error(transparent)]
    Net(#[from] TrainError),
    /// libtorch failed.
    #[error(transparent)]
    Torch(#[from] tch::TchError),
    /// A rollout under the veto, which PPO does not support.
    #[error("PPO rollouts run under the none or the pibt shield, not the veto")]
    Veto,
}

/// What a rollout needs besides the weights.
#[derive(Debug, Clone)]
pub struct RolloutSettings {
    /// The instance mix ([`GenConfig::spec`]); its expert is not used.
    pub mix: GenConfig,
    /// The update: environment `e` runs instance `update × envs + e`.
    pub update: u64,
    /// Environments.
    pub envs: usize,
    /// Steps of an episode at most.
    pub step_limit: usize,
    /// Discount γ.
    pub gamma: f64,
    /// GAE's λ.
    pub lambda: f64,
    /// Worker threads of the observations (at least 1).
    pub threads: usize,
    /// How the sampled actions become moves: [`Shield::None`] or [`Shield::Pibt`] (a
    /// [`Shield::Veto`] rollout is refused).
    pub shield: Shield,
    /// The robots' unstick draws ([`PpoSpec::unstick`](crate::train::config::PpoSpec::unstick));
    /// [`Unstick::OFF`]: every row at temperature 1.
    pub unstick: Unstick,
}

/// The totals of a rollout.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RolloutStats {
    /// Environments run.
    pub envs: usize,
    /// Instances skipped: too few free cells for the team.
    pub unplaceable: usize,
    /// Environments whose agents all reached their goals.
    pub solved: usize,
    /// Agent-steps (rows).
    pub agent_steps: usize,
    /// Of them, the rows drawn at the unstick temperature.
    pub drawn: usize,
    /// Sum over agents of their undiscounted episode return, divided by the agents: the mean
    /// return of an agent's episode.
    pub mean_return: f64,
    /// Wall time of the rollout.
    pub wall: Duration,
    /// Of it, building observations.
    pub observe: Duration,
    /// Of it, the forward passes.
    pub forward: Duration,
}

/// Every row of a rollout (see the [module docs](self)).
#[derive(Debug)]
pub struct Rollout {
    /// Network inputs.
    pub inputs: Vec<NetworkInput>,
    /// LSTM h each row was decided with, `[rows, hidden]`.
    pub h: Tensor,
    /// LSTM c, `[rows, hidden]`.
    pub c: Tensor,
    /// Sampled actions, as [`Action::index`].
    pub actions: Vec<i64>,
    /// The temperature each was sampled at (1, or the unstick temperature).
    pub temperatures: Vec<f32>,
    /// Their log-probabilities at that temperature.
    pub log_probs: Vec<f32>,
    /// The critic's values.
    pub values: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Blocking labels (`None` outside the scope).
    pub blocking: Vec<Option<bool>>,
    /// GAE advantages.
    pub advantages: Vec<f32>,
    /// Returns (advantage + value).
    pub returns: Vec<f32>,
    /// Totals.
    pub stats: RolloutStats,
}

/// One running environment.
struct Env {
    sim: Simulator,
    observer: TeamObserver,
    rng: ChaCha8Rng,
    labelled: bool,
    state: LstmBatch,
    /// Each agent's rows, in step order.
    rows: Vec<Vec<usize>>,
    running: bool,
    /// The PIBT shield (under [`Shield::Pibt`]).
    pibt: Option<PibtShield>,
    /// Each agent's jam counts, for the unstick draws.
    clocks: Vec<JamClock>,
    /// Each agent's cell at the previous step (none before the first).
    previous: Vec<Option<Cell>>,
}

/// The environments of a rollout, the unplaceable instances counted.
fn environments(settings: &RolloutSettings, hidden: i64) -> Result<(Vec<Env>, usize), RolloutError> {
    let scope = BlockingScope::default();
    let mut envs = Vec::with_capacity(settings.envs);
    let mut unplaceable = 0;
    for e in 0..settings.envs {
        let id = settings.update as usize * settings.envs + e;
        let spec = settings.mix.spec(id);
        let grid = generate(spec.kind, spec.size, spec.seed).map_err(|source| RolloutError::Map { id, source })?;
        let Ok(instance) = sample_instance(&grid, spec.agents, spec.seed) else {
            unplaceable += 1;
            continue;
        };
        let labelled = scope.team(instance.agents());
        let observer = TeamObserver::new(&grid, instance.goals(), settings.mix.thinning, settings.mix.horizon)?;
        // The simulator finds who blocks whom; the term is added here, in the labels' scope.
        let rewards = Rewards {
            blocking: 0.0,
            detect_blocking: labelled,
            ..Rewards::default()
        };
        let agents = instance.agents();
        let pibt = (settings.shield == Shield::Pibt).then(|| PibtShield::new(agents, grid.cell_count()));
        envs.push(Env {
            sim: Simulator::new(grid, &instance, rewards)?,
            observer,
            rng: ChaCha8Rng::seed_from_u64(mix(spec.seed ^ 0x5050_0000)),
            labelled,
            state: LstmBatch::zeros(agents as i64, hidden, Device::Cpu),
            rows: vec![Vec::new(); agents],
            running: true,
            pibt,
            clocks: vec![JamClock::NEW; agents],
            previous: vec![None; agents],
        });
    }
    Ok((envs, unplaceable))
}

/// Every agent's network input and valid actions in each running environment (empty for the
/// others), on `threads` worker threads.
fn observe_all(
    envs: &mut [Env],
    scales: &FeatureScales,
    records: IntentRecords,
    threads: usize,
) -> Result<Vec<Vec<(NetworkInput, ValidActions)>>, RolloutError> {
    let observe_env = |env: &mut Env| -> Result<Vec<(NetworkInput, ValidActions)>, RolloutError> {
        if !env.running {
            return Ok(Vec::new());
        }
        let intents = env.observer.intents(&env.sim)?;
        (0..env.sim.positions().len())
            .map(|agent| {
                let obs = env.observer.observe(&env.sim, &intents, agent)?;
                Ok((obs.normalise(scales, records), obs.valid))
            })
            .collect()
    };
    let chunk = envs.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|scope| {
        let tasks: Vec<_> = envs
            .chunks_mut(chunk)
            .map(|part| scope.spawn(move || part.iter_mut().map(observe_env).collect::<Vec<_>>()))
            .collect();
        let mut out = Vec::new();
        for task in tasks {
            match task.join() {
                Ok(results) => {
                    for r in results {
                        out.push(r?);
                    }
                }
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        Ok(out)
    })
}

/// One forward pass over `inputs` with the states of the running environments; the log-softmax
/// rows (5 each), the values and the new states, split by environment.
fn forward(
    net: &AlphaNet,
    envs: &[Env],
    inputs: &[&NetworkInput],
) -> Result<(Vec<f32>, Vec<f32>, LstmBatch, LstmBatch), RolloutError> {
    let batch = Batch::new(inputs.iter().copied(), Device::Cpu)?;
    let running: Vec<&Env> = envs.iter().filter(|e| e.running).collect();
    let state = LstmBatch {
        h: Tensor::cat(&running.iter().map(|e| &e.state.h).collect::<Vec<_>>(), 0),
        c: Tensor::cat(&running.iter().map(|e| &e.state.c).collect::<Vec<_>>(), 0),
    };
    let out = tch::no_grad(|| net.forward(&batch, &state))?;
    let log_p = masked_log_softmax(&out.logits, &batch.valid);
    let log_p = Vec::<f32>::try_from(log_p.flatten(0, -1))?;
    let values = Vec::<f32>::try_from(&out.value)?;
    Ok((log_p, values, state, out.state))
}

/// An action drawn from the distribution of the log-probabilities `log_p` (5, in
/// [`Action::index`] order; −∞ for the invalid ones) with one uniform number of `rng`.
fn sample(log_p: &[f32], rng: &mut ChaCha8Rng) -> usize {
    let u: f64 = rng.random();
    let mut cumulative = 0.0;
    let mut last_valid = 0;
    for (a, lp) in log_p.iter().enumerate() {
        let p = f64::from(lp.exp());
        if p > 0.0 {
            last_valid = a;
        }
        cumulative += p;
        if u < cumulative {
            return a;
        }
    }
    // Rounding left the sum short of u: the last action with probability.
    last_valid
}

/// `log_p` (the log-softmax of the valid actions at temperature 1; −∞ for the invalid ones) at
/// `temperature`: the log-softmax of `log_p / temperature` over the finite entries (`log_p`
/// itself at temperature 1).
fn tempered(log_p: &[f32], temperature: f32) -> [f32; 5] {
    let mut out = [f32::NEG_INFINITY; 5];
    if temperature == 1.0 {
        for (slot, lp) in out.iter_mut().zip(log_p) {
            *slot = *lp;
        }
        return out;
    }
    let max = log_p.iter().copied().fold(f32::NEG_INFINITY, f32::max) / temperature;
    let total: f32 = log_p
        .iter()
        .filter(|lp| lp.is_finite())
        .map(|lp| (lp / temperature - max).exp())
        .sum();
    let log_total = max + total.ln();
    for (slot, lp) in out.iter_mut().zip(log_p) {
        if lp.is_finite() {
            *slot = lp / temperature - log_total;
        }
    }
    out
}

/// Runs one rollout of `net`; see the [module docs](self).
pub fn collect(net: &AlphaNet, settings: &RolloutSettings) -> Result<Rollout, RolloutError> {
    if settings.shield == Shield::Veto {
        return Err(RolloutError::Veto);
    }
    let start = Instant::now();
    let hidden = i64::from(net.config().hidden);
    let scales = *net.feature_scales();
    let records = net
        .config()
        .intent_records()
        .map_err(|e| RolloutError::Net(TrainError::Config(e)))?;
    let (mut envs, unplaceable) = environments(settings, hidden)?;
    let table = Rewards::default();
    let scope = BlockingScope::default();
    let (mut inputs, mut actions, mut log_probs, mut values) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut temperatures = Vec::new();
    let mut drawn = 0;
    let (mut rewards, mut blocking) = (Vec::new(), Vec::new());
    let (mut h_parts, mut c_parts) = (Vec::new(), Vec::new());
    let (mut observe_time, mut forward_time) = (Duration::ZERO, Duration::ZERO);
    let mut actions_of = Vec::new();
    for _ in 0..settings.step_limit {
        if !envs.iter().any(|e| e.running) {
            break;
        }
        let t = Instant::now();
        let observed = observe_all(&mut envs, &scales, records, settings.threads)?;
        observe_time += t.elapsed();
        let t = Instant::now();
        let flat: Vec<&NetworkInput> = observed.iter().flatten().map(|(input, _)| input).collect();
        let (log_p, value, state, next_state) = forward(net, &envs, &flat)?;
        forward_time += t.elapsed();
        h_parts.push(state.h);
        c_parts.push(state.c);
        let mut offset = 0;
        for (env, env_inputs) in envs.iter_mut().zip(observed) {
            if !env.running {
                continue;
            }
            let n = env_inputs.len();
            env.state = LstmBatch {
                h: next_state.h.narrow(0, offset as i64, n as i64),
                c: next_state.c.narrow(0, offset as i64, n as i64),
            };
            actions_of.clear();
            for (agent, (_, valid)) in env_inputs.iter().enumerate() {
                let row = offset + agent;
                let row_log_p = &log_p[row * 5..row * 5 + 5];
                let cell = env.sim.positions()[agent];
                let clock = &mut env.clocks[agent];
                let distance = env.observer.fields.distance(env.sim.grid(), agent, cell);
                clock.tick(
                    cell == env.sim.goals()[agent],
                    env.previous[agent] == Some(cell),
                    distance,
                );
                env.previous[agent] = Some(cell);
                let temperature = if clock.draws(&settings.unstick) {
                    drawn += 1;
                    settings.unstick.temperature
                } else {
                    1.0
                };
                let sampled_from = tempered(row_log_p, temperature);
                let a = sample(&sampled_from, &mut env.rng);
                actions_of.push(Action::ALL[a]);
                actions.push(a as i64);
                temperatures.push(temperature);
                log_probs.push(sampled_from[a]);
                values.push(value[row]);
                env.rows[agent].push(inputs.len() + agent);
                if let Some(pibt) = &mut env.pibt {
                    let mut ranked = [0.0; 5];
                    ranked.copy_from_slice(row_log_p);
                    pibt.preferences_mut()[agent] = ranked_actions(Action::ALL[a], &ranked, *valid);
                }
            }
            inputs.extend(env_inputs.into_iter().map(|(input, _)| input));
            if let Some(pibt) = &mut env.pibt {
                // The shield's moves replace the sampled actions (which the rows keep).
                pibt.step(env.sim.grid(), env.sim.positions(), env.sim.goals(), &mut actions_of)?;
            }
            let on_goal: Vec<bool> = env
                .sim
                .positions()
                .iter()
                .zip(env.sim.goals())
                .map(|(p, g)| p == g)
                .collect();
            let report = env.sim.step(&actions_of)?;
            let (outcomes, paid) = (report.outcomes.to_vec(), report.rewards.to_vec());
            for agent in 0..n {
                let waited = outcomes[agent] == Outcome::Waited;
                let in_scope = env.labelled && scope.agent(waited, on_goal[agent]);
                let blocked = if in_scope { env.sim.blocking()[agent] } else { 0 };
                rewards.push(paid[agent] + table.blocking_term(outcomes[agent], blocked));
                blocking.push(in_scope.then_some(blocked > 0));
            }
            env.running = !env.sim.solved();
            offset += n;
        }
    }
    // The step limit cut the environments still running: their last value is the critic's.
    let cut: Vec<bool> = envs.iter().map(|e| e.running).collect();
    let mut bootstrap: Vec<Vec<f32>> = envs.iter().map(|e| vec![0.0; e.rows.len()]).collect();
    if cut.iter().any(|&c| c) {
        let observed = observe_all(&mut envs, &scales, records, settings.threads)?;
        let flat: Vec<&NetworkInput> = observed.iter().flatten().map(|(input, _)| input).collect();
        let (_, value, _, _) = forward(net, &envs, &flat)?;
        let mut offset = 0;
        for (e, env_inputs) in observed.iter().enumerate() {
            let n = env_inputs.len();
            if n > 0 {
                bootstrap[e].copy_from_slice(&value[offset..offset + n]);
            }
            offset += n;
        }
    }
    let rows = inputs.len();
    let (mut adv, mut ret) = (vec![0.0; rows], vec![0.0; rows]);
    let mut total_return = 0.0;
    let mut agents = 0;
    for (env, last) in envs.iter().zip(&bootstrap) {
        for (trajectory, &bootstrap) in env.rows.iter().zip(last) {
            let steps: Vec<Step> = trajectory
                .iter()
                .map(|&r| Step {
                    reward: rewards[r],
                    value: values[r],
                })
                .collect();
            let (a, g) = advantages(&steps, bootstrap, settings.gamma, settings.lambda);
            for ((&r, a), g) in trajectory.iter().zip(a).zip(g) {
                adv[r] = a;
                ret[r] = g;
            }
            total_return += steps.iter().map(|s| f64::from(s.reward)).sum::<f64>();
            agents += 1;
        }
    }
    let empty = || Tensor::zeros([0, hidden], (tch::Kind::Float, Device::Cpu));
    let stats = RolloutStats {
        envs: envs.len(),
        unplaceable,
        solved: envs.iter().filter(|e| e.sim.solved()).count(),
        agent_steps: rows,
        drawn,
        mean_return: total_return / agents.max(1) as f64,
        wall: start.elapsed(),
        observe: observe_time,
        forward: forward_time,
    };
    Ok(Rollout {
        inputs,
        h: if h_parts.is_empty() {
            empty()
        } else {
            Tensor::cat(&h_parts, 0)
        },
        c: if c_parts.is_empty() {
            empty()
        } else {
            Tensor::cat(&c_parts, 0)
        },
        actions,
        temperatures,
        log_probs,
        values,
        rewards,
        blocking,
        advantages: adv,
        returns: ret,
        stats,
    })
}
