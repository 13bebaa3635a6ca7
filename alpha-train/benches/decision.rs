//! Criterion benchmark of one robot's decision with a random default-configuration int8 model
//! on a 64×64 room map (seed 1) with 64 agents: a whole `Robot::step` (observation, forward
//! pass, action choice, collision check) at int8 and at f32 (dequantized weights), and
//! `Network::forward` alone on the same observation.
//!
//! `cargo bench -p alpha-train --bench decision -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use alpha_core::blob::Blob;
use alpha_core::net_config::NetConfig;
use alpha_core::network::{LstmState, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::robot::{ActionChoice, Robot, RobotBuffers, RobotConfig};
use alpha_core::{Action, Thinning};
use alpha_train::features::{TeamObserver, received_records, visible_agents};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::sample_instance;
use alpha_train::model::random_blob;
use alpha_train::sim::Simulator;
use criterion::{Criterion, criterion_group, criterion_main};

const AGENTS: usize = 64;

fn decision(c: &mut Criterion) {
    let grid = generate(MapKind::Room, 64, 1).unwrap();
    let instance = sample_instance(&grid, AGENTS, 1).unwrap();
    let bytes = random_blob(&NetConfig::default(), 1, Precision::Int8).unwrap();
    let blob = Blob::read(&bytes).unwrap();
    let network = Network::new(&blob).unwrap();
    let mut observer = TeamObserver::new(&grid, instance.goals(), Thinning::MedialAxis, 10).unwrap();
    let sim = Simulator::new(grid.clone(), &instance, Default::default()).unwrap();
    let intents = observer.intents(&sim).unwrap();
    let agent = 0;
    let cell = instance.starts()[agent];
    let (mut received, mut sensed) = (Vec::new(), Vec::new());
    received_records(&intents, agent, cell, &mut received);
    visible_agents(instance.starts(), instance.goals(), agent, cell, &mut sensed);
    let input = observer
        .observe(&sim, &intents, agent)
        .unwrap()
        .normalise(network.feature_scales(), network.intent_records());
    println!(
        "map nodes: {}, agents: {AGENTS}, static tokens {}, dynamic tokens {}, {} MACs",
        observer.map.graph.len(),
        input.static_len,
        input.dynamic_len,
        network.config().macs(input.dynamic_len, input.static_len)
    );

    for precision in [Precision::Int8, Precision::F32] {
        let name = match precision {
            Precision::Int8 => "int8",
            Precision::F32 => "f32",
        };
        let cells = grid.cell_count();
        let (mut goal_field, mut agent_field, mut queue) = (vec![0u16; cells], vec![0u16; cells], vec![0u16; cells]);
        let config = RobotConfig {
            id: 0,
            precision,
            choice: ActionChoice::Greedy,
            horizon: 10,
            collision_checker: true,
            ..RobotConfig::default()
        };
        let buffers = RobotBuffers {
            goal_field: &mut goal_field,
            agent_field: &mut agent_field,
            queue: &mut queue,
            full_layers: None,
        };
        let nodes = observer.map.graph.nodes();
        let mut robot = Robot::new(&grid, nodes, &network, instance.goals()[agent], config, buffers).unwrap();
        c.bench_function(&format!("decision/robot_step_{name}_room_64x64_64_agents"), |b| {
            b.iter(|| {
                let d = robot.step(black_box(cell), &sensed, &received).unwrap();
                black_box(d.action == Action::Wait)
            })
        });
        let mut state = LstmState::default();
        let mut ws = Box::new(Workspace::default());
        c.bench_function(&format!("decision/network_forward_{name}_64_agents"), |b| {
            b.iter(|| {
                black_box(
                    network
                        .forward(precision, black_box(&input), &mut state, &mut ws)
                        .unwrap(),
                )
            })
        });
    }
}

criterion_group!(benches, decision);
criterion_main!(benches);
