//! PPO (feature `torch`): GAE and the five losses against hand-computed values, rollout
//! observations equal to `alpha-core`'s `observe`, a tiny run that raises the mean return, and a
//! stopped and resumed phase that reaches the weights of an uninterrupted one.

use std::path::Path;

use alpha_core::capacity::DEFAULT_INTENT_HORIZON;
use alpha_core::robot::Unstick;
use alpha_core::{Action, NetConfig, Thinning};
use alpha_train::data::{BlockingScope, Expert, GenConfig};
use alpha_train::features::TeamObserver;
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use alpha_train::run_folder::{WEIGHTS_FILE, checkpoint_dir};
use alpha_train::shield::Shield;
use alpha_train::sim::{Rewards, Simulator};
use alpha_train::train::ppo::gae::{Step, advantages};
use alpha_train::train::ppo::loss::{LossWeights, PpoTargets, ppo_loss};
use alpha_train::train::ppo::rollout::{RolloutSettings, collect};
use alpha_train::train::{
    AlphaNet, Batch, LstmBatch, Mode, PpoSpec, TrainConfig, TrainOptions, ValidationSpec, train_ppo,
};
use tch::{Device, Tensor, nn};

/// The paper's loss weights and clip range, and an anchor weight (used only with anchor logits).
const WEIGHTS: LossWeights = LossWeights {
    policy: 1.0,
    value: 0.08,
    entropy: 0.01,
    blocking: 0.5,
    valid: 0.5,
    anchor: 0.7,
    clip: 0.2,
};

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < 1e-5, "{what}: {a} vs {b}");
}

#[test]
fn gae_matches_hand_computed_values() {
    // γ = 0.9, λ = 0.8, bootstrap V(s_3) = 0.1:
    // δ2 = 0 + 0.9·0.1 − 0.2 = −0.11,            A2 = −0.11
    // δ1 = −0.3 + 0.9·0.2 − 0.5 = −0.62,         A1 = −0.62 + 0.72·(−0.11) = −0.6992
    // δ0 = −0.3 + 0.9·0.5 − 1.0 = −0.85,         A0 = −0.85 + 0.72·(−0.6992) = −1.353424
    let steps = [
        Step {
            reward: -0.3,
            value: 1.0,
        },
        Step {
            reward: -0.3,
            value: 0.5,
        },
        Step {
            reward: 0.0,
            value: 0.2,
        },
    ];
    let (a, g) = advantages(&steps, 0.1, 0.9, 0.8);
    for (got, want) in a.iter().zip([-1.353424, -0.6992, -0.11]) {
        close(f64::from(*got), want, "advantage");
    }
    for (got, want) in g.iter().zip([-0.353424, -0.1992, 0.09]) {
        close(f64::from(*got), want, "return");
    }
    // λ = 1 and a terminal end: the returns are the discounted rewards.
    let (_, g) = advantages(&steps, 0.0, 0.9, 1.0);
    close(f64::from(g[0]), -0.3 - 0.9 * 0.3, "discounted return");
    assert!(advantages(&[], 1.0, 0.9, 0.9).0.is_empty());
}

#[test]
fn the_five_losses_match_hand_computed_values() {
    // Row 0: all five actions valid, equal logits (π = 1/5), action 1, old log π = −1.2.
    // Row 1: actions 0 and 1 valid, logits ln 3 and 0 (π = 3/4, 1/4), action 0, old log π = −0.4.
    let ln3 = 3f64.ln();
    let logits = Tensor::from_slice(&[0f32, 0., 0., 0., 0., ln3 as f32, 0., 0., 0., 0.])
        .reshape([2, 5])
        .set_requires_grad(true);
    let valid = Tensor::from_slice(&[true, true, true, true, true, true, true, false, false, false]).reshape([2, 5]);
    let value = Tensor::from_slice(&[0.5f32, -0.2]);
    let blocking_logits = Tensor::from_slice(&[0f32, 2.0]);
    let targets = PpoTargets {
        action: Tensor::from_slice(&[1i64, 0]),
        temperature: Tensor::from_slice(&[1f32, 1.]),
        old_log_prob: Tensor::from_slice(&[-1.2f32, -0.4]),
        old_value: Tensor::from_slice(&[0f32, 0.]),
        advantage: Tensor::from_slice(&[3f32, 1.]),
        returns: Tensor::from_slice(&[1f32, -1.]),
        blocking: Tensor::from_slice(&[1f32, 0.]),
        blocking_mask: Tensor::from_slice(&[1f32, 0.]),
    };
    let loss = ppo_loss(&logits, &value, &blocking_logits, &valid, &targets, None, &WEIGHTS).unwrap();
    // Advantages 3, 1 normalise to +1, −1. Ratios: e^(−ln 5 + 1.2) = 0.664 (below 0.8: the clipped
    // term 0.8 is not the minimum of a positive advantage), e^(ln 0.75 + 0.4) = 1.119 (inside).
    let (r0, r1) = ((1.2 - 5f64.ln()).exp(), (0.4 + 0.75f64.ln()).exp());
    // J_π = −mean(r0 · 1, r1 · (−1)).
    close(loss.policy, -(r0 - r1) / 2.0, "policy");
    // Row 0: V − V_old = 0.5 clips to 0.2, (0.2 − 1)² = 0.64 beats (0.5 − 1)² = 0.25; row 1: 0.64.
    close(loss.value, 0.64, "value");
    let neg_entropy = (5.0 * 0.2 * 0.2f64.ln() + 0.75 * 0.75f64.ln() + 0.25 * 0.25f64.ln()) / 2.0;
    close(loss.neg_entropy, neg_entropy, "negative entropy");
    // Binary cross-entropy with logits: softplus(−x) for a 1, softplus(x) for a 0; 9 of the 10
    // entries are ln 2, row 1's first is ln(1 + 1/3).
    close(loss.valid, (9.0 * 2f64.ln() + (4.0f64 / 3.0).ln()) / 10.0, "valid");
    close(loss.blocking, 2f64.ln(), "blocking (row 1 has no label)");
    close(
        loss.approx_kl,
        ((-1.2 + 5f64.ln()) + (-0.4 - 0.75f64.ln())) / 2.0,
        "approx KL",
    );
    close(loss.clip_fraction, 0.5, "clip fraction");
    let total = loss.policy + 0.08 * loss.value + 0.01 * loss.neg_entropy + 0.5 * loss.blocking + 0.5 * loss.valid;
    close(f64::try_from(&loss.total).unwrap(), total, "total");
    close(loss.anchor, 0.0, "no anchor, no anchor term");
    // The invalid actions' −∞ log-probabilities reach no gradient.
    loss.total.backward();
    let grad = logits.grad();
    assert!(bool::try_from(grad.isfinite().all()).unwrap(), "{grad}");
    // The anchor: row 0's anchor puts ln 4 on action 0 (π_0 = 1/2, then 1/8 each); row 1's equals
    // the policy (KL 0). KL(π_0 ‖ π) of row 0 = ½ ln(½ / ⅕) + 4 · ⅛ ln(⅛ / ⅕).
    let anchor_logits = Tensor::from_slice(&[4f32.ln(), 0., 0., 0., 0., ln3 as f32, 0., 9., 9., 9.]).reshape([2, 5]);
    let with = ppo_loss(
        &logits,
        &value,
        &blocking_logits,
        &valid,
        &targets,
        Some(&anchor_logits),
        &WEIGHTS,
    )
    .unwrap();
    let kl0 = 0.5 * (0.5f64 / 0.2).ln() + 0.5 * (0.125f64 / 0.2).ln();
    close(
        with.anchor,
        kl0 / 2.0,
        "anchor KL (row 1's invalid logits do not count)",
    );
    close(
        f64::try_from(&with.total).unwrap(),
        total + 0.7 * kl0 / 2.0,
        "total with the anchor",
    );
}

/// The mix of the rollout tests: room maps of side 10, 2 agents.
fn tiny_mix(seed: u64) -> GenConfig {
    GenConfig {
        kinds: vec![MapKind::Room],
        sizes: vec![10],
        agents: vec![2],
        instances: 1,
        seed,
        expert: Expert::Lacam,
        time_limit: std::time::Duration::from_secs(1),
        switches: None,
        blocking: BlockingScope::default(),
        horizon: DEFAULT_INTENT_HORIZON,
        thinning: Thinning::MedialAxis,
    }
}

#[test]
fn rollout_rows_are_alpha_core_observations_of_the_replayed_episode() {
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::new(&vs.root(), &NetConfig::default(), 3).unwrap();
    let mut mix = tiny_mix(11);
    mix.sizes = vec![20];
    mix.agents = vec![6];
    let settings = RolloutSettings {
        mix: mix.clone(),
        update: 2,
        envs: 3,
        step_limit: 12,
        gamma: 0.95,
        lambda: 0.95,
        threads: 2,
        shield: Shield::None,
        unstick: Unstick::OFF,
    };
    let rollout = collect(&net, &settings).unwrap();
    assert_eq!(rollout.stats.envs, 3);
    assert_eq!(rollout.inputs.len(), rollout.stats.agent_steps);
    assert_eq!(
        rollout.h.size(),
        vec![rollout.inputs.len() as i64, i64::from(NetConfig::default().hidden)]
    );
    // Replay each environment with the rollout's actions; rows are (step, environment, agent).
    let records = NetConfig::default().intent_records().unwrap();
    let scales = *net.feature_scales();
    let mut sims = Vec::new();
    for e in 0..3 {
        let spec = mix.spec(2 * 3 + e);
        let grid = generate(spec.kind, spec.size, spec.seed).unwrap();
        let instance = sample_instance(&grid, spec.agents, spec.seed).unwrap();
        let observer =
            TeamObserver::new(&grid, instance.goals(), Thinning::MedialAxis, DEFAULT_INTENT_HORIZON).unwrap();
        sims.push((Simulator::new(grid, &instance, Rewards::default()).unwrap(), observer));
    }
    let mut row = 0;
    while row < rollout.inputs.len() {
        for (sim, observer) in sims.iter_mut().filter(|(s, _)| !s.solved()) {
            let intents = observer.intents(sim).unwrap();
            let mut actions = Vec::new();
            for agent in 0..6 {
                let input = observer
                    .observe(sim, &intents, agent)
                    .unwrap()
                    .normalise(&scales, records);
                assert_eq!(input, rollout.inputs[row], "row {row}");
                let action = Action::ALL[rollout.actions[row] as usize];
                assert!(input.valid[action.index()], "row {row}: a sampled action is valid");
                actions.push(action);
                row += 1;
            }
            let report = sim.step(&actions).unwrap();
            // Off the blocking scope (6 agents wait on their goal only rarely here) the reward is
            // Table I's; the rollout adds −1 per agent blocked only for a labelled agent.
            for (agent, reward) in report.rewards.iter().enumerate() {
                let r = row - 6 + agent;
                if rollout.blocking[r] != Some(true) {
                    assert_eq!(*reward, rollout.rewards[r], "row {r}");
                }
            }
        }
    }
    assert_eq!(row, rollout.inputs.len());
}

/// Short rollouts of 4 environments with 8 agents on the tiny mix's crowded 10 × 10 maps.
fn crowded_rollouts(shield: Shield, unstick: Unstick) -> RolloutSettings {
    let mut mix = tiny_mix(13);
    mix.agents = vec![8];
    RolloutSettings {
        mix,
        update: 0,
        envs: 4,
        step_limit: 24,
        gamma: 0.95,
        lambda: 0.95,
        threads: 1,
        shield,
        unstick,
    }
}

#[test]
fn under_the_pibt_shield_no_rollout_move_collides() {
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::new(&vs.root(), &NetConfig::default(), 5).unwrap();
    let settings = |shield| crowded_rollouts(shield, Unstick::OFF);
    // Table I: a failed move pays −2; off the blocking labels a shielded agent pays 0 or −0.3.
    let collisions = |shield| {
        let rollout = collect(&net, &settings(shield)).unwrap();
        assert!(rollout.stats.agent_steps > 0);
        rollout
            .rewards
            .iter()
            .zip(&rollout.blocking)
            .filter(|(r, b)| **b != Some(true) && **r < -0.31)
            .count()
    };
    assert!(
        collisions(Shield::None) > 0,
        "random weights on crowded 10 x 10 maps collide"
    );
    assert_eq!(collisions(Shield::Pibt), 0);
    assert!(collect(&net, &settings(Shield::Veto)).is_err());
}

#[test]
fn unstick_draws_are_sampled_and_scored_at_their_temperature() {
    // The shipped imitation model: confident, so a draw at temperature 4 often picks what it
    // would not, and a ratio taken at the wrong temperature is far from 1.
    let blob =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/models/alpha-room-f32.blob")).unwrap();
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::from_blob(&vs.root(), &blob).unwrap();
    let unstick = Unstick {
        after: 1,
        temperature: 4.0,
        stalled: 6,
    };
    let settings = crowded_rollouts(Shield::None, unstick);
    let rollout = collect(&net, &settings).unwrap();
    let rows = rollout.inputs.len();
    let drawn = rollout.temperatures.iter().filter(|t| **t == 4.0).count();
    assert_eq!(drawn, rollout.stats.drawn);
    assert!(rollout.temperatures.iter().all(|t| *t == 1.0 || *t == 4.0));
    assert!(drawn > 0 && drawn < rows, "{drawn} of {rows} rows drawn");
    // No agent has stood still or stalled at its first step (the first 4 × 8 rows).
    assert!(rollout.temperatures[..32].iter().all(|t| *t == 1.0));
    let off = collect(&net, &crowded_rollouts(Shield::None, Unstick::OFF)).unwrap();
    assert_eq!(off.stats.drawn, 0);
    assert!(off.temperatures.iter().all(|t| *t == 1.0));

    // Scored by the weights that sampled them, every ratio is 1 when the loss takes each row's
    // temperature, and the drawn rows' are not when it takes 1.
    let batch = Batch::new(rollout.inputs.iter(), Device::Cpu).unwrap();
    let state = LstmBatch {
        h: rollout.h.shallow_clone(),
        c: rollout.c.shallow_clone(),
    };
    let out = tch::no_grad(|| net.forward(&batch, &state)).unwrap();
    let zeros = || Tensor::zeros([rows as i64], (tch::Kind::Float, Device::Cpu));
    let targets = |temperature: Tensor| PpoTargets {
        action: Tensor::from_slice(&rollout.actions),
        temperature,
        old_log_prob: Tensor::from_slice(&rollout.log_probs),
        old_value: Tensor::from_slice(&rollout.values),
        advantage: Tensor::from_slice(&rollout.advantages),
        returns: Tensor::from_slice(&rollout.returns),
        blocking: zeros(),
        blocking_mask: zeros(),
    };
    let score = |temperature: Tensor| {
        ppo_loss(
            &out.logits,
            &out.value,
            &out.blocking,
            &batch.valid,
            &targets(temperature),
            None,
            &WEIGHTS,
        )
        .unwrap()
    };
    let right = score(Tensor::from_slice(&rollout.temperatures));
    assert_eq!(right.clip_fraction, 0.0);
    assert!(right.approx_kl.abs() < 1e-5, "{}", right.approx_kl);
    let wrong = score(Tensor::ones([rows as i64], (tch::Kind::Float, Device::Cpu)));
    assert!(wrong.clip_fraction > 0.0, "{}", wrong.clip_fraction);
}

/// A PPO configuration on the tiny mix, from fresh weights, without validation.
fn ppo_config(updates: u64) -> TrainConfig {
    TrainConfig {
        mode: Mode::Ppo,
        seed: 4,
        data: Vec::new(),
        validation: ValidationSpec {
            instances: 0,
            ..ValidationSpec::default()
        },
        ppo: Some(PpoSpec {
            updates,
            kinds: vec![MapKind::Room],
            sizes: vec![10],
            agents: vec![2],
            seed: 21,
            envs: 16,
            step_limit: 256,
            epochs: 4,
            minibatch: 256,
            learning_rate: 1e-3,
            value_warmup_updates: 0,
            imitation_probability: 0.0,
            threads: 1,
            ..PpoSpec::default()
        }),
        ..TrainConfig::default()
    }
}

fn options(stop_after_updates: Option<u64>, resume: bool) -> TrainOptions {
    TrainOptions {
        resume,
        threads: 1,
        progress: false,
        stop_after: None,
        stop_after_updates,
    }
}

#[test]
fn a_tiny_ppo_run_raises_the_mean_return() {
    let dir = tempfile::tempdir().unwrap();
    let report = train_ppo(&ppo_config(12), dir.path(), &options(None, false)).unwrap();
    assert_eq!(report.updates, 12);
    // Fresh weights wander (about −82 an agent's episode: 256 steps of −0.3 and some collisions);
    // the agents learn to avoid collisions and to walk to their goals.
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let (first, last) = (mean(&report.returns[..3]), mean(&report.returns[9..]));
    assert!(
        last > first + 3.0,
        "mean return {first:.2} -> {last:.2}: {:?}",
        report.returns
    );
}

fn weights(run: &Path, update: u64) -> Vec<u8> {
    std::fs::read(checkpoint_dir(run, update).join(WEIGHTS_FILE)).unwrap()
}

#[test]
fn a_stopped_and_resumed_phase_reaches_the_weights_of_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let (straight, stopped) = (dir.path().join("straight"), dir.path().join("stopped"));
    let mut config = ppo_config(3);
    if let Some(ppo) = config.ppo.as_mut() {
        ppo.envs = 4;
        ppo.step_limit = 16;
        ppo.epochs = 2;
        // Update 1 (of 0, 1, 2) imitates with this seed: the resume crosses an imitation update.
        ppo.imitation_probability = 0.4;
        ppo.imitation_instances = 2;
    }
    let full = train_ppo(&config, &straight, &options(None, false)).unwrap();
    assert_eq!(full.updates, 3);
    let first = train_ppo(&config, &stopped, &options(Some(1), false)).unwrap();
    assert_eq!(first.updates, 1);
    let err = train_ppo(&config, &stopped, &options(None, false)).unwrap_err();
    assert!(err.to_string().contains("--resume"), "{err}");
    let resumed = train_ppo(&config, &stopped, &options(None, true)).unwrap();
    assert_eq!(resumed.updates, 3);
    assert_eq!(weights(&straight, 3), weights(&stopped, 3));
    let log = std::fs::read_to_string(stopped.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 4, "{log}");
}

#[test]
fn a_ppo_mode_needs_its_table_and_checks_it() {
    let mut config = ppo_config(1);
    config.ppo = None;
    assert!(config.check().unwrap_err().contains("[ppo]"));
    let mut config = ppo_config(1);
    if let Some(ppo) = config.ppo.as_mut() {
        ppo.gamma = 1.5;
    }
    assert!(config.check().unwrap_err().contains("gamma"));
    let text = "mode = \"il+ppo\"\n[[data]]\nfile = \"x.demo\"\n[ppo]\nupdates = 0\n";
    assert!(TrainConfig::parse(text).unwrap_err().contains("updates"));
    let text = "mode = \"ppo\"\n[ppo]\nenvs = 4\nsizes = [20]\n";
    let parsed = TrainConfig::parse(text).unwrap();
    assert_eq!(parsed.mode, Mode::Ppo);
    assert_eq!(parsed.ppo.map(|p| (p.envs, p.epochs)), Some((4, 10)));
}
