//! Pictures of maps and episodes: PNG and SVG maps with overlays, GIF and SVG animations.
//!
//! Nothing here depends on the simulator: a map picture is built from a [`HostGrid`] (a
//! [`Picture`], with optional marked cells and node circles on top), an episode from a
//! [`Trajectory`] (the map, each agent's goal and each agent's cell at every step).
//!
//! # Geometry
//! Cell `(row, col)` covers the pixels `col × cell_px .. (col + 1) × cell_px` horizontally and
//! `row × cell_px .. (row + 1) × cell_px` vertically, so a picture is exactly
//! `width × cell_px` by `height × cell_px` pixels. When cells are at least [`GRID_LINE_MIN_PX`]
//! pixels wide, the top pixel row and left pixel column of each free cell are a grid line.
//!
//! # Files
//! Every file is encoded in memory, written to a temporary file next to its destination and
//! renamed over it, so a failed write leaves no half-written picture behind.

mod raster;
mod svg;

use std::path::{Path, PathBuf};

use alpha_core::{Cell, HostGrid};

use crate::file::{self, FileError};

/// Colour of free cells.
pub const FREE_COLOUR: Rgb = Rgb::new(0xff, 0xff, 0xff);
/// Colour of obstacle cells.
pub const OBSTACLE_COLOUR: Rgb = Rgb::new(0x3a, 0x3a, 0x40);
/// Colour of the grid lines between free cells.
pub const GRID_LINE_COLOUR: Rgb = Rgb::new(0xd8, 0xd8, 0xdc);
/// Colour of outlines: node circles and the ring of an agent standing on its goal.
pub const OUTLINE_COLOUR: Rgb = Rgb::new(0x20, 0x20, 0x20);

/// Smallest cell size, in pixels, that gets grid lines.
pub const GRID_LINE_MIN_PX: u32 = 6;

/// Largest side of a picture, in pixels.
pub const MAX_SIDE_PX: u32 = 16_384;

/// Agent colours, cycled by agent index (the "tab10" palette without its grey).
pub const AGENT_PALETTE: [Rgb; 9] = [
    Rgb::new(0x1f, 0x77, 0xb4),
    Rgb::new(0xff, 0x7f, 0x0e),
    Rgb::new(0x2c, 0xa0, 0x2c),
    Rgb::new(0xd6, 0x27, 0x28),
    Rgb::new(0x94, 0x67, 0xbd),
    Rgb::new(0x8c, 0x56, 0x4b),
    Rgb::new(0xe3, 0x77, 0xc2),
    Rgb::new(0xbc, 0xbd, 0x22),
    Rgb::new(0x17, 0xbe, 0xcf),
];

/// The colour of agent `i`: [`AGENT_PALETTE`], cycled.
pub fn agent_colour(i: usize) -> Rgb {
    AGENT_PALETTE[i % AGENT_PALETTE.len()]
}

/// An opaque 8-bit RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb {
    /// Red.
    pub r: u8,
    /// Green.
    pub g: u8,
    /// Blue.
    pub b: u8,
}

impl Rgb {
    /// The colour `(r, g, b)`.
    pub const fn new(r: u8, g: u8, b: u8) -> Self {
        Rgb { r, g, b }
    }

    /// `self` painted with opacity `alpha` (0 … 1) over `background`.
    pub fn over(self, background: Rgb, alpha: f32) -> Rgb {
        let mix = |f: u8, b: u8| (f32::from(f) * alpha + f32::from(b) * (1.0 - alpha)).round() as u8;
        Rgb::new(
            mix(self.r, background.r),
            mix(self.g, background.g),
            mix(self.b, background.b),
        )
    }

    /// `#rrggbb`.
    fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.r, self.g, self.b)
    }
}

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The output extension names no supported format.
    #[error("{path}: unsupported picture format; supported extensions: {supported}")]
    UnsupportedFormat {
        /// The requested output.
        path: PathBuf,
        /// The supported extensions, e.g. `.gif, .svg, .png`.
        supported: &'static str,
    },
    /// The picture would be larger than [`MAX_SIDE_PX`] (or the GIF limit) on a side.
    #[error("{path}: a {width} × {height} px picture is too large (at most {max} px a side)")]
    TooLarge {
        /// The requested output.
        path: PathBuf,
        /// Width in pixels.
        width: u64,
        /// Height in pixels.
        height: u64,
        /// Largest allowed side.
        max: u32,
    },
    /// The input cannot be drawn: zero cell size, or a trajectory inconsistent with its map.
    #[error("{path}: {reason}")]
    Invalid {
        /// The requested output.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Writing the file failed.
    #[error(transparent)]
    Io(#[from] FileError),
    /// The PNG encoder failed.
    #[error("cannot encode PNG {path}")]
    Png {
        /// The requested output.
        path: PathBuf,
        /// The underlying error.
        source: png::EncodingError,
    },
    /// The GIF encoder failed.
    #[error("cannot encode GIF {path}")]
    Gif {
        /// The requested output.
        path: PathBuf,
        /// The underlying error.
        source: gif::EncodingError,
    },
}

/// Cell size giving a picture whose longer side is about 800 px (at least 1 px a cell).
pub fn auto_cell_px(grid: &HostGrid) -> u32 {
    let side = grid.width().max(grid.height()).max(1);
    u32::try_from(800 / side).unwrap_or(1).clamp(1, 200)
}

/// A map picture: the grid, then marked cells, then node circles on top.
///
/// ```no_run
/// # use alpha_core::{Cell, HostGrid};
/// # use alpha_train::render::{Picture, Rgb};
/// # fn f(grid: &HostGrid, skeleton: &[Cell]) -> Result<(), alpha_train::render::RenderError> {
/// Picture::new(grid)
///     .marks(skeleton.iter().copied(), Rgb::new(0x9e, 0xc5, 0xfe))
///     .node(Cell::new(3, 4), Rgb::new(0xd6, 0x27, 0x28))
///     .write(std::path::Path::new("/tmp/map.png"))
/// # }
/// ```
#[derive(Debug, Clone)]
pub struct Picture<'a> {
    grid: &'a HostGrid,
    cell_px: u32,
    marks: Vec<(Cell, Rgb)>,
    nodes: Vec<(Cell, Rgb)>,
}

impl<'a> Picture<'a> {
    /// A picture of `grid` with [`auto_cell_px`] pixels a cell and no overlay.
    pub fn new(grid: &'a HostGrid) -> Self {
        Picture {
            grid,
            cell_px: auto_cell_px(grid),
            marks: Vec::new(),
            nodes: Vec::new(),
        }
    }

    /// Uses `cell_px` pixels a cell (must be positive).
    pub fn with_cell_px(mut self, cell_px: u32) -> Self {
        self.cell_px = cell_px;
        self
    }

    /// Fills `cell` with `colour` (drawn in call order; cells off the map are ignored).
    pub fn mark(&mut self, cell: Cell, colour: Rgb) -> &mut Self {
        self.marks.push((cell, colour));
        self
    }

    /// Fills every cell of `cells` with `colour`.
    pub fn marks(&mut self, cells: impl IntoIterator<Item = Cell>, colour: Rgb) -> &mut Self {
        self.marks.extend(cells.into_iter().map(|c| (c, colour)));
        self
    }

    /// Draws a filled, outlined circle of `colour` on `cell`, above all marks (cells off the
    /// map are ignored).
    pub fn node(&mut self, cell: Cell, colour: Rgb) -> &mut Self {
        self.nodes.push((cell, colour));
        self
    }

    /// Size of the picture in pixels, `(width, height)`.
    pub fn size_px(&self) -> (u64, u64) {
        size_px(self.grid, self.cell_px)
    }

    /// Writes the picture as PNG or SVG, chosen by the extension of `path`.
    pub fn write(&self, path: &Path) -> Result<(), RenderError> {
        match Format::of(path) {
            Some(Format::Png) => self.write_png(path),
            Some(Format::Svg) => self.write_svg(path),
            _ => Err(RenderError::UnsupportedFormat {
                path: path.to_path_buf(),
                supported: ".png, .svg",
            }),
        }
    }

    /// Writes the picture as an RGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), RenderError> {
        check_size(self.grid, self.cell_px, MAX_SIDE_PX, path)?;
        let canvas = raster::draw_picture(self);
        let bytes = raster::encode_png(&canvas, path)?;
        Ok(file::write(path, &bytes)?)
    }

    /// Writes the picture as SVG (one unit per cell, `cell_px` pixels per unit).
    pub fn write_svg(&self, path: &Path) -> Result<(), RenderError> {
        check_size(self.grid, self.cell_px, MAX_SIDE_PX, path)?;
        Ok(file::write(path, svg::picture(self).as_bytes())?)
    }
}

/// Writes `grid` as a PNG of `cell_px` pixels a cell.
pub fn map_png(grid: &HostGrid, cell_px: u32, path: &Path) -> Result<(), RenderError> {
    Picture::new(grid).with_cell_px(cell_px).write_png(path)
}

/// Writes `grid` as an SVG of `cell_px` pixels a cell.
pub fn map_svg(grid: &HostGrid, cell_px: u32, path: &Path) -> Result<(), RenderError> {
    Picture::new(grid).with_cell_px(cell_px).write_svg(path)
}

/// One episode: `states[t][i]` is agent `i`'s cell at step `t`, `t = 0` being the start.
#[derive(Debug, Clone, Copy)]
pub struct Trajectory<'a> {
    /// The map.
    pub grid: &'a HostGrid,
    /// Goal of each agent.
    pub goals: &'a [Cell],
    /// Every agent's cell at every step; each entry has one cell per goal.
    pub states: &'a [Vec<Cell>],
}

/// How an episode is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AnimationOptions {
    /// Pixels a cell; `None` for [`auto_cell_px`].
    pub cell_px: Option<u32>,
    /// How long each step is shown, in milliseconds (GIF rounds to 10 ms).
    pub frame_delay_ms: u32,
    /// How many past cells of each agent are drawn as a fading trail.
    pub trail: usize,
}

impl Default for AnimationOptions {
    /// Automatic cell size, 250 ms a step, a trail of 8 cells.
    fn default() -> Self {
        AnimationOptions {
            cell_px: None,
            frame_delay_ms: 250,
            trail: 8,
        }
    }
}

impl Trajectory<'_> {
    /// Writes the episode by the extension of `path`: `.gif` an animated GIF, `.svg` an
    /// animated SVG, `.png` the last step as a still picture.
    pub fn write(&self, path: &Path, options: &AnimationOptions) -> Result<(), RenderError> {
        match Format::of(path) {
            Some(Format::Gif) => self.write_gif(path, options),
            Some(Format::Svg) => self.write_svg(path, options),
            Some(Format::Png) => self.write_png(path, options),
            None => Err(RenderError::UnsupportedFormat {
                path: path.to_path_buf(),
                supported: ".gif, .svg, .png",
            }),
        }
    }

    /// Writes an animated GIF that shows each step for `frame_delay_ms`, looping forever.
    ///
    /// Steps that look alike share one frame, and each frame after the first holds only the
    /// rectangle that changed, drawn over the frame before it.
    pub fn write_gif(&self, path: &Path, options: &AnimationOptions) -> Result<(), RenderError> {
        let cell_px = self.check(path, options, u32::from(u16::MAX).min(MAX_SIDE_PX))?;
        let bytes = raster::encode_gif(self, cell_px, options, path)?;
        Ok(file::write(path, &bytes)?)
    }

    /// Writes an SVG that plays the episode with SMIL animations, looping forever.
    pub fn write_svg(&self, path: &Path, options: &AnimationOptions) -> Result<(), RenderError> {
        let cell_px = self.check(path, options, MAX_SIDE_PX)?;
        Ok(file::write(path, svg::animation(self, cell_px, options).as_bytes())?)
    }

    /// Writes the last step as a PNG, trail included.
    pub fn write_png(&self, path: &Path, options: &AnimationOptions) -> Result<(), RenderError> {
        let cell_px = self.check(path, options, MAX_SIDE_PX)?;
        let frames = raster::Frames::new(self, cell_px, options.trail);
        let canvas = frames.frame(self.states.len() - 1).to_rgb(&frames.palette);
        Ok(file::write(path, &raster::encode_png(&canvas, path)?)?)
    }

    /// Checks the trajectory against its map and the picture size; returns the cell size.
    fn check(&self, path: &Path, options: &AnimationOptions, max: u32) -> Result<u32, RenderError> {
        let invalid = |reason: String| RenderError::Invalid {
            path: path.to_path_buf(),
            reason,
        };
        if self.states.is_empty() {
            return Err(invalid("trajectory has no states".into()));
        }
        let agents = self.goals.len();
        if let Some(&goal) = self.goals.iter().find(|g| !self.grid.contains(**g)) {
            return Err(invalid(format!("goal {goal:?} lies off the map")));
        }
        for (t, state) in self.states.iter().enumerate() {
            if state.len() != agents {
                return Err(invalid(format!(
                    "state {t} has {} agents, expected {agents}",
                    state.len()
                )));
            }
            if let Some(cell) = state.iter().find(|c| !self.grid.contains(**c)) {
                return Err(invalid(format!("state {t}: cell {cell:?} lies off the map")));
            }
        }
        let cell_px = options.cell_px.unwrap_or_else(|| auto_cell_px(self.grid));
        check_size(self.grid, cell_px, max, path)?;
        Ok(cell_px)
    }
}

/// Output formats, by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Png,
    Svg,
    Gif,
}

impl Format {
    fn of(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "png" => Some(Format::Png),
            "svg" => Some(Format::Svg),
            "gif" => Some(Format::Gif),
            _ => None,
        }
    }
}

fn size_px(grid: &HostGrid, cell_px: u32) -> (u64, u64) {
    let side = |cells: usize| cells as u64 * u64::from(cell_px);
    (side(grid.width()), side(grid.height()))
}

/// Rejects a zero cell size and pictures larger than `max` pixels a side.
fn check_size(grid: &HostGrid, cell_px: u32, max: u32, path: &Path) -> Result<(), RenderError> {
    if cell_px == 0 {
        return Err(RenderError::Invalid {
            path: path.to_path_buf(),
            reason: "cell size must be at least 1 px".into(),
        });
    }
    let (width, height) = size_px(grid, cell_px);
    if width > u64::from(max) || height > u64::from(max) {
        return Err(RenderError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
            max,
        });
    }
    Ok(())
}
