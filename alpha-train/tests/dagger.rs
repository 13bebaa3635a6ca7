//! DAgger rollouts: the policy acts, the expert labels (a single agent's label is always a
//! shortest-path step, whatever the policy did), the same settings give the same file, and an
//! episode ends within the step limit or when the team is solved.

use std::path::Path;
use std::time::Duration;

use alpha_core::nn::Precision;
use alpha_core::robot::Fallback;
use alpha_core::{Action, NetConfig, Thinning};
use alpha_train::data::{
    BlockingScope, DataReader, Episode, Expert, GenConfig, RolloutConfig, RolloutRobots, rollout_file,
};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use alpha_train::model::random_blob;
use alpha_train::policy::GoalFields;
use alpha_train::shield::Shield;

fn rollouts(agents: usize, instances: usize, expert: Expert) -> RolloutConfig {
    RolloutConfig {
        generator: GenConfig {
            kinds: vec![MapKind::Room],
            sizes: vec![12, 16],
            agents: vec![agents],
            instances,
            seed: 3,
            expert,
            time_limit: Duration::from_secs(5),
            switches: None,
            blocking: BlockingScope::default(),
            horizon: 10,
            thinning: Thinning::MedialAxis,
        },
        shields: vec![Shield::Pibt, Shield::None],
        sampled: true,
        step_limit: 40,
        robots: RolloutRobots::default(),
    }
}

fn run(config: &RolloutConfig, path: &Path) -> alpha_train::data::GenReport {
    let blob = random_blob(&NetConfig::default(), 5, Precision::F32).unwrap();
    rollout_file(config, &blob, 2, path, &|_| {}).unwrap()
}

fn episodes(path: &Path) -> Vec<Episode> {
    DataReader::open(path).unwrap().collect::<Result<_, _>>().unwrap()
}

#[test]
fn a_single_agents_labels_are_shortest_path_steps_wherever_the_policy_took_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.demo");
    let config = rollouts(1, 6, Expert::Odrm { eps: 1.0 });
    let report = run(&config, &path);
    assert_eq!(report.episodes, 6, "{report:?}");
    let mut off_goal = 0;
    for episode in episodes(&path) {
        let grid = generate(MapKind::Room, episode.info.size, episode.info.seed).unwrap();
        let instance = sample_instance(&grid, 1, episode.info.seed).unwrap();
        let fields = GoalFields::new(&grid, instance.goals()).unwrap();
        assert!(episode.info.steps <= config.step_limit);
        for sample in &episode.samples {
            let here = fields.distance(&grid, 0, sample.cell);
            let action = sample.label.action;
            if sample.cell == sample.goal {
                assert_eq!(action, Action::Wait, "on its goal the optimal expert waits");
                continue;
            }
            off_goal += 1;
            let next = action.apply(sample.cell).unwrap();
            assert_eq!(
                fields.distance(&grid, 0, next) + 1,
                here,
                "episode {} step {}: {action:?} from {:?} is not a shortest-path step",
                episode.info.id,
                sample.step,
                sample.cell
            );
        }
    }
    assert!(off_goal > 20, "the rollouts hardly moved: {off_goal} off-goal samples");
    // A random network leaves the plan often: the expert planned again from where it went.
    assert!(report.rollout_plans > report.instances, "{report:?}");
}

#[test]
fn the_same_settings_give_the_same_file_and_episodes_end_when_solved_or_at_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let config = rollouts(6, 4, Expert::Lacam);
    let (a, b) = (dir.path().join("a.demo"), dir.path().join("b.demo"));
    let report = run(&config, &a);
    run(&config, &b);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let episodes = episodes(&a);
    assert_eq!(episodes.len(), 4);
    for episode in &episodes {
        assert_eq!(episode.samples.len(), episode.info.steps * episode.info.agents);
        let last = &episode.samples[episode.samples.len() - episode.info.agents..];
        let solved_before_last = last.iter().all(|s| s.cell == s.goal);
        assert!(!solved_before_last, "a solved state is not recorded");
        assert!(episode.info.steps <= config.step_limit);
    }
    assert!(report.rollout_off_goal > 0 && report.rollout_agreed <= report.rollout_off_goal);
}

#[test]
fn the_rollouts_run_with_the_robots_settings() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = rollouts(6, 4, Expert::Lacam);
    config.shields = vec![Shield::Pibt];
    config.sampled = false;
    let random = run(&config, &dir.path().join("a.demo"));
    // Robots that always defer rank by distance: plain PIBT, whose moves off the goal are
    // shortest-path steps and mostly the expert's; the random network's are not.
    config.robots = RolloutRobots {
        confidence: 1.0,
        fallback: Fallback::Distance,
        ..RolloutRobots::default()
    };
    let deferring = run(&config, &dir.path().join("b.demo"));
    let agreement = |r: &alpha_train::data::GenReport| r.rollout_agreed as f64 / r.rollout_off_goal.max(1) as f64;
    assert!(
        agreement(&deferring) > 0.6 && agreement(&deferring) > 1.5 * agreement(&random),
        "agreement with the expert off the goal: deferring {}, random {}",
        agreement(&deferring),
        agreement(&random)
    );
}

#[test]
fn unusable_rollout_settings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let blob = random_blob(&NetConfig::default(), 5, Precision::F32).unwrap();
    let mut config = rollouts(2, 1, Expert::Lacam);
    config.shields.clear();
    let err = rollout_file(&config, &blob, 1, &dir.path().join("x.demo"), &|_| {}).unwrap_err();
    assert!(err.to_string().contains("shield"), "{err}");
    let mut config = rollouts(2, 1, Expert::Lacam);
    config.robots.confidence = 1.5;
    let err = rollout_file(&config, &blob, 1, &dir.path().join("x.demo"), &|_| {}).unwrap_err();
    assert!(err.to_string().contains("confidence 1.5"), "{err}");
    let config = rollouts(2, 1, Expert::Lacam);
    let err = rollout_file(&config, b"not a blob", 1, &dir.path().join("x.demo"), &|_| {}).unwrap_err();
    assert!(err.to_string().contains("weights"), "{err}");
    assert!(!dir.path().join("x.demo").exists());
}
