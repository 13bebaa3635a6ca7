//! A cell of a grid and the five actions of an agent: the plain values every layer, and every
//! error, speaks in. Depends on nothing else in the crate.

use serde::{Deserialize, Serialize};

/// A cell of the grid, `(row, col)`, row 0 at the top. Serialized as the pair `[row, col]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(from = "(u16, u16)", into = "(u16, u16)")]
pub struct Cell {
    /// Row, growing downwards.
    pub row: u16,
    /// Column, growing to the right.
    pub col: u16,
}

impl Cell {
    /// The cell at `(row, col)`.
    pub const fn new(row: u16, col: u16) -> Self {
        Cell { row, col }
    }

    /// Manhattan distance between two cells (summed in `u32`: no overflow for any two cells).
    pub const fn manhattan(self, other: Cell) -> u32 {
        self.row.abs_diff(other.row) as u32 + self.col.abs_diff(other.col) as u32
    }
}

impl From<(u16, u16)> for Cell {
    fn from((row, col): (u16, u16)) -> Self {
        Cell { row, col }
    }
}

impl From<Cell> for (u16, u16) {
    fn from(c: Cell) -> Self {
        (c.row, c.col)
    }
}

/// One of the five actions of an agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    /// Stay on the current cell.
    Wait = 0,
    /// Move to `row − 1`.
    Up = 1,
    /// Move to `row + 1`.
    Down = 2,
    /// Move to `col − 1`.
    Left = 3,
    /// Move to `col + 1`.
    Right = 4,
}

impl Action {
    /// All actions, in index order (the order of the policy's outputs).
    pub const ALL: [Action; 5] = [Action::Wait, Action::Up, Action::Down, Action::Left, Action::Right];

    /// The four moves, in index order.
    pub const MOVES: [Action; 4] = [Action::Up, Action::Down, Action::Left, Action::Right];

    /// The action with index `i` (0 = wait … 4 = right), `None` past 4.
    pub const fn from_index(i: usize) -> Option<Action> {
        match i {
            0 => Some(Action::Wait),
            1 => Some(Action::Up),
            2 => Some(Action::Down),
            3 => Some(Action::Left),
            4 => Some(Action::Right),
            _ => None,
        }
    }

    /// Index of the action, 0 = wait … 4 = right.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The move that undoes this one (wait for wait).
    pub const fn reverse(self) -> Action {
        match self {
            Action::Wait => Action::Wait,
            Action::Up => Action::Down,
            Action::Down => Action::Up,
            Action::Left => Action::Right,
            Action::Right => Action::Left,
        }
    }

    /// The action that leads from `from` to its 4-neighbour (or itself) `to`, if any.
    pub fn between(from: Cell, to: Cell) -> Option<Action> {
        Action::ALL.into_iter().find(|a| a.apply(from) == Some(to))
    }

    /// Where the action leads from `cell` on an unbounded grid; `None` below row or col 0.
    /// Use [`Grid::step`](crate::Grid::step) to also check the map's far edges.
    pub const fn apply(self, cell: Cell) -> Option<Cell> {
        let (row, col) = (cell.row, cell.col);
        let (row, col) = match self {
            Action::Wait => (Some(row), Some(col)),
            Action::Up => (row.checked_sub(1), Some(col)),
            Action::Down => (row.checked_add(1), Some(col)),
            Action::Left => (Some(row), col.checked_sub(1)),
            Action::Right => (Some(row), col.checked_add(1)),
        };
        match (row, col) {
            (Some(row), Some(col)) => Some(Cell { row, col }),
            _ => None,
        }
    }
}
