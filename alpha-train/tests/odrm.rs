//! ODrM* (`alpha_train::expert::odrm`): hand-drawn instances with known optimal sum of costs,
//! inflation bound, recursive collision sets, time limit, and MovingAI benchmark maps. Every plan goes through the
//! independent validator below.

use std::time::{Duration, Instant};

use alpha_core::{Cell, HostGrid};
use alpha_train::expert::odrm::{OdrmConfig, solve};
use alpha_train::expert::{Plan, SolveOutcome};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::{Instance, InstanceError, sample_instance};
use alpha_train::movingai::{MovingAiMap, Scenario};

mod common;
use common::{grid_from, maps_dir};

/// `(row, col)` of a start or goal.
type At = (u16, u16);

fn instance(grid: &HostGrid, pairs: &[(At, At)]) -> Instance {
    let starts = pairs.iter().map(|p| Cell::from(p.0)).collect();
    let goals = pairs.iter().map(|p| Cell::from(p.1)).collect();
    Instance::new(grid, starts, goals).unwrap()
}

/// Independent validator: panics on any violation; returns the sum of costs (an agent's cost is
/// the time it last arrives at its goal).
fn validate(grid: &HostGrid, inst: &Instance, plan: &Plan) -> u64 {
    let n = inst.agents();
    assert_eq!(plan.paths.len(), n, "one path per agent");
    if n == 0 {
        return 0;
    }
    let len = plan.paths[0].len();
    assert!(len >= 1);
    for (i, path) in plan.paths.iter().enumerate() {
        assert_eq!(path.len(), len, "agent {i}: paths of unequal length");
        assert_eq!(path[0], inst.starts()[i], "agent {i}: wrong start");
        assert_eq!(path[len - 1], inst.goals()[i], "agent {i}: does not end on its goal");
        for (t, c) in path.iter().enumerate() {
            assert!(
                grid.contains(*c) && grid.is_free(*c),
                "agent {i} at t={t} on {c:?}: blocked"
            );
        }
        for t in 1..len {
            assert!(
                path[t - 1].manhattan(path[t]) <= 1,
                "agent {i} t={t}: jump {:?} -> {:?}",
                path[t - 1],
                path[t]
            );
        }
    }
    for t in 0..len {
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (&plan.paths[i], &plan.paths[j]);
                assert_ne!(a[t], b[t], "vertex conflict agents {i},{j} at t={t}");
                if t > 0 {
                    assert!(
                        !(a[t] == b[t - 1] && b[t] == a[t - 1]),
                        "swap conflict agents {i},{j} at t={t}"
                    );
                }
            }
        }
    }
    plan.paths
        .iter()
        .zip(inst.goals())
        .map(|(path, goal)| {
            let off = path.iter().rposition(|c| c != goal);
            off.map_or(0, |t| t as u64 + 1)
        })
        .sum()
}

fn config(eps: f64, secs: u64) -> OdrmConfig {
    OdrmConfig {
        eps,
        time_limit: Duration::from_secs(secs),
    }
}

/// Solves, validates, returns the sum of costs; panics if not solved.
fn solved_cost(grid: &HostGrid, inst: &Instance, eps: f64) -> u64 {
    let report = solve(grid, inst, &config(eps, 10));
    match report.outcome {
        SolveOutcome::Solved(plan) => validate(grid, inst, &plan),
        other => panic!("not solved: {other:?}"),
    }
}

/// Two agents swap ends of a corridor with a one-cell side pocket above its middle.
///
/// ```text
/// @@.@@     A: (1,0) -> (1,4), B: (1,4) -> (1,0); individual distances 4 + 4 = 8.
/// .....
/// ```
/// On a line they cannot swap, so one agent (say A) must enter the pocket (0,2) and come back:
/// +2 moves, cost ≥ 6. A reaches (1,2) at t ≥ 2, so it is in the pocket at t ≥ 3; B cannot be
/// on (1,2) while A is there or before A has reached it (they would meet in the left half), so
/// B is on (1,2) at t ≥ 3 (following A out of it) and on its goal at t ≥ 5. Optimum ≥ 6 + 5 = 11,
/// reached by: A (1,0)(1,1)(1,2)(0,2)(1,2)(1,3)(1,4), B (1,4)(1,3)(1,3)(1,2)(1,1)(1,0).
/// Optimum 11 (also confirmed by a brute-force joint Dijkstra).
#[test]
fn side_pocket_swap_is_optimal() {
    let g = grid_from(&["@@.@@", "....."]);
    let inst = instance(&g, &[((1, 0), (1, 4)), ((1, 4), (1, 0))]);
    assert_eq!(solved_cost(&g, &inst, 1.0), 11);
    assert!(solved_cost(&g, &inst, 2.0) <= 22);
}

/// A corridor with a two-cell passing place above its middle.
///
/// ```text
/// @@..@@    A: (1,0) -> (1,5), B: (1,5) -> (1,0); distances 5 + 5 = 10.
/// ......
/// ```
/// One agent must leave row 1 to let the other pass: going up and coming back down is +2 moves,
/// so that agent costs ≥ 7 and the other ≥ 5: optimum ≥ 12. Reached without any wait:
/// A (1,0)(1,1)(1,2)(0,2)(0,3)(1,3)(1,4)(1,5), B (1,5)(1,4)(1,3)(1,2)(1,1)(1,0) — B enters (1,2)
/// at t=3 as A leaves it (following), and A comes down to (1,3) at t=5 after B left it at t=3.
/// Optimum 12 (confirmed by brute force).
#[test]
fn corridor_with_passing_place_is_optimal() {
    let g = grid_from(&["@@..@@", "......"]);
    let inst = instance(&g, &[((1, 0), (1, 5)), ((1, 5), (1, 0))]);
    assert_eq!(solved_cost(&g, &inst, 1.0), 12);
    assert!(solved_cost(&g, &inst, 2.0) <= 24);
}

/// Four agents cross a plus with arms of length 3, centre (3,3): two go down the vertical arm,
/// two right along the horizontal arm, one behind the other.
///
/// ```text
/// @@@.@@@   n1: (2,3) -> (6,3)  n2: (1,3) -> (5,3)
/// @@@.@@@   w1: (3,2) -> (3,6)  w2: (3,1) -> (3,5)
/// @@@.@@@   every distance is 4: lower bound 16.
/// .......
/// @@@.@@@
/// @@@.@@@
/// @@@.@@@
/// ```
/// Every agent passes the centre C, one agent at a time. If agent i is on C at time τ_i, its cost
/// is ≥ τ_i + d(C, goal_i) with d = 3 for n1, w1 and 2 for n2, w2: cost ≥ Σ τ_i + 10. The τ_i
/// are distinct and ≥ 1, so Σ τ_i ≥ 1 + 2 + 3 + 4 = 10: optimum ≥ 20. Reached by n1 on C at
/// t=1, n2 following at t=2 (both then go straight: cost 4 + 4), w1 waiting two steps and on C
/// at t=3 (cost 6), w2 waiting two steps, following w1 (cost 6): 20. Optimum 20 (confirmed by
/// brute force).
#[test]
fn four_agents_crossing_a_plus_is_optimal() {
    let g = grid_from(&[
        "@@@.@@@", "@@@.@@@", "@@@.@@@", ".......", "@@@.@@@", "@@@.@@@", "@@@.@@@",
    ]);
    let inst = instance(
        &g,
        &[((2, 3), (6, 3)), ((1, 3), (5, 3)), ((3, 2), (3, 6)), ((3, 1), (3, 5))],
    );
    assert_eq!(solved_cost(&g, &inst, 1.0), 20);
    assert!(solved_cost(&g, &inst, 2.0) <= 40);
}

/// An agent already on its goal that must step aside pays for its waits there: B sits on its
/// goal (1,1) and must let A through the 1-wide corridor by using the pocket (0,1).
///
/// ```text
/// @.@      A: (1,0) -> (1,2), B: (1,1) -> (1,1).
/// ...
/// ```
/// B steps up at t=1 (cost 1 for leaving), A passes to (1,1) at t=1 and (1,2) at t=2, B returns
/// at t=2: B's last arrival is t=2, A's t=2: optimum 4.
#[test]
fn leaving_the_goal_is_paid() {
    let g = grid_from(&["@.@", "..."]);
    let inst = instance(&g, &[((1, 0), (1, 2)), ((1, 1), (1, 1))]);
    assert_eq!(solved_cost(&g, &inst, 1.0), 4);
}

/// Four copies of the side-pocket swap (optimum 11 each), in separate pockets of one map.
///
/// ```text
/// @@.@@
/// .....    A_k: (r,0) -> (r,4), B_k: (r,4) -> (r,0), r = 3k + 1
/// @@@@@
/// @@.@@
/// .....
/// ...
/// ```
/// The four pairs never interact, so the optimum is 4 · 11 = 44. With recursive collision sets
/// the set becomes four disjoint pairs, each planned by a small two-agent sub-search; ODM\* with
/// one global set would branch all eight agents jointly.
#[test]
fn independent_pairs_are_split() {
    let rows = [
        "@@.@@", ".....", "@@@@@", "@@.@@", ".....", "@@@@@", "@@.@@", ".....", "@@@@@", "@@.@@", ".....",
    ];
    let g = grid_from(&rows);
    let mut pairs = Vec::new();
    for k in 0..4u16 {
        let r = 3 * k + 1;
        pairs.push(((r, 0), (r, 4)));
        pairs.push(((r, 4), (r, 0)));
    }
    let inst = instance(&g, &pairs);
    for eps in [1.0, 2.0] {
        let report = solve(&g, &inst, &config(eps, 10));
        eprintln!("independent pairs, eps {eps}: {} expanded", report.expanded);
        let cost = match report.outcome {
            SolveOutcome::Solved(plan) => validate(&g, &inst, &plan),
            other => panic!("not solved: {other:?}"),
        };
        if eps == 1.0 {
            assert_eq!(cost, 44);
        } else {
            assert!(cost <= 88);
        }
        assert!(report.expanded <= 2_000, "{} expanded", report.expanded);
    }
}

#[test]
fn trivial_and_unreachable() {
    let g = grid_from(&["...", "@@@", "..."]);
    let inst = instance(&g, &[((0, 0), (0, 0))]);
    assert_eq!(solved_cost(&g, &inst, 1.0), 0);
    let unreachable = Instance::new(&g, vec![Cell::new(0, 0)], vec![Cell::new(2, 0)]);
    assert!(matches!(unreachable, Err(InstanceError::Unreachable { agent: 0, .. })));
    // An instance of another map is reported as such, not as "no solution".
    let open = grid_from(&["...", "...", "..."]);
    let other = instance(&open, &[((0, 0), (2, 0))]);
    assert!(matches!(
        solve(&g, &other, &config(1.0, 1)).outcome,
        SolveOutcome::InvalidInstance(InstanceError::Unreachable { agent: 0, .. })
    ));
    let empty = Instance::new(&g, vec![], vec![]).unwrap();
    assert!(matches!(
        solve(&g, &empty, &config(1.0, 1)).outcome,
        SolveOutcome::Solved(_)
    ));
}

#[test]
fn time_limit_is_respected() {
    let g = generate(MapKind::Room, 32, 3).unwrap();
    let inst = sample_instance(&g, 60, 3).unwrap();
    let limit = Duration::from_millis(300);
    let cfg = OdrmConfig {
        eps: 1.0,
        time_limit: limit,
    };
    let t = Instant::now();
    let report = solve(&g, &inst, &cfg);
    let wall = t.elapsed();
    eprintln!(
        "hard instance: {:?} after {wall:?}, {} expanded",
        matches!(report.outcome, SolveOutcome::Timeout),
        report.expanded
    );
    // The margin covers the work between two clock checks (64 pops) and the set-up, in the
    // test profile while other tests load both cores (LaCAM's test once overshot by 102 ms).
    let margin = Duration::from_millis(400);
    assert!(report.elapsed <= limit + margin, "{:?}", report.elapsed);
    assert!(wall <= limit + margin, "{wall:?}");
    match report.outcome {
        SolveOutcome::Solved(plan) => {
            validate(&g, &inst, &plan);
        }
        SolveOutcome::Timeout => {}
        SolveOutcome::NoSolution => panic!("sampled instances are solvable"),
        SolveOutcome::InvalidInstance(e) => panic!("sampled instances are valid: {e}"),
    }
}

/// The eight MovingAI maps of the shared folder.
const MAPS: [&str; 8] = [
    "den312d",
    "empty-32-32",
    "maze-32-32-4",
    "random-32-32-10",
    "random-32-32-20",
    "room-32-32-4",
    "room-64-64-8",
    "warehouse-10-20-10-2-1",
];

/// Scenarios 1–3, 4 and 8 agents, eps = 2, 0.5 s: a valid plan or an honest timeout.
fn benchmark_map(name: &str) {
    let dir = maps_dir();
    let g = MovingAiMap::read(&dir.join(format!("{name}.map")))
        .unwrap()
        .grid()
        .unwrap();
    let cfg = OdrmConfig {
        eps: 2.0,
        time_limit: Duration::from_millis(500),
    };
    let (mut solved, mut timeouts) = (0, 0);
    for scen in 1..=3 {
        let s = Scenario::read(&dir.join(format!("{name}-random-{scen}.scen"))).unwrap();
        for agents in [4, 8] {
            let inst = s.instance(&g, agents).unwrap();
            let report = solve(&g, &inst, &cfg);
            assert!(
                report.elapsed <= cfg.time_limit + Duration::from_millis(400),
                "{name} scen {scen}, {agents} agents: {:?}",
                report.elapsed
            );
            match report.outcome {
                SolveOutcome::Solved(plan) => {
                    validate(&g, &inst, &plan);
                    solved += 1;
                }
                SolveOutcome::Timeout => {
                    eprintln!("{name} scen {scen}, {agents} agents: timeout");
                    timeouts += 1;
                }
                SolveOutcome::NoSolution => panic!("{name} scen {scen}, {agents} agents: no solution"),
                SolveOutcome::InvalidInstance(e) => panic!("{name} scen {scen}, {agents} agents: {e}"),
            }
        }
    }
    eprintln!("{name}: {solved} solved, {timeouts} timeouts");
    assert_eq!(solved + timeouts, 6);
}

#[test]
fn every_shared_map() {
    for name in MAPS {
        benchmark_map(name);
    }
}
