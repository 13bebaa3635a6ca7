//! Throughput of the tch network (feature `torch`): one training step (forward, backward and
//! Adam) and one batched inference of the default network at batch 512, on 2 threads, with
//! observations of 8 and of 64 agents from simulated episodes. Prints samples per second.
//!
//!   cargo bench -p alpha-train --features torch --bench train_step
//!
//! `ALPHA_BENCH_THREADS` overrides the thread count.

use std::time::Instant;

use alpha_core::net_config::NetConfig;
use alpha_core::observation::NetworkInput;
use alpha_train::generate::MapKind;
use alpha_train::train::{AlphaNet, Batch, LstmBatch, masked_log_softmax};
use tch::nn::OptimizerConfig;
use tch::{Device, Kind, Reduction, Tensor, nn};

#[path = "../tests/common/mod.rs"]
mod common;

use common::episode_inputs;

const BATCH: usize = 512;

/// At least `BATCH` observations of `agents`-agent episodes on room maps of side `side`.
fn inputs(agents: usize, side: usize) -> Vec<NetworkInput> {
    let steps = BATCH.div_ceil(agents) / 2 + 1;
    let mut all: Vec<NetworkInput> = (1..=2)
        .flat_map(|seed| episode_inputs(MapKind::Room, side, agents, seed, steps))
        .collect();
    all.truncate(BATCH);
    all
}

/// Seconds per call of `f`, after two warm-up calls, over at least 3 s.
fn time(mut f: impl FnMut()) -> f64 {
    f();
    f();
    let start = Instant::now();
    let mut calls = 0;
    while calls < 5 || start.elapsed().as_secs_f64() < 3.0 {
        f();
        calls += 1;
    }
    start.elapsed().as_secs_f64() / f64::from(calls)
}

fn main() {
    let threads = std::env::var("ALPHA_BENCH_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(2);
    tch::set_num_threads(threads);
    println!("default network, batch {BATCH}, {threads} threads");
    for (agents, side) in [(8, 20), (64, 40)] {
        let inputs = inputs(agents, side);
        assert_eq!(inputs.len(), BATCH);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = AlphaNet::new(&vs.root(), &NetConfig::default(), 1).expect("network");
        let mut opt = nn::Adam::default().build(&vs, 1e-4).expect("optimizer");
        let building = time(|| {
            Batch::new(&inputs, Device::Cpu).expect("batch");
        });
        let batch = Batch::new(&inputs, Device::Cpu).expect("batch");
        let n = BATCH as i64;
        let hidden = i64::from(net.config().hidden);
        let target = Tensor::randint(5, [n], (Kind::Int64, Device::Cpu));
        let blocked = Tensor::randint(2, [n], (Kind::Float, Device::Cpu));
        let train = time(|| {
            let state = LstmBatch::zeros(n, hidden, Device::Cpu);
            let out = net.forward(&batch, &state).expect("forward");
            let policy = masked_log_softmax(&out.logits, &batch.valid)
                .gather(1, &target.unsqueeze(1), false)
                .mean(Kind::Float)
                .neg();
            let blocking =
                out.blocking
                    .binary_cross_entropy_with_logits::<&Tensor>(&blocked, None, None, Reduction::Mean);
            let loss = policy + 0.5 * blocking + 0.5 * out.value.square().mean(Kind::Float);
            opt.backward_step_clip_norm(&loss, 10.0);
        });
        let infer = time(|| {
            let state = LstmBatch::zeros(n, hidden, Device::Cpu);
            tch::no_grad(|| net.forward(&batch, &state)).expect("forward");
        });
        let rate = |seconds: f64| BATCH as f64 / seconds;
        println!(
            "{agents:>2} agents: train step {:>7.0} samples/s ({:.1} ms), inference {:>7.0} samples/s, batch building {:>8.0} samples/s",
            rate(train),
            1e3 * train,
            rate(infer),
            rate(building)
        );
    }
}
