//! Criterion benchmarks of LaCAM / LaCAM*, with plan quality printed once per instance:
//! sum of costs over the lower bound (sum of BFS distances from start to goal).
//!
//! `cargo bench -p alpha-train --bench lacam -- --warm-up-time 1 --measurement-time 3 --sample-size 10`

use std::hint::black_box;
use std::time::Duration;

use alpha_core::HostGrid;
use alpha_train::expert::SolveOutcome;
use alpha_train::expert::lacam::{LacamConfig, solve};
use alpha_train::instance::Instance;
use alpha_train::policy::GoalFields;
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{benchmark_instance, sum_of_costs};

fn lower_bound(grid: &HostGrid, instance: &Instance) -> usize {
    let fields = GoalFields::new(grid, instance.goals()).unwrap();
    (0..instance.agents())
        .map(|i| usize::from(fields.distance(grid, i, instance.starts()[i])))
        .sum()
}

fn report(name: &str, grid: &HostGrid, instance: &Instance, config: &LacamConfig) {
    let r = solve(grid, instance, config);
    let lb = lower_bound(grid, instance);
    match &r.outcome {
        SolveOutcome::Solved(plan) => {
            let soc = sum_of_costs(plan);
            println!(
                "{name}: solved in {:?}, {} expanded, SoC {soc} / LB {lb} = {:.3}, makespan {}",
                r.elapsed,
                r.expanded,
                soc as f64 / lb as f64,
                plan.paths[0].len() - 1
            );
        }
        other => println!("{name}: {other:?} after {:?}", r.elapsed),
    }
}

fn lacam(c: &mut Criterion) {
    let mut group = c.benchmark_group("lacam");
    let (room, room_inst) = benchmark_instance("room-32-32-4", 1, 64);
    let first = LacamConfig::new(Duration::from_secs(1), 0);
    let star = LacamConfig {
        star: true,
        ..first.clone()
    };
    report(
        "room-32-32-4 64 agents, LaCAM (first solution)",
        &room,
        &room_inst,
        &first,
    );
    report("room-32-32-4 64 agents, LaCAM* 1 s", &room, &room_inst, &star);
    group.bench_function("room-32-32-4_64_first_solution", |b| {
        b.iter(|| solve(black_box(&room), &room_inst, &first))
    });
    group.bench_function("room-32-32-4_64_star_1s", |b| {
        b.iter(|| solve(black_box(&room), &room_inst, &star))
    });
    let (warehouse, wh_inst) = benchmark_instance("warehouse-10-20-10-2-1", 1, 256);
    let plain = LacamConfig::new(Duration::from_secs(10), 0);
    report("warehouse-10-20-10-2-1 256 agents, LaCAM", &warehouse, &wh_inst, &plain);
    group.bench_function("warehouse-10-20-10-2-1_256", |b| {
        b.iter(|| solve(black_box(&warehouse), &wh_inst, &plain))
    });
    group.finish();
}

criterion_group!(benches, lacam);
criterion_main!(benches);
