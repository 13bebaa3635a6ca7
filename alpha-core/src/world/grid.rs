//! The obstacle map: a rectangular 4-connected grid with a fixed-capacity obstacle bitset.

pub use super::cell::{Action, Cell};
use crate::error::Error;

/// Largest number of cells of any grid: a cell index always fits in `u16`
/// (256 × 256 city maps fit exactly).
pub const MAX_CELLS: usize = 1 << 16;

/// Grid with room for [`MAX_CELLS`] cells; 8 KiB of obstacle bits. The host's grid.
pub type HostGrid = Grid<{ MAX_CELLS / 64 }>;

/// Grid with room for 64 × 64 = 4096 cells; 512 bytes of obstacle bits. The firmware's grid.
pub type FirmwareGrid = Grid<64>;

/// A `height × width` grid of free cells and obstacles, with room for `64 × WORDS` cells.
///
/// Memory: `8 × WORDS + 4` bytes ([`HostGrid`]: 8 KiB, [`FirmwareGrid`]: 512 B). Cells are
/// numbered row-major, `index = row × width + col`.
///
/// ```
/// use alpha_core::{Action, Cell, Error, HostGrid};
///
/// // Two rows of three cells; `@` is an obstacle, row 0 is the top row.
/// let grid = HostGrid::from_rows(&["..@", "..."])?;
/// assert_eq!((grid.height(), grid.width()), (2, 3));
/// assert!(!grid.is_free(Cell::new(0, 2)));
/// assert_eq!(grid.free_count(), 5);
///
/// // Cells are numbered row-major; actions move between them.
/// let cell = Cell::new(1, 2);
/// assert_eq!(grid.index(cell)?, 5);
/// assert_eq!(grid.step(cell, Action::Up), Some(Cell::new(0, 2))); // an obstacle: see is_free
/// assert_eq!(grid.step(cell, Action::Right), None); // off the map
/// assert_eq!(grid.free_neighbours(cell).collect::<Vec<_>>(), [Cell::new(1, 1)]);
///
/// // A drawing with another symbol, or rows of different lengths, is refused.
/// assert_eq!(
///     HostGrid::from_rows(&["..", ".x"]),
///     Err(Error::UnknownSymbol { row: 1, col: 1, symbol: 'x' })
/// );
/// assert!(matches!(HostGrid::from_rows(&["...", ".."]), Err(Error::RaggedRow { row: 1, .. })));
/// # Ok::<(), Error>(())
/// ```
#[derive(Clone, PartialEq, Eq)]
pub struct Grid<const WORDS: usize> {
    height: u16,
    width: u16,
    blocked: [u64; WORDS],
}

impl<const WORDS: usize> core::fmt::Debug for Grid<WORDS> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Grid")
            .field("height", &self.height)
            .field("width", &self.width)
            .field("obstacles", &self.obstacle_count())
            .finish()
    }
}

impl<const WORDS: usize> Grid<WORDS> {
    /// Cell capacity of this grid type (never more than [`MAX_CELLS`]).
    pub const CAPACITY: usize = if 64 * WORDS < MAX_CELLS { 64 * WORDS } else { MAX_CELLS };

    /// An all-free grid of `height` rows and `width` columns.
    pub fn new(height: usize, width: usize) -> Result<Self, Error> {
        if height == 0 || width == 0 {
            return Err(Error::EmptyGrid);
        }
        let cells = height.saturating_mul(width);
        if cells > Self::CAPACITY {
            return Err(Error::GridTooLarge {
                cells,
                capacity: Self::CAPACITY,
            });
        }
        // Both sides are at most CAPACITY ≤ 65 536 cells: only a 1 × 65 536 grid has a side
        // that a `u16` coordinate cannot address.
        let (height, width) = (side(height)?, side(width)?);
        Ok(Grid {
            height,
            width,
            blocked: [0; WORDS],
        })
    }

    /// The grid drawn by `rows`, one string a row, top row first: `.` is a free cell, `@` or
    /// `T` an obstacle (the symbols of MovingAI maps).
    ///
    /// Errors: no rows or an empty first row ([`Error::EmptyGrid`]), too many cells for the grid
    /// type (see [`Grid::new`]), a row of another length than the first
    /// ([`Error::RaggedRow`]), any other character ([`Error::UnknownSymbol`]).
    pub fn from_rows(rows: &[&str]) -> Result<Self, Error> {
        let width = rows.first().map_or(0, |row| row.chars().count());
        let mut grid = Self::new(rows.len(), width)?;
        for (r, row) in rows.iter().enumerate() {
            let len = row.chars().count();
            if len != width {
                return Err(Error::RaggedRow {
                    row: r,
                    len,
                    expected: width,
                });
            }
            for (c, symbol) in row.chars().enumerate() {
                let blocked = match symbol {
                    '.' => false,
                    '@' | 'T' => true,
                    _ => return Err(Error::UnknownSymbol { row: r, col: c, symbol }),
                };
                // r < height and c < width, which `new` checked to fit `u16`.
                let cell = Cell::new(side(r)?, side(c)?);
                grid.set_blocked(cell, blocked)?;
            }
        }
        Ok(grid)
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        usize::from(self.height)
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        usize::from(self.width)
    }

    /// Number of cells, `height × width`.
    pub fn cell_count(&self) -> usize {
        self.height() * self.width()
    }

    /// Whether `cell` lies on the map.
    pub fn contains(&self, cell: Cell) -> bool {
        cell.row < self.height && cell.col < self.width
    }

    /// Row-major index of `cell`, or [`Error::CellOutOfMap`].
    pub fn index(&self, cell: Cell) -> Result<usize, Error> {
        if self.contains(cell) {
            Ok(usize::from(cell.row) * self.width() + usize::from(cell.col))
        } else {
            Err(Error::CellOutOfMap(cell))
        }
    }

    /// The cell with row-major index `index`, or `None` past the last cell.
    pub fn cell(&self, index: usize) -> Option<Cell> {
        if index >= self.cell_count() {
            return None;
        }
        // Both quotients are below 65 536 because index < cell_count ≤ MAX_CELLS.
        let row = u16::try_from(index / self.width()).ok()?;
        let col = u16::try_from(index % self.width()).ok()?;
        Some(Cell { row, col })
    }

    /// Marks `cell` as an obstacle (`true`) or free (`false`).
    pub fn set_blocked(&mut self, cell: Cell, blocked: bool) -> Result<(), Error> {
        let i = self.index(cell)?;
        let word = &mut self.blocked[i / 64];
        if blocked {
            *word |= 1 << (i % 64);
        } else {
            *word &= !(1 << (i % 64));
        }
        Ok(())
    }

    /// Whether `cell` is on the map and free.
    pub fn is_free(&self, cell: Cell) -> bool {
        match self.index(cell) {
            Ok(i) => self.blocked[i / 64] & (1 << (i % 64)) == 0,
            Err(_) => false,
        }
    }

    /// Whether the cell with row-major index `index` is free (false past the last cell).
    pub fn is_free_index(&self, index: usize) -> bool {
        index < self.cell_count() && self.blocked[index / 64] & (1 << (index % 64)) == 0
    }

    /// Where `action` leads from `cell`: `None` when it leaves the map. Obstacles are not
    /// checked; see [`Grid::is_free`].
    pub fn step(&self, cell: Cell, action: Action) -> Option<Cell> {
        action.apply(cell).filter(|c| self.contains(*c))
    }

    /// The free 4-neighbours of `cell`, in [`Action::MOVES`] order.
    pub fn free_neighbours(&self, cell: Cell) -> impl Iterator<Item = Cell> + '_ {
        Action::MOVES
            .into_iter()
            .filter_map(move |a| self.step(cell, a))
            .filter(|c| self.is_free(*c))
    }

    /// Number of obstacle cells.
    pub fn obstacle_count(&self) -> usize {
        self.blocked.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Number of free cells.
    pub fn free_count(&self) -> usize {
        self.cell_count() - self.obstacle_count()
    }
}

/// `len` as a `u16` side or coordinate, or [`Error::SideTooLong`].
fn side(len: usize) -> Result<u16, Error> {
    u16::try_from(len).map_err(|_| Error::SideTooLong {
        side: len,
        max: usize::from(u16::MAX),
    })
}
