//! [`Deadline`]: the wall-clock budget of a solve, shared by every planner.

use std::time::{Duration, Instant};

/// A time limit that starts running when it is made.
#[derive(Debug, Clone, Copy)]
pub struct Deadline {
    start: Instant,
    limit: Duration,
}

impl Deadline {
    /// A deadline `limit` from now.
    pub fn after(limit: Duration) -> Self {
        Deadline {
            start: Instant::now(),
            limit,
        }
    }

    /// Whether the limit has run out (a zero limit has run out at once).
    pub fn expired(&self) -> bool {
        self.elapsed() >= self.limit
    }

    /// Time left before the limit (zero once it has run out).
    pub fn remaining(&self) -> Duration {
        self.limit.saturating_sub(self.elapsed())
    }

    /// Time since the deadline was made.
    pub fn elapsed(&self) -> Duration {
        self.start.elapsed()
    }
}
