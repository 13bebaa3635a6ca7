//! Criterion benchmark of the PIBT shield alone (alpha-core's `pibt_step`, the occupancy table's
//! reset included) on the fixture room-32-32-4 map with the first 16, 64 and 128 agents of its
//! scenario 1, in a mid-episode state: the positions and priorities after 30 steps of the `pibt`
//! policy, and the agents' shortest-path preferences there. Throughput is in agent-steps.
//!
//! `cargo bench -p alpha-train --bench shield -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use alpha_core::{Action, HostPibtScratch, PibtSlot, Preferences, pibt_step};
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
            .map(|(i, cell)| shortest_path_preferences(&grid, &fields, i, *cell, &mut rng))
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

criterion_group!(benches, shield);
criterion_main!(benches);
