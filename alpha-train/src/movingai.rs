//! MovingAI benchmark files: `.map` obstacle maps and `.scen` scenarios
//! (<https://movingai.com/benchmarks/formats.html>).
//!
//! MovingAI writes `x` for the column and `y` for the row; [`Cell`] is `(row, col)`. Both file
//! kinds read and write back byte-identical for the benchmark files (`\n` line endings, optimal
//! lengths printed with 8 decimals). Reading also accepts `\r\n` line endings and a missing
//! final newline and a leading UTF-8 byte-order mark; writing always uses `\n`. Every error
//! names the file and, where it applies, the 1-based line; text quoted from the file is cut to
//! [`EXCERPT_CHARS`] characters, with invisible characters escaped.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use alpha_core::{Cell, HostGrid};
use thiserror::Error;

use crate::file::{self, FileError};
use crate::instance::{Instance, InstanceError};

/// Path recorded for maps and scenarios built in memory rather than read from a file.
pub const GENERATED: &str = "<generated>";

/// Number of `\t`-separated fields of a scenario line.
const SCEN_FIELDS: usize = 9;

/// Characters of a file's text quoted in an error at most; a longer text is cut.
pub const EXCERPT_CHARS: usize = 80;

/// The longest side of a [`HostGrid`]: its row and column numbers are `u16`.
pub const MAX_SIDE: usize = u16::MAX as usize;

/// The UTF-8 byte-order mark, skipped at the start of a file.
const BOM: char = '\u{feff}';

/// Everything that can be wrong with a MovingAI file, or with a request made of one.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FormatError {
    /// Reading or writing the file failed.
    #[error(transparent)]
    Io(#[from] FileError),
    /// The file is not UTF-8 text.
    #[error(
        "{}:{line}: invalid UTF-8 at byte {column} of the line (byte {offset} of the file)",
        path.display()
    )]
    InvalidUtf8 {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the first invalid byte.
        line: usize,
        /// The 1-based byte of that line.
        column: usize,
        /// The 0-based byte offset in the file.
        offset: usize,
    },
    /// The map file ends before a header line.
    #[error("{}:{line}: file ends before the `{expected}` header line", path.display())]
    TruncatedHeader {
        /// The file.
        path: PathBuf,
        /// The line where the header line should be.
        line: usize,
        /// The header line expected there.
        expected: &'static str,
    },
    /// A map header line is not the one expected.
    #[error("{}:{line}: expected `{expected}`, found {found}", path.display())]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// What the line should look like.
        expected: &'static str,
        /// What it holds (quoted, cut to [`EXCERPT_CHARS`], escaped).
        found: String,
    },
    /// A map row is longer or shorter than the header's width.
    #[error("{}:{line}: row has {found} characters, the header says width {width}", path.display())]
    RowWidth {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// Characters on the line.
        found: usize,
        /// The header's width.
        width: usize,
    },
    /// The map file ends before the header's number of rows.
    #[error("{}:{line}: file ends after {found} rows, the header says height {height}", path.display())]
    TooFewRows {
        /// The file.
        path: PathBuf,
        /// The line where the next row should be.
        line: usize,
        /// Rows found.
        found: usize,
        /// The header's height.
        height: usize,
    },
    /// The map file holds more rows than the header says.
    #[error("{}:{line}: row beyond the {height} rows of the header", path.display())]
    TooManyRows {
        /// The file.
        path: PathBuf,
        /// The first line past the last row.
        line: usize,
        /// The header's height.
        height: usize,
    },
    /// A map row holds a character that is no MovingAI tile.
    #[error("{}:{line}: column {column}: {tile:?} is not a MovingAI tile", path.display())]
    UnknownTile {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// The 1-based column (in characters).
        column: usize,
        /// The character.
        tile: char,
    },
    /// The map has a side longer than a [`HostGrid`] holds.
    #[error("{}: a {side} of {len} cells exceeds the grid's longest side of {max} cells", path.display())]
    SideTooLong {
        /// The file.
        path: PathBuf,
        /// `height` or `width`.
        side: &'static str,
        /// The side's length.
        len: usize,
        /// The longest side a grid holds.
        max: usize,
    },
    /// The map has more cells than a [`HostGrid`] holds.
    #[error("{}: map of {height}x{width} cells exceeds the grid's {capacity} cells", path.display())]
    MapTooLarge {
        /// The file.
        path: PathBuf,
        /// Rows of the map.
        height: usize,
        /// Columns of the map.
        width: usize,
        /// Cell capacity of the grid.
        capacity: usize,
    },
    /// The first line of a scenario is not `version 1`.
    #[error("{}:{line}: expected `version 1`, found {found}", path.display())]
    BadVersion {
        /// The file.
        path: PathBuf,
        /// The line (always 1).
        line: usize,
        /// What the line holds (quoted, cut to [`EXCERPT_CHARS`], escaped).
        found: String,
    },
    /// A scenario line does not have 9 tab-separated fields.
    #[error("{}:{line}: {found} tab-separated fields, expected {SCEN_FIELDS}", path.display())]
    FieldCount {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// Fields found.
        found: usize,
    },
    /// A numeric field of a scenario line does not parse (or is a negative or non-finite length).
    #[error("{}:{line}:{column}: {field} {found} is not a valid number", path.display())]
    BadNumber {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// The 1-based column (in characters) where the field starts.
        column: usize,
        /// Name of the field, as in the MovingAI documentation (`start-x`, `optimal-length`, …).
        field: &'static str,
        /// The field's text (quoted, cut to [`EXCERPT_CHARS`], escaped).
        found: String,
    },
    /// A scenario line names a map of another size than the map it is checked against.
    #[error(
        "{}:{line}: agent {agent}: the scen names a {scen_width}x{scen_height} map, the map is {width}x{height} (width x height)",
        path.display()
    )]
    MapSizeMismatch {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// The agent (0-based entry index).
        agent: usize,
        /// Map width written in the scenario.
        scen_width: usize,
        /// Map height written in the scenario.
        scen_height: usize,
        /// Width of the map.
        width: usize,
        /// Height of the map.
        height: usize,
    },
    /// A start or goal lies off the map.
    #[error(
        "{}:{line}: agent {agent}: {which} (x {x}, y {y}) is off the {width}x{height} map",
        path.display()
    )]
    CellOffMap {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// The agent (0-based entry index).
        agent: usize,
        /// `start` or `goal`.
        which: &'static str,
        /// Column.
        x: u32,
        /// Row.
        y: u32,
        /// Width of the map.
        width: usize,
        /// Height of the map.
        height: usize,
    },
    /// A start or goal lies on an obstacle.
    #[error("{}:{line}: agent {agent}: {which} (x {x}, y {y}) is an obstacle", path.display())]
    CellBlocked {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// The agent (0-based entry index).
        agent: usize,
        /// `start` or `goal`.
        which: &'static str,
        /// Column.
        x: u16,
        /// Row.
        y: u16,
    },
    /// More agents were asked of a scenario than it holds.
    #[error("{}: scen holds {held} agents, {asked} asked", path.display())]
    TooManyAgents {
        /// The file.
        path: PathBuf,
        /// Agents in the scenario.
        held: usize,
        /// Agents asked.
        asked: usize,
    },
    /// Two chosen agents share a start or a goal.
    #[error("{}:{line}: agent {agent}: {which} (x {x}, y {y}) is also agent {other}'s {which}", path.display())]
    DuplicateCell {
        /// The file.
        path: PathBuf,
        /// The line of the later agent.
        line: usize,
        /// The later agent.
        agent: usize,
        /// The earlier agent on the same cell.
        other: usize,
        /// `start` or `goal`.
        which: &'static str,
        /// Column.
        x: u16,
        /// Row.
        y: u16,
    },
    /// [`Scenario::from_instance`] was given another number of optimal lengths than agents.
    #[error("{}: {agents} agents but {lengths} optimal lengths", path.display())]
    LengthMismatch {
        /// The file ([`GENERATED`]).
        path: PathBuf,
        /// Agents of the instance.
        agents: usize,
        /// Number of optimal lengths.
        lengths: usize,
    },
    /// The chosen entries do not make an instance on the map (see [`InstanceError`]).
    #[error("{}:{line}: not a valid instance", path.display())]
    Instance {
        /// The file.
        path: PathBuf,
        /// The line of the agent concerned.
        line: usize,
        /// Why.
        source: InstanceError,
    },
}

/// Whether a MovingAI tile character can be walked on (`.`, `G`, `S`).
fn tile_passable(tile: u8) -> bool {
    matches!(tile, b'.' | b'G' | b'S')
}

/// Whether `tile` is one of the MovingAI tile characters.
fn tile_known(tile: char) -> bool {
    matches!(tile, '.' | 'G' | 'S' | '@' | 'O' | 'T' | 'W')
}

/// Reads `path` to a string; the error names the file, and for text that is not UTF-8 the
/// line and byte of the first invalid byte.
fn read_text(path: &Path) -> Result<String, FormatError> {
    let bytes = file::read(path)?;
    String::from_utf8(bytes).map_err(|error| {
        let offset = error.utf8_error().valid_up_to();
        let before = &error.as_bytes()[..offset];
        let line_start = before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        FormatError::InvalidUtf8 {
            path: path.to_path_buf(),
            line: 1 + before.iter().filter(|&&b| b == b'\n').count(),
            column: 1 + offset - line_start,
            offset,
        }
    })
}

/// `text` quoted for an error, in backticks: at most [`EXCERPT_CHARS`] characters, each
/// escaped as `{:?}` escapes it (so a byte-order mark or a tab shows); a longer text is cut
/// with `…` and its length follows.
fn excerpt(text: &str) -> String {
    let shown: String = text.chars().take(EXCERPT_CHARS).flat_map(char::escape_debug).collect();
    let len = text.chars().count();
    if len > EXCERPT_CHARS {
        format!("`{shown}…` ({len} characters)")
    } else {
        format!("`{shown}`")
    }
}

/// The lines of `text` without a leading byte-order mark, without `\r\n`/`\n` endings and
/// without trailing empty lines.
fn content_lines(text: &str) -> Vec<&str> {
    let mut lines: Vec<&str> = text.strip_prefix(BOM).unwrap_or(text).lines().collect();
    while lines.last().is_some_and(|l| l.is_empty()) {
        lines.pop();
    }
    lines
}

/// A MovingAI `.map`: a `height × width` array of tile characters, kept as written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MovingAiMap {
    path: PathBuf,
    height: usize,
    width: usize,
    tiles: Vec<u8>,
}

impl MovingAiMap {
    /// Parses the text of a map file; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, FormatError> {
        let lines = content_lines(text);
        let header = |i: usize, expected: &'static str| {
            lines.get(i).copied().ok_or_else(|| FormatError::TruncatedHeader {
                path: path.to_path_buf(),
                line: i + 1,
                expected,
            })
        };
        let bad = |i: usize, expected: &'static str, found: &str| FormatError::BadHeader {
            path: path.to_path_buf(),
            line: i + 1,
            expected,
            found: excerpt(found),
        };
        let number = |i: usize, key: &str, expected: &'static str| {
            let line = header(i, expected)?;
            match line.split_whitespace().collect::<Vec<_>>()[..] {
                [k, n] if k == key => n.parse::<usize>().ok().filter(|&n| n > 0),
                _ => None,
            }
            .ok_or_else(|| bad(i, expected, line))
        };

        let kind = header(0, "type octile")?;
        if kind.split_whitespace().ne(["type", "octile"]) {
            return Err(bad(0, "type octile", kind));
        }
        let height = number(1, "height", "height N")?;
        let width = number(2, "width", "width N")?;
        let map = header(3, "map")?;
        if map.trim() != "map" {
            return Err(bad(3, "map", map));
        }

        let rows = &lines[4..];
        let mut tiles = Vec::new();
        for (i, row) in rows.iter().enumerate() {
            let line = 5 + i;
            if i >= height {
                return Err(FormatError::TooManyRows {
                    path: path.to_path_buf(),
                    line,
                    height,
                });
            }
            let found = row.chars().count();
            if found != width {
                return Err(FormatError::RowWidth {
                    path: path.to_path_buf(),
                    line,
                    found,
                    width,
                });
            }
            if let Some((column, tile)) = row.chars().enumerate().find(|&(_, c)| !tile_known(c)) {
                return Err(FormatError::UnknownTile {
                    path: path.to_path_buf(),
                    line,
                    column: column + 1,
                    tile,
                });
            }
            tiles.extend_from_slice(row.as_bytes());
        }
        if rows.len() < height {
            return Err(FormatError::TooFewRows {
                path: path.to_path_buf(),
                line: 5 + rows.len(),
                found: rows.len(),
                height,
            });
        }
        Ok(MovingAiMap {
            path: path.to_path_buf(),
            height,
            width,
            tiles,
        })
    }

    /// Reads and parses the map file at `path`.
    pub fn read(path: &Path) -> Result<Self, FormatError> {
        Self::parse(&read_text(path)?, path)
    }

    /// The map as file text: the header, then one `\n`-terminated line per row.
    pub fn to_text(&self) -> String {
        let mut text = format!("type octile\nheight {}\nwidth {}\nmap\n", self.height, self.width);
        for row in self.tiles.chunks(self.width.max(1)) {
            text.extend(row.iter().map(|&t| char::from(t)));
            text.push('\n');
        }
        text
    }

    /// Writes the map to `path` atomically (temporary file in the same folder, then rename).
    pub fn write(&self, path: &Path) -> Result<(), FormatError> {
        Ok(file::write(path, self.to_text().as_bytes())?)
    }

    /// The obstacle grid: `.`, `G` and `S` free, every other tile blocked.
    /// [`FormatError::SideTooLong`] when a side exceeds [`MAX_SIDE`] cells,
    /// [`FormatError::MapTooLarge`] when the map exceeds [`HostGrid::CAPACITY`] cells.
    pub fn grid(&self) -> Result<HostGrid, FormatError> {
        for (side, len) in [("height", self.height), ("width", self.width)] {
            if len > MAX_SIDE {
                return Err(FormatError::SideTooLong {
                    path: self.path.clone(),
                    side,
                    len,
                    max: MAX_SIDE,
                });
            }
        }
        let too_large = || FormatError::MapTooLarge {
            path: self.path.clone(),
            height: self.height,
            width: self.width,
            capacity: HostGrid::CAPACITY,
        };
        let mut grid = HostGrid::new(self.height, self.width).map_err(|_| too_large())?;
        for (i, &tile) in self.tiles.iter().enumerate() {
            if !tile_passable(tile) {
                let cell = grid.cell(i).ok_or_else(too_large)?;
                grid.set_blocked(cell, true).map_err(|_| too_large())?;
            }
        }
        Ok(grid)
    }

    /// The map of `grid`: `.` for free cells, `@` for obstacles. Its path is [`GENERATED`].
    pub fn from_grid(grid: &HostGrid) -> Self {
        let tiles = (0..grid.cell_count())
            .map(|i| if grid.is_free_index(i) { b'.' } else { b'@' })
            .collect();
        MovingAiMap {
            path: PathBuf::from(GENERATED),
            height: grid.height(),
            width: grid.width(),
            tiles,
        }
    }

    /// The file the map was read from ([`GENERATED`] for [`MovingAiMap::from_grid`]).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The rows as strings of tile characters, row 0 first.
    pub fn rows(&self) -> Vec<String> {
        self.tiles
            .chunks(self.width.max(1))
            .map(|row| row.iter().map(|&t| char::from(t)).collect())
            .collect()
    }

    /// The tile character at `(row, col)`, `None` off the map.
    pub fn tile(&self, row: usize, col: usize) -> Option<u8> {
        if row < self.height && col < self.width {
            self.tiles.get(row * self.width + col).copied()
        } else {
            None
        }
    }

    /// Whether `(row, col)` is on the map and passable (`.`, `G` or `S`).
    pub fn is_passable(&self, row: usize, col: usize) -> bool {
        self.tile(row, col).is_some_and(tile_passable)
    }
}

/// One line of a `.scen` file: one agent's start and goal.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenEntry {
    /// Bucket: `floor(optimal_length / 4)` in the MovingAI files.
    pub bucket: u32,
    /// File name of the map, e.g. `room-32-32-4.map`.
    pub map: String,
    /// Width of the map.
    pub map_width: u32,
    /// Height of the map.
    pub map_height: u32,
    /// Start cell (file `x` = col, `y` = row).
    pub start: Cell,
    /// Goal cell.
    pub goal: Cell,
    /// Length of an optimal single-agent path (octile, in the MovingAI files).
    pub optimal_length: f64,
}

impl ScenEntry {
    /// The entry as a file line, without the newline.
    fn to_line(&self) -> String {
        format!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{:.8}",
            self.bucket,
            self.map,
            self.map_width,
            self.map_height,
            self.start.col,
            self.start.row,
            self.goal.col,
            self.goal.row,
            self.optimal_length
        )
    }
}

/// A MovingAI `.scen` file: one [`ScenEntry`] per agent, in file order (agent `i` on line `i + 2`).
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The file the scenario was read from, named in errors ([`GENERATED`] for
    /// [`Scenario::from_instance`]).
    pub path: PathBuf,
    /// The agents.
    pub entries: Vec<ScenEntry>,
}

/// Line number of agent `agent` in a scenario file.
fn scen_line(agent: usize) -> usize {
    agent + 2
}

impl Scenario {
    /// Parses the text of a scenario file; `path` names the file in errors. Starts and goals
    /// must lie on the map size each line gives.
    pub fn parse(text: &str, path: &Path) -> Result<Self, FormatError> {
        let lines = content_lines(text);
        let version = lines.first().copied().unwrap_or("");
        if !matches!(version.trim(), "version 1" | "version 1.0") {
            return Err(FormatError::BadVersion {
                path: path.to_path_buf(),
                line: 1,
                found: excerpt(version),
            });
        }
        let entries = lines[1..]
            .iter()
            .enumerate()
            .map(|(agent, text)| parse_entry(text, path, agent))
            .collect::<Result<_, _>>()?;
        Ok(Scenario {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// Reads and parses the scenario file at `path`.
    pub fn read(path: &Path) -> Result<Self, FormatError> {
        Self::parse(&read_text(path)?, path)
    }

    /// The scenario as file text: `version 1`, then one `\n`-terminated line per agent.
    pub fn to_text(&self) -> String {
        let mut text = String::from("version 1\n");
        for entry in &self.entries {
            text.push_str(&entry.to_line());
            text.push('\n');
        }
        text
    }

    /// Writes the scenario to `path` atomically (temporary file in the same folder, then rename).
    pub fn write(&self, path: &Path) -> Result<(), FormatError> {
        Ok(file::write(path, self.to_text().as_bytes())?)
    }

    /// Checks every entry against `grid`: the map size matches and each start and goal is on
    /// the map and free.
    pub fn validate(&self, grid: &HostGrid) -> Result<(), FormatError> {
        for (agent, entry) in self.entries.iter().enumerate() {
            let line = scen_line(agent);
            let (scen_width, scen_height) = (entry.map_width as usize, entry.map_height as usize);
            if (scen_width, scen_height) != (grid.width(), grid.height()) {
                return Err(FormatError::MapSizeMismatch {
                    path: self.path.clone(),
                    line,
                    agent,
                    scen_width,
                    scen_height,
                    width: grid.width(),
                    height: grid.height(),
                });
            }
            for (which, cell) in [("start", entry.start), ("goal", entry.goal)] {
                if !grid.contains(cell) {
                    return Err(FormatError::CellOffMap {
                        path: self.path.clone(),
                        line,
                        agent,
                        which,
                        x: cell.col.into(),
                        y: cell.row.into(),
                        width: grid.width(),
                        height: grid.height(),
                    });
                }
                if !grid.is_free(cell) {
                    return Err(FormatError::CellBlocked {
                        path: self.path.clone(),
                        line,
                        agent,
                        which,
                        x: cell.col,
                        y: cell.row,
                    });
                }
            }
        }
        Ok(())
    }

    /// The instance of the first `agents` entries on `grid` ([`Instance::new`]). Errors when the
    /// scenario holds fewer entries, or when the chosen entries do not make an instance (a cell
    /// off the map or blocked, two starts or two goals on one cell, a goal that cannot be
    /// reached), naming the line.
    pub fn instance(&self, grid: &HostGrid, agents: usize) -> Result<Instance, FormatError> {
        let chosen = self.entries.get(..agents).ok_or_else(|| FormatError::TooManyAgents {
            path: self.path.clone(),
            held: self.entries.len(),
            asked: agents,
        })?;
        let starts: Vec<Cell> = chosen.iter().map(|e| e.start).collect();
        let goals: Vec<Cell> = chosen.iter().map(|e| e.goal).collect();
        Instance::new(grid, starts, goals).map_err(|error| self.instance_error(grid, error))
    }

    /// `error` of [`Instance::new`] as the [`FormatError`] of the line it is about.
    fn instance_error(&self, grid: &HostGrid, error: InstanceError) -> FormatError {
        let path = self.path.clone();
        match error {
            InstanceError::OffMap { agent, which, cell, .. } => FormatError::CellOffMap {
                path,
                line: scen_line(agent),
                agent,
                which,
                x: cell.col.into(),
                y: cell.row.into(),
                width: grid.width(),
                height: grid.height(),
            },
            InstanceError::Blocked { agent, which, cell } => FormatError::CellBlocked {
                path,
                line: scen_line(agent),
                agent,
                which,
                x: cell.col,
                y: cell.row,
            },
            InstanceError::Duplicate {
                which,
                first,
                second,
                cell,
            } => FormatError::DuplicateCell {
                path,
                line: scen_line(second),
                agent: second,
                other: first,
                which,
                x: cell.col,
                y: cell.row,
            },
            InstanceError::Unreachable { agent, .. } => FormatError::Instance {
                path,
                line: scen_line(agent),
                source: error,
            },
            // Not a single line's fault (not reached: starts and goals come in pairs).
            InstanceError::CountMismatch { .. } => FormatError::Instance {
                path,
                line: scen_line(0),
                source: error,
            },
        }
    }

    /// A scenario for `instance` on `grid`, whose map file is named `map_name`; agent `i` gets
    /// `optimal_lengths[i]` and the bucket `floor(optimal_lengths[i] / 4)`, as MovingAI does.
    /// The result is checked with [`Scenario::validate`] and [`Scenario::instance`]; its path is
    /// [`GENERATED`]. `map_name` must not hold tabs or newlines.
    pub fn from_instance(
        instance: &Instance,
        map_name: &str,
        grid: &HostGrid,
        optimal_lengths: &[f64],
    ) -> Result<Self, FormatError> {
        let path = PathBuf::from(GENERATED);
        let agents = instance.agents();
        if optimal_lengths.len() != agents {
            return Err(FormatError::LengthMismatch {
                path,
                agents,
                lengths: optimal_lengths.len(),
            });
        }
        let map_width = u32::try_from(grid.width()).unwrap_or(u32::MAX);
        let map_height = u32::try_from(grid.height()).unwrap_or(u32::MAX);
        let mut entries = Vec::with_capacity(agents);
        for (agent, ((&start, &goal), &optimal_length)) in instance
            .starts()
            .iter()
            .zip(instance.goals())
            .zip(optimal_lengths)
            .enumerate()
        {
            let entry = ScenEntry {
                // Saturating float-to-int conversion; lengths are far below u32::MAX.
                bucket: (optimal_length / 4.0).floor() as u32,
                map: map_name.to_owned(),
                map_width,
                map_height,
                start,
                goal,
                optimal_length,
            };
            if !(optimal_length.is_finite() && optimal_length >= 0.0) {
                let text = entry.to_line();
                let field = split_fields(&text)[SCEN_FIELDS - 1];
                return Err(bad_number(&path, scen_line(agent), "optimal-length", field));
            }
            entries.push(entry);
        }
        let scenario = Scenario { path, entries };
        scenario.validate(grid)?;
        scenario.instance(grid, agents)?;
        Ok(scenario)
    }
}

/// One `\t`-separated field of a scenario line.
#[derive(Debug, Clone, Copy)]
struct Field<'a> {
    /// The field's text.
    text: &'a str,
    /// The 1-based column (in characters) where it starts.
    column: usize,
}

/// The `\t`-separated fields of a scenario line, with their columns.
fn split_fields(text: &str) -> Vec<Field<'_>> {
    let mut column = 1;
    text.split('\t')
        .map(|text| {
            let field = Field { text, column };
            column += text.chars().count() + 1;
            field
        })
        .collect()
}

/// [`FormatError::BadNumber`] for `field`, named `name`, of line `line`.
fn bad_number(path: &Path, line: usize, name: &'static str, field: Field<'_>) -> FormatError {
    FormatError::BadNumber {
        path: path.to_path_buf(),
        line,
        column: field.column,
        field: name,
        found: excerpt(field.text),
    }
}

/// Parses `field`, named `name`, of line `line`.
fn number<T: FromStr>(path: &Path, line: usize, name: &'static str, field: Field<'_>) -> Result<T, FormatError> {
    field.text.parse().map_err(|_| bad_number(path, line, name, field))
}

/// Parses the scenario line of agent `agent`.
fn parse_entry(text: &str, path: &Path, agent: usize) -> Result<ScenEntry, FormatError> {
    let line = scen_line(agent);
    let fields = split_fields(text);
    let [bucket, map, width, height, sx, sy, gx, gy, length] = fields[..] else {
        return Err(FormatError::FieldCount {
            path: path.to_path_buf(),
            line,
            found: fields.len(),
        });
    };
    let bucket = number(path, line, "bucket", bucket)?;
    let map_width: u32 = number(path, line, "map-width", width)?;
    let map_height: u32 = number(path, line, "map-height", height)?;
    let cell = |which: &'static str, x: Field<'_>, y: Field<'_>| -> Result<Cell, FormatError> {
        let (x_field, y_field) = if which == "start" {
            ("start-x", "start-y")
        } else {
            ("goal-x", "goal-y")
        };
        let x: u32 = number(path, line, x_field, x)?;
        let y: u32 = number(path, line, y_field, y)?;
        match (u16::try_from(y), u16::try_from(x)) {
            (Ok(row), Ok(col)) if x < map_width && y < map_height => Ok(Cell::new(row, col)),
            _ => Err(FormatError::CellOffMap {
                path: path.to_path_buf(),
                line,
                agent,
                which,
                x,
                y,
                width: map_width as usize,
                height: map_height as usize,
            }),
        }
    };
    let start = cell("start", sx, sy)?;
    let goal = cell("goal", gx, gy)?;
    let optimal_length: f64 = number(path, line, "optimal-length", length)?;
    if !(optimal_length.is_finite() && optimal_length >= 0.0) {
        return Err(bad_number(path, line, "optimal-length", length));
    }
    Ok(ScenEntry {
        bucket,
        map: map.text.to_owned(),
        map_width,
        map_height,
        start,
        goal,
        optimal_length,
    })
}
