//! Thinning of the free space to a one-pixel-wide skeleton: the first step of the paper's graph
//! extraction (section IV.A, "Graph extraction", and the appendix "Graph Extraction").
//!
//! # What a skeleton is here
//! The foreground is the set of free cells, the background the obstacles plus everything off the
//! map (the map is framed by obstacles). Both thinnings delete foreground pixels one at a time and
//! only *simple* ones, so the result keeps the digital topology of the free space in the standard
//! (8, 4) sense of binary thinning (scikit-image's too): free cells are 8-connected, obstacles
//! 4-connected. Hence
//! - each 8-connected free region keeps exactly one non-empty, 8-connected skeleton,
//! - each hole of a region (an obstacle island, 4-connected) keeps a loop of skeleton around it,
//! - the skeleton is thin: every skeleton pixel is either an end point (at most one skeleton
//!   neighbour) or not simple (deleting it would cut the skeleton or open a loop),
//! - every skeleton pixel is free, and the result depends on the map alone (no randomness, one
//!   fixed processing order).
//!
//! Two free areas that touch only at a corner (diagonally, with obstacles on both other cells)
//! are one 8-connected region for the skeleton although a 4-connected agent cannot cross that
//! corner; such an area still keeps at least one skeleton pixel of its own (its last pixel always
//! has skeleton neighbours on diagonals only, which are not connected around it, so it is never
//! simple).
//!
//! A pixel `p` is simple when its Yokoi 8-connectivity number is 1:
//! `Σ_{k ∈ {N, E, S, W}} (x̄_k − x̄_k · x̄_{k+1} · x̄_{k+2}) = 1`, with `x̄ = 1 − x` over the eight
//! neighbours in clockwise order: its foreground neighbours form one 8-connected group and its
//! background neighbours one 4-connected group touching it. A table of the 256 neighbourhoods
//! holds this, so the test is one lookup.
//!
//! # The two thinnings ([`Thinning`])
//! - [`Thinning::MedialAxis`] (the default, what the paper finally used, after scikit-image's
//!   `medial_axis`): the exact squared Euclidean distance of every free cell to the nearest
//!   obstacle (off-map counted as obstacle) is computed by one column pass and one bounded row
//!   search; the free cells are sorted by (distance, cornerness, row-major index), where
//!   cornerness is the number of blocked or off-map cells among the eight neighbours (so corners
//!   go last, as scikit-image does, which keeps the branches into convex corners); then sweeps in
//!   that order delete every pixel that is simple and has at least two skeleton neighbours,
//!   until a sweep deletes nothing. The skeleton therefore sits on the ridge of the distance map
//!   and branches into the corners of rooms: more branches, more detail.
//! - [`Thinning::ZhangSuen`]: the classic two-subiteration thinning of Zhang and Suen (1984):
//!   subiteration 1 marks the pixels with `2 ≤ B ≤ 6` neighbours, one 0→1 transition around
//!   them, `N·E·S = 0` and `E·S·W = 0`; subiteration 2 the same with `N·E·W = 0` and `N·S·W = 0`;
//!   repeated until nothing changes. Plain Zhang–Suen deletes the marked pixels all at once,
//!   which can wipe out a 2 × 2 block or cut a two-pixel-thick diagonal; here the marked pixels
//!   are deleted in row-major order, each only if it is still simple at that moment, so topology
//!   is kept (the end-point rule `B ≥ 2` is judged on the snapshot, as in the original). A last row-major sweep deletes the few simple pixels that
//!   the transition count leaves on staircases, so the result is thin in the sense above. Fewer
//!   branches than the medial axis.
//!
//! # Cost
//! Both run in `O(cells × passes)` time with a constant-time neighbourhood test. The medial axis
//! adds the distance transform, `O(cells × d)` for a largest obstacle distance `d` (at most 128),
//! and one unstable sort of the free cells, `O(n log n)`; its sweeps after the first one visit only
//! the surviving pixels and are few. Zhang–Suen needs about half the width of the widest free area
//! iterations, each visiting the surviving pixels twice per subiteration.
//!
//! # Memory
//! No heap. The caller gives the skeleton (1 byte a cell, [`SKELETON_BYTES_PER_CELL`]) and a
//! [`SkeletonScratch`] of two `u16` slices (4 bytes a cell, [`SCRATCH_BYTES_PER_CELL`]).
//! For a 64 × 64 map that is 4 096 + 16 384 = 20 480 bytes (20 KiB); for 256 × 256, 320 KiB.
//! Buffers longer than the map are fine: entries past `grid.cell_count()` are left alone.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::world::grid::Grid;

/// Bytes of [`SkeletonScratch`] per map cell: two `u16` slices.
pub const SCRATCH_BYTES_PER_CELL: usize = 4;

/// Bytes of skeleton output per map cell: one `u8`.
pub const SKELETON_BYTES_PER_CELL: usize = 1;

/// Which thinning turns the free space into a skeleton.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Thinning {
    /// Distance-ordered thinning on the Euclidean distance to the nearest obstacle, after
    /// scikit-image's `medial_axis` (the paper's final choice): skeleton on the ridge of the
    /// distance map, with branches into convex corners.
    #[default]
    MedialAxis,
    /// Zhang–Suen two-subiteration thinning, with a sequential simple-point check that keeps
    /// topology: fewer branches.
    ZhangSuen,
}

/// Caller-provided scratch of [`skeletonize`] and [`MapGraph`](crate::map::map_graph::MapGraph):
/// two `u16` slices of at least `grid.cell_count()` entries each ([`SCRATCH_BYTES_PER_CELL`]
/// = 4 bytes a cell; 16 KiB for 64 × 64). Their contents on entry do not matter and on return
/// are unspecified.
pub struct SkeletonScratch<'a> {
    pub(crate) distance: &'a mut [u16],
    pub(crate) order: &'a mut [u16],
}

impl core::fmt::Debug for SkeletonScratch<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SkeletonScratch").field("cells", &self.cells()).finish()
    }
}

impl<'a> SkeletonScratch<'a> {
    /// Scratch made of two caller slices (their lengths are checked when used).
    pub fn new(distance: &'a mut [u16], order: &'a mut [u16]) -> Self {
        SkeletonScratch { distance, order }
    }

    /// Number of cells the scratch can serve: the shorter slice's length.
    pub fn cells(&self) -> usize {
        self.distance.len().min(self.order.len())
    }

    /// Both slices cut to `cells` entries, or [`Error::BufferTooSmall`].
    pub(crate) fn split(&mut self, cells: usize) -> Result<(&mut [u16], &mut [u16]), Error> {
        let got = self.cells();
        let too_small = Error::BufferTooSmall { needed: cells, got };
        let distance = self.distance.get_mut(..cells).ok_or(too_small)?;
        let order = self.order.get_mut(..cells).ok_or(too_small)?;
        Ok((distance, order))
    }
}

/// Bit of a skeleton byte: the pixel is (still) foreground.
const PRESENT: u8 = 1;
/// Bit of a skeleton byte: marked by the current Zhang–Suen subiteration.
const MARKED: u8 = 2;

/// Neighbourhood bits, clockwise from north: bit 0 N, 1 NE, 2 E, 3 SE, 4 S, 5 SW, 6 W, 7 NW.
/// Table entry bits: the centre may be deleted by a sequential thinning (simple, ≥ 2 neighbours).
const REMOVABLE: u8 = 1;
/// Table entry bit: the Zhang–Suen subiteration 1 condition holds.
const ZS_FIRST: u8 = 2;
/// Table entry bit: the Zhang–Suen subiteration 2 condition holds.
const ZS_SECOND: u8 = 4;
/// Table entry bit: the centre is simple (deleting it keeps the topology; it may be an end point).
const SIMPLE: u8 = 8;

/// Whether bit `k` (mod 8) of `mask` is set, as 0 or 1.
const fn bit(mask: u8, k: u32) -> u32 {
    ((mask >> (k % 8)) & 1) as u32
}

/// Yokoi's 8-connectivity number of a centre pixel with neighbourhood `mask`.
const fn yokoi8(mask: u8) -> u32 {
    let mut sum = 0;
    let mut k = 0;
    while k < 8 {
        let (a, b, c) = (1 - bit(mask, k), 1 - bit(mask, k + 1), 1 - bit(mask, k + 2));
        sum += a - a * b * c;
        k += 2;
    }
    sum
}

/// The Zhang–Suen transition count: 0→1 changes around the centre, N, NE, …, NW, N.
const fn transitions(mask: u8) -> u32 {
    let mut count = 0;
    let mut k = 0;
    while k < 8 {
        if bit(mask, k) == 0 && bit(mask, k + 1) == 1 {
            count += 1;
        }
        k += 1;
    }
    count
}

const fn entry(mask: u8) -> u8 {
    let neighbours = mask.count_ones();
    let mut e = 0;
    if yokoi8(mask) == 1 {
        e |= SIMPLE;
        if neighbours >= 2 {
            e |= REMOVABLE;
        }
    }
    if neighbours >= 2 && neighbours <= 6 && transitions(mask) == 1 {
        let (n, east, s, w) = (bit(mask, 0), bit(mask, 2), bit(mask, 4), bit(mask, 6));
        if n * east * s == 0 && east * s * w == 0 {
            e |= ZS_FIRST;
        }
        if n * east * w == 0 && n * s * w == 0 {
            e |= ZS_SECOND;
        }
    }
    e
}

/// [`entry`] of every 8-neighbourhood.
const TABLE: [u8; 256] = {
    let mut table = [0u8; 256];
    let mut m = 0;
    while m < 256 {
        table[m] = entry(m as u8);
        m += 1;
    }
    table
};

fn table(mask: u8) -> u8 {
    TABLE.get(usize::from(mask)).copied().unwrap_or(0)
}

/// The map's shape, for neighbourhood look-ups by row-major index.
#[derive(Clone, Copy)]
pub(crate) struct Frame {
    pub(crate) width: usize,
    pub(crate) height: usize,
}

impl Frame {
    pub(crate) fn of<const W: usize>(grid: &Grid<W>) -> Self {
        Frame {
            width: grid.width(),
            height: grid.height(),
        }
    }

    /// Row-major indices of the eight neighbours of `i`, clockwise from north; `None` off the map.
    pub(crate) fn neighbours(self, i: usize) -> [Option<usize>; 8] {
        let w = self.width;
        let (row, col) = (i / w, i % w);
        let up = row > 0;
        let down = row + 1 < self.height;
        let left = col > 0;
        let right = col + 1 < w;
        let at = |ok: bool, j: usize| ok.then_some(j);
        let (n, s) = (i.wrapping_sub(w), i.wrapping_add(w));
        [
            at(up, n),
            at(up && right, n.wrapping_add(1)),
            at(right, i.wrapping_add(1)),
            at(down && right, s.wrapping_add(1)),
            at(down, s),
            at(down && left, s.wrapping_sub(1)),
            at(left, i.wrapping_sub(1)),
            at(up && left, n.wrapping_sub(1)),
        ]
    }

    /// Neighbourhood bits of `i`: bit `k` set when neighbour `k` has [`PRESENT`] set in `pixels`.
    pub(crate) fn mask(self, pixels: &[u8], i: usize) -> u8 {
        let mut mask = 0;
        for (k, j) in self.neighbours(i).into_iter().enumerate() {
            if j.and_then(|j| pixels.get(j)).is_some_and(|p| p & PRESENT != 0) {
                mask |= 1 << k;
            }
        }
        mask
    }
}

/// Thins the free space of `grid` to a one-pixel-wide skeleton (see the [module docs](self)):
/// on return `skeleton[i]` is 1 for a skeleton pixel and 0 otherwise, for every row-major cell
/// index `i < grid.cell_count()`. Returns the number of skeleton pixels.
///
/// `skeleton` needs at least `grid.cell_count()` bytes and `scratch` as many cells, else
/// [`Error::BufferTooSmall`]. Deterministic: the same map always gives the same skeleton.
pub fn skeletonize<const W: usize>(
    grid: &Grid<W>,
    thinning: Thinning,
    skeleton: &mut [u8],
    scratch: &mut SkeletonScratch<'_>,
) -> Result<usize, Error> {
    let cells = grid.cell_count();
    let got = skeleton.len();
    let pixels = skeleton
        .get_mut(..cells)
        .ok_or(Error::BufferTooSmall { needed: cells, got })?;
    let (distance, order) = scratch.split(cells)?;
    for (i, p) in pixels.iter_mut().enumerate() {
        *p = u8::from(grid.is_free_index(i));
    }
    let frame = Frame::of(grid);
    match thinning {
        Thinning::MedialAxis => medial_axis(frame, pixels, distance, order)?,
        Thinning::ZhangSuen => zhang_suen(frame, pixels, order),
    }
    Ok(pixels.iter().filter(|p| **p != 0).count())
}

/// Writes into `distance` the squared Euclidean distance of every cell to the nearest obstacle
/// or off-map cell (0 on obstacles). `column` is scratch of the same length.
///
/// Column pass: `g` = vertical distance to the nearest obstacle in the cell's column (off-map rows
/// count). Row pass: `D(c) = min over c' of (c − c')² + g(c')²`, with off-map columns at
/// distance `(c + 1)²` and `(width − c)²`, searched outwards from `c` only while `k² < D`.
fn squared_distance(frame: Frame, pixels: &[u8], distance: &mut [u16], column: &mut [u16]) -> Result<(), Error> {
    let (w, h) = (frame.width, frame.height);
    let free = |i: usize| pixels.get(i).is_some_and(|p| p & PRESENT != 0);
    for c in 0..w {
        let mut g: u16 = 0;
        for r in 0..h {
            let i = r * w + c;
            g = if free(i) { g.saturating_add(1) } else { 0 };
            if let Some(slot) = column.get_mut(i) {
                *slot = g;
            }
        }
        g = 0;
        for r in (0..h).rev() {
            let i = r * w + c;
            g = if free(i) { g.saturating_add(1) } else { 0 };
            if let Some(slot) = column.get_mut(i) {
                *slot = (*slot).min(g);
            }
        }
    }
    let square = |v: usize| (v as u64) * (v as u64);
    for r in 0..h {
        let row = r * w;
        let g2 = |c: usize| column.get(row + c).map_or(0, |g| square(usize::from(*g)));
        for c in 0..w {
            let mut best = square(c + 1).min(square(w - c)).min(g2(c));
            let mut k = 1;
            while square(k) < best {
                if let Some(left) = c.checked_sub(k) {
                    best = best.min(square(k) + g2(left));
                }
                if c + k < w {
                    best = best.min(square(k) + g2(c + k));
                }
                k += 1;
            }
            // The shorter side is at most 256 (cells ≤ 65 536), so a cell is at most 128 from
            // the frame across it and D ≤ 16 384.
            let d = u16::try_from(best).map_err(|_| Error::DistanceOverflow)?;
            if let Some(slot) = distance.get_mut(row + c) {
                *slot = d;
            }
        }
    }
    Ok(())
}

/// Writes the row-major indices of the present pixels into `order`; returns how many.
fn list_present(pixels: &[u8], order: &mut [u16]) -> usize {
    let mut live = 0;
    for (i, p) in pixels.iter().enumerate() {
        if p & PRESENT != 0 {
            if let Some(slot) = order.get_mut(live) {
                // Cell indices are below MAX_CELLS = 65 536.
                *slot = i as u16;
                live += 1;
            }
        }
    }
    live
}

/// Distance-ordered thinning (see [`Thinning::MedialAxis`]).
fn medial_axis(frame: Frame, pixels: &mut [u8], distance: &mut [u16], order: &mut [u16]) -> Result<(), Error> {
    squared_distance(frame, pixels, distance, order)?;
    // Cornerness (blocked or off-map neighbours, 0..=8) in the high nibble while sorting.
    for i in 0..pixels.len() {
        let mask = frame.mask(pixels, i);
        if let Some(p) = pixels.get_mut(i).filter(|p| **p & PRESENT != 0) {
            *p |= (8 - mask.count_ones() as u8) << 4;
        }
    }
    let live = list_present(pixels, order);
    if let Some(free) = order.get_mut(..live) {
        let key = |i: &u16| {
            let i = usize::from(*i);
            let d = distance.get(i).copied().unwrap_or(u16::MAX);
            let corner = pixels.get(i).map_or(0, |p| p >> 4);
            (d, corner, i)
        };
        free.sort_unstable_by_key(key);
    }
    for p in pixels.iter_mut() {
        *p &= PRESENT;
    }
    sweep_until_stable(frame, pixels, order, live);
    Ok(())
}

/// Sweeps `order[..live]` (cell indices of present pixels) again and again, deleting every pixel
/// that is simple with at least two neighbours, until a sweep deletes nothing. Each sweep keeps
/// only the survivors, in order.
fn sweep_until_stable(frame: Frame, pixels: &mut [u8], order: &mut [u16], mut live: usize) {
    loop {
        let mut kept = 0;
        for k in 0..live {
            let Some(i) = order.get(k).map(|i| usize::from(*i)) else {
                break;
            };
            if table(frame.mask(pixels, i)) & REMOVABLE != 0 {
                if let Some(p) = pixels.get_mut(i) {
                    *p = 0;
                }
            } else {
                if let Some(slot) = order.get_mut(kept) {
                    *slot = i as u16;
                }
                kept += 1;
            }
        }
        if kept == live {
            return;
        }
        live = kept;
    }
}

/// Zhang–Suen thinning with a sequential simple-point check (see [`Thinning::ZhangSuen`]).
/// `order` is scratch for the list of surviving pixels.
fn zhang_suen(frame: Frame, pixels: &mut [u8], order: &mut [u16]) {
    let mut live = list_present(pixels, order);
    loop {
        let mut changed = false;
        for condition in [ZS_FIRST, ZS_SECOND] {
            // Mark on the snapshot taken before any deletion of this subiteration.
            for k in 0..live {
                let Some(i) = order.get(k).map(|i| usize::from(*i)) else {
                    break;
                };
                if table(frame.mask(pixels, i)) & condition != 0 {
                    if let Some(p) = pixels.get_mut(i) {
                        *p |= MARKED;
                    }
                }
            }
            // Delete the marked pixels in row-major order while they stay simple. (The end point
            // rule, B ≥ 2, was checked on the snapshot, as in the parallel original.)
            let mut kept = 0;
            for k in 0..live {
                let Some(i) = order.get(k).map(|i| usize::from(*i)) else {
                    break;
                };
                let marked = pixels.get(i).is_some_and(|p| p & MARKED != 0);
                if marked && table(frame.mask(pixels, i)) & SIMPLE != 0 {
                    if let Some(p) = pixels.get_mut(i) {
                        *p = 0;
                    }
                    changed = true;
                } else {
                    if let Some(p) = pixels.get_mut(i) {
                        *p &= PRESENT;
                    }
                    if let Some(slot) = order.get_mut(kept) {
                        *slot = i as u16;
                    }
                    kept += 1;
                }
            }
            live = kept;
        }
        if !changed {
            break;
        }
    }
    // Staircase pixels that the transition count protects but that are simple.
    sweep_until_stable(frame, pixels, order, live);
}
