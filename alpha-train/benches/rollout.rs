//! Throughput of PPO's rollouts (feature `torch`): agent-steps per second of
//! [`collect`](alpha_train::train::ppo::rollout::collect) with the default network on 2 threads,
//! 16 environments of room maps of side 20 with 8 agents, and of side 40 with 32 agents, 64
//! steps each (fresh weights: no episode ends early). Prints agent-steps per second and the
//! share of the observations and of the forward passes.
//!
//!   cargo bench -p alpha-train --features torch --bench rollout
//!
//! `ALPHA_BENCH_THREADS` overrides the thread count.

use std::time::Duration;

use alpha_core::capacity::DEFAULT_INTENT_HORIZON;
use alpha_core::robot::Unstick;
use alpha_core::{NetConfig, Thinning};
use alpha_train::data::{BlockingScope, Expert, GenConfig};
use alpha_train::generate::MapKind;
use alpha_train::shield::Shield;
use alpha_train::train::AlphaNet;
use alpha_train::train::ppo::rollout::{RolloutSettings, collect};
use tch::{Device, nn};

fn main() {
    let threads = std::env::var("ALPHA_BENCH_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(2);
    tch::set_num_threads(threads as i32);
    println!("default network, 16 environments × 64 steps, {threads} threads");
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::new(&vs.root(), &NetConfig::default(), 1).expect("network");
    for (side, agents) in [(20, 8), (40, 32)] {
        let settings = RolloutSettings {
            mix: GenConfig {
                kinds: vec![MapKind::Room],
                sizes: vec![side],
                agents: vec![agents],
                instances: 16,
                seed: 3,
                expert: Expert::Lacam,
                time_limit: Duration::from_secs(1),
                switches: None,
                blocking: BlockingScope::default(),
                horizon: DEFAULT_INTENT_HORIZON,
                thinning: Thinning::MedialAxis,
            },
            update: 0,
            envs: 16,
            step_limit: 64,
            gamma: 0.95,
            lambda: 0.95,
            threads,
            shield: Shield::None,
            unstick: Unstick::OFF,
        };
        collect(&net, &settings).expect("warm-up rollout");
        let (mut steps, mut wall, mut observe, mut forward) = (0, 0.0, 0.0, 0.0);
        for update in 1..=3 {
            let rollout = collect(
                &net,
                &RolloutSettings {
                    update,
                    ..settings.clone()
                },
            )
            .expect("rollout");
            steps += rollout.stats.agent_steps;
            wall += rollout.stats.wall.as_secs_f64();
            observe += rollout.stats.observe.as_secs_f64();
            forward += rollout.stats.forward.as_secs_f64();
        }
        println!(
            "side {side}, {agents} agents: {:.0} agent-steps/s (observations {:.0} %, forward passes {:.0} %)",
            steps as f64 / wall,
            100.0 * observe / wall,
            100.0 * forward / wall
        );
    }
}
