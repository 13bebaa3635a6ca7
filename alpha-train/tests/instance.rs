//! `Instance::new`: one check of starts and goals against the map, each problem named.

use std::time::Duration;

use alpha_core::{Cell, HostGrid};
use alpha_train::expert::deadline::Deadline;
use alpha_train::instance::{Instance, InstanceError};

/// ```text
/// ..@.
/// ..@.
/// ```
fn split_grid() -> HostGrid {
    let mut grid = HostGrid::new(2, 4).unwrap();
    grid.set_blocked(Cell::new(0, 2), true).unwrap();
    grid.set_blocked(Cell::new(1, 2), true).unwrap();
    grid
}

fn err(starts: &[(u16, u16)], goals: &[(u16, u16)]) -> InstanceError {
    let cells = |c: &[(u16, u16)]| c.iter().map(|&p| Cell::from(p)).collect();
    Instance::new(&split_grid(), cells(starts), cells(goals)).unwrap_err()
}

#[test]
fn a_valid_instance_keeps_its_cells() {
    let starts = vec![Cell::new(0, 0), Cell::new(0, 3)];
    let goals = vec![Cell::new(1, 1), Cell::new(1, 3)];
    let instance = Instance::new(&split_grid(), starts.clone(), goals.clone()).unwrap();
    assert_eq!(instance.agents(), 2);
    assert_eq!(instance.starts(), starts);
    assert_eq!(instance.goals(), goals);
    assert_eq!(instance.check(&split_grid()), Ok(()));
}

#[test]
fn every_problem_is_named() {
    assert_eq!(
        err(&[(0, 0)], &[]),
        InstanceError::CountMismatch { starts: 1, goals: 0 }
    );
    let off = err(&[(0, 0)], &[(2, 0)]);
    assert_eq!(
        off,
        InstanceError::OffMap {
            agent: 0,
            which: "goal",
            cell: Cell::new(2, 0),
            height: 2,
            width: 4
        }
    );
    assert_eq!(
        off.to_string(),
        "agent 0: goal Cell { row: 2, col: 0 } is off the 2x4 map (rows x columns)"
    );
    assert_eq!(
        err(&[(0, 0), (0, 2)], &[(1, 0), (1, 1)]),
        InstanceError::Blocked {
            agent: 1,
            which: "start",
            cell: Cell::new(0, 2)
        }
    );
    assert_eq!(
        err(&[(0, 0), (0, 1)], &[(1, 0), (1, 0)]),
        InstanceError::Duplicate {
            which: "goal",
            first: 0,
            second: 1,
            cell: Cell::new(1, 0)
        }
    );
    assert_eq!(
        err(&[(0, 0), (0, 1)], &[(1, 0), (0, 3)]),
        InstanceError::Unreachable {
            agent: 1,
            start: Cell::new(0, 1),
            goal: Cell::new(0, 3)
        }
    );
}

#[test]
fn an_instance_is_checked_against_another_map() {
    let open = HostGrid::new(2, 4).unwrap();
    let instance = Instance::new(&open, vec![Cell::new(0, 0)], vec![Cell::new(0, 3)]).unwrap();
    assert!(matches!(
        instance.check(&split_grid()),
        Err(InstanceError::Unreachable { agent: 0, .. })
    ));
}

#[test]
fn a_deadline_expires_after_its_limit() {
    assert!(Deadline::after(Duration::ZERO).expired());
    let deadline = Deadline::after(Duration::from_secs(3600));
    assert!(!deadline.expired());
    assert!(deadline.elapsed() < Duration::from_secs(3600));
}
