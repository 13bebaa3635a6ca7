//! Criterion benchmarks of the once-per-map graph extraction: skeleton plus nodes
//! ([`MapGraph::build`]) for both thinnings on 64 × 64 maps.
//!
//! `cargo bench -p alpha-train --bench skeleton -- --warm-up-time 1 --measurement-time 3`

use alpha_core::{HostGrid, MapGraph, SkeletonScratch, Thinning};
use alpha_train::generate::{MapKind, generate};
use alpha_train::movingai::MovingAiMap;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

#[path = "../tests/common/mod.rs"]
mod common;
use common::maps_dir;

fn build(c: &mut Criterion) {
    let generated = generate(MapKind::Room, 64, 1).unwrap();
    let path = maps_dir().join("room-64-64-8.map");
    let shared = MovingAiMap::read(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .grid()
        .unwrap();
    let mut group = c.benchmark_group("map_graph_build");
    for (name, grid) in [("generated_room_64x64", &generated), ("room-64-64-8", &shared)] {
        for thinning in [Thinning::MedialAxis, Thinning::ZhangSuen] {
            let cells = grid.cell_count();
            let mut skeleton = vec![0u8; cells];
            let (mut distance, mut order) = (vec![0u16; cells], vec![0u16; cells]);
            let label = match thinning {
                Thinning::MedialAxis => "medial_axis",
                Thinning::ZhangSuen => "zhang_suen",
            };
            let nodes = run(grid, thinning, &mut skeleton, &mut distance, &mut order).len();
            eprintln!("{name} {label}: {nodes} nodes");
            group.bench_function(format!("{name}/{label}"), |b| {
                b.iter(|| run(black_box(grid), thinning, &mut skeleton, &mut distance, &mut order))
            });
        }
    }
    group.finish();
}

fn run(grid: &HostGrid, thinning: Thinning, skeleton: &mut [u8], distance: &mut [u16], order: &mut [u16]) -> MapGraph {
    let mut scratch = SkeletonScratch::new(distance, order);
    MapGraph::build(grid, thinning, skeleton, &mut scratch).unwrap()
}

criterion_group!(benches, build);
criterion_main!(benches);
