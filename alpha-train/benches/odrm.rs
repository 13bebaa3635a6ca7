//! Criterion benchmark of ODrM* (`alpha_train::expert::odrm`, inflated, eps = 2) on a 40 × 40
//! room map with 8 agents, and a printed sweep over team sizes (8 … 64 agents, 10 s limit, one
//! instance each, stopping at the first size not solved in time).
//!
//! `cargo bench -p alpha-train --bench odrm`

use std::time::{Duration, Instant};

use alpha_train::expert::SolveOutcome;
use alpha_train::expert::odrm::{OdrmConfig, solve};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const SEED: u64 = 7;

fn room_8_agents(c: &mut Criterion) {
    let grid = generate(MapKind::Room, 40, SEED).unwrap();
    let instance = sample_instance(&grid, 8, SEED).unwrap();
    let config = OdrmConfig {
        eps: 2.0,
        time_limit: Duration::from_secs(10),
    };
    let report = solve(&grid, &instance, &config);
    println!(
        "odrm room 40x40, 8 agents: solved {}, {:?}, {} expanded",
        matches!(report.outcome, SolveOutcome::Solved(_)),
        report.elapsed,
        report.expanded
    );
    c.bench_function("odrm_eps2_room40_8_agents", |b| {
        b.iter(|| solve(black_box(&grid), black_box(&instance), &config))
    });
}

fn sweep(_: &mut Criterion) {
    let grid = generate(MapKind::Room, 40, SEED).unwrap();
    let config = OdrmConfig {
        eps: 2.0,
        time_limit: Duration::from_secs(10),
    };
    for agents in [8usize, 16, 24, 32, 48, 64] {
        let instance = sample_instance(&grid, agents, SEED).unwrap();
        let start = Instant::now();
        let report = solve(&grid, &instance, &config);
        let wall = start.elapsed().as_secs_f64();
        let solved = matches!(report.outcome, SolveOutcome::Solved(_));
        println!(
            "odrm sweep room 40x40 eps 2, {agents:2} agents: {:?} in {:.3} s (wall {wall:.3} s), {} expanded",
            match report.outcome {
                SolveOutcome::Solved(_) => "solved",
                SolveOutcome::NoSolution => "no solution",
                SolveOutcome::Timeout => "timeout",
                SolveOutcome::InvalidInstance(_) => "invalid instance",
            },
            report.elapsed.as_secs_f64(),
            report.expanded
        );
        if !solved {
            println!("odrm sweep: stops solving within 10 s at {agents} agents");
            break;
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = room_8_agents, sweep
}
criterion_main!(benches);
