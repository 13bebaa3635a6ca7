//! MovingAI `.map` / `.scen` reading and writing: the shared benchmark files and malformed inputs.

use std::path::{Path, PathBuf};

use alpha_core::{Cell, HostGrid};
use alpha_train::instance::Instance;
use alpha_train::movingai::{FormatError, MovingAiMap, Scenario};

mod common;
use common::maps_dir;

/// Files of the benchmark folder ending in `.ext`, sorted.
fn files(ext: &str) -> Vec<PathBuf> {
    let dir = maps_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|entry| {
            entry
                .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
                .path()
        })
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no .{ext} files in {}", dir.display());
    files
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_map_loads_and_writes_back_identically() {
    for path in files("map") {
        let map = MovingAiMap::read(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(map.to_text(), read(&path), "{} does not round trip", path.display());
        let grid = map.grid().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((grid.height(), grid.width()), (map.height(), map.width()));
        for row in 0..map.height() {
            for col in 0..map.width() {
                let cell = Cell::new(row as u16, col as u16);
                assert_eq!(
                    grid.is_free(cell),
                    map.is_passable(row, col),
                    "{} {cell:?}",
                    path.display()
                );
            }
        }
    }
}

#[test]
fn every_scen_loads_writes_back_identically_and_validates() {
    let scens = files("scen");
    for path in &scens {
        let scen = Scenario::read(path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(scen.to_text(), read(path), "{} does not round trip", path.display());
        let first = scen
            .entries
            .first()
            .unwrap_or_else(|| panic!("{} is empty", path.display()));
        assert!(scen.entries.iter().all(|e| e.map == first.map), "{}", path.display());
        let map_path = path.with_file_name(&first.map);
        let grid = MovingAiMap::read(&map_path)
            .and_then(|m| m.grid())
            .unwrap_or_else(|e| panic!("{e}"));
        scen.validate(&grid).unwrap_or_else(|e| panic!("{e}"));
        let instance = scen
            .instance(&grid, scen.entries.len())
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(instance.agents(), scen.entries.len());
        assert_eq!(instance.starts()[0], first.start);
        assert_eq!(instance.goals()[0], first.goal);
    }
}

const MAP: &str = "type octile\nheight 3\nwidth 4\nmap\n..@.\nG.TS\n....\n";

fn map_err(text: &str) -> (FormatError, String) {
    let Err(err) = MovingAiMap::parse(text, Path::new("maps/bad.map")) else {
        panic!("parse must fail")
    };
    let message = err.to_string();
    (err, message)
}

#[test]
fn small_map_parses_and_tolerates_line_endings() {
    let map = MovingAiMap::parse(MAP, Path::new("maps/ok.map")).expect("parses");
    assert_eq!((map.height(), map.width()), (3, 4));
    assert!(map.is_passable(0, 0) && map.is_passable(1, 0) && map.is_passable(1, 3));
    assert!(!map.is_passable(0, 2) && !map.is_passable(1, 2) && !map.is_passable(3, 0));
    assert_eq!(map.tile(1, 2), Some(b'T'));
    assert_eq!(map.rows(), ["..@.", "G.TS", "...."]);
    assert_eq!(map.to_text(), MAP);
    let crlf = MAP.replace('\n', "\r\n");
    assert_eq!(
        MovingAiMap::parse(&crlf, Path::new("a.map")).expect("crlf").to_text(),
        MAP
    );
    let no_final_newline = MAP.trim_end();
    assert_eq!(
        MovingAiMap::parse(no_final_newline, Path::new("a.map"))
            .expect("no nl")
            .to_text(),
        MAP
    );
}

#[test]
fn truncated_header_is_an_error() {
    let (err, message) = map_err("type octile\nheight 3\nwidth 4\n");
    assert!(
        matches!(
            err,
            FormatError::TruncatedHeader {
                line: 4,
                expected: "map",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(message.starts_with("maps/bad.map:4: "), "{message}");
}

#[test]
fn bad_header_line_is_an_error() {
    let (err, message) = map_err("type octile\nheigth 3\nwidth 4\nmap\n");
    assert!(matches!(err, FormatError::BadHeader { line: 2, .. }), "{err:?}");
    assert_eq!(message, "maps/bad.map:2: expected `height N`, found `heigth 3`");
}

#[test]
fn wrong_row_width_is_an_error() {
    let (err, message) = map_err("type octile\nheight 3\nwidth 4\nmap\n....\n...\n....\n");
    assert!(
        matches!(
            err,
            FormatError::RowWidth {
                line: 6,
                found: 3,
                width: 4,
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(message, "maps/bad.map:6: row has 3 characters, the header says width 4");
}

#[test]
fn unknown_character_is_an_error() {
    let (err, message) = map_err("type octile\nheight 3\nwidth 4\nmap\n....\n....\n..x.\n");
    assert!(
        matches!(
            err,
            FormatError::UnknownTile {
                line: 7,
                column: 3,
                tile: 'x',
                ..
            }
        ),
        "{err:?}"
    );
    assert!(message.starts_with("maps/bad.map:7: column 3: 'x'"), "{message}");
}

#[test]
fn too_few_and_too_many_rows_are_errors() {
    let (err, message) = map_err("type octile\nheight 3\nwidth 4\nmap\n....\n....\n");
    assert!(
        matches!(
            err,
            FormatError::TooFewRows {
                line: 7,
                found: 2,
                height: 3,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(message.starts_with("maps/bad.map:7: "), "{message}");
    let (err, message) = map_err(&format!("{MAP}....\n"));
    assert!(
        matches!(err, FormatError::TooManyRows { line: 8, height: 3, .. }),
        "{err:?}"
    );
    assert!(message.starts_with("maps/bad.map:8: "), "{message}");
}

#[test]
fn map_too_large_for_the_grid_is_an_error() {
    let row = ".".repeat(300);
    let text = format!(
        "type octile\nheight 300\nwidth 300\nmap\n{}",
        format!("{row}\n").repeat(300)
    );
    let map = MovingAiMap::parse(&text, Path::new("maps/huge.map")).expect("parses");
    let err = map.grid().expect_err("too large");
    assert!(matches!(err, FormatError::MapTooLarge { .. }), "{err:?}");
    assert!(err.to_string().starts_with("maps/huge.map: "), "{err}");
}

const SCEN: &str = "version 1\n\
    0\tsmall.map\t4\t3\t0\t0\t3\t2\t5.00000000\n\
    1\tsmall.map\t4\t3\t1\t1\t0\t2\t4.41421356\n";

fn small_grid() -> HostGrid {
    MovingAiMap::parse(MAP, Path::new("maps/small.map"))
        .and_then(|m| m.grid())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn scen_err(text: &str) -> (FormatError, String) {
    let Err(err) = Scenario::parse(text, Path::new("maps/bad.scen")) else {
        panic!("parse must fail")
    };
    let message = err.to_string();
    (err, message)
}

#[test]
fn small_scen_parses_validates_and_round_trips() {
    let scen = Scenario::parse(SCEN, Path::new("maps/small.scen")).expect("parses");
    assert_eq!(scen.to_text(), SCEN);
    assert_eq!(scen.entries[1].start, Cell::new(1, 1));
    assert_eq!(scen.entries[1].goal, Cell::new(2, 0));
    scen.validate(&small_grid()).expect("valid");
    let instance = scen.instance(&small_grid(), 2).expect("instance");
    assert_eq!(instance.starts(), vec![Cell::new(0, 0), Cell::new(1, 1)]);
    assert_eq!(instance.goals(), vec![Cell::new(2, 3), Cell::new(2, 0)]);
    assert_eq!(scen.instance(&small_grid(), 1).expect("one agent").agents(), 1);
    let v10 = SCEN.replace("version 1\n", "version 1.0\r\n");
    assert_eq!(
        Scenario::parse(&v10, Path::new("a.scen")).expect("1.0").entries,
        scen.entries
    );
}

#[test]
fn bad_version_line_is_an_error() {
    let (err, message) = scen_err(&SCEN.replace("version 1", "version 2"));
    assert!(matches!(err, FormatError::BadVersion { line: 1, .. }), "{err:?}");
    assert_eq!(message, "maps/bad.scen:1: expected `version 1`, found `version 2`");
}

#[test]
fn wrong_field_count_is_an_error() {
    let (err, message) = scen_err(&SCEN.replace("\t5.00000000", ""));
    assert!(
        matches!(err, FormatError::FieldCount { line: 2, found: 8, .. }),
        "{err:?}"
    );
    assert!(message.starts_with("maps/bad.scen:2: "), "{message}");
}

#[test]
fn bad_number_is_an_error() {
    let (err, message) = scen_err(&SCEN.replace("\t4.41421356", "\t4.4x"));
    assert!(
        matches!(
            err,
            FormatError::BadNumber {
                line: 3,
                field: "optimal-length",
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        message,
        "maps/bad.scen:3:25: optimal-length `4.4x` is not a valid number"
    );
    let (err, _) = scen_err(&SCEN.replace("\t1\t1\t0\t2\t", "\t1\t-1\t0\t2\t"));
    assert!(
        matches!(
            err,
            FormatError::BadNumber {
                line: 3,
                field: "start-y",
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn scen_cell_off_the_map_is_an_error() {
    // Off the size the line itself gives.
    let (err, message) = scen_err(&SCEN.replace("\t3\t2\t5.0", "\t4\t2\t5.0"));
    assert!(
        matches!(
            err,
            FormatError::CellOffMap {
                line: 2,
                agent: 0,
                which: "goal",
                x: 4,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(message.starts_with("maps/bad.scen:2: agent 0: goal"), "{message}");
    // Off the grid it is checked against.
    let mut scen = Scenario::parse(SCEN, Path::new("maps/bad.scen")).expect("parses");
    scen.entries[1].start = Cell::new(7, 1);
    let err = scen.validate(&small_grid()).expect_err("off the map");
    assert!(
        matches!(
            err,
            FormatError::CellOffMap {
                line: 3,
                agent: 1,
                which: "start",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().starts_with("maps/bad.scen:3: agent 1: start"), "{err}");
}

#[test]
fn scen_for_another_map_size_is_an_error() {
    let scen = Scenario::parse(&SCEN.replace("\t4\t3\t", "\t5\t3\t"), Path::new("maps/bad.scen")).expect("parses");
    let err = scen.validate(&small_grid()).expect_err("size mismatch");
    assert!(matches!(err, FormatError::MapSizeMismatch { line: 2, .. }), "{err:?}");
    assert!(err.to_string().starts_with("maps/bad.scen:2: "), "{err}");
}

#[test]
fn scen_cell_on_an_obstacle_is_an_error() {
    // (x 2, y 0) is '@' in MAP.
    let scen = Scenario::parse(
        &SCEN.replace("\t1\t1\t0\t2\t", "\t2\t0\t0\t2\t"),
        Path::new("maps/bad.scen"),
    )
    .expect("parses");
    let err = scen.validate(&small_grid()).expect_err("on an obstacle");
    assert!(
        matches!(
            err,
            FormatError::CellBlocked {
                line: 3,
                agent: 1,
                which: "start",
                x: 2,
                y: 0,
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "maps/bad.scen:3: agent 1: start (x 2, y 0) is an obstacle"
    );
}

#[test]
fn more_agents_than_the_scen_holds_is_an_error() {
    let scen = Scenario::parse(SCEN, Path::new("maps/bad.scen")).expect("parses");
    let err = scen.instance(&small_grid(), 3).expect_err("too many");
    assert!(
        matches!(err, FormatError::TooManyAgents { held: 2, asked: 3, .. }),
        "{err:?}"
    );
    assert_eq!(err.to_string(), "maps/bad.scen: scen holds 2 agents, 3 asked");
}

#[test]
fn duplicate_start_or_goal_is_an_error() {
    let scen =
        Scenario::parse(&SCEN.replace("\t0\t2\t4.4", "\t3\t2\t4.4"), Path::new("maps/bad.scen")).expect("parses");
    let err = scen.instance(&small_grid(), 2).expect_err("duplicate goal");
    assert!(
        matches!(
            err,
            FormatError::DuplicateCell {
                line: 3,
                agent: 1,
                other: 0,
                which: "goal",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().starts_with("maps/bad.scen:3: "), "{err}");
    scen.instance(&small_grid(), 1).expect("one agent has no duplicate");
}

#[test]
fn io_error_names_the_file() {
    let err = MovingAiMap::read(Path::new("/nonexistent/x.map")).expect_err("missing");
    assert!(matches!(err, FormatError::Io(_)), "{err:?}");
    assert!(err.to_string().starts_with("/nonexistent/x.map: "), "{err}");
}

#[test]
fn grid_round_trips_through_map_and_files() {
    let mut grid = HostGrid::new(5, 7).expect("grid");
    for (row, col) in [(0, 0), (1, 3), (4, 6), (2, 2), (3, 5)] {
        grid.set_blocked(Cell::new(row, col), true).expect("on the map");
    }
    let map = MovingAiMap::from_grid(&grid);
    assert_eq!(map.grid().expect("fits"), grid);
    assert_eq!(map.tile(1, 3), Some(b'@'));
    assert_eq!(map.tile(1, 4), Some(b'.'));

    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("small.map");
    map.write(&path).expect("write");
    assert_eq!(std::fs::read_to_string(&path).expect("read back"), map.to_text());
    let back = MovingAiMap::read(&path).expect("read");
    assert_eq!(back.grid().expect("fits"), grid);
    assert_eq!(back.path(), path);
    // Only the map itself is left in the folder: no temporary file.
    assert_eq!(std::fs::read_dir(dir.path()).expect("list").count(), 1);

    let instance = Instance::new(
        &grid,
        vec![Cell::new(0, 1), Cell::new(4, 0)],
        vec![Cell::new(4, 5), Cell::new(0, 6)],
    )
    .unwrap();
    let scen = Scenario::from_instance(&instance, "small.map", &grid, &[9.0, 10.0]).expect("scen");
    assert_eq!(scen.entries[0].bucket, 2);
    assert_eq!(scen.entries[1].bucket, 2);
    let scen_path = dir.path().join("small.scen");
    scen.write(&scen_path).expect("write scen");
    let back = Scenario::read(&scen_path).expect("read scen");
    assert_eq!(back.entries, scen.entries);
    assert_eq!(back.instance(&grid, 2).expect("instance"), instance);
    back.validate(&grid).expect("valid");

    let err = Scenario::from_instance(&instance, "small.map", &grid, &[9.0]).expect_err("lengths");
    assert!(matches!(err, FormatError::LengthMismatch { .. }), "{err:?}");
}

#[test]
fn a_long_bad_line_is_cut_in_the_message() {
    let long = format!("type {}", "x".repeat(2_000_000));
    let (err, message) = map_err(&format!("{long}\nheight 1\nwidth 1\nmap\n.\n"));
    assert!(matches!(err, FormatError::BadHeader { line: 1, .. }), "{err:?}");
    assert!(message.len() < 200, "{} bytes: {}", message.len(), &message[..200]);
    assert!(message.ends_with("…` (2000005 characters)"), "{message}");

    let field = "9".repeat(1_000_000) + "x";
    let (err, message) = scen_err(&SCEN.replace("\t4.41421356", &format!("\t{field}")));
    assert!(
        matches!(
            err,
            FormatError::BadNumber {
                line: 3,
                column: 25,
                field: "optimal-length",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(message.len() < 200, "{} bytes", message.len());
    assert!(
        message.starts_with("maps/bad.scen:3:25: optimal-length `999"),
        "{message}"
    );
}

#[test]
fn a_byte_order_mark_is_skipped_and_shown_where_it_is_wrong() {
    let map = MovingAiMap::parse(&format!("\u{feff}{MAP}"), Path::new("maps/bom.map")).expect("parses");
    assert_eq!(map, MovingAiMap::parse(MAP, Path::new("maps/bom.map")).unwrap());
    let scen = Scenario::parse(&format!("\u{feff}{SCEN}"), Path::new("maps/bom.scen")).expect("parses");
    assert_eq!(scen.entries.len(), 2);
    // A mark anywhere else is named, not invisible.
    let (_, message) = map_err("type octile\n\u{feff}height 3\nwidth 4\nmap\n");
    assert_eq!(
        message,
        "maps/bad.map:2: expected `height N`, found `\\u{feff}height 3`"
    );
}

#[test]
fn invalid_utf8_names_the_line_and_byte() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.map");
    std::fs::write(&path, b"type octile\nheight 1\nwidth 3\nmap\n.\xff.\n").unwrap();
    let err = MovingAiMap::read(&path).unwrap_err();
    assert!(
        matches!(
            err,
            FormatError::InvalidUtf8 {
                line: 5,
                column: 2,
                offset: 34,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string()
            .ends_with("bad.map:5: invalid UTF-8 at byte 2 of the line (byte 34 of the file)"),
        "{err}"
    );
    let path = dir.path().join("bad.scen");
    std::fs::write(&path, b"version 1\n\xc3").unwrap();
    let err = Scenario::read(&path).unwrap_err();
    assert!(
        matches!(
            err,
            FormatError::InvalidUtf8 {
                line: 2,
                column: 1,
                offset: 10,
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn a_side_longer_than_a_grid_holds_is_named() {
    let text = format!("type octile\nheight 1\nwidth 65536\nmap\n{}\n", ".".repeat(65536));
    let map = MovingAiMap::parse(&text, Path::new("maps/long.map")).expect("parses");
    let err = map.grid().expect_err("too long");
    assert!(
        matches!(
            err,
            FormatError::SideTooLong {
                side: "width",
                len: 65536,
                max: 65535,
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "maps/long.map: a width of 65536 cells exceeds the grid's longest side of 65535 cells"
    );
    let text = format!("type octile\nheight 1\nwidth 65535\nmap\n{}\n", ".".repeat(65535));
    let map = MovingAiMap::parse(&text, Path::new("maps/long.map")).expect("parses");
    assert_eq!(map.grid().expect("fits").width(), 65535);
}

#[test]
fn an_io_error_states_its_cause_once() {
    let err = MovingAiMap::read(Path::new("/nonexistent/x.map")).unwrap_err();
    assert!(matches!(&err, FormatError::Io(e) if e.op == "read"), "{err:?}");
    assert_eq!(err.to_string(), "/nonexistent/x.map: cannot read");
    let cause = std::error::Error::source(&err).expect("the I/O error is the source");
    assert!(cause.is::<std::io::Error>());
}
