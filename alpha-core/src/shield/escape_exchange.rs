//! The escapes of [`plan_escape`] as a message exchange between robots: each robot runs one
//! [`EscapeNode`], and the stuck robots plan with what they heard. All robots that run it get
//! the plans of the centralized shield, which plans for its stuck agents one after the other,
//! most stalled first (then the lower id), each seeing the members of the plans before it as
//! busy.
//!
//! # Why the records within the window are enough
//! A stuck robot's plan depends only on the robots in its window, the square of `radius` cells
//! (Chebyshev distance) around it: their ids, cells, goals and whether they are busy. Another
//! stuck robot's plan can only change that by making one of them busy, and its members lie
//! within `radius` of it; so only a stuck robot within `2 × radius` can change a plan, and only
//! by planning first. A robot that waits for every higher-ranked stuck robot within
//! `2 × radius` and hears their plans therefore plans exactly what the centralized shield does.
//!
//! # The protocol
//! Synchronous rounds; every message reaches the robots within `2 × radius` cells (Chebyshev
//! distance) of its sender, which is [`EscapeNode::hears`].
//! 1. Every stuck robot (the caller decides who is, see [`EscapeNode::start`]) broadcasts an
//!    [`EscapeClaim`]: its id, cell and how long it has been stalled.
//! 2. Every robot that heard a claim from within `radius`, and every claimant, broadcasts its
//!    [`EscapeRecord`]; a claimant keeps the records from within `radius`, its window.
//! 3. From round 3 on, a claimant whose higher-ranked claimants (within `2 × radius`) have all
//!    resolved resolves: it plans with [`plan_escape`] over its records (in id order, the busy
//!    flags as the plans it heard left them) and broadcasts [`EscapeMessage::Planned`] or
//!    [`EscapeMessage::Resolved`]. A claimant named in another's plan resolves without planning.
//!    A robot named in a plan is its member and keeps a copy.
//!
//! Each round the highest-ranked unresolved claimant resolves, so the exchange ends; a robot is
//! [`done`](EscapeNode::is_done) when every claim it heard from within `radius` (the plans that
//! could name it) and its own have resolved. A step without a stuck robot sends nothing.
//!
//! # Memory
//! An [`EscapeNode`] holds up to [`MAX_AGENTS`] records (12 bytes each) and claims (10 bytes
//! each), and one [`EscapePlan`] (2.1 KiB): about 5 KiB (`size_of`, checked in
//! `tests/escape_exchange.rs`). A step's planning also needs the team's cells, goals and busy
//! flags on the stack (9 bytes a robot of [`MAX_AGENTS`]). A claimant's [`EscapeNode::end_round`] also needs the
//! [`EscapeScratch`] and the search memory of [`plan_escape`].

use core::cmp::Reverse;

use crate::capacity::MAX_AGENTS;
use crate::error::Error;
use crate::shield::escape::{EscapeOutcome, EscapePlan, EscapeRequest, EscapeScratch, SearchSlot, plan_escape};
use crate::world::grid::{Cell, Grid};

/// What a robot tells the stuck robots around it: what their windows need of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EscapeRecord {
    /// The robot's id (its agent index in the centralized shield).
    pub id: u16,
    /// Its cell at the start of the step.
    pub cell: Cell,
    /// Its goal.
    pub goal: Cell,
    /// Whether it is a member of a plan under way (an obstacle to every window).
    pub busy: bool,
}

impl EscapeRecord {
    const EMPTY: EscapeRecord = EscapeRecord {
        id: 0,
        cell: Cell { row: 0, col: 0 },
        goal: Cell { row: 0, col: 0 },
        busy: false,
    };
}

/// A stuck robot's claim to plan this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EscapeClaim {
    /// The claimant's id.
    pub id: u16,
    /// Its cell.
    pub cell: Cell,
    /// Steps it has gone without coming closer to its goal: the more, the earlier it plans.
    pub stalled: u16,
}

impl EscapeClaim {
    const EMPTY: EscapeClaim = EscapeClaim {
        id: 0,
        cell: Cell { row: 0, col: 0 },
        stalled: 0,
    };

    /// Whether this claim plans before `other`: more stalled first, then the lower id.
    pub fn outranks(&self, other: &EscapeClaim) -> bool {
        (Reverse(self.stalled), self.id) < (Reverse(other.stalled), other.id)
    }
}

/// One broadcast of the exchange. A plan travels whole (2.1 KiB), and only when one was found.
// No heap in alpha-core to box the plan in, and the messages that carry one are rare.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum EscapeMessage {
    /// Round 1: a stuck robot claims.
    Claim(EscapeClaim),
    /// Round 2: a robot near a claimant tells its state.
    Record(EscapeRecord),
    /// A claimant's plan (its members by id, the claimant first).
    Planned {
        /// The claimant.
        leader: u16,
        /// The plan.
        plan: EscapePlan,
    },
    /// A claimant that found no plan, or became a member of another's.
    Resolved {
        /// The claimant.
        leader: u16,
    },
}

/// What a robot's exchange left it with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EscapeRole {
    /// It claimed, found no plan and is a member of none.
    Unplanned,
    /// It is a member of the plan of `leader` (itself when it planned):
    /// [`EscapeNode::plan`] holds it.
    Member {
        /// The robot whose plan it is.
        leader: u16,
    },
    /// It neither claimed nor joined a plan.
    Bystander,
}

/// Where a robot is in the exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Round 1: the claims go out.
    Claims,
    /// Round 2: the records go out.
    Records,
    /// Round 3 on: claimants resolve in rank order.
    Resolving,
}

/// What the robot broadcasts in the coming round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outgoing {
    Nothing,
    Claim,
    Record,
    Resolution,
}

/// One robot's side of the escape exchange (see the [module](self)).
#[derive(Debug, Clone)]
pub struct EscapeNode {
    own: EscapeRecord,
    radius: u16,
    claim: Option<EscapeClaim>,
    phase: Phase,
    /// Claims heard (within `2 × radius`), and whether each has resolved.
    claims: [(EscapeClaim, bool); MAX_AGENTS],
    claim_count: usize,
    /// A claimant's window: the records from within `radius`, its own first.
    records: [EscapeRecord; MAX_AGENTS],
    record_count: usize,
    /// Whether a record goes out in round 2.
    sends_record: bool,
    /// Whether the own claim has resolved.
    resolved: bool,
    /// Whether the own claim's search found no plan.
    unplanned: bool,
    next: Outgoing,
    role: EscapeRole,
    plan: EscapePlan,
}

impl EscapeNode {
    /// A node with no exchange started.
    pub const fn new() -> Self {
        EscapeNode {
            own: EscapeRecord::EMPTY,
            radius: 0,
            claim: None,
            phase: Phase::Claims,
            claims: [(EscapeClaim::EMPTY, false); MAX_AGENTS],
            claim_count: 0,
            records: [EscapeRecord::EMPTY; MAX_AGENTS],
            record_count: 0,
            sends_record: false,
            resolved: false,
            unplanned: false,
            next: Outgoing::Nothing,
            role: EscapeRole::Bystander,
            plan: EscapePlan::new(),
        }
    }

    /// Starts one step's exchange with the robot's own record and window radius; `stalled` is
    /// `Some` when the robot is stuck and may plan (it is not busy, and not waiting after a
    /// search that found nothing), with the steps it has been stalled.
    pub fn start(&mut self, own: EscapeRecord, radius: u16, stalled: Option<u16>) {
        self.own = own;
        self.radius = radius;
        self.claim = stalled.map(|stalled| EscapeClaim {
            id: own.id,
            cell: own.cell,
            stalled,
        });
        self.phase = Phase::Claims;
        self.claim_count = 0;
        self.records[0] = own;
        self.record_count = 1;
        self.sends_record = self.claim.is_some();
        self.resolved = self.claim.is_none();
        self.unplanned = false;
        self.next = if self.claim.is_some() {
            Outgoing::Claim
        } else {
            Outgoing::Nothing
        };
        self.role = EscapeRole::Bystander;
    }

    /// Whether a robot on `to` hears a robot on `from` whose window radius is `radius`: within
    /// `2 × radius` cells (Chebyshev distance).
    pub fn hears(from: Cell, to: Cell, radius: u16) -> bool {
        chebyshev(from, to) <= 2 * u32::from(radius)
    }

    /// The message to broadcast this round, if any.
    pub fn message(&self) -> Option<EscapeMessage> {
        match self.next {
            Outgoing::Nothing => None,
            Outgoing::Claim => self.claim.map(EscapeMessage::Claim),
            Outgoing::Record => Some(EscapeMessage::Record(self.own)),
            Outgoing::Resolution => Some(match self.role {
                EscapeRole::Member { leader } if leader == self.own.id => EscapeMessage::Planned {
                    leader,
                    plan: self.plan.clone(),
                },
                _ => EscapeMessage::Resolved { leader: self.own.id },
            }),
        }
    }

    /// Takes in a message heard this round (the caller's radio delivers what [`hears`](Self::hears)
    /// allows).
    ///
    /// Errors: more than [`MAX_AGENTS`] claims or window records ([`Error::CapacityExceeded`]).
    pub fn receive(&mut self, message: &EscapeMessage) -> Result<(), Error> {
        match message {
            EscapeMessage::Claim(claim) => {
                let slot = self.claims.get_mut(self.claim_count).ok_or(Error::CapacityExceeded {
                    what: "escape claims",
                    capacity: MAX_AGENTS,
                })?;
                *slot = (*claim, false);
                self.claim_count += 1;
                if self.in_window(claim.cell) {
                    self.sends_record = true;
                }
            }
            EscapeMessage::Record(record) => {
                if self.claim.is_some() && self.in_window(record.cell) {
                    let slot = self.records.get_mut(self.record_count).ok_or(Error::CapacityExceeded {
                        what: "escape window records",
                        capacity: MAX_AGENTS,
                    })?;
                    *slot = *record;
                    self.record_count += 1;
                }
            }
            EscapeMessage::Planned { leader, plan } => {
                self.settle(*leader);
                for &member in plan.members() {
                    if let Some(record) = self.records[..self.record_count].iter_mut().find(|r| r.id == member) {
                        record.busy = true;
                    }
                    if member == self.own.id {
                        self.own.busy = true;
                        self.role = EscapeRole::Member { leader: *leader };
                        self.plan.clone_from(plan);
                    }
                }
            }
            EscapeMessage::Resolved { leader } => self.settle(*leader),
        }
        Ok(())
    }

    /// Whether `cell` lies in the window around the robot: within `radius` cells (Chebyshev
    /// distance). Symmetric: the robot is then in the window of a robot on `cell`.
    fn in_window(&self, cell: Cell) -> bool {
        chebyshev(cell, self.own.cell) <= u32::from(self.radius)
    }

    /// Marks the claim of `leader` resolved.
    fn settle(&mut self, leader: u16) {
        if let Some(entry) = self.claims[..self.claim_count].iter_mut().find(|(c, _)| c.id == leader) {
            entry.1 = true;
        }
    }

    /// Ends the round. From the end of round 2 on, a claimant that no unresolved claim outranks
    /// plans (over its window records in id order, with `stuck_field` its goal distance on the
    /// whole map and `seed` the search's) and broadcasts the result next round.
    ///
    /// Errors: those of [`plan_escape`].
    pub fn end_round<const W: usize>(
        &mut self,
        grid: &Grid<W>,
        stuck_field: &[u16],
        seed: u64,
        scratch: &mut EscapeScratch,
        memory: &mut [SearchSlot],
    ) -> Result<(), Error> {
        self.next = Outgoing::Nothing;
        match self.phase {
            Phase::Claims => {
                self.phase = Phase::Records;
                if self.sends_record {
                    self.next = Outgoing::Record;
                }
                return Ok(());
            }
            Phase::Records => self.phase = Phase::Resolving,
            Phase::Resolving => {}
        }
        let Some(claim) = self.claim else { return Ok(()) };
        if self.resolved {
            return Ok(());
        }
        if self.own.busy {
            // Named in a higher-ranked plan: it joins that one and plans none.
            self.resolved = true;
            self.next = Outgoing::Resolution;
            return Ok(());
        }
        let waiting = self.claims[..self.claim_count]
            .iter()
            .any(|(other, resolved)| !resolved && other.outranks(&claim));
        if waiting {
            return Ok(());
        }
        self.resolved = true;
        self.next = Outgoing::Resolution;
        self.unplanned = true;
        self.role = EscapeRole::Unplanned;
        let n = self.record_count;
        self.records[..n].sort_unstable_by_key(|r| r.id);
        let mut positions = [Cell::new(0, 0); MAX_AGENTS];
        let mut goals = [Cell::new(0, 0); MAX_AGENTS];
        let mut busy = [false; MAX_AGENTS];
        let mut stuck = 0;
        for (k, record) in self.records[..n].iter().enumerate() {
            positions[k] = record.cell;
            goals[k] = record.goal;
            busy[k] = record.busy;
            if record.id == self.own.id {
                stuck = k;
            }
        }
        let request = EscapeRequest {
            positions: &positions[..n],
            goals: &goals[..n],
            busy: &busy[..n],
            stuck,
            stuck_field,
            radius: self.radius,
            seed,
        };
        if plan_escape(grid, &request, scratch, memory, &mut self.plan)? == EscapeOutcome::Planned {
            let records = &self.records;
            self.plan
                .rename_members(|k| records.get(usize::from(k)).map_or(u16::MAX, |r| r.id));
            self.own.busy = true;
            self.unplanned = false;
            self.role = EscapeRole::Member { leader: self.own.id };
        }
        Ok(())
    }

    /// Whether the robot's exchange has ended: its own claim and every claim heard from within
    /// `radius` have resolved and been announced.
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Resolving
            && self.resolved
            && self.next == Outgoing::Nothing
            && self.claims[..self.claim_count]
                .iter()
                .all(|(c, resolved)| *resolved || !self.in_window(c.cell))
    }

    /// What the exchange left the robot with.
    pub fn role(&self) -> EscapeRole {
        self.role
    }

    /// Whether the robot claimed and its own search found no plan (it may still have joined a
    /// later plan): the caller waits before it claims again.
    pub fn searched_in_vain(&self) -> bool {
        self.unplanned
    }

    /// The plan of which the robot is a member (meaningful under [`EscapeRole::Member`]).
    pub fn plan(&self) -> &EscapePlan {
        &self.plan
    }
}

impl Default for EscapeNode {
    fn default() -> Self {
        Self::new()
    }
}

/// Chebyshev distance between two cells.
fn chebyshev(a: Cell, b: Cell) -> u32 {
    u32::from(a.row.abs_diff(b.row).max(a.col.abs_diff(b.col)))
}
