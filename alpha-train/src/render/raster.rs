//! Pixel pictures: a small canvas, the PNG and GIF encoders.
//!
//! Map pictures are drawn in RGB. Episode frames are drawn in indices of one fixed palette
//! (map colours, then each agent colour with its trail blends), which the GIF uses as its
//! global palette (with one more, transparent entry) and the PNG still expands to RGB.

use std::path::Path;

use alpha_core::{Cell, HostGrid};

use super::{
    AGENT_PALETTE, AnimationOptions, FREE_COLOUR, GRID_LINE_COLOUR, GRID_LINE_MIN_PX, OBSTACLE_COLOUR, OUTLINE_COLOUR,
    Picture, RenderError, Rgb, Trajectory,
};

/// A `width × height` image of pixels `T`, row-major.
pub(super) struct Canvas<T> {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) px: Vec<T>,
}

impl<T: Copy> Canvas<T> {
    fn new(width: usize, height: usize, fill: T) -> Self {
        Canvas {
            width,
            height,
            px: vec![fill; width * height],
        }
    }

    /// Fills the pixels `x0..x1` × `y0..y1`, clipped to the canvas.
    fn fill_rect(&mut self, (x0, y0, x1, y1): (usize, usize, usize, usize), value: T) {
        for y in y0..y1.min(self.height) {
            let row = y * self.width;
            self.px[row + x0.min(self.width)..row + x1.min(self.width)].fill(value);
        }
    }

    /// Fills the pixels whose centres lie between `r_in` and `r_out` from `(cx, cy)`.
    fn fill_annulus(&mut self, (cx, cy): (f32, f32), r_in: f32, r_out: f32, value: T) {
        let lo = |c: f32| (c - r_out).floor().max(0.0) as usize;
        let hi = |c: f32, n: usize| ((c + r_out).ceil().max(0.0) as usize).min(n);
        for y in lo(cy)..hi(cy, self.height) {
            for x in lo(cx)..hi(cx, self.width) {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                let d2 = dx * dx + dy * dy;
                if d2 <= r_out * r_out && d2 >= r_in * r_in {
                    self.px[y * self.width + x] = value;
                }
            }
        }
    }
}

impl Canvas<u8> {
    /// The same picture in RGB.
    pub(super) fn to_rgb(&self, palette: &[Rgb]) -> Canvas<Rgb> {
        Canvas {
            width: self.width,
            height: self.height,
            px: self.px.iter().map(|&i| palette[usize::from(i)]).collect(),
        }
    }
}

/// Where the cells of a map lie in a picture of `cell` pixels a cell.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    cell: usize,
    /// Width of the grid line at the top and left of each free cell: 0 or 1.
    line: usize,
}

impl Geometry {
    fn new(cell_px: u32) -> Self {
        Geometry {
            cell: cell_px as usize,
            line: usize::from(cell_px >= GRID_LINE_MIN_PX),
        }
    }

    fn whole(self, c: Cell) -> (usize, usize, usize, usize) {
        let (x, y) = (usize::from(c.col) * self.cell, usize::from(c.row) * self.cell);
        (x, y, x + self.cell, y + self.cell)
    }

    /// The part of the cell inside its grid lines.
    fn interior(self, c: Cell) -> (usize, usize, usize, usize) {
        let (x0, y0, x1, y1) = self.whole(c);
        (x0 + self.line, y0 + self.line, x1, y1)
    }

    /// The interior shrunk by `inset` pixels on each side.
    fn inset(self, c: Cell, inset: usize) -> (usize, usize, usize, usize) {
        let (x0, y0, x1, y1) = self.interior(c);
        (x0 + inset, y0 + inset, x1 - inset, y1 - inset)
    }

    fn centre(self, c: Cell) -> (f32, f32) {
        let (x0, y0, x1, y1) = self.interior(c);
        ((x0 + x1) as f32 / 2.0, (y0 + y1) as f32 / 2.0)
    }

    /// Radius of an agent disc or node circle.
    fn radius(self, fraction: f32) -> f32 {
        (self.cell as f32 * fraction).max(0.75)
    }

    /// Width of outlines.
    fn stroke(self) -> usize {
        (self.cell / 10).max(1)
    }
}

/// The map: free cells with grid lines, obstacles.
fn draw_map<T: Copy>(grid: &HostGrid, geometry: Geometry, [free, obstacle, line]: [T; 3]) -> Canvas<T> {
    let side = |cells: usize| cells * geometry.cell;
    let mut canvas = Canvas::new(side(grid.width()), side(grid.height()), free);
    for cell in (0..grid.cell_count()).filter_map(|i| grid.cell(i)) {
        let (x0, y0, x1, y1) = geometry.whole(cell);
        if !grid.is_free(cell) {
            canvas.fill_rect((x0, y0, x1, y1), obstacle);
        } else if geometry.line > 0 {
            canvas.fill_rect((x0, y0, x1, y0 + 1), line);
            canvas.fill_rect((x0, y0, x0 + 1, y1), line);
        }
    }
    canvas
}

/// Draws a disc, with an outline ring when the cell is big enough to show one.
fn draw_disc<T: Copy>(canvas: &mut Canvas<T>, geometry: Geometry, cell: Cell, fill: T, outline: Option<T>) {
    let (centre, r) = (geometry.centre(cell), geometry.radius(0.36));
    canvas.fill_annulus(centre, 0.0, r, fill);
    if let Some(outline) = outline.filter(|_| geometry.cell >= 8) {
        canvas.fill_annulus(centre, r - geometry.stroke() as f32, r, outline);
    }
}

/// A map picture in RGB.
pub(super) fn draw_picture(picture: &Picture<'_>) -> Canvas<Rgb> {
    let geometry = Geometry::new(picture.cell_px);
    let grid = picture.grid;
    let mut canvas = draw_map(grid, geometry, [FREE_COLOUR, OBSTACLE_COLOUR, GRID_LINE_COLOUR]);
    for &(cell, colour) in picture.marks.iter().filter(|(c, _)| grid.contains(*c)) {
        canvas.fill_rect(geometry.interior(cell), colour);
    }
    for &(cell, colour) in picture.nodes.iter().filter(|(c, _)| grid.contains(*c)) {
        draw_disc(&mut canvas, geometry, cell, colour, Some(OUTLINE_COLOUR));
    }
    canvas
}

/// Number of opacity levels of a trail.
const TRAIL_LEVELS: usize = 4;
/// Palette entries before the agent colours: free, obstacle, grid line, outline.
const MAP_ENTRIES: usize = 4;
/// Palette entries per agent colour: the colour, then its trail levels.
const AGENT_ENTRIES: usize = 1 + TRAIL_LEVELS;

/// Opacity of trail level `level` (0 = newest).
fn trail_alpha(level: usize) -> f32 {
    0.6 * (TRAIL_LEVELS - level) as f32 / TRAIL_LEVELS as f32
}

/// Index of agent `agent`'s colour (`level = None`) or of a trail blend of it.
fn agent_entry(agent: usize, level: Option<usize>) -> u8 {
    let base = MAP_ENTRIES + (agent % AGENT_PALETTE.len()) * AGENT_ENTRIES;
    // At most MAP_ENTRIES + 9 × 5 = 49 entries.
    (base + level.map_or(0, |l| 1 + l)) as u8
}

/// The frames of an episode, drawn in palette indices.
pub(super) struct Frames<'t> {
    trajectory: &'t Trajectory<'t>,
    geometry: Geometry,
    trail: usize,
    /// The palette the indices refer to.
    pub(super) palette: Vec<Rgb>,
    background: Canvas<u8>,
}

impl<'t> Frames<'t> {
    pub(super) fn new(trajectory: &'t Trajectory<'t>, cell_px: u32, trail: usize) -> Self {
        let mut palette = vec![FREE_COLOUR, OBSTACLE_COLOUR, GRID_LINE_COLOUR, OUTLINE_COLOUR];
        for colour in AGENT_PALETTE {
            palette.push(colour);
            palette.extend((0..TRAIL_LEVELS).map(|l| colour.over(FREE_COLOUR, trail_alpha(l))));
        }
        let geometry = Geometry::new(cell_px);
        Frames {
            trajectory,
            geometry,
            trail,
            palette,
            background: draw_map(trajectory.grid, geometry, [0, 1, 2]),
        }
    }

    /// Step `t`: trails (oldest first), goals, agents.
    pub(super) fn frame(&self, t: usize) -> Canvas<u8> {
        let (traj, geometry) = (self.trajectory, self.geometry);
        let mut canvas = Canvas {
            width: self.background.width,
            height: self.background.height,
            px: self.background.px.clone(),
        };
        for age in (1..=self.trail.min(t)).rev() {
            let level = (age - 1) * TRAIL_LEVELS / self.trail;
            for (i, &cell) in traj.states[t - age].iter().enumerate() {
                canvas.fill_rect(geometry.interior(cell), agent_entry(i, Some(level)));
            }
        }
        let stroke = geometry.stroke();
        for (i, &goal) in traj.goals.iter().enumerate() {
            if geometry.cell < 5 {
                canvas.fill_rect(geometry.interior(goal), agent_entry(i, Some(1)));
                continue;
            }
            let (x0, y0, x1, y1) = geometry.inset(goal, geometry.cell / 8);
            let colour = agent_entry(i, None);
            canvas.fill_rect((x0, y0, x1, y0 + stroke), colour);
            canvas.fill_rect((x0, y1 - stroke, x1, y1), colour);
            canvas.fill_rect((x0, y0, x0 + stroke, y1), colour);
            canvas.fill_rect((x1 - stroke, y0, x1, y1), colour);
        }
        for (i, (&cell, &goal)) in traj.states[t].iter().zip(traj.goals).enumerate() {
            let outline = (cell == goal).then_some(MAP_ENTRIES as u8 - 1);
            draw_disc(&mut canvas, geometry, cell, agent_entry(i, None), outline);
        }
        canvas
    }
}

/// An 8-bit RGB PNG.
pub(super) fn encode_png(canvas: &Canvas<Rgb>, path: &Path) -> Result<Vec<u8>, RenderError> {
    let error = |source| RenderError::Png {
        path: path.to_path_buf(),
        source,
    };
    let data: Vec<u8> = canvas.px.iter().flat_map(|c| [c.r, c.g, c.b]).collect();
    let mut bytes = Vec::new();
    // Sides are checked against MAX_SIDE_PX before drawing.
    let mut encoder = png::Encoder::new(&mut bytes, canvas.width as u32, canvas.height as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(error)?;
    writer.write_image_data(&data).map_err(error)?;
    writer.finish().map_err(error)?;
    Ok(bytes)
}

/// An animated GIF of the episode, global palette, looping forever.
///
/// Runs of steps that look the same are merged into one frame shown for their total time. The
/// first frame is the whole picture; every later one covers only the bounding box of the pixels
/// that changed, drawn over the picture before it ([`gif::DisposalMethod::Keep`]), with the
/// unchanged pixels inside the box transparent so that they compress to long runs.
pub(super) fn encode_gif(
    trajectory: &Trajectory<'_>,
    cell_px: u32,
    options: &AnimationOptions,
    path: &Path,
) -> Result<Vec<u8>, RenderError> {
    let error = |source| RenderError::Gif {
        path: path.to_path_buf(),
        source,
    };
    let frames = Frames::new(trajectory, cell_px, options.trail);
    // One entry past the picture's colours marks unchanged pixels; it is never shown.
    let transparent = frames.palette.len() as u8;
    let palette: Vec<u8> = frames
        .palette
        .iter()
        .chain([&FREE_COLOUR])
        .flat_map(|c| [c.r, c.g, c.b])
        .collect();
    // Sides are checked against u16::MAX before drawing.
    let (width, height) = (frames.background.width as u16, frames.background.height as u16);
    let step_delay = u64::from(options.frame_delay_ms.div_ceil(10).clamp(1, u32::from(u16::MAX)));
    let mut encoder = gif::Encoder::new(Vec::new(), width, height, &palette).map_err(error)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(error)?;
    let mut gif = GifFrames {
        encoder,
        transparent,
        shown: None,
    };
    let mut run = (frames.frame(0), 1);
    for t in 1..trajectory.states.len() {
        let canvas = frames.frame(t);
        if canvas.px == run.0.px {
            run.1 += 1;
        } else {
            let (canvas, steps) = std::mem::replace(&mut run, (canvas, 1));
            gif.show(canvas, steps * step_delay).map_err(error)?;
        }
    }
    gif.show(run.0, run.1 * step_delay).map_err(error)?;
    gif.encoder.into_inner().map_err(error)
}

/// Writes pictures as GIF frames, each one the change from the picture before.
struct GifFrames<W: std::io::Write> {
    encoder: gif::Encoder<W>,
    /// Palette index of pixels left as they were.
    transparent: u8,
    /// The picture the frames written so far add up to.
    shown: Option<Canvas<u8>>,
}

impl<W: std::io::Write> GifFrames<W> {
    /// Shows `canvas` for `delay` (≥ 1) centiseconds: one frame, followed by empty ones while
    /// the delay is longer than a frame can hold.
    fn show(&mut self, canvas: Canvas<u8>, delay: u64) -> Result<(), gif::EncodingError> {
        let mut frame = match &self.shown {
            None => gif::Frame::from_indexed_pixels(canvas.width as u16, canvas.height as u16, &canvas.px[..], None),
            Some(shown) => self.delta(shown, &canvas),
        };
        frame.dispose = gif::DisposalMethod::Keep;
        let mut left = delay;
        while left > 0 {
            frame.delay = left.min(u64::from(u16::MAX)) as u16;
            self.encoder.write_frame(&frame)?;
            left -= u64::from(frame.delay);
            frame = self.unchanged();
        }
        self.shown = Some(canvas);
        Ok(())
    }

    /// The pixels of `after` inside the bounding box of those that differ from `before`, the
    /// unchanged ones transparent; a single transparent pixel when none differ.
    fn delta(&self, before: &Canvas<u8>, after: &Canvas<u8>) -> gif::Frame<'static> {
        let Some((x0, y0, x1, y1)) = changed_box(before, after) else {
            return self.unchanged();
        };
        let mut px = Vec::with_capacity((x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            let row = y * after.width + x0..y * after.width + x1;
            let pairs = before.px[row.clone()].iter().zip(&after.px[row]);
            px.extend(pairs.map(|(&b, &a)| if a == b { self.transparent } else { a }));
        }
        // The box lies inside the canvas, whose sides fit in u16.
        let mut frame = gif::Frame::from_indexed_pixels((x1 - x0) as u16, (y1 - y0) as u16, px, Some(self.transparent));
        (frame.left, frame.top) = (x0 as u16, y0 as u16);
        frame
    }

    /// A frame that leaves the picture as it is: one transparent pixel.
    fn unchanged(&self) -> gif::Frame<'static> {
        gif::Frame::from_indexed_pixels(1, 1, [self.transparent], Some(self.transparent))
    }
}

/// The smallest `(x0, y0, x1, y1)` holding every pixel that differs between two canvases of the
/// same size, or `None` when they are the same.
fn changed_box(a: &Canvas<u8>, b: &Canvas<u8>) -> Option<(usize, usize, usize, usize)> {
    let rows = |y: usize| {
        let r = y * a.width..(y + 1) * a.width;
        a.px[r.clone()].iter().zip(&b.px[r])
    };
    let y0 = (0..a.height).find(|&y| rows(y).any(|(p, q)| p != q))?;
    let y1 = (0..a.height).rfind(|&y| rows(y).any(|(p, q)| p != q))? + 1;
    let (mut x0, mut x1) = (a.width, 0);
    for y in y0..y1 {
        if let Some(first) = rows(y).position(|(p, q)| p != q) {
            let last = rows(y).rposition(|(p, q)| p != q).unwrap_or(first);
            (x0, x1) = (x0.min(first), x1.max(last + 1));
        }
    }
    Some((x0, y0, x1, y1))
}
