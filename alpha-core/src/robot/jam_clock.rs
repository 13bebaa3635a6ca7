//! How long a robot has been held up off its goal: the counts behind patience and the unstick
//! draws, kept in one place so that the robot and the trainer's rollouts count alike.

use super::Unstick;
use crate::world::distance_field::UNREACHABLE;

/// A robot's jam counts, moved on once a step by [`tick`](Self::tick): steps standing on one cell
/// off its goal in a row, and steps off its goal without coming closer to it than it has been
/// since it last stood on it (or since its first step). 6 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JamClock {
    /// Consecutive steps on one cell off the goal, this one included.
    still: u16,
    /// The smallest goal distance since the goal (or the first step); 0 on the goal.
    closest: u16,
    /// Consecutive steps off the goal without a new `closest`, this one included.
    stalled: u16,
}

impl JamClock {
    /// The counts of a robot before its first step.
    pub const NEW: JamClock = JamClock {
        still: 0,
        closest: UNREACHABLE,
        stalled: 0,
    };

    /// Moves the counts on by one step: the robot is `on_goal` or not, `stayed` on the cell of
    /// its previous step or not (false on the first step), at goal distance `distance`.
    /// The counts saturate at `u16::MAX`.
    pub fn tick(&mut self, on_goal: bool, stayed: bool, distance: u16) {
        self.still = if stayed && !on_goal {
            self.still.saturating_add(1)
        } else {
            0
        };
        if on_goal {
            self.closest = 0;
            self.stalled = 0;
        } else if distance < self.closest {
            self.closest = distance;
            self.stalled = 0;
        } else {
            self.stalled = self.stalled.saturating_add(1);
        }
    }

    /// Steps standing on one cell off the goal in a row, this one included.
    pub fn still(&self) -> u16 {
        self.still
    }

    /// Steps off the goal without progress ([`Unstick::stalled`]), this one included.
    pub fn stalled(&self) -> u16 {
        self.stalled
    }

    /// Whether a robot with these counts draws at the unstick temperature this step: it stood
    /// still for `after` steps, or went `stalled` steps without progress ([`Unstick`]; a 0
    /// trigger never fires).
    pub fn draws(&self, unstick: &Unstick) -> bool {
        (unstick.after > 0 && self.still >= unstick.after) || (unstick.stalled > 0 && self.stalled >= unstick.stalled)
    }
}

impl Default for JamClock {
    /// [`JamClock::NEW`].
    fn default() -> Self {
        JamClock::NEW
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DRAWS: Unstick = Unstick {
        after: 2,
        temperature: 3.0,
        stalled: 3,
    };

    #[test]
    fn standing_still_off_the_goal_draws_from_the_after_th_step_and_moving_ends_it() {
        let mut clock = JamClock::NEW;
        clock.tick(false, false, 5);
        assert!(!clock.draws(&DRAWS));
        clock.tick(false, true, 5);
        assert_eq!(clock.still(), 1);
        assert!(!clock.draws(&DRAWS));
        clock.tick(false, true, 5);
        assert!(clock.draws(&DRAWS));
        clock.tick(false, false, 4);
        assert_eq!(clock.still(), 0);
        assert!(!clock.draws(&DRAWS));
    }

    #[test]
    fn stepping_without_coming_closer_draws_until_a_new_closest_distance() {
        let mut clock = JamClock::NEW;
        for distance in [4, 5, 4, 5] {
            clock.tick(false, false, distance);
        }
        assert_eq!(clock.stalled(), 3);
        assert!(clock.draws(&DRAWS));
        clock.tick(false, false, 3);
        assert_eq!(clock.stalled(), 0);
        assert!(!clock.draws(&DRAWS));
    }

    #[test]
    fn the_goal_resets_both_counts_and_off_draws_never() {
        let mut clock = JamClock::NEW;
        for _ in 0..5 {
            clock.tick(false, true, 7);
        }
        assert!(clock.draws(&DRAWS));
        assert!(!clock.draws(&Unstick::OFF));
        clock.tick(true, true, 0);
        assert_eq!((clock.still(), clock.stalled()), (0, 0));
        // Off the goal again, one step away: not closer than the goal itself.
        clock.tick(false, false, 1);
        assert_eq!(clock.stalled(), 1);
    }
}
