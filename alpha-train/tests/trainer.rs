//! `alpha train`'s loop (feature `torch`): a tiny run learns, one thread and one seed repeat
//! themselves, a stopped run resumed from its checkpoint reaches the weights of an
//! uninterrupted one, with DAgger rounds too.

use std::path::{Path, PathBuf};
use std::time::Duration;

use alpha_core::blob::Blob;
use alpha_core::capacity::DEFAULT_INTENT_HORIZON;
use alpha_core::nn::Precision;
use alpha_core::{NetConfig, Thinning};
use alpha_train::data::{BlockingScope, Expert, GenConfig, RolloutRobots, generate_file};
use alpha_train::generate::MapKind;
use alpha_train::run_folder::{WEIGHTS_FILE, checkpoint_dir};
use alpha_train::shield::Shield;
use alpha_train::train::{DaggerSpec, DataSpec, TrainConfig, TrainOptions, ValidationSpec, train};
use assert_cmd::Command;

/// Demonstrations of LaCAM on small room maps, written into `dir`.
fn demonstrations(dir: &Path, instances: usize) -> PathBuf {
    demonstrations_of(dir, "tiny.demo", vec![10, 20], vec![4, 8], instances)
}

/// Demonstrations of LaCAM on room maps of `sizes` with teams of `agents`, written into
/// `dir/name`.
fn demonstrations_of(dir: &Path, name: &str, sizes: Vec<usize>, agents: Vec<usize>, instances: usize) -> PathBuf {
    demonstrations_with_horizon(dir, name, sizes, agents, instances, DEFAULT_INTENT_HORIZON)
}

/// As [`demonstrations_of`], the intent records summarising `horizon` cells.
fn demonstrations_with_horizon(
    dir: &Path,
    name: &str,
    sizes: Vec<usize>,
    agents: Vec<usize>,
    instances: usize,
    horizon: usize,
) -> PathBuf {
    let path = dir.join(name);
    let config = GenConfig {
        kinds: vec![MapKind::Room],
        sizes,
        agents,
        instances,
        seed: 5,
        expert: Expert::Lacam,
        time_limit: Duration::from_secs(1),
        switches: None,
        blocking: BlockingScope::default(),
        horizon,
        thinning: Thinning::MedialAxis,
    };
    generate_file(&config, None, 1, &path, &|_| {}).unwrap();
    path
}

/// A configuration on `data` without closed-loop validation.
fn config(data: PathBuf, steps: u64) -> TrainConfig {
    TrainConfig {
        seed: 9,
        data: vec![DataSpec::File { file: data }],
        held_out: 6,
        steps,
        batch_size: 128,
        learning_rate: 1e-3,
        warmup_steps: 10,
        validate_every_min: 60.0,
        validation: ValidationSpec {
            instances: 0,
            ..ValidationSpec::default()
        },
        ..TrainConfig::default()
    }
}

fn options(stop_after: Option<u64>, resume: bool) -> TrainOptions {
    TrainOptions {
        resume,
        threads: 1,
        progress: false,
        stop_after,
        stop_after_updates: None,
    }
}

#[test]
fn a_tiny_run_lowers_the_loss_and_beats_chance_on_held_out_samples() {
    let dir = tempfile::tempdir().unwrap();
    let data = demonstrations(dir.path(), 48);
    let report = train(&config(data, 400), &dir.path().join("run"), &options(None, false)).unwrap();
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let (first, last) = (mean(&report.losses[..20]), mean(&report.losses[380..]));
    assert!(last < 0.8 * first, "loss {first} -> {last}");
    // Chance: the expert's most frequent action (wait) is about 55 % of the labels; a uniform
    // choice among the valid actions about 30 %.
    let held = report.last.held_out_accuracy;
    assert!(held > 0.7, "held-out accuracy {held}");
    assert!(report.last.held_out_loss.is_finite());
}

#[test]
fn one_thread_and_one_seed_give_the_same_first_losses_twice() {
    let dir = tempfile::tempdir().unwrap();
    let data = demonstrations(dir.path(), 12);
    let runs: Vec<Vec<f64>> = ["a", "b"]
        .iter()
        .map(|name| {
            train(&config(data.clone(), 8), &dir.path().join(name), &options(None, false))
                .unwrap()
                .losses
        })
        .collect();
    assert_eq!(runs[0].len(), 8);
    assert_eq!(runs[0], runs[1]);
}

#[test]
fn a_stopped_and_resumed_run_reaches_the_weights_of_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let data = demonstrations(dir.path(), 12);
    let (straight, stopped) = (dir.path().join("straight"), dir.path().join("stopped"));
    train(&config(data.clone(), 14), &straight, &options(None, false)).unwrap();
    let first = train(&config(data.clone(), 14), &stopped, &options(Some(6), false)).unwrap();
    assert_eq!(first.steps, 6);
    let err = train(&config(data.clone(), 14), &stopped, &options(None, false)).unwrap_err();
    assert!(err.to_string().contains("--resume"), "{err}");
    let resumed = train(&config(data, 14), &stopped, &options(None, true)).unwrap();
    assert_eq!(resumed.steps, 14);
    assert_eq!(resumed.losses.len(), 8);
    let weights = |run: &Path| std::fs::read(checkpoint_dir(run, 14).join(WEIGHTS_FILE)).unwrap();
    assert_eq!(weights(&straight), weights(&stopped));
}

#[test]
fn a_run_with_init_starts_from_those_weights() {
    let dir = tempfile::tempdir().unwrap();
    let data = demonstrations(dir.path(), 24);
    let first = train(&config(data.clone(), 150), &dir.path().join("a"), &options(None, false)).unwrap();
    let weights = checkpoint_dir(&dir.path().join("a"), 150).join(WEIGHTS_FILE);
    let tuned = TrainConfig {
        init: Some(weights),
        ..config(data.clone(), 4)
    };
    let second = train(&tuned, &dir.path().join("b"), &options(None, false)).unwrap();
    // One seed: both runs' first batch is the same, so the first losses compare the weights.
    assert!(
        second.losses[0] < 0.8 * first.losses[0],
        "from the trained weights {} against fresh {}",
        second.losses[0],
        first.losses[0]
    );
    let ppo = TrainConfig {
        mode: alpha_train::train::Mode::Ppo,
        ppo: Some(alpha_train::train::PpoSpec::default()),
        ..tuned
    };
    let err = train(&ppo, &dir.path().join("c"), &options(None, false)).unwrap_err();
    assert!(err.to_string().contains("[ppo] init"), "{err}");
}

/// Two DAgger rounds, at steps 5 and 10, of three small rollouts each.
fn dagger() -> DaggerSpec {
    DaggerSpec {
        rounds: 2,
        every_steps: 5,
        kinds: vec![MapKind::Room],
        sizes: vec![10],
        agents: vec![4],
        instances: 3,
        seed: 21,
        expert: Expert::Lacam,
        time_limit_s: 1.0,
        shields: vec![Shield::Pibt, Shield::None],
        sampled: false,
        step_limit: 30,
        robots: RolloutRobots::default(),
        threads: 1,
    }
}

#[test]
fn dagger_rounds_join_the_training_set_and_a_run_resumed_between_them_matches() {
    let dir = tempfile::tempdir().unwrap();
    let data = demonstrations(dir.path(), 12);
    let config = TrainConfig {
        dagger: Some(dagger()),
        ..config(data, 14)
    };
    let (straight, stopped) = (dir.path().join("straight"), dir.path().join("stopped"));
    train(&config, &straight, &options(None, false)).unwrap();
    let log = std::fs::read_to_string(straight.join("dagger.csv")).unwrap();
    let rows: Vec<&str> = log.lines().collect();
    assert_eq!(rows.len(), 3, "{log}");
    assert!(rows[1].starts_with("0,5,") && rows[2].starts_with("1,10,"), "{log}");
    assert!(straight.join("dagger-0.demo").exists() && straight.join("dagger-1.demo").exists());
    // Stopped after round 0, resumed: round 0's episodes come back from its file, round 1 runs.
    train(&config, &stopped, &options(Some(7), false)).unwrap();
    assert!(!stopped.join("dagger-1.demo").exists());
    train(&config, &stopped, &options(None, true)).unwrap();
    let weights = |run: &Path| std::fs::read(checkpoint_dir(run, 14).join(WEIGHTS_FILE)).unwrap();
    assert_eq!(weights(&straight), weights(&stopped));
    assert_eq!(
        std::fs::read_to_string(stopped.join("dagger.csv"))
            .unwrap()
            .lines()
            .count(),
        3
    );
}

#[test]
fn a_network_table_with_k_8_trains_on_teams_of_16_and_its_export_carries_k() {
    let dir = tempfile::tempdir().unwrap();
    let data = demonstrations_of(dir.path(), "k.demo", vec![20], vec![16], 2);
    let text = format!(
        "seed = 9\nsteps = 6\nbatch_size = 32\nheld_out = 0\nwarmup_steps = 2\n\
         [[data]]\nfile = {:?}\n[validation]\ninstances = 0\n[network]\nmax_agents = 8\n",
        data.display().to_string()
    );
    let config = TrainConfig::parse(&text).unwrap();
    let k8 = NetConfig {
        max_agents: 8,
        ..NetConfig::default()
    };
    assert_eq!(
        config.network, k8,
        "a partial [network] table: the other fields default"
    );
    // The tch network refuses inputs with more than K records: a run that trains saw K.
    let run = dir.path().join("run");
    let report = train(&config, &run, &options(None, false)).unwrap();
    assert_eq!(report.steps, 6);
    assert!(report.losses.iter().all(|l| l.is_finite()));
    let weights = std::fs::read(checkpoint_dir(&run, 6).join(WEIGHTS_FILE)).unwrap();
    assert_eq!(*Blob::read(&weights).unwrap().config(), k8);
    let blob = dir.path().join("k8.blob");
    let export = Command::cargo_bin("alpha")
        .unwrap()
        .args(["export", run.to_str().unwrap(), "-o", blob.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(export.status.success(), "{}", String::from_utf8_lossy(&export.stderr));
    let bytes = std::fs::read(&blob).unwrap();
    let exported = Blob::read(&bytes).unwrap();
    assert_eq!(exported.precision(), Precision::Int8);
    assert_eq!(*exported.config(), k8, "the exported blob carries K = 8");
    // K outside 1..=MAX_AGENTS is refused when the configuration is read.
    for bad in ["0", "129"] {
        let err = TrainConfig::parse(&text.replace("max_agents = 8", &format!("max_agents = {bad}"))).unwrap_err();
        assert!(err.contains("max_agents"), "{err}");
    }
    let err = TrainConfig::parse(&text.replace("max_agents = 8", "max_agent = 8")).unwrap_err();
    assert!(err.contains("max_agent"), "an unknown field is named: {err}");
}

#[test]
fn the_intent_horizon_of_the_data_must_be_the_configurations() {
    let dir = tempfile::tempdir().unwrap();
    let data = demonstrations_with_horizon(dir.path(), "h5.demo", vec![10], vec![4], 4, 5);
    let refused = train(
        &config(data.clone(), 2),
        &dir.path().join("run10"),
        &options(None, false),
    )
    .unwrap_err();
    let message = refused.to_string();
    assert!(
        message.contains("h5.demo") && message.contains("horizon 5"),
        "the error names the file and its horizon: {message}"
    );
    let config5 = TrainConfig {
        horizon: 5,
        ..config(data, 2)
    };
    let report = train(&config5, &dir.path().join("run5"), &options(None, false)).unwrap();
    assert_eq!(report.steps, 2);
    // DAgger and PPO collect their own episodes with the default horizon: refused.
    let with_dagger = TrainConfig {
        dagger: Some(dagger()),
        ..config5
    };
    assert!(with_dagger.check().unwrap_err().contains("horizon = 5"));
    for horizon in [0, 33] {
        let out_of_range = TrainConfig {
            horizon,
            dagger: None,
            ..with_dagger.clone()
        };
        assert!(
            out_of_range
                .check()
                .unwrap_err()
                .contains(&format!("horizon = {horizon}"))
        );
    }
}

/// The training configurations in `fixtures/train` (and its folders) are the documented
/// commands of the README: every one must parse. The size study's larger network needs the
/// `large-network` capacities and is refused without them.
#[test]
fn every_training_configuration_in_fixtures_parses() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/train");
    let mut files = Vec::new();
    for entry in std::fs::read_dir(&root).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(std::fs::read_dir(&path).unwrap().map(|e| e.unwrap().path()));
        } else {
            files.push(path);
        }
    }
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    assert!(files.len() >= 5, "{files:?}");
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        let parsed = TrainConfig::parse(&text);
        if text.contains("embed = 128") && !cfg!(feature = "large-network") {
            assert!(
                parsed.is_err(),
                "{}: d = 128 parsed without large-network",
                file.display()
            );
        } else {
            parsed.unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        }
    }
}
