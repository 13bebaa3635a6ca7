//! Warehouse maps, like the MovingAI `warehouse-*` maps.

use alpha_core::HostGrid;

use super::canvas::Canvas;
use super::{GenerateError, MapKind, below, check_size, invalid, seeded_rng};

/// Parameters of [`warehouse_map`].
#[derive(Debug, Clone, PartialEq)]
pub struct WarehouseParams {
    /// Rows of one shelf block; at least 1, default 2.
    pub shelf_depth: usize,
    /// Shortest shelf (columns); at least 1, default 3.
    pub min_shelf_length: usize,
    /// Longest shelf (columns); at least `min_shelf_length`, default 8.
    pub max_shelf_length: usize,
    /// Width of every aisle; at least 1, default 1.
    pub aisle_width: usize,
    /// Free cells between the map edge and the block area; at least 1, default 2.
    pub margin: usize,
}

impl Default for WarehouseParams {
    fn default() -> Self {
        WarehouseParams {
            shelf_depth: 2,
            min_shelf_length: 3,
            max_shelf_length: 8,
            aisle_width: 1,
            margin: 2,
        }
    }
}

/// A `size × size` warehouse map.
///
/// Algorithm, on an `n × n` map with no border walls: a free `margin` runs around the block area;
/// inside it, rows of shelf blocks `shelf_depth` cells deep are separated by horizontal aisles
/// `aisle_width` wide. All block rows share one column layout (the cross aisles line up): shelves
/// of random lengths in `min_shelf_length..=max_shelf_length`, separated by `aisle_width`-wide
/// cross aisles, the last shelf cut to fit. The block area is centred. Every shelf cell touches an
/// aisle or the margin when `shelf_depth ≤ 2`.
///
/// Errors when a parameter is out of range or the area inside the margin cannot hold one shelf.
pub fn warehouse_map(size: usize, seed: u64, params: &WarehouseParams) -> Result<HostGrid, GenerateError> {
    let kind = MapKind::Warehouse;
    check_size(kind, size)?;
    let p = params;
    if p.shelf_depth == 0 || p.min_shelf_length == 0 || p.aisle_width == 0 || p.margin == 0 {
        return Err(invalid(
            kind,
            "shelf_depth, min_shelf_length, aisle_width and margin must be at least 1".to_owned(),
        ));
    }
    if p.max_shelf_length < p.min_shelf_length {
        return Err(invalid(
            kind,
            format!(
                "max_shelf_length {} is below min_shelf_length {}",
                p.max_shelf_length, p.min_shelf_length
            ),
        ));
    }
    let inner = size.saturating_sub(2 * p.margin);
    if inner < p.shelf_depth.max(p.min_shelf_length) {
        return Err(invalid(
            kind,
            format!(
                "a {size} × {size} map with margin {} has no room for one shelf",
                p.margin
            ),
        ));
    }
    let mut rng = seeded_rng(seed);

    // Column layout: (first column, length) of each shelf, relative to the block area.
    let mut shelves: Vec<(usize, usize)> = Vec::new();
    let mut used = 0;
    loop {
        let start = if shelves.is_empty() { 0 } else { used + p.aisle_width };
        let length = p.min_shelf_length + below(&mut rng, p.max_shelf_length - p.min_shelf_length + 1);
        let room = inner.saturating_sub(start);
        if length <= room {
            shelves.push((start, length));
            used = start + length;
        } else {
            if room >= p.min_shelf_length {
                shelves.push((start, room));
                used = start + room;
            }
            break;
        }
    }
    let block_rows = (inner + p.aisle_width) / (p.shelf_depth + p.aisle_width);
    let height_used = block_rows * p.shelf_depth + (block_rows - 1) * p.aisle_width;
    let (top, left) = (p.margin + (inner - height_used) / 2, p.margin + (inner - used) / 2);

    let mut canvas = Canvas::filled(size, size, false);
    for block in 0..block_rows {
        let row = top + block * (p.shelf_depth + p.aisle_width);
        for &(col, length) in &shelves {
            canvas.fill_rect(row..row + p.shelf_depth, left + col..left + col + length, true);
        }
    }
    canvas.finish()
}
