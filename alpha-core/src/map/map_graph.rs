//! The nodes of a map's skeleton graph, computed once per map: the second step of the paper's
//! graph extraction ("neighbourhood analysis").
//!
//! # Rule
//! On the skeleton of [`skeletonize`], 8-neighbourhood:
//! 1. a *node pixel* is a skeleton pixel with at least three skeleton neighbours (a branch) or at
//!    most one (a leaf; an isolated pixel counts as a leaf);
//! 2. node pixels that touch (8-connected) are merged into clusters of at most
//!    [`MAX_CLUSTER_SPAN`] × [`MAX_CLUSTER_SPAN`] cells: in row-major order, the first node pixel
//!    not yet in a cluster seeds one, which grows breadth-first (neighbours clockwise from north)
//!    over touching node pixels as long as its bounding box stays within the span. Each cluster
//!    becomes one node, represented by the member nearest the cluster's mean position (squared
//!    Euclidean distance, computed exactly in integers), ties broken by the smaller row-major
//!    index. The span bound matters on cluttered maps, where the skeleton is a dense mesh whose
//!    junction pixels touch in long chains: unbounded merging would fold a whole random map into
//!    a handful of nodes (7 on `random-32-32-20`). Junctions of corridors up to 3 cells wide and
//!    the corner branches of rooms up to 5 cells wide stay one node;
//! 3. a skeleton component (8-connected) without any node pixel, a pure loop such as the ring
//!    around a pillar with no branch, gets one node: its first pixel in row-major order.
//!
//! So every free region gets at least one node (a single free cell is a leaf), the result
//! depends on the map alone, and the nodes are listed in row-major order of their
//! representatives.
//!
//! # Cost
//! `O(cells)` after the skeleton: one neighbourhood count per skeleton pixel and two
//! breadth-first passes (node clusters, skeleton components), plus sorting the nodes. The
//! scratch is the [`SkeletonScratch`] of the thinning (4 bytes a cell), reused.
//!
//! # Memory
//! A [`MapGraph`] is a `heapless::Vec<Cell, MAX_MAP_NODES>`: 4 bytes a node, 4 KiB, plus its
//! `usize` length.

use heapless::Vec;

use crate::capacity::MAX_MAP_NODES;
use crate::error::Error;
use crate::map::skeleton::{Frame, SkeletonScratch, Thinning, skeletonize};
use crate::world::grid::{Cell, Grid};

/// Largest side, in cells, of the bounding box of one cluster of merged node pixels (see the
/// [module docs](self)).
pub const MAX_CLUSTER_SPAN: usize = 5;

/// Flag in the scratch's first slice: the cell is a node pixel.
const NODE: u16 = 1;
/// Flag: the cell joined a node cluster.
const IN_CLUSTER: u16 = 2;
/// Flag: the cell joined a skeleton component.
const IN_COMPONENT: u16 = 4;

/// The graph nodes of one map (see the [module docs](self) for the rule).
///
/// Memory: 4 bytes a node, [`MAX_MAP_NODES`] of them (4 KiB), plus the `usize` length.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MapGraph {
    nodes: Vec<Cell, MAX_MAP_NODES>,
}

impl MapGraph {
    /// Skeletonizes the free space of `grid` with `thinning` into `skeleton` (left there, 1 for a
    /// skeleton pixel and 0 otherwise, so a host can draw it) and extracts its nodes.
    ///
    /// `skeleton` needs `grid.cell_count()` bytes and `scratch` as many cells (5 bytes a cell in
    /// all; 20 KiB for 64 × 64), else [`Error::BufferTooSmall`]; more than [`MAX_MAP_NODES`]
    /// nodes is [`Error::TooManyMapNodes`], with the map's node count.
    pub fn build<const W: usize>(
        grid: &Grid<W>,
        thinning: Thinning,
        skeleton: &mut [u8],
        scratch: &mut SkeletonScratch<'_>,
    ) -> Result<MapGraph, Error> {
        skeletonize(grid, thinning, skeleton, scratch)?;
        MapGraph::from_skeleton(grid, skeleton, scratch)
    }

    /// The nodes of a given skeleton: `skeleton[i] != 0` marks cell `i` (row-major) as a skeleton
    /// pixel. Meant for the output of [`skeletonize`]; any pixel set works, but every one must be
    /// free ([`Error::CellBlocked`] otherwise).
    ///
    /// `skeleton` needs `grid.cell_count()` entries and `scratch` as many cells, else
    /// [`Error::BufferTooSmall`]; more than [`MAX_MAP_NODES`] nodes is
    /// [`Error::TooManyMapNodes`].
    pub fn from_skeleton<const W: usize>(
        grid: &Grid<W>,
        skeleton: &[u8],
        scratch: &mut SkeletonScratch<'_>,
    ) -> Result<MapGraph, Error> {
        let cells = grid.cell_count();
        let pixels = skeleton.get(..cells).ok_or(Error::BufferTooSmall {
            needed: cells,
            got: skeleton.len(),
        })?;
        let (flags, queue) = scratch.split(cells)?;
        let frame = Frame::of(grid);
        let cell = |i: usize| grid.cell(i).ok_or(Error::CellOutOfMap(Cell::new(u16::MAX, u16::MAX)));
        let on = |p: &u8| *p != 0;

        // 1. Node pixels.
        for (i, p) in pixels.iter().enumerate() {
            let mut f = 0;
            if on(p) {
                if !grid.is_free_index(i) {
                    return Err(Error::CellBlocked(cell(i)?));
                }
                let degree = frame
                    .neighbours(i)
                    .into_iter()
                    .flatten()
                    .filter(|j| pixels.get(*j).is_some_and(on))
                    .count();
                if degree <= 1 || degree >= 3 {
                    f = NODE;
                }
            }
            if let Some(slot) = flags.get_mut(i) {
                *slot = f;
            }
        }

        // Past the capacity the nodes are still counted, so that the error can say how many the
        // map has.
        let mut nodes: Vec<Cell, MAX_MAP_NODES> = Vec::new();
        let mut count = 0usize;
        let mut push = |c: Cell| {
            count += 1;
            // A node past the capacity is counted only.
            nodes.push(c).ok();
        };

        // 2. One node per cluster of touching node pixels.
        for start in 0..cells {
            if !has(flags, start, NODE) || has(flags, start, IN_CLUSTER) {
                continue;
            }
            let members = flood(frame, flags, queue, start, NODE, IN_CLUSTER, MAX_CLUSTER_SPAN);
            let members = queue.get(..members).unwrap_or(&[]);
            let (mut n, mut sum_row, mut sum_col) = (0i128, 0i128, 0i128);
            for m in members {
                let c = cell(usize::from(*m))?;
                n += 1;
                sum_row += i128::from(c.row);
                sum_col += i128::from(c.col);
            }
            let mut best: Option<(i128, u16)> = None;
            for m in members {
                let c = cell(usize::from(*m))?;
                let dr = n * i128::from(c.row) - sum_row;
                let dc = n * i128::from(c.col) - sum_col;
                let key = (dr * dr + dc * dc, *m);
                if best.is_none_or(|b| key < b) {
                    best = Some(key);
                }
            }
            if let Some((_, m)) = best {
                push(cell(usize::from(m))?);
            }
        }

        // 3. One node for each skeleton component without node pixels (a pure loop).
        for (i, slot) in flags.iter_mut().enumerate() {
            if pixels.get(i).is_some_and(on) {
                *slot |= SKELETON;
            }
        }
        for start in 0..cells {
            if !has(flags, start, SKELETON) || has(flags, start, IN_COMPONENT) {
                continue;
            }
            let members = flood(frame, flags, queue, start, SKELETON, IN_COMPONENT, usize::MAX);
            let members = queue.get(..members).unwrap_or(&[]);
            if !members.iter().any(|m| has(flags, usize::from(*m), NODE)) {
                push(cell(start)?);
            }
        }

        if count > MAX_MAP_NODES {
            return Err(Error::TooManyMapNodes {
                nodes: count,
                capacity: MAX_MAP_NODES,
            });
        }
        nodes.sort_unstable();
        Ok(MapGraph { nodes })
    }

    /// The nodes, in row-major order.
    pub fn nodes(&self) -> &[Cell] {
        &self.nodes
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the map has no node (only when it has no free cell).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

/// Flag: the cell is a skeleton pixel (set for the component pass).
const SKELETON: u16 = 8;

fn has(flags: &[u16], i: usize, flag: u16) -> bool {
    flags.get(i).is_some_and(|f| f & flag != 0)
}

/// Breadth-first search from `start` over the 8-connected cells with flag `member` and without
/// flag `seen`, keeping the bounding box of the visited cells within `span` × `span`; sets
/// `seen` on each visited cell, which ends up in `queue[..n]`, `n` returned. Each cell enters
/// the queue once, so `queue` (one entry a cell) never overflows. A cell refused for the span is
/// refused for good: the box only grows.
fn flood(
    frame: Frame,
    flags: &mut [u16],
    queue: &mut [u16],
    start: usize,
    member: u16,
    seen: u16,
    span: usize,
) -> usize {
    let w = frame.width.max(1);
    let (mut top, mut bottom, mut left, mut right) = (start / w, start / w, start % w, start % w);
    let mut tail = 0;
    let enqueue = |flags: &mut [u16], queue: &mut [u16], i: usize, tail: &mut usize| {
        if let (Some(f), Some(slot)) = (flags.get_mut(i), queue.get_mut(*tail)) {
            *f |= seen;
            // Cell indices are below MAX_CELLS = 65 536.
            *slot = i as u16;
            *tail += 1;
        }
    };
    enqueue(flags, queue, start, &mut tail);
    let mut head = 0;
    while head < tail {
        let Some(i) = queue.get(head).map(|i| usize::from(*i)) else {
            break;
        };
        head += 1;
        for j in frame.neighbours(i).into_iter().flatten() {
            if has(flags, j, member) && !has(flags, j, seen) {
                let (row, col) = (j / w, j % w);
                let (t, b) = (top.min(row), bottom.max(row));
                let (l, r) = (left.min(col), right.max(col));
                if b - t < span && r - l < span {
                    (top, bottom, left, right) = (t, b, l, r);
                    enqueue(flags, queue, j, &mut tail);
                }
            }
        }
    }
    tail
}
