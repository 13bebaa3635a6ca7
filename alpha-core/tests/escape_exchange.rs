//! The escape exchange on hand-made teams: a lone stuck robot plans in three rounds, a
//! lower-ranked one within two windows of it plans after it, robots farther apart plan in the
//! same round, and the node's memory is as documented. The move-for-move comparison with the
//! centralized shield over long, crowded episodes (where plans make later windows' robots busy)
//! is in `alpha-train/tests/shield.rs`.

use alpha_core::shield::escape::HOST_SEARCH_SLOTS;
use alpha_core::{Cell, EscapeMessage, EscapeNode, EscapeRecord, EscapeRole, EscapeScratch, HostGrid, SearchSlot};

mod common;
use common::{field, grid_from};

/// Runs one exchange: robot `i` on `positions[i]`, bound for `goals[i]`, claims with `stalled[i]`
/// if it is `Some`. Returns the nodes and the rounds it took, with the round each robot resolved
/// its claim in.
fn exchange(
    grid: &HostGrid,
    positions: &[Cell],
    goals: &[Cell],
    stalled: &[Option<u16>],
    radius: u16,
) -> (Vec<EscapeNode>, usize, Vec<Option<usize>>) {
    let n = positions.len();
    let mut nodes = vec![EscapeNode::new(); n];
    for (i, node) in nodes.iter_mut().enumerate() {
        let own = EscapeRecord {
            id: i as u16,
            cell: positions[i],
            goal: goals[i],
            busy: false,
        };
        node.start(own, radius, stalled[i]);
    }
    let fields: Vec<Vec<u16>> = goals.iter().map(|&g| field(grid, g)).collect();
    let mut scratch = Box::new(EscapeScratch::new());
    let mut memory = vec![SearchSlot::EMPTY; HOST_SEARCH_SLOTS];
    let mut resolved = vec![None; n];
    let mut rounds = 0;
    while !nodes.iter().all(EscapeNode::is_done) {
        rounds += 1;
        assert!(rounds < 50, "the exchange does not end");
        let sent: Vec<(usize, EscapeMessage)> = nodes
            .iter()
            .enumerate()
            .filter_map(|(i, node)| node.message().map(|m| (i, m)))
            .collect();
        for (from, message) in &sent {
            if matches!(message, EscapeMessage::Planned { .. } | EscapeMessage::Resolved { .. }) {
                resolved[*from] = Some(rounds);
            }
        }
        for (i, node) in nodes.iter_mut().enumerate() {
            for (from, message) in &sent {
                if *from == i || !EscapeNode::hears(positions[*from], positions[i], radius) {
                    continue;
                }
                node.receive(message).unwrap();
            }
            node.end_round(grid, &fields[i], 7, &mut scratch, &mut memory).unwrap();
        }
    }
    (nodes, rounds, resolved)
}

/// Two dead-end corridors (columns 2-4 of rows 0 and 12, entered from column 1) with open floor
/// between them, and a pair of robots in each whose goals are in the wrong order.
fn dead_ends() -> (HostGrid, Vec<Cell>, Vec<Cell>) {
    let mut rows = vec!["....."; 13];
    rows[1] = "..@@@";
    rows[11] = "..@@@";
    let grid = grid_from(&rows);
    let positions = vec![Cell::new(0, 4), Cell::new(0, 2), Cell::new(12, 4), Cell::new(12, 2)];
    let goals = vec![Cell::new(0, 2), Cell::new(0, 4), Cell::new(12, 2), Cell::new(12, 4)];
    (grid, positions, goals)
}

#[test]
fn a_lone_stuck_robot_plans_in_three_rounds_and_its_members_get_the_plan() {
    let (grid, positions, goals) = dead_ends();
    let (positions, goals) = (&positions[..2], &goals[..2]);
    let (nodes, rounds, resolved) = exchange(&grid, positions, goals, &[Some(9), None], 8);
    assert_eq!(rounds, 3, "claim, records, plan");
    assert_eq!(resolved[0], Some(3));
    for node in &nodes {
        assert_eq!(node.role(), EscapeRole::Member { leader: 0 });
        assert_eq!(node.plan().members(), [0, 1]);
        assert_eq!(node.plan().targets(), goals);
    }
    assert!(!nodes[0].searched_in_vain());
}

#[test]
fn a_lower_ranked_claimant_within_two_windows_waits_for_the_higher_ranked_one() {
    // Radius 8: the claimants hear each other (12 rows apart, within 2 × 8) and robot 2 (stalled
    // 5) waits for robot 0 (stalled 9).
    let (grid, positions, goals) = dead_ends();
    let stalled = [Some(9), None, Some(5), None];
    let (nodes, _, resolved) = exchange(&grid, &positions, &goals, &stalled, 8);
    assert_eq!(nodes[0].role(), EscapeRole::Member { leader: 0 });
    assert_eq!(nodes[0].plan().members(), [0, 1]);
    assert_eq!(nodes[2].role(), EscapeRole::Member { leader: 2 });
    assert_eq!(nodes[2].plan().members(), [2, 3]);
    assert!(resolved[2] > resolved[0], "{resolved:?}");

    // The same ranks swapped: robot 2 plans first.
    let stalled = [Some(5), None, Some(9), None];
    let (nodes, _, resolved) = exchange(&grid, &positions, &goals, &stalled, 8);
    assert_eq!(nodes[2].plan().members(), [2, 3]);
    assert_eq!(nodes[0].plan().members(), [0, 1]);
    assert!(resolved[0] > resolved[2], "{resolved:?}");
}

#[test]
fn claimants_farther_apart_than_two_windows_plan_in_the_same_round() {
    // Radius 5: the corridors' robots are 12 rows apart, beyond 2 × 5, and hear nothing of each
    // other; each pair plans on its own (a window of radius 5 still holds room to pass).
    let (grid, positions, goals) = dead_ends();
    let stalled = [Some(5), None, Some(9), None];
    let (nodes, rounds, resolved) = exchange(&grid, &positions, &goals, &stalled, 5);
    assert_eq!(resolved[0], Some(3));
    assert_eq!(resolved[2], Some(3));
    assert_eq!(rounds, 3);
    assert_eq!(nodes[1].role(), EscapeRole::Member { leader: 0 });
    assert_eq!(nodes[3].role(), EscapeRole::Member { leader: 2 });
}

#[test]
fn a_claimant_without_a_plan_says_so_and_a_step_without_claims_is_silent() {
    let grid = grid_from(&["......"]);
    let positions = [Cell::new(0, 1), Cell::new(0, 3)];
    let goals = [Cell::new(0, 4), Cell::new(0, 0)];
    let (nodes, _, resolved) = exchange(&grid, &positions, &goals, &[Some(3), None], 8);
    assert!(nodes[0].searched_in_vain());
    assert_eq!(nodes[0].role(), EscapeRole::Unplanned);
    assert_eq!(nodes[1].role(), EscapeRole::Bystander);
    assert_eq!(resolved[0], Some(3));

    let (nodes, rounds, resolved) = exchange(&grid, &positions, &goals, &[None, None], 8);
    assert_eq!(rounds, 2, "two silent rounds");
    assert!(resolved.iter().all(Option::is_none));
    assert!(nodes.iter().all(|n| n.role() == EscapeRole::Bystander));
}

#[test]
fn a_node_takes_the_memory_its_docs_state() {
    let bytes = size_of::<EscapeNode>();
    assert!((4 * 1024..6 * 1024).contains(&bytes), "{bytes} bytes");
}
