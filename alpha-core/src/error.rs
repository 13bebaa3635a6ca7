//! The error of the world, map, observation and layer calls of `alpha-core`.
//!
//! Errors point one way: this module depends only on [`Cell`], and the layers above have their
//! own error types where a caller handles them differently: a weight blob that cannot be used
//! is a [`BlobError`](crate::network::blob::BlobError), a network configuration this build does
//! not support a [`ConfigError`](crate::network::config::ConfigError).

use crate::world::cell::Cell;

/// What a caller can get wrong when calling into the world, map, observation and layer code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// A grid was asked for with a zero side.
    EmptyGrid,
    /// `height × width` exceeds the grid's cell capacity.
    GridTooLarge {
        /// Requested cell count.
        cells: usize,
        /// Capacity of the grid type.
        capacity: usize,
    },
    /// A side longer than a cell coordinate can address (`u16`: 65 535 cells).
    SideTooLong {
        /// The side asked for.
        side: usize,
        /// The longest side.
        max: usize,
    },
    /// A row of a drawn map ([`Grid::from_rows`]) is longer or shorter than the first row.
    ///
    /// [`Grid::from_rows`]: crate::world::grid::Grid::from_rows
    RaggedRow {
        /// Index of the row, 0 at the top.
        row: usize,
        /// Its length in characters.
        len: usize,
        /// The length of the first row.
        expected: usize,
    },
    /// A drawn map ([`Grid::from_rows`]) holds a character other than `.`, `@` and `T`.
    ///
    /// [`Grid::from_rows`]: crate::world::grid::Grid::from_rows
    UnknownSymbol {
        /// Row of the character, 0 at the top.
        row: usize,
        /// Column of the character, counted in characters.
        col: usize,
        /// The character.
        symbol: char,
    },
    /// A cell lies outside the map.
    CellOutOfMap(Cell),
    /// A cell that must be free is an obstacle.
    CellBlocked(Cell),
    /// A caller buffer is shorter than required.
    BufferTooSmall {
        /// Length required.
        needed: usize,
        /// Length given.
        got: usize,
    },
    /// Slices that describe the same agents have different lengths.
    LengthMismatch {
        /// Number of agent positions.
        agents: usize,
        /// Length of the offending slice.
        got: usize,
    },
    /// More agents than the call supports.
    TooManyAgents {
        /// Agents given.
        agents: usize,
        /// Largest supported count.
        capacity: usize,
    },
    /// Two agents start the step on the same cell.
    DuplicatePosition {
        /// Index of the first agent on the cell.
        first: usize,
        /// Index of the second agent on the cell.
        second: usize,
    },
    /// A distance, or a value computed from distances or offsets (a static-graph feature), does
    /// not fit its integer type (only possible on a grid whose free cells form a path of 65 535
    /// or more steps, or, for an off-route degree, 32 768 or more; or for an offset on a grid
    /// taller or wider than 32 768 cells).
    DistanceOverflow,
    /// A fixed-capacity collection is full (for example more skeleton nodes than
    /// [`MAX_MAP_NODES`](crate::capacity::MAX_MAP_NODES)).
    CapacityExceeded {
        /// What overflowed.
        what: &'static str,
        /// Its capacity.
        capacity: usize,
    },
    /// A map's skeleton has more graph nodes than a [`MapGraph`](crate::MapGraph) holds.
    TooManyMapNodes {
        /// Nodes the map's skeleton has.
        nodes: usize,
        /// [`MAX_MAP_NODES`](crate::capacity::MAX_MAP_NODES).
        capacity: usize,
    },
    /// The source of a distance field cannot be reached from this cell by descending the field
    /// (the cell is cut off from it, or the field was not computed on this grid).
    Unreachable(Cell),
    /// A distance field given as some cell's field disagrees with the grid or the search from
    /// the agent at this cell (for example the field of another goal or another map): the
    /// source not at distance 0, a distance shorter than the Manhattan distance, or a cell the
    /// agent reaches marked unreachable.
    FieldMismatch(Cell),
    /// A slice or tensor has the wrong length for the shape it must hold.
    ShapeMismatch {
        /// What was checked.
        what: &'static str,
        /// Length the shape requires.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An int8 computation was asked of f32-only weights (quantize the blob first).
    NotQuantized(&'static str),
    /// Layer arguments, or a network, outside what the call supports (a zero width, a kernel
    /// larger than its input, a network that needs a [`FullLayerScratch`] called without one).
    ///
    /// [`FullLayerScratch`]: crate::network::nn::encoder::FullLayerScratch
    InvalidConfig(&'static str),
    /// A shortest-path horizon outside `1..=max`.
    HorizonOutOfRange {
        /// Horizon asked for.
        horizon: usize,
        /// Largest supported horizon.
        max: usize,
    },
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::EmptyGrid => write!(f, "grid has a zero side"),
            Error::GridTooLarge { cells, capacity } => {
                write!(f, "grid of {cells} cells exceeds the capacity of {capacity} cells")
            }
            Error::SideTooLong { side, max } => {
                write!(f, "a side of {side} cells exceeds the longest side, {max}")
            }
            Error::RaggedRow { row, len, expected } => {
                write!(f, "map row {row} has {len} cells where the first row has {expected}")
            }
            Error::UnknownSymbol { row, col, symbol } => write!(
                f,
                "map row {row}, col {col}: {symbol:?} is neither '.' (free) nor '@' or 'T' (obstacle)"
            ),
            Error::CellOutOfMap(c) => write!(f, "cell (row {}, col {}) is outside the map", c.row, c.col),
            Error::CellBlocked(c) => write!(f, "cell (row {}, col {}) is an obstacle", c.row, c.col),
            Error::BufferTooSmall { needed, got } => {
                write!(f, "buffer holds {got} entries, {needed} needed")
            }
            Error::LengthMismatch { agents, got } => {
                write!(f, "{agents} agents but a per-agent slice of length {got}")
            }
            Error::TooManyAgents { agents, capacity } => {
                write!(f, "{agents} agents exceed the capacity of {capacity}")
            }
            Error::DuplicatePosition { first, second } => {
                write!(f, "agents {first} and {second} occupy the same cell")
            }
            Error::DistanceOverflow => write!(f, "a distance or offset exceeds its integer range"),
            Error::CapacityExceeded { what, capacity } => {
                write!(f, "{what} exceed the capacity of {capacity}")
            }
            Error::TooManyMapNodes { nodes, capacity } => write!(
                f,
                "the map's skeleton has {nodes} graph nodes, more than the capacity ({capacity}, \
                 MAX_MAP_NODES) of the map graph that the observation and the learned policy use"
            ),
            Error::Unreachable(c) => write!(
                f,
                "the distance field's source cannot be reached from cell (row {}, col {})",
                c.row, c.col
            ),
            Error::FieldMismatch(c) => write!(
                f,
                "the distance field disagrees with the grid at cell (row {}, col {})",
                c.row, c.col
            ),
            Error::ShapeMismatch { what, expected, got } => {
                write!(f, "{what}: {got} values where the shape needs {expected}")
            }
            Error::NotQuantized(what) => write!(f, "{what} has f32 weights; int8 needs a quantized blob"),
            Error::InvalidConfig(why) => write!(f, "invalid layer arguments: {why}"),
            Error::HorizonOutOfRange { horizon, max } => {
                write!(f, "horizon {horizon} is outside 1..={max}")
            }
        }
    }
}

impl core::error::Error for Error {}
