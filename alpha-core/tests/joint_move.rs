//! The joint-move resolver: hand-drawn conflicts and property tests of its invariants.

use alpha_core::{Action, Blocked, Cell, CellSlot, Error, HostGrid, Outcome, resolve_joint_move};
use proptest::prelude::*;

fn open(h: usize, w: usize) -> HostGrid {
    HostGrid::new(h, w).unwrap()
}

/// Resolves with goals far away (labels other than goal ones).
fn step(g: &HostGrid, pos: &[Cell], goals: &[Cell], act: &[Action]) -> (Vec<Cell>, Vec<Outcome>) {
    let mut scratch = vec![CellSlot::EMPTY; g.cell_count()];
    let mut next = vec![Cell::new(0, 0); pos.len()];
    let mut out = vec![Outcome::Waited; pos.len()];
    resolve_joint_move(g, pos, goals, act, &mut scratch, &mut next, &mut out).unwrap();
    (next, out)
}

const FAR: Cell = Cell::new(9, 9);

#[test]
fn edge_obstacle_and_wait() {
    let mut g = open(3, 3);
    g.set_blocked(Cell::new(1, 1), true).unwrap();
    let pos = [Cell::new(0, 0), Cell::new(1, 0), Cell::new(2, 2)];
    let (next, out) = step(&g, &pos, &[FAR; 3], &[Action::Up, Action::Right, Action::Wait]);
    assert_eq!(next, pos);
    assert_eq!(
        out,
        [
            Outcome::Blocked(Blocked::MapEdge),
            Outcome::Blocked(Blocked::Obstacle),
            Outcome::Waited
        ]
    );
}

#[test]
fn vertex_conflict_keeps_both_movers() {
    let g = open(1, 3);
    let pos = [Cell::new(0, 0), Cell::new(0, 2)];
    let (next, out) = step(&g, &pos, &[FAR; 2], &[Action::Right, Action::Left]);
    assert_eq!(next, pos);
    assert_eq!(out, [Outcome::Blocked(Blocked::Agent); 2]);
}

#[test]
fn swap_is_blocked_following_is_allowed() {
    let g = open(1, 4);
    let pos = [Cell::new(0, 0), Cell::new(0, 1)];
    let (next, out) = step(&g, &pos, &[FAR; 2], &[Action::Right, Action::Left]);
    assert_eq!(next, pos);
    assert_eq!(out, [Outcome::Blocked(Blocked::Agent); 2]);

    let pos = [Cell::new(0, 0), Cell::new(0, 1), Cell::new(0, 2)];
    let (next, out) = step(&g, &pos, &[FAR; 3], &[Action::Right; 3]);
    assert_eq!(next, [Cell::new(0, 1), Cell::new(0, 2), Cell::new(0, 3)]);
    assert_eq!(out, [Outcome::Moved; 3]);
}

#[test]
fn a_blocked_agent_blocks_its_followers_in_cascade() {
    // Four in a row moving right towards the map edge: the leader hits the edge, and each
    // follower is then kept in place one round after the other.
    let g = open(1, 4);
    let pos: Vec<Cell> = (0..4).map(|c| Cell::new(0, c)).collect();
    let (next, out) = step(&g, &pos, &[FAR; 4], &[Action::Right; 4]);
    assert_eq!(next, pos);
    assert_eq!(out[3], Outcome::Blocked(Blocked::MapEdge));
    assert!(out[..3].iter().all(|o| *o == Outcome::Blocked(Blocked::Agent)));
}

#[test]
fn rotation_of_four_is_allowed() {
    let g = open(2, 2);
    let pos = [Cell::new(0, 0), Cell::new(0, 1), Cell::new(1, 1), Cell::new(1, 0)];
    let act = [Action::Right, Action::Down, Action::Left, Action::Up];
    let (next, out) = step(&g, &pos, &[FAR; 4], &act);
    assert_eq!(next, [pos[1], pos[2], pos[3], pos[0]]);
    assert_eq!(out, [Outcome::Moved; 4]);
}

#[test]
fn goal_labels() {
    let g = open(1, 3);
    let pos = [Cell::new(0, 0), Cell::new(0, 2)];
    let goals = [Cell::new(0, 1), Cell::new(0, 2)];
    let (_, out) = step(&g, &pos, &goals, &[Action::Right, Action::Wait]);
    assert_eq!(out, [Outcome::ReachedGoal, Outcome::Waited]);
    let pos = [Cell::new(0, 1), Cell::new(0, 2)];
    let (next, out) = step(&g, &pos, &goals, &[Action::Left, Action::Wait]);
    assert_eq!(next[0], Cell::new(0, 0));
    assert_eq!(out[0], Outcome::LeftGoal);
}

#[test]
fn caller_mistakes_are_errors() {
    let mut g = open(2, 2);
    g.set_blocked(Cell::new(1, 1), true).unwrap();
    let mut scratch = vec![CellSlot::EMPTY; 4];
    let mut next = [Cell::new(0, 0); 2];
    let mut out = [Outcome::Waited; 2];
    let act = [Action::Wait; 2];
    let mut run = |pos: &[Cell], act: &[Action], scratch: &mut [CellSlot]| {
        resolve_joint_move(&g, pos, &[FAR; 2], act, scratch, &mut next, &mut out)
    };
    let a = Cell::new(0, 0);
    assert_eq!(
        run(&[a, a], &act, &mut scratch),
        Err(Error::DuplicatePosition { first: 0, second: 1 })
    );
    assert_eq!(
        run(&[a, Cell::new(2, 0)], &act, &mut scratch),
        Err(Error::CellOutOfMap(Cell::new(2, 0)))
    );
    assert_eq!(
        run(&[a, Cell::new(1, 1)], &act, &mut scratch),
        Err(Error::CellBlocked(Cell::new(1, 1)))
    );
    assert_eq!(
        run(&[a, Cell::new(0, 1)], &act[..1], &mut scratch),
        Err(Error::LengthMismatch { agents: 2, got: 1 })
    );
    assert_eq!(
        run(&[a, Cell::new(0, 1)], &act, &mut scratch[..3]),
        Err(Error::BufferTooSmall { needed: 4, got: 3 })
    );
}

/// A random valid state: a small grid with obstacles, distinct free agent cells, random actions.
fn state() -> impl Strategy<Value = (HostGrid, Vec<Cell>, Vec<Cell>, Vec<Action>)> {
    (
        2usize..8,
        2usize..8,
        proptest::collection::vec(any::<u8>(), 64),
        any::<u64>(),
    )
        .prop_map(|(h, w, bits, seed)| {
            let mut g = open(h, w);
            let mut free = Vec::new();
            for (i, bit) in bits.iter().enumerate().take(h * w) {
                let c = g.cell(i).unwrap();
                let blocked = bit % 5 == 0;
                g.set_blocked(c, blocked).unwrap();
                if !blocked {
                    free.push(c);
                }
            }
            // Deterministic pseudo-random choices from the seed (splitmix64).
            let mut s = seed;
            let mut next = move || {
                s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = s;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                z ^ (z >> 31)
            };
            let mut agents = Vec::new();
            for c in free {
                if next() % 3 != 0 {
                    agents.push(c);
                }
            }
            let goals = (0..agents.len())
                .map(|_| g.cell(next() as usize % (h * w)).unwrap())
                .collect();
            let actions = (0..agents.len()).map(|_| Action::ALL[next() as usize % 5]).collect();
            (g, agents, goals, actions)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn invariants_hold((g, pos, goals, act) in state()) {
        let (next, out) = step(&g, &pos, &goals, &act);
        for i in 0..pos.len() {
            // Moved to a free 4-neighbour along its own action, or stayed.
            if next[i] != pos[i] {
                prop_assert_eq!(g.step(pos[i], act[i]), Some(next[i]));
                prop_assert!(g.is_free(next[i]));
            }
            // Labels agree with the move.
            prop_assert_eq!(out[i].moved(), next[i] != pos[i]);
            let expected = match (next[i] != pos[i], act[i]) {
                (false, Action::Wait) => Outcome::Waited,
                (false, a) => match g.step(pos[i], a) {
                    None => Outcome::Blocked(Blocked::MapEdge),
                    Some(c) if !g.is_free(c) => Outcome::Blocked(Blocked::Obstacle),
                    Some(_) => Outcome::Blocked(Blocked::Agent),
                },
                (true, _) if next[i] == goals[i] => Outcome::ReachedGoal,
                (true, _) if pos[i] == goals[i] => Outcome::LeftGoal,
                (true, _) => Outcome::Moved,
            };
            prop_assert_eq!(out[i], expected);
            for j in 0..i {
                prop_assert_ne!(next[i], next[j], "agents {} and {} share a cell", j, i);
                prop_assert!(!(next[i] == pos[j] && next[j] == pos[i]), "agents {} and {} swapped", j, i);
            }
        }
        // Maximality: an agent kept in place by another agent really had a conflict with the
        // final state (its target is taken, or the agent there comes to its cell).
        for i in 0..pos.len() {
            if out[i] == Outcome::Blocked(Blocked::Agent) {
                let target = g.step(pos[i], act[i]).unwrap();
                let taken = next.iter().enumerate().any(|(j, c)| j != i && *c == target);
                let swap = pos.iter().zip(&next).any(|(p, n)| *p == target && *n == pos[i]);
                let contested = pos.iter().enumerate().any(|(j, p)| {
                    j != i && *p != target && g.step(*p, act[j]) == Some(target)
                });
                prop_assert!(taken || swap || contested, "agent {} blocked without a conflict", i);
            }
        }
    }
}

#[test]
fn scratch_with_stale_contents_gives_the_same_result() {
    let g = open(4, 4);
    let pos = [Cell::new(0, 0), Cell::new(1, 1), Cell::new(2, 2)];
    let act = [Action::Right, Action::Up, Action::Left];
    let mut dirty = vec![CellSlot::EMPTY; 16];
    let mut next = [Cell::new(0, 0); 3];
    let mut out = [Outcome::Waited; 3];
    // Use the buffer for an unrelated step first, then check the result is unaffected.
    let other = [Cell::new(3, 3), Cell::new(0, 1)];
    resolve_joint_move(
        &g,
        &other,
        &[FAR; 2],
        &[Action::Up; 2],
        &mut dirty,
        &mut next[..2],
        &mut out[..2],
    )
    .unwrap();
    resolve_joint_move(&g, &pos, &[FAR; 3], &act, &mut dirty, &mut next, &mut out).unwrap();
    assert_eq!((next.to_vec(), out.to_vec()), step(&g, &pos, &[FAR; 3], &act));
}
