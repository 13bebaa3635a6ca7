//! One PIBT step: priority inheritance with backtracking (Okumura et al., "Priority Inheritance
//! with Backtracking for Iterative Multi-agent Path Finding", IJCAI 2019), over preference lists.
//!
//! Each agent brings its five actions ranked best first (its [`Preferences`]: the policy's order,
//! invalid actions last) and a priority. Agents are taken in decreasing priority; an agent not yet
//! decided when its turn comes runs:
//!
//! 1. Try the candidate cells of its actions in preference order (waiting is the candidate of
//!    [`Action::Wait`], its own cell). Skip a cell that is off the map, an obstacle, already
//!    reserved for the end of the step, or the cell of the agent that asked it to move (no swap).
//! 2. Reserve the first remaining cell. If a lower-priority agent that has not decided yet stands
//!    on it, that agent inherits the priority and runs the same procedure first, with this agent
//!    as its asker. If it fails, this agent backtracks to its next candidate.
//! 3. An agent with no candidate left stays on its cell and reports failure to its asker.
//!
//! Every agent runs at most once per step, so the step costs O(n log n) for the priority sort plus
//! at most five candidates per agent; the cell→agent table is reset only at the agents' cells and
//! their neighbours. The moves have no vertex conflict (one reservation per cell) and no swap
//! conflict (an agent never takes the cell of its asker, and an agent that reserves the cell of an
//! undecided agent is that agent's asker), and every agent moves at most one cell.
//!
//! The recursion of the paper is an explicit stack in [`PibtScratch`]: one 4-byte frame per agent
//! in the chain of askers, at most the team size deep, so the call's own stack use does not grow
//! with the team.

use crate::capacity::MAX_AGENTS;
use crate::error::Error;
use crate::world::grid::{Action, Cell, Grid};

/// One agent's actions ranked best first: its policy's order, invalid actions last. An action
/// may repeat; an agent whose list yields no usable cell stays where it is.
pub type Preferences = [Action; 5];

/// No agent, in a [`PibtSlot`] (agent indices stay below it).
const NONE: u16 = u16::MAX;

/// Per-cell entry of the occupancy table of [`pibt_step`]: the agent standing on the cell when
/// the step starts and the agent that reserved it for the end of the step. 4 bytes a cell
/// (16 KiB for 64 × 64). Its contents between calls carry no meaning: each step resets the
/// entries it reads, so one table serves every step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PibtSlot {
    now: u16,
    next: u16,
}

impl PibtSlot {
    /// An empty slot, to fill a new table with.
    pub const EMPTY: PibtSlot = PibtSlot { now: NONE, next: NONE };
}

/// One level of the priority-inheritance chain: the agent and how many of its preferences it
/// has tried. 4 bytes.
#[derive(Debug, Clone, Copy)]
struct Frame {
    agent: u16,
    tried: u8,
}

/// The per-agent scratch of [`pibt_step`] for teams of up to `AGENTS` agents (and fewer than
/// 65 535): the priority order (2 bytes an agent), each agent's decision (1 byte) and the
/// explicit stack that replaces the paper's recursion (4 bytes), 7 bytes an agent in all.
#[derive(Debug, Clone)]
pub struct PibtScratch<const AGENTS: usize> {
    order: [u16; AGENTS],
    choice: [Option<Action>; AGENTS],
    stack: [Frame; AGENTS],
}

/// Scratch for a robot's team, up to [`MAX_AGENTS`] (128) agents: 896 bytes.
pub type FirmwarePibtScratch = PibtScratch<MAX_AGENTS>;

/// Scratch for the host simulator's teams, up to 4096 agents: 28 KiB.
pub type HostPibtScratch = PibtScratch<4096>;

impl<const AGENTS: usize> PibtScratch<AGENTS> {
    /// Largest team this scratch holds: `AGENTS`, and below 65 535 so that an agent index fits
    /// a [`PibtSlot`].
    pub const CAPACITY: usize = if AGENTS < NONE as usize {
        AGENTS
    } else {
        NONE as usize - 1
    };

    /// A fresh scratch (its contents between calls carry no meaning).
    pub const fn new() -> Self {
        PibtScratch {
            order: [0; AGENTS],
            choice: [None; AGENTS],
            stack: [Frame { agent: 0, tried: 0 }; AGENTS],
        }
    }
}

impl<const AGENTS: usize> Default for PibtScratch<AGENTS> {
    fn default() -> Self {
        Self::new()
    }
}

/// One PIBT step: collision-free actions for every agent (see the [module](self) for the
/// procedure and its guarantees).
///
/// Inputs, one entry per agent: `positions` (free, distinct cells), `preferences` and
/// `priorities`. Priority order: agent i goes before agent j when `priorities[i] >
/// priorities[j]`, or when they are equal and `i < j`. This is the paper's comparison of
/// `η + ε` (η the steps off the goal, ε ∈ [0, 1) a distinct tie-break per agent) in integers,
/// no rounding: [`update_priorities`] keeps η in a priority's upper bits and a tie-break
/// ([`PriorityTieBreak`]) in its lower ones, and the index settles what is left, as
/// `ε_i = (n − i) / (n + 1)` would. Output: `actions`, each a wait or a move to a free 4-neighbour.
/// `cells` needs at least `grid.cell_count()` slots (`vec![PibtSlot::EMPTY; n]` on a host).
///
/// Cost: O(n log n) for the priority sort, then at most five candidate cells per agent; only the
/// slots of the agents' cells and their neighbours are touched.
///
/// Errors: mismatched slice lengths, more agents than [`PibtScratch::CAPACITY`], a `cells` table
/// shorter than the grid, a position off the map or on an obstacle, two agents on one cell. On
/// error `actions` holds no meaningful values.
///
/// ```
/// use alpha_core::{Action, Cell, HostGrid, HostPibtScratch, PibtSlot, pibt_step};
///
/// // A corridor: agents 0 and 1 head right, agent 2 comes the other way and goes first.
/// let grid = HostGrid::from_rows(&["....."])?;
/// let positions = [Cell::new(0, 0), Cell::new(0, 1), Cell::new(0, 3)];
/// let right = [Action::Right, Action::Wait, Action::Left, Action::Up, Action::Down];
/// let left = [Action::Left, Action::Wait, Action::Right, Action::Up, Action::Down];
/// let preferences = [right, right, left];
/// let priorities = [0, 0, 5]; // agent 2 goes first
/// let mut cells = vec![PibtSlot::EMPTY; grid.cell_count()];
/// let mut scratch = Box::new(HostPibtScratch::new());
/// let mut actions = [Action::Wait; 3];
/// pibt_step(&grid, &positions, &preferences, &priorities, &mut cells, &mut scratch, &mut actions)?;
///
/// // Agent 2 takes (0, 2). Agent 0 asks agent 1 to make room, which has nowhere to go but
/// // agent 0's cell (a swap): agent 1 waits, so agent 0 waits behind it.
/// assert_eq!(actions, [Action::Wait, Action::Wait, Action::Left]);
/// # Ok::<(), alpha_core::Error>(())
/// ```
pub fn pibt_step<const W: usize, const AGENTS: usize>(
    grid: &Grid<W>,
    positions: &[Cell],
    preferences: &[Preferences],
    priorities: &[u32],
    cells: &mut [PibtSlot],
    scratch: &mut PibtScratch<AGENTS>,
    actions: &mut [Action],
) -> Result<(), Error> {
    let n = positions.len();
    for len in [preferences.len(), priorities.len(), actions.len()] {
        if len != n {
            return Err(Error::LengthMismatch { agents: n, got: len });
        }
    }
    let capacity = PibtScratch::<AGENTS>::CAPACITY;
    if n > capacity {
        return Err(Error::TooManyAgents { agents: n, capacity });
    }
    if cells.len() < grid.cell_count() {
        return Err(Error::BufferTooSmall {
            needed: grid.cell_count(),
            got: cells.len(),
        });
    }

    // Reset every slot this step can read (the agents' cells and their neighbours), then record
    // who stands where.
    for &here in positions {
        if !grid.contains(here) {
            return Err(Error::CellOutOfMap(here));
        }
        if !grid.is_free(here) {
            return Err(Error::CellBlocked(here));
        }
        for action in Action::ALL {
            if let Some(cell) = grid.step(here, action) {
                cells[grid.index(cell)?] = PibtSlot::EMPTY;
            }
        }
    }
    for (i, &here) in positions.iter().enumerate() {
        let slot = &mut cells[grid.index(here)?];
        if slot.now != NONE {
            return Err(Error::DuplicatePosition {
                first: usize::from(slot.now),
                second: i,
            });
        }
        // i < n ≤ CAPACITY < u16::MAX, checked above.
        slot.now = i as u16;
    }

    let order = &mut scratch.order[..n];
    for (rank, agent) in order.iter_mut().enumerate() {
        *agent = rank as u16;
    }
    order.sort_unstable_by_key(|&i| (core::cmp::Reverse(priorities[usize::from(i)]), i));
    scratch.choice[..n].fill(None);
    for rank in 0..n {
        let agent = scratch.order[rank];
        if scratch.choice[usize::from(agent)].is_none() {
            decide(grid, positions, preferences, cells, scratch, agent)?;
        }
    }
    for (action, choice) in actions.iter_mut().zip(&scratch.choice[..n]) {
        *action = choice.unwrap_or(Action::Wait);
    }
    Ok(())
}

/// Runs PIBT for the undecided agent `root` and every agent it asks to move, with the explicit
/// stack of `scratch`. One success settles the whole chain of askers; a failure settles the
/// failing agent on its own cell and lets its asker try its next candidate.
fn decide<const W: usize, const AGENTS: usize>(
    grid: &Grid<W>,
    positions: &[Cell],
    preferences: &[Preferences],
    cells: &mut [PibtSlot],
    scratch: &mut PibtScratch<AGENTS>,
    root: u16,
) -> Result<(), Error> {
    let PibtScratch { choice, stack, .. } = scratch;
    let overflow = Error::CapacityExceeded {
        what: "PIBT stack frames",
        capacity: AGENTS,
    };
    *stack.first_mut().ok_or(overflow)? = Frame { agent: root, tried: 0 };
    let mut depth: usize = 1;
    'chain: while let Some(top) = depth.checked_sub(1) {
        let asker = top
            .checked_sub(1)
            .map(|level| positions[usize::from(stack[level].agent)]);
        let frame = &mut stack[top];
        let agent = usize::from(frame.agent);
        let here = positions[agent];
        while let Some(&action) = preferences[agent].get(usize::from(frame.tried)) {
            frame.tried += 1;
            let Some(cell) = grid.step(here, action).filter(|c| grid.is_free(*c)) else {
                continue;
            };
            let slot = &mut cells[grid.index(cell)?];
            if slot.next != NONE || asker == Some(cell) {
                continue;
            }
            slot.next = frame.agent;
            choice[agent] = Some(action);
            let occupant = slot.now;
            if occupant != NONE && usize::from(occupant) != agent && choice[usize::from(occupant)].is_none() {
                *stack.get_mut(depth).ok_or(overflow)? = Frame {
                    agent: occupant,
                    tried: 0,
                };
                depth += 1;
                continue 'chain;
            }
            return Ok(());
        }
        cells[grid.index(here)?].next = frame.agent;
        choice[agent] = Some(Action::Wait);
        depth = top;
    }
    Ok(())
}

/// One step off the goal in a priority: the priority's upper 16 bits count the steps since
/// the agent last stood on its goal (PIBT's η), the lower 16 bits hold its tie-break
/// ([`PriorityTieBreak`]), which [`update_priorities`] keeps. Comparing two priorities as
/// integers compares η first, then the tie-break.
pub const PRIORITY_STEP: u32 = 1 << 16;

/// The tie-break bits of a priority (see [`PRIORITY_STEP`]).
const TIE_BREAK_MASK: u32 = PRIORITY_STEP - 1;

/// How PIBT orders agents that have been off their goals for as many steps: the tie-break in
/// the lower bits of each priority, set once by [`start_priorities`]. Agents that have not yet
/// reached their goals all count the same steps, so the tie-break orders them for the whole
/// episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PriorityTieBreak {
    /// No tie-break bits: equal priorities go by index, the lower first (plain PIBT).
    #[default]
    Index,
    /// The agent whose goal was farther at the start first (its start distance, up to 65 535
    /// steps, in the tie-break bits), then by index: LaCAM's order (Okumura, AAAI 2023). The
    /// agent with the longest way goes first among those that waited as long, so the last
    /// arrival comes sooner.
    StartDistance,
}

/// The priorities of a team at the start of an episode: the tie-break of `tie_break` from each
/// agent's distance to its goal in `start_distances` (a shortest path's length,
/// [`UNREACHABLE`](crate::UNREACHABLE) or anything above 65 535 counting as 65 535), and no
/// step off the goal yet. Errors: mismatched slice lengths.
pub fn start_priorities(
    tie_break: PriorityTieBreak,
    start_distances: &[u16],
    priorities: &mut [u32],
) -> Result<(), Error> {
    if start_distances.len() != priorities.len() {
        return Err(Error::LengthMismatch {
            agents: priorities.len(),
            got: start_distances.len(),
        });
    }
    for (priority, distance) in priorities.iter_mut().zip(start_distances) {
        *priority = match tie_break {
            PriorityTieBreak::Index => 0,
            PriorityTieBreak::StartDistance => u32::from(*distance),
        };
    }
    Ok(())
}

/// PIBT's priority rule, applied after a step: an agent standing on its goal gets η = 0 (left
/// with its tie-break, see [`PRIORITY_STEP`]); every other agent's η grows by one, so that it
/// counts the steps since the agent last stood on its goal. Start an episode with
/// [`start_priorities`] (or every priority 0: ties by index). η saturates at 65 535 steps; the
/// tie-break never changes.
///
/// `positions` are the agents' cells after the step, one entry per agent as `goals` and
/// `priorities`. Errors: mismatched slice lengths.
pub fn update_priorities(positions: &[Cell], goals: &[Cell], priorities: &mut [u32]) -> Result<(), Error> {
    let n = positions.len();
    for len in [goals.len(), priorities.len()] {
        if len != n {
            return Err(Error::LengthMismatch { agents: n, got: len });
        }
    }
    for ((priority, here), goal) in priorities.iter_mut().zip(positions).zip(goals) {
        let tie_break = *priority & TIE_BREAK_MASK;
        let steps = if here == goal {
            0
        } else {
            (*priority / PRIORITY_STEP).saturating_add(1).min(u32::from(u16::MAX))
        };
        *priority = steps * PRIORITY_STEP + tie_break;
    }
    Ok(())
}
