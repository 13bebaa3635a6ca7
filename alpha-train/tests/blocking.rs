//! The blocking detector on hand-drawn cases, against a brute-force reference on random teams,
//! and its reward term in the simulator.

use std::collections::VecDeque;

use alpha_core::{Action, Cell, HostGrid, Outcome};
use alpha_train::blocking::{BlockingDetector, BlockingError, DEFAULT_TAU, blocked_by, blocking_counts, in_fov};
use alpha_train::instance::Instance;
use alpha_train::sim::{Rewards, Simulator};

mod common;
use common::grid_from;

/// Plain BFS path length from `from` to `to` avoiding obstacles and the cells in `agents`.
fn path_length(grid: &HostGrid, agents: &[Cell], from: Cell, to: Cell) -> Option<usize> {
    if from == to {
        return Some(0);
    }
    if agents.contains(&to) {
        return None;
    }
    let mut dist = vec![usize::MAX; grid.cell_count()];
    dist[grid.index(from).unwrap()] = 0;
    let mut queue = VecDeque::from([from]);
    while let Some(c) = queue.pop_front() {
        let d = dist[grid.index(c).unwrap()];
        for n in grid.free_neighbours(c) {
            let i = grid.index(n).unwrap();
            if dist[i] == usize::MAX && !agents.contains(&n) {
                dist[i] = d + 1;
                if n == to {
                    return Some(d + 1);
                }
                queue.push_back(n);
            }
        }
    }
    None
}

/// The rule of the paper's appendix, literally: two searches per (ego, other) pair.
fn reference(grid: &HostGrid, positions: &[Cell], goals: &[Cell], ego: usize, tau: usize) -> usize {
    (0..positions.len())
        .filter(|&j| j != ego && in_fov(positions[ego], positions[j]))
        .filter(|&j| {
            let others: Vec<Cell> = (0..positions.len()).filter(|&k| k != j).map(|k| positions[k]).collect();
            let without_ego: Vec<Cell> = (0..positions.len())
                .filter(|&k| k != j && k != ego)
                .map(|k| positions[k])
                .collect();
            let before = path_length(grid, &others, positions[j], goals[j]);
            let after = path_length(grid, &without_ego, positions[j], goals[j]);
            match (before, after) {
                (None, Some(_)) => true,
                (Some(b), Some(a)) => b > a + tau,
                _ => false,
            }
        })
        .count()
}

#[test]
fn ego_in_a_corridor_blocks_the_agent_behind_it() {
    // A one-wide corridor: agent 1 at the right wants to go to the left end, the ego stands
    // between. Before: no path; after: a path of 4.
    let grid = grid_from(&["......"]);
    let positions = [Cell::new(0, 2), Cell::new(0, 4)];
    let goals = [Cell::new(0, 5), Cell::new(0, 0)];
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, DEFAULT_TAU).unwrap(), 1);
    // Agent 1 blocks the ego just as much.
    assert_eq!(blocked_by(&grid, &positions, &goals, 1, DEFAULT_TAU).unwrap(), 1);
    assert_eq!(blocking_counts(&grid, &positions, &goals, DEFAULT_TAU).unwrap(), [1, 1]);
    // With agent 1's goal on its own side, nobody is blocked.
    let goals = [Cell::new(0, 0), Cell::new(0, 5)];
    assert_eq!(blocking_counts(&grid, &positions, &goals, DEFAULT_TAU).unwrap(), [0, 0]);
}

#[test]
fn detours_longer_than_tau_block_shorter_ones_do_not() {
    // The ego (E) plugs a door in a wall; the other agent (A) must go round the wall's end.
    //   row 0: . . . . . . . . . . . . .
    //   row 1: @ @ @ @ @ E @ @ @ @ @ @ .   (door at col 5, wall end at col 12)
    //   row 2: . . . . . A . . . . . . .
    // A at (2, 5) to its goal (0, 5): through the door 2 steps; around: from col 5 to col 12
    // and back, 7 + 2 + 7 = 16 steps. before = 16, after = 2: 16 > 2 + τ for τ < 14.
    let grid = grid_from(&[".............", "@@@@@.@@@@@@.", "............."]);
    let positions = [Cell::new(1, 5), Cell::new(2, 5)];
    let goals = [Cell::new(1, 5), Cell::new(0, 5)];
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, 10).unwrap(), 1);
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, 13).unwrap(), 1);
    assert_eq!(
        blocked_by(&grid, &positions, &goals, 0, 14).unwrap(),
        0,
        "16 > 2 + 14 fails"
    );
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, 20).unwrap(), 0);
    // A wall end close by: the detour is 2 + 2 + 2 = 6 steps, before = 6 ≤ 2 + τ.
    let grid = grid_from(&[".........", "@@@@@.@..", "........."]);
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, DEFAULT_TAU).unwrap(), 0);
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, 3).unwrap(), 1, "6 > 2 + 3");
}

#[test]
fn agents_outside_the_field_of_view_are_not_counted() {
    // The same corridor as the first case, the other agent 5 cells away: out of view.
    let grid = grid_from(&["........"]);
    let positions = [Cell::new(0, 1), Cell::new(0, 6)];
    let goals = [Cell::new(0, 7), Cell::new(0, 0)];
    assert!(!in_fov(positions[0], positions[1]));
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, DEFAULT_TAU).unwrap(), 0);
    // Four cells away: in view, blocked.
    let positions = [Cell::new(0, 2), Cell::new(0, 6)];
    assert!(in_fov(positions[0], positions[1]));
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, DEFAULT_TAU).unwrap(), 1);
    // Diagonal corner of the 9 × 9 window.
    assert!(in_fov(Cell::new(10, 10), Cell::new(6, 14)));
    assert!(!in_fov(Cell::new(10, 10), Cell::new(5, 14)));
}

#[test]
fn an_occupied_goal_is_reachable_only_when_free() {
    let grid = grid_from(&[".....", "....."]);
    // The ego sits on agent 1's goal: before none, after a path: blocked.
    let positions = [Cell::new(0, 0), Cell::new(1, 3)];
    let goals = [Cell::new(0, 4), Cell::new(0, 0)];
    assert_eq!(blocked_by(&grid, &positions, &goals, 0, DEFAULT_TAU).unwrap(), 1);
    // Agent 2 sits on agent 1's goal: only agent 2 can block agent 1; for agent 0 there is no
    // path either way.
    let positions = [Cell::new(1, 1), Cell::new(1, 3), Cell::new(0, 0)];
    let goals = [Cell::new(0, 4), Cell::new(0, 0), Cell::new(1, 0)];
    assert_eq!(
        blocking_counts(&grid, &positions, &goals, DEFAULT_TAU).unwrap(),
        [0, 0, 1]
    );
    // An agent on its own goal is never blocked.
    let positions = [Cell::new(0, 1), Cell::new(0, 0)];
    let goals = [Cell::new(0, 4), Cell::new(0, 0)];
    assert_eq!(blocking_counts(&grid, &positions, &goals, DEFAULT_TAU).unwrap(), [0, 0]);
}

#[test]
fn counts_match_the_literal_rule_on_random_crowds() {
    // Pseudo-random teams on a room map and a one-wide maze-like map; the pruned detector must
    // agree with two plain searches per pair.
    let maps = [
        alpha_train::generate::generate(alpha_train::generate::MapKind::Room, 20, 7).unwrap(),
        alpha_train::generate::generate(alpha_train::generate::MapKind::Maze, 20, 3).unwrap(),
        alpha_train::generate::generate(alpha_train::generate::MapKind::Warehouse, 24, 5).unwrap(),
    ];
    // One detector reused across maps of different sizes, and a fresh one per τ.
    let mut shared = BlockingDetector::new(DEFAULT_TAU);
    let mut state = 0x5EEDu64;
    let mut next = |n: usize| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) % n as u64) as usize
    };
    let mut blocked_total = 0;
    for grid in &maps {
        let free: Vec<Cell> = (0..grid.cell_count())
            .map(|i| grid.cell(i).unwrap())
            .filter(|c| grid.is_free(*c))
            .collect();
        for team in [4usize, 16, 40, 80] {
            for tau in [0, 2, DEFAULT_TAU].into_iter().cycle().take(12) {
                let mut pool = free.clone();
                let mut positions = Vec::new();
                for _ in 0..team.min(pool.len()) {
                    positions.push(pool.swap_remove(next(pool.len())));
                }
                // Goals anywhere free, sometimes on another agent's cell.
                let goals: Vec<Cell> = (0..positions.len())
                    .map(|_| {
                        if next(5) == 0 {
                            positions[next(positions.len())]
                        } else {
                            free[next(free.len())]
                        }
                    })
                    .collect();
                let expected: Vec<usize> = (0..positions.len())
                    .map(|ego| reference(grid, &positions, &goals, ego, tau))
                    .collect();
                let mut detector = BlockingDetector::new(tau);
                let mut counts = vec![0; positions.len()];
                detector.count_all(grid, &positions, &goals, &mut counts).unwrap();
                assert_eq!(counts, expected, "tau {tau}, team {team}");
                for (ego, e) in expected.iter().enumerate() {
                    assert_eq!(detector.blocked_by(grid, &positions, &goals, ego).unwrap(), *e);
                }
                if tau == DEFAULT_TAU {
                    shared.count_all(grid, &positions, &goals, &mut counts).unwrap();
                    assert_eq!(counts, expected);
                }
                blocked_total += expected.iter().sum::<usize>();
            }
        }
    }
    assert!(blocked_total > 20, "the crowds must contain blocking ({blocked_total})");
}

#[test]
fn caller_mistakes_are_errors() {
    let grid = grid_from(&["....."]);
    let positions = [Cell::new(0, 0), Cell::new(0, 1)];
    let goals = [Cell::new(0, 4), Cell::new(0, 3)];
    assert_eq!(
        blocked_by(&grid, &positions, &goals, 2, DEFAULT_TAU),
        Err(BlockingError::NoSuchAgent { ego: 2, agents: 2 })
    );
    assert_eq!(
        blocked_by(&grid, &positions, &goals[..1], 0, DEFAULT_TAU),
        Err(BlockingError::Core(alpha_core::Error::LengthMismatch {
            agents: 2,
            got: 1
        }))
    );
    let off = [Cell::new(0, 0), Cell::new(1, 1)];
    assert_eq!(
        blocking_counts(&grid, &off, &goals, DEFAULT_TAU),
        Err(alpha_core::Error::CellOutOfMap(Cell::new(1, 1)))
    );
    let same = [Cell::new(0, 0), Cell::new(0, 0)];
    assert_eq!(
        blocking_counts(&grid, &same, &goals, DEFAULT_TAU),
        Err(alpha_core::Error::DuplicatePosition { first: 0, second: 1 })
    );
    // A failed call leaves the detector usable.
    let mut detector = BlockingDetector::new(DEFAULT_TAU);
    assert!(detector.count_all(&grid, &same, &goals, &mut [0, 0]).is_err());
    let mut counts = [9, 9];
    detector.count_all(&grid, &positions, &goals, &mut counts).unwrap();
    assert_eq!(counts, [0, 1], "agent 1 stands in agent 0's way");
    assert!(detector.count_all(&grid, &positions, &goals, &mut [0]).is_err());
}

#[test]
fn the_reward_term_applies_only_to_agents_that_wait() {
    // Corridor: the ego (agent 0) stands between agent 1 and its goal.
    let grid = grid_from(&["......"]);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 2), Cell::new(0, 4)],
        vec![Cell::new(0, 2), Cell::new(0, 0)],
    )
    .unwrap();
    let rewards = Rewards::training();
    assert_eq!(rewards.blocking, -1.0);
    assert_eq!(rewards.blocking_tau, DEFAULT_TAU);
    let mut sim = Simulator::new(grid.clone(), &instance, rewards).unwrap();
    assert_eq!(sim.blocking(), [0, 0], "nothing before the first step");
    // The ego waits on its goal and blocks agent 1, which waits too (it blocks nobody: the ego
    // is on its goal already).
    let report = sim.step(&[Action::Wait, Action::Wait]).unwrap();
    assert_eq!(report.outcomes, [Outcome::Waited, Outcome::Waited]);
    assert_eq!(report.rewards, [0.0 - 1.0, -0.3]);
    assert_eq!(sim.blocking(), [1, 0]);
    // Face to face in the corridor, each blocks the other; agent 1 tries to walk through the
    // ego: a failed move, not a wait, so only the waiting ego pays, though both are labelled.
    let face_to_face = Instance::new(
        &grid,
        vec![Cell::new(0, 2), Cell::new(0, 3)],
        vec![Cell::new(0, 5), Cell::new(0, 0)],
    )
    .unwrap();
    let mut sim = Simulator::new(grid.clone(), &face_to_face, Rewards::training()).unwrap();
    let report = sim.step(&[Action::Wait, Action::Left]).unwrap();
    assert_eq!(
        report.outcomes,
        [Outcome::Waited, Outcome::Blocked(alpha_core::Blocked::Agent)]
    );
    assert_eq!(report.rewards, [-0.3f32 - 1.0, -2.0]);
    assert_eq!(sim.blocking(), [1, 1]);
    // The ego moves onto its goal, still in agent 1's way: labelled, not penalised.
    let onto_goal = Instance::new(
        &grid,
        vec![Cell::new(0, 2), Cell::new(0, 5)],
        vec![Cell::new(0, 3), Cell::new(0, 0)],
    )
    .unwrap();
    let mut sim = Simulator::new(grid.clone(), &onto_goal, Rewards::training()).unwrap();
    let report = sim.step(&[Action::Right, Action::Wait]).unwrap();
    assert_eq!(report.outcomes, [Outcome::ReachedGoal, Outcome::Waited]);
    assert_eq!(report.rewards, [-0.3, -0.3]);
    assert_eq!(sim.blocking(), [1, 0]);
    // The ego steps aside into a niche: the way is free, nobody is blocked.
    let niche = grid_from(&["......", "@@.@@@"]);
    let mut sim = Simulator::new(niche, &instance, Rewards::training()).unwrap();
    let report = sim.step(&[Action::Down, Action::Wait]).unwrap();
    assert_eq!(report.outcomes[0], Outcome::LeftGoal);
    assert_eq!(report.rewards, [-0.3, -0.3]);
    assert_eq!(sim.blocking(), [0, 0]);

    // With the detector off (the default) there is no term and no label.
    let mut sim = Simulator::new(grid, &instance, Rewards::default()).unwrap();
    let report = sim.step(&[Action::Wait, Action::Wait]).unwrap();
    assert_eq!(report.rewards, [0.0, -0.3]);
    assert_eq!(sim.blocking(), [0, 0]);
    // Blocking reward 0 keeps the label but drops the term.
    let quiet = Rewards {
        blocking: 0.0,
        ..Rewards::training()
    };
    let mut sim = Simulator::new(grid_from(&["......"]), &instance, quiet).unwrap();
    let report = sim.step(&[Action::Wait, Action::Wait]).unwrap();
    assert_eq!(report.rewards, [0.0, -0.3]);
    assert_eq!(sim.blocking(), [1, 0]);
}

#[test]
fn rewards_without_the_new_fields_still_deserialize() {
    let old = r#"{"moved":-0.3,"idle_off_goal":-0.3,"idle_on_goal":0.0,"collision":-2.0}"#;
    let rewards: Rewards = serde_json::from_str(old).unwrap();
    assert_eq!(rewards, Rewards::default());
}
