//! One agent's complete observation at one step, raw and normalised: the one builder the
//! simulator, the trainer and the robot all call.
//!
//! Raw ([`Observation`]): the static graph ([`StaticGraph`]: ego, goal and kept skeleton nodes
//! with their integer features), the dynamic graph (the intent records the agent holds, its own
//! included), the 9×9 local view with the goal vector, and the valid actions.
//!
//! Normalised ([`NetworkInput`]): what the network sees, every value divided by a scale of
//! [`FeatureScales`] (stored in the weight blob so that trainer and robot agree):
//!
//! | input | values | scale |
//! |---|---|---|
//! | static token (5) | `[rel_col, rel_row, na, dg, od]` | all ÷ `distance` |
//! | dynamic token (9) | `[col, row, mean_col, var_col, mean_row, var_row, dir_col, dir_row, mag]` | positions and means made relative to the ego, then ÷ `distance`; variances ÷ `variance`; the unit vector as is; `mag` ÷ `distance` |
//! | FOV (4×9×9) | 0 or 1 | none |
//! | goal vector (4) | `[dx, dy, distance, previous action]` | unit vector as is; distance ÷ `distance`; action index ÷ 4 |
//!
//! # Memory for one robot (64 × 64 map, `MAX_NODES` = 50, `MAX_AGENTS` = 128)
//!
//! | what | bytes | when |
//! |---|---|---|
//! | [`FirmwareGrid`](crate::FirmwareGrid) | 516 | always |
//! | [`MapGraph`](crate::MapGraph) | 4 104 | always (built once per map) |
//! | skeleton scratch + skeleton | 5 a cell = 20 480 | once per map, then free |
//! | own goal field | 2 a cell = 8 192 | always |
//! | [`ObservationScratch`] (one BFS) | 4 a cell = 16 384 | each step |
//! | [`Observation`] | 6 312 | each step |
//! | [`NetworkInput`] | 6 952 | each step |
//!
//! Static state: 12.8 KiB; per-step working memory: 29.7 KiB (the sizes are checked by
//! `tests/observation.rs`).
//!
//! Each normalised value is one f32 subtraction of exactly representable integers (below 2²⁴)
//! and one f32 division: correctly rounded, relative error ≤ 2⁻²⁴ beyond the raw value's own.
//!
//! # The intent records the network sees ([`IntentRecords`])
//! The network attends to at most K dynamic tokens, K = [`NetConfig::max_agents`](crate::NetConfig)
//! (stored in the blob, so the trainer and the robot use the same K): the ego's own record
//! first, then the K − 1 others nearest to it. "Nearest" is the Manhattan distance between the
//! records' cells (the `cell` each record carries, the ego's own included), ties broken by the
//! lower agent id, then by the earlier position in the list (the receive order). With at most
//! K records, all are kept, in their given order (K = [`MAX_AGENTS`] keeps every record, as
//! before K existed); with more, the kept ones keep their relative order. This selection is
//! done here only, in the assembly behind [`Observation::normalise`] and
//! [`NetworkInput::from_parts`], which the simulator, the trainer and [`Robot`](crate::Robot)
//! all call. Cost: one key per record and one `select_nth_unstable` (linear time in the worst
//! case) over at most `MAX_AGENTS − 1` keys, 1.1 KiB of stack; no keys when no record is
//! dropped.

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::capacity::{FOV_CHANNELS, FOV_SIZE, MAX_AGENTS, MAX_NODES};
use crate::error::Error;
use crate::observation::fov::{LocalView, local_view};
use crate::observation::intent::Intent;
use crate::observation::static_graph::{NodeFeature, StaticGraph, static_graph};
use crate::world::grid::{Action, Cell, Grid};
use crate::world::valid_actions::{ValidActions, valid_actions};

/// Width of a static-graph token.
pub const STATIC_FEATURES: usize = 5;
/// Width of a dynamic-graph token.
pub const DYNAMIC_FEATURES: usize = 9;

/// What one agent knows of itself and the world at one step.
#[derive(Debug, Clone, Copy)]
pub struct AgentState {
    /// The agent's cell.
    pub cell: Cell,
    /// The agent's goal.
    pub goal: Cell,
    /// The action it chose at the previous step ([`Action::Wait`] at the start).
    pub previous_action: Action,
    /// The cell it stood on before its last move (`None` at the start or after a step in which
    /// it did not move): the back-step rule of the valid actions.
    pub previous_cell: Option<Cell>,
}

/// Caller scratch for one observation: one BFS from the agent (2 + 2 bytes a cell: 16 KiB for
/// 64 × 64).
#[derive(Debug)]
pub struct ObservationScratch<'a> {
    /// Distances from the agent, one entry per cell.
    pub agent_field: &'a mut [u16],
    /// BFS queue, one entry per cell.
    pub queue: &'a mut [u16],
}

/// One agent's raw observation: 6 312 bytes on x86-64 (`MAX_AGENTS` intent records of 40
/// bytes, `MAX_NODES` node features of 16 bytes, the 340-byte local view).
#[derive(Debug, Clone)]
pub struct Observation {
    /// The static graph: ego, goal and kept nodes.
    pub static_graph: StaticGraph,
    /// The dynamic graph: the records the agent holds, its own first.
    pub intents: Vec<Intent, MAX_AGENTS>,
    /// The local view and goal vector.
    pub local: LocalView,
    /// The valid actions.
    pub valid: ValidActions,
}

/// Builds the raw observation of the agent in `state`.
///
/// `map_nodes`: the map's skeleton nodes ([`MapGraph::nodes`](crate::MapGraph::nodes));
/// `goal_field`: the distance field of the agent's goal; `own`: the agent's own intent record
/// for this step; `received`: the records broadcast by the others (any order; a record carrying
/// the agent's own id is skipped); `visible`: the (cell, goal) of other agents as the agent
/// senses and hears them, for the local view.
///
/// Errors: any error of the parts, and [`Error::TooManyAgents`] for more than [`MAX_AGENTS`]
/// records.
#[allow(clippy::too_many_arguments)]
pub fn observe<const W: usize>(
    grid: &Grid<W>,
    map_nodes: &[Cell],
    state: &AgentState,
    goal_field: &[u16],
    own: &Intent,
    received: &[Intent],
    visible: &[(Cell, Cell)],
    scratch: &mut ObservationScratch<'_>,
) -> Result<Observation, Error> {
    let static_graph = static_graph(
        grid,
        map_nodes,
        state.cell,
        state.goal,
        goal_field,
        scratch.agent_field,
        scratch.queue,
    )?;
    let mut intents = Vec::new();
    let too_many = Error::TooManyAgents {
        agents: received.len() + 1,
        capacity: MAX_AGENTS,
    };
    intents.push(*own).map_err(|_| too_many)?;
    for record in received.iter().filter(|r| r.agent != own.agent) {
        intents.push(*record).map_err(|_| too_many)?;
    }
    let local = local_view(grid, state.cell, state.goal, state.previous_action, visible)?;
    let valid = valid_actions(grid, state.cell, state.previous_cell)?;
    Ok(Observation {
        static_graph,
        intents,
        local,
        valid,
    })
}

/// The scales that turn raw features into network inputs; see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FeatureScales {
    /// Cells per unit for positions, distances and path lengths.
    pub distance: f32,
    /// Squared cells per unit for path variances.
    pub variance: f32,
}

impl Default for FeatureScales {
    /// 32 cells and 16 squared cells: a 64 × 64 map spans about ±2, the variance of a
    /// 10-cell straight path (8.25) is about 0.5.
    fn default() -> Self {
        FeatureScales {
            distance: 32.0,
            variance: 16.0,
        }
    }
}

/// The number K of intent records the network sees: the ego's own and its K − 1 nearest
/// others (see the [module docs](self)). `1 ≤ K ≤ MAX_AGENTS`; a network's K is
/// [`NetConfig::intent_records`](crate::NetConfig::intent_records).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntentRecords(usize);

impl IntentRecords {
    /// K = [`MAX_AGENTS`]: every record is seen.
    pub const ALL: IntentRecords = IntentRecords(MAX_AGENTS);

    /// K = `records`; `None` outside `1..=MAX_AGENTS`.
    pub const fn new(records: usize) -> Option<Self> {
        if records >= 1 && records <= MAX_AGENTS {
            Some(IntentRecords(records))
        } else {
            None
        }
    }

    /// K.
    pub const fn get(self) -> usize {
        self.0
    }
}

impl Default for IntentRecords {
    /// [`IntentRecords::ALL`].
    fn default() -> Self {
        IntentRecords::ALL
    }
}

/// The normalised network input of one agent, padded to the capacities; `static_len` and
/// `dynamic_len` tokens are real, the rest zero. 6 952 bytes on x86-64.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkInput {
    /// Static tokens, `[rel_col, rel_row, na, dg, od]` scaled.
    pub static_tokens: [[f32; STATIC_FEATURES]; MAX_NODES],
    /// Number of real static tokens.
    pub static_len: usize,
    /// Index of the ego token among the static tokens.
    pub static_ego: usize,
    /// Dynamic tokens (intent records relative to the ego), the ego's own first.
    pub dynamic_tokens: [[f32; DYNAMIC_FEATURES]; MAX_AGENTS],
    /// Number of real dynamic tokens.
    pub dynamic_len: usize,
    /// The local view as 0.0 / 1.0.
    pub fov: [[[f32; FOV_SIZE]; FOV_SIZE]; FOV_CHANNELS],
    /// The goal vector, scaled.
    pub vector: [f32; 4],
    /// Valid actions, indexed by [`Action::index`].
    pub valid: [bool; 5],
}

impl Observation {
    /// The normalised network input: the ego's own record and its `records − 1` nearest others
    /// (see the [module docs](self)).
    pub fn normalise(&self, scales: &FeatureScales, records: IntentRecords) -> NetworkInput {
        // The heapless vectors hold at most MAX_NODES and MAX_AGENTS entries: nothing is cut.
        assemble(
            self.static_graph.nodes(),
            self.static_graph.ego(),
            &self.intents,
            &self.local,
            self.valid.to_array(),
            scales,
            records,
        )
    }
}

impl NetworkInput {
    /// The normalised network input of an observation given by its parts, as a stored
    /// demonstration keeps them: the static tokens (`nodes`, ego token at `ego`), the intent
    /// records (the agent's own first), the local view and the valid actions. The same arithmetic
    /// and the same choice of `records` intent records as [`Observation::normalise`], so a
    /// reader of stored parts gets the input the robot saw.
    ///
    /// Errors: [`Error::CapacityExceeded`] for more than [`MAX_NODES`] nodes or an `ego` past
    /// them, [`Error::TooManyAgents`] for more than [`MAX_AGENTS`] records.
    pub fn from_parts(
        nodes: &[NodeFeature],
        ego: usize,
        intents: &[Intent],
        local: &LocalView,
        valid: [bool; 5],
        scales: &FeatureScales,
        records: IntentRecords,
    ) -> Result<NetworkInput, Error> {
        if nodes.len() > MAX_NODES || ego >= nodes.len() {
            return Err(Error::CapacityExceeded {
                what: "static graph nodes (or the ego token's index)",
                capacity: MAX_NODES,
            });
        }
        if intents.len() > MAX_AGENTS {
            return Err(Error::TooManyAgents {
                agents: intents.len(),
                capacity: MAX_AGENTS,
            });
        }
        Ok(assemble(nodes, ego, intents, local, valid, scales, records))
    }
}

/// Which of `intents` (the ego's own first, at most [`MAX_AGENTS`]) the network sees: `true` for
/// the first and for the `records − 1` others nearest to it, by the key of the
/// [module docs](self) (distance, agent id, position). Every entry past `intents` is `false`.
fn seen_records(intents: &[Intent], records: IntentRecords) -> [bool; MAX_AGENTS] {
    let mut seen = [false; MAX_AGENTS];
    let n = intents.len().min(MAX_AGENTS);
    let Some(own) = intents.first() else {
        return seen;
    };
    if n <= records.get() {
        seen.iter_mut().take(n).for_each(|s| *s = true);
        return seen;
    }
    // Distance (at most 2 · 65 535, 17 bits) above the id (16 bits) above the position (below
    // MAX_AGENTS, 8 bits): distinct keys, ordered as the rule says.
    let mut keys = [0u64; MAX_AGENTS - 1];
    let others = intents.iter().take(n).enumerate().skip(1);
    for (key, (i, r)) in keys.iter_mut().zip(others) {
        *key = (u64::from(r.cell.manhattan(own.cell)) << 24) | (u64::from(r.agent) << 8) | i as u64;
    }
    let keys = keys.get_mut(..n - 1).unwrap_or(&mut []);
    // n > K, so keep = K − 1 < n − 1 = keys.len(): the guard holds, select_nth_unstable's index is
    // in range. Afterwards the `keep` smallest keys come first.
    let keep = records.get() - 1;
    if keep > 0 && keep < keys.len() {
        keys.select_nth_unstable(keep - 1);
    }
    if let Some(first) = seen.first_mut() {
        *first = true;
    }
    for key in keys.iter().take(keep) {
        if let Some(s) = seen.get_mut((key & 0xff) as usize) {
            *s = true;
        }
    }
    seen
}

/// Normalises the parts of an observation whose lengths fit the capacities (longer slices would
/// be cut by the zips: both callers check or guarantee them), keeping the intent records of
/// [`seen_records`].
fn assemble(
    nodes: &[NodeFeature],
    ego: usize,
    intents: &[Intent],
    local: &LocalView,
    valid: [bool; 5],
    scales: &FeatureScales,
    records: IntentRecords,
) -> NetworkInput {
    let d = scales.distance;
    let mut static_tokens = [[0.0; STATIC_FEATURES]; MAX_NODES];
    for (token, node) in static_tokens.iter_mut().zip(nodes) {
        *token = [
            f32::from(node.rel_col) / d,
            f32::from(node.rel_row) / d,
            f32::from(node.na) / d,
            f32::from(node.dg) / d,
            f32::from(node.od) / d,
        ];
    }
    let mut dynamic_tokens = [[0.0; DYNAMIC_FEATURES]; MAX_AGENTS];
    let (ego_row, ego_col) = intents
        .first()
        .map_or((0.0, 0.0), |own| (f32::from(own.cell.row), f32::from(own.cell.col)));
    let seen = seen_records(intents, records);
    let kept = intents.iter().zip(seen).filter_map(|(r, s)| s.then_some(r));
    let mut dynamic_len = 0;
    for (token, r) in dynamic_tokens.iter_mut().zip(kept) {
        dynamic_len += 1;
        *token = [
            (f32::from(r.cell.col) - ego_col) / d,
            (f32::from(r.cell.row) - ego_row) / d,
            (r.mean_col - ego_col) / d,
            r.var_col / scales.variance,
            (r.mean_row - ego_row) / d,
            r.var_row / scales.variance,
            r.dir_col,
            r.dir_row,
            r.mag / d,
        ];
    }
    let mut fov = [[[0.0; FOV_SIZE]; FOV_SIZE]; FOV_CHANNELS];
    for (plane, raw) in fov.iter_mut().zip(&local.channels) {
        for (row, raw_row) in plane.iter_mut().zip(raw) {
            for (v, r) in row.iter_mut().zip(raw_row) {
                *v = f32::from(*r);
            }
        }
    }
    let [dx, dy, distance, previous] = local.vector;
    NetworkInput {
        static_tokens,
        static_len: nodes.len().min(MAX_NODES),
        static_ego: ego,
        dynamic_tokens,
        dynamic_len,
        fov,
        vector: [dx, dy, distance / d, previous / 4.0],
        valid,
    }
}
