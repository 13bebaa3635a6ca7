//! Criterion benchmark of one agent's complete observation: static graph features (one BFS
//! from the agent), its own intent record and the dynamic-graph assembly, the 9×9 view, the
//! valid actions, and the normalisation — on a 64×64 room map with 128 agents.
//!
//! `cargo bench -p alpha-train --bench observation`

use std::hint::black_box;

use alpha_core::observation::{AgentState, FeatureScales, IntentRecords, ObservationScratch, observe};
use alpha_core::{Action, Cell, Thinning, intent};
use alpha_train::features::MapFeatures;
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use alpha_train::policy::GoalFields;
use criterion::{Criterion, criterion_group, criterion_main};

fn observation(c: &mut Criterion) {
    let grid = generate(MapKind::Room, 64, 1).unwrap();
    let instance = sample_instance(&grid, 128, 1).unwrap();
    let map = MapFeatures::build(&grid, Thinning::MedialAxis).unwrap();
    let fields = GoalFields::new(&grid, instance.goals()).unwrap();
    let intents: Vec<_> = (0..128)
        .map(|i| intent(&grid, fields.field(i).unwrap(), i as u16, instance.starts()[i], 10).unwrap())
        .collect();
    let visible: Vec<(Cell, Cell)> = instance
        .starts()
        .iter()
        .copied()
        .zip(instance.goals().iter().copied())
        .collect();
    let cells = grid.cell_count();
    let (mut agent_field, mut queue) = (vec![0u16; cells], vec![0u16; cells]);
    let scales = FeatureScales::default();
    let agent = 0;
    let state = AgentState {
        cell: instance.starts()[agent],
        goal: instance.goals()[agent],
        previous_action: Action::Wait,
        previous_cell: None,
    };
    let near: Vec<(Cell, Cell)> = visible[1..]
        .iter()
        .copied()
        .filter(|(p, _)| p.row.abs_diff(state.cell.row) <= 4 && p.col.abs_diff(state.cell.col) <= 4)
        .collect();
    println!("map nodes: {}, agents: 128", map.graph.len());
    c.bench_function("observation/one_agent_room_64x64_128_agents", |b| {
        b.iter(|| {
            let own = intent(&grid, fields.field(agent).unwrap(), agent as u16, state.cell, 10).unwrap();
            let mut scratch = ObservationScratch {
                agent_field: &mut agent_field,
                queue: &mut queue,
            };
            let obs = observe(
                black_box(&grid),
                map.graph.nodes(),
                &state,
                fields.field(agent).unwrap(),
                &own,
                &intents[1..],
                &near,
                &mut scratch,
            )
            .unwrap();
            black_box(obs.normalise(&scales, IntentRecords::ALL))
        })
    });
}

criterion_group!(benches, observation);
criterion_main!(benches);
