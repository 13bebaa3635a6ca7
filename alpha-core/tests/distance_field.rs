//! Distance fields against hand-computed values and an independent reference.

mod common;

use alpha_core::{Cell, Error, FirmwareGrid, HostGrid, UNREACHABLE, distance_field};
use common::grid_from;
use proptest::prelude::*;

#[test]
fn corridor_around_a_wall() {
    let g = grid_from(&["...", ".@.", "...", "@@@", "..."]);
    let mut dist = vec![0; g.cell_count()];
    let mut queue = vec![0; g.cell_count()];
    distance_field(&g, Cell::new(0, 0), &mut dist, &mut queue).unwrap();
    assert_eq!(&dist[..9], &[0, 1, 2, 1, UNREACHABLE, 3, 2, 3, 4]);
    assert!(
        dist[9..].iter().all(|d| *d == UNREACHABLE),
        "cut-off region and walls are unreachable"
    );
}

#[test]
fn caller_mistakes_are_errors() {
    let g = grid_from(&["..", ".@"]);
    let mut small = [0u16; 3];
    let mut ok = [0u16; 4];
    assert_eq!(
        distance_field(&g, Cell::new(0, 0), &mut small, &mut [0; 4]),
        Err(Error::BufferTooSmall { needed: 4, got: 3 })
    );
    assert_eq!(
        distance_field(&g, Cell::new(2, 0), &mut ok, &mut [0; 4]),
        Err(Error::CellOutOfMap(Cell::new(2, 0)))
    );
    assert_eq!(
        distance_field(&g, Cell::new(1, 1), &mut ok, &mut [0; 4]),
        Err(Error::CellBlocked(Cell::new(1, 1)))
    );
}

#[test]
fn largest_grid_fits() {
    let g = HostGrid::new(256, 256).unwrap();
    let mut dist = vec![0; g.cell_count()];
    let mut queue = vec![0; g.cell_count()];
    distance_field(&g, Cell::new(0, 0), &mut dist, &mut queue).unwrap();
    assert_eq!(dist[g.cell_count() - 1], 510);
}

/// Bellman–Ford style relaxation until nothing changes: slow, obviously correct.
fn reference(g: &FirmwareGrid, source: Cell) -> Vec<u16> {
    let n = g.cell_count();
    let mut d = vec![UNREACHABLE; n];
    d[g.index(source).unwrap()] = 0;
    loop {
        let mut changed = false;
        for i in 0..n {
            let c = g.cell(i).unwrap();
            if !g.is_free(c) {
                continue;
            }
            for nb in g.free_neighbours(c) {
                let j = g.index(nb).unwrap();
                if d[j] != UNREACHABLE && d[j] + 1 < d[i] {
                    d[i] = d[j] + 1;
                    changed = true;
                }
            }
        }
        if !changed {
            return d;
        }
    }
}

proptest! {
    #[test]
    fn matches_reference(h in 1usize..12, w in 1usize..12, bits in proptest::collection::vec(0u8..10, 144), s in 0usize..144) {
        let mut g = FirmwareGrid::new(h, w).unwrap();
        for (i, bit) in bits.iter().enumerate().take(h * w) {
            g.set_blocked(g.cell(i).unwrap(), *bit < 3).unwrap();
        }
        let source = g.cell(s % (h * w)).unwrap();
        g.set_blocked(source, false).unwrap();
        let mut dist = vec![0; h * w];
        let mut queue = vec![0; h * w];
        distance_field(&g, source, &mut dist, &mut queue).unwrap();
        prop_assert_eq!(dist, reference(&g, source));
    }
}
