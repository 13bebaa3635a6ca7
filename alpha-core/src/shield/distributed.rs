//! The PIBT step of [`pibt_step`] as a message exchange between neighbouring robots: each robot
//! runs one [`ShieldNode`], holding only its own [`ShieldRecord`] and the records it received,
//! and talks only to the robots within a radius of `r ≥ 2` cells (Manhattan distance) of its
//! own cell. All robots that run it get the moves of the centralized [`pibt_step`].
//!
//! # Why local information is enough
//! In [`pibt_step`] an agent only reads and writes the table slots of its own cell and of its
//! four neighbours, and it only asks the occupant of a neighbouring cell to move. Two agents
//! that touch a common slot are therefore at most 2 cells apart. Call the *component* of a
//! robot the robots it reaches by hops of at most `r ≥ 2` cells: robots of different components
//! never touch a common slot, so the centralized step restricted to one component is the step
//! run on that component alone, with the same priority order (priority, then id, see
//! [`pibt_step`]). A robot that knows the records of its whole component and runs
//! [`pibt_step`] on them, in id order, gets exactly the centralized move for itself.
//!
//! # The protocol: flooding with a local end
//! Synchronous rounds. In round 1 each robot broadcasts its own record; in round k + 1 it
//! broadcasts the records it learned in round k (none it knew already), and nothing once it
//! learned nothing. Every robot within `r` cells hears a broadcast.
//!
//! By induction, the records a robot learns in round k are exactly those of the robots k hops
//! away. So the first round in which a robot learns nothing proves that no robot is farther:
//! its component is complete ([`ShieldNode::is_done`]). It then decides with
//! [`ShieldNode::decide`] (one [`pibt_step`] over its records). Nobody has to tell a robot
//! that the exchange ended, and a robot stops sending once it is done.
//!
//! # What a message holds, and the bounds
//! A message is a list of [`ShieldRecord`]s (id, cell, priority, the five ranked actions: 15
//! bytes of content each), at most the component. A robot learns each record of its component
//! once and broadcasts it once, so over one step it sends at most `e + 1` messages holding
//! `m` records in all, where `m` is its component's size and `e` its hop distance to the
//! farthest robot of it; it is done after round `e + 1 ≤ m`. An isolated robot sends one
//! message and is done after round 1.
//!
//! # Memory
//! A [`ShieldNode`] holds up to [`MAX_AGENTS`] records (16 bytes each, 2 KiB), their
//! copies in id order for [`pibt_step`] (15 bytes an agent with the order) and a [`FirmwarePibtScratch`]
//! (896 bytes): 5 024 bytes on x86-64 (`size_of`, see `tests/pibt_distributed.rs`). [`ShieldNode::decide`]
//! also needs the caller's table of 4 bytes a map cell ([`PibtSlot`], 16 KiB for 64 × 64).

use core::ops::Range;

use crate::capacity::MAX_AGENTS;
use crate::error::Error;
use crate::shield::pibt::{FirmwarePibtScratch, PibtSlot, Preferences, pibt_step};
use crate::world::grid::{Action, Cell, Grid};

/// Smallest radius of the exchange: agents 2 cells apart may want the same cell.
pub const MIN_RADIUS: u16 = 2;

/// What a robot tells its neighbours about one robot: the inputs of its PIBT step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShieldRecord {
    /// The robot's id: the tie-break of equal priorities (the lower id goes first).
    pub id: u16,
    /// Its cell at the start of the step.
    pub cell: Cell,
    /// Its PIBT priority ([`update_priorities`](crate::update_priorities)).
    pub priority: u32,
    /// Its actions, best first.
    pub preferences: Preferences,
}

impl ShieldRecord {
    const EMPTY: ShieldRecord = ShieldRecord {
        id: 0,
        cell: Cell { row: 0, col: 0 },
        priority: 0,
        preferences: [Action::Wait; 5],
    };

    /// Whether a robot on `other` hears a robot on `self.cell` with radius `radius`.
    pub fn within(&self, other: Cell, radius: u16) -> bool {
        u32::from(self.cell.row.abs_diff(other.row)) + u32::from(self.cell.col.abs_diff(other.col)) <= u32::from(radius)
    }
}

/// One robot's side of the exchange (see the [module](self)): its own record first, then the
/// records it learned, in the order it learned them.
#[derive(Debug, Clone)]
pub struct ShieldNode {
    records: [ShieldRecord; MAX_AGENTS],
    len: usize,
    outbox: Range<usize>,
    done: bool,
    order: [u16; MAX_AGENTS],
    positions: [Cell; MAX_AGENTS],
    preferences: [Preferences; MAX_AGENTS],
    priorities: [u32; MAX_AGENTS],
    actions: [Action; MAX_AGENTS],
    scratch: FirmwarePibtScratch,
}

impl ShieldNode {
    /// A node with no step started.
    pub const fn new() -> Self {
        ShieldNode {
            records: [ShieldRecord::EMPTY; MAX_AGENTS],
            len: 0,
            outbox: 0..0,
            done: false,
            order: [0; MAX_AGENTS],
            positions: [Cell { row: 0, col: 0 }; MAX_AGENTS],
            preferences: [[Action::Wait; 5]; MAX_AGENTS],
            priorities: [0; MAX_AGENTS],
            actions: [Action::Wait; MAX_AGENTS],
            scratch: FirmwarePibtScratch::new(),
        }
    }

    /// Starts a step with the robot's own record, forgetting the last step: the first message
    /// is that record.
    pub fn start(&mut self, own: ShieldRecord) {
        if let Some(first) = self.records.first_mut() {
            *first = own;
        }
        self.len = 1;
        self.outbox = 0..1;
        self.done = false;
    }

    /// The message to broadcast this round: the records learned in the last round (the own
    /// record in round 1). Empty: send nothing.
    pub fn message(&self) -> &[ShieldRecord] {
        self.records.get(self.outbox.clone()).unwrap_or(&[])
    }

    /// Takes in a message heard this round; records already known are skipped.
    ///
    /// Errors: more than [`MAX_AGENTS`] robots in the component ([`Error::CapacityExceeded`]).
    pub fn receive(&mut self, message: &[ShieldRecord]) -> Result<(), Error> {
        for record in message {
            if self.known().iter().any(|r| r.id == record.id) {
                continue;
            }
            let slot = self.records.get_mut(self.len).ok_or(Error::CapacityExceeded {
                what: "shield records",
                capacity: MAX_AGENTS,
            })?;
            *slot = *record;
            self.len += 1;
        }
        Ok(())
    }

    /// Ends the round: what was learned in it is the next message; a round that taught nothing
    /// ends the exchange for this robot.
    pub fn end_round(&mut self) {
        self.outbox = self.outbox.end..self.len;
        self.done = self.outbox.is_empty();
    }

    /// Whether the robot knows its whole component and may [`decide`](Self::decide).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The records known: the robot's own first.
    pub fn known(&self) -> &[ShieldRecord] {
        self.records.get(..self.len).unwrap_or(&[])
    }

    /// The robot's move: one [`pibt_step`] over the known records in id order, its own action.
    /// `cells` is the caller's table, as for [`pibt_step`].
    ///
    /// Errors: no step started ([`Error::LengthMismatch`]), not yet [`done`](Self::is_done)
    /// ([`Error::InvalidConfig`]), or those of [`pibt_step`] (two robots on one cell, a cell off
    /// the map or on an obstacle, a short table).
    pub fn decide<const W: usize>(&mut self, grid: &Grid<W>, cells: &mut [PibtSlot]) -> Result<Action, Error> {
        if !self.done {
            return Err(Error::InvalidConfig("the shield exchange has not ended"));
        }
        let n = self.len;
        let order = self.order.get_mut(..n).unwrap_or(&mut []);
        for (k, slot) in order.iter_mut().enumerate() {
            // k < n ≤ MAX_AGENTS < u16::MAX.
            *slot = k as u16;
        }
        let records = &self.records;
        let id = |k: u16| records.get(usize::from(k)).map_or(u16::MAX, |r| r.id);
        order.sort_unstable_by_key(|&k| id(k));
        let mut mine = None;
        for (rank, &k) in order.iter().enumerate() {
            let (Some(record), Some(p), Some(q), Some(o)) = (
                records.get(usize::from(k)),
                self.positions.get_mut(rank),
                self.preferences.get_mut(rank),
                self.priorities.get_mut(rank),
            ) else {
                continue;
            };
            if k == 0 {
                mine = Some(rank);
            }
            *p = record.cell;
            *q = record.preferences;
            *o = record.priority;
        }
        let (positions, preferences) = (self.positions.get(..n), self.preferences.get(..n));
        let (priorities, actions) = (self.priorities.get(..n), self.actions.get_mut(..n));
        let (Some(positions), Some(preferences), Some(priorities), Some(actions)) =
            (positions, preferences, priorities, actions)
        else {
            return Err(Error::TooManyAgents {
                agents: n,
                capacity: MAX_AGENTS,
            });
        };
        pibt_step(
            grid,
            positions,
            preferences,
            priorities,
            cells,
            &mut self.scratch,
            actions,
        )?;
        mine.and_then(|rank| actions.get(rank).copied())
            .ok_or(Error::LengthMismatch { agents: 1, got: 0 })
    }
}

impl Default for ShieldNode {
    fn default() -> Self {
        Self::new()
    }
}
