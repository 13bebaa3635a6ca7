//! Support shared by the integration tests and benchmarks of `alpha-train`: the benchmark
//! folder, grids from text rows, benchmark instances and plan costs, and runs of the `alpha`
//! command.

#![allow(dead_code, reason = "each test binary uses only some of the helpers")]

use std::path::{Path, PathBuf};

use alpha_core::capacity::DEFAULT_INTENT_HORIZON;
use alpha_core::observation::{FeatureScales, IntentRecords, NetworkInput};
use alpha_core::{Action, Cell, HostGrid, Thinning};
use alpha_train::eval::suite::MOVINGAI_LADDERS;
use alpha_train::expert::Plan;
use alpha_train::features::TeamObserver;
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::{Instance, sample_instance};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::{Policy, ShortestPath};
use alpha_train::sim::Simulator;
use assert_cmd::Command;

/// The names (without `.map`) of every map of the benchmark folder, sorted.
pub fn shared_map_names() -> Vec<String> {
    let mut maps: Vec<String> = std::fs::read_dir(maps_dir())
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".map").map(str::to_owned)
        })
        .collect();
    maps.sort();
    maps
}

/// Scenario 1 of every shared map (at least five) at every size of the map's team-size ladder:
/// `alpha sweep`'s default teams (10 and 50) and, for a map of the `movingai` evaluation suite,
/// its ladder. Map name, team size, grid and instance.
pub fn ladder_instances() -> Vec<(String, usize, HostGrid, Instance)> {
    let maps = shared_map_names();
    assert!(maps.len() >= 5, "too few maps: {maps:?}");
    let mut instances = Vec::new();
    for map in maps {
        let mut sizes = vec![10, 50];
        for (name, teams) in MOVINGAI_LADDERS {
            if name == map {
                sizes.extend_from_slice(teams);
            }
        }
        sizes.sort_unstable();
        sizes.dedup();
        for agents in sizes {
            let (grid, instance) = benchmark_instance(&map, 1, agents);
            instances.push((map.clone(), agents, grid, instance));
        }
    }
    instances
}

/// The public MovingAI benchmark folder: `$ALPHA_MAPS_DIR`, else `shared/maps` beside the
/// workspace. Panics, naming the path, when it is missing: a test must never pass silently
/// without its data.
pub fn maps_dir() -> PathBuf {
    let dir = std::env::var_os("ALPHA_MAPS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/maps")));
    assert!(
        dir.is_dir(),
        "MovingAI benchmark folder not found at {} (set ALPHA_MAPS_DIR)",
        dir.display()
    );
    dir
}

/// `fixtures/maps/one-cell-loop.map`: a loop one cell wide round a block, 26 cells round. Two agents
/// meeting nose to nose on it can pass only if one goes the long way round (the escape tests).
pub const ONE_CELL_LOOP_MAP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/maps/one-cell-loop.map");

/// A grid from rows of tile characters, row 0 first: `@` is an obstacle, any other character
/// is free. Every row must be as long as the first.
pub fn grid_from(rows: &[&str]) -> HostGrid {
    let mut grid = HostGrid::new(rows.len(), rows[0].len()).unwrap();
    for (r, line) in rows.iter().enumerate() {
        assert_eq!(line.len(), rows[0].len(), "row {r} of {rows:?} is not as long as row 0");
        for (c, ch) in line.bytes().enumerate() {
            grid.set_blocked(Cell::new(r as u16, c as u16), ch == b'@').unwrap();
        }
    }
    grid
}

/// The benchmark map `{map}.map` of [`maps_dir`] and the first `agents` agents of its scenario
/// `{map}-random-{scen}.scen`.
pub fn benchmark_instance(map: &str, scen: u32, agents: usize) -> (HostGrid, Instance) {
    let dir = maps_dir();
    let grid = MovingAiMap::read(&dir.join(format!("{map}.map")))
        .and_then(|m| m.grid())
        .unwrap_or_else(|e| panic!("{e}"));
    let instance = Scenario::read(&dir.join(format!("{map}-random-{scen}.scen")))
        .and_then(|s| s.instance(&grid, agents))
        .unwrap_or_else(|e| panic!("{e}"));
    (grid, instance)
}

/// Sum of costs of `plan`: an agent's cost is the time it last arrives at its goal (the last
/// cell of its path).
pub fn sum_of_costs(plan: &Plan) -> usize {
    plan.paths
        .iter()
        .map(|p| {
            let goal = p[p.len() - 1];
            p.iter().rposition(|&c| c != goal).map_or(0, |t| t + 1)
        })
        .sum()
}

/// The `alpha` command of this build.
pub fn alpha() -> Command {
    Command::cargo_bin("alpha").unwrap()
}

/// Runs `alpha args…`, expects success, and returns stdout.
pub fn succeeds(args: &[&str]) -> String {
    let out = alpha().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "alpha {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs `alpha args…`, expects failure without a panic, and returns stderr.
pub fn fails(args: &[&str]) -> String {
    let out = alpha().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "alpha {args:?} should fail");
    assert!(!stderr.contains("panicked"), "alpha {args:?} panicked: {stderr}");
    stderr
}

/// Writes `text` to the file `name` in `dir` and returns its path.
pub fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// Every agent's network input (default feature scales, every intent record) at each of the
/// first `steps` steps of an episode on a generated map: `agents` agents on a `kind` map of side
/// `side` (map and instance seeded with `seed`) follow their shortest paths, one agent in five
/// taking a random action instead each step, so that waits, detours and previous actions vary.
pub fn episode_inputs(kind: MapKind, side: usize, agents: usize, seed: u64, steps: usize) -> Vec<NetworkInput> {
    episode_inputs_seeing(kind, side, agents, seed, steps, IntentRecords::ALL)
}

/// [`episode_inputs`] for a network that sees `records` intent records (its own and the nearest
/// others).
pub fn episode_inputs_seeing(
    kind: MapKind,
    side: usize,
    agents: usize,
    seed: u64,
    steps: usize,
    records: IntentRecords,
) -> Vec<NetworkInput> {
    let grid = generate(kind, side, seed).unwrap();
    let instance = sample_instance(&grid, agents, seed).unwrap();
    let mut observer =
        TeamObserver::new(&grid, instance.goals(), Thinning::MedialAxis, DEFAULT_INTENT_HORIZON).unwrap();
    let mut sim = Simulator::new(grid.clone(), &instance, Default::default()).unwrap();
    let mut policy = ShortestPath::new(&grid, instance.goals()).unwrap();
    let mut actions = vec![Action::Wait; agents];
    let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut inputs = Vec::new();
    for _ in 0..steps {
        let intents = observer.intents(&sim).unwrap();
        for agent in 0..agents {
            let observation = observer.observe(&sim, &intents, agent).unwrap();
            inputs.push(observation.normalise(&FeatureScales::default(), records));
        }
        policy.act(&sim, &mut actions).unwrap();
        for action in &mut actions {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            if rng % 5 == 0 {
                *action = Action::ALL[(rng >> 8) as usize % Action::ALL.len()];
            }
        }
        sim.step(&actions).unwrap();
    }
    inputs
}
