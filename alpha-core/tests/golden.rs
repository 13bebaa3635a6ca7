//! The golden vectors of `fixtures/golden/` (written by alpha-train's tch network, see the
//! README there): `alpha-core`'s f32 forward of the golden blob gives the trainer's outputs and
//! new LSTM states within `|a − b| ≤ 1e-4 · max(1, |b|)`.

use alpha_core::blob::Blob;
use alpha_core::capacity::{FOV_CHANNELS, FOV_SIZE, MAX_AGENTS, MAX_NODES};
use alpha_core::network::{LstmState, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::nn::encoder::FullLayerScratch;
use alpha_core::observation::{DYNAMIC_FEATURES, NetworkInput, STATIC_FEATURES};
use serde_json::Value;

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/golden");

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

/// The network input of one golden case.
fn input(case: &Value) -> NetworkInput {
    let mut x = NetworkInput {
        static_tokens: [[0.0; STATIC_FEATURES]; MAX_NODES],
        static_len: 0,
        static_ego: case["static_ego"].as_u64().unwrap() as usize,
        dynamic_tokens: [[0.0; DYNAMIC_FEATURES]; MAX_AGENTS],
        dynamic_len: 0,
        fov: [[[0.0; FOV_SIZE]; FOV_SIZE]; FOV_CHANNELS],
        vector: floats(&case["vector"]).try_into().unwrap(),
        valid: [false; 5],
    };
    let statics = case["static_tokens"].as_array().unwrap();
    for (dst, src) in x.static_tokens.iter_mut().zip(statics) {
        dst.copy_from_slice(&floats(src));
    }
    x.static_len = statics.len();
    let dynamics = case["dynamic_tokens"].as_array().unwrap();
    for (dst, src) in x.dynamic_tokens.iter_mut().zip(dynamics) {
        dst.copy_from_slice(&floats(src));
    }
    x.dynamic_len = dynamics.len();
    let bits = case["fov"].as_str().unwrap().as_bytes();
    assert_eq!(bits.len(), FOV_CHANNELS * FOV_SIZE * FOV_SIZE);
    for (v, b) in x.fov.iter_mut().flatten().flatten().zip(bits) {
        *v = f32::from(*b == b'1');
    }
    for (v, b) in x.valid.iter_mut().zip(case["valid"].as_array().unwrap()) {
        *v = b.as_bool().unwrap();
    }
    x
}

fn close(what: &str, got: &[f32], want: &[f32], tolerance: f32) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (a, b) in got.iter().zip(want) {
        assert!((a - b).abs() <= tolerance * b.abs().max(1.0), "{what}: {a} vs {b}");
    }
}

#[test]
fn the_forward_pass_reproduces_the_trainers_golden_vectors() {
    let golden: Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{GOLDEN}/vectors.json")).unwrap()).unwrap();
    assert_eq!(golden["format"], "alpha-golden 1");
    let bytes = std::fs::read(format!("{GOLDEN}/{}", golden["blob"].as_str().unwrap())).unwrap();
    let blob = Blob::read(&bytes).unwrap();
    let network = Network::new(&blob).unwrap();
    assert!(network.needs_full_layers(), "the golden network has two encoder layers");
    let tolerance = golden["tolerance"].as_f64().unwrap() as f32;
    let hidden = usize::from(network.config().hidden);
    let cases = golden["cases"].as_array().unwrap();
    assert!(cases.len() >= 24, "{} cases", cases.len());
    let mut ws = Workspace::default();
    let mut full = Box::new(FullLayerScratch::new());
    for case in cases {
        let x = input(case);
        let mut state = LstmState::new(&floats(&case["h"]), &floats(&case["c"])).unwrap();
        let out = network
            .forward_with(Precision::F32, &x, &mut state, &mut ws, &mut full)
            .unwrap();
        close("logits", &out.logits, &floats(&case["logits"]), tolerance);
        close(
            "value",
            &[out.value],
            &[case["value"].as_f64().unwrap() as f32],
            tolerance,
        );
        close(
            "blocking",
            &[out.blocking],
            &[case["blocking"].as_f64().unwrap() as f32],
            tolerance,
        );
        close("h", &state.hidden()[..hidden], &floats(&case["h_out"]), tolerance);
        close("c", &state.cell()[..hidden], &floats(&case["c_out"]), tolerance);
    }
}
