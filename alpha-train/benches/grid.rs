//! Criterion benchmarks of the grid primitives: BFS distance fields and one joint step.
//!
//! `cargo bench -p alpha-train --bench grid`

use alpha_core::{Action, Cell, CellSlot, HostGrid, Outcome, distance_field, resolve_joint_move};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use alpha_train::policy::{GoalFields, shortest_path_action};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn first_free(grid: &HostGrid) -> Cell {
    (0..grid.cell_count())
        .filter_map(|i| grid.cell(i))
        .find(|c| grid.is_free(*c))
        .unwrap_or(Cell::new(0, 0))
}

fn bfs(c: &mut Criterion) {
    let mut group = c.benchmark_group("distance_field");
    for size in [64usize, 256] {
        let open = HostGrid::new(size, size).unwrap();
        let room = generate(MapKind::Room, size, 1).unwrap();
        for (name, grid) in [("open", open), ("room", room)] {
            let mut dist = vec![0u16; grid.cell_count()];
            let mut queue = vec![0u16; grid.cell_count()];
            let source = first_free(&grid);
            group.bench_function(format!("{name}_{size}x{size}"), |b| {
                b.iter(|| distance_field(black_box(&grid), source, &mut dist, &mut queue).unwrap())
            });
        }
    }
    group.finish();
}

fn joint_step(c: &mut Criterion) {
    let grid = generate(MapKind::Room, 64, 1).unwrap();
    let instance = sample_instance(&grid, 128, 1).unwrap();
    let fields = GoalFields::new(&grid, instance.goals()).unwrap();
    let actions: Vec<Action> = instance
        .starts()
        .iter()
        .enumerate()
        .map(|(i, s)| shortest_path_action(&grid, &fields, i, *s))
        .collect();
    let mut scratch = vec![CellSlot::EMPTY; grid.cell_count()];
    let mut next = vec![Cell::new(0, 0); 128];
    let mut outcomes = vec![Outcome::Waited; 128];
    c.bench_function("joint_step/resolve_128_agents_room_64x64", |b| {
        b.iter(|| {
            resolve_joint_move(
                black_box(&grid),
                instance.starts(),
                instance.goals(),
                &actions,
                &mut scratch,
                &mut next,
                &mut outcomes,
            )
            .unwrap()
        })
    });
    let mut chosen = vec![Action::Wait; 128];
    c.bench_function("joint_step/policy_and_resolve_128_agents_room_64x64", |b| {
        b.iter(|| {
            for (i, (a, s)) in chosen.iter_mut().zip(instance.starts()).enumerate() {
                *a = shortest_path_action(&grid, &fields, i, *s);
            }
            resolve_joint_move(
                &grid,
                instance.starts(),
                instance.goals(),
                &chosen,
                &mut scratch,
                &mut next,
                &mut outcomes,
            )
            .unwrap()
        })
    });
}

criterion_group!(benches, bfs, joint_step);
criterion_main!(benches);
