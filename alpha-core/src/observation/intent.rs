//! The intent record of one agent (the paper's 𝒟, section IV.A "Global Dynamic Observations"):
//! where its shortest path to its goal takes it in the next `f` steps, summarised in 9 numbers.
//! Every robot computes its own record each step from its goal field and broadcasts it; the
//! dynamic graph of a robot is the records it received, its own included.
//!
//! # Definition
//! Let `c₀` be the agent's cell and `p₁ … pₙ` the next `n = min(f, d)` cells of its shortest path
//! to the goal, `d` the goal distance, each found by [`descend`] (the one tie-break of the crate:
//! the first of up, down, left, right that is one step closer). The record holds, in absolute map
//! coordinates (row, col as [`Cell`]):
//! - `cell = c₀`;
//! - `mean_* = (1/n) Σ pₖ`: the mean over the path cells **only**, `c₀` excluded (the paper's
//!   "all points in the trajectory `p₁ … p_f`" does not list the current position, which is a
//!   feature of its own);
//! - `var_* = (1/n) Σ (pₖ − mean)²`: the population variance over the same cells;
//! - `dir_* = (pₙ − c₀) / |pₙ − c₀|`: the unit vector from the current cell to the last path cell;
//! - `mag = |pₙ − c₀|`: the Euclidean length of that vector, in cells.
//!
//! An agent on its goal has no path cells (`n = 0`): its record is `mean = c₀`, variance 0,
//! direction (0, 0), `mag = 0`, the record of an agent that stays where it is.
//!
//! # Rounding
//! Sums are accumulated in integers, exactly; each mean and each variance is one f32 division of
//! two integers that are exact in f32 (below 2²⁴), so it is the correctly rounded value of the
//! exact quotient (relative error ≤ 2⁻²⁴). `mag` is one correctly rounded square root of an exact
//! integer (≤ 2⁻²⁴ relative); each `dir_*` is a division by the rounded `mag`, within 2 ulp
//! (relative error ≤ 2⁻²³) of the exact value, and exact when the vector is axis-aligned.

use serde::{Deserialize, Serialize};

use crate::capacity::MAX_INTENT_HORIZON;
use crate::error::Error;
use crate::world::distance_field::{UNREACHABLE, descend};
use crate::world::grid::{Action, Cell, Grid};

/// The intent record of one agent: 9 numbers (plus its id) in absolute map coordinates. See the
/// [module docs](self) for the exact definition and rounding.
///
/// Serialized (serde, e.g. postcard) as its fields in declaration order; the robot broadcasts it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intent {
    /// Id of the agent that computed the record.
    pub agent: u16,
    /// The agent's current cell.
    pub cell: Cell,
    /// The first cell of its shortest path (`p₁`; the current cell if on the goal): the step it
    /// announces to its neighbours. Not one of the 9 network features, and not what the
    /// collision checker relies on (a robot's action need not be this step; see
    /// [`veto`](crate::robot::veto)).
    pub next: Cell,
    /// Mean row of the path cells ahead (the current cell excluded); the current row if none.
    pub mean_row: f32,
    /// Mean column of the path cells ahead (the current cell excluded); the current column if none.
    pub mean_col: f32,
    /// Population variance of the rows of the path cells ahead; 0 if none.
    pub var_row: f32,
    /// Population variance of the columns of the path cells ahead; 0 if none.
    pub var_col: f32,
    /// Row component of the unit vector from the current cell to the last path cell; 0 if none.
    pub dir_row: f32,
    /// Column component of the unit vector from the current cell to the last path cell; 0 if none.
    pub dir_col: f32,
    /// Euclidean length, in cells, from the current cell to the last path cell; 0 if none.
    pub mag: f32,
}

impl Intent {
    /// The record of agent `agent` standing on `cell` with no path ahead (on its goal, or cut off
    /// from it): `next` is `cell`, the means are the cell's coordinates, every other feature 0.
    pub fn resting(agent: u16, cell: Cell) -> Intent {
        Intent {
            agent,
            cell,
            next: cell,
            mean_row: f32::from(cell.row),
            mean_col: f32::from(cell.col),
            var_row: 0.0,
            var_col: 0.0,
            dir_row: 0.0,
            dir_col: 0.0,
            mag: 0.0,
        }
    }

    /// The 9 features in the paper's order, `x = col`, `y = row`, absolute and unnormalised:
    /// `[x_curr, y_curr, μx, σx², μy, σy², dx, dy, mag]` =
    /// `[col, row, mean_col, var_col, mean_row, var_row, dir_col, dir_row, mag]`.
    /// The current coordinates are exact in f32 (below 2²⁴).
    pub fn features(&self) -> [f32; 9] {
        [
            f32::from(self.cell.col),
            f32::from(self.cell.row),
            self.mean_col,
            self.var_col,
            self.mean_row,
            self.var_row,
            self.dir_col,
            self.dir_row,
            self.mag,
        ]
    }
}

/// Writes the next cells of the shortest path from `cell` to the source of `goal_field` (a
/// [`distance_field`](crate::distance_field()) from the goal on the same grid) into `out`, and
/// returns how many: `min(out.len(), distance to the goal)`. The last cell written is the goal
/// when the goal is that close; `cell` itself is never written. Each cell is a 4-neighbour of
/// the one before and one step closer to the goal; ties are broken by [`descend`].
///
/// Cost: O(returned cells).
///
/// Errors: `goal_field` shorter than the grid ([`Error::BufferTooSmall`]), `cell` off the map
/// ([`Error::CellOutOfMap`]) or on an obstacle ([`Error::CellBlocked`]), the goal unreachable
/// from `cell` or `goal_field` not a distance field of this grid ([`Error::Unreachable`]). On
/// error `out` holds no meaningful values.
pub fn path_ahead<const W: usize>(
    grid: &Grid<W>,
    goal_field: &[u16],
    cell: Cell,
    out: &mut [Cell],
) -> Result<usize, Error> {
    let cells = grid.cell_count();
    if goal_field.len() < cells {
        return Err(Error::BufferTooSmall {
            needed: cells,
            got: goal_field.len(),
        });
    }
    let distance_at = |c: Cell| -> Result<u16, Error> {
        let i = grid.index(c)?;
        goal_field.get(i).copied().ok_or(Error::BufferTooSmall {
            needed: cells,
            got: goal_field.len(),
        })
    };
    let mut distance = distance_at(cell)?;
    if !grid.is_free(cell) {
        return Err(Error::CellBlocked(cell));
    }
    if distance == UNREACHABLE {
        return Err(Error::Unreachable(cell));
    }
    let mut here = cell;
    let mut written = 0;
    for slot in out.iter_mut() {
        if distance == 0 {
            break;
        }
        // `descend` only returns a move to a free cell with a strictly smaller distance, so the
        // walk ends after at most `distance` steps; a wait here means the field is inconsistent.
        let action = descend(grid, goal_field, here);
        let next = match action {
            Action::Wait => None,
            _ => grid.step(here, action),
        }
        .ok_or(Error::Unreachable(here))?;
        here = next;
        distance = distance_at(here)?;
        *slot = here;
        written += 1;
    }
    Ok(written)
}

/// The intent record of agent `agent` standing on `cell`, from its goal field (a
/// [`distance_field`](crate::distance_field()) from its goal on the same grid), summarising the
/// next `horizon` cells of its shortest path ([`path_ahead`]); fewer when the goal is closer,
/// none on the goal. `horizon` is `1..=`[`MAX_INTENT_HORIZON`]; the paper uses
/// [`DEFAULT_INTENT_HORIZON`](crate::capacity::DEFAULT_INTENT_HORIZON). The exact definition and
/// its rounding are in the [module docs](self).
///
/// Cost: O(horizon); no heap, `4 × MAX_INTENT_HORIZON` bytes of stack.
///
/// Errors: those of [`path_ahead`], and [`Error::HorizonOutOfRange`].
pub fn intent<const W: usize>(
    grid: &Grid<W>,
    goal_field: &[u16],
    agent: u16,
    cell: Cell,
    horizon: usize,
) -> Result<Intent, Error> {
    if horizon == 0 || horizon > MAX_INTENT_HORIZON {
        return Err(Error::HorizonOutOfRange {
            horizon,
            max: MAX_INTENT_HORIZON,
        });
    }
    let mut path = [cell; MAX_INTENT_HORIZON];
    let buffer = path.get_mut(..horizon).ok_or(Error::HorizonOutOfRange {
        horizon,
        max: MAX_INTENT_HORIZON,
    })?;
    let n = path_ahead(grid, goal_field, cell, buffer)?;
    let path = buffer.get(..n).unwrap_or(&[]);
    let Some(last) = path.last() else {
        return Ok(Intent::resting(agent, cell));
    };
    let (mean_row, var_row) = mean_and_variance(path.iter().map(|c| c.row), cell.row, n);
    let (mean_col, var_col) = mean_and_variance(path.iter().map(|c| c.col), cell.col, n);
    // |Δ| ≤ n ≤ 32, so Δ² sums stay far below 2²⁴ and are exact in f32.
    let d_row = i32::from(last.row) - i32::from(cell.row);
    let d_col = i32::from(last.col) - i32::from(cell.col);
    let mag = libm::sqrtf((d_row * d_row + d_col * d_col) as f32);
    // Every path cell is strictly closer to the goal than `cell`, so `last ≠ cell` and mag ≥ 1.
    Ok(Intent {
        agent,
        cell,
        next: path.first().copied().unwrap_or(cell),
        mean_row,
        mean_col,
        var_row,
        var_col,
        dir_row: d_row as f32 / mag,
        dir_col: d_col as f32 / mag,
        mag,
    })
}

/// Mean and population variance of `n ≥ 1` coordinates, each within `n` of `origin`.
///
/// The mean is `Σx / n`: `Σx ≤ 32 × 65 535 < 2²⁴` is exact in f32, so the quotient is correctly
/// rounded. The variance is `(n Σd² − (Σd)²) / n²` with `d = x − origin` (shift-invariant):
/// the numerator is an exact integer ≤ n²·(n−1)²/4 < 2²⁴, `n² ≤ 1024`, so it is correctly
/// rounded too.
fn mean_and_variance(xs: impl Iterator<Item = u16>, origin: u16, n: usize) -> (f32, f32) {
    let (mut sum, mut sum_d, mut sum_d2) = (0u64, 0i64, 0i64);
    for x in xs {
        let d = i64::from(x) - i64::from(origin);
        sum += u64::from(x);
        sum_d += d;
        sum_d2 += d * d;
    }
    let n = n as i64;
    let numerator = n * sum_d2 - sum_d * sum_d;
    (sum as f32 / n as f32, numerator as f32 / (n * n) as f32)
}
