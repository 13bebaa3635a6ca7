//! K, the intent records the network sees (`NetConfig::max_agents`): the ego's own and its K − 1
//! nearest others by the Manhattan distance between record cells, ties by id, then by position.

mod common;

use alpha_core::blob::Blob;
use alpha_core::capacity::MAX_AGENTS;
use alpha_core::nn::Precision;
use alpha_core::observation::{
    AgentState, FeatureScales, IntentRecords, NetworkInput, Observation, ObservationScratch, observe,
};
use alpha_core::robot::{Robot, RobotBuffers, RobotConfig};
use alpha_core::{
    Action, Cell, ConfigError, Error, HostGrid, Intent, LstmState, NetConfig, Network, Workspace, intent,
};
use common::{field, random_blob};

/// A 16 × 16 open room, the ego (id 0) at (8, 8) heading to (1, 1).
struct World {
    grid: HostGrid,
    nodes: Vec<Cell>,
    goal: Cell,
    goal_field: Vec<u16>,
    ego: Cell,
}

fn world() -> World {
    let grid = HostGrid::new(16, 16).unwrap();
    let goal = Cell::new(1, 1);
    World {
        goal_field: field(&grid, goal),
        nodes: vec![Cell::new(2, 2), Cell::new(13, 13), Cell::new(2, 13)],
        grid,
        goal,
        ego: Cell::new(8, 8),
    }
}

impl World {
    /// Agent `id`'s record at `cell`, heading to (14, 14).
    fn record(&self, id: u16, cell: Cell) -> Intent {
        intent(&self.grid, &field(&self.grid, Cell::new(14, 14)), id, cell, 10).unwrap()
    }

    fn own(&self) -> Intent {
        intent(&self.grid, &self.goal_field, 0, self.ego, 10).unwrap()
    }

    fn observe(&self, received: &[Intent]) -> Observation {
        let cells = self.grid.cell_count();
        let (mut agent_field, mut queue) = (vec![0; cells], vec![0; cells]);
        let state = AgentState {
            cell: self.ego,
            goal: self.goal,
            previous_action: Action::Wait,
            previous_cell: None,
        };
        let mut scratch = ObservationScratch {
            agent_field: &mut agent_field,
            queue: &mut queue,
        };
        observe(
            &self.grid,
            &self.nodes,
            &state,
            &self.goal_field,
            &self.own(),
            received,
            &[],
            &mut scratch,
        )
        .unwrap()
    }

    fn input(&self, received: &[Intent], k: usize) -> NetworkInput {
        self.observe(received).normalise(&FeatureScales::default(), records(k))
    }
}

fn records(k: usize) -> IntentRecords {
    IntentRecords::new(k).unwrap()
}

/// Six others at distances 5, 1, 13, 2, 8 and 3 from the ego (received in that order).
fn six_others(w: &World) -> Vec<Intent> {
    [
        (6, Cell::new(8, 13)),  // 5
        (3, Cell::new(8, 9)),   // 1
        (1, Cell::new(14, 15)), // 13
        (5, Cell::new(6, 8)),   // 2
        (2, Cell::new(12, 12)), // 8
        (4, Cell::new(9, 10)),  // 3
    ]
    .into_iter()
    .map(|(id, cell)| w.record(id, cell))
    .collect()
}

#[test]
fn k_out_of_range_is_a_typed_error() {
    assert_eq!(IntentRecords::new(0), None);
    assert_eq!(IntentRecords::new(MAX_AGENTS + 1), None);
    assert_eq!(IntentRecords::new(MAX_AGENTS), Some(IntentRecords::ALL));
    assert_eq!(IntentRecords::default(), IntentRecords::ALL);
    assert_eq!(NetConfig::default().intent_records(), Ok(IntentRecords::ALL));
    for k in [0, MAX_AGENTS + 1, usize::from(u16::MAX)] {
        let config = NetConfig {
            max_agents: k as u16,
            ..NetConfig::default()
        };
        let error = ConfigError::OutOfRange {
            field: "max_agents",
            value: k,
            min: 1,
            max: MAX_AGENTS,
        };
        assert_eq!(config.validate(), Err(error));
        assert_eq!(config.intent_records(), Err(error));
        assert!(config.tensors().is_err());
    }
    for k in [1, 8, MAX_AGENTS] {
        let config = NetConfig {
            max_agents: k as u16,
            ..NetConfig::default()
        };
        assert_eq!(config.validate(), Ok(()));
        assert_eq!(config.intent_records().map(IntentRecords::get), Ok(k));
        assert_eq!(
            config.tensors().unwrap(),
            NetConfig::default().tensors().unwrap(),
            "no tensor depends on K"
        );
    }
}

#[test]
fn the_k_minus_one_nearest_others_are_the_input() {
    let w = world();
    let others = six_others(&w);
    let own = w.own();
    // K = 4: the own record and the three nearest (distances 1, 2, 3), in the received order.
    let input = w.input(&others, 4);
    assert_eq!(input.dynamic_len, 4);
    let nearest = [others[1], others[3], others[5]];
    assert_eq!(input, w.input(&nearest, MAX_AGENTS));
    let all = w.input(&others, MAX_AGENTS);
    assert_eq!(input.dynamic_tokens[0], all.dynamic_tokens[0], "the own record first");
    assert_eq!(all.dynamic_len, 7);
    // K at or above the record count keeps every record in its order: the input of K = all.
    for k in [7, 8, MAX_AGENTS] {
        assert_eq!(w.input(&others, k), all);
    }
    // K = 1: the own record alone.
    let alone = w.input(&others, 1);
    assert_eq!(alone.dynamic_len, 1);
    assert_eq!(alone, w.input(&[], MAX_AGENTS));
    // The stored parts give the same input (the trainer's path).
    let obs = w.observe(&others);
    for k in [1, 2, 4, 7, MAX_AGENTS] {
        let parts = NetworkInput::from_parts(
            obs.static_graph.nodes(),
            obs.static_graph.ego(),
            &obs.intents,
            &obs.local,
            obs.valid.to_array(),
            &FeatureScales::default(),
            records(k),
        )
        .unwrap();
        assert_eq!(parts, w.input(&others, k), "K = {k}");
    }
    assert_eq!(obs.intents[0], own);
}

#[test]
fn a_record_beyond_the_nearest_changes_nothing_and_a_near_one_can() {
    let w = world();
    let others = six_others(&w);
    let k = 4;
    let before = w.input(&others, k);
    // The farthest (id 1) and the 4th nearest (id 6, distance 5) move, still beyond the third
    // nearest: the input is the same, bit for bit.
    let mut moved = others.clone();
    moved[2] = w.record(1, Cell::new(0, 0));
    moved[0] = w.record(6, Cell::new(12, 8));
    assert_eq!(w.input(&moved, k), before);
    // A kept one (id 5, distance 2) moves to distance 3: the input changes.
    let mut near = others.clone();
    near[3] = w.record(5, Cell::new(5, 8));
    assert_ne!(w.input(&near, k), before);
    // A far one comes nearest: it replaces the third nearest.
    let mut closer = others.clone();
    closer[4] = w.record(2, Cell::new(7, 8));
    let input = w.input(&closer, k);
    assert_eq!(input, w.input(&[others[1], others[3], closer[4]], MAX_AGENTS));
}

#[test]
fn ties_go_to_the_lower_id_whatever_the_order() {
    let w = world();
    // Four others at distance 2; K = 3 keeps two: ids 2 and 4.
    let tied = [
        (7, Cell::new(8, 10)),
        (4, Cell::new(6, 8)),
        (9, Cell::new(10, 8)),
        (2, Cell::new(8, 6)),
    ]
    .map(|(id, cell)| w.record(id, cell));
    let input = w.input(&tied, 3);
    assert_eq!(input, w.input(&[tied[1], tied[3]], MAX_AGENTS));
    let mut reversed = tied;
    reversed.reverse();
    let input = w.input(&reversed, 3);
    assert_eq!(input, w.input(&[reversed[0], reversed[2]], MAX_AGENTS));
    // Duplicate ids (a faulty sender): the earlier record wins; nothing panics.
    let twins = [w.record(3, Cell::new(8, 10)), w.record(3, Cell::new(8, 6))];
    assert_eq!(w.input(&twins, 2), w.input(&twins[..1], MAX_AGENTS));
}

#[test]
fn a_full_team_of_far_cells_does_not_overflow() {
    let w = world();
    // MAX_AGENTS − 1 records, some at the far end of the u16 range (a corrupt radio message).
    let others: Vec<Intent> = (1..MAX_AGENTS as u16)
        .map(|id| Intent {
            agent: id,
            cell: if id % 3 == 0 {
                Cell::new(u16::MAX - id, u16::MAX)
            } else {
                Cell::new(id % 16, (id / 16) % 16)
            },
            ..w.own()
        })
        .collect();
    for k in [1, 2, 8, 64, MAX_AGENTS - 1, MAX_AGENTS] {
        let input = w.input(&others, k);
        assert_eq!(input.dynamic_len, k);
    }
}

#[test]
fn the_network_and_the_robot_see_only_the_nearest_records() {
    let w = world();
    let others = six_others(&w);
    let k4 = NetConfig {
        max_agents: 4,
        ..NetConfig::default()
    };
    // The same weights under K = 4 and K = MAX_AGENTS (no tensor depends on K).
    let (bytes4, bytes_all) = (
        random_blob(&k4, 3, Precision::F32),
        random_blob(&NetConfig::default(), 3, Precision::F32),
    );
    let (blob4, blob_all) = (Blob::read(&bytes4).unwrap(), Blob::read(&bytes_all).unwrap());
    let (net4, net_all) = (Network::new(&blob4).unwrap(), Network::new(&blob_all).unwrap());
    assert_eq!(net4.intent_records().get(), 4);
    assert_eq!(net_all.intent_records(), IntentRecords::ALL);
    // An input with more than K records is refused by the K network.
    let too_many = w.input(&others, MAX_AGENTS);
    let forward = |net: &Network<'_>, x: &NetworkInput| {
        net.forward(Precision::F32, x, &mut LstmState::default(), &mut Workspace::default())
    };
    assert!(matches!(
        forward(&net4, &too_many),
        Err(Error::CapacityExceeded { capacity: 4, .. })
    ));
    assert!(forward(&net_all, &too_many).is_ok());
    // One robot decision: the K = 4 robot hearing all six decides as the K = all robot hearing
    // only the three nearest; moving a record beyond them changes nothing, moving one of them
    // changes the output.
    let decide = |net: &Network<'_>, received: &[Intent]| {
        let cells = w.grid.cell_count();
        let (mut g, mut a, mut q) = (vec![0; cells], vec![0; cells], vec![0; cells]);
        let buffers = RobotBuffers {
            goal_field: &mut g,
            agent_field: &mut a,
            queue: &mut q,
            full_layers: None,
        };
        let config = RobotConfig {
            precision: Precision::F32,
            ..RobotConfig::default()
        };
        let mut robot = Robot::new(&w.grid, &w.nodes, net, w.goal, config, buffers).unwrap();
        robot.step(w.ego, &[], received).unwrap().output
    };
    let out = decide(&net4, &others);
    assert_eq!(out, decide(&net_all, &[others[1], others[3], others[5]]));
    let mut far = others.clone();
    far[2] = w.record(1, Cell::new(15, 0));
    assert_eq!(decide(&net4, &far), out);
    let mut near = others.clone();
    near[1] = w.record(3, Cell::new(7, 8));
    assert_ne!(decide(&net4, &near), out);
}
