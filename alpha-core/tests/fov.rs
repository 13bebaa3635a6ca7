//! The local view (field of view and goal vector) and the valid-action list, against
//! hand-computed values and invariants.

mod common;

use alpha_core::capacity::{FOV_SIZE, MAX_AGENTS};
use alpha_core::fov::{
    CHANNEL_AGENTS, CHANNEL_OBSTACLES, CHANNEL_OTHER_GOALS, CHANNEL_OWN_GOAL, FOV_RADIUS, FovPlane, project_offset,
};
use alpha_core::{Action, Cell, Error, HostGrid, LocalView, ValidActions, local_view, valid_actions};
use common::{arb_grid, grid_from};
use proptest::prelude::*;

const R: i32 = FOV_RADIUS as i32;

fn plane_where(f: impl Fn(usize, usize) -> bool) -> FovPlane {
    let mut p = [[0u8; FOV_SIZE]; FOV_SIZE];
    for (i, line) in p.iter_mut().enumerate() {
        for (j, e) in line.iter_mut().enumerate() {
            *e = u8::from(f(i, j));
        }
    }
    p
}

fn ones(p: &FovPlane) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    for (i, line) in p.iter().enumerate() {
        for (j, e) in line.iter().enumerate() {
            if *e != 0 {
                v.push((i, j));
            }
        }
    }
    v
}

fn view(g: &HostGrid, ego: Cell, goal: Cell, others: &[(Cell, Cell)]) -> LocalView {
    local_view(g, ego, goal, Action::Wait, others).unwrap()
}

#[test]
fn off_map_is_obstacle_at_corners_and_edges() {
    let g = HostGrid::new(20, 30).unwrap();
    type Expected = fn(usize, usize) -> bool;
    let cases: [(Cell, Expected); 8] = [
        (Cell::new(0, 0), |i, j| i < 4 || j < 4),
        (Cell::new(0, 29), |i, j| i < 4 || j > 4),
        (Cell::new(19, 0), |i, j| i > 4 || j < 4),
        (Cell::new(19, 29), |i, j| i > 4 || j > 4),
        (Cell::new(0, 12), |i, _| i < 4),
        (Cell::new(19, 12), |i, _| i > 4),
        (Cell::new(8, 0), |_, j| j < 4),
        (Cell::new(8, 29), |_, j| j > 4),
    ];
    for (ego, expected) in cases {
        let v = view(&g, ego, ego, &[]);
        assert_eq!(v.channels[CHANNEL_OBSTACLES], plane_where(expected), "ego {ego:?}");
    }
    // One cell in from the corner: a single off-map row and column.
    let v = view(&g, Cell::new(2, 1), Cell::new(2, 1), &[]);
    assert_eq!(v.channels[CHANNEL_OBSTACLES], plane_where(|i, j| i < 2 || j < 3));
    // In the middle of a big map: nothing.
    let v = view(&g, Cell::new(10, 15), Cell::new(10, 15), &[]);
    assert_eq!(ones(&v.channels[CHANNEL_OBSTACLES]), vec![]);
}

#[test]
fn small_map_and_obstacles() {
    // A 3 × 3 map with the ego in the middle: everything but the 3 × 3 centre is off the map,
    // and the one obstacle at (0, 2) is at offset (−1, +1) → [3][5].
    let g = grid_from(&["..@", "...", "..."]);
    let v = view(&g, Cell::new(1, 1), Cell::new(1, 1), &[]);
    let expected = plane_where(|i, j| i.abs_diff(4) > 1 || j.abs_diff(4) > 1 || (i, j) == (3, 5));
    assert_eq!(v.channels[CHANNEL_OBSTACLES], expected);
    // A 1-wide corridor map.
    let g = grid_from(&["....@....."]);
    let v = view(&g, Cell::new(0, 2), Cell::new(0, 2), &[]);
    assert_eq!(
        v.channels[CHANNEL_OBSTACLES],
        plane_where(|i, j| i != 4 || j < 2 || j == 6)
    );
}

#[test]
fn self_and_own_goal() {
    let g = HostGrid::new(20, 20).unwrap();
    let ego = Cell::new(10, 10);
    // Own goal inside: 3 up, 2 right → [1][6].
    let v = view(&g, ego, Cell::new(7, 12), &[]);
    assert_eq!(ones(&v.channels[CHANNEL_AGENTS]), vec![(4, 4)]);
    assert_eq!(ones(&v.channels[CHANNEL_OWN_GOAL]), vec![(1, 6)]);
    assert_eq!(ones(&v.channels[CHANNEL_OTHER_GOALS]), vec![]);
    // Own goal on the border, then just outside: marked, then not (not projected).
    let v = view(&g, ego, Cell::new(14, 6), &[]);
    assert_eq!(ones(&v.channels[CHANNEL_OWN_GOAL]), vec![(8, 0)]);
    let v = view(&g, ego, Cell::new(15, 6), &[]);
    assert_eq!(ones(&v.channels[CHANNEL_OWN_GOAL]), vec![]);
    // On the goal: marked at the centre.
    let v = view(&g, ego, ego, &[]);
    assert_eq!(ones(&v.channels[CHANNEL_OWN_GOAL]), vec![(4, 4)]);
}

#[test]
fn projection_rule_by_hand() {
    for (offset, projected) in [
        ((0, 0), (0, 0)),
        ((4, -4), (4, -4)),
        ((-3, 2), (-3, 2)),
        ((10, 0), (4, 0)),
        ((0, -5), (0, -4)),
        ((6, 3), (4, 2)),
        ((8, 1), (4, 1)),
        ((-8, 1), (-4, 1)),
        ((8, -1), (4, -1)),
        ((9, 1), (4, 0)),
        ((-7, 12), (-2, 4)),
        ((-8, -12), (-3, -4)),
        ((-20, -20), (-4, -4)),
        ((5, 5), (4, 4)),
        ((16, 2), (4, 1)),
        ((-16, -2), (-4, -1)),
        ((65_535, -65_535), (4, -4)),
        ((-65_535, 1), (-4, 0)),
    ] {
        assert_eq!(project_offset(offset.0, offset.1), projected, "offset {offset:?}");
    }
}

#[test]
fn other_agents_goals_inside_outside_and_projected() {
    let g = HostGrid::new(41, 41).unwrap();
    let ego = Cell::new(20, 20);
    let others = [
        // Visible, goal inside at offset (−2, −3) → [2][1].
        (Cell::new(21, 21), Cell::new(18, 17)),
        // Visible, goal at offset (10, 5) → (4, 2) → [8][6].
        (Cell::new(21, 22), Cell::new(30, 25)),
        // Visible, goal at offset (−8, −12) → (−3, −4) → [1][0].
        (Cell::new(19, 18), Cell::new(12, 8)),
        // Visible, goal at offset (0, 20) → (0, 4) → [4][8].
        (Cell::new(24, 24), Cell::new(20, 40)),
        // Visible, goal at offset (16, 2) → (4, 1) → [8][5].
        (Cell::new(16, 16), Cell::new(36, 22)),
        // Not visible (offset (5, 0)): neither it nor its goal (inside the view) is marked.
        (Cell::new(25, 20), Cell::new(21, 19)),
    ];
    let v = view(&g, ego, Cell::new(0, 0), &others);
    let mut agents = ones(&v.channels[CHANNEL_AGENTS]);
    agents.sort();
    assert_eq!(agents, vec![(0, 0), (3, 2), (4, 4), (5, 5), (5, 6), (8, 8)]);
    let mut goals = ones(&v.channels[CHANNEL_OTHER_GOALS]);
    goals.sort();
    assert_eq!(goals, vec![(1, 0), (2, 1), (4, 8), (8, 5), (8, 6)]);
    assert_eq!(
        ones(&v.channels[CHANNEL_OWN_GOAL]),
        vec![],
        "own goal (0, 0) is outside"
    );
}

#[test]
fn goal_vector_on_and_off_goal() {
    let g = HostGrid::new(30, 30).unwrap();
    let ego = Cell::new(10, 10);
    let v = local_view(&g, ego, ego, Action::Left, &[]).unwrap();
    assert_eq!(v.vector, [0.0, 0.0, 0.0, 3.0]);
    // Goal 3 rows down, 4 cols right: dx (cols) = 0.8, dy (rows, downwards) = 0.6, distance 5.
    let v = local_view(&g, ego, Cell::new(13, 14), Action::Down, &[]).unwrap();
    assert_eq!(v.vector, [0.8, 0.6, 5.0, 2.0]);
    // Goal straight up: dy = −1.
    let v = local_view(&g, ego, Cell::new(2, 10), Action::Wait, &[]).unwrap();
    assert_eq!(v.vector, [0.0, -1.0, 8.0, 0.0]);
    // Diagonal up-left.
    let v = local_view(&g, ego, Cell::new(0, 0), Action::Right, &[]).unwrap();
    let h = core::f32::consts::FRAC_1_SQRT_2;
    assert_eq!(v.vector, [-h, -h, (200f64).sqrt() as f32, 4.0]);
}

#[test]
fn local_view_caller_mistakes() {
    let g = grid_from(&["...", ".@.", "..."]);
    let c = Cell::new(0, 0);
    assert_eq!(
        local_view(&g, Cell::new(3, 0), c, Action::Wait, &[]),
        Err(Error::CellOutOfMap(Cell::new(3, 0)))
    );
    assert_eq!(
        local_view(&g, Cell::new(1, 1), c, Action::Wait, &[]),
        Err(Error::CellBlocked(Cell::new(1, 1)))
    );
    assert_eq!(
        local_view(&g, c, Cell::new(0, 3), Action::Wait, &[]),
        Err(Error::CellOutOfMap(Cell::new(0, 3)))
    );
    assert_eq!(
        local_view(&g, c, c, Action::Wait, &[(Cell::new(9, 9), c)]),
        Err(Error::CellOutOfMap(Cell::new(9, 9)))
    );
    assert_eq!(
        local_view(&g, c, c, Action::Wait, &[(c, Cell::new(0, 9))]),
        Err(Error::CellOutOfMap(Cell::new(0, 9)))
    );
    let crowd = vec![(c, c); MAX_AGENTS];
    assert_eq!(
        local_view(&g, c, c, Action::Wait, &crowd),
        Err(Error::TooManyAgents {
            agents: MAX_AGENTS + 1,
            capacity: MAX_AGENTS
        })
    );
    assert!(local_view(&g, c, c, Action::Wait, &crowd[1..]).is_ok());
}

#[test]
fn valid_actions_at_corners_and_obstacles() {
    let g = grid_from(&["...", ".@.", "..."]);
    let all = |v: ValidActions| v.to_array();
    // Top-left corner: wait, down, right.
    assert_eq!(
        all(valid_actions(&g, Cell::new(0, 0), None).unwrap()),
        [true, false, true, false, true]
    );
    // Bottom-right corner: wait, up, left.
    assert_eq!(
        all(valid_actions(&g, Cell::new(2, 2), None).unwrap()),
        [true, true, false, true, false]
    );
    // Top edge middle, obstacle below: wait, left, right.
    assert_eq!(
        all(valid_actions(&g, Cell::new(0, 1), None).unwrap()),
        [true, false, false, true, true]
    );
    // Left edge middle, obstacle to the right: wait, up, down.
    assert_eq!(
        all(valid_actions(&g, Cell::new(1, 0), None).unwrap()),
        [true, true, true, false, false]
    );
    // A cell walled in on a 1 × 1 map: only wait.
    let one = HostGrid::new(1, 1).unwrap();
    let v = valid_actions(&one, Cell::new(0, 0), None).unwrap();
    assert_eq!(v, ValidActions::ONLY_WAIT);
    assert_eq!((v.count(), v.bits()), (1, 1));
    assert_eq!(v.or_wait(Action::Up), Action::Wait);
    assert_eq!(
        valid_actions(&g, Cell::new(3, 0), None),
        Err(Error::CellOutOfMap(Cell::new(3, 0)))
    );
    assert_eq!(
        valid_actions(&g, Cell::new(1, 1), None),
        Err(Error::CellBlocked(Cell::new(1, 1)))
    );
}

#[test]
fn no_immediate_back_step() {
    let g = HostGrid::new(5, 5).unwrap();
    let here = Cell::new(2, 2);
    assert_eq!(valid_actions(&g, here, None).unwrap().count(), 5);
    // Came from the left: Left is forbidden, the rest allowed.
    let v = valid_actions(&g, here, Some(Cell::new(2, 1))).unwrap();
    assert_eq!(v.to_array(), [true, true, true, false, true]);
    assert_eq!(
        v.iter().collect::<Vec<_>>(),
        vec![Action::Wait, Action::Up, Action::Down, Action::Right]
    );
    assert_eq!(v.or_wait(Action::Left), Action::Wait);
    assert_eq!(v.or_wait(Action::Up), Action::Up);
    // Came from below.
    let v = valid_actions(&g, here, Some(Cell::new(3, 2))).unwrap();
    assert_eq!(v.to_array(), [true, true, false, true, true]);
    // A previous cell that is no neighbour (or the cell itself) forbids nothing.
    for previous in [Cell::new(0, 0), here] {
        assert_eq!(valid_actions(&g, here, Some(previous)).unwrap().count(), 5);
    }
    // Back-step and edge together: at (0, 0), came from (0, 1): only wait and down.
    let v = valid_actions(&g, Cell::new(0, 0), Some(Cell::new(0, 1))).unwrap();
    assert_eq!(v.to_array(), [true, false, true, false, false]);
}

proptest! {
    #[test]
    fn every_valid_move_is_free_in_map_and_not_back(
        (g, blocked) in arb_grid(1),
        pick in any::<prop::sample::Index>(),
        previous in proptest::option::of((0u16..13, 0u16..13)),
        back in any::<Option<prop::sample::Index>>(),
    ) {
        let free: Vec<usize> = (0..blocked.len()).filter(|i| !blocked[*i]).collect();
        prop_assume!(!free.is_empty());
        let cell = g.cell(free[pick.index(free.len())]).unwrap();
        // Half the time a real neighbour as the previous cell, else an arbitrary one.
        let previous = match back {
            Some(i) => {
                let n: Vec<Cell> = g.free_neighbours(cell).collect();
                if n.is_empty() { None } else { Some(n[i.index(n.len())]) }
            }
            None => previous.map(Cell::from),
        };
        let v = valid_actions(&g, cell, previous).unwrap();
        prop_assert!(v.is_valid(Action::Wait));
        for a in Action::MOVES {
            let target = g.step(cell, a);
            let ok = target.is_some_and(|t| g.is_free(t) && Some(t) != previous);
            prop_assert_eq!(v.is_valid(a), ok, "action {:?}", a);
            if v.is_valid(a) {
                let t = target.unwrap();
                prop_assert!(g.contains(t) && g.is_free(t) && Some(t) != previous);
            }
        }
        prop_assert_eq!(v.to_array().iter().filter(|b| **b).count(), v.count());
    }

    #[test]
    fn fov_matches_the_map_and_projections_hit_the_border(
        (g, blocked) in arb_grid(1),
        pick in any::<prop::sample::Index>(),
        goals in proptest::collection::vec(any::<prop::sample::Index>(), 0..6),
    ) {
        let free: Vec<usize> = (0..blocked.len()).filter(|i| !blocked[*i]).collect();
        prop_assume!(!free.is_empty());
        let ego = g.cell(free[pick.index(free.len())]).unwrap();
        let cells = g.cell_count();
        // Every other agent stands on the ego's cell (always visible) with an arbitrary goal.
        let others: Vec<(Cell, Cell)> = goals.iter().map(|i| (ego, g.cell(i.index(cells)).unwrap())).collect();
        let v = local_view(&g, ego, ego, Action::Wait, &others).unwrap();
        for i in 0..FOV_SIZE {
            for j in 0..FOV_SIZE {
                let row = i32::from(ego.row) + i as i32 - R;
                let col = i32::from(ego.col) + j as i32 - R;
                let on_map = row >= 0 && col >= 0 && (row as usize) < g.height() && (col as usize) < g.width();
                let obstacle = !on_map || !g.is_free(Cell::new(row as u16, col as u16));
                prop_assert_eq!(v.channels[CHANNEL_OBSTACLES][i][j], u8::from(obstacle));
            }
        }
        for &(_, goal) in &others {
            let (dr, dc) = (i32::from(goal.row) - i32::from(ego.row), i32::from(goal.col) - i32::from(ego.col));
            let (pr, pc) = project_offset(dr, dc);
            if dr.abs().max(dc.abs()) > R {
                prop_assert_eq!(pr.abs().max(pc.abs()), R);
            } else {
                prop_assert_eq!((pr, pc), (dr, dc));
            }
            // The projected cell is on the map and marked.
            let (row, col) = (i32::from(ego.row) + pr, i32::from(ego.col) + pc);
            prop_assert!(row >= 0 && col >= 0 && (row as usize) < g.height() && (col as usize) < g.width());
            prop_assert_eq!(v.channels[CHANNEL_OTHER_GOALS][(pr + R) as usize][(pc + R) as usize], 1);
        }
        prop_assert!(ones(&v.channels[CHANNEL_OTHER_GOALS]).len() <= others.len());
    }

    #[test]
    fn projection_stays_on_the_line(dr in -70_000i32..70_000, dc in -70_000i32..70_000) {
        let (pr, pc) = project_offset(dr, dc);
        let s = dr.abs().max(dc.abs());
        prop_assert!(pr.abs() <= R && pc.abs() <= R);
        if s > R {
            // Same signs, and within half a cell of the exact point R·d/s on the segment.
            prop_assert!(pr.signum() == dr.signum() || pr == 0);
            prop_assert!(pc.signum() == dc.signum() || pc == 0);
            let exact = |d: i32| f64::from(R) * f64::from(d) / f64::from(s);
            prop_assert!((f64::from(pr) - exact(dr)).abs() <= 0.5);
            prop_assert!((f64::from(pc) - exact(dc)).abs() <= 0.5);
        }
    }
}
