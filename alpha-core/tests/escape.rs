//! The escape search: the corridor meetings one-step PIBT does not resolve, what cannot be
//! planned, the refused inputs, and a property test that every plan is executable and ends on
//! its targets.

use std::collections::HashSet;

use alpha_core::shield::escape::{
    ESCAPE_AGENTS, EscapeOutcome, EscapePlan, EscapeRequest, EscapeScratch, HOST_SEARCH_SLOTS, SearchSlot, plan_escape,
};
use alpha_core::{Cell, Error, HostGrid};
use proptest::prelude::*;

mod common;
use common::{Rng, arb_grid, field, grid_from, shuffled_free_cells};

/// Plans for `stuck` with a fresh scratch and the host's search memory.
fn plan(
    grid: &HostGrid,
    positions: &[Cell],
    goals: &[Cell],
    busy: &[bool],
    stuck: usize,
    radius: u16,
    seed: u64,
) -> (EscapeOutcome, EscapePlan) {
    let stuck_field = field(grid, goals[stuck]);
    let request = EscapeRequest {
        positions,
        goals,
        busy,
        stuck,
        stuck_field: &stuck_field,
        radius,
        seed,
    };
    let mut scratch = Box::new(EscapeScratch::new());
    let mut memory = vec![SearchSlot::EMPTY; HOST_SEARCH_SLOTS];
    let mut plan = EscapePlan::new();
    let outcome = plan_escape(grid, &request, &mut scratch, &mut memory, &mut plan).unwrap();
    (outcome, plan)
}

/// Carries the plan out from `positions`, asserting at every step that each member moves to a
/// free cell of the map and that no two agents (members or the others, who stand still) share a
/// cell or swap cells. Returns where everyone ends.
fn execute(grid: &HostGrid, positions: &[Cell], plan: &EscapePlan) -> Vec<Cell> {
    let mut now = positions.to_vec();
    for step in 0..plan.steps() {
        let moves = plan.moves(step).unwrap();
        let before = now.clone();
        for (&member, &action) in plan.members().iter().zip(moves) {
            let member = usize::from(member);
            let next = grid.step(before[member], action).expect("a move off the map");
            assert!(grid.is_free(next), "step {step}: agent {member} into an obstacle");
            now[member] = next;
        }
        let cells: HashSet<Cell> = now.iter().copied().collect();
        assert_eq!(cells.len(), now.len(), "step {step}: a vertex conflict in {now:?}");
        for i in 0..now.len() {
            for j in 0..now.len() {
                assert!(
                    i == j || !(now[i] == before[j] && now[j] == before[i] && now[i] != before[i]),
                    "step {step}: agents {i} and {j} swap"
                );
            }
        }
    }
    assert_eq!(plan.moves(plan.steps()), None);
    now
}

/// The cells of the plan's members at the end of `end`.
fn members_at(plan: &EscapePlan, end: &[Cell]) -> Vec<Cell> {
    plan.members().iter().map(|&m| end[usize::from(m)]).collect()
}

#[test]
fn a_dead_end_corridor_with_its_goals_in_the_wrong_order_is_planned_in_and_out() {
    // Columns 2-4 of the top row are a dead end. Agent 0 is deep in and must end at the
    // entrance, agent 1 must pass it to the far end: both leave, then enter in turn.
    let grid = grid_from(&[".....", "..@@@", "....."]);
    let positions = [Cell::new(0, 4), Cell::new(0, 2)];
    let goals = [Cell::new(0, 2), Cell::new(0, 4)];
    let (outcome, plan) = plan(&grid, &positions, &goals, &[false; 2], 0, 8, 7);
    assert_eq!(outcome, EscapeOutcome::Planned);
    assert_eq!(plan.members(), [0, 1]);
    assert_eq!(plan.targets(), goals);
    assert_eq!(execute(&grid, &positions, &plan), goals);
}

#[test]
fn a_swap_deep_in_a_long_dead_end_needs_the_hosts_memory() {
    // A one-cell dead end 26 cells long off an open area. Agent 1 stands 18 cells in and must end
    // 9 cells in; agent 0 at the mouth must pass it to 13 cells in: agent 1 walks all the way
    // out first. 512 slots (8,192 constraint nodes, what the host lent before) run out; the
    // host's memory plans it.
    let wall = format!("....{}", "@".repeat(26));
    let corridor = ".".repeat(30);
    let grid = grid_from(&[&wall, &corridor, &wall]);
    let positions = [Cell::new(1, 4), Cell::new(1, 22)];
    let goals = [Cell::new(1, 17), Cell::new(1, 13)];
    let stuck_field = field(&grid, goals[0]);
    let mut scratch = Box::new(EscapeScratch::new());
    let mut plan = EscapePlan::new();
    let mut small = vec![SearchSlot::EMPTY; 512];
    let mut memory = vec![SearchSlot::EMPTY; HOST_SEARCH_SLOTS];
    for seed in 0..3 {
        let request = EscapeRequest {
            positions: &positions,
            goals: &goals,
            busy: &[false; 2],
            stuck: 0,
            stuck_field: &stuck_field,
            radius: 24,
            seed,
        };
        assert_eq!(
            plan_escape(&grid, &request, &mut scratch, &mut small, &mut plan),
            Ok(EscapeOutcome::OutOfMemory),
            "seed {seed}"
        );
        assert_eq!(
            plan_escape(&grid, &request, &mut scratch, &mut memory, &mut plan),
            Ok(EscapeOutcome::Planned),
            "seed {seed}"
        );
        assert!(scratch.constraints_used() > 8192);
        assert_eq!(execute(&grid, &positions, &plan), goals);
        // Agent 1 leaves the corridor (18 steps) and comes back (9): at least 27 steps.
        assert!(plan.steps() >= 27, "{} steps", plan.steps());
    }
}

#[test]
fn a_head_on_meeting_on_a_one_cell_ring_goes_round() {
    // A ring one cell wide: agents 0 and 1 face each other on the top row, each with its goal
    // behind the other; one of them has to take the long way round.
    let grid = grid_from(&[".......", ".@@@@@.", "......."]);
    let positions = [Cell::new(0, 2), Cell::new(0, 4)];
    let goals = [Cell::new(0, 5), Cell::new(0, 1)];
    let (outcome, plan) = plan(&grid, &positions, &goals, &[false; 2], 1, 8, 3);
    assert_eq!(outcome, EscapeOutcome::Planned);
    assert_eq!(plan.members(), [1, 0], "the stuck agent comes first");
    assert_eq!(execute(&grid, &positions, &plan), goals);
    // Passing on a ring of 16 cells takes one of them more than half way round.
    assert!(plan.steps() >= 8, "{} steps", plan.steps());
}

#[test]
fn two_agents_on_a_line_cannot_pass_and_get_no_plan() {
    let grid = grid_from(&["......"]);
    let positions = [Cell::new(0, 1), Cell::new(0, 3)];
    let goals = [Cell::new(0, 4), Cell::new(0, 0)];
    assert_eq!(
        plan(&grid, &positions, &goals, &[false; 2], 0, 8, 1).0,
        EscapeOutcome::NoPlan
    );
}

#[test]
fn a_group_on_its_targets_needs_no_plan() {
    // The stuck agent's goal lies outside the window, and no window cell is nearer to it than
    // the one it stands on: the corridor to the goal is blocked by a busy agent.
    let grid = grid_from(&["........"]);
    let positions = [Cell::new(0, 0), Cell::new(0, 1)];
    let goals = [Cell::new(0, 7), Cell::new(0, 5)];
    let (outcome, _) = plan(&grid, &positions, &goals, &[false, true], 0, 2, 1);
    assert_eq!(outcome, EscapeOutcome::AtTargets);
}

#[test]
fn the_group_is_the_nearest_agents_inside_the_window_and_never_a_busy_one() {
    // A 9 × 9 open room; the window is the cells within 2 steps of agent 0 in the middle.
    let rows = ["........."; 9];
    let grid = grid_from(&rows);
    let positions = [
        Cell::new(4, 4), // stuck
        Cell::new(4, 5), // next to it
        Cell::new(3, 4), // next to it, busy
        Cell::new(5, 5), // two steps away
        Cell::new(0, 0), // outside
    ];
    let goals = [
        Cell::new(4, 6),
        Cell::new(0, 8),
        Cell::new(8, 8),
        Cell::new(6, 4),
        Cell::new(1, 0),
    ];
    let busy = [false, false, true, false, false];
    let (outcome, plan) = plan(&grid, &positions, &goals, &busy, 0, 2, 5);
    assert_eq!(outcome, EscapeOutcome::Planned);
    // The first group tried is agent 0 and its nearest neighbour, which suffices here; a
    // larger one would add agent 3 (two steps away), never the busy agent 2 or agent 4 outside.
    assert_eq!(plan.members(), [0, 1]);
    // Agent 0's goal lies inside the window; agent 1's lies outside: it comes back.
    assert_eq!(plan.targets(), [goals[0], positions[1]]);
    let end = execute(&grid, &positions, &plan);
    assert_eq!(members_at(&plan, &end), plan.targets());
}

#[test]
fn the_same_seed_gives_the_same_plan() {
    let grid = grid_from(&[".......", ".@@@@@.", "......."]);
    // Agents keep their cyclic order on a ring: these goals keep it too.
    let positions = [Cell::new(0, 2), Cell::new(0, 4), Cell::new(2, 3)];
    let goals = [Cell::new(0, 5), Cell::new(0, 1), Cell::new(0, 3)];
    let moves = |seed| {
        let (outcome, plan) = plan(&grid, &positions, &goals, &[false; 3], 0, 8, seed);
        assert_eq!(outcome, EscapeOutcome::Planned);
        (0..plan.steps())
            .map(|t| plan.moves(t).unwrap().to_vec())
            .collect::<Vec<_>>()
    };
    assert_eq!(moves(11), moves(11));
}

#[test]
fn a_search_larger_than_its_scratch_runs_out_of_memory() {
    let grid = grid_from(&[".....", "..@@@", "....."]);
    let positions = [Cell::new(0, 4), Cell::new(0, 2)];
    let goals = [Cell::new(0, 2), Cell::new(0, 4)];
    let stuck_field = field(&grid, goals[0]);
    let request = EscapeRequest {
        positions: &positions,
        goals: &goals,
        busy: &[false; 2],
        stuck: 0,
        stuck_field: &stuck_field,
        radius: 8,
        seed: 1,
    };
    let mut plan = EscapePlan::new();
    let mut scratch = Box::new(EscapeScratch::new());
    let mut small = [SearchSlot::EMPTY; 2];
    assert_eq!(
        plan_escape(&grid, &request, &mut scratch, &mut small, &mut plan),
        Ok(EscapeOutcome::OutOfMemory)
    );
    assert!(scratch.nodes_used() <= 2);
    assert_eq!(
        plan_escape(&grid, &request, &mut scratch, &mut [], &mut plan),
        Err(Error::BufferTooSmall { needed: 1, got: 0 })
    );
}

#[test]
fn bad_requests_are_refused() {
    let grid = grid_from(&["....."]);
    let positions = [Cell::new(0, 0), Cell::new(0, 4)];
    let goals = [Cell::new(0, 2), Cell::new(0, 3)];
    let stuck_field = field(&grid, goals[0]);
    let good = EscapeRequest {
        positions: &positions,
        goals: &goals,
        busy: &[false; 2],
        stuck: 0,
        stuck_field: &stuck_field,
        radius: 4,
        seed: 1,
    };
    let mut scratch = Box::new(EscapeScratch::new());
    let mut memory = vec![SearchSlot::EMPTY; 64];
    let mut plan = EscapePlan::new();
    let mut run = |request: EscapeRequest<'_>| plan_escape(&grid, &request, &mut scratch, &mut memory, &mut plan);
    assert_eq!(run(good), Ok(EscapeOutcome::Planned));
    assert!(matches!(
        run(EscapeRequest { radius: 32, ..good }),
        Err(Error::InvalidConfig(_))
    ));
    assert!(matches!(
        run(EscapeRequest { stuck: 2, ..good }),
        Err(Error::InvalidConfig(_))
    ));
    assert_eq!(
        run(EscapeRequest { busy: &[false], ..good }),
        Err(Error::LengthMismatch { agents: 2, got: 1 })
    );
    assert_eq!(
        run(EscapeRequest {
            stuck_field: &stuck_field[..3],
            ..good
        }),
        Err(Error::BufferTooSmall { needed: 5, got: 3 })
    );
    let blocked = [Cell::new(0, 0), Cell::new(0, 0)];
    assert!(matches!(
        run(EscapeRequest {
            positions: &blocked,
            ..good
        }),
        Err(Error::DuplicatePosition { .. })
    ));
}

#[test]
fn the_stuck_agent_keeps_its_cell_from_a_member_bound_for_it() {
    // A case the property test below found. Agent 14 is stuck at (3, 2) with its goal (6, 2)
    // outside a window of radius 1, and member 4's goal is (3, 2): every other cell of the
    // window but one is farther from agent 14's goal. The stuck agent's target comes first, so
    // the plan never moves it farther from its goal to let a neighbour home.
    let grid = grid_from(&[
        "@.....@", "..@..@@", "@....@.", "@......", ".......", "....@@.", "@.....@",
    ]);
    let cells = |list: &[(u16, u16)]| -> Vec<Cell> { list.iter().map(|&(r, c)| Cell::new(r, c)).collect() };
    let positions = cells(&[
        (0, 3),
        (4, 6),
        (4, 3),
        (1, 4),
        (3, 1),
        (1, 3),
        (0, 1),
        (3, 5),
        (4, 0),
        (2, 1),
        (6, 2),
        (5, 3),
        (3, 6),
        (4, 2),
        (3, 2),
    ]);
    let goals = cells(&[
        (1, 3),
        (3, 5),
        (2, 6),
        (3, 3),
        (3, 2),
        (5, 2),
        (5, 1),
        (1, 1),
        (2, 1),
        (2, 4),
        (4, 6),
        (0, 4),
        (5, 0),
        (0, 5),
        (6, 2),
    ]);
    let mut busy = [false; 15];
    busy[7] = true;
    busy[11] = true;
    let (outcome, plan) = plan(&grid, &positions, &goals, &busy, 14, 1, 619868749690788095);
    assert_eq!(outcome, EscapeOutcome::Planned);
    // With the cell below it (agent 13's) in the group, agent 14 comes a step closer.
    assert_eq!(plan.targets()[0], Cell::new(4, 2));
    let end = execute(&grid, &positions, &plan);
    let stuck_field = field(&grid, goals[14]);
    let distance = |c: Cell| stuck_field[grid.index(c).unwrap()];
    assert!(distance(end[14]) < distance(positions[14]));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// On random maps and teams, every plan is executable (free cells, no vertex or swap
    /// conflict, the others standing still), ends with every member on its target, targets
    /// distinct, a member whose goal lies in the window on its goal where it is planned to be,
    /// and the stuck agent no farther from its goal than it started.
    #[test]
    fn every_plan_is_executable_and_ends_on_its_targets(
        (grid, _) in arb_grid(3),
        seed in any::<u64>(),
        radius in 1u16..8,
    ) {
        let mut rng = Rng(seed);
        let free = shuffled_free_cells(&grid, &mut rng);
        prop_assume!(free.len() >= 2);
        let agents = rng.int(1, (free.len() / 2).min(ESCAPE_AGENTS + 4));
        let positions = free[..agents].to_vec();
        let mut goals = shuffled_free_cells(&grid, &mut rng);
        goals.truncate(agents);
        let busy: Vec<bool> = (0..agents).map(|_| rng.below(6) == 0).collect();
        let stuck = rng.below(agents);
        let (outcome, plan) = plan(&grid, &positions, &goals, &busy, stuck, radius, seed);
        if outcome == EscapeOutcome::Planned {
            prop_assert_eq!(usize::from(plan.members()[0]), stuck);
            prop_assert!(plan.members().iter().skip(1).all(|&m| !busy[usize::from(m)]));
            let end = execute(&grid, &positions, &plan);
            prop_assert_eq!(members_at(&plan, &end), plan.targets());
            let targets: HashSet<Cell> = plan.targets().iter().copied().collect();
            prop_assert_eq!(targets.len(), plan.members().len());
            let stuck_field = field(&grid, goals[stuck]);
            let distance = |c: Cell| stuck_field[grid.index(c).unwrap()];
            prop_assert!(distance(end[stuck]) <= distance(positions[stuck]));
        }
    }
}

#[test]
fn the_memory_costs_are_as_documented() {
    // The module's "Memory" section: a slot is 356 bytes, the scratch about 150 KiB.
    assert_eq!(size_of::<SearchSlot>(), 356);
    let scratch = size_of::<EscapeScratch>();
    assert!((140 * 1024..160 * 1024).contains(&scratch), "{scratch} bytes");
}
