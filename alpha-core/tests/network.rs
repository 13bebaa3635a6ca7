//! The assembled network: budgets of the default configuration, every ablation runs, recurrence,
//! precision rules and input errors.

mod common;

use alpha_core::Error;
use alpha_core::blob::Blob;
use alpha_core::capacity::{FOV_SIZE, MAX_AGENTS, MAX_NODES};
use alpha_core::net_config::NetConfig;
use alpha_core::network::{LstmState, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::nn::encoder::FullLayerScratch;
use alpha_core::observation::NetworkInput;
use common::{Rng, random_blob};

/// A synthetic input with `nodes` static and `agents` dynamic tokens of random features.
fn input(seed: u64, nodes: usize, agents: usize) -> NetworkInput {
    let mut rng = Rng(seed);
    let mut x = NetworkInput {
        static_tokens: [[0.0; 5]; MAX_NODES],
        static_len: nodes,
        static_ego: 0,
        dynamic_tokens: [[0.0; 9]; MAX_AGENTS],
        dynamic_len: agents,
        fov: [[[0.0; FOV_SIZE]; FOV_SIZE]; 4],
        vector: [rng.signed_f32(), rng.signed_f32(), rng.signed_f32().abs(), 0.25],
        valid: [true; 5],
    };
    for t in x.static_tokens.iter_mut().take(nodes) {
        t.iter_mut().for_each(|v| *v = rng.signed_f32());
    }
    for t in x.dynamic_tokens.iter_mut().take(agents) {
        t.iter_mut().for_each(|v| *v = rng.signed_f32());
    }
    for v in x.fov.iter_mut().flatten().flatten() {
        *v = if rng.signed_f32() > 0.6 { 1.0 } else { 0.0 };
    }
    x
}

fn relative_error(a: &[f32], b: &[f32]) -> f32 {
    let diff: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt();
    let norm: f32 = b.iter().map(|y| y * y).sum::<f32>().sqrt();
    diff / norm.max(1e-6)
}

#[test]
fn default_config_meets_its_budgets() {
    let config = NetConfig::default();
    let params = config.parameters().unwrap();
    let blob = random_blob(&config, 1, Precision::Int8);
    let macs = config.macs(64, 50);
    println!(
        "default config: {params} parameters, int8 blob {} B, {macs} MACs at 64 agents / 50 nodes",
        blob.len()
    );
    assert!(blob.len() <= 256 * 1024, "int8 blob of {} B", blob.len());
    assert!(macs <= 5_000_000, "{macs} MACs");
    // An int8 blob holds one byte per matrix weight and 4 per vector value: more than the weight
    // count, less than the f32 blob.
    let f32_blob = random_blob(&config, 1, Precision::F32);
    assert!(blob.len() > params / 2 && blob.len() < f32_blob.len() / 3);
}

#[test]
fn macs_grow_by_the_per_token_cost() {
    let c = NetConfig::default();
    let (d, heads, f) = (usize::from(c.embed), usize::from(c.heads), usize::from(c.focus_layers));
    // One more dynamic token: its embedding (9·d), its focusing score and scaling (2·d a
    // layer), its score and weighted sum in each head of the ego encoder layer (2·heads·d).
    assert_eq!(c.macs(65, 50) - c.macs(64, 50), 9 * d + f * 2 * d + 2 * heads * d);
    assert_eq!(c.macs(64, 51) - c.macs(64, 50), 5 * d + f * 2 * d + 2 * heads * d);
    let without_dynamic = NetConfig {
        use_dynamic: false,
        ..c
    };
    assert_eq!(without_dynamic.macs(65, 50), without_dynamic.macs(64, 50));
}

#[test]
fn workspace_fits_its_documented_size() {
    println!("Workspace: {} B", Workspace::BYTES);
    #[cfg(not(feature = "large-network"))]
    const {
        assert!(Workspace::BYTES <= 48 * 1024)
    };
    #[cfg(feature = "large-network")]
    const {
        assert!(Workspace::BYTES <= 96 * 1024)
    };
}

/// Every ablation of the paper's table, unshared encoders and two encoder layers.
fn configs() -> Vec<(&'static str, NetConfig)> {
    let small = NetConfig {
        cnn_channels: [4, 8],
        cnn_out: 16,
        vector_out: 8,
        embed: 16,
        heads: 2,
        ffn: 32,
        hidden: 16,
        ..NetConfig::default()
    };
    vec![
        ("default", NetConfig::default()),
        ("small", small),
        (
            "no static graph",
            NetConfig {
                use_static: false,
                ..small
            },
        ),
        (
            "no dynamic graph",
            NetConfig {
                use_dynamic: false,
                ..small
            },
        ),
        (
            "no focusing",
            NetConfig {
                focus_layers: 0,
                ..small
            },
        ),
        (
            "unshared",
            NetConfig {
                share_encoder: false,
                ..small
            },
        ),
        (
            "two layers each",
            NetConfig {
                focus_layers: 2,
                encoder_layers: 2,
                ..small
            },
        ),
        (
            "cnn only",
            NetConfig {
                use_static: false,
                use_dynamic: false,
                ..small
            },
        ),
    ]
}

#[test]
fn every_configuration_runs_in_both_precisions() {
    for (name, config) in configs() {
        let bytes = random_blob(&config, 7, Precision::Int8);
        let blob = Blob::read(&bytes).unwrap();
        let net = Network::new(&blob).unwrap();
        let mut ws = Workspace::default();
        let mut full = Box::new(FullLayerScratch::new());
        let x = input(3, 30, 40);
        let mut run = |p: Precision| {
            if config.encoder_layers > 1 {
                let plain = net.forward(p, &x, &mut LstmState::default(), &mut ws);
                assert!(matches!(plain, Err(Error::InvalidConfig(_))), "{name}: {plain:?}");
                net.forward_with(p, &x, &mut LstmState::default(), &mut ws, &mut full)
                    .unwrap()
            } else {
                net.forward(p, &x, &mut LstmState::default(), &mut ws).unwrap()
            }
        };
        let f = run(Precision::F32);
        let q = run(Precision::Int8);
        assert!(
            f.logits.iter().chain([&f.value, &f.blocking]).all(|v| v.is_finite()),
            "{name}"
        );
        let err = relative_error(&q.logits, &f.logits);
        println!("{name}: logits relative error int8 vs f32 {err:.4}");
        assert!(err < 0.25, "{name}: int8 logits {:?} vs f32 {:?}", q.logits, f.logits);
        // The same input with a fresh state gives the same output: no hidden state elsewhere.
        assert_eq!(run(Precision::F32), f, "{name}");
    }
}

#[test]
fn the_graphs_and_the_state_change_the_output() {
    let config = NetConfig::default();
    let bytes = random_blob(&config, 11, Precision::Int8);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let mut ws = Workspace::default();
    let x = input(5, 50, 64);
    let mut state = LstmState::default();
    let first = net.forward(Precision::F32, &x, &mut state, &mut ws).unwrap();
    let second = net.forward(Precision::F32, &x, &mut state, &mut ws).unwrap();
    assert_ne!(first.logits, second.logits, "the LSTM state carries over");
    let mut far = x.clone();
    far.dynamic_tokens[40] = [0.9; 9];
    let other = net
        .forward(Precision::F32, &far, &mut LstmState::default(), &mut ws)
        .unwrap();
    assert_ne!(
        other.logits, first.logits,
        "a distant agent's record reaches the output"
    );
    let mut fewer = x.clone();
    fewer.static_len = 10;
    let other = net
        .forward(Precision::F32, &fewer, &mut LstmState::default(), &mut ws)
        .unwrap();
    assert_ne!(other.logits, first.logits, "the static graph reaches the output");
}

#[test]
fn precision_and_input_errors_are_typed() {
    let config = NetConfig::default();
    let bytes = random_blob(&config, 2, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let mut ws = Workspace::default();
    let x = input(1, 20, 20);
    assert!(matches!(
        net.forward(Precision::Int8, &x, &mut LstmState::default(), &mut ws),
        Err(Error::NotQuantized(_))
    ));
    assert!(
        net.forward(Precision::F32, &x, &mut LstmState::default(), &mut ws)
            .is_ok()
    );
    let mut empty = x.clone();
    empty.dynamic_len = 0;
    assert!(matches!(
        net.forward(Precision::F32, &empty, &mut LstmState::default(), &mut ws),
        Err(Error::ShapeMismatch { .. })
    ));
    let mut bad_ego = x.clone();
    bad_ego.static_ego = 20;
    assert!(matches!(
        net.forward(Precision::F32, &bad_ego, &mut LstmState::default(), &mut ws),
        Err(Error::ShapeMismatch { .. })
    ));
    let mut too_many = x;
    too_many.dynamic_len = MAX_AGENTS + 1;
    assert!(
        net.forward(Precision::F32, &too_many, &mut LstmState::default(), &mut ws)
            .is_err()
    );
}
