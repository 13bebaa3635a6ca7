//! Demonstration files: the inputs read back equal what `observe` built, labels agree with
//! `alpha-core`'s valid actions, truncated and corrupted files are refused with their name, the
//! file does not depend on the thread count, shards cover the run, and the CLI.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use alpha_core::observation::{FeatureScales, IntentRecords};
use alpha_core::{Action, Thinning, valid_actions};
use alpha_train::data::{
    BlockingScope, DataError, DataReader, Episode, Expert, GenConfig, GenReport, LabelStats, generate_file,
};
use alpha_train::eval::run::Shard;
use alpha_train::expert::SolveOutcome;
use alpha_train::expert::lacam::Switches;
use alpha_train::expert::plan_policy::PlanPolicy;
use alpha_train::features::TeamObserver;
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use alpha_train::policy::Policy;
use alpha_train::sim::{Rewards, Simulator};

mod common;
use common::{fails, succeeds};

/// A small mix: two kinds, two sizes, two team sizes (one labelled for blocking, one not).
fn config(instances: usize) -> GenConfig {
    GenConfig {
        kinds: vec![MapKind::Room, MapKind::Random],
        sizes: vec![12, 16],
        agents: vec![4, 9],
        instances,
        seed: 7,
        expert: Expert::Lacam,
        time_limit: Duration::from_secs(20),
        switches: None,
        blocking: BlockingScope {
            on_goal_only: true,
            below_agents: Some(8),
        },
        horizon: 10,
        thinning: Thinning::MedialAxis,
    }
}

fn write(config: &GenConfig, shard: Option<Shard>, threads: usize, path: &Path) -> GenReport {
    generate_file(config, shard, threads, path, &|_| {}).unwrap()
}

fn episodes(path: &Path) -> Vec<Episode> {
    DataReader::open(path).unwrap().collect::<Result<_, _>>().unwrap()
}

#[test]
fn samples_read_back_are_the_inputs_observe_built_and_labels_match_valid_actions() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.demo");
    let config = config(8);
    let report = write(&config, None, 2, &path);
    assert_eq!(report.episodes, 8, "{report:?}");
    let scales = [
        FeatureScales::default(),
        FeatureScales {
            distance: 20.0,
            variance: 7.0,
        },
    ];
    let mut stats = LabelStats::default();
    let mut checked = 0;
    for episode in episodes(&path) {
        let spec = config.spec(episode.info.id as usize);
        let grid = generate(spec.kind, spec.size, spec.seed).unwrap();
        let instance = sample_instance(&grid, spec.agents, spec.seed).unwrap();
        let SolveOutcome::Solved(plan) = config.expert.solve(&grid, &instance, config.time_limit, spec.seed) else {
            panic!("{spec} not solved");
        };
        let mut policy = PlanPolicy::new(&grid, &instance, plan).unwrap();
        let mut observer = TeamObserver::new(&grid, instance.goals(), config.thinning, config.horizon).unwrap();
        let mut sim = Simulator::new(grid.clone(), &instance, Rewards::default()).unwrap();
        let mut actions = vec![Action::Wait; spec.agents];
        assert_eq!(episode.info.agents, spec.agents);
        for step in 0..episode.info.steps {
            let records = observer.intents(&sim).unwrap();
            policy.act(&sim, &mut actions).unwrap();
            assert_eq!(episode.step_samples(step).len(), spec.agents);
            for (agent, sample) in episode.step_samples(step).iter().enumerate() {
                assert_eq!(
                    (sample.episode, sample.agent, sample.step),
                    (episode.info.id, agent, step)
                );
                let obs = observer.observe(&sim, &records, agent).unwrap();
                // The second scales also with K = 3: the nearest-record choice of the stored
                // parts is the observer's.
                for (s, k) in scales.iter().zip([IntentRecords::ALL, IntentRecords::new(3).unwrap()]) {
                    assert_eq!(
                        episode.input(sample, s, k).unwrap(),
                        obs.normalise(s, k),
                        "{spec} step {step} agent {agent}"
                    );
                }
                let cell = sim.positions()[agent];
                let valid = valid_actions(&grid, cell, sim.previous_cells()[agent]).unwrap();
                assert_eq!(sample.valid, valid.to_array());
                assert_eq!(sample.label.action, actions[agent]);
                assert_eq!(sample.label.valid, valid.is_valid(actions[agent]));
                assert_eq!(
                    sample.label.back_step,
                    actions[agent].apply(cell).is_some()
                        && actions[agent] != Action::Wait
                        && actions[agent].apply(cell) == sim.previous_cells()[agent]
                );
                if spec.agents >= 8 {
                    assert_eq!(sample.label.blocking, None, "teams of 8 or more get no blocking label");
                }
                stats.add_sample(sample);
                checked += 1;
            }
            sim.step(&actions).unwrap();
        }
        assert!(
            sim.solved(),
            "{spec}: the recorded steps end with every agent on its goal"
        );
        let trajectory: Vec<usize> = episode.trajectory(1).map(|s| s.step).collect();
        assert_eq!(trajectory, (0..episode.info.steps).collect::<Vec<_>>());
    }
    assert_eq!(checked as u64, report.stats.samples);
    assert_eq!(stats, report.stats, "the generator's counts are the file's");
    assert!(stats.follow > 0 && stats.blocking_labelled > 0, "{stats:?}");
}

#[test]
fn the_file_does_not_depend_on_the_thread_count_and_shards_cover_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(6);
    let one = dir.path().join("one.demo");
    let two = dir.path().join("two.demo");
    write(&config, None, 1, &one);
    write(&config, None, 2, &two);
    assert!(
        std::fs::read(&one).unwrap() == std::fs::read(&two).unwrap(),
        "1 and 2 threads wrote different files"
    );

    let mut by_id = BTreeMap::new();
    for index in 0..2 {
        let part = dir.path().join(format!("part{index}.demo"));
        write(&config, Some(Shard { index, count: 2 }), 2, &part);
        for episode in episodes(&part) {
            assert_eq!(episode.info.id % 2, index as u64);
            by_id.insert(episode.info.id, episode);
        }
    }
    let whole: Vec<Episode> = episodes(&one);
    assert_eq!(by_id.into_values().collect::<Vec<_>>(), whole);
}

/// Reading `path` to the end fails; returns the error's message.
fn refusal(path: &Path) -> String {
    let error: DataError = match DataReader::open(path) {
        Err(e) => e,
        Ok(reader) => reader
            .collect::<Result<Vec<_>, _>>()
            .map(|episodes| episodes.len())
            .expect_err("the damaged file was read without complaint"),
    };
    error.to_string()
}

#[test]
fn truncated_and_corrupted_files_are_refused_with_their_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.demo");
    write(&config(2), None, 1, &path);
    let bytes = std::fs::read(&path).unwrap();
    let damaged: PathBuf = dir.path().join("damaged.demo");
    let name = damaged.display().to_string();
    // Inside the prefix, the header, the first chunk, and exactly before the end marker.
    let end_marker = bytes.len() - (9 + 16);
    for len in [5, 30, bytes.len() / 2, end_marker, bytes.len() - 1] {
        std::fs::write(&damaged, &bytes[..len]).unwrap();
        let message = refusal(&damaged);
        assert!(
            message.contains(&name) && message.contains("truncated"),
            "{len}: {message}"
        );
    }
    for at in [25, bytes.len() / 3, bytes.len() - 3] {
        let mut corrupted = bytes.clone();
        corrupted[at] ^= 0x10;
        std::fs::write(&damaged, &corrupted).unwrap();
        let message = refusal(&damaged);
        assert!(message.contains(&name) && message.contains("CRC-32"), "{at}: {message}");
    }
    let mut foreign = bytes.clone();
    foreign[0] = b'X';
    std::fs::write(&damaged, &foreign).unwrap();
    assert!(refusal(&damaged).contains("not a demonstration file"));
    let mut longer = bytes.clone();
    longer.push(0);
    std::fs::write(&damaged, &longer).unwrap();
    assert!(refusal(&damaged).contains("after the end marker"));
}

#[test]
fn the_cli_generates_and_describes_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cli.demo").display().to_string();
    let out = succeeds(&[
        "data",
        "gen",
        "--kind",
        "room",
        "--sizes",
        "12",
        "--agents",
        "4",
        "--instances",
        "2",
        "--expert",
        "lacam",
        "--threads",
        "1",
        "-o",
        &path,
    ]);
    assert!(
        out.contains("2 episodes of 2 instances") && out.contains("bytes per sample"),
        "{out}"
    );
    let info = succeeds(&["data", "info", &path]);
    assert!(
        info.contains("| room 12x12 | 4 | 2 |") && info.contains("follow moves"),
        "{info}"
    );
    std::fs::write(&path, b"ALPHADEM").unwrap();
    let stderr = fails(&["data", "info", &path]);
    assert!(stderr.contains(&path) && stderr.contains("truncated"), "{stderr}");
}

#[test]
fn the_report_rates_every_plan_against_its_lower_bound() {
    let dir = tempfile::tempdir().unwrap();
    for switches in [None, Some(Switches::OFF)] {
        let config = GenConfig { switches, ..config(6) };
        let report = write(&config, None, 1, &dir.path().join("d.demo"));
        assert_eq!(report.rated_plans, report.episodes, "{report:?}");
        let mean = report.mean_soc_ratio().unwrap();
        assert!((1.0..=report.soc_ratio_max).contains(&mean), "{report:?}");
    }
}
