//! The augmented static graph of one agent at one step: the paper's *global static
//! observation* (section IV.A, "Augmented Static Graph"), built from the map's skeleton nodes,
//! one breadth-first search from the agent and the agent's goal field.
//!
//! # Features
//! For a token at cell `v`, with the agent at `s`, its goal at `g`, `A(x, y)` the length of a
//! shortest 4-connected path and `M(x, y)` the Manhattan distance:
//!
//! | field | formula | meaning |
//! |---|---|---|
//! | `rel_row`, `rel_col` | `v − s` | position relative to the agent |
//! | `na` (node accessibility) | `A(s, v) − M(s, v)` | detour, caused by obstacles, to get from the agent to `v` |
//! | `dg` (detour-to-goal) | `A(g, v) − M(g, v)` | detour to get from `v` to the goal |
//! | `od` (off-route degree) | `A(s, v) + A(v, g) − A(s, g)` | extra length of the agent's route when it passes through `v` |
//!
//! All three are raw, non-negative integers: a 4-connected path is never shorter than the
//! Manhattan distance (so `na`, `dg` ≥ 0), and the triangle inequality gives `od` ≥ 0; `od` = 0
//! exactly on the cells of some shortest path from the agent to its goal. They are `u16`
//! because every distance of a grid of at most [`MAX_CELLS`](crate::MAX_CELLS) cells is below
//! 65 535; `od` can exceed that only on a pathological maze with paths of 32 768 or more steps,
//! which is [`Error::DistanceOverflow`], as is an offset beyond the `i16` range (a grid taller or
//! wider than 32 768 cells). Scaling to the network's input range is left to the network's
//! feature normalisation.
//!
//! `A(s, ·)` comes from one BFS from the agent (into the caller's `agent_field`), `A(·, g)` from
//! the goal field (computed once per goal; moves are symmetric, so it holds the distances *to*
//! the goal as well as from it). There is never a search per node.
//!
//! # Tokens
//! In order: the **ego** token (the agent's own cell, index [`EGO_TOKEN`] = 0), the **goal**
//! token (the goal cell, index [`GOAL_TOKEN`] = 1), then the kept map nodes in the order of the
//! `nodes` slice. Ego and goal use the same formulas: the ego token has `na = od = 0` and
//! `dg = A(g, s) − M(g, s)`, the goal token `dg = od = 0` and `na = A(s, g) − M(s, g)`. A map
//! node on the agent's or the goal's cell is kept as an ordinary node besides the ego or goal
//! token.
//!
//! # Which map nodes are kept
//! - A node that the agent cannot reach (another connected component of the free space) is left
//!   out: its distances, and so its features, do not exist.
//! - When more reachable nodes remain than [`MAX_KEPT_NODES`] = `MAX_NODES − 2`, the most
//!   relevant are kept, deterministically: smallest off-route degree first (the nodes on or near
//!   the agent's route), ties by the smaller `A(s, v)` (nearer the agent), then by the smaller
//!   index in `nodes`. The paper drops nodes at random instead; a fixed rule makes the
//!   observation reproducible and identical on the host and the robot.
//!
//! # Cost
//! One [`distance_field`] from the agent (`O(cells)`, ≈ 10 µs on a 64 × 64 room map on an x86-64
//! host), then `O(nodes · log MAX_KEPT_NODES)` for the selection (a bounded max-heap of the best
//! keys) and a sort of the kept ones: a few µs for [`MAX_MAP_NODES`] nodes. No heap memory; the
//! result is about 700 bytes on the stack.

use heapless::Vec;
use heapless::binary_heap::{BinaryHeap, Max};
use serde::{Deserialize, Serialize};

use crate::capacity::{MAX_MAP_NODES, MAX_NODES};
use crate::error::Error;
use crate::world::distance_field::{UNREACHABLE, distance_field};
use crate::world::grid::{Cell, Grid};

/// Map nodes kept per agent: [`MAX_NODES`] minus the ego and goal tokens (48).
pub const MAX_KEPT_NODES: usize = MAX_NODES - 2;

/// Token index of the ego node in every [`StaticGraph`].
pub const EGO_TOKEN: usize = 0;

/// Token index of the goal node in every [`StaticGraph`].
pub const GOAL_TOKEN: usize = 1;

/// Marker of the ego and goal tokens in the map-node index list.
const NOT_A_MAP_NODE: u16 = u16::MAX;

/// The features of one token of the static graph (see the [module docs](self) for the
/// formulas). Raw integers; 14 bytes of payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct NodeFeature {
    /// The token's cell.
    pub cell: Cell,
    /// `cell.row − agent.row`: positive below the agent.
    pub rel_row: i16,
    /// `cell.col − agent.col`: positive right of the agent.
    pub rel_col: i16,
    /// Node accessibility, `A(agent, cell) − M(agent, cell)` ≥ 0.
    pub na: u16,
    /// Detour-to-goal, `A(goal, cell) − M(goal, cell)` ≥ 0.
    pub dg: u16,
    /// Off-route degree, `A(agent, cell) + A(cell, goal) − A(agent, goal)` ≥ 0.
    pub od: u16,
}

/// The augmented static graph of one agent: the ego token, the goal token and up to
/// [`MAX_KEPT_NODES`] map nodes, in the order of the [module docs](self).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StaticGraph {
    nodes: Vec<NodeFeature, MAX_NODES>,
    map_nodes: Vec<u16, MAX_NODES>,
    ego: usize,
    goal: usize,
}

impl StaticGraph {
    /// All tokens: ego, goal, then the kept map nodes in `nodes` order. Never fewer than 2.
    pub fn nodes(&self) -> &[NodeFeature] {
        &self.nodes
    }

    /// Number of tokens, 2 to [`MAX_NODES`].
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: the ego and goal tokens are always there.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Token index of the ego node ([`EGO_TOKEN`]).
    pub fn ego(&self) -> usize {
        self.ego
    }

    /// Token index of the goal node ([`GOAL_TOKEN`]).
    pub fn goal(&self) -> usize {
        self.goal
    }

    /// The ego token.
    pub fn ego_node(&self) -> &NodeFeature {
        // Built with the ego token at EGO_TOKEN; the vector is never shorter.
        &self.nodes[self.ego]
    }

    /// The goal token.
    pub fn goal_node(&self) -> &NodeFeature {
        &self.nodes[self.goal]
    }

    /// Index into the `nodes` slice given to [`static_graph`] of token `token`; `None` for the
    /// ego and goal tokens and past the last token.
    pub fn map_node(&self, token: usize) -> Option<usize> {
        self.map_nodes
            .get(token)
            .filter(|i| **i != NOT_A_MAP_NODE)
            .map(|i| usize::from(*i))
    }
}

/// Builds the static graph of the agent at `agent` with goal `goal` (see the
/// [module docs](self)).
///
/// - `nodes`: the map's graph nodes (at most [`MAX_MAP_NODES`], else
///   [`Error::CapacityExceeded`]), each a free cell on the map ([`Error::CellOutOfMap`],
///   [`Error::CellBlocked`]).
/// - `goal_field`: the [`distance_field`] of `goal` on this grid, at least `grid.cell_count()`
///   entries ([`Error::BufferTooSmall`]). A field that is not the goal's (the goal cell not at
///   distance 0, the agent's distance not the one the agent's BFS finds, a reachable node at
///   [`UNREACHABLE`] or closer than its Manhattan distance) is [`Error::FieldMismatch`].
/// - `agent_field`, `queue`: scratch for the BFS from the agent, each at least
///   `grid.cell_count()` entries; `agent_field` is left holding the agent's distance field,
///   which the caller may reuse.
///
/// The agent and the goal must be free cells on the map ([`Error::CellOutOfMap`],
/// [`Error::CellBlocked`]), and the goal reachable from the agent ([`Error::Unreachable`] of the
/// agent's cell).
pub fn static_graph<const W: usize>(
    grid: &Grid<W>,
    nodes: &[Cell],
    agent: Cell,
    goal: Cell,
    goal_field: &[u16],
    agent_field: &mut [u16],
    queue: &mut [u16],
) -> Result<StaticGraph, Error> {
    if nodes.len() > MAX_MAP_NODES {
        return Err(Error::CapacityExceeded {
            what: "map nodes",
            capacity: MAX_MAP_NODES,
        });
    }
    let cells = grid.cell_count();
    let goal_field = goal_field.get(..cells).ok_or(Error::BufferTooSmall {
        needed: cells,
        got: goal_field.len(),
    })?;
    let goal_index = free_index(grid, goal)?;
    if goal_field.get(goal_index) != Some(&0) {
        return Err(Error::FieldMismatch(goal));
    }
    distance_field(grid, agent, agent_field, queue)?;
    let agent_field = &agent_field[..cells];
    let agent_index = grid.index(agent)?;
    let route = distance(agent_field, goal_index);
    if route == UNREACHABLE {
        return Err(Error::Unreachable(agent));
    }
    if distance(goal_field, agent_index) != route {
        return Err(Error::FieldMismatch(agent));
    }
    let fields = Fields {
        agent,
        goal,
        route: u32::from(route),
        agent_field,
        goal_field,
    };

    // The MAX_KEPT_NODES smallest keys (od, A(s, v), index), packed into one integer so that
    // integer order is key order: od < 2^17, A < 2^16, index < 2^16.
    let mut best: BinaryHeap<u64, Max, MAX_KEPT_NODES> = BinaryHeap::new();
    for (k, &cell) in nodes.iter().enumerate() {
        let index = free_index(grid, cell)?;
        let from_agent = distance(agent_field, index);
        if from_agent == UNREACHABLE {
            continue;
        }
        let od = fields.off_route(cell, index)?;
        // k < MAX_MAP_NODES = 1024.
        let key = (u64::from(od) << 32) | (u64::from(from_agent) << 16) | k as u64;
        if let Err(key) = best.push(key) {
            if let Some(mut worst) = best.peek_mut() {
                if key < *worst {
                    // Dropping the guard restores the heap order.
                    *worst = key;
                }
            }
        }
    }
    let mut kept = best.into_vec();
    kept.sort_unstable_by_key(|key| key & 0xFFFF);

    let mut graph = StaticGraph {
        nodes: Vec::new(),
        map_nodes: Vec::new(),
        ego: EGO_TOKEN,
        goal: GOAL_TOKEN,
    };
    let tokens = [(agent, agent_index, NOT_A_MAP_NODE), (goal, goal_index, NOT_A_MAP_NODE)]
        .into_iter()
        .chain(kept.iter().filter_map(|key| {
            let k = (key & 0xFFFF) as u16;
            let cell = *nodes.get(usize::from(k))?;
            // Every kept node passed `free_index` above.
            let index = grid.index(cell).ok()?;
            Some((cell, index, k))
        }));
    for (cell, index, k) in tokens {
        let feature = fields.feature(cell, index)?;
        // At most 2 + MAX_KEPT_NODES = MAX_NODES tokens.
        graph.nodes.push(feature).map_err(|_| capacity_exceeded())?;
        graph.map_nodes.push(k).map_err(|_| capacity_exceeded())?;
    }
    Ok(graph)
}

fn capacity_exceeded() -> Error {
    Error::CapacityExceeded {
        what: "static graph tokens",
        capacity: MAX_NODES,
    }
}

/// Row-major index of `cell`, which must be free.
fn free_index<const W: usize>(grid: &Grid<W>, cell: Cell) -> Result<usize, Error> {
    let index = grid.index(cell)?;
    if grid.is_free_index(index) {
        Ok(index)
    } else {
        Err(Error::CellBlocked(cell))
    }
}

fn distance(field: &[u16], index: usize) -> u16 {
    field.get(index).copied().unwrap_or(UNREACHABLE)
}

/// The two fields of one agent and what the features need besides.
struct Fields<'a> {
    agent: Cell,
    goal: Cell,
    /// `A(agent, goal)`.
    route: u32,
    agent_field: &'a [u16],
    goal_field: &'a [u16],
}

impl Fields<'_> {
    /// `A(s, v)` and `A(v, g)` of a cell reachable from the agent.
    fn distances(&self, cell: Cell, index: usize) -> Result<(u32, u32), Error> {
        let from_agent = distance(self.agent_field, index);
        let to_goal = distance(self.goal_field, index);
        if from_agent == UNREACHABLE || to_goal == UNREACHABLE {
            // The agent reaches both the goal and this cell, so the goal does too.
            return Err(Error::FieldMismatch(cell));
        }
        Ok((u32::from(from_agent), u32::from(to_goal)))
    }

    /// The off-route degree, before its conversion to `u16`.
    fn off_route(&self, cell: Cell, index: usize) -> Result<u32, Error> {
        let (from_agent, to_goal) = self.distances(cell, index)?;
        (from_agent + to_goal)
            .checked_sub(self.route)
            .ok_or(Error::FieldMismatch(cell))
    }

    fn feature(&self, cell: Cell, index: usize) -> Result<NodeFeature, Error> {
        let (from_agent, to_goal) = self.distances(cell, index)?;
        let na = from_agent
            .checked_sub(self.agent.manhattan(cell))
            .ok_or(Error::FieldMismatch(cell))?;
        let dg = to_goal
            .checked_sub(self.goal.manhattan(cell))
            .ok_or(Error::FieldMismatch(cell))?;
        let od = self.off_route(cell, index)?;
        let offset = |to: u16, from: u16| i16::try_from(i32::from(to) - i32::from(from));
        let (Ok(rel_row), Ok(rel_col)) = (offset(cell.row, self.agent.row), offset(cell.col, self.agent.col)) else {
            return Err(Error::DistanceOverflow);
        };
        let narrow = |x: u32| u16::try_from(x).map_err(|_| Error::DistanceOverflow);
        Ok(NodeFeature {
            cell,
            rel_row,
            rel_col,
            na: narrow(na)?,
            dg: narrow(dg)?,
            od: narrow(od)?,
        })
    }
}
