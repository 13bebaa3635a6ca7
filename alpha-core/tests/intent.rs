//! Intent records and the path ahead against hand-computed values and path invariants.

mod common;

use alpha_core::capacity::{DEFAULT_INTENT_HORIZON, MAX_INTENT_HORIZON};
use alpha_core::{Cell, Error, HostGrid, Intent, UNREACHABLE, intent, path_ahead};
use common::{arb_grid, field, grid_from};
use proptest::prelude::*;

fn corridor(len: usize) -> HostGrid {
    HostGrid::new(1, len).unwrap()
}

#[test]
fn on_goal_is_a_standing_record() {
    let g = grid_from(&["....", ".@..", "...."]);
    let goal = Cell::new(2, 1);
    let f = field(&g, goal);
    assert_eq!(path_ahead(&g, &f, goal, &mut [Cell::new(0, 0); 5]).unwrap(), 0);
    let rec = intent(&g, &f, 7, goal, DEFAULT_INTENT_HORIZON).unwrap();
    assert_eq!(
        rec,
        Intent {
            agent: 7,
            cell: goal,
            next: goal,
            mean_row: 2.0,
            mean_col: 1.0,
            var_row: 0.0,
            var_col: 0.0,
            dir_row: 0.0,
            dir_col: 0.0,
            mag: 0.0,
        }
    );
    assert_eq!(rec.features(), [1.0, 2.0, 1.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn exactly_f_cells_away_on_a_corridor() {
    // Agent at col 0, goal at col 10: exactly f = 10 cells ahead, the last one the goal.
    let g = corridor(15);
    let goal = Cell::new(0, 10);
    let f = field(&g, goal);
    let start = Cell::new(0, 0);
    let mut out = [Cell::new(0, 0); DEFAULT_INTENT_HORIZON];
    assert_eq!(path_ahead(&g, &f, start, &mut out).unwrap(), 10);
    let expected: Vec<Cell> = (1..=10).map(|c| Cell::new(0, c)).collect();
    assert_eq!(&out[..], &expected[..]);
    assert_eq!(out[9], goal);

    let rec = intent(&g, &f, 0, start, DEFAULT_INTENT_HORIZON).unwrap();
    // Cols 1..=10: mean 5.5, population variance (10² − 1) / 12 = 8.25.
    assert_eq!(rec.next, Cell::new(0, 1), "the announced cell is the first path cell");
    assert_eq!(rec.mean_col, 5.5);
    assert_eq!(rec.var_col, 8.25);
    assert_eq!(rec.mean_row, 0.0);
    assert_eq!(rec.var_row, 0.0);
    assert_eq!((rec.dir_row, rec.dir_col), (0.0, 1.0));
    assert_eq!(rec.mag, 10.0);
}

#[test]
fn fewer_than_f_cells_left() {
    let g = corridor(15);
    let goal = Cell::new(0, 3);
    let f = field(&g, goal);
    let start = Cell::new(0, 7);
    let mut out = [Cell::new(9, 9); DEFAULT_INTENT_HORIZON];
    assert_eq!(path_ahead(&g, &f, start, &mut out).unwrap(), 4);
    assert_eq!(&out[..4], &[Cell::new(0, 6), Cell::new(0, 5), Cell::new(0, 4), goal]);
    assert!(
        out[4..].iter().all(|c| *c == Cell::new(9, 9)),
        "cells past the goal are untouched"
    );

    let rec = intent(&g, &f, 1, start, DEFAULT_INTENT_HORIZON).unwrap();
    // Cols 6, 5, 4, 3: mean 4.5, variance (1.5² + 0.5² + 0.5² + 1.5²) / 4 = 1.25.
    assert_eq!(rec.mean_col, 4.5);
    assert_eq!(rec.var_col, 1.25);
    assert_eq!((rec.dir_row, rec.dir_col, rec.mag), (0.0, -1.0, 4.0));
}

#[test]
fn horizon_shorter_than_the_path() {
    let g = corridor(40);
    let goal = Cell::new(0, 39);
    let f = field(&g, goal);
    let rec = intent(&g, &f, 2, Cell::new(0, 0), 3).unwrap();
    // Cols 1, 2, 3: mean 2, variance 2/3 (correctly rounded f32).
    assert_eq!(rec.mean_col, 2.0);
    assert_eq!(rec.var_col, 2.0f32 / 3.0);
    assert_eq!(rec.mag, 3.0);
    let full = intent(&g, &f, 2, Cell::new(0, 0), MAX_INTENT_HORIZON).unwrap();
    assert_eq!(full.mag, 32.0);
    assert_eq!(full.mean_col, 16.5);
}

#[test]
fn diagonal_direction_and_tie_break() {
    // Open 6 × 6 room, goal 3 down and 3 right: descend prefers Down before Right, so the path
    // goes down first, then right; the last path cell is the goal.
    let g = HostGrid::new(6, 6).unwrap();
    let goal = Cell::new(3, 3);
    let f = field(&g, goal);
    let mut out = [Cell::new(0, 0); 10];
    assert_eq!(path_ahead(&g, &f, Cell::new(0, 0), &mut out).unwrap(), 6);
    assert_eq!(
        &out[..6],
        &[
            Cell::new(1, 0),
            Cell::new(2, 0),
            Cell::new(3, 0),
            Cell::new(3, 1),
            Cell::new(3, 2),
            Cell::new(3, 3)
        ]
    );
    let rec = intent(&g, &f, 0, Cell::new(0, 0), 10).unwrap();
    assert_eq!(rec.mag, 18f32.sqrt());
    let h = core::f32::consts::FRAC_1_SQRT_2;
    assert!((rec.dir_row - h).abs() <= 2.0 * f32::EPSILON);
    assert!((rec.dir_col - h).abs() <= 2.0 * f32::EPSILON);
    // Rows 1, 2, 3, 3, 3, 3: mean 15/6 = 2.5, variance (6·41 − 15²)/36 = 21/36.
    assert_eq!(rec.mean_row, 2.5);
    assert_eq!(rec.var_row, 21.0f32 / 36.0);
    // Cols 0, 0, 0, 1, 2, 3: mean 1, variance (6·14 − 36)/36 = 48/36.
    assert_eq!(rec.mean_col, 1.0);
    assert_eq!(rec.var_col, 48.0f32 / 36.0);
}

#[test]
fn caller_mistakes_are_errors() {
    let g = grid_from(&["..@.", "..@.", "..@."]);
    let f = field(&g, Cell::new(0, 0));
    let mut out = [Cell::new(0, 0); 4];
    assert_eq!(
        path_ahead(&g, &f[..5], Cell::new(0, 1), &mut out),
        Err(Error::BufferTooSmall { needed: 12, got: 5 })
    );
    assert_eq!(
        path_ahead(&g, &f, Cell::new(3, 0), &mut out),
        Err(Error::CellOutOfMap(Cell::new(3, 0)))
    );
    assert_eq!(
        path_ahead(&g, &f, Cell::new(0, 2), &mut out),
        Err(Error::CellBlocked(Cell::new(0, 2)))
    );
    assert_eq!(
        path_ahead(&g, &f, Cell::new(1, 3), &mut out),
        Err(Error::Unreachable(Cell::new(1, 3)))
    );
    for horizon in [0, MAX_INTENT_HORIZON + 1] {
        assert_eq!(
            intent(&g, &f, 0, Cell::new(2, 1), horizon),
            Err(Error::HorizonOutOfRange {
                horizon,
                max: MAX_INTENT_HORIZON
            })
        );
    }
    // A field that is not a distance field of this grid: (0, 1) is a pit of distance 5 whose
    // free neighbours (1, 1) and (0, 0) are no closer.
    let mut bad = f.clone();
    bad[1] = 5;
    bad[5] = 5;
    bad[0] = 9;
    assert_eq!(
        path_ahead(&g, &bad, Cell::new(0, 1), &mut out),
        Err(Error::Unreachable(Cell::new(0, 1)))
    );
}

#[test]
fn record_is_serde_and_deterministic() {
    fn is_serde<T: serde::Serialize + serde::de::DeserializeOwned>() {}
    is_serde::<Intent>();
    let g = grid_from(&["......", ".@@@@.", "......"]);
    let f = field(&g, Cell::new(2, 5));
    let a = intent(&g, &f, 3, Cell::new(0, 0), 10).unwrap();
    let b = intent(&g, &f, 3, Cell::new(0, 0), 10).unwrap();
    assert_eq!(a, b);
    // Tie at (0, 0): down and right are both one step closer; down comes first.
    let mut out = [Cell::new(0, 0); 1];
    path_ahead(&g, &f, Cell::new(0, 0), &mut out).unwrap();
    assert_eq!(out[0], Cell::new(1, 0));
}

proptest! {
    #[test]
    fn path_is_a_descending_4_connected_walk(
        (g, blocked) in arb_grid(2),
        goal_pick in any::<prop::sample::Index>(),
        start_pick in any::<prop::sample::Index>(),
        horizon in 1usize..=MAX_INTENT_HORIZON,
    ) {
        let free: Vec<usize> = (0..blocked.len()).filter(|i| !blocked[*i]).collect();
        prop_assume!(!free.is_empty());
        let goal = g.cell(free[goal_pick.index(free.len())]).unwrap();
        let start = g.cell(free[start_pick.index(free.len())]).unwrap();
        let f = field(&g, goal);
        let d0 = f[g.index(start).unwrap()];
        let mut out = vec![Cell::new(0, 0); horizon];
        let result = path_ahead(&g, &f, start, &mut out);
        if d0 == UNREACHABLE {
            prop_assert_eq!(result, Err(Error::Unreachable(start)));
            return Ok(());
        }
        let n = result.unwrap();
        prop_assert_eq!(n, horizon.min(usize::from(d0)));
        let mut prev = start;
        for (k, c) in out[..n].iter().enumerate() {
            prop_assert!(g.is_free(*c));
            prop_assert_eq!(prev.manhattan(*c), 1);
            prop_assert_eq!(f[g.index(*c).unwrap()], d0 - 1 - k as u16);
            prev = *c;
        }
        if usize::from(d0) <= horizon {
            prop_assert_eq!(prev, goal);
        }

        // The record against a direct f64 computation, and determinism.
        let rec = intent(&g, &f, 9, start, horizon).unwrap();
        prop_assert_eq!(rec, intent(&g, &f, 9, start, horizon).unwrap());
        prop_assert_eq!(rec.cell, start);
        if n == 0 {
            prop_assert_eq!((rec.mean_row, rec.mean_col), (f32::from(start.row), f32::from(start.col)));
            prop_assert_eq!((rec.var_row, rec.var_col, rec.dir_row, rec.dir_col, rec.mag), (0.0, 0.0, 0.0, 0.0, 0.0));
        } else {
            let path = &out[..n];
            let m = n as f64;
            let mean_r = path.iter().map(|c| f64::from(c.row)).sum::<f64>() / m;
            let mean_c = path.iter().map(|c| f64::from(c.col)).sum::<f64>() / m;
            let var_r = path.iter().map(|c| (f64::from(c.row) - mean_r).powi(2)).sum::<f64>() / m;
            let var_c = path.iter().map(|c| (f64::from(c.col) - mean_c).powi(2)).sum::<f64>() / m;
            prop_assert_eq!(rec.mean_row, mean_r as f32);
            prop_assert_eq!(rec.mean_col, mean_c as f32);
            prop_assert!((f64::from(rec.var_row) - var_r).abs() <= var_r * 1e-7 + 1e-12);
            prop_assert!((f64::from(rec.var_col) - var_c).abs() <= var_c * 1e-7 + 1e-12);
            let dr = f64::from(prev.row) - f64::from(start.row);
            let dc = f64::from(prev.col) - f64::from(start.col);
            let mag = (dr * dr + dc * dc).sqrt();
            prop_assert_eq!(rec.mag, mag as f32);
            prop_assert!((f64::from(rec.dir_row) - dr / mag).abs() <= 2.0 * f64::from(f32::EPSILON));
            prop_assert!((f64::from(rec.dir_col) - dc / mag).abs() <= 2.0 * f64::from(f32::EPSILON));
            let unit = f64::from(rec.dir_row).hypot(f64::from(rec.dir_col));
            prop_assert!((unit - 1.0).abs() <= 4.0 * f64::from(f32::EPSILON));
        }
    }
}
