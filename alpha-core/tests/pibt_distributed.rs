//! The decentralized PIBT shield: every robot runs a `ShieldNode`, a simulated radio delivers
//! each broadcast to the robots within the radius; the moves equal the centralized step's on
//! random single steps and along long random episodes, never collide, and the exchange ends
//! within its bound on rounds.

use alpha_core::shield::MIN_RADIUS;
use alpha_core::{Action, Cell, Error, HostGrid, PibtSlot, Preferences, ShieldNode, ShieldRecord, update_priorities};
use proptest::prelude::*;

mod common;
use common::{Rng, arb_grid, centralized_shield as centralized, field, grid_from, random_team, shuffled_free_cells};

/// What one exchange gave: every robot's move, the rounds until every robot was done, the
/// messages broadcast (non-empty ones) and the records they held.
struct Exchange {
    actions: Vec<Action>,
    rounds: usize,
    messages: usize,
    records: usize,
}

/// Every robot runs a node; each round the radio delivers every message to the robots within
/// `radius` of its sender.
fn exchange(
    grid: &HostGrid,
    positions: &[Cell],
    preferences: &[Preferences],
    priorities: &[u32],
    radius: u16,
) -> Exchange {
    let n = positions.len();
    let mut nodes: Vec<Box<ShieldNode>> = (0..n).map(|_| Box::new(ShieldNode::new())).collect();
    for (i, node) in nodes.iter_mut().enumerate() {
        node.start(ShieldRecord {
            id: i as u16,
            cell: positions[i],
            priority: priorities[i],
            preferences: preferences[i],
        });
    }
    let (mut rounds, mut messages, mut records) = (0, 0, 0);
    while !nodes.iter().all(|node| node.is_done()) {
        rounds += 1;
        assert!(rounds <= n.max(1), "more rounds than robots");
        let sent: Vec<Vec<ShieldRecord>> = nodes.iter().map(|node| node.message().to_vec()).collect();
        let senders: Vec<ShieldRecord> = nodes.iter().map(|node| node.known()[0]).collect();
        for message in sent.iter().filter(|m| !m.is_empty()) {
            messages += 1;
            records += message.len();
        }
        for (i, node) in nodes.iter_mut().enumerate() {
            for (j, message) in sent.iter().enumerate() {
                if j != i && !message.is_empty() && senders[j].within(positions[i], radius) {
                    node.receive(message).unwrap();
                }
            }
            node.end_round();
        }
    }
    let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
    let actions = nodes
        .iter_mut()
        .map(|node| node.decide(grid, &mut cells).unwrap())
        .collect();
    Exchange {
        actions,
        rounds,
        messages,
        records,
    }
}

/// Where every agent ends up, after checking that no two agents meet or swap.
fn next_cells(grid: &HostGrid, positions: &[Cell], actions: &[Action]) -> Vec<Cell> {
    let next: Vec<Cell> = positions
        .iter()
        .zip(actions)
        .map(|(c, a)| grid.step(*c, *a).filter(|t| grid.is_free(*t)).unwrap())
        .collect();
    for i in 0..next.len() {
        for j in 0..i {
            assert_ne!(next[i], next[j], "vertex conflict of agents {j} and {i}");
            assert!(
                !(next[i] == positions[j] && next[j] == positions[i]),
                "agents {j} and {i} swap"
            );
        }
    }
    next
}

#[test]
fn a_convoy_far_from_its_leader_learns_of_it_hop_by_hop() {
    // Five robots nose to tail, all heading right, radius 2: robot 0 (the tail) hears robots 1
    // and 2 only, yet the whole chain moves, as in the centralized step, and the exchange takes
    // the 3 hops from one end to the other plus the round that teaches nothing.
    let grid = grid_from(&["........"]);
    let positions: Vec<Cell> = (0..5).map(|c| Cell::new(0, c)).collect();
    let right = [Action::Right, Action::Wait, Action::Left, Action::Up, Action::Down];
    let done = exchange(&grid, &positions, &[right; 5], &[0, 0, 0, 0, 9], MIN_RADIUS);
    assert_eq!(done.actions, [Action::Right; 5]);
    assert_eq!(done.rounds, 3);
    // Round 1: the five own records; round 2: every robot relays what it heard; round 3: all
    // but the middle robot relay the records of the far end.
    assert_eq!(done.messages, 5 + 5 + 4);
    let long = exchange(&grid, &positions, &[right; 5], &[0; 5], 1);
    assert_eq!(long.rounds, 5, "radius 1: four hops from end to end");
}

#[test]
fn an_isolated_robot_is_done_after_one_round() {
    let grid = grid_from(&["......"]);
    let positions = [Cell::new(0, 0), Cell::new(0, 5)];
    let up = [Action::Right, Action::Wait, Action::Left, Action::Up, Action::Down];
    let done = exchange(&grid, &positions, &[up; 2], &[0, 0], MIN_RADIUS);
    assert_eq!((done.rounds, done.messages, done.records), (1, 2, 2));
    assert_eq!(done.actions, [Action::Right, Action::Wait]);
}

#[test]
fn a_node_refuses_to_decide_before_the_end_and_an_overfull_component() {
    let grid = grid_from(&["...."]);
    let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
    let mut node = Box::new(ShieldNode::new());
    assert!(matches!(node.decide(&grid, &mut cells), Err(Error::InvalidConfig(_))));
    let record = |id: u16| ShieldRecord {
        id,
        cell: Cell::new(0, 0),
        priority: 0,
        preferences: [Action::Wait; 5],
    };
    node.start(record(0));
    assert_eq!(node.message(), &[record(0)]);
    assert!(matches!(node.decide(&grid, &mut cells), Err(Error::InvalidConfig(_))));
    let many: Vec<ShieldRecord> = (1..=128).map(record).collect();
    assert_eq!(
        node.receive(&many),
        Err(Error::CapacityExceeded {
            what: "shield records",
            capacity: 128
        })
    );
    // Two robots on one cell: the step's own error.
    node.start(record(0));
    node.receive(&[record(1)]).unwrap();
    node.end_round();
    node.end_round();
    assert!(node.is_done());
    assert_eq!(
        node.decide(&grid, &mut cells),
        Err(Error::DuplicatePosition { first: 0, second: 1 })
    );
}

#[test]
fn a_node_costs_under_6_kib() {
    assert_eq!(size_of::<ShieldNode>(), 5024);
    assert_eq!(size_of::<ShieldRecord>(), 16);
}

#[test]
fn centralized_and_decentralized_agree_over_long_random_episodes() {
    // 16 × 16 maps with 20 % obstacles, 60 agents walking to random goals with shortest-path
    // preferences (ties in random order, now and then a random list), 300 steps, radius 2 and 3.
    for seed in 0..4u64 {
        let mut rng = Rng(seed);
        let mut grid = HostGrid::new(16, 16).unwrap();
        for i in 0..grid.cell_count() {
            if rng.below(5) == 0 {
                grid.set_blocked(grid.cell(i).unwrap(), true).unwrap();
            }
        }
        let free = shuffled_free_cells(&grid, &mut rng);
        let n = 60;
        let mut positions = free[..n].to_vec();
        let goals: Vec<Cell> = (0..n).map(|_| free[rng.below(free.len())]).collect();
        let fields: Vec<Vec<u16>> = goals.iter().map(|g| field(&grid, *g)).collect();
        let mut priorities = vec![0; n];
        let radius = MIN_RADIUS + (seed % 2) as u16;
        let (mut rounds, mut messages) = (0, 0);
        for step in 0..300 {
            let preferences: Vec<Preferences> = (0..n)
                .map(|i| {
                    let mut ranked = Action::ALL;
                    for k in (1..5).rev() {
                        ranked.swap(k, rng.below(k + 1));
                    }
                    if rng.below(10) > 0 {
                        ranked.sort_by_key(|a| {
                            grid.step(positions[i], *a)
                                .filter(|c| grid.is_free(*c))
                                .map_or(u32::MAX, |c| u32::from(fields[i][grid.index(c).unwrap()]))
                        });
                    }
                    ranked
                })
                .collect();
            let expected = centralized(&grid, &positions, &preferences, &priorities);
            let got = exchange(&grid, &positions, &preferences, &priorities, radius);
            assert_eq!(got.actions, expected, "seed {seed}, step {step}");
            rounds += got.rounds;
            messages += got.messages;
            positions = next_cells(&grid, &positions, &got.actions);
            update_priorities(&positions, &goals, &mut priorities).unwrap();
        }
        assert!(rounds >= 300 && messages >= 300 * n);
    }
}

proptest! {
    #[test]
    fn decentralized_moves_equal_the_centralized_and_never_collide(
        (grid, _) in arb_grid(2),
        seed in any::<u64>(),
        radius in 2u16..5,
    ) {
        let (positions, preferences, priorities) = random_team(&grid, seed, 60);
        let got = exchange(&grid, &positions, &preferences, &priorities, radius);
        prop_assert_eq!(&got.actions, &centralized(&grid, &positions, &preferences, &priorities));
        next_cells(&grid, &positions, &got.actions);
        for (i, action) in got.actions.iter().enumerate() {
            prop_assert!(*action == Action::Wait || preferences[i].contains(action));
        }
        // Every robot broadcasts each record of its component once.
        prop_assert!(got.records <= positions.len() * positions.len());
        prop_assert!(got.rounds <= positions.len().max(1));
    }
}
