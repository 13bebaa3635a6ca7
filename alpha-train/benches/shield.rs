//! Criterion benchmark of the PIBT shield alone (alpha-core's `pibt_step`, the occupancy table's
//! reset included) on the fixture room-32-32-4 map with the first 16, 64 and 128 agents of its
//! scenario 1, in a mid-episode state: the positions and priorities after 30 steps of the `pibt`
//! policy, and the agents' shortest-path preferences there. Throughput is in agent-steps.
//!
//! And one escape search (`plan_escape`, set-up included) on a loop one cell wide
//! (`fixtures/maps/one-cell-loop.map`): two agents
//! meeting head-on, which it plans round, and three whose order on the loop no plan can change,
//! which it searches to the end of its memory (what a failed search costs).
//!
//! `cargo bench -p alpha-train --bench shield -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use alpha_core::{
    Action, Cell, EscapeOutcome, EscapePlan, EscapeRequest, EscapeScratch, HOST_SEARCH_SLOTS, HostPibtScratch,
    PibtSlot, Preferences, SearchSlot, pibt_step, plan_escape,
};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::{GoalFields, Pibt, Policy, shortest_path_preferences};
use alpha_train::sim::Simulator;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Steps of the `pibt` policy before the measured state.
const WARM_STEPS: usize = 30;

fn shield(c: &mut Criterion) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures");
    let grid = MovingAiMap::read(format!("{dir}/room-32-32-4.map").as_ref())
        .and_then(|m| m.grid())
        .unwrap();
    let scen = Scenario::read(format!("{dir}/room-32-32-4-random-1.scen").as_ref()).unwrap();
    let mut group = c.benchmark_group("shield");
    for agents in [16, 64, 128] {
        let instance = scen.instance(&grid, agents).unwrap();
        let mut sim = Simulator::new(grid.clone(), &instance, Default::default()).unwrap();
        let mut policy = Pibt::new(&grid, instance.goals(), 1).unwrap();
        let mut actions = vec![Action::Wait; agents];
        for _ in 0..WARM_STEPS {
            policy.act(&sim, &mut actions).unwrap();
            sim.step(&actions).unwrap();
        }
        let fields = GoalFields::new(&grid, instance.goals()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let positions = sim.positions().to_vec();
        let preferences: Vec<Preferences> = positions
            .iter()
            .enumerate()
            .map(|(i, cell)| shortest_path_preferences(&grid, &fields, i, *cell, &mut rng, |_| false))
            .collect();
        let priorities = policy.priorities().to_vec();
        println!(
            "{agents} agents after {WARM_STEPS} steps: {} on their goals",
            sim.arrived()
        );
        let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
        let mut scratch = Box::new(HostPibtScratch::new());
        group.throughput(Throughput::Elements(agents as u64));
        group.bench_function(format!("pibt_step_room_32x32_{agents}_agents"), |b| {
            b.iter(|| {
                pibt_step(
                    &grid,
                    black_box(&positions),
                    black_box(&preferences),
                    &priorities,
                    &mut cells,
                    &mut scratch,
                    &mut actions,
                )
                .unwrap();
                black_box(actions[0])
            })
        });
    }
    group.finish();
}

fn escape(c: &mut Criterion) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures");
    let grid = MovingAiMap::read(format!("{dir}/maps/one-cell-loop.map").as_ref())
        .and_then(|m| m.grid())
        .unwrap();
    let head_on = (
        vec![Cell::new(3, 1), Cell::new(4, 1)],
        vec![Cell::new(5, 1), Cell::new(2, 1)],
        EscapeOutcome::Planned,
    );
    let reordered = (
        vec![Cell::new(3, 1), Cell::new(4, 1), Cell::new(1, 5)],
        vec![Cell::new(5, 1), Cell::new(2, 1), Cell::new(1, 1)],
        EscapeOutcome::OutOfMemory,
    );
    let mut scratch = Box::new(EscapeScratch::new());
    let mut memory = vec![SearchSlot::EMPTY; HOST_SEARCH_SLOTS];
    let mut plan = Box::new(EscapePlan::new());
    let mut group = c.benchmark_group("escape");
    for (name, (positions, goals, expected)) in [("head_on_2_agents", head_on), ("reordered_3_agents", reordered)] {
        let fields = GoalFields::new(&grid, &goals).unwrap();
        let busy = vec![false; positions.len()];
        let request = EscapeRequest {
            positions: &positions,
            goals: &goals,
            busy: &busy,
            stuck: 0,
            stuck_field: fields.field(0).unwrap(),
            radius: 24,
            seed: 1,
        };
        let outcome = plan_escape(&grid, &request, &mut scratch, &mut memory, &mut plan).unwrap();
        assert_eq!(outcome, expected, "{name}");
        let steps = if outcome == EscapeOutcome::Planned {
            plan.steps()
        } else {
            0
        };
        println!(
            "{name}: {outcome:?}, {} nodes, {steps} plan steps",
            scratch.nodes_used()
        );
        group.bench_function(format!("plan_escape_one_cell_loop_{name}"), |b| {
            b.iter(|| plan_escape(&grid, black_box(&request), &mut scratch, &mut memory, &mut plan).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, shield, escape);
criterion_main!(benches);
