//! The local observation of one agent (the paper's "local observations", after PRIMAL): a
//! [`FOV_SIZE`] × [`FOV_SIZE`] field of view centred on the agent, in [`FOV_CHANNELS`] binary
//! channels, plus the goal vector.
//!
//! # Layout
//! `channels[k][i][j]` describes the cell `(ego.row + i − R, ego.col + j − R)`, `R =`
//! [`FOV_RADIUS`] = 4: row `i` grows downwards like the map's rows, the ego is at `[R][R]`. Every
//! entry is 0 or 1. The channels, in order:
//! 0. [`CHANNEL_AGENTS`]: the agents inside the field of view, the ego included.
//! 1. [`CHANNEL_OWN_GOAL`]: the ego's goal, when it lies inside the field of view (otherwise the
//!    channel is empty; the goal vector still points at it).
//! 2. [`CHANNEL_OTHER_GOALS`]: the goals of the other agents that are *visible*, i.e. inside the
//!    field of view (no occlusion by obstacles, as in PRIMAL). A goal inside the field of view is
//!    marked on its cell; a goal outside is projected onto the border by [`project_offset`].
//! 3. [`CHANNEL_OBSTACLES`]: obstacles, cells off the map counted as obstacles.
//!
//! A robot cannot see where another robot wants to go: the other agents' goals come from their
//! broadcasts (the simulator reads them from the instance).
//!
//! # Goal vector
//! `vector = [dx, dy, distance, previous]`, with `dx` along the columns (x = col, positive to
//! the right) and `dy` along the rows (y = row, positive **downwards**): `(dx, dy)` is the unit
//! vector from the ego to its goal, `(0, 0)` on the goal; `distance` is the Euclidean distance in
//! cells (0 on the goal); `previous` is [`Action::index`] of the ego's previous action (use
//! [`Action::Wait`] at the start of an episode), as f32 (exact).
//!
//! Rounding: the squared distance is an exact integer in f64 (below 2³³ < 2⁵³); the square root
//! and the two divisions are correctly rounded f64 operations, then each result is rounded once
//! to f32: every component is within 0.5 ulp (f32) + 2⁻⁵² relative of the exact value.

use crate::capacity::{FOV_CHANNELS, FOV_SIZE, MAX_AGENTS};
use crate::error::Error;
use crate::world::grid::{Action, Cell, Grid};

/// Cells from the ego to the border of the field of view (4 for the paper's 9 × 9).
pub const FOV_RADIUS: usize = FOV_SIZE / 2;

const _: () = assert!(FOV_SIZE % 2 == 1, "the field of view needs a centre cell");

/// Channel of the agents, the ego included.
pub const CHANNEL_AGENTS: usize = 0;
/// Channel of the ego's own goal.
pub const CHANNEL_OWN_GOAL: usize = 1;
/// Channel of the visible other agents' goals, projected onto the border when outside.
pub const CHANNEL_OTHER_GOALS: usize = 2;
/// Channel of the obstacles, off-map cells included.
pub const CHANNEL_OBSTACLES: usize = 3;

const _: () = assert!(CHANNEL_OBSTACLES < FOV_CHANNELS);

/// One channel: `plane[i][j]` is the cell at offset `(i − R, j − R)` from the ego.
pub type FovPlane = [[u8; FOV_SIZE]; FOV_SIZE];

/// The local observation of one agent; see the [module docs](self) for the layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalView {
    /// `channels[k][i][j]`, 0 or 1, for the cell `(ego.row + i − R, ego.col + j − R)`.
    pub channels: [FovPlane; FOV_CHANNELS],
    /// `[dx, dy, distance, previous action index]`, `dx` along columns, `dy` along rows.
    pub vector: [f32; 4],
}

/// Projects the offset `(d_row, d_col)` of a cell from the ego onto the field of view: an offset
/// inside (both `|d| ≤ R`) is returned unchanged; otherwise it is scaled along its own direction
/// until its larger component is `±R`, and the other component is rounded to the nearest
/// integer, halves away from zero. With `s = max(|d_row|, |d_col|) > R`, each component `d` maps
/// to `sign(d) · ⌊(2R|d| + s) / (2s)⌋ = round(R · d / s)`, in exact integer arithmetic.
///
/// The result lies on the border ring (`max(|·|) = R`), and, because the map is a rectangle of
/// integer cells, the cell it names is on the map whenever the original cell is. For `R = 4`:
/// `(10, 0) → (4, 0)`, `(6, 3) → (4, 2)`, `(8, 1) → (4, 1)` (1/2 rounds away), `(9, 1) → (4, 0)`,
/// `(−7, 12) → (−2, 4)`, `(−20, −20) → (−4, −4)`.
pub fn project_offset(d_row: i32, d_col: i32) -> (i32, i32) {
    let r = FOV_RADIUS as i64;
    let (dr, dc) = (i64::from(d_row), i64::from(d_col));
    let s = dr.abs().max(dc.abs());
    if s <= r {
        return (d_row, d_col);
    }
    // |d| ≤ s, so each result is in [−R, R] and fits i32.
    let scale = |d: i64| (d.signum() * ((2 * r * d.abs() + s) / (2 * s))) as i32;
    (scale(dr), scale(dc))
}

/// The local observation of the agent on `ego` whose goal is `goal` and whose last action was
/// `previous`; `others` holds every other agent's `(position, goal)` (goals as broadcast),
/// visible or not: those outside the field of view are skipped.
///
/// Cost: O(`others.len()`) + [`FOV_SIZE`]² cell look-ups; no heap.
///
/// Errors: `ego` off the map ([`Error::CellOutOfMap`]) or on an obstacle
/// ([`Error::CellBlocked`]); `goal` or any other agent's position or goal off the map
/// ([`Error::CellOutOfMap`]); more than [`MAX_AGENTS`] agents counting the ego
/// ([`Error::TooManyAgents`]).
pub fn local_view<const W: usize>(
    grid: &Grid<W>,
    ego: Cell,
    goal: Cell,
    previous: Action,
    others: &[(Cell, Cell)],
) -> Result<LocalView, Error> {
    grid.index(ego)?;
    if !grid.is_free(ego) {
        return Err(Error::CellBlocked(ego));
    }
    grid.index(goal)?;
    let agents = others.len().saturating_add(1);
    if agents > MAX_AGENTS {
        return Err(Error::TooManyAgents {
            agents,
            capacity: MAX_AGENTS,
        });
    }
    for &(position, other_goal) in others {
        grid.index(position)?;
        grid.index(other_goal)?;
    }

    let mut channels = [[[0u8; FOV_SIZE]; FOV_SIZE]; FOV_CHANNELS];
    let r = FOV_RADIUS as i32;
    let (height, width) = (grid.height() as i32, grid.width() as i32);
    if let Some(plane) = channels.get_mut(CHANNEL_OBSTACLES) {
        for (i, line) in (-r..).zip(plane.iter_mut()) {
            for (j, entry) in (-r..).zip(line.iter_mut()) {
                let row = i32::from(ego.row) + i;
                let col = i32::from(ego.col) + j;
                let on_map = (0..height).contains(&row) && (0..width).contains(&col);
                // On the map both are in 0..65 536, so the casts are exact.
                let free = on_map && grid.is_free(Cell::new(row as u16, col as u16));
                *entry = u8::from(!free);
            }
        }
    }
    mark(&mut channels, CHANNEL_AGENTS, (0, 0));
    let own = offset(ego, goal);
    if inside(own) {
        mark(&mut channels, CHANNEL_OWN_GOAL, own);
    }
    for &(position, other_goal) in others {
        let seen = offset(ego, position);
        if !inside(seen) {
            continue;
        }
        mark(&mut channels, CHANNEL_AGENTS, seen);
        let (d_row, d_col) = offset(ego, other_goal);
        mark(&mut channels, CHANNEL_OTHER_GOALS, project_offset(d_row, d_col));
    }

    Ok(LocalView {
        channels,
        vector: goal_vector(own, previous),
    })
}

/// `[dx, dy, distance, previous]` from the goal offset `(d_row, d_col)`; see the module docs.
fn goal_vector((d_row, d_col): (i32, i32), previous: Action) -> [f32; 4] {
    let previous = previous.index() as f32;
    if d_row == 0 && d_col == 0 {
        return [0.0, 0.0, 0.0, previous];
    }
    let (dr, dc) = (f64::from(d_row), f64::from(d_col));
    // |d| < 2¹⁶: the sum of squares is below 2³³, exact in f64.
    let distance = libm::sqrt(dr * dr + dc * dc);
    [
        (dc / distance) as f32,
        (dr / distance) as f32,
        distance as f32,
        previous,
    ]
}

/// Offset `(Δrow, Δcol)` of `to` from `from`.
fn offset(from: Cell, to: Cell) -> (i32, i32) {
    (
        i32::from(to.row) - i32::from(from.row),
        i32::from(to.col) - i32::from(from.col),
    )
}

/// Whether an offset lies inside the field of view.
fn inside((d_row, d_col): (i32, i32)) -> bool {
    let r = FOV_RADIUS as i32;
    d_row.abs() <= r && d_col.abs() <= r
}

/// Sets the entry at `offset` of channel `channel` to 1; offsets outside the view are ignored
/// (callers only pass offsets inside it).
fn mark(channels: &mut [FovPlane; FOV_CHANNELS], channel: usize, (d_row, d_col): (i32, i32)) {
    let r = FOV_RADIUS as i32;
    let (Ok(i), Ok(j)) = (usize::try_from(d_row + r), usize::try_from(d_col + r)) else {
        return;
    };
    if let Some(entry) = channels
        .get_mut(channel)
        .and_then(|p| p.get_mut(i))
        .and_then(|l| l.get_mut(j))
    {
        *entry = 1;
    }
}
