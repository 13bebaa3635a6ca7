//! Grid construction, indexing and the coordinate convention.

use alpha_core::{Action, Cell, Error, FirmwareGrid, HostGrid};

#[test]
fn capacity_and_errors() {
    assert_eq!(HostGrid::CAPACITY, 65_536);
    assert_eq!(FirmwareGrid::CAPACITY, 4096);
    assert!(HostGrid::new(256, 256).is_ok());
    assert_eq!(
        HostGrid::new(257, 256),
        Err(Error::GridTooLarge {
            cells: 65_792,
            capacity: 65_536
        })
    );
    assert_eq!(
        FirmwareGrid::new(65, 64).map(|_| ()),
        Err(Error::GridTooLarge {
            cells: 4160,
            capacity: 4096
        })
    );
    assert_eq!(HostGrid::new(0, 3).map(|_| ()), Err(Error::EmptyGrid));
}

#[test]
fn a_side_beyond_u16_is_named_as_such() {
    // 65 536 cells fit the capacity; a side of 65 536 does not fit a coordinate.
    let e = HostGrid::new(1, 65_536).map(|_| ());
    assert_eq!(
        e,
        Err(Error::SideTooLong {
            side: 65_536,
            max: 65_535
        })
    );
    let text = e.unwrap_err().to_string();
    assert!(!text.contains("exceeds the capacity of 65536"), "{text}");
    assert!(text.contains("65536") && text.contains("65535"), "{text}");
    assert!(HostGrid::new(1, 65_535).is_ok());
}

#[test]
fn index_and_steps_follow_the_convention() {
    let mut g = FirmwareGrid::new(3, 4).unwrap();
    let c = Cell::new(1, 2);
    assert_eq!(g.index(c), Ok(6));
    assert_eq!(g.cell(6), Some(c));
    assert_eq!(g.cell(12), None);
    assert_eq!(g.step(c, Action::Up), Some(Cell::new(0, 2)));
    assert_eq!(g.step(c, Action::Down), Some(Cell::new(2, 2)));
    assert_eq!(g.step(c, Action::Left), Some(Cell::new(1, 1)));
    assert_eq!(g.step(c, Action::Right), Some(Cell::new(1, 3)));
    assert_eq!(g.step(Cell::new(0, 0), Action::Up), None);
    assert_eq!(g.step(Cell::new(2, 3), Action::Right), None);
    g.set_blocked(Cell::new(0, 2), true).unwrap();
    assert!(!g.is_free(Cell::new(0, 2)));
    assert_eq!(g.free_count(), 11);
    assert_eq!(g.free_neighbours(c).count(), 3);
    assert_eq!(
        g.set_blocked(Cell::new(3, 0), true),
        Err(Error::CellOutOfMap(Cell::new(3, 0)))
    );
    for a in Action::ALL {
        assert_eq!(Action::from_index(a.index()), Some(a));
        assert_eq!(Action::between(c, a.apply(c).unwrap()), Some(a));
    }
}

#[test]
fn from_rows_reads_free_cells_and_both_obstacle_symbols() {
    let g = HostGrid::from_rows(&["..@", "T.."]).unwrap();
    assert_eq!((g.height(), g.width()), (2, 3));
    let blocked: Vec<usize> = (0..g.cell_count()).filter(|i| !g.is_free_index(*i)).collect();
    assert_eq!(blocked, [2, 3]);
    assert_eq!(g, {
        let mut by_hand = HostGrid::new(2, 3).unwrap();
        by_hand.set_blocked(Cell::new(0, 2), true).unwrap();
        by_hand.set_blocked(Cell::new(1, 0), true).unwrap();
        by_hand
    });
    assert_eq!(FirmwareGrid::from_rows(&["."]).unwrap().free_count(), 1);
}

#[test]
fn from_rows_errors_are_typed() {
    assert_eq!(HostGrid::from_rows(&[]), Err(Error::EmptyGrid));
    assert_eq!(HostGrid::from_rows(&["", ""]), Err(Error::EmptyGrid));
    let long = ".".repeat(65);
    let rows: Vec<&str> = vec![long.as_str(); 64];
    assert_eq!(
        FirmwareGrid::from_rows(&rows).map(|_| ()),
        Err(Error::GridTooLarge {
            cells: 4160,
            capacity: 4096
        })
    );
    let e = HostGrid::from_rows(&["...", "....", "..."]);
    assert_eq!(
        e,
        Err(Error::RaggedRow {
            row: 1,
            len: 4,
            expected: 3
        })
    );
    assert_eq!(
        e.unwrap_err().to_string(),
        "map row 1 has 4 cells where the first row has 3"
    );
    // Lengths count characters, not bytes: "é" is one (unknown) cell.
    let e = HostGrid::from_rows(&["...", ".é."]);
    assert_eq!(
        e,
        Err(Error::UnknownSymbol {
            row: 1,
            col: 1,
            symbol: 'é'
        })
    );
    assert_eq!(
        e.unwrap_err().to_string(),
        "map row 1, col 1: 'é' is neither '.' (free) nor '@' or 'T' (obstacle)"
    );
    assert_eq!(
        HostGrid::from_rows(&["..", ". "]),
        Err(Error::UnknownSymbol {
            row: 1,
            col: 1,
            symbol: ' '
        })
    );
}

#[test]
fn manhattan_does_not_overflow_far_apart_cells() {
    // Cells can come from received intent records: any u16 pair.
    assert_eq!(
        Cell::new(0, 0).manhattan(Cell::new(u16::MAX, u16::MAX)),
        2 * u32::from(u16::MAX)
    );
    assert_eq!(Cell::new(3, 9).manhattan(Cell::new(5, 4)), 7);
}
