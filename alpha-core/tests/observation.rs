//! Observation assembly and normalisation.

mod common;

use alpha_core::capacity::{MAX_AGENTS, MAX_NODES};
use alpha_core::observation::{
    AgentState, FeatureScales, IntentRecords, NetworkInput, Observation, ObservationScratch, observe,
};
use alpha_core::{Action, Cell, Error, HostGrid, Intent, MapGraph, StaticGraph, intent};
use common::field;

struct World {
    grid: HostGrid,
    nodes: Vec<Cell>,
    goal_field: Vec<u16>,
    state: AgentState,
    own: Intent,
    others: Vec<Intent>,
}

/// A 12 × 16 room with a wall, the ego at (5, 2) heading to (5, 13), two other agents.
fn world() -> World {
    let mut grid = HostGrid::new(12, 16).unwrap();
    for row in 0..9 {
        grid.set_blocked(Cell::new(row, 8), true).unwrap();
    }
    let ego = Cell::new(5, 2);
    let goal = Cell::new(5, 13);
    let goal_field = field(&grid, goal);
    let own = intent(&grid, &goal_field, 0, ego, 10).unwrap();
    let others = [
        (1, Cell::new(3, 4), Cell::new(11, 0)),
        (2, Cell::new(10, 12), Cell::new(0, 0)),
    ]
    .map(|(id, cell, g)| intent(&grid, &field(&grid, g), id, cell, 10).unwrap())
    .to_vec();
    World {
        nodes: vec![Cell::new(1, 1), Cell::new(10, 8), Cell::new(1, 14), Cell::new(10, 1)],
        grid,
        goal_field,
        state: AgentState {
            cell: ego,
            goal,
            previous_action: Action::Right,
            previous_cell: Some(Cell::new(5, 1)),
        },
        own,
        others,
    }
}

fn observe_world(w: &World, received: &[Intent]) -> Result<Observation, Error> {
    let cells = w.grid.cell_count();
    let (mut agent_field, mut queue) = (vec![0; cells], vec![0; cells]);
    let mut scratch = ObservationScratch {
        agent_field: &mut agent_field,
        queue: &mut queue,
    };
    let visible = [(Cell::new(3, 4), Cell::new(11, 0))];
    observe(
        &w.grid,
        &w.nodes,
        &w.state,
        &w.goal_field,
        &w.own,
        received,
        &visible,
        &mut scratch,
    )
}

#[test]
fn own_record_comes_first_and_a_copy_of_it_is_skipped() {
    let w = world();
    let mut received = w.others.clone();
    received.push(w.own);
    let obs = observe_world(&w, &received).unwrap();
    assert_eq!(obs.intents.len(), 3);
    assert_eq!(obs.intents[0], w.own);
    assert_eq!(&obs.intents[1..], w.others.as_slice());
    assert_eq!(obs.static_graph.len(), 2 + w.nodes.len());
    // The back-step rule: the ego came from the left.
    assert!(!obs.valid.is_valid(Action::Left));
    assert!(obs.valid.is_valid(Action::Right) && obs.valid.is_valid(Action::Wait));
}

#[test]
fn normalised_values_are_the_raw_values_over_their_scales() {
    let w = world();
    let obs = observe_world(&w, &w.others).unwrap();
    let scales = FeatureScales {
        distance: 8.0,
        variance: 4.0,
    };
    let input = obs.normalise(&scales, IntentRecords::ALL);
    assert_eq!(input.static_len, obs.static_graph.len());
    assert_eq!(input.static_ego, obs.static_graph.ego());
    for (token, node) in input.static_tokens.iter().zip(obs.static_graph.nodes()) {
        let raw = [
            node.rel_col as f32,
            node.rel_row as f32,
            node.na as f32,
            node.dg as f32,
            node.od as f32,
        ];
        assert_eq!(*token, raw.map(|v| v / 8.0));
    }
    assert!(
        input.static_tokens[input.static_len..].iter().all(|t| *t == [0.0; 5]),
        "padding is zero"
    );
    assert_eq!(input.dynamic_len, 3);
    let ego = input.dynamic_tokens[0];
    assert_eq!((ego[0], ego[1]), (0.0, 0.0), "the ego's own record sits at the origin");
    let other = input.dynamic_tokens[1];
    let r = &w.others[0];
    assert_eq!((other[0], other[1]), ((4.0 - 2.0) / 8.0, (3.0 - 5.0) / 8.0));
    assert_eq!(other[2], (r.mean_col - 2.0) / 8.0);
    assert_eq!(other[3], r.var_col / 4.0);
    assert_eq!(other[4], (r.mean_row - 5.0) / 8.0);
    assert_eq!((other[6], other[7], other[8]), (r.dir_col, r.dir_row, r.mag / 8.0));
    assert!(input.dynamic_tokens[3..].iter().all(|t| *t == [0.0; 9]));
    let [dx, dy, distance, previous] = obs.local.vector;
    assert_eq!(input.vector, [dx, dy, distance / 8.0, previous / 4.0]);
    assert_eq!(input.fov[0][4][4], 1.0, "the ego in the agents channel");
    assert_eq!(input.fov[0][2][6], 1.0, "the visible agent at offset (−2, +2)");
    assert_eq!(input.valid, obs.valid.to_array());
}

#[test]
fn more_records_than_max_agents_is_an_error() {
    let w = world();
    let received: Vec<Intent> = (1..=MAX_AGENTS as u16)
        .map(|id| Intent {
            agent: id,
            ..w.others[0]
        })
        .collect();
    assert!(matches!(observe_world(&w, &received), Err(Error::TooManyAgents { .. })));
    assert!(observe_world(&w, &received[..MAX_AGENTS - 1]).is_ok());
}

#[test]
fn memory_stays_within_the_documented_sizes() {
    assert!(
        size_of::<Observation>() <= 6 * 1024 + 512,
        "{} B",
        size_of::<Observation>()
    );
    assert!(size_of::<NetworkInput>() <= 7 * 1024, "{} B", size_of::<NetworkInput>());
    assert!(
        size_of::<StaticGraph>() <= 64 + MAX_NODES * 16,
        "{} B",
        size_of::<StaticGraph>()
    );
    assert!(size_of::<MapGraph>() <= 4 * 1024 + 16, "{} B", size_of::<MapGraph>());
}
