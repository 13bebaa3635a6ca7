//! The per-robot decision API: memory budget, the collision veto, action choice and errors.

mod common;

use alpha_core::blob::Blob;
use alpha_core::capacity::MAX_HIDDEN;
use alpha_core::net_config::NetConfig;
use alpha_core::network::{LstmState, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::nn::encoder::FullLayerScratch;
use alpha_core::robot::{ActionChoice, Fallback, Robot, RobotBuffers, RobotConfig, Unstick, veto};
use alpha_core::shield::ranked_actions;
use alpha_core::{
    Action, Blocked, Cell, CellSlot, Error, FirmwareGrid, HostGrid, Intent, MapGraph, Outcome, Ties, intent,
    resolve_joint_move,
};
use common::{field, random_blob};
use proptest::prelude::*;

#[test]
fn one_robot_fits_128_kib_on_a_64_by_64_map() {
    let robot = size_of::<Robot<'static, 64>>();
    let buffers = 3 * 2 * 64 * 64;
    let map = size_of::<FirmwareGrid>() + size_of::<MapGraph>();
    let total = robot + buffers + map;
    println!(
        "Robot<64> {robot} B + buffers {buffers} B + map {map} B = {total} B ({:.1} KiB)",
        total as f64 / 1024.0
    );
    assert!(total <= 128 * 1024, "{total} B");
}

fn record(agent: u16, cell: Cell, next: Cell) -> Intent {
    Intent {
        next,
        ..Intent::resting(agent, cell)
    }
}

#[test]
fn veto_blocks_occupied_and_announced_cells() {
    let me = Cell::new(5, 5);
    let right = Cell::new(5, 6);
    // Occupied by a sensed agent; a swap targets an occupied cell too.
    assert!(veto(me, Action::Right, 3, &[(right, Cell::new(0, 0))], &[]));
    // Occupied according to a record only.
    assert!(veto(me, Action::Right, 3, &[], &[record(9, right, Cell::new(5, 7))]));
    // A lower id next to the target may take it, whatever it announces: vetoed. A higher id
    // next to it: not (the lower id has the right of way).
    let beside = Cell::new(4, 6);
    assert!(veto(me, Action::Right, 3, &[], &[record(1, beside, right)]));
    assert!(veto(me, Action::Right, 3, &[], &[record(1, beside, Cell::new(3, 6))]));
    assert!(!veto(me, Action::Right, 3, &[], &[record(7, beside, right)]));
    // An agent next to the target that the robot senses but has no record of: vetoed; with its
    // record (a higher id): not.
    let sensed = [(beside, Cell::new(0, 0))];
    assert!(veto(me, Action::Right, 3, &sensed, &[]));
    assert!(!veto(me, Action::Right, 3, &sensed, &[record(7, beside, beside)]));
    // The robot's own record and waits are never vetoed; a free target with no one beside it is
    // not; robots two cells from the target do not matter.
    assert!(!veto(me, Action::Right, 3, &[], &[record(3, right, right)]));
    assert!(!veto(me, Action::Wait, 3, &[(me, me)], &[record(1, me, me)]));
    assert!(!veto(
        me,
        Action::Left,
        3,
        &[(right, right)],
        &[record(1, beside, right)]
    ));
}

proptest! {
    /// Whatever the robots propose, the moves their checkers let through never make the
    /// simulator's resolver stop a robot because of another: no two enter one cell, none enters
    /// a cell another stands on or leaves.
    #[test]
    fn vetoed_moves_never_collide(
        blocked in proptest::collection::vec(any::<bool>(), 64),
        picks in proptest::collection::vec((0usize..64, 0usize..5), 1..40),
    ) {
        let mut grid = HostGrid::new(8, 8).unwrap();
        for (i, b) in blocked.iter().enumerate() {
            let cell = grid.cell(i).unwrap();
            grid.set_blocked(cell, *b && i % 3 == 0).unwrap();
        }
        let mut positions: Vec<Cell> = Vec::new();
        let mut proposed = Vec::new();
        for (i, action) in &picks {
            let cell = grid.cell(*i).unwrap();
            if grid.is_free(cell) && !positions.contains(&cell) {
                positions.push(cell);
                proposed.push(Action::ALL[*action]);
            }
        }
        let records: Vec<Intent> = positions
            .iter()
            .enumerate()
            .map(|(id, c)| record(id as u16, *c, *c))
            .collect();
        let actions: Vec<Action> = positions
            .iter()
            .zip(&proposed)
            .enumerate()
            .map(|(id, (cell, action))| {
                let sensed: Vec<(Cell, Cell)> = positions
                    .iter()
                    .filter(|c| *c != cell && c.row.abs_diff(cell.row) <= 4 && c.col.abs_diff(cell.col) <= 4)
                    .map(|c| (*c, *c))
                    .collect();
                if veto(*cell, *action, id as u16, &sensed, &records) { Action::Wait } else { *action }
            })
            .collect();
        let n = positions.len();
        let mut scratch = vec![CellSlot::EMPTY; grid.cell_count()];
        let (mut next, mut outcomes) = (vec![Cell::new(0, 0); n], vec![Outcome::Waited; n]);
        resolve_joint_move(&grid, &positions, &positions, &actions, &mut scratch, &mut next, &mut outcomes).unwrap();
        prop_assert!(
            outcomes.iter().all(|o| *o != Outcome::Blocked(Blocked::Agent)),
            "{positions:?} {actions:?} {outcomes:?}"
        );
    }
}

struct Map {
    grid: HostGrid,
    nodes: Vec<Cell>,
}

/// A 12 × 12 open room with a pillar and a few skeleton-like nodes.
fn map() -> Map {
    let mut grid = HostGrid::new(12, 12).unwrap();
    for r in 4..7 {
        grid.set_blocked(Cell::new(r, 5), true).unwrap();
    }
    Map {
        grid,
        nodes: vec![
            Cell::new(1, 1),
            Cell::new(10, 10),
            Cell::new(1, 10),
            Cell::new(10, 1),
            Cell::new(5, 8),
        ],
    }
}

/// The per-cell buffers of one robot, owned by the test.
struct Buffers([Vec<u16>; 3]);

impl Buffers {
    fn new(cells: usize) -> Buffers {
        Buffers([vec![0; cells], vec![0; cells], vec![0; cells]])
    }

    fn get(&mut self) -> RobotBuffers<'_> {
        let [g, a, q] = &mut self.0;
        RobotBuffers {
            goal_field: g,
            agent_field: a,
            queue: q,
            full_layers: None,
        }
    }
}

#[test]
fn a_robot_walks_with_valid_unvetoed_actions_and_broadcasts_its_intent() {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 5, Precision::Int8);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let mut owned = Buffers::new(m.grid.cell_count());
    let goal = Cell::new(10, 10);
    let config = RobotConfig {
        id: 4,
        ..RobotConfig::default()
    };
    let mut robot = Robot::new(&m.grid, &m.nodes, &net, goal, config, owned.get()).unwrap();
    let neighbour = Cell::new(2, 3);
    let mut position = Cell::new(2, 2);
    let mut previous: Option<Cell> = None;
    for _ in 0..20 {
        let broadcast = robot.intent(position).unwrap();
        let other = record(1, neighbour, Cell::new(3, 3));
        let d = robot
            .step(position, &[(neighbour, Cell::new(0, 0))], &[other, broadcast])
            .unwrap();
        assert_eq!(d.intent, broadcast);
        assert_eq!(d.vetoed, d.action != d.proposed);
        if let Some(target) = d.action.apply(position).filter(|_| d.action != Action::Wait) {
            assert!(m.grid.is_free(target), "a move onto an obstacle or off the map");
            assert_ne!(target, neighbour, "a move into the neighbour");
            assert_ne!(target, Cell::new(3, 3), "a move into the lower id's announced cell");
            assert_ne!(Some(target), previous, "an immediate back-step");
            previous = Some(position);
            position = target;
        } else {
            previous = None;
        }
    }
}

#[test]
fn sampled_choice_is_seeded() {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 8, Precision::Int8);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let run = |seed: u64| -> (Vec<Action>, Vec<Action>) {
        let mut owned = Buffers::new(m.grid.cell_count());
        let config = RobotConfig {
            choice: ActionChoice::sampled(seed),
            ..RobotConfig::default()
        };
        let mut robot = Robot::new(&m.grid, &m.nodes, &net, Cell::new(0, 11), config, owned.get()).unwrap();
        let position = Cell::new(6, 2);
        let episode = |robot: &mut Robot<'_, 1024>| -> Vec<Action> {
            (0..40)
                .map(|_| robot.step(position, &[], &[]).unwrap().proposed)
                .collect()
        };
        let first = episode(&mut robot);
        robot.reset();
        (first, episode(&mut robot))
    };
    let (first, after_reset) = run(1);
    assert_eq!(first, run(1).0);
    assert_eq!(after_reset, first, "a reset robot repeats the episode of a new one");
    assert_ne!(first, run(2).0, "two seeds gave 40 identical draws");
}

#[test]
fn a_low_temperature_draws_the_greedy_action_and_a_bad_one_is_refused() {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 8, Precision::Int8);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let episode = |choice: ActionChoice| -> Vec<Action> {
        let mut owned = Buffers::new(m.grid.cell_count());
        let config = RobotConfig {
            choice,
            ..RobotConfig::default()
        };
        let mut robot = Robot::new(&m.grid, &m.nodes, &net, Cell::new(0, 11), config, owned.get()).unwrap();
        (0..40)
            .map(|_| robot.step(Cell::new(6, 2), &[], &[]).unwrap().proposed)
            .collect()
    };
    let greedy = episode(ActionChoice::Greedy);
    let cold = |seed| ActionChoice::Sampled {
        seed,
        temperature: 1e-4,
    };
    assert_eq!(episode(cold(3)), greedy, "temperature 1e-4 left the greedy action");
    assert_eq!(episode(cold(4)), greedy, "temperature 1e-4 left the greedy action");
    let hot = |seed| ActionChoice::Sampled { seed, temperature: 1e3 };
    assert_ne!(
        episode(hot(3)),
        greedy,
        "temperature 1e3 drew the greedy action 40 times"
    );
    for temperature in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let mut owned = Buffers::new(m.grid.cell_count());
        let config = RobotConfig {
            choice: ActionChoice::Sampled { seed: 1, temperature },
            ..RobotConfig::default()
        };
        let made = Robot::new(&m.grid, &m.nodes, &net, Cell::new(0, 11), config, owned.get());
        assert!(
            matches!(made, Err(Error::InvalidConfig(_))),
            "temperature {temperature}"
        );
    }
}

#[test]
fn construction_errors_are_typed() {
    let m = map();
    let cells = m.grid.cell_count();
    let f32_bytes = random_blob(&NetConfig::default(), 5, Precision::F32);
    let blob = Blob::read(&f32_bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let mut owned = Buffers::new(cells);
    let b = owned.get();
    let int8 = RobotConfig::default();
    assert!(matches!(
        Robot::new(&m.grid, &m.nodes, &net, Cell::new(0, 0), int8, b),
        Err(Error::NotQuantized(_))
    ));
    let mut owned = Buffers::new(cells);
    owned.0[1].pop();
    let b = owned.get();
    let f32 = RobotConfig {
        precision: Precision::F32,
        ..RobotConfig::default()
    };
    assert!(matches!(
        Robot::new(&m.grid, &m.nodes, &net, Cell::new(0, 0), f32, b),
        Err(Error::BufferTooSmall { .. })
    ));
    let mut owned = Buffers::new(cells);
    let b = owned.get();
    assert!(
        Robot::new(&m.grid, &m.nodes, &net, Cell::new(5, 5), f32, b).is_err(),
        "goal on the pillar"
    );
    // The intent helper agrees with the crate's intent function.
    let mut owned = Buffers::new(cells);
    let b = owned.get();
    let robot = Robot::new(&m.grid, &m.nodes, &net, Cell::new(11, 11), f32, b).unwrap();
    let field = field(&m.grid, Cell::new(11, 11));
    assert_eq!(
        robot.intent(Cell::new(0, 0)).unwrap(),
        intent(&m.grid, &field, 0, Cell::new(0, 0), 10).unwrap()
    );
}

#[test]
fn a_two_layer_network_needs_the_full_layer_buffer() {
    let m = map();
    let cells = m.grid.cell_count();
    let config = NetConfig {
        encoder_layers: 2,
        ..NetConfig::default()
    };
    let bytes = random_blob(&config, 6, Precision::Int8);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let mut owned = Buffers::new(cells);
    let b = owned.get();
    let goal = Cell::new(11, 11);
    assert!(matches!(
        Robot::new(&m.grid, &m.nodes, &net, goal, RobotConfig::default(), b),
        Err(Error::InvalidConfig(_))
    ));
    let mut owned = Buffers::new(cells);
    let mut full = Box::new(FullLayerScratch::new());
    let b = RobotBuffers {
        full_layers: Some(&mut full),
        ..owned.get()
    };
    let mut robot = Robot::new(&m.grid, &m.nodes, &net, goal, RobotConfig::default(), b).unwrap();
    let d = robot.step(Cell::new(0, 0), &[], &[]).unwrap();
    assert!(d.output.logits.iter().all(|l| l.is_finite()));
}

#[test]
fn step_with_returns_the_input_and_forces_the_action() {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 5, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let goal = Cell::new(10, 10);
    let config = RobotConfig {
        precision: Precision::F32,
        ..RobotConfig::default()
    };
    let (mut free_owned, mut forced_owned) = (Buffers::new(m.grid.cell_count()), Buffers::new(m.grid.cell_count()));
    let mut free = Robot::new(&m.grid, &m.nodes, &net, goal, config, free_owned.get()).unwrap();
    let mut forced = Robot::new(&m.grid, &m.nodes, &net, goal, config, forced_owned.get()).unwrap();
    let position = Cell::new(2, 2);
    let plain = free.step(position, &[], &[]).unwrap();
    // Teacher forcing: the same decision, with the forced action executed and remembered.
    let (d, input) = forced.step_with(position, &[], &[], Some(Action::Down)).unwrap();
    assert_eq!(d.proposed, plain.proposed);
    assert_eq!(d.output, plain.output);
    assert_eq!((d.action, d.vetoed), (Action::Down, false));
    assert_eq!(free.lstm_state(), forced.lstm_state());
    // The input is the one the network ran on: its forward from a zero state gives the output.
    let mut state = LstmState::default();
    let out = net
        .forward(Precision::F32, &input, &mut state, &mut Workspace::default())
        .unwrap();
    assert_eq!(out, d.output);
    assert_eq!(&state, forced.lstm_state());
    // The next step sees the forced action as the previous action (the goal vector's last entry).
    let next = Cell::new(3, 2);
    let (_, after) = forced.step_with(next, &[], &[], None).unwrap();
    assert_eq!(after.vector[3], Action::Down.index() as f32 / 4.0);
}

#[test]
fn lstm_state_is_built_from_given_values() {
    let state = LstmState::new(&[1.0, 2.0], &[3.0, 4.0]).unwrap();
    assert_eq!(&state.hidden()[..3], &[1.0, 2.0, 0.0]);
    assert_eq!(&state.cell()[..3], &[3.0, 4.0, 0.0]);
    assert_eq!(LstmState::new(&[], &[]).unwrap(), LstmState::default());
    assert!(matches!(LstmState::new(&[1.0], &[]), Err(Error::ShapeMismatch { .. })));
    let long = vec![0.0; MAX_HIDDEN + 1];
    assert!(matches!(
        LstmState::new(&long, &long),
        Err(Error::CapacityExceeded { .. })
    ));
}

#[test]
fn set_executed_is_the_previous_action_of_the_next_step() {
    // Three identical robots take one step at (2, 2). One is told it executed its own decision
    // (no change), one that it executed another action (as a shield may decide): only that one's
    // next outputs differ, since its previous-action feature differs.
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 5, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let config = RobotConfig {
        precision: Precision::F32,
        collision_checker: false,
        ..RobotConfig::default()
    };
    let mut owned: Vec<Buffers> = (0..3).map(|_| Buffers::new(m.grid.cell_count())).collect();
    let mut robots: Vec<_> = owned
        .iter_mut()
        .map(|b| Robot::new(&m.grid, &m.nodes, &net, Cell::new(10, 10), config, b.get()).unwrap())
        .collect();
    let here = Cell::new(2, 2);
    let first: Vec<_> = robots.iter_mut().map(|r| r.step(here, &[], &[]).unwrap()).collect();
    assert_eq!(first[0], first[1]);
    let decided = first[0].action;
    assert_eq!(first[0].valid, alpha_core::valid_actions(&m.grid, here, None).unwrap());
    let other = Action::ALL.into_iter().find(|a| *a != decided).unwrap();
    robots[1].set_executed(decided);
    robots[2].set_executed(other);
    let next: Vec<_> = robots.iter_mut().map(|r| r.step(here, &[], &[]).unwrap()).collect();
    assert_eq!(next[0].output.logits, next[1].output.logits);
    assert_ne!(next[0].output.logits, next[2].output.logits);
}

#[test]
fn a_robot_out_of_patience_ranks_by_distance_until_it_reaches_its_goal() {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 9, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let goal = Cell::new(10, 10);
    let goal_field = field(&m.grid, goal);
    let distance = |c: Cell| goal_field[m.grid.index(c).unwrap()];
    for patience in [0u16, 1, 3] {
        let mut owned = Buffers::new(m.grid.cell_count());
        let config = RobotConfig {
            precision: Precision::F32,
            patience,
            ..RobotConfig::default()
        };
        let mut robot = Robot::new(&m.grid, &m.nodes, &net, goal, config, owned.get()).unwrap();
        // Held in place (as a shield that keeps it waiting would), then let go one cell on.
        let stand = Cell::new(2, 2);
        for step in 0..6u16 {
            let d = robot.step(stand, &[], &[]).unwrap();
            assert_eq!(d.proposed, d.preferences[0]);
            let out_of_patience = patience > 0 && step >= patience;
            assert_eq!(d.impatient, out_of_patience, "patience {patience}, step {step}");
            if out_of_patience {
                let reached: Vec<u16> = d
                    .preferences
                    .iter()
                    .filter(|a| d.valid.is_valid(**a))
                    .map(|a| distance(a.apply(stand).unwrap()))
                    .collect();
                assert!(reached.windows(2).all(|w| w[0] <= w[1]), "{:?}", d.preferences);
                assert!(reached[0] < distance(stand), "the first choice steps toward the goal");
                let valid = d.preferences.iter().filter(|a| d.valid.is_valid(**a)).count();
                assert!(d.preferences[valid..].iter().all(|a| !d.valid.is_valid(*a)));
            } else {
                assert_eq!(d.preferences, ranked_actions(d.proposed, &d.output.logits, d.valid));
            }
        }
        let d = robot.step(Cell::new(3, 2), &[], &[]).unwrap();
        assert_eq!(
            d.impatient,
            patience > 0,
            "a robot that moved on is still out of patience"
        );
        assert!(
            !robot.step(goal, &[], &[]).unwrap().impatient,
            "on its goal it has its patience back"
        );
        assert!(!robot.step(Cell::new(10, 9), &[], &[]).unwrap().impatient);
    }
}

#[test]
fn a_robot_resting_on_its_goal_keeps_its_patience() {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 9, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let goal = Cell::new(10, 10);
    let mut owned = Buffers::new(m.grid.cell_count());
    let config = RobotConfig {
        precision: Precision::F32,
        patience: 1,
        ..RobotConfig::default()
    };
    let mut robot = Robot::new(&m.grid, &m.nodes, &net, goal, config, owned.get()).unwrap();
    for _ in 0..4 {
        assert!(!robot.step(goal, &[], &[]).unwrap().impatient);
    }
}

#[test]
fn a_distance_fallback_keeps_the_policy_choice_first_and_ranks_the_rest_by_distance() {
    // Two greedy robots on one network walk the same cells, one ranking its fallbacks by the
    // policy and one by distance: the same first choice, and after it the valid actions by
    // non-decreasing goal distance, the invalid ones last.
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 11, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let goal = Cell::new(10, 10);
    let goal_field = field(&m.grid, goal);
    let distance = |c: Cell| goal_field[m.grid.index(c).unwrap()];
    let (mut a, mut b) = (Buffers::new(m.grid.cell_count()), Buffers::new(m.grid.cell_count()));
    let config = RobotConfig {
        precision: Precision::F32,
        ..RobotConfig::default()
    };
    let distance_config = RobotConfig {
        fallback: Fallback::Distance,
        ..config
    };
    let mut by_policy = Robot::new(&m.grid, &m.nodes, &net, goal, config, a.get()).unwrap();
    let mut by_distance = Robot::new(&m.grid, &m.nodes, &net, goal, distance_config, b.get()).unwrap();
    let mut differ = 0;
    for cell in [(2, 2), (2, 3), (3, 3), (3, 4), (7, 4), (8, 8), (1, 0), (0, 11)] {
        let here = Cell::new(cell.0, cell.1);
        let p = by_policy.step(here, &[], &[]).unwrap();
        let d = by_distance.step(here, &[], &[]).unwrap();
        assert_eq!(
            p.output, d.output,
            "the fallback changes nothing upstream of the ranking"
        );
        assert_eq!(d.proposed, p.proposed);
        assert_eq!(d.preferences[0], p.proposed);
        assert_eq!(p.preferences, ranked_actions(p.proposed, &p.output.logits, p.valid));
        let valid = d.preferences.iter().filter(|a| d.valid.is_valid(**a)).count();
        let reached: Vec<u16> = d.preferences[1..valid]
            .iter()
            .map(|a| distance(a.apply(here).unwrap()))
            .collect();
        assert!(
            reached.windows(2).all(|w| w[0] <= w[1]),
            "{here:?}: {:?}",
            d.preferences
        );
        assert!(d.preferences[valid..].iter().all(|a| !d.valid.is_valid(*a)));
        let mut sorted = d.preferences;
        sorted.sort_by_key(|a| a.index());
        assert_eq!(sorted, Action::ALL, "every action once");
        differ += usize::from(d.preferences != p.preferences);
    }
    assert!(differ > 0, "the two rankings never differed: the test shows nothing");
}

#[test]
fn free_ties_rank_a_free_cell_before_an_occupied_one_of_equal_distance() {
    // On (1, 1) with its goal at (10, 10), down and right bring a robot equally close; another
    // robot stands below. Ranking by distance every step (confidence 1), robots of different ids
    // (different tie draws) with random ties put down first now and then, with free ties never,
    // and down still comes before every move away from the goal. With nobody sensed, free ties
    // rank as random ones (the same draws).
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 13, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let (here, goal) = (Cell::new(1, 1), Cell::new(10, 10));
    let below = [(Cell::new(2, 1), Cell::new(0, 0))];
    let first_of = |id: u16, ties: Ties, sensed: &[(Cell, Cell)]| {
        let config = RobotConfig {
            id,
            precision: Precision::F32,
            confidence: 1.0,
            ties,
            ..RobotConfig::default()
        };
        let mut owned = Buffers::new(m.grid.cell_count());
        let mut robot = Robot::new(&m.grid, &m.nodes, &net, goal, config, owned.get()).unwrap();
        let decision = robot.step(here, sensed, &[]).unwrap();
        assert!(decision.deferred, "confidence 1 ranks by distance");
        decision.preferences
    };
    let mut random_down_first = 0;
    for id in 0..32 {
        let random = first_of(id, Ties::Random, &below);
        let free = first_of(id, Ties::Free, &below);
        random_down_first += usize::from(random[0] == Action::Down);
        assert_eq!(free[..2], [Action::Right, Action::Down], "robot {id}: {free:?}");
        assert_eq!(free[2], random[2], "robot {id}: the rest keeps its order");
        assert_eq!(
            first_of(id, Ties::Free, &[]),
            first_of(id, Ties::Random, &[]),
            "robot {id}"
        );
    }
    assert!(
        random_down_first > 0 && random_down_first < 32,
        "random ties put down first {random_down_first} times in 32: the test shows nothing"
    );
}

/// The probability of `action` in the softmax of the valid actions' logits, in f64.
fn choice_probability(action: Action, logits: &[f32; 5], valid: alpha_core::ValidActions) -> f64 {
    let valid_logits = Action::ALL
        .iter()
        .filter(|a| valid.is_valid(**a))
        .map(|a| f64::from(logits[a.index()]));
    let total: f64 = valid_logits
        .map(|l| (l - f64::from(logits[action.index()])).exp())
        .sum();
    1.0 / total
}

#[test]
fn a_robot_unsure_of_its_choice_ranks_by_distance_that_step() {
    // The threshold is the median probability a robot without one gives its greedy choices on
    // a walk, so that both cases occur: below it the robot ranks as plain PIBT (its first choice
    // steps toward the goal), at or above it the policy's ranking stands.
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 9, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let goal = Cell::new(10, 10);
    let goal_field = field(&m.grid, goal);
    let distance = |c: Cell| goal_field[m.grid.index(c).unwrap()];
    let walk: Vec<Cell> = (0..10)
        .map(|i| Cell::new(i, 2))
        .chain((3..10).map(|c| Cell::new(9, c)))
        .collect();
    let config = RobotConfig {
        precision: Precision::F32,
        ..RobotConfig::default()
    };
    let mut owned = Buffers::new(m.grid.cell_count());
    let mut sure = Robot::new(&m.grid, &m.nodes, &net, goal, config, owned.get()).unwrap();
    let mut seen: Vec<f64> = walk
        .iter()
        .map(|here| {
            let d = sure.step(*here, &[], &[]).unwrap();
            assert!(!d.deferred, "confidence 0 never defers");
            choice_probability(d.proposed, &d.output.logits, d.valid)
        })
        .collect();
    seen.sort_by(f64::total_cmp);
    let threshold = seen[seen.len() / 2] as f32;
    let mut owned = Buffers::new(m.grid.cell_count());
    let unsure_config = RobotConfig {
        confidence: threshold,
        ..config
    };
    let mut unsure = Robot::new(&m.grid, &m.nodes, &net, goal, unsure_config, owned.get()).unwrap();
    let (mut deferred, mut led) = (0, 0);
    for here in &walk {
        let d = unsure.step(*here, &[], &[]).unwrap();
        let valid = d.preferences.iter().filter(|a| d.valid.is_valid(**a)).count();
        let greedy = greedy_choice(&d);
        let p = choice_probability(greedy, &d.output.logits, d.valid);
        if (p - f64::from(threshold)).abs() > 1e-5 {
            assert_eq!(
                d.deferred,
                p < f64::from(threshold),
                "{here:?}: p {p}, threshold {threshold}"
            );
        }
        if d.deferred {
            deferred += 1;
            let reached: Vec<u16> = d.preferences[..valid]
                .iter()
                .map(|a| distance(a.apply(*here).unwrap()))
                .collect();
            assert!(
                reached.windows(2).all(|w| w[0] <= w[1]),
                "{here:?}: {:?}",
                d.preferences
            );
            assert!(
                reached[0] < distance(*here),
                "{here:?}: the first choice steps toward the goal"
            );
        } else {
            led += 1;
            assert_eq!(d.proposed, greedy);
            assert_eq!(d.preferences, ranked_actions(greedy, &d.output.logits, d.valid));
        }
    }
    assert!(
        deferred > 0 && led > 0,
        "deferred {deferred}, led {led}: the test shows nothing"
    );
}

#[test]
fn a_confidence_outside_zero_to_one_is_refused() {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 9, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    for confidence in [-0.1, 1.5, f32::NAN] {
        let mut owned = Buffers::new(m.grid.cell_count());
        let config = RobotConfig {
            precision: Precision::F32,
            confidence,
            ..RobotConfig::default()
        };
        assert!(
            matches!(
                Robot::new(&m.grid, &m.nodes, &net, Cell::new(10, 10), config, owned.get()),
                Err(Error::InvalidConfig(_))
            ),
            "confidence {confidence}"
        );
    }
}

/// The valid action with the highest logit, the lowest index on a tie: the greedy choice.
fn greedy_choice(d: &alpha_core::robot::Decision) -> Action {
    Action::ALL
        .iter()
        .filter(|a| d.valid.is_valid(**a))
        .max_by(|a, b| {
            d.output.logits[a.index()]
                .total_cmp(&d.output.logits[b.index()])
                .then(b.index().cmp(&a.index()))
        })
        .copied()
        .unwrap()
}

/// The proposals of a greedy robot with `unstick` told to stand on `here` for `steps` steps,
/// each with the greedy choice, checking that a decision is flagged drawn exactly from step
/// `unstick.after` on, off the goal.
fn proposals_standing_still(here: Cell, goal: Cell, unstick: Unstick, steps: usize) -> Vec<(Action, Action)> {
    decisions_along(&vec![here; steps], goal, unstick)
        .into_iter()
        .enumerate()
        .map(|(step, (drawn, proposed, greedy))| {
            let drawing = unstick.after > 0 && step >= usize::from(unstick.after) && here != goal;
            assert_eq!(drawn, drawing, "step {step}");
            (proposed, greedy)
        })
        .collect()
}

#[test]
fn a_greedy_robot_standing_still_draws_at_the_unstick_temperature_from_the_kth_step() {
    // Told to stand on one cell off its goal, the robot's still count is 0 at the first step
    // and k at step k + 1: it proposes the greedy choice up to step k, then draws.
    let unstick = Unstick {
        after: 3,
        temperature: 50.0,
        stalled: 0,
    };
    let (here, goal) = (Cell::new(5, 2), Cell::new(10, 10));
    let proposals = proposals_standing_still(here, goal, unstick, 60);
    for (step, (proposed, greedy)) in proposals.iter().take(3).enumerate() {
        assert_eq!(proposed, greedy, "step {step}: still below 3, greedy");
    }
    let drawn: Vec<Action> = proposals[3..].iter().map(|(p, _)| *p).collect();
    let off_greedy = proposals[3..].iter().filter(|(p, g)| p != g).count();
    let distinct = Action::ALL.iter().filter(|a| drawn.contains(a)).count();
    assert!(
        off_greedy > 10 && distinct >= 3,
        "{off_greedy} of 57 draws off the greedy choice, {distinct} distinct actions"
    );
    assert_eq!(
        proposals,
        proposals_standing_still(here, goal, unstick, 60),
        "the same settings draw the same actions"
    );
    let off = proposals_standing_still(here, goal, Unstick::OFF, 60);
    assert!(off.iter().all(|(p, g)| p == g), "off: always greedy");
}

#[test]
fn a_robot_resting_on_its_goal_never_draws() {
    let unstick = Unstick {
        after: 1,
        temperature: 50.0,
        stalled: 1,
    };
    let goal = Cell::new(5, 2);
    let proposals = proposals_standing_still(goal, goal, unstick, 40);
    assert!(proposals.iter().all(|(p, g)| p == g), "{proposals:?}");
}

#[test]
fn an_unstick_temperature_that_is_not_positive_and_finite_is_refused() {
    let config = |after, temperature, stalled| RobotConfig {
        unstick: Unstick {
            after,
            temperature,
            stalled,
        },
        ..RobotConfig::default()
    };
    for temperature in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        // Standing still for 2 steps, and 8 steps without progress alone.
        for (after, stalled) in [(2, 0), (0, 8)] {
            assert!(
                matches!(
                    config(after, temperature, stalled).check(),
                    Err(Error::InvalidConfig(_))
                ),
                "temperature {temperature}, after {after}, stalled {stalled}"
            );
        }
    }
    assert!(
        config(0, f32::NAN, 0).check().is_ok(),
        "a temperature that is never used is not checked"
    );
}

/// The decisions of a robot bound for `goal` that is told it stands on `cells`, one a step,
/// with a random network and no other robot, and each one's greedy choice.
fn decisions_along(cells: &[Cell], goal: Cell, unstick: Unstick) -> Vec<(bool, Action, Action)> {
    let m = map();
    let bytes = random_blob(&NetConfig::default(), 9, Precision::F32);
    let blob = Blob::read(&bytes).unwrap();
    let net = Network::new(&blob).unwrap();
    let config = RobotConfig {
        precision: Precision::F32,
        collision_checker: false,
        unstick,
        ..RobotConfig::default()
    };
    let mut owned = Buffers::new(m.grid.cell_count());
    let mut robot = Robot::new(&m.grid, &m.nodes, &net, goal, config, owned.get()).unwrap();
    cells
        .iter()
        .map(|cell| {
            let d = robot.step(*cell, &[], &[]).unwrap();
            (d.drawn, d.proposed, greedy_choice(&d))
        })
        .collect()
}

#[test]
fn a_robot_going_back_and_forth_without_progress_draws_from_the_mth_step() {
    // Two cells side by side, far from the goal, one a step: the robot never stands still, so
    // the stand-still count never draws; it comes no closer after its first two steps, so from
    // step 2 its count without progress is at least step − 1, and at M = 4 it draws from step 5
    // on at the latest, and never before step 4.
    let goal = Cell::new(10, 10);
    let cells: Vec<Cell> = (0..40).map(|i| Cell::new(1, 1 + (i % 2))).collect();
    let unstick = Unstick {
        after: 1,
        temperature: 50.0,
        stalled: 4,
    };
    let decisions = decisions_along(&cells, goal, unstick);
    assert!(
        decisions[..4].iter().all(|(drawn, p, g)| !drawn && p == g),
        "{decisions:?}"
    );
    assert!(decisions[5..].iter().all(|(drawn, ..)| *drawn), "{decisions:?}");
    let off_greedy = decisions[5..].iter().filter(|(_, p, g)| p != g).count();
    assert!(off_greedy > 10, "{off_greedy} of 35 draws off the greedy choice");

    let standing_only = Unstick { stalled: 0, ..unstick };
    let never = decisions_along(&cells, goal, standing_only);
    assert!(
        never.iter().all(|(drawn, p, g)| !drawn && p == g),
        "it never stood still"
    );
}

#[test]
fn a_robot_that_keeps_coming_closer_or_rests_on_its_goal_never_draws_without_progress() {
    // Along row 1 toward its goal, then resting on it: every step off the goal is a new
    // smallest distance, and on the goal nothing draws.
    let goal = Cell::new(1, 10);
    let cells: Vec<Cell> = (1..=10).map(|c| Cell::new(1, c)).chain([goal; 20]).collect();
    let unstick = Unstick {
        after: 1,
        temperature: 50.0,
        stalled: 1,
    };
    let decisions = decisions_along(&cells, goal, unstick);
    assert!(decisions.iter().all(|(drawn, ..)| !drawn), "{decisions:?}");
}
