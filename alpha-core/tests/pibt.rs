//! The PIBT shield: hand-drawn chains and head-on meetings, PIBT's priority rule, the refused
//! inputs, and property tests of its guarantees on random maps, teams and preference lists, and
//! of the distance ranking with free cells first among equal distances.

use alpha_core::{
    Action, Cell, CellSlot, Error, FirmwarePibtScratch, HostGrid, HostPibtScratch, Outcome, PRIORITY_STEP, PibtScratch,
    PibtSlot, Preferences, PriorityTieBreak, distance_ranked, free_first, pibt_step, resolve_joint_move,
    start_priorities, update_priorities, valid_actions,
};
use proptest::prelude::*;

mod common;
use common::{arb_grid, centralized_shield as shield, field, grid_from, random_team};

/// Where `action` takes the agent on `cell` (the shield only returns moves that stay on the map).
fn target(grid: &HostGrid, cell: Cell, action: Action) -> Cell {
    grid.step(cell, action).unwrap()
}

/// Actions ranked by the distance of their cell to the goal of `field`, ties in index order,
/// moves off the map or into an obstacle last: shortest-path preferences.
fn toward(grid: &HostGrid, field: &[u16], cell: Cell) -> Preferences {
    let mut ranked = Action::ALL;
    ranked.sort_by_key(|a| {
        grid.step(cell, *a)
            .filter(|c| grid.is_free(*c))
            .map_or(u32::MAX, |c| u32::from(field[grid.index(c).unwrap()]))
    });
    ranked
}

const RIGHT: Preferences = [Action::Right, Action::Wait, Action::Left, Action::Up, Action::Down];

#[test]
fn a_chain_follows_its_leader_in_one_step_whatever_the_priorities() {
    // Four agents nose to tail in a corridor, all heading right: the simple veto lets only the
    // leader move (the others' cells are still occupied); PIBT moves the whole chain.
    let grid = grid_from(&["......"]);
    let positions: Vec<Cell> = (0..4).map(|c| Cell::new(0, c)).collect();
    for priorities in [[0, 0, 0, 0], [3, 2, 1, 0], [0, 1, 2, 3], [1, 3, 0, 2]] {
        assert_eq!(
            shield(&grid, &positions, &[RIGHT; 4], &priorities),
            [Action::Right; 4],
            "priorities {priorities:?}"
        );
    }
}

#[test]
fn a_blocked_chain_waits_and_backtracks() {
    // The leader faces a wall: nobody can move right, and nobody moves at all.
    let grid = grid_from(&["...@"]);
    let positions: Vec<Cell> = (0..3).map(|c| Cell::new(0, c)).collect();
    assert_eq!(shield(&grid, &positions, &[RIGHT; 3], &[0, 0, 0]), [Action::Wait; 3]);
}

#[test]
fn head_on_in_a_corridor_the_lower_priority_agent_steps_into_the_side_pocket() {
    let grid = grid_from(&[".....", "@@.@@"]);
    let positions = [Cell::new(0, 1), Cell::new(0, 2)];
    // Agent 1 would rather go left (agent 0's cell: a swap) or wait (agent 0 reserved its cell).
    let preferences = [
        RIGHT,
        [Action::Left, Action::Wait, Action::Down, Action::Right, Action::Up],
    ];
    assert_eq!(
        shield(&grid, &positions, &preferences, &[1, 0]),
        [Action::Right, Action::Down]
    );
}

#[test]
fn head_on_in_a_corridor_with_a_side_pocket_resolves_with_shortest_path_preferences() {
    let grid = grid_from(&[".....", "@@.@@"]);
    let goals = [Cell::new(0, 4), Cell::new(0, 0)];
    let fields = [field(&grid, goals[0]), field(&grid, goals[1])];
    let mut positions = vec![Cell::new(0, 1), Cell::new(0, 2)];
    let mut priorities = [0, 0];
    let mut steps = 0;
    while positions != goals {
        let preferences: Vec<Preferences> = (0..2).map(|i| toward(&grid, &fields[i], positions[i])).collect();
        let actions = shield(&grid, &positions, &preferences, &priorities);
        positions = positions
            .iter()
            .zip(&actions)
            .map(|(c, a)| target(&grid, *c, *a))
            .collect();
        update_priorities(&positions, &goals, &mut priorities).unwrap();
        steps += 1;
        assert!(steps <= 10, "no resolution after {steps} steps: {positions:?}");
    }
    // Agent 1 steps into the pocket, agent 0 passes, agent 1 comes out behind it.
    assert_eq!(steps, 4);
}

#[test]
fn priorities_count_the_steps_off_the_goal() {
    let step = PRIORITY_STEP;
    let goals = [Cell::new(0, 0), Cell::new(1, 1)];
    let mut priorities = [0, 0];
    update_priorities(&[Cell::new(0, 1), Cell::new(1, 1)], &goals, &mut priorities).unwrap();
    assert_eq!(priorities, [step, 0]);
    update_priorities(&[Cell::new(0, 1), Cell::new(1, 0)], &goals, &mut priorities).unwrap();
    assert_eq!(priorities, [2 * step, step]);
    update_priorities(&[Cell::new(0, 0), Cell::new(1, 0)], &goals, &mut priorities).unwrap();
    assert_eq!(priorities, [0, 2 * step]);
    let mut top = [u32::from(u16::MAX) * step + 7];
    update_priorities(&[Cell::new(0, 1)], &goals[..1], &mut top).unwrap();
    assert_eq!(
        top,
        [u32::from(u16::MAX) * step + 7],
        "saturates, keeping the tie-break"
    );
    assert_eq!(
        update_priorities(&[Cell::new(0, 1)], &goals, &mut top),
        Err(Error::LengthMismatch { agents: 1, got: 2 })
    );
}

#[test]
fn start_distances_break_ties_for_the_whole_way() {
    let goals = [Cell::new(0, 0), Cell::new(5, 5)];
    let mut priorities = [9, 9];
    start_priorities(PriorityTieBreak::Index, &[3, 8], &mut priorities).unwrap();
    assert_eq!(priorities, [0, 0]);
    start_priorities(PriorityTieBreak::StartDistance, &[3, u16::MAX], &mut priorities).unwrap();
    assert_eq!(priorities, [3, u32::from(u16::MAX)]);
    start_priorities(PriorityTieBreak::StartDistance, &[3, 8], &mut priorities).unwrap();
    // Off their goals for as many steps, the agent with the longer way stays first.
    for _ in 0..5 {
        update_priorities(&[Cell::new(0, 1), Cell::new(1, 1)], &goals, &mut priorities).unwrap();
        assert!(priorities[1] > priorities[0], "{priorities:?}");
    }
    assert_eq!(priorities, [5 * PRIORITY_STEP + 3, 5 * PRIORITY_STEP + 8]);
    // On its goal an agent keeps only its tie-break, below every agent still on its way.
    update_priorities(&[Cell::new(0, 1), Cell::new(5, 5)], &goals, &mut priorities).unwrap();
    assert_eq!(priorities, [6 * PRIORITY_STEP + 3, 8]);
    assert_eq!(
        start_priorities(PriorityTieBreak::StartDistance, &[3], &mut priorities),
        Err(Error::LengthMismatch { agents: 2, got: 1 })
    );
}

#[test]
fn ties_go_to_the_lower_index() {
    // Both agents want the middle cell; with equal priorities agent 0 gets it, with a higher
    // priority agent 1 does.
    let grid = grid_from(&["..."]);
    let positions = [Cell::new(0, 0), Cell::new(0, 2)];
    let left = [Action::Left, Action::Wait, Action::Right, Action::Up, Action::Down];
    let preferences = [RIGHT, left];
    assert_eq!(
        shield(&grid, &positions, &preferences, &[4, 4]),
        [Action::Right, Action::Wait]
    );
    assert_eq!(
        shield(&grid, &positions, &preferences, &[4, 5]),
        [Action::Wait, Action::Left]
    );
}

#[test]
fn refused_inputs() {
    let grid = grid_from(&["..", ".@"]);
    let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
    let mut scratch = PibtScratch::<2>::new();
    let mut actions = [Action::Wait; 2];
    let prefs = [RIGHT; 2];
    let mut run = |positions: &[Cell], priorities: &[u32], cells: &mut [PibtSlot], actions: &mut [Action]| {
        pibt_step(
            &grid,
            positions,
            &prefs[..positions.len()],
            priorities,
            cells,
            &mut scratch,
            actions,
        )
    };
    let (a, b) = (Cell::new(0, 0), Cell::new(0, 1));
    assert_eq!(
        run(&[a, b], &[0], &mut cells, &mut actions),
        Err(Error::LengthMismatch { agents: 2, got: 1 })
    );
    assert_eq!(
        run(&[a, b], &[0, 0], &mut cells[..3], &mut actions),
        Err(Error::BufferTooSmall { needed: 4, got: 3 })
    );
    assert_eq!(
        run(&[a, Cell::new(2, 0)], &[0, 0], &mut cells, &mut actions),
        Err(Error::CellOutOfMap(Cell::new(2, 0)))
    );
    assert_eq!(
        run(&[a, Cell::new(1, 1)], &[0, 0], &mut cells, &mut actions),
        Err(Error::CellBlocked(Cell::new(1, 1)))
    );
    assert_eq!(
        run(&[a, a], &[0, 0], &mut cells, &mut actions),
        Err(Error::DuplicatePosition { first: 0, second: 1 })
    );
    assert_eq!(run(&[a, b], &[0, 0], &mut cells, &mut actions), Ok(()));
    let three = [a, b, Cell::new(1, 0)];
    assert_eq!(
        pibt_step(
            &grid,
            &three,
            &[RIGHT; 3],
            &[0; 3],
            &mut cells,
            &mut PibtScratch::<2>::new(),
            &mut [Action::Wait; 3]
        ),
        Err(Error::TooManyAgents { agents: 3, capacity: 2 })
    );
}

#[test]
fn the_scratch_costs_seven_bytes_an_agent() {
    assert_eq!(size_of::<FirmwarePibtScratch>(), 896);
    assert_eq!(size_of::<HostPibtScratch>(), 7 * 4096);
    assert_eq!(size_of::<PibtSlot>(), 4);
}

proptest! {
    #[test]
    fn the_shields_moves_never_collide((grid, _) in arb_grid(2), seed in any::<u64>()) {
        let (positions, preferences, priorities) = random_team(&grid, seed, 60);
        let n = positions.len();
        let actions = shield(&grid, &positions, &preferences, &priorities);
        let mut next = Vec::with_capacity(n);
        for i in 0..n {
            // One cell at most, never off the map or into an obstacle, and one of its choices.
            let cell = grid.step(positions[i], actions[i]);
            prop_assert!(cell.is_some_and(|c| grid.is_free(c)), "agent {i}: {:?}", actions[i]);
            prop_assert!(actions[i] == Action::Wait || preferences[i].contains(&actions[i]));
            next.push(target(&grid, positions[i], actions[i]));
        }
        for i in 0..n {
            for j in 0..i {
                prop_assert_ne!(next[i], next[j], "vertex conflict of agents {} and {}", j, i);
                let swap = next[i] == positions[j] && next[j] == positions[i];
                prop_assert!(!swap, "agents {} and {} swap", j, i);
            }
        }
        // The paper's collision checker finds nothing to stop.
        let mut scratch = vec![CellSlot::EMPTY; grid.cell_count()];
        let mut resolved = vec![Cell::new(0, 0); n];
        let mut outcomes = vec![Outcome::Waited; n];
        let far = vec![Cell::new(u16::MAX, u16::MAX); n];
        resolve_joint_move(&grid, &positions, &far, &actions, &mut scratch, &mut resolved, &mut outcomes).unwrap();
        prop_assert_eq!(&resolved, &next);
        prop_assert!(outcomes.iter().all(|o| !o.collided()));
    }

    #[test]
    fn a_free_uncontested_first_choice_is_granted((grid, _) in arb_grid(2), seed in any::<u64>()) {
        let (positions, preferences, priorities) = random_team(&grid, seed, 30);
        let actions = shield(&grid, &positions, &preferences, &priorities);
        // Where each agent's preferences can take it.
        let wanted = |i: usize| -> Vec<Cell> {
            preferences[i].iter().filter_map(|a| grid.step(positions[i], *a)).filter(|c| grid.is_free(*c)).collect()
        };
        for i in 0..positions.len() {
            let Some(first) = grid.step(positions[i], preferences[i][0]).filter(|c| grid.is_free(*c)) else {
                continue;
            };
            let contested = (0..positions.len())
                .filter(|&j| j != i)
                .any(|j| positions[j] == first || wanted(j).contains(&first));
            if !contested {
                prop_assert_eq!(actions[i], preferences[i][0], "agent {}", i);
            }
        }
    }

    #[test]
    fn free_first_ties_keep_the_distance_order_and_rank_free_cells_first_among_equals(
        (grid, _) in arb_grid(2),
        seed in any::<u64>(),
    ) {
        // A random cell, goal, tie order and set of occupied cells (obstacles among them): the
        // ranking is by distance as before; among equal distances the free cells come first, and
        // within each part the tie order stands.
        let free: Vec<Cell> = (0..grid.cell_count()).filter_map(|i| grid.cell(i)).filter(|c| grid.is_free(*c)).collect();
        prop_assume!(!free.is_empty());
        let mut state = seed | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let cell = free[next() as usize % free.len()];
        let goal = free[next() as usize % free.len()];
        let goal_field = field(&grid, goal);
        let occupied: Vec<bool> = (0..grid.cell_count()).map(|_| next() % 2 == 0).collect();
        let taken = |c: Cell| grid.index(c).is_ok_and(|i| occupied[i]);
        let mut order = Action::ALL;
        for i in (1..order.len()).rev() {
            order.swap(i, next() as usize % (i + 1));
        }
        let valid = valid_actions(&grid, cell, None).unwrap();
        let ranked = distance_ranked(&grid, &goal_field, cell, valid, free_first(order, cell, taken)).unwrap();
        let key = |a: Action| {
            let target = grid.step(cell, a).filter(|_| valid.is_valid(a));
            let distance = target.map_or(u32::MAX, |t| u32::from(goal_field[grid.index(t).unwrap()]));
            let on_other = a.apply(cell).is_some_and(|t| t != cell && taken(t));
            let rank = order.iter().position(|o| *o == a).unwrap();
            (distance, on_other, rank)
        };
        let keys: Vec<_> = ranked.iter().map(|a| key(*a)).collect();
        prop_assert!(keys.windows(2).all(|w| w[0] < w[1]), "{:?}: {:?}", ranked, keys);
    }

    #[test]
    fn a_dirty_table_gives_the_same_moves((grid, _) in arb_grid(2), seed in any::<u64>(), junk in any::<u64>()) {
        // The table's contents between calls carry no meaning: one filled by another team's step
        // gives the same moves as a fresh one.
        let (positions, preferences, priorities) = random_team(&grid, seed, 40);
        let (other, other_prefs, other_prios) = random_team(&grid, junk, 40);
        let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
        let mut scratch = Box::new(HostPibtScratch::new());
        let mut actions = vec![Action::Wait; other.len()];
        pibt_step(&grid, &other, &other_prefs, &other_prios, &mut cells, &mut scratch, &mut actions).unwrap();
        let mut actions = vec![Action::Wait; positions.len()];
        pibt_step(&grid, &positions, &preferences, &priorities, &mut cells, &mut scratch, &mut actions).unwrap();
        prop_assert_eq!(actions, shield(&grid, &positions, &preferences, &priorities));
    }
}
