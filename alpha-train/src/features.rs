//! Host-side wrappers around `alpha-core`'s observation code: heap scratch, the map graph of a
//! whole map, every agent's observation in a running simulator, and the JSON feature dump.

use alpha_core::capacity::{FOV_SIZE, MAX_AGENTS};
use alpha_core::observation::{AgentState, Observation, ObservationScratch, observe};
use alpha_core::{Action, Cell, HostGrid, Intent, MapGraph, SkeletonScratch, Thinning, intent};
use serde_json::json;

use crate::policy::GoalFields;
use crate::sim::Simulator;

/// The skeleton and graph nodes of one map, computed once.
#[derive(Debug, Clone)]
pub struct MapFeatures {
    /// The graph nodes.
    pub graph: MapGraph,
    /// The thinning used.
    pub thinning: Thinning,
    skeleton: Vec<u8>,
    width: usize,
}

impl MapFeatures {
    /// Thins `grid`'s free space and extracts its nodes.
    pub fn build(grid: &HostGrid, thinning: Thinning) -> Result<Self, alpha_core::Error> {
        let cells = grid.cell_count();
        let (mut distance, mut order, mut skeleton) = (vec![0u16; cells], vec![0u16; cells], vec![0u8; cells]);
        let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
        let graph = MapGraph::build(grid, thinning, &mut skeleton, &mut scratch)?;
        Ok(MapFeatures {
            graph,
            thinning,
            skeleton,
            width: grid.width(),
        })
    }

    /// The skeleton cells, row-major.
    pub fn skeleton_cells(&self) -> impl Iterator<Item = Cell> + '_ {
        let width = self.width.max(1);
        self.skeleton
            .iter()
            .enumerate()
            .filter(|(_, s)| **s != 0)
            .map(move |(i, _)| Cell::new((i / width) as u16, (i % width) as u16))
    }
}

/// Why [`TeamObserver::observe`] could not build an observation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ObserveError {
    /// The agent is not in the team (or has no intent record or goal field).
    #[error("agent {agent} does not exist (the team has {agents} agents, {intents} intent records)")]
    NoSuchAgent {
        /// The agent asked for.
        agent: usize,
        /// Agents in the simulator.
        agents: usize,
        /// Intent records given.
        intents: usize,
    },
    /// `alpha-core`'s observation code refused its input.
    #[error(transparent)]
    Core(#[from] alpha_core::Error),
}

/// Builds every agent's observation in a running simulator with `alpha-core`'s
/// [`observe`]: the one observation code, shared with the robot.
///
/// Each agent computes its own intent record; the records it holds are its own plus the
/// others' broadcasts, the nearest `MAX_AGENTS − 1` by Manhattan distance (ties by id) when the
/// team is larger (what one robot can hold). Of those the network sees its K nearest
/// ([`IntentRecords`](alpha_core::observation::IntentRecords)): that choice is `alpha-core`'s, in
/// [`Observation::normalise`]. The local view gets the agents inside the agent's field of view.
#[derive(Debug, Clone)]
pub struct TeamObserver {
    /// The map's skeleton and nodes.
    pub map: MapFeatures,
    /// Every agent's goal field.
    pub fields: GoalFields,
    /// Cells of the path ahead summarised by each intent record.
    pub horizon: usize,
    /// Scratch of the per-agent BFS, reused by every observation (4 bytes a cell).
    agent_field: Vec<u16>,
    queue: Vec<u16>,
}

impl TeamObserver {
    /// Precomputes the map graph and every agent's goal field.
    pub fn new(grid: &HostGrid, goals: &[Cell], thinning: Thinning, horizon: usize) -> Result<Self, alpha_core::Error> {
        Ok(TeamObserver {
            map: MapFeatures::build(grid, thinning)?,
            fields: GoalFields::new(grid, goals)?,
            horizon,
            agent_field: vec![0; grid.cell_count()],
            queue: vec![0; grid.cell_count()],
        })
    }

    /// Every agent's intent record at the simulator's current state.
    pub fn intents(&self, sim: &Simulator) -> Result<Vec<Intent>, alpha_core::Error> {
        sim.positions()
            .iter()
            .enumerate()
            .map(|(i, cell)| {
                let field = self.fields.field(i).ok_or(alpha_core::Error::LengthMismatch {
                    agents: sim.positions().len(),
                    got: i,
                })?;
                let id = u16::try_from(i).map_err(|_| alpha_core::Error::TooManyAgents {
                    agents: sim.positions().len(),
                    capacity: usize::from(u16::MAX),
                })?;
                intent(sim.grid(), field, id, *cell, self.horizon)
            })
            .collect()
    }

    /// Agent `agent`'s raw observation, given every agent's intent record of this step.
    pub fn observe(&mut self, sim: &Simulator, intents: &[Intent], agent: usize) -> Result<Observation, ObserveError> {
        let grid = sim.grid();
        let (positions, goals) = (sim.positions(), sim.goals());
        let (Some(cell), Some(goal), Some(own), Some(field)) = (
            positions.get(agent),
            goals.get(agent),
            intents.get(agent),
            self.fields.field(agent),
        ) else {
            return Err(ObserveError::NoSuchAgent {
                agent,
                agents: positions.len(),
                intents: intents.len(),
            });
        };
        let mut received = Vec::new();
        received_records(intents, agent, *cell, &mut received);
        let mut visible = Vec::new();
        visible_agents(positions, goals, agent, *cell, &mut visible);
        let state = AgentState {
            cell: *cell,
            goal: *goal,
            previous_action: sim.previous_actions().get(agent).copied().unwrap_or(Action::Wait),
            previous_cell: sim.previous_cells().get(agent).copied().flatten(),
        };
        let mut scratch = ObservationScratch {
            agent_field: &mut self.agent_field,
            queue: &mut self.queue,
        };
        Ok(observe(
            grid,
            self.map.graph.nodes(),
            &state,
            field,
            own,
            &received,
            &visible,
            &mut scratch,
        )?)
    }
}

/// The records that agent `agent`, standing on `cell`, holds besides its own: the other agents'
/// broadcasts (`intents`, any order; records carrying `agent`'s id are skipped), nearest first
/// by Manhattan distance from `cell`, ties by id, at most `MAX_AGENTS − 1` (the dynamic graph's
/// capacity less the agent's own record). Written into `out`, which is cleared first. The one
/// selection rule of the simulator's observations and the model policy's robots, for what a
/// robot holds; the K records the network sees are chosen from these by `alpha-core` with the
/// same key.
pub fn received_records(intents: &[Intent], agent: usize, cell: Cell, out: &mut Vec<Intent>) {
    let key = |r: &Intent| (r.cell.manhattan(cell), r.agent);
    out.clear();
    out.extend(intents.iter().filter(|r| usize::from(r.agent) != agent).copied());
    let keep = MAX_AGENTS - 1;
    if out.len() > keep {
        out.select_nth_unstable_by_key(keep, key);
        out.truncate(keep);
    }
    // Ids are distinct, so the order is fully determined.
    out.sort_unstable_by_key(key);
}

/// The (cell, goal) of every agent other than `agent` inside the field of view
/// (`FOV_SIZE × FOV_SIZE`) centred on `cell`, in agent order: what the agent senses. Written into
/// `out`, which is cleared first.
pub fn visible_agents(positions: &[Cell], goals: &[Cell], agent: usize, cell: Cell, out: &mut Vec<(Cell, Cell)>) {
    let radius = (FOV_SIZE / 2) as u16;
    out.clear();
    out.extend(
        positions
            .iter()
            .zip(goals)
            .enumerate()
            .filter(|(j, (p, _))| {
                *j != agent && p.row.abs_diff(cell.row) <= radius && p.col.abs_diff(cell.col) <= radius
            })
            .map(|(_, (p, g))| (*p, *g)),
    );
}

/// The JSON feature dump of `alpha features`: node and intent positions in absolute map
/// coordinates, raw (unscaled) distances, `fov[channel][row][col]` with the agent at `[4][4]`.
pub fn features_json(obs: &Observation) -> serde_json::Value {
    let nodes: Vec<_> = obs
        .static_graph
        .nodes()
        .iter()
        .map(|n| json!({"row": n.cell.row, "col": n.cell.col, "na": n.na, "dg": n.dg, "od": n.od}))
        .collect();
    let intents: Vec<_> = obs
        .intents
        .iter()
        .map(|r| {
            json!({"id": r.agent, "row": r.cell.row, "col": r.cell.col, "mean_row": r.mean_row,
                "mean_col": r.mean_col, "var_row": r.var_row, "var_col": r.var_col,
                "dir_row": r.dir_row, "dir_col": r.dir_col, "mag": r.mag})
        })
        .collect();
    let valid: Vec<_> = obs.valid.iter().map(|a| json!(a)).collect();
    json!({
        "nodes": nodes,
        "ego": obs.static_graph.ego(),
        "goal": obs.static_graph.goal(),
        "intents": intents,
        "fov": obs.local.channels,
        "vector": obs.local.vector,
        "valid_actions": valid,
    })
}
