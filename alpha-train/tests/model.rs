//! Weight blobs and the learned policy: the `alpha model` commands and `sim --policy model:…`
//! end to end, int8 against f32 on observations of simulated episodes, and the robots' collision
//! rule and determinism over whole episodes.
//!
//! `cargo test -p alpha-train --test model -- --nocapture` prints the measured int8 errors.

use std::path::{Path, PathBuf};

use alpha_core::blob::Blob;
use alpha_core::net_config::{ACTIONS, NetConfig};
use alpha_core::network::{LstmState, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::observation::{IntentRecords, NetworkInput};
use alpha_core::robot::{ActionChoice, Unstick};
use alpha_core::{Action, Cell, HostGrid, Thinning};
use alpha_train::features::{MapFeatures, TeamObserver};
use alpha_train::instance::Instance;
use alpha_train::model::{
    ModelError, NamedTensor, blob_tensors, f32_blob, load, quantize, quantize_blob, random_blob, set_intent_records,
    tensor_table,
};
use alpha_train::model_policy::{ModelPolicy, ModelSettings, TeamBuffers};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::{Policy, ShortestPath};
use alpha_train::sim::Simulator;

mod common;
use common::{fails, succeeds};

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures");

fn fixture(name: &str) -> PathBuf {
    Path::new(FIXTURES).join(name)
}

/// The room-32-32-4 fixture map and the first `agents` agents of its scenario.
fn room(agents: usize) -> (HostGrid, Instance) {
    let grid = MovingAiMap::read(&fixture("room-32-32-4.map")).unwrap().grid().unwrap();
    let scen = Scenario::read(&fixture("room-32-32-4-random-1.scen")).unwrap();
    scen.validate(&grid).unwrap();
    let instance = scen.instance(&grid, agents).unwrap();
    (grid, instance)
}

// ---------------------------------------------------------------------------------------------
// Quantization and blobs (library)

#[test]
fn quantize_is_symmetric_per_row_and_rounds_half_away_from_zero() {
    // Row 0: max 1.27, so s = 0.01; 0.005 / 0.01 = 0.5 rounds to 1, -0.015 / 0.01 = -1.5 to -2.
    // Row 1: all zero, s = 0. Row 2: a single negative maximum maps to -127.
    let w = [1.27, 0.005, -0.015, 0.0, 0.0, 0.0, 0.0, 0.0, -3.0];
    let (q, s) = quantize(&w, 3, 3).unwrap();
    let q: Vec<i8> = q.iter().map(|b| *b as i8).collect();
    let s: Vec<f32> = s
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(q[0], 127);
    assert_eq!(q[1], 1);
    assert_eq!(q[2], -2);
    assert_eq!(&q[3..6], &[0, 0, 0]);
    assert_eq!(q[8], -127);
    assert_eq!(s[0], 1.27f32 / 127.0);
    assert_eq!(s[1], 0.0);
    assert_eq!(s[2], 3.0f32 / 127.0);
    // Every dequantized weight is within half a step of the weight.
    for (i, w) in w.iter().enumerate() {
        let row = i / 3;
        assert!(
            (f32::from(q[i]) * s[row] - w).abs() <= s[row] / 2.0 * 1.0001,
            "weight {i}"
        );
    }
    assert!(quantize(&w, 2, 3).is_err(), "wrong length");
    assert!(quantize(&[f32::NAN], 1, 1).is_err(), "not finite");
}

#[test]
fn random_blobs_are_seeded_and_quantize_blob_matches_the_int8_init() {
    let config = NetConfig::default();
    let a = random_blob(&config, 3, Precision::Int8).unwrap();
    assert_eq!(
        a,
        random_blob(&config, 3, Precision::Int8).unwrap(),
        "same seed, same bytes"
    );
    assert_ne!(a, random_blob(&config, 4, Precision::Int8).unwrap(), "another seed");
    // The int8 init draws the same weights as the f32 one and quantizes them: quantizing the f32
    // blob gives the same file.
    let f32_blob = random_blob(&config, 3, Precision::F32).unwrap();
    assert_eq!(quantize_blob(&f32_blob).unwrap(), a);
    assert!(quantize_blob(&a).is_err(), "an int8 blob is not quantized again");
    let blob = Blob::read(&a).unwrap();
    assert_eq!(blob.precision(), Precision::Int8);
    assert_eq!(*blob.config(), config);
    // LayerNorm gains are 1 and shifts 0.
    let gain = blob.vector("graph.encoder0.ln1.gain").unwrap();
    assert!(gain.iter().all(|g| g == 1.0));
    let shift = blob.vector("graph.encoder0.ln2.bias").unwrap();
    assert!(shift.iter().all(|b| b == 0.0));
    // Other biases lie within ±1/√fan-in and are not all zero.
    let bias = blob.vector("merge.bias").unwrap();
    let bound = 1.0 / (config.merged_width() as f32).sqrt();
    assert!(bias.iter().all(|b| b.abs() <= bound) && bias.iter().any(|b| b != 0.0));
}

#[test]
fn f32_blob_rebuilds_a_blob_from_its_named_tensors_and_checks_them() {
    let config = NetConfig::default();
    let bytes = random_blob(&config, 3, Precision::F32).unwrap();
    let read = blob_tensors(&bytes).unwrap();
    assert_eq!((read.config, read.precision), (config, Precision::F32));
    let table = tensor_table(&config).unwrap();
    let names: Vec<&str> = read.tensors.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, table.iter().map(|t| t.name.as_str()).collect::<Vec<_>>());
    let embed = table.iter().find(|t| t.name == "static.embed.weight").unwrap();
    assert_eq!((embed.shape.as_slice(), embed.transposed), ([5, 64].as_slice(), true));
    // Any order gives the same bytes.
    let mut reversed = read.tensors.clone();
    reversed.reverse();
    assert_eq!(f32_blob(&config, &read.scales, &reversed).unwrap(), bytes);
    // int8 reads back as its dequantized weights.
    let int8 = blob_tensors(&quantize_blob(&bytes).unwrap()).unwrap();
    let (a, b) = (&read.tensors[0].values, &int8.tensors[0].values);
    let scale = a.iter().fold(0.0f32, |m, v| m.max(v.abs())) / 127.0;
    assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() <= scale));

    let mut short = read.tensors.clone();
    let missing = short.pop().unwrap().name;
    assert!(
        matches!(f32_blob(&config, &read.scales, &short), Err(ModelError::MissingTensor { name }) if name == missing)
    );
    let mut extra = read.tensors.clone();
    extra.push(NamedTensor {
        name: "nope".into(),
        values: vec![0.0],
    });
    assert!(matches!(
        f32_blob(&config, &read.scales, &extra),
        Err(ModelError::UnexpectedTensor { .. })
    ));
    let mut twice = read.tensors.clone();
    twice.push(read.tensors[0].clone());
    assert!(matches!(
        f32_blob(&config, &read.scales, &twice),
        Err(ModelError::UnexpectedTensor { .. })
    ));
    let mut sized = read.tensors.clone();
    sized[1].values.push(0.0);
    assert!(matches!(
        f32_blob(&config, &read.scales, &sized),
        Err(ModelError::TensorLength { .. })
    ));
    let mut nan = read.tensors;
    nan[2].values[0] = f32::NAN;
    assert!(matches!(
        f32_blob(&config, &read.scales, &nan),
        Err(ModelError::Blob(_))
    ));
}

// ---------------------------------------------------------------------------------------------
// The `alpha model` commands

#[test]
fn model_init_info_check_and_quantize() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    let config = NetConfig::default();
    let out = succeeds(&["model", "init", "--seed", "5", "-o", &d("m.blob")]);
    assert!(out.contains("int8"), "{out}");
    assert_eq!(
        std::fs::read(d("m.blob")).unwrap(),
        random_blob(&config, 5, Precision::Int8).unwrap()
    );
    let info = succeeds(&["model", "info", &d("m.blob")]);
    println!("{info}");
    assert!(
        info.contains(&format!("parameters {}", config.parameters().unwrap())),
        "{info}"
    );
    assert!(info.contains(&format!("{}", config.macs(64, 50))), "{info}");
    assert!(info.contains("MACs per decision at 64 agents and 50 nodes"), "{info}");
    let info = succeeds(&[
        "model",
        "info",
        &d("m.blob"),
        "--agents",
        "128",
        "--nodes",
        "20",
        "--tensors",
    ]);
    assert!(info.contains(&format!("{}", config.macs(128, 20))), "{info}");
    assert!(info.contains("lstm.w_ih") && info.contains("384×96"), "{info}");
    let json: serde_json::Value = serde_json::from_str(&succeeds(&["model", "info", &d("m.blob"), "--json"])).unwrap();
    assert_eq!(json["parameters"], config.parameters().unwrap());
    assert_eq!(json["config"]["hidden"], 96);
    assert_eq!(
        serde_json::to_value(tensor_table(&config).unwrap()).unwrap(),
        json["tensors"]
    );
    assert_eq!(json["tensors"][0]["name"], "cnn.conv1.weight");
    let stderr = fails(&["model", "info", &d("m.blob"), "--agents", "129"]);
    assert!(stderr.contains("--agents 129"), "{stderr}");
    let check = succeeds(&["model", "check", &d("m.blob")]);
    assert!(
        check.contains("OK") && check.contains("int8") && check.contains("f32"),
        "{check}"
    );

    succeeds(&["model", "init", "--seed", "5", "--precision", "f32", "-o", &d("f.blob")]);
    let check = succeeds(&["model", "check", &d("f.blob")]);
    assert!(check.contains("OK"), "{check}");
    succeeds(&["model", "quantize", &d("f.blob"), "-o", &d("q.blob")]);
    assert_eq!(std::fs::read(d("q.blob")).unwrap(), std::fs::read(d("m.blob")).unwrap());
    let stderr = fails(&["model", "quantize", &d("m.blob"), "-o", &d("q2.blob")]);
    assert!(stderr.contains("m.blob") && stderr.contains("already int8"), "{stderr}");
    assert!(!dir.path().join("q2.blob").exists());
}

#[test]
fn model_set_changes_the_intent_records_seen_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    succeeds(&["model", "init", "--seed", "5", "-o", &d("m.blob")]);
    let out = succeeds(&[
        "model",
        "set",
        "--intent-records",
        "8",
        &d("m.blob"),
        "-o",
        &d("k8.blob"),
    ]);
    assert!(out.contains("intent records seen: 8, was 128"), "{out}");
    let (original, set) = (
        std::fs::read(d("m.blob")).unwrap(),
        std::fs::read(d("k8.blob")).unwrap(),
    );
    let (a, b) = (Blob::read(&original).unwrap(), Blob::read(&set).unwrap());
    assert_eq!(b.config().max_agents, 8);
    assert_eq!(
        *b.config(),
        NetConfig {
            max_agents: 8,
            ..*a.config()
        }
    );
    assert_eq!(b.tensors(), a.tensors(), "the weights are untouched");
    assert_eq!((b.precision(), b.feature_scales()), (a.precision(), a.feature_scales()));
    assert_eq!(
        Network::new(&b).unwrap().intent_records(),
        IntentRecords::new(8).unwrap()
    );
    assert_eq!(
        set_intent_records(&set, 128).unwrap(),
        original,
        "K = 128 again: the same file"
    );
    let check = succeeds(&["model", "check", &d("k8.blob")]);
    assert!(check.contains("OK"), "{check}");
    let info = succeeds(&["model", "info", &d("k8.blob"), "--agents", "64"]);
    assert!(info.contains("max_agents       8 (K"), "{info}");
    assert!(
        info.contains(&format!(
            "the network sees 8 intent records): {}",
            NetConfig::default().macs(8, 50)
        )),
        "{info}"
    );
    for bad in ["0", "129"] {
        let stderr = fails(&[
            "model",
            "set",
            "--intent-records",
            bad,
            &d("m.blob"),
            "-o",
            &d("bad.blob"),
        ]);
        assert!(stderr.contains("max_agents") && stderr.contains("m.blob"), "{stderr}");
        assert!(!dir.path().join("bad.blob").exists());
    }
    let help = succeeds(&["model", "set", "--help"]);
    assert!(help.contains("--intent-records") && help.contains("nearest"), "{help}");
}

#[test]
fn bad_blobs_fail_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    succeeds(&["model", "init", "--seed", "2", "-o", &d("m.blob")]);
    let bytes = std::fs::read(d("m.blob")).unwrap();
    // One byte flipped in the middle (a weight), one in the header.
    for (name, at) in [("flipped.blob", bytes.len() / 2), ("header.blob", 5)] {
        let mut corrupt = bytes.clone();
        corrupt[at] ^= 0x40;
        std::fs::write(d(name), &corrupt).unwrap();
        let stderr = fails(&["model", "check", &d(name)]);
        assert!(stderr.contains(name), "{stderr}");
        assert!(load(Path::new(&d(name))).is_err());
    }
    std::fs::write(d("truncated.blob"), &bytes[..bytes.len() - 100]).unwrap();
    let stderr = fails(&["model", "check", &d("truncated.blob")]);
    assert!(stderr.contains("truncated.blob"), "{stderr}");
    std::fs::write(d("empty.blob"), b"").unwrap();
    let stderr = fails(&["model", "info", &d("empty.blob")]);
    assert!(stderr.contains("empty.blob"), "{stderr}");
    let stderr = fails(&["model", "check", &d("missing.blob")]);
    assert!(
        stderr.contains("missing.blob") && stderr.contains("cannot read"),
        "{stderr}"
    );
    let stderr = fails(&[
        "sim",
        "--map",
        fixture("room-32-32-4.map").to_str().unwrap(),
        "--agents",
        "4",
        "--policy",
        &format!("model:{}", d("flipped.blob")),
    ]);
    assert!(stderr.contains("flipped.blob"), "{stderr}");
}

/// The CRC-32 (ISO-HDLC) of `bytes`, bit by bit: the blob trailer's checksum.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// `bytes` (a valid blob) with the first value of tensor `index` replaced by `value`, framed
/// by hand (header, payload, CRC) because `encode` refuses such a body.
fn with_value(bytes: &[u8], index: usize, value: f32) -> Vec<u8> {
    use alpha_core::blob::{FORMAT_VERSION, MAGIC, TensorRecord};
    let blob = Blob::read(bytes).unwrap();
    let record = &blob.tensors()[index];
    let mut data = record.data.to_vec();
    data[..4].copy_from_slice(&value.to_le_bytes());
    let mut body = blob.body().clone();
    body.tensors[index] = TensorRecord::new(record.name, record.shape().unwrap(), record.scales, &data).unwrap();
    let payload = postcard::to_allocvec(&body).unwrap();
    let mut file = MAGIC.to_vec();
    file.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    file.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    file.extend_from_slice(&payload);
    file.extend_from_slice(&crc32(&payload).to_le_bytes());
    file
}

#[test]
fn blobs_with_non_finite_values_are_refused_by_check_and_sim() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    let f32_blob = random_blob(&NetConfig::default(), 3, Precision::F32).unwrap();
    let int8_blob = random_blob(&NetConfig::default(), 3, Precision::Int8).unwrap();
    // Tensor 0 is `cnn.conv1.weight`, tensor 1 its bias.
    let cases = [
        (
            "nan-weight.blob",
            with_value(&f32_blob, 0, f32::NAN),
            "cnn.conv1.weight",
        ),
        ("nan-bias.blob", with_value(&int8_blob, 1, f32::NAN), "cnn.conv1.bias"),
        (
            "inf-bias.blob",
            with_value(&f32_blob, 1, f32::INFINITY),
            "cnn.conv1.bias",
        ),
    ];
    for (name, file, tensor) in cases {
        std::fs::write(d(name), &file).unwrap();
        let stderr = fails(&["model", "check", &d(name)]);
        assert!(stderr.contains(name) && stderr.contains(tensor), "{stderr}");
        assert!(stderr.contains("not finite"), "{stderr}");
        let stderr = fails(&[
            "sim",
            "--map",
            fixture("room-32-32-4.map").to_str().unwrap(),
            "--agents",
            "4",
            "--policy",
            &format!("model:{}", d(name)),
        ]);
        assert!(stderr.contains(name) && stderr.contains(tensor), "{stderr}");
    }
}

#[test]
fn model_init_into_a_missing_folder_fails_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("nowhere").join("m.blob");
    let stderr = fails(&["model", "init", "--seed", "1", "-o", target.to_str().unwrap()]);
    assert!(stderr.contains("m.blob"), "{stderr}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing left behind");
}

#[test]
fn sim_runs_the_model_policy_at_both_precisions_without_collisions() {
    let dir = tempfile::tempdir().unwrap();
    let blob = dir.path().join("m.blob").display().to_string();
    succeeds(&["model", "init", "--seed", "1", "-o", &blob]);
    let (map, scen) = (fixture("room-32-32-4.map"), fixture("room-32-32-4-random-1.scen"));
    let (map, scen) = (map.to_str().unwrap(), scen.to_str().unwrap());
    let policy = format!("model:{blob}");
    let base = [
        "sim",
        "--map",
        map,
        "--scen",
        scen,
        "--agents",
        "8",
        "--policy",
        &policy,
        "--max-steps",
        "64",
    ];
    for precision in ["int8", "f32"] {
        for extra in [&[][..], &["--sample-seed", "3"][..]] {
            let mut args = base.to_vec();
            args.extend(["--precision", precision, "--json"]);
            args.extend(extra);
            let out = succeeds(&args);
            let json: serde_json::Value = serde_json::from_str(&out).unwrap();
            assert_eq!(json["summary"]["executed_collisions"], 0, "{out}");
            assert_eq!(json["episodes"][0]["metrics"]["executed_collisions"], 0, "{out}");
            assert!(json["vetoes"].is_u64(), "{out}");
            assert_eq!(json["vetoes"], json["episodes"][0]["vetoes"]);
            println!(
                "sim {precision} {extra:?}: steps {}, AR {}, vetoes {}",
                json["episodes"][0]["metrics"]["steps"], json["summary"]["arrival_rate"], json["vetoes"]
            );
        }
    }
    let mut args = base.to_vec();
    args.extend(["--precision", "int8"]);
    let text = succeeds(&args);
    assert!(
        text.contains("executed collisions 0") && text.contains("vetoes"),
        "{text}"
    );
    assert!(
        text.contains(&format!("policy {policy} (int8, greedy, shield veto)")),
        "{text}"
    );
    // An f32 blob runs at int8 after an in-memory quantization.
    let f32_blob = dir.path().join("f.blob").display().to_string();
    succeeds(&["model", "init", "--seed", "1", "--precision", "f32", "-o", &f32_blob]);
    let mut args = base.to_vec();
    let policy = format!("model:{f32_blob}");
    args[8] = &policy;
    let text = succeeds(&args);
    assert!(text.contains("quantized in memory"), "{text}");
    // The model flags need the model policy.
    let stderr = fails(&[
        "sim",
        "--map",
        map,
        "--scen",
        scen,
        "--agents",
        "8",
        "--precision",
        "f32",
    ]);
    assert!(stderr.contains("--precision"), "{stderr}");
    let stderr = fails(&["sim", "--map", map, "--scen", scen, "--agents", "8", "--patience", "3"]);
    assert!(stderr.contains("--patience"), "{stderr}");
    // A patience limit runs and is named in the output.
    let mut args = base.to_vec();
    args.extend(["--shield", "pibt", "--patience", "3"]);
    let text = succeeds(&args);
    assert!(
        text.contains("shield pibt, patience 3") && text.contains("executed collisions 0"),
        "{text}"
    );
    // So does a fallback by distance; like the other model flags it needs the model policy.
    let mut args = base.to_vec();
    args.extend(["--shield", "pibt", "--fallback", "distance"]);
    let text = succeeds(&args);
    assert!(
        text.contains("shield pibt, fallback by distance") && text.contains("executed collisions 0"),
        "{text}"
    );
    // So does a confidence; one outside [0, 1] is refused naming the flag.
    let mut args = base.to_vec();
    args.extend(["--shield", "pibt", "--confidence", "0.9"]);
    let text = succeeds(&args);
    assert!(
        text.contains("shield pibt, confidence 0.9") && text.contains("executed collisions 0"),
        "{text}"
    );
    let mut args = base.to_vec();
    args.extend(["--confidence", "1.5"]);
    assert!(fails(&args).contains("--confidence"));
    // So do unstick draws; a temperature of 0 is refused naming the flag, and the built-in
    // policies refuse them.
    let mut args = base.to_vec();
    args.extend(["--shield", "none", "--unstick", "1:3"]);
    let text = succeeds(&args);
    assert!(
        text.contains("shield none, drawing at temperature 3 after 1 steps standing still"),
        "{text}"
    );
    let mut args = base.to_vec();
    args.extend(["--shield", "none", "--unstick", "1:3:32"]);
    let text = succeeds(&args);
    assert!(
        text.contains("drawing at temperature 3 after 1 steps standing still or 32 without progress"),
        "{text}"
    );
    let mut args = base.to_vec();
    args.extend(["--unstick", "1:0"]);
    assert!(fails(&args).contains("--unstick"));
    let stderr = fails(&["sim", "--map", map, "--scen", scen, "--agents", "8", "--unstick", "1:3"]);
    assert!(stderr.contains("--unstick"), "{stderr}");
    // So do escapes, which need the PIBT shield.
    let mut args = base.to_vec();
    args.extend(["--shield", "pibt", "--escape", "8"]);
    let text = succeeds(&args);
    assert!(
        text.contains("shield pibt, escape after 8 steps within 24 steps")
            && text.contains("escapes: ")
            && text.contains("executed collisions 0"),
        "{text}"
    );
    let mut args = base.to_vec();
    args.extend(["--escape", "8"]);
    assert!(fails(&args).contains("--escape needs the PIBT shield"));
    let stderr = fails(&[
        "sim",
        "--map",
        map,
        "--agents",
        "8",
        "--policy",
        "pibt",
        "--fallback",
        "distance",
    ]);
    assert!(stderr.contains("--fallback"), "{stderr}");
    let stderr = fails(&["sim", "--map", map, "--agents", "8", "--policy", "nonsense"]);
    assert!(stderr.contains("model:FILE"), "{stderr}");
}

// ---------------------------------------------------------------------------------------------
// int8 against f32 on real observations

/// Each agent's normalised observations over the first `steps` steps of a shortest-path rollout
/// of `agents` agents on the fixture: `sequences[agent][step]`.
fn observation_sequences(agents: usize, steps: usize) -> Vec<Vec<NetworkInput>> {
    let (grid, instance) = room(agents);
    let scales = alpha_core::observation::FeatureScales::default();
    let mut observer = TeamObserver::new(&grid, instance.goals(), Thinning::MedialAxis, 10).unwrap();
    let mut sim = Simulator::new(grid.clone(), &instance, Default::default()).unwrap();
    let mut policy = ShortestPath::new(&grid, instance.goals()).unwrap();
    let mut actions = vec![Action::Wait; agents];
    let mut sequences = vec![Vec::new(); agents];
    for _ in 0..steps {
        let intents = observer.intents(&sim).unwrap();
        for (agent, seq) in sequences.iter_mut().enumerate() {
            seq.push(
                observer
                    .observe(&sim, &intents, agent)
                    .unwrap()
                    .normalise(&scales, IntentRecords::ALL),
            );
        }
        policy.act(&sim, &mut actions).unwrap();
        sim.step(&actions).unwrap();
    }
    sequences
}

/// How far network `b` at precision `pb` is from the reference `a` at `pa`.
#[derive(Debug)]
struct Agreement {
    observations: usize,
    /// Mean and max of ‖l_b − l_a‖ / ‖l_a‖ over the observations.
    mean_rel: f64,
    max_rel: f64,
    /// The same on logits centred on their mean (what the softmax sees).
    mean_rel_centred: f64,
    max_rel_centred: f64,
    /// Mean ‖l_b − l_a‖ over the RMS spread of the reference logits around their mean over all
    /// observations: the error against the input-dependent part of the logits (a random
    /// network's logits are dominated by the policy head's bias, which quantizes exactly to
    /// within 2⁻²⁴).
    rel_to_spread: f64,
    /// Fraction of observations where both pick the same highest logit.
    argmax: f64,
}

fn norm(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

fn argmax(l: &[f32; ACTIONS]) -> usize {
    (0..ACTIONS).fold(0, |best, i| if l[i] > l[best] { i } else { best })
}

/// Runs both networks over every agent's sequence, each with its own LSTM state carried from
/// step to step (as on the robot), and compares the logits.
fn compare(a: &Network, pa: Precision, b: &Network, pb: Precision, sequences: &[Vec<NetworkInput>]) -> Agreement {
    let (mut wa, mut wb) = (Box::new(Workspace::default()), Box::new(Workspace::default()));
    let (mut rel, mut centred, mut same) = (Vec::new(), Vec::new(), 0usize);
    let (mut errors, mut references) = (Vec::new(), Vec::new());
    for seq in sequences {
        let (mut sa, mut sb) = (LstmState::default(), LstmState::default());
        for input in seq {
            let la = a.forward(pa, input, &mut sa, &mut wa).unwrap().logits;
            let lb = b.forward(pb, input, &mut sb, &mut wb).unwrap().logits;
            let diff = norm(la.iter().zip(&lb).map(|(x, y)| f64::from(y - x)));
            rel.push(diff / norm(la.iter().map(|x| f64::from(*x))));
            let (ma, mb) = (
                la.iter().map(|x| f64::from(*x)).sum::<f64>() / ACTIONS as f64,
                lb.iter().map(|x| f64::from(*x)).sum::<f64>() / ACTIONS as f64,
            );
            let diff_c = norm(
                la.iter()
                    .zip(&lb)
                    .map(|(x, y)| (f64::from(*y) - mb) - (f64::from(*x) - ma)),
            );
            centred.push(diff_c / norm(la.iter().map(|x| f64::from(*x) - ma)));
            same += usize::from(argmax(&la) == argmax(&lb));
            errors.push(diff);
            references.push(la);
        }
    }
    let n = rel.len();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let centre: Vec<f64> = (0..ACTIONS)
        .map(|k| references.iter().map(|l| f64::from(l[k])).sum::<f64>() / n as f64)
        .collect();
    let spread = (references
        .iter()
        .map(|l| (0..ACTIONS).map(|k| (f64::from(l[k]) - centre[k]).powi(2)).sum::<f64>())
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    Agreement {
        observations: n,
        mean_rel: mean(&rel),
        max_rel: max(&rel),
        mean_rel_centred: mean(&centred),
        max_rel_centred: max(&centred),
        rel_to_spread: mean(&errors) / spread,
        argmax: same as f64 / n as f64,
    }
}

#[test]
fn int8_logits_stay_close_to_f32_on_simulated_observations() {
    // 16 agents × 10 steps + 32 agents × 10 steps = 480 observations, each agent's in sequence.
    let mut sequences = observation_sequences(16, 10);
    sequences.extend(observation_sequences(32, 10));
    let count: usize = sequences.iter().map(Vec::len).sum();
    assert!(count >= 200);
    let config = NetConfig::default();
    let f32_bytes = random_blob(&config, 11, Precision::F32).unwrap();
    let int8_bytes = quantize_blob(&f32_bytes).unwrap();
    let (f32_blob, int8_blob) = (Blob::read(&f32_bytes).unwrap(), Blob::read(&int8_bytes).unwrap());
    let (f32_net, int8_net) = (Network::new(&f32_blob).unwrap(), Network::new(&int8_blob).unwrap());

    // Activation quantization alone: the int8 blob at int8 against its own dequantized weights.
    let kernels = compare(&int8_net, Precision::F32, &int8_net, Precision::Int8, &sequences);
    // Weight quantization alone: the f32 blob against its quantized copy, both in f32.
    let weights = compare(&f32_net, Precision::F32, &int8_net, Precision::F32, &sequences);
    // Both: what the robot runs against the f32 reference.
    let total = compare(&f32_net, Precision::F32, &int8_net, Precision::Int8, &sequences);
    for (what, a) in [
        ("int8 kernels vs f32 (same int8 blob)", &kernels),
        ("quantized weights vs f32 weights (f32 arithmetic)", &weights),
        ("int8 robot vs f32 reference (both)", &total),
    ] {
        println!(
            "{what}: {} observations, logits relative error mean {:.4} max {:.4} \
             (centred: mean {:.4} max {:.4}; against the logits' spread over observations {:.4}), \
             argmax agreement {:.3}",
            a.observations, a.mean_rel, a.max_rel, a.mean_rel_centred, a.max_rel_centred, a.rel_to_spread, a.argmax
        );
    }
    // Bounds. Measured with the default configuration and blob seeds 1–4 and 11 on these 480
    // observations: relative error of the logits ≤ 0.6 % on average and ≤ 1.3 % at worst, ≤ 5 %
    // of the logits' spread over observations, argmax agreement ≥ 0.99 (int8 kernels, quantized
    // weights, and both together alike). That matches the arithmetic: 8-bit symmetric
    // quantization rounds each weight and each activation to within half a step of 1/254 of its
    // row's or vector's range, and the errors of the ~10 chained products add up roughly in
    // quadrature. The bounds leave 5× headroom (a trained network's wider activation ranges, a
    // faster `micromath` build) while still catching a broken kernel: a wrong scale, a lost row
    // or a sign error gives errors of order 1 and near-chance agreement. The argmax bound is
    // below 1 because a random network's logits are often near-ties.
    for a in [&kernels, &weights, &total] {
        assert!(a.mean_rel < 0.03, "{a:?}");
        assert!(a.max_rel < 0.1, "{a:?}");
        assert!(a.rel_to_spread < 0.25, "{a:?}");
        assert!(a.argmax >= 0.95, "{a:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// The robots in whole episodes

/// Runs the model policy (blob `bytes`, `settings`) for `steps` steps on the fixture with
/// `agents` agents, calling `each(t, policy, sim, actions)` after each decision, before the
/// simulator carries it out; returns the simulator after the last step.
fn run_policy(
    bytes: &[u8],
    agents: usize,
    steps: usize,
    settings: ModelSettings,
    mut each: impl FnMut(usize, &mut ModelPolicy<'_>, &Simulator, &[Action]),
) -> Simulator {
    let (grid, instance) = room(agents);
    let blob = Blob::read(bytes).unwrap();
    let network = Network::new(&blob).unwrap();
    let map = MapFeatures::build(&grid, Thinning::MedialAxis).unwrap();
    let mut buffers = TeamBuffers::new(agents, grid.cell_count(), network.needs_full_layers());
    let mut policy = ModelPolicy::new(
        &grid,
        map.graph.nodes(),
        &network,
        instance.goals(),
        settings,
        &mut buffers,
    )
    .unwrap();
    let mut sim = Simulator::new(grid.clone(), &instance, Default::default()).unwrap();
    let mut actions = vec![Action::Wait; agents];
    for t in 0..steps {
        policy.act(&sim, &mut actions).unwrap();
        each(t, &mut policy, &sim, &actions);
        sim.step(&actions).unwrap();
    }
    sim
}

/// Runs the model policy (int8 blob `bytes`) for `steps` steps with `choice` on the fixture
/// with `agents` agents; checks every returned move against the simulator state and the
/// broadcast records; returns the positions after every step, the vetoes and the moves.
fn robot_episode(bytes: &[u8], agents: usize, steps: usize, choice: ActionChoice) -> (Vec<Vec<Cell>>, usize, usize) {
    let settings = ModelSettings {
        precision: Precision::Int8,
        choice,
        ..ModelSettings::default()
    };
    let mut trajectory = Vec::new();
    let (mut moves, mut vetoes) = (0, 0);
    let sim = run_policy(bytes, agents, steps, settings, |t, policy, sim, actions| {
        let positions = sim.positions();
        if t > 0 {
            trajectory.push(positions.to_vec());
        }
        let records = policy.broadcasts();
        assert_eq!(records.len(), agents);
        for (i, action) in actions.iter().enumerate() {
            // The record each robot broadcast is its own, at its current cell.
            assert_eq!(usize::from(records[i].agent), i);
            assert_eq!(records[i].cell, positions[i]);
            let decision = &policy.decisions()[i];
            assert_eq!(decision.action, *action);
            if decision.vetoed {
                vetoes += 1;
                assert_eq!(*action, Action::Wait);
                assert_ne!(decision.proposed, Action::Wait);
            }
            if *action == Action::Wait {
                continue;
            }
            moves += 1;
            let target = action.apply(positions[i]).expect("a move stays on the map");
            assert!(sim.grid().is_free(target), "step {t}: robot {i} moves into an obstacle");
            for (j, p) in positions.iter().enumerate() {
                assert!(
                    j == i || *p != target,
                    "step {t}: robot {i} moves into {target:?}, occupied by agent {j}"
                );
            }
            for r in &records[..i] {
                assert_ne!(
                    r.next, target,
                    "step {t}: robot {i} moves into {target:?}, announced by robot {}",
                    r.agent
                );
            }
        }
        if t + 1 == steps {
            assert_eq!(policy.vetoes(), vetoes);
        }
    });
    trajectory.push(sim.positions().to_vec());
    assert_eq!(sim.metrics(steps).executed_collisions, 0);
    (trajectory, vetoes, moves)
}

#[test]
fn the_policy_counts_the_decisions_ranked_by_distance() {
    // Confidence 1 defers every decision whose choice is less than certain; confidence 0 and no
    // patience defer none. The count is the decisions' own flags, summed.
    let bytes = random_blob(&NetConfig::default(), 1, Precision::Int8).unwrap();
    for confidence in [0.0, 1.0] {
        let settings = ModelSettings {
            shield: alpha_train::shield::Shield::Pibt,
            confidence,
            ..ModelSettings::default()
        };
        let mut flagged = 0;
        run_policy(&bytes, 8, 20, settings, |t, policy, _, _| {
            flagged += policy.decisions().iter().filter(|d| d.deferred || d.impatient).count();
            if t < 19 {
                return;
            }
            let by_distance = policy.distance_ranked();
            assert_eq!(by_distance, flagged, "confidence {confidence}");
            if confidence == 0.0 {
                assert_eq!(by_distance, 0);
            } else {
                assert!(by_distance > 100, "confidence 1 deferred only {by_distance} of 160");
            }
            policy.reset();
            assert_eq!(policy.distance_ranked(), 0);
        });
    }
}

#[test]
fn the_policy_counts_the_unstick_draws() {
    // A team of 16 under the paper's protocol jams; with draws after one step standing still
    // some decisions are drawn, without none. The count is the decisions' own flags, summed.
    let bytes = random_blob(&NetConfig::default(), 1, Precision::Int8).unwrap();
    for after in [0, 1] {
        let settings = ModelSettings {
            shield: alpha_train::shield::Shield::None,
            unstick: Unstick {
                after,
                temperature: 3.0,
                stalled: 0,
            },
            ..ModelSettings::default()
        };
        let mut flagged = 0;
        run_policy(&bytes, 16, 30, settings, |t, policy, sim, _| {
            for (d, (cell, goal)) in policy.decisions().iter().zip(sim.positions().iter().zip(sim.goals())) {
                assert!(!(d.drawn && cell == goal), "a robot on its goal drew");
            }
            flagged += policy.decisions().iter().filter(|d| d.drawn).count();
            if t < 29 {
                return;
            }
            assert_eq!(policy.drawn(), flagged, "after {after}");
            if after == 0 {
                assert_eq!(flagged, 0);
            } else {
                assert!(flagged > 10, "only {flagged} of 480 decisions drawn");
            }
            policy.reset();
            assert_eq!(policy.drawn(), 0);
        });
    }
}

#[test]
fn robots_never_move_into_occupied_or_announced_cells() {
    let bytes = random_blob(&NetConfig::default(), 1, Precision::Int8).unwrap();
    for choice in [ActionChoice::Greedy, ActionChoice::sampled(9)] {
        let (_, vetoes, moves) = robot_episode(&bytes, 32, 40, choice);
        println!("32 robots, 40 steps, {choice:?}: {moves} moves, {vetoes} vetoes");
        if matches!(choice, ActionChoice::Sampled { .. }) {
            assert!(moves > 100, "the sampled policy moves ({moves} moves)");
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let bytes = random_blob(&NetConfig::default(), 4, Precision::Int8).unwrap();
    let (a, ..) = robot_episode(&bytes, 16, 25, ActionChoice::sampled(21));
    let (b, ..) = robot_episode(&bytes, 16, 25, ActionChoice::sampled(21));
    assert_eq!(a, b);
    let (c, ..) = robot_episode(&bytes, 16, 25, ActionChoice::sampled(22));
    assert_ne!(a, c, "another seed, another episode");
}
