//! LaCAM / LaCAM* tests: every plan goes through an independent validator written here.

use std::time::Duration;

use alpha_core::{Cell, HostGrid};
use alpha_train::expert::lacam::{LacamConfig, Switches, first_successor, solve, solve_observed};
use alpha_train::expert::validate::validate as checked;
use alpha_train::expert::{Plan, SolveOutcome};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::{Instance, InstanceError, sample_instance};
use alpha_train::policy::GoalFields;
use proptest::prelude::*;

mod common;
use common::{benchmark_instance, ladder_instances, shared_map_names, sum_of_costs};

/// Panics unless `plan` is a valid solution of `instance` on `grid`.
fn validate(grid: &HostGrid, instance: &Instance, plan: &Plan) {
    let n = instance.agents();
    assert_eq!(plan.paths.len(), n, "one path per agent");
    let len = plan.paths.first().map_or(1, Vec::len);
    assert!(len >= 1, "empty path");
    for (i, path) in plan.paths.iter().enumerate() {
        assert_eq!(path.len(), len, "agent {i}: paths of unequal length");
        assert_eq!(path[0], instance.starts()[i], "agent {i}: wrong start");
        assert_eq!(path[len - 1], instance.goals()[i], "agent {i}: wrong goal");
        for (t, &c) in path.iter().enumerate() {
            assert!(grid.is_free(c), "agent {i} at t={t} on a blocked cell {c:?}");
        }
        for (t, w) in path.windows(2).enumerate() {
            assert!(w[0].manhattan(w[1]) <= 1, "agent {i}: jump at t={t}");
        }
    }
    for t in 0..len {
        let mut seen = std::collections::HashMap::new();
        for (i, path) in plan.paths.iter().enumerate() {
            if let Some(j) = seen.insert(path[t], i) {
                panic!("vertex conflict between {j} and {i} at t={t}");
            }
        }
        if t + 1 < len {
            for (i, a) in plan.paths.iter().enumerate() {
                for (j, b) in plan.paths.iter().enumerate().skip(i + 1) {
                    assert!(
                        !(a[t] == b[t + 1] && a[t + 1] == b[t]),
                        "swap conflict between {i} and {j} at t={t}"
                    );
                }
            }
        }
    }
}

fn config(star: bool, ms: u64, seed: u64) -> LacamConfig {
    LacamConfig {
        star,
        ..LacamConfig::new(Duration::from_millis(ms), seed)
    }
}

/// A grid with every cell blocked except `free`.
fn grid_with(height: usize, width: usize, free: &[Cell]) -> HostGrid {
    let mut grid = HostGrid::new(height, width).unwrap();
    for r in 0..height {
        for c in 0..width {
            let cell = Cell::new(r as u16, c as u16);
            grid.set_blocked(cell, !free.contains(&cell)).unwrap();
        }
    }
    grid
}

#[test]
fn swap_in_dead_end_corridor_has_no_solution() {
    let corridor: Vec<Cell> = (0..4).map(|c| Cell::new(0, c)).collect();
    let grid = grid_with(1, 4, &corridor);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 1), Cell::new(0, 2)],
        vec![Cell::new(0, 2), Cell::new(0, 1)],
    )
    .unwrap();
    for star in [false, true] {
        let report = solve(&grid, &instance, &config(star, 5_000, 1));
        assert_eq!(report.outcome, SolveOutcome::NoSolution, "star={star}");
    }
}

#[test]
fn swap_with_side_pocket_is_solved() {
    let mut free: Vec<Cell> = (0..5).map(|c| Cell::new(0, c)).collect();
    free.push(Cell::new(1, 2));
    let grid = grid_with(2, 5, &free);
    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 0), Cell::new(0, 4)],
        vec![Cell::new(0, 4), Cell::new(0, 0)],
    )
    .unwrap();
    for star in [false, true] {
        let report = solve(&grid, &instance, &config(star, 2_000, 3));
        let SolveOutcome::Solved(plan) = report.outcome else {
            panic!("star={star}: {:?}", report.outcome);
        };
        validate(&grid, &instance, &plan);
        if star {
            // Optimal: one agent waits in the pocket; 4 + 6 = 10 or thereabouts, never above 12.
            assert!(sum_of_costs(&plan) <= 12, "soc {}", sum_of_costs(&plan));
        }
    }
}

#[test]
fn trivial_instances() {
    let grid = HostGrid::new(3, 3).unwrap();
    let at_goal = Instance::new(&grid, vec![Cell::new(0, 0)], vec![Cell::new(0, 0)]).unwrap();
    let report = solve(&grid, &at_goal, &config(true, 500, 0));
    assert_eq!(
        report.outcome,
        SolveOutcome::Solved(Plan {
            paths: vec![vec![Cell::new(0, 0)]]
        })
    );
    let mut walled = grid.clone();
    for c in [Cell::new(0, 1), Cell::new(1, 0), Cell::new(1, 1)] {
        walled.set_blocked(c, true).unwrap();
    }
    let unreachable = Instance::new(&walled, vec![Cell::new(0, 0)], vec![Cell::new(2, 2)]);
    assert!(matches!(unreachable, Err(InstanceError::Unreachable { agent: 0, .. })));
    // An instance of another map is reported as such, not as "no solution".
    let open = Instance::new(&grid, vec![Cell::new(0, 0)], vec![Cell::new(2, 2)]).unwrap();
    let report = solve(&walled, &open, &config(false, 500, 0));
    assert!(
        matches!(
            report.outcome,
            SolveOutcome::InvalidInstance(InstanceError::Unreachable { agent: 0, .. })
        ),
        "{:?}",
        report.outcome
    );
}

#[test]
fn every_map_valid_plan_or_timeout() {
    let maps = shared_map_names();
    assert!(!maps.is_empty(), "no maps");
    let mut solved = 0;
    let mut total = 0;
    for map in &maps {
        for scen in 1..=3 {
            for agents in [10, 50] {
                let (grid, instance) = benchmark_instance(map, scen, agents);
                let report = solve(&grid, &instance, &config(false, 1_000, scen.into()));
                total += 1;
                match report.outcome {
                    SolveOutcome::Solved(plan) => {
                        validate(&grid, &instance, &plan);
                        solved += 1;
                    }
                    SolveOutcome::Timeout => {
                        assert!(report.elapsed >= Duration::from_millis(1_000));
                        eprintln!("{map} scen {scen} {agents} agents: timeout");
                    }
                    SolveOutcome::NoSolution => panic!("{map} scen {scen}: NoSolution"),
                    SolveOutcome::InvalidInstance(e) => panic!("{map} scen {scen}: {e}"),
                }
            }
        }
    }
    eprintln!("solved {solved}/{total}");
    assert!(solved * 10 >= total * 9, "solved only {solved}/{total}");
}

#[test]
fn time_limit_respected() {
    let (grid, instance) = benchmark_instance("room-64-64-8", 1, 1000);
    for star in [false, true] {
        let limit = Duration::from_millis(20);
        let report = solve(
            &grid,
            &instance,
            &LacamConfig {
                star,
                ..LacamConfig::new(limit, 0)
            },
        );
        // The margin covers what runs before the first clock check (1000 goal fields, the first
        // PIBT step) in the test profile while other tests load both cores: up to 122 ms was
        // seen. Without the limit LaCAM* refines for seconds.
        assert!(
            report.elapsed <= limit + Duration::from_millis(400),
            "elapsed {:?}",
            report.elapsed
        );
        if let SolveOutcome::Solved(plan) = &report.outcome {
            validate(&grid, &instance, plan);
        } else {
            assert_eq!(report.outcome, SolveOutcome::Timeout);
        }
    }
}

#[test]
fn same_seed_same_plan() {
    let (grid, instance) = benchmark_instance("random-32-32-20", 2, 50);
    let a = solve(&grid, &instance, &config(false, 5_000, 7));
    let b = solve(&grid, &instance, &config(false, 5_000, 7));
    assert!(matches!(a.outcome, SolveOutcome::Solved(_)));
    assert_eq!(a.outcome, b.outcome);
    assert_eq!(a.expanded, b.expanded);
    let c = solve(&grid, &instance, &config(false, 5_000, 8));
    if let SolveOutcome::Solved(plan) = &c.outcome {
        validate(&grid, &instance, plan);
    }
}

#[test]
fn star_no_worse_than_plain() {
    for (map, scen, agents) in [
        ("random-32-32-10", 1, 20),
        ("room-32-32-4", 1, 20),
        ("empty-32-32", 2, 30),
    ] {
        let (grid, instance) = benchmark_instance(map, scen, agents);
        let plain = solve(&grid, &instance, &config(false, 2_000, 1));
        let star = solve(&grid, &instance, &config(true, 300, 1));
        let (SolveOutcome::Solved(p), SolveOutcome::Solved(s)) = (&plain.outcome, &star.outcome) else {
            panic!("{map}: {:?} / {:?}", plain.outcome, star.outcome);
        };
        validate(&grid, &instance, p);
        validate(&grid, &instance, s);
        let (cp, cs) = (sum_of_costs(p), sum_of_costs(s));
        eprintln!("{map} scen {scen} {agents}: LaCAM {cp}, LaCAM* {cs}");
        assert!(cs <= cp, "{map}: LaCAM* {cs} > LaCAM {cp}");
    }
}

#[test]
fn lacam_star_reports_each_better_plan_and_returns_the_last() {
    let (grid, instance) = benchmark_instance("room-32-32-4", 1, 32);
    let mut heard = Vec::new();
    // Plain LaCAM*'s first plan leaves room to improve (a scattered one may not, in 0.5 s).
    let plain_star = switched(true, 500, 1, Switches::OFF);
    let report = solve_observed(&grid, &instance, &plain_star, &mut |step| {
        heard.push(step.sum_of_costs);
    });
    let SolveOutcome::Solved(plan) = report.outcome else {
        panic!("{:?}", report.outcome);
    };
    validate(&grid, &instance, &plan);
    assert!(heard.len() >= 2, "the refinement improved nothing: {heard:?}");
    assert!(heard.windows(2).all(|w| w[1] < w[0]), "{heard:?}");
    assert_eq!(heard.last(), Some(&sum_of_costs(&plan)));
    let mut first = Vec::new();
    solve_observed(&grid, &instance, &config(false, 500, 1), &mut |step| {
        first.push(step.sum_of_costs)
    });
    assert_eq!(first.len(), 1, "LaCAM reports its one plan");
}

/// The settings of the lacam3 techniques tried by the tests below: each alone and both.
const SWITCHES: [Switches; 4] = [
    Switches::OFF,
    Switches {
        scatter: true,
        monte_carlo: 1,
    },
    Switches {
        scatter: false,
        monte_carlo: 4,
    },
    Switches {
        scatter: true,
        monte_carlo: 4,
    },
];

/// LaCAM (first solution, or LaCAM* when `star`) with `switches`.
fn switched(star: bool, ms: u64, seed: u64, switches: Switches) -> LacamConfig {
    LacamConfig {
        star,
        switches,
        ..LacamConfig::new(Duration::from_millis(ms), seed)
    }
}

#[test]
fn scattered_and_monte_carlo_plans_pass_the_validator() {
    for (kind, size, agents) in [
        (MapKind::Room, 20, 24),
        (MapKind::Random, 24, 40),
        (MapKind::Maze, 20, 12),
        (MapKind::Warehouse, 30, 30),
    ] {
        for seed in 0..3u64 {
            let grid = generate(kind, size, seed).unwrap();
            let instance = sample_instance(&grid, agents, seed).unwrap();
            for switches in SWITCHES {
                // LaCAM* refines until its limit: a short one keeps the test fast, and may run
                // out before the first plan on a loaded machine.
                for (star, ms) in [(false, 5_000), (true, 100)] {
                    let report = solve(&grid, &instance, &switched(star, ms, seed, switches));
                    let plan = match report.outcome {
                        SolveOutcome::Solved(plan) => plan,
                        SolveOutcome::Timeout if star => continue,
                        other => panic!("{kind} {size} seed {seed} {switches:?}: {other:?}"),
                    };
                    validate(&grid, &instance, &plan);
                    checked(&grid, &instance, &plan).unwrap();
                }
            }
        }
    }
}

#[test]
fn same_seed_same_plan_with_the_switches_on() {
    let (grid, instance) = benchmark_instance("room-32-32-4", 1, 64);
    for switches in &SWITCHES[1..] {
        let a = solve(&grid, &instance, &switched(false, 10_000, 5, *switches));
        let b = solve(&grid, &instance, &switched(false, 10_000, 5, *switches));
        assert!(
            matches!(a.outcome, SolveOutcome::Solved(_)),
            "{switches:?}: {:?}",
            a.outcome
        );
        assert_eq!(a.outcome, b.outcome, "{switches:?}");
        assert_eq!(a.expanded, b.expanded, "{switches:?}");
        let first = first_successor(&grid, &instance, &switched(false, 10_000, 5, *switches)).unwrap();
        let again = first_successor(&grid, &instance, &switched(false, 10_000, 5, *switches)).unwrap();
        assert!(first.is_some(), "{switches:?}");
        assert_eq!(first, again, "{switches:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Monte-Carlo generation keeps the best of its PIBT runs, the first of which is the one
    /// plain LaCAM makes (same seed, same random stream): its successor is never farther from
    /// the goals.
    #[test]
    fn monte_carlo_successor_is_never_farther_from_the_goals(
        kind in prop::sample::select(vec![MapKind::Room, MapKind::Random, MapKind::Maze]),
        size in 10usize..=24,
        agents in 2usize..=40,
        samples in 2usize..=8,
        scatter in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let grid = generate(kind, size, seed).unwrap();
        let Ok(instance) = sample_instance(&grid, agents, seed) else {
            return Ok(()); // a map with too few free cells for the team
        };
        let fields = GoalFields::new(&grid, instance.goals()).unwrap();
        let distance = |cells: &[Cell]| -> u64 { fields.path_lengths(&grid, cells).iter().map(|&d| u64::from(d)).sum() };
        let plain = first_successor(&grid, &instance, &switched(false, 10_000, seed, Switches { scatter, monte_carlo: 1 })).unwrap();
        let sampled = first_successor(&grid, &instance, &switched(false, 10_000, seed, Switches { scatter, monte_carlo: samples })).unwrap();
        match (plain, sampled) {
            (Some(p), Some(s)) => prop_assert!(distance(&s) <= distance(&p), "{} > {}", distance(&s), distance(&p)),
            (None, _) => {}
            (Some(_), None) => prop_assert!(false, "plain PIBT found a successor, Monte-Carlo none"),
        }
    }
}

/// LaCAM's first solution (its default switches) on scenario 1 of every shared map at every size
/// of its ladder, each plan through the validator. In the test profile (`cargo test`) on the
/// 2-core development machine it takes about 3 s.
#[test]
fn every_shared_map_and_ladder_size_gives_a_valid_plan() {
    for (map, agents, grid, instance) in ladder_instances() {
        let report = solve(&grid, &instance, &LacamConfig::new(Duration::from_secs(30), 0));
        let SolveOutcome::Solved(plan) = report.outcome else {
            panic!("{map} scenario 1, {agents} agents: {:?}", report.outcome);
        };
        validate(&grid, &instance, &plan);
        checked(&grid, &instance, &plan).unwrap_or_else(|e| panic!("{map} {agents}: {e}"));
        eprintln!("{map} {agents}: {:?}", report.elapsed);
    }
}
