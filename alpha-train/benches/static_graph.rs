//! Criterion benchmark of one agent's static graph on a 64 × 64 room map: one BFS from the agent
//! plus the features and the selection of 48 map nodes (50 tokens with ego and goal).
//!
//! `cargo bench -p alpha-train --bench static_graph`

use alpha_core::{Cell, HostGrid, distance_field, static_graph};
use alpha_train::generate::{MapKind, generate};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn free_cells(grid: &HostGrid) -> Vec<Cell> {
    (0..grid.cell_count())
        .filter_map(|i| grid.cell(i))
        .filter(|c| grid.is_free(*c))
        .collect()
}

fn bench(c: &mut Criterion) {
    let grid = generate(MapKind::Room, 64, 1).unwrap();
    let free = free_cells(&grid);
    // 48 map nodes spread over the free cells, the agent near one corner, its goal near the other.
    let nodes: Vec<Cell> = (0..48).map(|k| free[(k * 7919 + 13) % free.len()]).collect();
    let (agent, goal) = (free[0], free[free.len() - 1]);
    let cells = grid.cell_count();
    let (mut goal_field, mut agent_field, mut queue) = (vec![0u16; cells], vec![0u16; cells], vec![0u16; cells]);
    distance_field(&grid, goal, &mut goal_field, &mut queue).unwrap();
    let graph = static_graph(&grid, &nodes, agent, goal, &goal_field, &mut agent_field, &mut queue).unwrap();
    assert_eq!(graph.len(), 50);
    c.bench_function("static_graph/room_64x64_50_tokens", |b| {
        b.iter(|| {
            static_graph(
                black_box(&grid),
                black_box(&nodes),
                agent,
                goal,
                &goal_field,
                &mut agent_field,
                &mut queue,
            )
            .unwrap()
        })
    });
    // The same agent against all 1024 node slots' worth of candidates: the selection's cost.
    let many: Vec<Cell> = (0..1024).map(|k| free[(k * 7919 + 13) % free.len()]).collect();
    c.bench_function("static_graph/room_64x64_1024_candidates", |b| {
        b.iter(|| {
            static_graph(
                black_box(&grid),
                black_box(&many),
                agent,
                goal,
                &goal_field,
                &mut agent_field,
                &mut queue,
            )
            .unwrap()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
