//! The recorded stream of one robot: the map, the robot's settings and, step by step, what it
//! sensed and heard. A host simulation writes it (`alpha record-robot`), the firmware example
//! replays it through a [`Robot`](crate::Robot) on a microcontroller, and the cross-crate tests
//! replay it on the host, so that both decide on exactly the same inputs.
//!
//! # Format
//! A [postcard](https://docs.rs/postcard) encoding of one [`StreamHeader`] followed by
//! [`StreamHeader::steps`] encodings of [`StreamStep`], with nothing in between or after.
//! Postcard writes integers as varints, `f32` as 4 little-endian bytes, sequences as a varint
//! length then the items, and structs as their fields in declaration order.

use serde::{Deserialize, Serialize};

use crate::capacity::{FOV_SIZE, MAX_AGENTS, MAX_MAP_NODES};
use crate::error::Error;
use crate::nn::Precision;
use crate::observation::intent::Intent;
use crate::robot::{ActionChoice, Fallback, RobotConfig, Unstick};
use crate::shield::Ties;
use crate::world::grid::{Cell, Grid};

/// The first field of every stream: "ARS5" as a little-endian `u32`, so that a wrong file is
/// refused before anything else is read. Version 2 added the robot's patience, fallback and
/// confidence to the header, version 3 its unstick draws, version 4 their trigger without
/// progress ([`Unstick::stalled`]), version 5 its ties ([`RobotConfig::ties`]); an older stream
/// ("ARS1" to "ARS4") is refused by its magic.
pub const STREAM_MAGIC: u32 = u32::from_le_bytes(*b"ARS5");

/// Most agents one robot senses: the others inside its `FOV_SIZE × FOV_SIZE` field of view.
pub const MAX_SENSED: usize = FOV_SIZE * FOV_SIZE - 1;

/// Most intent records one robot receives in a step (its own is never among them).
pub const MAX_RECEIVED: usize = MAX_AGENTS - 1;

/// Bytes of the obstacle bitmap of the largest map a stream holds (64 × 64 cells, the
/// firmware's grid).
pub const MAX_MAP_BYTES: usize = 64 * 64 / 8;

/// Everything the robot knows before its first step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamHeader {
    /// [`STREAM_MAGIC`].
    pub magic: u32,
    /// Rows of the map.
    pub height: u16,
    /// Columns of the map.
    pub width: u16,
    /// The obstacles, one bit a cell in row-major order (bit `i % 8` of byte `i / 8` is cell
    /// `i`), 1 for an obstacle.
    pub obstacles: heapless::Vec<u8, MAX_MAP_BYTES>,
    /// The map's skeleton nodes (what [`MapGraph`](crate::MapGraph) gives the host).
    pub nodes: heapless::Vec<Cell, MAX_MAP_NODES>,
    /// The robot's id.
    pub id: u16,
    /// The robot's goal.
    pub goal: Cell,
    /// Cells of the shortest path its intent record summarises.
    pub horizon: u8,
    /// Whether its collision checker runs ([`RobotConfig::collision_checker`]).
    pub collision_checker: bool,
    /// [`RobotConfig::patience`].
    pub patience: u16,
    /// [`RobotConfig::fallback`].
    pub fallback: Fallback,
    /// [`RobotConfig::ties`].
    pub ties: Ties,
    /// [`RobotConfig::confidence`].
    pub confidence: f32,
    /// [`RobotConfig::unstick`].
    pub unstick: Unstick,
    /// Steps recorded after the header.
    pub steps: u32,
}

/// What the robot sensed and heard in one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamStep {
    /// The robot's cell.
    pub position: Cell,
    /// The (cell, goal) of every other agent in its field of view.
    pub sensed: heapless::Vec<(Cell, Cell), MAX_SENSED>,
    /// The intent records it received, in the order it received them.
    pub received: heapless::Vec<Intent, MAX_RECEIVED>,
}

/// Why a stream cannot be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StreamError {
    /// The first field is not [`STREAM_MAGIC`].
    Magic(u32),
    /// The bytes are not a postcard encoding of the expected record (truncated, or a capacity
    /// exceeded); `step` is `None` for the header.
    Decode {
        /// The step whose record failed, or `None` for the header.
        step: Option<u32>,
    },
    /// The header's map does not fit the grid type, or its bitmap is too short.
    Map(Error),
    /// Bytes are left after the last step.
    TrailingBytes(usize),
}

impl core::fmt::Display for StreamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StreamError::Magic(found) => write!(f, "not a robot stream (magic {found:#010x})"),
            StreamError::Decode { step: None } => write!(f, "the stream header cannot be decoded"),
            StreamError::Decode { step: Some(step) } => write!(f, "step {step} of the stream cannot be decoded"),
            StreamError::Map(e) => write!(f, "the stream's map cannot be built: {e:?}"),
            StreamError::TrailingBytes(n) => write!(f, "{n} bytes after the last step of the stream"),
        }
    }
}

impl StreamHeader {
    /// The header's map as a grid of `WORDS` 64-bit words.
    ///
    /// Errors: [`StreamError::Map`] for a map larger than the grid type or a bitmap shorter than
    /// the map.
    pub fn grid<const WORDS: usize>(&self) -> Result<Grid<WORDS>, StreamError> {
        let (height, width) = (usize::from(self.height), usize::from(self.width));
        let mut grid = Grid::new(height, width).map_err(StreamError::Map)?;
        let cells = height * width;
        if self.obstacles.len() * 8 < cells {
            return Err(StreamError::Map(Error::BufferTooSmall {
                needed: cells.div_ceil(8),
                got: self.obstacles.len(),
            }));
        }
        for index in 0..cells {
            let blocked = self
                .obstacles
                .get(index / 8)
                .is_some_and(|byte| byte >> (index % 8) & 1 == 1);
            if let Some(cell) = grid.cell(index) {
                grid.set_blocked(cell, blocked).map_err(StreamError::Map)?;
            }
        }
        Ok(grid)
    }

    /// The robot's settings for a greedy run at `precision`, as recorded.
    pub fn config(&self, precision: Precision) -> RobotConfig {
        RobotConfig {
            id: self.id,
            precision,
            choice: ActionChoice::Greedy,
            horizon: usize::from(self.horizon),
            collision_checker: self.collision_checker,
            patience: self.patience,
            fallback: self.fallback,
            ties: self.ties,
            confidence: self.confidence,
            unstick: self.unstick,
        }
    }
}

/// Reads a stream step by step, without copying it.
#[derive(Debug, Clone)]
pub struct StreamReader<'a> {
    rest: &'a [u8],
    next: u32,
    steps: u32,
}

/// Decodes the header of `bytes` and returns it with a reader of the steps that follow.
///
/// Errors: [`StreamError::Decode`] for a header that cannot be decoded, [`StreamError::Magic`]
/// for a wrong magic.
pub fn read_stream(bytes: &[u8]) -> Result<(StreamHeader, StreamReader<'_>), StreamError> {
    let (header, rest) =
        postcard::take_from_bytes::<StreamHeader>(bytes).map_err(|_| StreamError::Decode { step: None })?;
    if header.magic != STREAM_MAGIC {
        return Err(StreamError::Magic(header.magic));
    }
    let reader = StreamReader {
        rest,
        next: 0,
        steps: header.steps,
    };
    Ok((header, reader))
}

impl StreamReader<'_> {
    /// The next step, or `Ok(None)` after the last one.
    ///
    /// Errors: [`StreamError::Decode`] naming the step that cannot be decoded, and
    /// [`StreamError::TrailingBytes`] when bytes are left after the last step.
    pub fn next_step(&mut self) -> Result<Option<StreamStep>, StreamError> {
        if self.next == self.steps {
            return match self.rest.len() {
                0 => Ok(None),
                n => Err(StreamError::TrailingBytes(n)),
            };
        }
        let (step, rest) = postcard::take_from_bytes::<StreamStep>(self.rest)
            .map_err(|_| StreamError::Decode { step: Some(self.next) })?;
        self.rest = rest;
        self.next += 1;
        Ok(Some(step))
    }
}
