//! The tch network (feature `torch`) against `alpha-core`: tensor table, import and export,
//! padding masks, the action choice, f32 parity and int8 agreement on observations from
//! simulated episodes, and the golden vectors of `fixtures/golden/`.

use std::path::{Path, PathBuf};

use alpha_core::blob::Blob;
use alpha_core::net_config::{ACTIONS, NetConfig};
use alpha_core::network::{LstmState, NetOutput, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::nn::encoder::FullLayerScratch;
use alpha_core::observation::{DYNAMIC_FEATURES, IntentRecords, NetworkInput, STATIC_FEATURES};
use alpha_train::generate::MapKind;
use alpha_train::model::{quantize_blob, random_blob, tensor_table};
use alpha_train::train::{AlphaNet, Batch, LstmBatch, NetForward, TrainError, greedy_actions, masked_log_softmax};
use tch::nn::OptimizerConfig;
use tch::{Device, Kind, Tensor, nn};

mod common;

use common::{episode_inputs, episode_inputs_seeing};

/// The relative tolerance of the parity: `|a − b| ≤ TOLERANCE · max(1, |b|)`.
const TOLERANCE: f32 = 1e-4;

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/golden");

/// A small xorshift generator for LSTM states.
struct Rng(u64);

impl Rng {
    /// A value uniform in `[−scale, scale)`.
    fn signed(&mut self, scale: f32) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
    }
}

/// Random LSTM states of width `hidden`, `h` in ±1 and `c` in ±2 (the ranges a cell reaches).
fn random_states(n: usize, hidden: usize, seed: u64) -> Vec<LstmState> {
    let mut rng = Rng(seed | 1);
    (0..n)
        .map(|_| {
            let h: Vec<f32> = (0..hidden).map(|_| rng.signed(1.0)).collect();
            let c: Vec<f32> = (0..hidden).map(|_| rng.signed(2.0)).collect();
            LstmState::new(&h, &c).unwrap()
        })
        .collect()
}

/// Network inputs from episodes of 4 to 64 agents on room, warehouse and maze maps.
fn simulated_inputs() -> Vec<NetworkInput> {
    let runs = [
        (MapKind::Room, 20, 4, 1, 40),
        (MapKind::Room, 20, 8, 2, 30),
        (MapKind::Warehouse, 24, 16, 3, 12),
        (MapKind::Maze, 20, 8, 4, 15),
        (MapKind::Room, 40, 32, 5, 8),
        (MapKind::Room, 40, 64, 6, 6),
    ];
    runs.iter()
        .flat_map(|&(kind, side, agents, seed, steps)| episode_inputs(kind, side, agents, seed, steps))
        .collect()
}

/// The network inputs of a network that sees `k` intent records, from episodes of 4 to 64
/// agents (most of them larger than `k`).
fn simulated_inputs_seeing(k: usize) -> Vec<NetworkInput> {
    let runs = [
        (MapKind::Room, 20, 4, 1, 20),
        (MapKind::Warehouse, 24, 16, 3, 12),
        (MapKind::Room, 40, 32, 5, 8),
        (MapKind::Room, 40, 64, 6, 6),
    ];
    let records = IntentRecords::new(k).unwrap();
    runs.iter()
        .flat_map(|&(kind, side, agents, seed, steps)| episode_inputs_seeing(kind, side, agents, seed, steps, records))
        .collect()
}

/// One row of a batched forward as `alpha-core` values: the output and the new state.
fn row(out: &NetForward, i: i64) -> (NetOutput, Vec<f32>, Vec<f32>) {
    let values = |t: &Tensor| Vec::<f32>::try_from(&t.get(i).contiguous().view([-1])).unwrap();
    let logits: [f32; ACTIONS] = values(&out.logits).try_into().unwrap();
    let output = NetOutput {
        logits,
        value: values(&out.value.unsqueeze(-1))[0],
        blocking: values(&out.blocking.unsqueeze(-1))[0],
    };
    (output, values(&out.state.h), values(&out.state.c))
}

/// The tch forward of `inputs` from `states`, in batches of 256, row by row.
fn tch_outputs(net: &AlphaNet, inputs: &[NetworkInput], states: &[LstmState]) -> Vec<(NetOutput, Vec<f32>, Vec<f32>)> {
    let hidden = usize::from(net.config().hidden);
    let mut rows = Vec::new();
    for (x, s) in inputs.chunks(256).zip(states.chunks(256)) {
        let batch = Batch::new(x, Device::Cpu).unwrap();
        let state = LstmBatch::from_states(s, hidden, Device::Cpu).unwrap();
        let out = tch::no_grad(|| net.forward(&batch, &state)).unwrap();
        rows.extend((0..x.len() as i64).map(|i| row(&out, i)));
    }
    rows
}

/// `alpha-core`'s forward of `input` from `state` at `p`: the output and the new state.
fn core_output(
    network: &Network<'_>,
    p: Precision,
    input: &NetworkInput,
    state: &LstmState,
) -> (NetOutput, Vec<f32>, Vec<f32>) {
    let mut state = state.clone();
    let mut ws = Workspace::default();
    let out = if network.needs_full_layers() {
        let mut full = Box::new(FullLayerScratch::new());
        network.forward_with(p, input, &mut state, &mut ws, &mut full)
    } else {
        network.forward(p, input, &mut state, &mut ws)
    }
    .unwrap();
    let h = usize::from(network.config().hidden);
    (out, state.hidden()[..h].to_vec(), state.cell()[..h].to_vec())
}

/// The largest `|a − b| / max(1, |b|)` over every output and state value.
fn worst_error(a: &(NetOutput, Vec<f32>, Vec<f32>), b: &(NetOutput, Vec<f32>, Vec<f32>)) -> f32 {
    let flat = |x: &(NetOutput, Vec<f32>, Vec<f32>)| -> Vec<f32> {
        let mut v = x.0.logits.to_vec();
        v.extend([x.0.value, x.0.blocking]);
        v.extend(&x.1);
        v.extend(&x.2);
        v
    };
    flat(a)
        .iter()
        .zip(flat(b))
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f32::max)
}

/// The greedy valid action of `logits`, as [`Robot`](alpha_core::Robot) chooses it.
fn greedy(logits: &[f32; ACTIONS], valid: &[bool; ACTIONS]) -> usize {
    (0..ACTIONS)
        .filter(|&i| valid[i])
        .fold(None, |best: Option<usize>, i| match best {
            Some(b) if logits[b] >= logits[i] => Some(b),
            _ => Some(i),
        })
        .unwrap_or(0)
}

/// A network of `config` after a few Adam steps on random targets, so that the exported weights
/// are not the initialisation's.
fn trained_net(vs: &nn::VarStore, config: &NetConfig, inputs: &[NetworkInput]) -> AlphaNet {
    let net = AlphaNet::new(&vs.root(), config, 11).unwrap();
    let mut opt = nn::Adam::default().build(vs, 1e-3).unwrap();
    let batch = Batch::new(&inputs[..128], Device::Cpu).unwrap();
    let labels: Vec<i64> = (0..128).map(|i| i * 7 % ACTIONS as i64).collect();
    let target = Tensor::from_slice(&labels);
    for _ in 0..5 {
        let state = LstmBatch::zeros(128, 96, Device::Cpu);
        let out = net.forward(&batch, &state).unwrap();
        let loss = masked_log_softmax(&out.logits, &batch.valid)
            .gather(1, &target.unsqueeze(1), false)
            .mean(Kind::Float)
            .neg()
            + out.value.square().mean(Kind::Float);
        opt.backward_step(&loss);
    }
    net
}

#[test]
fn variables_are_the_blob_tensors_with_their_names_and_shapes() {
    let vs = nn::VarStore::new(Device::Cpu);
    let config = NetConfig::default();
    let net = AlphaNet::new(&vs.root(), &config, 1).unwrap();
    let table = tensor_table(&config).unwrap();
    let vars = vs.variables();
    assert_eq!(vars.len(), table.len());
    for (info, (name, t)) in table.iter().zip(net.variables()) {
        assert_eq!(info.name, name);
        let shape: Vec<i64> = info.shape.iter().map(|&d| d as i64).collect();
        assert_eq!(t.size(), shape, "{name}");
        assert_eq!(vars[name].size(), shape, "{name}");
    }
    assert_eq!(vars["static.embed.weight"].size(), [STATIC_FEATURES as i64, 64]);
    assert_eq!(vars["dynamic.embed.weight"].size(), [DYNAMIC_FEATURES as i64, 64]);
}

#[test]
fn export_and_import_are_copies() {
    let config = NetConfig::default();
    let bytes = random_blob(&config, 4, Precision::F32).unwrap();
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::from_blob(&vs.root(), &bytes).unwrap();
    assert_eq!(net.to_blob().unwrap(), bytes, "import then export gives the same bytes");
    let other = nn::VarStore::new(Device::Cpu);
    let mut net = AlphaNet::new(&other.root(), &config, 5).unwrap();
    assert_eq!(net.to_blob().unwrap(), random_blob(&config, 5, Precision::F32).unwrap());
    net.load_blob(&bytes).unwrap();
    assert_eq!(net.to_blob().unwrap(), bytes, "load_blob overwrites every weight");
    let small = NetConfig { hidden: 32, ..config };
    let mismatched = random_blob(&small, 1, Precision::F32).unwrap();
    assert!(matches!(net.load_blob(&mismatched), Err(TrainError::ConfigMismatch)));
}

#[test]
fn padding_and_batch_neighbours_do_not_change_an_output() {
    let small = &episode_inputs(MapKind::Room, 12, 4, 9, 1)[0];
    let large = &episode_inputs(MapKind::Room, 40, 32, 9, 1)[0];
    assert!(small.dynamic_len < large.dynamic_len && small.static_len < large.static_len);
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::new(&vs.root(), &NetConfig::default(), 2).unwrap();
    let states = random_states(2, 96, 3);
    let alone = tch_outputs(&net, std::slice::from_ref(small), &states[..1]);
    let padded = tch_outputs(&net, &[small.clone(), large.clone()], &states);
    assert!(worst_error(&padded[0], &alone[0]) < 1e-5);
    // The new states read back as alpha-core states.
    let batch = Batch::new([small, large], Device::Cpu).unwrap();
    let state = LstmBatch::from_states(&states, 96, Device::Cpu).unwrap();
    let out = tch::no_grad(|| net.forward(&batch, &state)).unwrap();
    let back = out.state.to_states().unwrap();
    assert_eq!(back[1].hidden()[..96], row(&out, 1).1[..]);
    assert_eq!(back[1].cell()[..96], row(&out, 1).2[..]);
    assert!(back[1].hidden()[96..].iter().all(|&v| v == 0.0));
}

#[test]
fn the_action_choice_is_over_valid_actions() {
    let logits = Tensor::from_slice(&[0.0f32, 5.0, 1.0, 1.0, -1.0, 2.0, 2.0, 2.0, 0.0, 0.0]).view([2, 5]);
    let valid = Tensor::from_slice(&[true, false, true, true, true, true, true, true, false, false]).view([2, 5]);
    let p = masked_log_softmax(&logits, &valid).exp();
    let p = Vec::<f32>::try_from(&p.view([-1])).unwrap();
    assert_eq!(p[1], 0.0);
    assert!((p[..5].iter().sum::<f32>() - 1.0).abs() < 1e-6);
    assert!((p[2] - 1f32.exp() / (1.0 + 2.0 * 1f32.exp() + (-1f32).exp())).abs() < 1e-6);
    let chosen = Vec::<i64>::try_from(&greedy_actions(&logits, &valid)).unwrap();
    assert_eq!(chosen, [2, 0], "the highest valid logit, the lowest index on a tie");
}

#[test]
fn exported_f32_blob_matches_the_tch_forward_and_int8_agrees_on_greedy_actions() {
    let inputs = simulated_inputs();
    assert!(inputs.len() >= 1000, "{} observations", inputs.len());
    check_parity(&NetConfig::default(), &inputs);
}

#[test]
fn parity_holds_when_the_network_sees_fewer_records_than_the_team() {
    let k = 8;
    let config = NetConfig {
        max_agents: k as u16,
        ..NetConfig::default()
    };
    let inputs = simulated_inputs_seeing(k);
    assert!(inputs.iter().all(|x| x.dynamic_len <= k));
    let cut = inputs.iter().filter(|x| x.dynamic_len == k).count();
    assert!(cut * 2 > inputs.len(), "{cut} of {} inputs see K records", inputs.len());
    check_parity(&config, &inputs);
    // An input with more than K records (built for another K) is refused by both networks.
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::new(&vs.root(), &config, 3).unwrap();
    let all = &episode_inputs(MapKind::Room, 40, 32, 5, 1)[0];
    assert!(all.dynamic_len > k);
    let batch = Batch::new([all], Device::Cpu).unwrap();
    let state = LstmBatch::zeros(1, 96, Device::Cpu);
    assert!(matches!(net.forward(&batch, &state), Err(TrainError::Shape { .. })));
    let bytes = net.to_blob().unwrap();
    let blob = Blob::read(&bytes).unwrap();
    assert_eq!(usize::from(blob.config().max_agents), k, "K travels with the weights");
    let network = Network::new(&blob).unwrap();
    let mut ws = Workspace::default();
    let refused = network.forward(Precision::F32, all, &mut LstmState::default(), &mut ws);
    assert!(refused.is_err());
}

/// The tch forward of a network of `config` (after a few training steps) against `alpha-core`'s
/// forward of its exported f32 blob (within [`TOLERANCE`]) on `inputs`, and the int8 export's
/// greedy actions against f32's (≥ 99 % agree).
fn check_parity(config: &NetConfig, inputs: &[NetworkInput]) {
    let vs = nn::VarStore::new(Device::Cpu);
    let net = trained_net(&vs, config, inputs);
    let states: Vec<LstmState> = random_states(inputs.len(), 96, 7)
        .into_iter()
        .enumerate()
        .map(|(i, s)| if i % 4 == 0 { LstmState::default() } else { s })
        .collect();
    let expected = tch_outputs(&net, inputs, &states);
    let f32_blob = net.to_blob().unwrap();
    let blob = Blob::read(&f32_blob).unwrap();
    let network = Network::new(&blob).unwrap();
    let int8_blob = quantize_blob(&f32_blob).unwrap();
    let blob8 = Blob::read(&int8_blob).unwrap();
    let network8 = Network::new(&blob8).unwrap();
    let (mut worst, mut agree, mut tch_greedy) = (0.0f32, 0usize, 0usize);
    for ((input, state), want) in inputs.iter().zip(&states).zip(&expected) {
        let got = core_output(&network, Precision::F32, input, state);
        let err = worst_error(&got, want);
        assert!(
            err <= TOLERANCE,
            "relative error {err} > {TOLERANCE}: {got:?} vs {want:?}"
        );
        worst = worst.max(err);
        let int8 = core_output(&network8, Precision::Int8, input, state);
        let action = greedy(&got.0.logits, &input.valid);
        agree += usize::from(greedy(&int8.0.logits, &input.valid) == action);
        tch_greedy += usize::from(greedy(&want.0.logits, &input.valid) == action);
    }
    let n = inputs.len();
    let agreement = agree as f64 / n as f64;
    println!(
        "K = {}, {n} observations: worst relative error {worst:.2e}; int8 greedy agreement {:.2} % ({agree}/{n}); tch greedy = core {tch_greedy}/{n}",
        config.max_agents,
        100.0 * agreement
    );
    assert!(
        agreement >= 0.99,
        "int8 agrees with f32 on {:.2} % of greedy actions",
        100.0 * agreement
    );
}

// ---------------------------------------------------------------------------------------------
// Golden vectors (`fixtures/golden/README.md`)

/// The golden network: small, two unshared encoder layers (so `alpha-core`'s full layer runs).
fn golden_config() -> NetConfig {
    NetConfig {
        cnn_channels: [4, 8],
        cnn_out: 16,
        vector_out: 8,
        embed: 16,
        heads: 2,
        ffn: 16,
        focus_layers: 1,
        encoder_layers: 2,
        share_encoder: false,
        hidden: 16,
        ..NetConfig::default()
    }
}

/// The golden observations: 36 from episodes of 4 and 16 agents, with random states.
fn golden_inputs() -> (Vec<NetworkInput>, Vec<LstmState>) {
    let mut inputs = episode_inputs(MapKind::Room, 20, 4, 21, 5);
    inputs.extend(episode_inputs(MapKind::Warehouse, 24, 16, 22, 3).into_iter().step_by(3));
    let states = random_states(inputs.len(), 16, 23);
    (inputs, states)
}

fn golden_path(name: &str) -> PathBuf {
    Path::new(GOLDEN).join(name)
}

/// The golden file of `inputs`, `states` and the expected `outputs`; see its README.
fn golden_json(
    inputs: &[NetworkInput],
    states: &[LstmState],
    outputs: &[(NetOutput, Vec<f32>, Vec<f32>)],
) -> serde_json::Value {
    let hidden = usize::from(golden_config().hidden);
    let cases: Vec<serde_json::Value> = inputs
        .iter()
        .zip(states)
        .zip(outputs)
        .map(|((x, s), (out, h, c))| {
            let fov: String = x
                .fov
                .iter()
                .flatten()
                .flatten()
                .map(|&v| if v > 0.5 { '1' } else { '0' })
                .collect();
            serde_json::json!({
                "static_tokens": x.static_tokens[..x.static_len],
                "static_ego": x.static_ego,
                "dynamic_tokens": x.dynamic_tokens[..x.dynamic_len],
                "fov": fov,
                "vector": x.vector,
                "valid": x.valid,
                "h": s.hidden()[..hidden],
                "c": s.cell()[..hidden],
                "logits": out.logits,
                "value": out.value,
                "blocking": out.blocking,
                "h_out": h,
                "c_out": c,
            })
        })
        .collect();
    serde_json::json!({
        "format": "alpha-golden 1",
        "blob": "small-f32.blob",
        "tolerance": TOLERANCE,
        "cases": cases,
    })
}

/// Regenerates `fixtures/golden/` (run on purpose, see the README there).
#[test]
#[ignore = "writes fixtures/golden; run with --ignored to regenerate"]
fn write_golden_vectors() {
    let (inputs, states) = golden_inputs();
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::new(&vs.root(), &golden_config(), 31).unwrap();
    let outputs = tch_outputs(&net, &inputs, &states);
    std::fs::create_dir_all(GOLDEN).unwrap();
    std::fs::write(golden_path("small-f32.blob"), net.to_blob().unwrap()).unwrap();
    let json = golden_json(&inputs, &states, &outputs);
    std::fs::write(
        golden_path("vectors.json"),
        serde_json::to_string(&json).unwrap() + "\n",
    )
    .unwrap();
}

#[test]
fn the_golden_vectors_are_the_tch_forward_of_the_golden_blob() {
    let bytes = std::fs::read(golden_path("small-f32.blob")).unwrap();
    let vs = nn::VarStore::new(Device::Cpu);
    let net = AlphaNet::from_blob(&vs.root(), &bytes).unwrap();
    assert_eq!(*net.config(), golden_config());
    let (inputs, states) = golden_inputs();
    let outputs = tch_outputs(&net, &inputs, &states);
    let stored: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(golden_path("vectors.json")).unwrap()).unwrap();
    let fresh = golden_json(&inputs, &states, &outputs);
    let (stored, fresh) = (stored["cases"].as_array().unwrap(), fresh["cases"].as_array().unwrap());
    assert_eq!(stored.len(), fresh.len());
    for (a, b) in stored.iter().zip(fresh) {
        for key in ["static_tokens", "dynamic_tokens", "fov", "vector", "valid", "h", "c"] {
            assert_eq!(a[key], b[key], "the golden inputs changed ({key}): regenerate them");
        }
        for key in ["logits", "h_out", "c_out", "value", "blocking"] {
            let values = |v: &serde_json::Value| -> Vec<f64> {
                match v.as_array() {
                    Some(xs) => xs.iter().map(|x| x.as_f64().unwrap()).collect(),
                    None => vec![v.as_f64().unwrap()],
                }
            };
            for (x, y) in values(&a[key]).iter().zip(values(&b[key])) {
                assert!(
                    (x - y).abs() <= f64::from(TOLERANCE) * y.abs().max(1.0),
                    "{key}: {x} vs {y}"
                );
            }
        }
    }
}
