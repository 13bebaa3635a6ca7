//! LaCAM + LNS tests: refined plans are valid on the shared maps, the refinement never raises
//! the sum of costs, a seed and an iteration count fix the plan, and on a small instance the
//! refinement reaches ODrM\*'s optimum.

use std::time::Duration;

use alpha_core::{Cell, HostGrid};
use alpha_train::expert::deadline::Deadline;
use alpha_train::expert::lacam::{self, LacamConfig, Switches};
use alpha_train::expert::lns::{self, LnsConfig, Refined, Replanner, refine};
use alpha_train::expert::odrm::{self, OdrmConfig};
use alpha_train::expert::validate::{PlanError, metrics, validate};
use alpha_train::expert::{Improvement, Plan, SolveOutcome};
use alpha_train::instance::Instance;

mod common;
use common::{benchmark_instance, grid_from, ladder_instances};

/// LaCAM's first plan of `instance`, with the switches `lns::solve` gives LaCAM.
fn first_plan(grid: &HostGrid, instance: &Instance, seed: u64) -> Plan {
    let config = LacamConfig {
        switches: lns::DEFAULT_SWITCHES,
        ..LacamConfig::new(Duration::from_secs(10), seed)
    };
    match lacam::solve(grid, instance, &config).outcome {
        SolveOutcome::Solved(plan) => plan,
        other => panic!("LaCAM found no plan: {other:?}"),
    }
}

/// `iterations` LNS iterations on `plan` (the clock is far off), with every improvement heard.
fn refine_by_count(
    grid: &HostGrid,
    instance: &Instance,
    plan: &Plan,
    iterations: u64,
    seed: u64,
) -> (Refined, Vec<Improvement>) {
    refine_with(grid, instance, plan, iterations, seed, Replanner::default())
}

/// [`refine_by_count`] replanning with `replanner`.
fn refine_with(
    grid: &HostGrid,
    instance: &Instance,
    plan: &Plan,
    iterations: u64,
    seed: u64,
    replanner: Replanner,
) -> (Refined, Vec<Improvement>) {
    let config = LnsConfig {
        iterations: Some(iterations),
        replanner,
        ..LnsConfig::new(Duration::from_secs(60), seed)
    };
    let mut heard = Vec::new();
    let refined = refine(
        grid,
        instance,
        plan,
        &config,
        &Deadline::after(config.time_limit),
        &mut |step| {
            heard.push(step);
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (refined, heard)
}

fn soc(grid: &HostGrid, instance: &Instance, plan: &Plan) -> usize {
    metrics(grid, instance, plan)
        .unwrap_or_else(|e| panic!("invalid plan: {e}"))
        .sum_of_costs
}

/// Small instances of the shared maps: map, scenario, agents.
const SHARED: [(&str, u32, usize); 6] = [
    ("room-32-32-4", 1, 24),
    ("maze-32-32-4", 1, 12),
    ("random-32-32-20", 2, 24),
    ("den312d", 1, 16),
    ("warehouse-10-20-10-2-1", 1, 24),
    ("empty-32-32", 3, 32),
];

#[test]
fn refined_plans_pass_the_validator_and_never_cost_more() {
    for replanner in [Replanner::SpaceTimeAstar, Replanner::Sipp] {
        refined_plans_pass_the_validator_and_never_cost_more_with(replanner);
    }
}

fn refined_plans_pass_the_validator_and_never_cost_more_with(replanner: Replanner) {
    let mut improved = 0;
    for (map, scen, agents) in SHARED {
        let (grid, instance) = benchmark_instance(map, scen, agents);
        let plan = first_plan(&grid, &instance, 1);
        let before = soc(&grid, &instance, &plan);
        let (refined, heard) = refine_with(&grid, &instance, &plan, 60, 7, replanner);
        validate(&grid, &instance, &refined.plan).unwrap_or_else(|e| panic!("{map}: {e}"));
        let after = soc(&grid, &instance, &refined.plan);
        assert!(after <= before, "{map}: {before} -> {after}");
        // Every improvement heard is a strict drop, and the last one is the plan returned.
        let costs: Vec<usize> = heard.iter().map(|s| s.sum_of_costs).collect();
        assert!(costs.windows(2).all(|w| w[1] < w[0]), "{map}: {costs:?}");
        assert!(
            costs.first().is_none_or(|&c| c < before),
            "{map}: {costs:?} from {before}"
        );
        assert_eq!(costs.last().copied().unwrap_or(before), after, "{map}");
        assert_eq!(heard.len() as u64, refined.accepted, "{map}");
        if after < before {
            improved += 1;
        }
    }
    assert!(
        improved >= 4,
        "{replanner:?}: the refinement improved only {improved} of {} plans",
        SHARED.len()
    );
}

/// On several threads (rounds of one repair per thread, applied in thread order where they still
/// fit) every plan passes the validator and never costs more, every improvement heard is a
/// strict drop ending at the plan returned, and a seed, thread count and iteration count fix the
/// plan, however the threads were scheduled.
#[test]
fn a_parallel_refinement_is_valid_never_costs_more_and_a_seed_fixes_it() {
    let mut improved = 0;
    for (map, scen, agents) in SHARED {
        let (grid, instance) = benchmark_instance(map, scen, agents);
        let plan = first_plan(&grid, &instance, 2);
        let before = soc(&grid, &instance, &plan);
        for threads in [2, 3] {
            let run = || {
                let config = LnsConfig {
                    iterations: Some(45),
                    threads,
                    ..LnsConfig::new(Duration::from_secs(60), 11)
                };
                let mut heard = Vec::new();
                let refined = refine(
                    &grid,
                    &instance,
                    &plan,
                    &config,
                    &Deadline::after(config.time_limit),
                    &mut |step| heard.push(step.sum_of_costs),
                )
                .unwrap_or_else(|e| panic!("{e}"));
                (refined, heard)
            };
            let (refined, heard) = run();
            validate(&grid, &instance, &refined.plan).unwrap_or_else(|e| panic!("{map}, {threads} threads: {e}"));
            let after = soc(&grid, &instance, &refined.plan);
            assert!(after <= before, "{map}, {threads} threads: {before} -> {after}");
            assert!(
                heard.windows(2).all(|w| w[1] < w[0]) && heard.first().is_none_or(|&c| c < before),
                "{map}: {heard:?} from {before}"
            );
            assert_eq!(heard.last().copied().unwrap_or(before), after, "{map}");
            assert_eq!(heard.len() as u64, refined.accepted, "{map}");
            let optimal = metrics(&grid, &instance, &refined.plan).is_ok_and(|m| m.sum_of_costs == m.soc_lower_bound);
            assert!(
                refined.iterations == 45 || optimal,
                "{map}: {} iterations",
                refined.iterations
            );
            assert_eq!(run().0, refined, "{map}, {threads} threads: same seed, another plan");
            improved += usize::from(after < before);
        }
    }
    assert!(
        improved >= 8,
        "the refinement improved only {improved} of {} plans",
        2 * SHARED.len()
    );
}

/// `lacam-lns` with its defaults (both of LaCAM's plans, the scattered one too) on scenario 1
/// of every shared map at every size of its ladder, refined for a few iterations on two threads:
/// every plan passes the validator.
#[test]
fn every_shared_map_and_ladder_size_gives_a_valid_refined_plan() {
    let config = LnsConfig {
        iterations: Some(20),
        threads: 2,
        ..LnsConfig::new(Duration::from_secs(60), 0)
    };
    for (map, agents, grid, instance) in ladder_instances() {
        let report = lns::solve(&grid, &instance, &config, &mut |_| {});
        let SolveOutcome::Solved(plan) = report.outcome else {
            panic!("{map} scenario 1, {agents} agents: {:?}", report.outcome);
        };
        validate(&grid, &instance, &plan).unwrap_or_else(|e| panic!("{map} {agents}: {e}"));
        eprintln!("{map} {agents}: {:?}", report.elapsed);
    }
}

/// With `scatter_second` (the default) the refinement starts from the cheaper of LaCAM's plan and
/// LaCAM's plan with scattering, heard after the first; without it, from LaCAM's plan.
#[test]
fn the_refinement_starts_from_the_cheaper_of_the_plain_and_the_scattered_plan() {
    let (grid, instance) = benchmark_instance("warehouse-10-20-10-2-1", 1, 100);
    let first = soc(&grid, &instance, &first_plan(&grid, &instance, 0));
    let config = LacamConfig {
        switches: Switches {
            scatter: true,
            ..lns::DEFAULT_SWITCHES
        },
        ..LacamConfig::new(Duration::from_secs(10), 0)
    };
    let SolveOutcome::Solved(plan) = lacam::solve(&grid, &instance, &config).outcome else {
        panic!("LaCAM with scattering found no plan");
    };
    let scattered = soc(&grid, &instance, &plan);
    assert!(
        scattered < first,
        "scattering does not help here ({scattered} against {first}): pick another instance"
    );
    assert!(LnsConfig::new(Duration::ZERO, 0).scatter_second, "on by default");
    for (second, start, heard_costs) in [(true, scattered, vec![first, scattered]), (false, first, vec![first])] {
        let config = LnsConfig {
            iterations: Some(0),
            scatter_second: second,
            ..LnsConfig::new(Duration::from_secs(10), 0)
        };
        let mut heard = Vec::new();
        let report = lns::solve(&grid, &instance, &config, &mut |step| heard.push(step.sum_of_costs));
        let SolveOutcome::Solved(plan) = report.outcome else {
            panic!("{:?}", report.outcome);
        };
        assert_eq!(soc(&grid, &instance, &plan), start, "scatter_second {second}");
        assert_eq!(heard, heard_costs, "scatter_second {second}");
    }
}

#[test]
fn a_longer_refinement_never_ends_worse_and_a_seed_fixes_the_plan() {
    let (grid, instance) = benchmark_instance("room-32-32-4", 2, 32);
    let plan = first_plan(&grid, &instance, 3);
    let (short, _) = refine_by_count(&grid, &instance, &plan, 20, 5);
    let (long, _) = refine_by_count(&grid, &instance, &plan, 80, 5);
    let (again, _) = refine_by_count(&grid, &instance, &plan, 80, 5);
    assert_eq!(long, again, "same seed and iteration count, same plan");
    assert_eq!(long.iterations, 80);
    let (s, l) = (soc(&grid, &instance, &short.plan), soc(&grid, &instance, &long.plan));
    assert!(l <= s, "80 iterations gave {l}, 20 gave {s}");
    assert!(l < soc(&grid, &instance, &plan), "80 iterations improved nothing");
}

#[test]
fn solve_reaches_the_optimum_of_odrm_within_a_second() {
    let (grid, instance) = benchmark_instance("room-32-32-4", 1, 8);
    let optimum = match odrm::solve(
        &grid,
        &instance,
        &OdrmConfig {
            eps: 1.0,
            time_limit: Duration::from_secs(20),
        },
    )
    .outcome
    {
        SolveOutcome::Solved(plan) => soc(&grid, &instance, &plan),
        other => panic!("ODrM* eps 1: {other:?}"),
    };
    let first = soc(&grid, &instance, &first_plan(&grid, &instance, 0));
    assert!(
        first > optimum,
        "LaCAM's first plan is already optimal: pick a harder instance"
    );
    let mut heard = Vec::new();
    let report = lns::solve(
        &grid,
        &instance,
        &LnsConfig::new(Duration::from_secs(1), 0),
        &mut |step| heard.push(step),
    );
    let SolveOutcome::Solved(plan) = report.outcome else {
        panic!("{:?}", report.outcome);
    };
    assert_eq!(soc(&grid, &instance, &plan), optimum, "log {heard:?}");
    assert_eq!(
        heard.first().map(|s| s.sum_of_costs),
        Some(first),
        "the first plan is heard first"
    );
}

/// The refinement stops within 50 ms of the limit, on one thread and on two. Wall time also counts
/// the time the process is not scheduled (the tests run beside each other, maybe on a loaded
/// machine), so the best of three runs must meet the 50 ms and every run a looser bound.
#[test]
fn the_time_limit_is_honoured() {
    let (grid, instance) = benchmark_instance("warehouse-10-20-10-2-1", 1, 100);
    let limit = Duration::from_millis(300);
    for threads in [1, 2] {
        let elapsed: Vec<Duration> = (0..3)
            .map(|seed| {
                let config = LnsConfig {
                    threads,
                    ..LnsConfig::new(limit, seed)
                };
                let report = lns::solve(&grid, &instance, &config, &mut |_| {});
                assert!(matches!(report.outcome, SolveOutcome::Solved(_)));
                report.elapsed
            })
            .collect();
        let best = elapsed.iter().min().copied().unwrap_or_default();
        assert!(
            best <= limit + Duration::from_millis(50),
            "{threads} threads: {elapsed:?}"
        );
        assert!(
            elapsed.iter().all(|&e| e <= limit + Duration::from_millis(400)),
            "{threads} threads: {elapsed:?}"
        );
    }
}

/// A corridor with a bay above its middle: agent 0 rests on (1,2) in the corridor's middle from
/// time 1; agent 1 must get from one end to the other.
#[test]
fn an_arrived_agent_blocks_its_goal_for_the_rest_of_time() {
    let grid = grid_from(&["@@.@@", ".....", "@@@@@"]);
    let c = |r, col| Cell::new(r, col);
    let instance = Instance::new(&grid, vec![c(0, 2), c(1, 0)], vec![c(1, 2), c(1, 4)]).unwrap();
    // Agent 0 waits in the bay until agent 1 has passed, then steps down: valid, SoC 5 + 4.
    let waits = Plan {
        paths: vec![
            vec![c(0, 2), c(0, 2), c(0, 2), c(0, 2), c(0, 2), c(1, 2)],
            vec![c(1, 0), c(1, 1), c(1, 2), c(1, 3), c(1, 4), c(1, 4)],
        ],
    };
    validate(&grid, &instance, &waits).unwrap();
    let (refined, _) = refine_by_count(&grid, &instance, &waits, 50, 1);
    validate(&grid, &instance, &refined.plan).unwrap_or_else(|e| panic!("{e}"));
    // The optimum: agent 0 steps down at time 3, right after agent 1 passed (3 + 4).
    assert_eq!(soc(&grid, &instance, &refined.plan), 7, "{:?}", refined.plan);
}

#[test]
fn refine_rejects_an_invalid_plan() {
    let grid = grid_from(&["...."]);
    let instance = Instance::new(&grid, vec![Cell::new(0, 0)], vec![Cell::new(0, 3)]).unwrap();
    let jump = Plan {
        paths: vec![vec![Cell::new(0, 0), Cell::new(0, 3)]],
    };
    let config = LnsConfig::new(Duration::from_secs(1), 0);
    let result = refine(
        &grid,
        &instance,
        &jump,
        &config,
        &Deadline::after(config.time_limit),
        &mut |_| {},
    );
    assert!(matches!(result, Err(PlanError::Jump { agent: 0, .. })), "{result:?}");
}

#[test]
fn trainer_configs_name_the_new_expert_beside_the_old_ones() {
    use alpha_train::data::generate::Expert;
    #[derive(serde::Deserialize)]
    struct Mix {
        expert: Expert,
    }
    let expert = |text: &str| toml::from_str::<Mix>(text).map(|m| m.expert).map_err(|e| e.to_string());
    assert_eq!(expert(r#"expert = "lacam-lns""#), Ok(Expert::LacamLns));
    assert_eq!(expert(r#"expert = "lacam""#), Ok(Expert::Lacam));
    assert_eq!(expert(r#"expert = "lacam-star""#), Ok(Expert::LacamStar));
    assert_eq!(
        expert("expert = { odrm = { eps = 2.0 } }"),
        Ok(Expert::Odrm { eps: 2.0 })
    );
}

#[test]
fn with_the_switches_on_a_seed_and_an_iteration_count_fix_the_plan() {
    let (grid, instance) = benchmark_instance("den312d", 1, 64);
    let config = LnsConfig {
        iterations: Some(40),
        switches: Switches {
            scatter: true,
            monte_carlo: 4,
        },
        ..LnsConfig::new(Duration::from_secs(60), 9)
    };
    let a = lns::solve(&grid, &instance, &config, &mut |_| {});
    let b = lns::solve(&grid, &instance, &config, &mut |_| {});
    let SolveOutcome::Solved(plan) = &a.outcome else {
        panic!("{:?}", a.outcome);
    };
    validate(&grid, &instance, plan).unwrap();
    assert_eq!(a.outcome, b.outcome);
    assert_eq!(a.expanded, b.expanded);
}
