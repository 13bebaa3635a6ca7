//! The `pibt` baseline: plain PIBT with shortest-path preferences solves the fixture room map's
//! 32-agent instance that shortest-path following does not solve as fast, never collides, and
//! replays the same episode from the same seed.

use alpha_core::{Action, Cell, HostGrid, PRIORITY_STEP, PriorityTieBreak, Ties};
use alpha_train::episode::{Episode, run_episode};
use alpha_train::instance::Instance;
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::{GoalFields, Pibt, Policy, PolicyError, ShortestPath, shortest_path_preferences};
use alpha_train::shield::PibtShield;
use alpha_train::sim::{EVALUATION_STEP_LIMIT, Simulator};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

mod common;
use common::grid_from;

/// The fixture room map and the first `agents` agents of its scenario.
fn fixture(agents: usize) -> (HostGrid, Instance) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures");
    let grid = MovingAiMap::read(format!("{dir}/room-32-32-4.map").as_ref())
        .and_then(|m| m.grid())
        .unwrap();
    let instance = Scenario::read(format!("{dir}/room-32-32-4-random-1.scen").as_ref())
        .unwrap()
        .instance(&grid, agents)
        .unwrap();
    (grid, instance)
}

fn pibt_episode(grid: &HostGrid, instance: &Instance, seed: u64) -> Episode {
    let mut policy = Pibt::new(grid, instance.goals(), seed).unwrap();
    run_episode(grid, instance, &mut policy, EVALUATION_STEP_LIMIT, true).unwrap()
}

#[test]
fn pibt_solves_the_fixture_room_with_32_agents_without_a_collision() {
    let (grid, instance) = fixture(32);
    let pibt = pibt_episode(&grid, &instance, 1);
    let m = &pibt.metrics;
    assert!(m.success, "SR 0, AR {}", m.arrival_rate);
    assert_eq!(m.executed_collisions, 0);
    assert_eq!(m.attempted_collisions, 0, "the shield's moves never need the resolver");

    let mut shortest = ShortestPath::new(&grid, instance.goals()).unwrap();
    let baseline = run_episode(&grid, &instance, &mut shortest, EVALUATION_STEP_LIMIT, false).unwrap();
    assert!(
        !baseline.metrics.success || baseline.metrics.makespan > m.makespan,
        "shortest-path: solved in {} steps, pibt in {}",
        baseline.metrics.makespan,
        m.makespan
    );
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let (grid, instance) = fixture(32);
    let a = pibt_episode(&grid, &instance, 7);
    let b = pibt_episode(&grid, &instance, 7);
    assert_eq!(a.metrics.makespan, b.metrics.makespan);
    assert_eq!(a.steps, b.steps);
}

#[test]
fn preferences_rank_cells_by_distance_and_invalid_moves_last() {
    // Goal at the right end of a corridor with a wall above the agent's cell.
    let grid = grid_from(&["@@.", "..."]);
    let goal = Cell::new(1, 2);
    let fields = GoalFields::new(&grid, &[goal]).unwrap();
    for seed in 0..20 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let ranked = shortest_path_preferences(&grid, &fields, 0, Cell::new(1, 1), &mut rng, |_| false);
        // Right (distance 0), wait (1), left (2); then up (an obstacle) and down (off the map)
        // in a random order.
        assert_eq!(ranked[..3], [Action::Right, Action::Wait, Action::Left], "seed {seed}");
    }
    // Equal distances are ordered at random: above the goal, down (0), wait (1), then left and
    // right (2 each) in either order, and up (off the map) last.
    let grid = grid_from(&["...", "..."]);
    let fields = GoalFields::new(&grid, &[Cell::new(1, 1)]).unwrap();
    let thirds: Vec<Action> = (0..20)
        .map(|seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let ranked = shortest_path_preferences(&grid, &fields, 0, Cell::new(0, 1), &mut rng, |_| false);
            assert_eq!(
                [ranked[0], ranked[1], ranked[4]],
                [Action::Down, Action::Wait, Action::Up]
            );
            ranked[2]
        })
        .collect();
    assert!(
        thirds.contains(&Action::Left) && thirds.contains(&Action::Right),
        "{thirds:?}"
    );
}

#[test]
fn free_ties_rank_a_free_cell_before_an_occupied_one_and_keep_the_episode_collision_free() {
    // Above the goal's row, left and right are equally far: with the cell on the right taken,
    // free ties put left first whatever the draws; random ties put either first.
    let grid = grid_from(&["...", "..."]);
    let fields = GoalFields::new(&grid, &[Cell::new(1, 1)]).unwrap();
    let taken = |c: Cell| c == Cell::new(0, 2);
    let mut random_right_first = 0;
    for seed in 0..20 {
        let free = shortest_path_preferences(
            &grid,
            &fields,
            0,
            Cell::new(0, 1),
            &mut ChaCha8Rng::seed_from_u64(seed),
            taken,
        );
        assert_eq!(
            free[..4],
            [Action::Down, Action::Wait, Action::Left, Action::Right],
            "seed {seed}"
        );
        let random = shortest_path_preferences(
            &grid,
            &fields,
            0,
            Cell::new(0, 1),
            &mut ChaCha8Rng::seed_from_u64(seed),
            |_| false,
        );
        random_right_first += usize::from(random[2] == Action::Right);
    }
    assert!(
        random_right_first > 0,
        "random ties never put right first: the test shows nothing"
    );
    // A whole episode with free ties: solved without a collision, and seeded.
    let (grid, instance) = fixture(32);
    let run = |seed| {
        let mut policy = Pibt::new(&grid, instance.goals(), seed).unwrap().with_ties(Ties::Free);
        run_episode(&grid, &instance, &mut policy, EVALUATION_STEP_LIMIT, true).unwrap()
    };
    let (a, b) = (run(3), run(3));
    assert!(a.metrics.success, "AR {}", a.metrics.arrival_rate);
    assert_eq!(a.metrics.attempted_collisions, 0);
    assert_eq!(a.steps, b.steps, "the same seed gives the same episode");
    assert_ne!(
        a.steps,
        pibt_episode(&grid, &instance, 3).steps,
        "free ties changed nothing"
    );
}

#[test]
fn start_distances_order_equal_priorities_and_keep_the_episode_collision_free() {
    use Action::{Down, Left, Right, Up, Wait};
    // A corridor: agent 0 is one step from its goal, agent 1 two steps from its own, coming the
    // other way; both want the middle cell. By index agent 0 takes it, by start distance agent 1.
    let grid = grid_from(&["..."]);
    let goals = [Cell::new(0, 1), Cell::new(0, 0)];
    let positions = [Cell::new(0, 0), Cell::new(0, 2)];
    let first_step = |tie_break| {
        let mut shield = PibtShield::new(2, grid.cell_count()).with_tie_break(tie_break);
        shield
            .preferences_mut()
            .copy_from_slice(&[[Right, Wait, Left, Up, Down], [Left, Wait, Right, Up, Down]]);
        let mut actions = [Wait; 2];
        shield.step(&grid, &positions, &goals, &mut actions).unwrap();
        (actions, shield.priorities().to_vec())
    };
    assert_eq!(
        first_step(PriorityTieBreak::Index),
        ([Right, Wait], vec![0, PRIORITY_STEP])
    );
    assert_eq!(
        first_step(PriorityTieBreak::StartDistance),
        ([Wait, Left], vec![PRIORITY_STEP + 1, PRIORITY_STEP + 2])
    );

    // A whole episode: solved without a collision, seeded, and every agent ends with its start
    // distance as its priority (on its goal, only the tie-break is left).
    let (grid, instance) = fixture(32);
    let run = |seed| {
        let mut policy = Pibt::new(&grid, instance.goals(), seed)
            .unwrap()
            .with_tie_break(PriorityTieBreak::StartDistance);
        let episode = run_episode(&grid, &instance, &mut policy, EVALUATION_STEP_LIMIT, true).unwrap();
        (episode, policy.priorities().to_vec())
    };
    let ((a, priorities), (b, _)) = (run(3), run(3));
    assert!(a.metrics.success, "AR {}", a.metrics.arrival_rate);
    assert_eq!(a.metrics.attempted_collisions, 0);
    assert_eq!(a.steps, b.steps, "the same seed gives the same episode");
    let starts = GoalFields::new(&grid, instance.goals())
        .unwrap()
        .path_lengths(&grid, instance.starts());
    assert_eq!(priorities, starts.into_iter().map(u32::from).collect::<Vec<_>>());
    assert_ne!(
        a.steps,
        pibt_episode(&grid, &instance, 3).steps,
        "the start distances changed nothing"
    );
}

#[test]
fn a_team_of_another_size_is_refused() {
    let (grid, instance) = fixture(4);
    let mut policy = Pibt::new(&grid, &instance.goals()[..3], 0).unwrap();
    let sim = Simulator::new(grid, &instance, Default::default()).unwrap();
    let mut actions = [Action::Wait; 4];
    assert!(matches!(
        policy.act(&sim, &mut actions),
        Err(PolicyError::TeamSize {
            policy: 3,
            agents: 4,
            actions: 4
        })
    ));
}
