//! The simulator: metrics as the paper defines them, rewards, records that replay, and a
//! shortest-path episode on every benchmark map and scenario.

use std::path::PathBuf;

use alpha_core::{Action, Cell, HostGrid, Outcome};
use alpha_train::episode::{EpisodeRecord, run_episode};
use alpha_train::instance::{Instance, InstanceError};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::ShortestPath;
use alpha_train::sim::{EVALUATION_STEP_LIMIT, Rewards, Simulator, count_executed_collisions};

mod common;
use common::{benchmark_instance, grid_from, maps_dir};

fn shortest_path_episode(grid: &HostGrid, instance: &Instance, limit: usize) -> alpha_train::episode::Episode {
    let mut policy = ShortestPath::new(grid, instance.goals()).unwrap();
    run_episode(grid, instance, &mut policy, limit, true).unwrap()
}

#[test]
fn solved_episode_metrics() {
    // Two agents in an open 3×5 room, paths of length 4 and 2 that never meet.
    let grid = grid_from(&[".....", ".....", "....."]);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 0), Cell::new(2, 0)],
        vec![Cell::new(0, 4), Cell::new(2, 2)],
    )
    .unwrap();
    let episode = shortest_path_episode(&grid, &instance, EVALUATION_STEP_LIMIT);
    let m = &episode.metrics;
    assert!(m.success);
    assert_eq!(m.makespan, 4, "MS counts steps until all agents stand on their goals");
    assert_eq!(m.steps, 4);
    assert_eq!(m.arrival_rate, 1.0);
    assert_eq!(m.executed_collisions, 0);
    assert_eq!(m.sum_of_costs, 4 + 2, "each agent costs the step it arrived for good");
    assert_eq!(m.agent_stops, 0);
}

#[test]
fn sum_of_costs_counts_the_last_arrival() {
    // Agent 0 starts on its goal and must step aside for agent 1 to pass in a corridor with a
    // side pocket; its cost is the step it came back, not 0.
    let grid = grid_from(&["....", "@.@@"]);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 1), Cell::new(0, 0)],
        vec![Cell::new(0, 1), Cell::new(0, 3)],
    )
    .unwrap();
    let mut sim = Simulator::new(grid, &instance, Rewards::default()).unwrap();
    for actions in [
        [Action::Down, Action::Wait],
        [Action::Wait, Action::Right],
        [Action::Up, Action::Right],
        [Action::Wait, Action::Right],
    ] {
        sim.step(&actions).unwrap();
    }
    let m = sim.metrics(10);
    assert!(m.success);
    assert_eq!(m.sum_of_costs, 3 + 4);
    assert_eq!(m.agent_stops, 0);
}

#[test]
fn deadlocked_episode_metrics() {
    // Two agents facing each other in a one-wide corridor: shortest-path following swaps into
    // each other forever, the checker keeps them in place, the episode fails at the limit.
    let grid = grid_from(&["....."]);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 1), Cell::new(0, 2)],
        vec![Cell::new(0, 4), Cell::new(0, 0)],
    )
    .unwrap();
    let episode = shortest_path_episode(&grid, &instance, 20);
    let m = &episode.metrics;
    assert!(!m.success);
    assert_eq!(m.makespan, 20, "a failure counts as the step limit");
    assert_eq!(m.arrival_rate, 0.0);
    assert_eq!(m.attempted_collisions, 40);
    assert_eq!(
        m.agent_stops, 40,
        "every refused move was refused because of the other agent"
    );
    assert_eq!(
        m.sum_of_costs,
        2 * 20,
        "an agent off its goal at the end counts every step"
    );
    assert_eq!(m.executed_collisions, 0);
    let steps = episode.steps.unwrap();
    assert!(
        steps
            .iter()
            .all(|s| s.outcomes == [Outcome::Blocked(alpha_core::Blocked::Agent); 2])
    );
}

#[test]
fn rewards_follow_table_one() {
    let grid = grid_from(&["...", "..@"]);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 0), Cell::new(0, 2), Cell::new(1, 0), Cell::new(1, 1)],
        vec![Cell::new(0, 1), Cell::new(0, 2), Cell::new(1, 1), Cell::new(0, 0)],
    )
    .unwrap();
    let mut sim = Simulator::new(grid, &instance, Rewards::default()).unwrap();
    // 0 moves onto its goal, 1 waits on its goal, 2 waits off its goal, 3 walks into the wall.
    let report = sim
        .step(&[Action::Right, Action::Wait, Action::Wait, Action::Right])
        .unwrap();
    assert_eq!(report.rewards, &[-0.3, 0.0, -0.3, -2.0]);
    assert_eq!(sim.arrived(), 2);
}

#[test]
fn simulator_rejects_an_instance_of_another_map() {
    let open = grid_from(&["..", ".."]);
    let walled = grid_from(&["..", ".@"]);
    let instance = Instance::new(&open, vec![Cell::new(1, 1)], vec![Cell::new(0, 0)]).unwrap();
    let err = Simulator::new(walled, &instance, Rewards::default()).unwrap_err();
    assert_eq!(
        err,
        InstanceError::Blocked {
            agent: 0,
            which: "start",
            cell: Cell::new(1, 1)
        }
    );
    assert!(Simulator::new(open, &instance, Rewards::default()).is_ok());
}

#[test]
fn the_collision_count_sees_vertex_and_swap_collisions() {
    let (a, b, c) = (Cell::new(0, 0), Cell::new(0, 1), Cell::new(0, 2));
    assert_eq!(count_executed_collisions(&[a, b], &[b, c]), 0);
    assert_eq!(count_executed_collisions(&[a, c], &[b, b]), 1);
    assert_eq!(count_executed_collisions(&[a, b], &[b, a]), 1);
}

#[test]
fn records_replay_to_the_same_states_and_survive_json() {
    let (grid, instance) = benchmark_instance("room-32-32-4", 1, 40);
    let episode = shortest_path_episode(&grid, &instance, 100);
    let record = EpisodeRecord {
        map_name: "room-32-32-4.map".into(),
        map: MovingAiMap::from_grid(&grid).rows(),
        starts: instance.starts().to_vec(),
        goals: instance.goals().to_vec(),
        policy: "ShortestPath".into(),
        steps: episode.steps.clone().unwrap(),
        metrics: episode.metrics.clone(),
    };
    let states = record.replay().unwrap();
    // Step the simulator by hand with the recorded actions: the same states.
    let mut sim = Simulator::new(grid.clone(), &instance, Rewards::default()).unwrap();
    for (t, step) in record.steps.iter().enumerate() {
        assert_eq!(sim.positions(), states[t].as_slice());
        sim.step(&step.actions).unwrap();
    }
    assert_eq!(sim.positions(), states.last().unwrap().as_slice());

    let file = tempfile::NamedTempFile::new().unwrap();
    record.write(file.path()).unwrap();
    let back = EpisodeRecord::read(file.path()).unwrap();
    assert!(back == record, "the record changed through JSON");
    assert_eq!(back.replay().unwrap(), states);

    // A tampered record does not replay.
    let mut tampered = record.clone();
    tampered.steps[0].outcomes[0] = Outcome::Blocked(alpha_core::Blocked::Obstacle);
    assert!(tampered.replay().is_err());
}

#[test]
fn episodes_are_deterministic() {
    let grid = alpha_train::generate::generate(alpha_train::generate::MapKind::Room, 20, 3).unwrap();
    let instance = alpha_train::instance::sample_instance(&grid, 8, 3).unwrap();
    let a = shortest_path_episode(&grid, &instance, 200);
    let b = shortest_path_episode(&grid, &instance, 200);
    assert_eq!(a.steps, b.steps);
}

#[test]
fn shortest_path_runs_on_every_benchmark_scenario_without_collisions() {
    let dir = maps_dir();
    let mut scens: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "scen"))
        .collect();
    scens.sort();
    assert!(
        scens.len() >= 8,
        "expected the benchmark scenarios in {}",
        dir.display()
    );
    for scen_path in scens {
        let scen = Scenario::read(&scen_path).unwrap();
        let grid = MovingAiMap::read(&dir.join(&scen.entries[0].map))
            .unwrap()
            .grid()
            .unwrap();
        scen.validate(&grid).unwrap();
        let instance = scen.instance(&grid, scen.entries.len()).unwrap();
        let episode = shortest_path_episode(&grid, &instance, EVALUATION_STEP_LIMIT);
        let m = &episode.metrics;
        assert_eq!(m.executed_collisions, 0, "{}", scen_path.display());
        assert!(m.steps >= 1 && m.steps <= EVALUATION_STEP_LIMIT);

        // Alone, the first agent walks its shortest path: success in exactly its 4-connected
        // distance, never shorter than the scen's 8-connected optimal length.
        let alone = Instance::new(&grid, vec![instance.starts()[0]], vec![instance.goals()[0]]).unwrap();
        let solo = shortest_path_episode(&grid, &alone, EVALUATION_STEP_LIMIT).metrics;
        let fields = alpha_train::policy::GoalFields::new(&grid, alone.goals()).unwrap();
        assert!(solo.success, "{}", scen_path.display());
        assert_eq!(solo.makespan, usize::from(fields.distance(&grid, 0, alone.starts()[0])));
        assert!(solo.makespan as f64 + 1e-6 >= scen.entries[0].optimal_length);
    }
}
