//! Simulator invariants over long runs of the learned policy (a seeded random model, one
//! decentralized robot per agent) under each shield: every position on a free cell, no two
//! agents on one cell, moves of at most one cell, and no executed collision (no shared cell, no
//! swap) between consecutive steps.

use alpha_core::blob::Blob;
use alpha_core::nn::Precision;
use alpha_core::{Action, NetConfig, Network, Thinning};
use alpha_train::features::MapFeatures;
use alpha_train::model::random_blob;
use alpha_train::model_policy::{ModelPolicy, ModelSettings, TeamBuffers};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::Policy;
use alpha_train::shield::Shield;
use alpha_train::sim::{Rewards, Simulator, count_executed_collisions};

mod common;
use common::root;

/// Steps of each run.
const STEPS: usize = 256;

/// Agents of each run.
const AGENTS: usize = 32;

/// Runs the random model for [`STEPS`] steps under `shield` and checks the invariants at every
/// step.
fn check_invariants(shield: Shield) {
    let grid = MovingAiMap::read(&root().join("fixtures/room-32-32-4.map"))
        .and_then(|m| m.grid())
        .expect("the fixture map");
    let instance = Scenario::read(&root().join("fixtures/room-32-32-4-random-1.scen"))
        .expect("the fixture scenario")
        .instance(&grid, AGENTS)
        .expect("an instance");
    let bytes = random_blob(&NetConfig::default(), 7, Precision::Int8).expect("a random blob");
    let blob = Blob::read(&bytes).expect("a valid blob");
    let network = Network::new(&blob).expect("a network");
    let map = MapFeatures::build(&grid, Thinning::MedialAxis).expect("the map graph");
    let mut buffers = TeamBuffers::new(AGENTS, grid.cell_count(), network.needs_full_layers());
    let settings = ModelSettings {
        shield,
        ..ModelSettings::default()
    };
    let mut policy = ModelPolicy::new(
        &grid,
        map.graph.nodes(),
        &network,
        instance.goals(),
        settings,
        &mut buffers,
    )
    .expect("the team");
    let mut sim = Simulator::new(grid.clone(), &instance, Rewards::default()).expect("a simulator");
    let mut actions = vec![Action::Wait; AGENTS];
    for step in 0..STEPS {
        policy.act(&sim, &mut actions).expect("a joint action");
        let before = sim.positions().to_vec();
        sim.step(&actions).expect("a simulator step");
        let after = sim.positions();
        assert_eq!(
            count_executed_collisions(&before, after),
            0,
            "{shield}: collision at step {step}"
        );
        for (agent, (b, a)) in before.iter().zip(after).enumerate() {
            assert!(
                grid.is_free(*a),
                "{shield}: agent {agent} on a blocked cell at step {step}"
            );
            assert!(b.manhattan(*a) <= 1, "{shield}: agent {agent} jumped at step {step}");
        }
        let mut cells = after.to_vec();
        cells.sort_unstable();
        cells.dedup();
        assert_eq!(cells.len(), AGENTS, "{shield}: two agents share a cell at step {step}");
    }
}

#[test]
fn invariants_hold_without_a_shield() {
    check_invariants(Shield::None);
}

#[test]
fn invariants_hold_under_the_veto() {
    check_invariants(Shield::Veto);
}

#[test]
fn invariants_hold_under_pibt() {
    check_invariants(Shield::Pibt);
}
