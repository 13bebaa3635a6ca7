//! Escape: a short joint plan for a group of agents that one-step PIBT leaves stuck.
//!
//! PIBT decides one step at a time, so some meetings it never resolves: two agents head-on in
//! a one-cell corridor that is part of a loop (one has to go round), or two agents in a
//! dead-end corridor whose goals are in the wrong order (both have to leave and come back in
//! turn). What is left of such an episode is a few agents that stay off their goals until the
//! step limit. [`plan_escape`] plans their way out with a small complete search:
//!
//! 1. **The window**: the free cells within `radius` steps of the stuck agent (a ball of the
//!    map's shortest paths, inside the square of side `2 × radius + 1` around it), so that a
//!    corridor and the way round its loop fit in one window.
//! 2. **The group**: the stuck agent and the agents in the window nearest to it (in steps):
//!    2, 4, 8 and then [`ESCAPE_AGENTS`] in all ([`GROUP_SIZES`]), one search each until one
//!    finds a plan; every other agent in the window, and every agent the caller marks busy, is
//!    an obstacle where it stands.
//! 3. **The targets**: the stuck agent first: its goal if it lies free in the window, else the
//!    window cell nearest to its goal (by the caller's distance field), so that it never ends
//!    farther from its goal than it starts. Then a member whose goal lies free in the window,
//!    unclaimed, goes to its goal. Every other member comes back to the cell it stands on, or,
//!    if that is another member's target, to the nearest cell that nobody claims.
//! 4. **The search**: LaCAM (Okumura, "LaCAM: Search-Based Algorithm for Quick Multi-Agent
//!    Pathfinding", AAAI-23), written from the paper: a depth-first search over the group's
//!    configurations whose successors come from one [`pibt_step`] on the window under the
//!    constraints of a lazily grown constraint tree. A successor already known goes back on top
//!    of the open stack, as in LaCAM\* (IJCAI-23), so the search goes on from there instead of
//!    digging deeper into one node's constraints. It is complete within its memory: if the
//!    window problem has a solution and the scratch holds the search, it finds one.
//!
//! The result is an [`EscapePlan`]: the members' moves, one joint move a step, every step free
//! of vertex and swap conflicts among the members and between them and the obstacles. Carrying
//! it out is the caller's part: the members follow it with the highest PIBT priority, and a
//! member that cannot make its planned move ends the plan.
//!
//! # Memory
//! [`EscapeScratch`] holds the window (one distance field a member over the largest window of
//! 63 × 63 cells, the PIBT table and scratch: about 150 KiB). The search lives in a slice of
//! [`SearchSlot`]s the caller lends (356 bytes each: one configuration node and 16 constraint
//! nodes), so that its size is the caller's choice: a robot lends what it can spare, the host
//! lends [`HOST_SEARCH_SLOTS`] (4,096 slots, 1.4 MiB). A group of two may use every constraint
//! node, a group of `k` more `2 / k` of them: each group size costs about the same, and the
//! smallest groups, whose corridor swaps take the longest searches, get the most.

use crate::error::Error;
use crate::shield::pibt::{PibtScratch, PibtSlot, Preferences, pibt_step};
use crate::shield::preferences::distance_ranked;
use crate::world::distance_field::{UNREACHABLE, distance_at, distance_field};
use crate::world::grid::{Action, Cell, Grid};
use crate::world::random::shuffle;
use crate::world::valid_actions::valid_actions;

/// Largest group of one escape: the stuck agent and up to 15 others.
pub const ESCAPE_AGENTS: usize = 16;

/// Largest window radius, in steps: the window lies inside a square of at most 63 × 63 cells.
pub const MAX_ESCAPE_RADIUS: u16 = 31;

/// The group sizes [`plan_escape`] tries in turn, the first plan winning: a small group
/// searches fast, a larger one can move more of the agents in the way.
pub const GROUP_SIZES: [usize; 4] = [2, 4, 8, ESCAPE_AGENTS];

/// Longest plan, in steps. A plan is `ESCAPE_AGENTS` bytes a step: 2 KiB.
pub const MAX_PLAN_STEPS: usize = 128;

/// Cells of the largest window.
const WINDOW_CELLS: usize = (2 * MAX_ESCAPE_RADIUS as usize + 1) * (2 * MAX_ESCAPE_RADIUS as usize + 1);

/// A grid with room for the largest window (4096 cells).
type WindowGrid = Grid<64>;

/// No node / no constraint.
const NONE: u32 = u32::MAX;

/// What [`plan_escape`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EscapeOutcome {
    /// A plan, written into the [`EscapePlan`].
    Planned,
    /// Every member already stands on its target: there is nothing to plan.
    AtTargets,
    /// The window problem has no solution (the search space is exhausted, or a member cannot
    /// reach its target inside the window).
    NoPlan,
    /// The search ran out of nodes or constraints, or its plan is longer than
    /// [`MAX_PLAN_STEPS`].
    OutOfMemory,
}

/// What [`plan_escape`] is asked: the team, the stuck agent and the window's size.
#[derive(Debug, Clone, Copy)]
pub struct EscapeRequest<'a> {
    /// Every agent's cell (free and distinct), indexed by agent.
    pub positions: &'a [Cell],
    /// Every agent's goal.
    pub goals: &'a [Cell],
    /// Agents that may not join the group (for example members of another plan under way):
    /// obstacles where they stand.
    pub busy: &'a [bool],
    /// The stuck agent, the centre of the window.
    pub stuck: usize,
    /// The stuck agent's goal distance on the whole map (row-major, as
    /// [`distance_field`](fn@distance_field) writes it): where its goal lies outside the window, it
    /// goes to the window cell of the smallest distance.
    pub stuck_field: &'a [u16],
    /// How far the window reaches from the stuck agent, in steps, at most [`MAX_ESCAPE_RADIUS`].
    pub radius: u16,
    /// Seed of the search's tie-breaks: same request and seed, same plan.
    pub seed: u64,
}

/// A plan of [`plan_escape`]: the members (agent indices) and each member's action at each step.
#[derive(Debug, Clone)]
pub struct EscapePlan {
    members: [u16; ESCAPE_AGENTS],
    member_count: usize,
    targets: [Cell; ESCAPE_AGENTS],
    steps: usize,
    moves: [[Action; ESCAPE_AGENTS]; MAX_PLAN_STEPS],
}

impl EscapePlan {
    /// An empty plan (no members, no steps).
    pub const fn new() -> Self {
        EscapePlan {
            members: [0; ESCAPE_AGENTS],
            member_count: 0,
            targets: [Cell::new(0, 0); ESCAPE_AGENTS],
            steps: 0,
            moves: [[Action::Wait; ESCAPE_AGENTS]; MAX_PLAN_STEPS],
        }
    }

    /// The members' agent indices; the stuck agent first.
    pub fn members(&self) -> &[u16] {
        &self.members[..self.member_count]
    }

    /// Where the plan takes each member (map cells, in the order of [`members`](Self::members)).
    pub fn targets(&self) -> &[Cell] {
        &self.targets[..self.member_count]
    }

    /// Number of steps.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The members' actions at `step` (in the order of [`members`](Self::members)), or `None`
    /// past the last step.
    pub fn moves(&self, step: usize) -> Option<&[Action]> {
        (step < self.steps).then(|| &self.moves[step][..self.member_count])
    }

    /// Renames every member (an index into the request's team) with `name`: the escape
    /// exchange's planner knows its team by local index, its robots by id.
    pub(crate) fn rename_members(&mut self, name: impl Fn(u16) -> u16) {
        for member in &mut self.members[..self.member_count] {
            *member = name(*member);
        }
    }
}

impl Default for EscapePlan {
    fn default() -> Self {
        Self::new()
    }
}

/// A configuration of the search: one window cell index a member.
type Config = [u16; ESCAPE_AGENTS];

/// A high-level node: a configuration, the PIBT priorities that order its members, its parent
/// and the queue of its constraint tree (a list through [`Constraint::next`]). 92 bytes.
#[derive(Debug, Clone, Copy)]
struct Node {
    config: Config,
    priority: [u16; ESCAPE_AGENTS],
    order: [u8; ESCAPE_AGENTS],
    parent: u32,
    head: u32,
    tail: u32,
}

impl Node {
    const EMPTY: Node = Node {
        config: [0; ESCAPE_AGENTS],
        priority: [0; ESCAPE_AGENTS],
        order: [0; ESCAPE_AGENTS],
        parent: NONE,
        head: NONE,
        tail: NONE,
    };
}

/// A low-level node: member `agent` goes to window cell `cell`, on top of its parent's
/// constraints (`depth` of them in all). 12 bytes.
#[derive(Debug, Clone, Copy)]
struct Constraint {
    parent: u32,
    next: u32,
    cell: u16,
    agent: u8,
    depth: u8,
}

impl Constraint {
    const EMPTY: Constraint = Constraint {
        parent: NONE,
        next: NONE,
        cell: 0,
        agent: 0,
        depth: 0,
    };
}

/// Constraint nodes (with as many open-stack entries) a [`SearchSlot`] holds beside its one
/// configuration node: searches measured here make 6–16 constraint nodes a configuration.
const SLOT_CONSTRAINTS: usize = 16;

/// Hash-table entries of a [`SearchSlot`]: the table of known configurations stays at most half
/// full.
const SLOT_TABLE: usize = 2;

/// One unit of the search's memory, lent by the caller: room for one configuration node (92
/// bytes), 16 constraint nodes with their open-stack entries (16 bytes each)
/// and two hash-table entries: 356 bytes. A static array on a robot, a `Vec` on the host (see
/// [`HOST_SEARCH_SLOTS`]). Its contents between calls carry no meaning.
#[derive(Debug, Clone, Copy)]
pub struct SearchSlot {
    node: Node,
    constraints: [Constraint; SLOT_CONSTRAINTS],
    open: [u32; SLOT_CONSTRAINTS],
    table: [u32; SLOT_TABLE],
}

impl SearchSlot {
    /// An unused slot.
    pub const EMPTY: SearchSlot = SearchSlot {
        node: Node::EMPTY,
        constraints: [Constraint::EMPTY; SLOT_CONSTRAINTS],
        open: [NONE; SLOT_CONSTRAINTS],
        table: [NONE; SLOT_TABLE],
    };
}

/// Search slots the host's shield lends its escapes: 4,096 (1.4 MiB, on the heap), 65,536
/// constraint nodes.
pub const HOST_SEARCH_SLOTS: usize = 4096;

/// Most search slots one search uses (larger memory is not an error; the rest stays unused):
/// constraint indices fit `u32`.
const MAX_SEARCH_SLOTS: usize = 1 << 24;

/// Working memory of [`plan_escape`] beside its search slots: one distance field a member over
/// the largest window, the PIBT table and scratch (about 150 KiB). Its contents between calls
/// carry no meaning.
#[derive(Debug, Clone)]
pub struct EscapeScratch {
    fields: [[u16; WINDOW_CELLS]; ESCAPE_AGENTS],
    queue: [u16; WINDOW_CELLS],
    cells: [PibtSlot; WINDOW_CELLS],
    pibt: PibtScratch<ESCAPE_AGENTS>,
    node_count: usize,
    constraint_count: usize,
}

impl EscapeScratch {
    /// A fresh scratch.
    pub const fn new() -> Self {
        EscapeScratch {
            fields: [[0; WINDOW_CELLS]; ESCAPE_AGENTS],
            queue: [0; WINDOW_CELLS],
            cells: [PibtSlot::EMPTY; WINDOW_CELLS],
            pibt: PibtScratch::new(),
            node_count: 0,
            constraint_count: 0,
        }
    }

    /// High-level nodes (configurations) the last search made: its effort.
    pub fn nodes_used(&self) -> usize {
        self.node_count
    }

    /// Constraint nodes the last search made.
    pub fn constraints_used(&self) -> usize {
        self.constraint_count
    }
}

impl Default for EscapeScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// The group's window: its grid (the map's obstacles and every agent outside the group), where
/// it lies on the map, the members, their cells and their targets (window cell indices).
#[derive(Clone)]
struct Window {
    grid: WindowGrid,
    origin: Cell,
    members: [u16; ESCAPE_AGENTS],
    count: usize,
    start: Config,
    targets: Config,
}

impl Window {
    /// The window cell of map cell `cell`, if it lies inside the window.
    fn local(&self, cell: Cell) -> Option<Cell> {
        let row = cell.row.checked_sub(self.origin.row)?;
        let col = cell.col.checked_sub(self.origin.col)?;
        let local = Cell::new(row, col);
        self.grid.contains(local).then_some(local)
    }

    /// The map cell of window cell `local` (inside the map: the window is).
    fn global(&self, local: Cell) -> Cell {
        Cell::new(local.row + self.origin.row, local.col + self.origin.col)
    }

    /// The window cell of index `index`.
    fn cell(&self, index: u16) -> Result<Cell, Error> {
        self.grid
            .cell(usize::from(index))
            .ok_or(Error::InvalidConfig("escape: a window cell index past the window"))
    }

    /// The index of window cell `local` (below 4096: fits `u16`).
    fn index(&self, local: Cell) -> Result<u16, Error> {
        Ok(self.grid.index(local)? as u16)
    }
}

/// Plans an escape for `request.stuck` and its group (see the [module](self) for the window, the
/// group, the targets and the search). On [`EscapeOutcome::Planned`] the plan is in `plan`;
/// otherwise `plan` holds no meaningful values.
///
/// `memory` is the search's: see the [module](self#memory) for what a group may use of it.
///
/// Cost: per group size of [`GROUP_SIZES`] tried, the window's set-up is O(team + window cells
/// × members) and the search makes at most one [`pibt_step`] over the members per constraint
/// node. A search that fails spends its whole budget (with [`HOST_SEARCH_SLOTS`]: about 17 ms
/// for three agents on a one-cell loop, which no plan can reorder; see the `shield` bench), so
/// callers wait before they try the same agent again.
///
/// Errors: slices of another length than `positions`, `stuck` outside the team, a `stuck_field`
/// shorter than the map, a radius above [`MAX_ESCAPE_RADIUS`], an empty `memory`, and a member
/// off the map, on an obstacle or on another member's cell.
///
/// ```
/// use alpha_core::shield::escape::{EscapeOutcome, EscapePlan, EscapeRequest, EscapeScratch, SearchSlot, plan_escape};
/// use alpha_core::{Cell, HostGrid, distance_field};
///
/// // Columns 2-4 of the top row are a dead-end corridor. Agent 0 is deep in, its goal at the
/// // entrance; agent 1 is at the entrance, its goal at the dead end: one step at a time they
/// // only push each other, but both can leave and come back in turn.
/// let grid = HostGrid::from_rows(&[".....", "..@@@", "....."])?;
/// let positions = [Cell::new(0, 4), Cell::new(0, 2)];
/// let goals = [Cell::new(0, 2), Cell::new(0, 4)];
/// let (mut field, mut queue) = (vec![0; grid.cell_count()], vec![0; grid.cell_count()]);
/// distance_field(&grid, goals[0], &mut field, &mut queue)?;
/// let request = EscapeRequest {
///     positions: &positions,
///     goals: &goals,
///     busy: &[false, false],
///     stuck: 0,
///     stuck_field: &field,
///     radius: 8,
///     seed: 1,
/// };
/// let mut scratch = Box::new(EscapeScratch::new());
/// let mut memory = vec![SearchSlot::EMPTY; 1024];
/// let mut plan = EscapePlan::new();
/// assert_eq!(plan_escape(&grid, &request, &mut scratch, &mut memory, &mut plan)?, EscapeOutcome::Planned);
/// assert_eq!(plan.members(), [0, 1]);
/// assert_eq!(plan.targets(), goals);
/// assert!(plan.steps() >= 6); // out of the corridor and back: at least 3 steps each way
/// # Ok::<(), alpha_core::Error>(())
/// ```
pub fn plan_escape<const W: usize>(
    grid: &Grid<W>,
    request: &EscapeRequest<'_>,
    scratch: &mut EscapeScratch,
    memory: &mut [SearchSlot],
    plan: &mut EscapePlan,
) -> Result<EscapeOutcome, Error> {
    check_request(grid, request)?;
    if memory.is_empty() {
        return Err(Error::BufferTooSmall { needed: 1, got: 0 });
    }
    let (window, nearest) = open_window(grid, request, scratch)?;
    let mut outcome = EscapeOutcome::NoPlan;
    for size in GROUP_SIZES {
        let others = nearest.len().min(size - 1);
        let mut group = window.clone();
        group.join(request, &nearest[..others])?;
        outcome = attempt(grid, &mut group, request, scratch, memory, plan)?;
        if outcome == EscapeOutcome::Planned || others == nearest.len() {
            break;
        }
    }
    Ok(outcome)
}

/// One search of [`plan_escape`] with the group of `window`.
fn attempt<const W: usize>(
    grid: &Grid<W>,
    window: &mut Window,
    request: &EscapeRequest<'_>,
    scratch: &mut EscapeScratch,
    memory: &mut [SearchSlot],
    plan: &mut EscapePlan,
) -> Result<EscapeOutcome, Error> {
    if !assign_targets(grid, window, request, scratch)? {
        return Ok(EscapeOutcome::NoPlan);
    }
    for j in 0..window.count {
        let target = window.cell(window.targets[j])?;
        distance_field(&window.grid, target, &mut scratch.fields[j], &mut scratch.queue)?;
        if scratch.fields[j][usize::from(window.start[j])] == UNREACHABLE {
            return Ok(EscapeOutcome::NoPlan);
        }
    }
    if window.start[..window.count] == window.targets[..window.count] {
        return Ok(EscapeOutcome::AtTargets);
    }
    let mut search = Search::new(memory, window.count);
    let outcome = run_search(window, request.seed, scratch, &mut search, plan);
    scratch.node_count = search.node_count;
    scratch.constraint_count = search.constraint_count;
    outcome
}

/// The checks of [`plan_escape`] on the request alone.
fn check_request<const W: usize>(grid: &Grid<W>, request: &EscapeRequest<'_>) -> Result<(), Error> {
    let n = request.positions.len();
    for len in [request.goals.len(), request.busy.len()] {
        if len != n {
            return Err(Error::LengthMismatch { agents: n, got: len });
        }
    }
    if request.stuck >= n {
        return Err(Error::InvalidConfig("escape: the stuck agent is not in the team"));
    }
    if request.stuck_field.len() < grid.cell_count() {
        return Err(Error::BufferTooSmall {
            needed: grid.cell_count(),
            got: request.stuck_field.len(),
        });
    }
    if request.radius > MAX_ESCAPE_RADIUS {
        return Err(Error::InvalidConfig("escape: radius above MAX_ESCAPE_RADIUS"));
    }
    Ok(())
}

/// The window around the stuck agent (the map's obstacles, and the cells beyond `radius` steps
/// blocked), with the stuck agent as its only member, and the others that may join, nearest
/// first (in steps, ties by index; at most [`ESCAPE_AGENTS`]` − 1`). Uses the first field of
/// `scratch` for the stuck agent's distances.
fn open_window<const W: usize>(
    grid: &Grid<W>,
    request: &EscapeRequest<'_>,
    scratch: &mut EscapeScratch,
) -> Result<(Window, Nearest), Error> {
    let here = request.positions[request.stuck];
    grid.index(here)?;
    let radius = usize::from(request.radius);
    let (row, col) = (usize::from(here.row), usize::from(here.col));
    let (row0, col0) = (row.saturating_sub(radius), col.saturating_sub(radius));
    let row1 = (row + radius).min(grid.height() - 1);
    let col1 = (col + radius).min(grid.width() - 1);
    let mut window = Window {
        grid: WindowGrid::new(row1 - row0 + 1, col1 - col0 + 1)?,
        // Both are at most the stuck agent's own coordinates.
        origin: Cell::new(row0 as u16, col0 as u16),
        members: [0; ESCAPE_AGENTS],
        count: 1,
        start: [0; ESCAPE_AGENTS],
        targets: [0; ESCAPE_AGENTS],
    };
    window.members[0] = u16::try_from(request.stuck)
        .map_err(|_| Error::InvalidConfig("escape: the stuck agent's index does not fit u16"))?;
    for index in 0..window.grid.cell_count() {
        let local = window.cell(index as u16)?;
        if !grid.is_free(window.global(local)) {
            window.grid.set_blocked(local, true)?;
        }
    }
    // Only the cells within `radius` steps stay free.
    let reach = &mut scratch.fields[0];
    let centre = window.local(here).ok_or(Error::CellOutOfMap(here))?;
    distance_field(&window.grid, centre, reach, &mut scratch.queue)?;
    let cells = window.grid.cell_count();
    for (index, &steps) in reach[..cells].iter().enumerate() {
        if steps > request.radius {
            window.grid.set_blocked(window.cell(index as u16)?, true)?;
        }
    }

    // The nearest others, kept sorted by (steps, index).
    let mut nearest = [(0u16, 0u16); ESCAPE_AGENTS - 1];
    let mut found = 0;
    for (agent, (&cell, &busy)) in request.positions.iter().zip(request.busy).enumerate() {
        let Some(local) = window.local(cell).filter(|l| window.grid.is_free(*l)) else {
            continue;
        };
        if agent == request.stuck || busy {
            continue;
        }
        // Agent indices of a window's team fit u16: the window holds at most 3969 agents, and
        // a larger index is simply never a member.
        let Ok(agent) = u16::try_from(agent) else { continue };
        let key = (reach[window.grid.index(local)?], agent);
        if found < nearest.len() {
            nearest[found] = key;
            found += 1;
        } else if key < nearest[found - 1] {
            nearest[found - 1] = key;
        } else {
            continue;
        }
        let mut k = found - 1;
        while k > 0 && nearest[k] < nearest[k - 1] {
            nearest.swap(k, k - 1);
            k -= 1;
        }
    }
    let mut others = Nearest::new();
    for &(_, agent) in &nearest[..found] {
        // `found` is at most the capacity, ESCAPE_AGENTS − 1.
        if others.push(agent).is_err() {
            break;
        }
    }
    Ok((window, others))
}

/// The agents that may join a group, nearest first.
type Nearest = heapless::Vec<u16, { ESCAPE_AGENTS - 1 }>;

impl Window {
    /// Adds `others` to the group (the window holds the stuck agent alone), makes every other
    /// agent in the window an obstacle where it stands, and sets the members' cells.
    fn join(&mut self, request: &EscapeRequest<'_>, others: &[u16]) -> Result<(), Error> {
        for (slot, &agent) in self.members[1..].iter_mut().zip(others) {
            *slot = agent;
        }
        self.count = 1 + others.len().min(ESCAPE_AGENTS - 1);
        for (agent, &cell) in request.positions.iter().enumerate() {
            let member = self.members[..self.count].iter().any(|&m| usize::from(m) == agent);
            if let (false, Some(local)) = (member, self.local(cell)) {
                self.grid.set_blocked(local, true)?;
            }
        }
        for j in 0..self.count {
            let cell = request.positions[usize::from(self.members[j])];
            let local = self.local(cell).ok_or(Error::CellOutOfMap(cell))?;
            if !self.grid.is_free(local) {
                return Err(Error::CellBlocked(cell));
            }
            self.start[j] = self.index(local)?;
        }
        Ok(())
    }
}

/// Sets every member's target (see the [module](self)). `false` when some member gets none (no
/// free cell left in its reach).
fn assign_targets<const W: usize>(
    map: &Grid<W>,
    window: &mut Window,
    request: &EscapeRequest<'_>,
    scratch: &mut EscapeScratch,
) -> Result<bool, Error> {
    let count = window.count;
    let mut targets: [Option<u16>; ESCAPE_AGENTS] = [None; ESCAPE_AGENTS];
    let claimed = |targets: &[Option<u16>; ESCAPE_AGENTS], index: u16| targets.contains(&Some(index));

    // The window cell of member `j`'s goal, where it lies free in the window.
    let goal_cell = |j: usize| -> Result<Option<u16>, Error> {
        let goal = request.goals[usize::from(window.members[j])];
        match window.local(goal).filter(|l| window.grid.is_free(*l)) {
            Some(local) => Ok(Some(window.index(local)?)),
            None => Ok(None),
        }
    };
    // The stuck agent first, so that it never ends farther from its goal than it starts: its
    // goal, or else the reachable window cell nearest to it (its own cell is one).
    targets[0] = match goal_cell(0)? {
        Some(index) => Some(index),
        None => {
            let goal_distance = |local: Cell| distance_at(map, request.stuck_field, window.global(local));
            nearest_free(window, 0, &targets, goal_distance, scratch)?
        }
    };
    // The others' goals that lie free in the window and nobody claims.
    for j in 1..count {
        if let Some(index) = goal_cell(j)?.filter(|&index| !claimed(&targets, index)) {
            targets[j] = Some(index);
        }
    }
    // The others come back to their own cell where nobody else claims it.
    for j in 0..count {
        if targets[j].is_none() && !claimed(&targets, window.start[j]) {
            targets[j] = Some(window.start[j]);
        }
    }
    // Or to the nearest unclaimed cell.
    for j in 0..count {
        if targets[j].is_none() {
            targets[j] = nearest_free(window, j, &targets, |_| 0, scratch)?;
        }
    }
    for (slot, target) in window.targets[..count].iter_mut().zip(&targets[..count]) {
        match target {
            Some(index) => *slot = *index,
            None => return Ok(false),
        }
    }
    Ok(true)
}

/// The window cell that member `j` reaches and no target claims, of the smallest `(rank(cell),
/// steps from the member)`, ties by index; `None` if there is none. Uses the first field of
/// `scratch`.
fn nearest_free(
    window: &Window,
    j: usize,
    targets: &[Option<u16>; ESCAPE_AGENTS],
    rank: impl Fn(Cell) -> u16,
    scratch: &mut EscapeScratch,
) -> Result<Option<u16>, Error> {
    let field = &mut scratch.fields[0];
    distance_field(&window.grid, window.cell(window.start[j])?, field, &mut scratch.queue)?;
    let mut best: Option<((u16, u16), u16)> = None;
    for (index, &steps) in field[..window.grid.cell_count()].iter().enumerate() {
        // index < 4096.
        let index = index as u16;
        if steps == UNREACHABLE || targets.contains(&Some(index)) {
            continue;
        }
        let key = (rank(window.cell(index)?), steps);
        if best.is_none_or(|(b, _)| key < b) {
            best = Some((key, index));
        }
    }
    Ok(best.map(|(_, index)| index))
}

/// LaCAM over the group's configurations, from the members' cells to their targets.
fn run_search(
    window: &Window,
    seed: u64,
    scratch: &mut EscapeScratch,
    search: &mut Search<'_>,
    plan: &mut EscapePlan,
) -> Result<EscapeOutcome, Error> {
    let k = window.count;
    let mut rng = seed;
    let mut priority = [0u16; ESCAPE_AGENTS];
    for (j, slot) in priority[..k].iter_mut().enumerate() {
        *slot = scratch.fields[j][usize::from(window.start[j])];
    }
    let Some(root) = search.add_node(window.start, priority, NONE, k) else {
        return Ok(EscapeOutcome::OutOfMemory);
    };
    if !search.set_open(0, root) {
        return Ok(EscapeOutcome::OutOfMemory);
    }
    let mut open_len: usize = 1;
    while let Some(top) = open_len.checked_sub(1) {
        let node = search.open(top) as usize;
        let Some(constraint) = search.pop_constraint(node) else {
            open_len = top;
            continue;
        };
        let depth = search.constraint(constraint).map_or(0, |c| usize::from(c.depth));
        if depth < k {
            let agent = search.node(node).order[depth];
            let here = window.cell(search.node(node).config[usize::from(agent)])?;
            let mut cells = [here; 5];
            let mut m = 1;
            for next in window.grid.free_neighbours(here) {
                cells[m] = next;
                m += 1;
            }
            shuffle(&mut cells[..m], &mut rng);
            for cell in &cells[..m] {
                let child = Constraint {
                    parent: constraint,
                    next: NONE,
                    cell: window.index(*cell)?,
                    agent,
                    depth: depth as u8 + 1,
                };
                if !search.push_constraint(node, child) {
                    return Ok(EscapeOutcome::OutOfMemory);
                }
            }
        }
        let Some(config) = successor(window, node, constraint, &mut rng, scratch, search)? else {
            continue;
        };
        if let Some(known) = search.find(&config, k) {
            // Go on from the known configuration (as LaCAM* does): its constraint tree grows on.
            if known as usize != node {
                if !search.set_open(open_len, known) {
                    return Ok(EscapeOutcome::OutOfMemory);
                }
                open_len += 1;
            }
            continue;
        }
        let parent = search.node(node);
        let mut priority = parent.priority;
        for j in 0..k {
            priority[j] = if config[j] == window.targets[j] {
                0
            } else {
                parent.priority[j].saturating_add(1)
            };
        }
        let Some(child) = search.add_node(config, priority, node as u32, k) else {
            return Ok(EscapeOutcome::OutOfMemory);
        };
        if config[..k] == window.targets[..k] {
            return write_plan(window, child, search, plan);
        }
        if !search.set_open(open_len, child) {
            return Ok(EscapeOutcome::OutOfMemory);
        }
        open_len += 1;
    }
    Ok(EscapeOutcome::NoPlan)
}

/// The configuration PIBT makes from node `node` under `constraint` and its ancestors (the
/// constrained members first, in constraint order, then the node's priorities; the others rank
/// their actions by their distance to their targets, ties at random), or `None` when it breaks
/// a constraint.
fn successor(
    window: &Window,
    node: usize,
    constraint: u32,
    rng: &mut u64,
    scratch: &mut EscapeScratch,
    search: &Search<'_>,
) -> Result<Option<Config>, Error> {
    let k = window.count;
    let node = search.node(node);
    let mut positions = [Cell::new(0, 0); ESCAPE_AGENTS];
    let mut preferences: [Preferences; ESCAPE_AGENTS] = [Action::ALL; ESCAPE_AGENTS];
    let mut priorities = [0u32; ESCAPE_AGENTS];
    let mut forced: [Option<Action>; ESCAPE_AGENTS] = [None; ESCAPE_AGENTS];
    for j in 0..k {
        let here = window.cell(node.config[j])?;
        positions[j] = here;
        let mut order = Action::ALL;
        shuffle(&mut order, rng);
        let valid = valid_actions(&window.grid, here, None)?;
        preferences[j] = distance_ranked(&window.grid, &scratch.fields[j], here, valid, order)?;
        priorities[j] = u32::from(node.priority[j]);
    }
    let mut link = constraint;
    while let Some(c) = search.constraint(link).filter(|c| c.depth > 0) {
        let agent = usize::from(c.agent);
        let action = Action::between(positions[agent], window.cell(c.cell)?).ok_or(Error::InvalidConfig(
            "escape: a constraint names a cell that is not a neighbour",
        ))?;
        preferences[agent] = [action; 5];
        priorities[agent] = u32::MAX - u32::from(c.depth);
        forced[agent] = Some(action);
        link = c.parent;
    }
    let mut actions = [Action::Wait; ESCAPE_AGENTS];
    pibt_step(
        &window.grid,
        &positions[..k],
        &preferences[..k],
        &priorities[..k],
        &mut scratch.cells,
        &mut scratch.pibt,
        &mut actions[..k],
    )?;
    let mut config = node.config;
    for j in 0..k {
        if forced[j].is_some_and(|f| f != actions[j]) {
            return Ok(None);
        }
        let next = window.grid.step(positions[j], actions[j]).unwrap_or(positions[j]);
        config[j] = window.index(next)?;
    }
    Ok(Some(config))
}

/// Writes the path from the root to node `goal` into `plan`.
fn write_plan(window: &Window, goal: u32, search: &Search<'_>, plan: &mut EscapePlan) -> Result<EscapeOutcome, Error> {
    let k = window.count;
    let mut steps = 0;
    let mut node = goal as usize;
    while let Some(parent) = search.parent(node) {
        steps += 1;
        node = parent;
    }
    if steps > MAX_PLAN_STEPS {
        return Ok(EscapeOutcome::OutOfMemory);
    }
    plan.members = window.members;
    plan.member_count = k;
    for (slot, &target) in plan.targets.iter_mut().zip(&window.targets[..k]) {
        *slot = window.global(window.cell(target)?);
    }
    plan.steps = steps;
    let mut node = goal as usize;
    while let Some(parent) = search.parent(node) {
        steps -= 1;
        for j in 0..k {
            let from = window.cell(search.node(parent).config[j])?;
            let to = window.cell(search.node(node).config[j])?;
            plan.moves[steps][j] = Action::between(from, to).unwrap_or(Action::Wait);
        }
        node = parent;
    }
    Ok(EscapeOutcome::Planned)
}

/// One search's view of the lent [`SearchSlot`]s: as many configuration nodes as slots, at
/// most `constraints` constraint nodes (and as many open-stack entries) and the hash table of
/// known configurations (open addressing over all the slots' entries).
struct Search<'m> {
    slots: &'m mut [SearchSlot],
    constraints: usize,
    node_count: usize,
    constraint_count: usize,
}

impl<'m> Search<'m> {
    /// A search of a group of `members` over `memory` (at most [`MAX_SEARCH_SLOTS`] of it), its
    /// hash table emptied. It may make as many configuration nodes as slots and, of the slots'
    /// constraint nodes, all for two members and `2 / members` of them for more, so that each
    /// group size of [`GROUP_SIZES`] costs about the same (a constraint node costs one PIBT step
    /// over the members).
    fn new(memory: &'m mut [SearchSlot], members: usize) -> Self {
        let len = memory.len().min(MAX_SEARCH_SLOTS);
        let slots = &mut memory[..len];
        for slot in slots.iter_mut() {
            slot.table = [NONE; SLOT_TABLE];
        }
        Search {
            constraints: 2 * len * SLOT_CONSTRAINTS / members.max(2),
            slots,
            node_count: 0,
            constraint_count: 0,
        }
    }

    fn node(&self, index: usize) -> &Node {
        &self.slots[index].node
    }

    fn node_mut(&mut self, index: usize) -> &mut Node {
        &mut self.slots[index].node
    }

    /// Constraint `index`, if the search made it.
    fn constraint(&self, index: u32) -> Option<&Constraint> {
        let index = index as usize;
        (index < self.constraint_count)
            .then(|| &self.slots[index / SLOT_CONSTRAINTS].constraints[index % SLOT_CONSTRAINTS])
    }

    fn constraint_mut(&mut self, index: u32) -> Option<&mut Constraint> {
        let index = index as usize;
        (index < self.constraint_count)
            .then(|| &mut self.slots[index / SLOT_CONSTRAINTS].constraints[index % SLOT_CONSTRAINTS])
    }

    /// Entries of the hash table.
    fn table_len(&self) -> usize {
        self.slots.len() * SLOT_TABLE
    }

    fn table(&self, entry: usize) -> u32 {
        self.slots[entry / SLOT_TABLE].table[entry % SLOT_TABLE]
    }

    /// Entry `entry` of the open stack (below the stack's length).
    fn open(&self, entry: usize) -> u32 {
        self.slots[entry / SLOT_CONSTRAINTS].open[entry % SLOT_CONSTRAINTS]
    }

    /// Sets entry `entry` of the open stack; `false` when the stack is full.
    fn set_open(&mut self, entry: usize, node: u32) -> bool {
        if entry >= self.constraints {
            return false;
        }
        self.slots[entry / SLOT_CONSTRAINTS].open[entry % SLOT_CONSTRAINTS] = node;
        true
    }

    /// A new node with its root constraint, entered in the table of known configurations; `None`
    /// when the nodes or constraints are full.
    fn add_node(&mut self, config: Config, priority: [u16; ESCAPE_AGENTS], parent: u32, k: usize) -> Option<u32> {
        if self.node_count >= self.slots.len() {
            return None;
        }
        let index = self.node_count as u32;
        let mut order = [0u8; ESCAPE_AGENTS];
        for (j, slot) in order[..k].iter_mut().enumerate() {
            *slot = j as u8;
        }
        order[..k].sort_unstable_by_key(|&j| (core::cmp::Reverse(priority[usize::from(j)]), j));
        *self.node_mut(self.node_count) = Node {
            config,
            priority,
            order,
            parent,
            head: NONE,
            tail: NONE,
        };
        self.node_count += 1;
        if !self.push_constraint(index as usize, Constraint::EMPTY) {
            return None;
        }
        // The table has two entries a node and one a node is used: it never fills.
        let entries = self.table_len();
        let mut entry = hash(&config, k) % entries;
        while self.table(entry) != NONE {
            entry = (entry + 1) % entries;
        }
        self.slots[entry / SLOT_TABLE].table[entry % SLOT_TABLE] = index;
        Some(index)
    }

    /// The known node of `config`, if any.
    fn find(&self, config: &Config, k: usize) -> Option<u32> {
        let entries = self.table_len();
        let mut entry = hash(config, k) % entries;
        loop {
            let node = self.table(entry);
            if node == NONE {
                return None;
            }
            if self.node(node as usize).config[..k] == config[..k] {
                return Some(node);
            }
            entry = (entry + 1) % entries;
        }
    }

    /// Appends `constraint` to the queue of `node`; `false` when the constraints are full.
    fn push_constraint(&mut self, node: usize, constraint: Constraint) -> bool {
        if self.constraint_count >= self.constraints {
            return false;
        }
        let index = self.constraint_count as u32;
        self.constraint_count += 1;
        if let Some(slot) = self.constraint_mut(index) {
            *slot = constraint;
        }
        let tail = self.node(node).tail;
        match self.constraint_mut(tail) {
            Some(tail) => tail.next = index,
            None => self.node_mut(node).head = index,
        }
        self.node_mut(node).tail = index;
        true
    }

    /// Takes the first constraint off the queue of `node`.
    fn pop_constraint(&mut self, node: usize) -> Option<u32> {
        let head = self.node(node).head;
        let next = self.constraint(head)?.next;
        let node = self.node_mut(node);
        node.head = next;
        if next == NONE {
            node.tail = NONE;
        }
        Some(head)
    }

    /// The parent of `node`, if it has one.
    fn parent(&self, node: usize) -> Option<usize> {
        let parent = self.node(node).parent;
        (parent != NONE).then_some(parent as usize)
    }
}

/// FNV-1a over the first `k` cells of a configuration.
fn hash(config: &Config, k: usize) -> usize {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for cell in &config[..k] {
        for byte in cell.to_le_bytes() {
            h = (h ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h as usize
}
