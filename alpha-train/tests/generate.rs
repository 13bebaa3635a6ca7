//! Map generators and instance sampling: sizes, connectivity (against an independent flood
//! fill), determinism, room-map statistics (density, detour, loops between rooms), the mean
//! detour, and instance invariants.

use std::collections::HashSet;

use alpha_core::{Cell, HostGrid, UNREACHABLE, distance_field};
use alpha_train::generate::{
    DoorRule, FreeSpace, GenerateError, MAX_SIZE, MIN_SIZE, MapKind, MazeParams, RandomParams, RoomParams,
    WarehouseParams, free_space, generate, is_connected, maze_map, mean_detour, random_map, room_layout, room_map,
    warehouse_map,
};
use alpha_train::instance::{SampleError, sample_instance};
use proptest::prelude::*;

mod common;
use common::grid_from;

const SIZES: [usize; 5] = [8, 10, 20, 40, 64];

/// The map as rows of `.` (free) and `@` (obstacle).
fn picture(grid: &HostGrid) -> String {
    let mut s = String::new();
    for row in 0..grid.height() {
        for col in 0..grid.width() {
            s.push(if grid.is_free(Cell::new(row as u16, col as u16)) {
                '.'
            } else {
                '@'
            });
        }
        s.push('\n');
    }
    s
}

/// Free-cell count and the size of the region of the first free cell, by a depth-first flood
/// fill that shares no code with the crate.
fn flood(grid: &HostGrid) -> (usize, usize) {
    let (h, w) = (grid.height(), grid.width());
    let free = |r: usize, c: usize| grid.is_free(Cell::new(r as u16, c as u16));
    let all: Vec<(usize, usize)> = (0..h)
        .flat_map(|r| (0..w).map(move |c| (r, c)))
        .filter(|&(r, c)| free(r, c))
        .collect();
    let Some(&first) = all.first() else {
        return (0, 0);
    };
    let mut seen = vec![vec![false; w]; h];
    let mut stack = vec![first];
    seen[first.0][first.1] = true;
    let mut reached = 0;
    while let Some((r, c)) = stack.pop() {
        reached += 1;
        let mut next = vec![];
        if r > 0 {
            next.push((r - 1, c));
        }
        if r + 1 < h {
            next.push((r + 1, c));
        }
        if c > 0 {
            next.push((r, c - 1));
        }
        if c + 1 < w {
            next.push((r, c + 1));
        }
        for (a, b) in next {
            if free(a, b) && !seen[a][b] {
                seen[a][b] = true;
                stack.push((a, b));
            }
        }
    }
    (all.len(), reached)
}

fn density(grid: &HostGrid) -> f64 {
    grid.obstacle_count() as f64 / grid.cell_count() as f64
}

fn check_map(grid: &HostGrid, kind: MapKind, size: usize, seed: u64) {
    assert_eq!(
        (grid.height(), grid.width()),
        (size, size),
        "{kind} {size} seed {seed}: size"
    );
    let (free, reached) = flood(grid);
    assert!(free >= 2, "{kind} {size} seed {seed}: only {free} free cells");
    assert_eq!(
        reached,
        free,
        "{kind} {size} seed {seed}: free space split\n{}",
        picture(grid)
    );
    assert!(is_connected(grid), "{kind} {size} seed {seed}: is_connected disagrees");
}

#[test]
fn every_kind_size_and_seed_gives_a_connected_map_of_that_size() {
    for kind in MapKind::ALL {
        for size in SIZES {
            for seed in 0..6 {
                let grid = generate(kind, size, seed).unwrap();
                check_map(&grid, kind, size, seed);
            }
        }
    }
}

#[test]
fn largest_size_works() {
    for kind in MapKind::ALL {
        let grid = generate(kind, MAX_SIZE, 7).unwrap();
        check_map(&grid, kind, MAX_SIZE, 7);
    }
}

#[test]
fn same_seed_same_map_other_seeds_other_maps() {
    for kind in MapKind::ALL {
        for size in SIZES {
            let maps: Vec<HostGrid> = (0..8).map(|seed| generate(kind, size, seed).unwrap()).collect();
            for (seed, map) in maps.iter().enumerate() {
                assert_eq!(
                    map,
                    &generate(kind, size, seed as u64).unwrap(),
                    "{kind} {size} seed {seed}"
                );
            }
            let distinct: HashSet<String> = maps.iter().map(picture).collect();
            // Tiny warehouses have few layouts; everything else must differ for every seed.
            let wanted = if kind == MapKind::Warehouse && size <= 10 {
                2
            } else {
                maps.len()
            };
            assert!(
                distinct.len() >= wanted,
                "{kind} {size}: only {} distinct maps of 8",
                distinct.len()
            );
        }
    }
}

/// Pins a few maps: a change here means the same seed now gives a different map (a new
/// generator version, or a platform difference). Update deliberately.
#[test]
fn maps_are_pinned() {
    fn fingerprint(grid: &HostGrid) -> u64 {
        // FNV-1a over the picture.
        picture(grid).bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        })
    }
    let got: Vec<(MapKind, usize)> = MapKind::ALL
        .into_iter()
        .map(|kind| (kind, generate(kind, 40, 1).unwrap().obstacle_count()))
        .collect();
    let prints: Vec<u64> = MapKind::ALL
        .into_iter()
        .map(|kind| fingerprint(&generate(kind, 40, 1).unwrap()))
        .collect();
    eprintln!("obstacles on 40 × 40, seed 1: {got:?}\nfingerprints: {prints:#x?}");
    assert_eq!(prints, PINNED);
}

/// Room (paper's doors), room-tree (the earlier room generator's maps, unchanged), random,
/// warehouse, maze.
const PINNED: [u64; 5] = [
    0x0b9f_2c33_580e_460b,
    0x1ef6_ba64_b061_46c5,
    0x05f4_0a67_d757_8e6b,
    0xb596_83a9_6da9_73e5,
    0x861a_16c2_ef2f_30e5,
];

#[test]
fn room_maps_look_like_rooms() {
    for size in [20, 40, 60, 64] {
        let densities: Vec<f64> = (0..20)
            .map(|seed| density(&generate(MapKind::Room, size, seed).unwrap()))
            .collect();
        let mean = densities.iter().sum::<f64>() / densities.len() as f64;
        let (lo, hi) = densities
            .iter()
            .fold((1.0f64, 0.0f64), |(lo, hi), d| (lo.min(*d), hi.max(*d)));
        eprintln!("room {size}×{size}: obstacle density mean {mean:.3}, min {lo:.3}, max {hi:.3}");
        assert!(
            (0.1..=0.4).contains(&lo) && (0.1..=0.4).contains(&hi),
            "room {size}: {lo}..{hi}"
        );
        if size >= 40 {
            assert!((0.15..=0.3).contains(&mean), "room {size}: mean density {mean}");
        }
    }
    for seed in 0..10 {
        let grid = generate(MapKind::Room, 40, seed).unwrap();
        let n = grid.height();
        // Border walls all round.
        for i in 0..n as u16 {
            let last = n as u16 - 1;
            for cell in [Cell::new(0, i), Cell::new(last, i), Cell::new(i, 0), Cell::new(i, last)] {
                assert!(!grid.is_free(cell), "seed {seed}: border cell {cell:?} is free");
            }
        }
        // Interior walls: some interior cells are obstacles, in runs of at least 3.
        let interior_wall_runs = (1..n - 1)
            .filter(|&r| (1..n - 3).any(|c| (c..c + 3).all(|c| !grid.is_free(Cell::new(r as u16, c as u16)))))
            .count();
        assert!(
            interior_wall_runs >= 2,
            "seed {seed}: no interior walls\n{}",
            picture(&grid)
        );
    }
}

/// Rooms over 40 seeds per side: the paper's doors (the default) give connected maps with
/// short detours and loops between rooms; the tree variant gives no loop and longer detours.
#[test]
fn room_doors_make_loops_and_short_detours() {
    const SEEDS: u64 = 40;
    const PAIRS: usize = 300;
    let tree = RoomParams {
        doors: DoorRule::Tree,
        ..RoomParams::default()
    };
    for size in [20, 40, 60] {
        let (mut detour, mut tree_detour, mut cycles, mut with_loops, mut obstacles) = (0.0, 0.0, 0, 0, 0.0);
        for seed in 0..SEEDS {
            let layout = room_layout(size, seed, &RoomParams::default()).unwrap();
            check_map(&layout.grid, MapKind::Room, size, seed);
            assert_eq!(layout, room_layout(size, seed, &RoomParams::default()).unwrap());
            assert_eq!(layout.grid, generate(MapKind::Room, size, seed).unwrap());
            let loops = layout.independent_cycles();
            cycles += loops;
            with_loops += usize::from(loops >= 1);
            detour += mean_detour(&layout.grid, PAIRS, seed).unwrap();
            obstacles += density(&layout.grid);

            let tree_layout = room_layout(size, seed, &tree).unwrap();
            check_map(&tree_layout.grid, MapKind::RoomTree, size, seed);
            assert_eq!(tree_layout.grid, generate(MapKind::RoomTree, size, seed).unwrap());
            assert_eq!(tree_layout.independent_cycles(), 0, "tree {size} seed {seed}");
            assert_eq!(
                tree_layout.doors.len() + 1,
                tree_layout.rooms,
                "tree {size} seed {seed}"
            );
            tree_detour += mean_detour(&tree_layout.grid, PAIRS, seed).unwrap();
        }
        let maps = SEEDS as f64;
        let (detour, tree_detour) = (detour / maps, tree_detour / maps);
        eprintln!(
            "room {size}×{size}, {SEEDS} seeds: mean detour {detour:.3} (tree {tree_detour:.3}), \
             independent cycles {:.2} a map, {with_loops} maps with loops, obstacle density {:.3}",
            cycles as f64 / maps,
            obstacles / maps
        );
        assert!(
            detour < tree_detour,
            "room {size}: detour {detour} against tree {tree_detour}"
        );
        if size == 40 {
            assert!(detour <= 1.65, "room 40: mean detour {detour}");
        }
        if size >= 40 {
            assert!(
                4 * with_loops >= 3 * SEEDS as usize,
                "room {size}: {with_loops} maps with loops"
            );
        }
    }
}

#[test]
fn mean_detour_is_path_over_manhattan() {
    let open = HostGrid::new(12, 9).unwrap();
    assert_eq!(mean_detour(&open, 100, 3), Some(1.0));
    // A U of 7 cells: from one tip to the other is 2 by Manhattan distance, 6 by the path. Over
    // its 42 ordered pairs the ratio averages 76/63 ≈ 1.206.
    let u = grid_from(&[".@.", ".@.", "..."]);
    let detour = mean_detour(&u, 4000, 1).unwrap();
    assert!((detour - 76.0 / 63.0).abs() < 0.03, "{detour}");
    assert_eq!(mean_detour(&u, 4000, 1), Some(detour), "not deterministic");
    assert_eq!(mean_detour(&u, 0, 1), None);
    let single = grid_from(&["@.@"]);
    assert_eq!(mean_detour(&single, 10, 1), None);
    // Two cells that cannot reach each other: no pair to measure.
    let split = grid_from(&[".@."]);
    assert_eq!(mean_detour(&split, 10, 1), None);
}

#[test]
fn random_density_is_roughly_the_parameter() {
    for density_param in [0.0, 0.1, 0.2, 0.3] {
        let grid = random_map(64, 3, &RandomParams { density: density_param }).unwrap();
        check_map(&grid, MapKind::Random, 64, 3);
        let d = density(&grid);
        // Cut-off pockets are filled, so the result may exceed the parameter a little.
        assert!(
            d >= density_param - 0.03 && d <= density_param + 0.08,
            "density {density_param}: got {d}"
        );
    }
    assert_eq!(
        density(&random_map(20, 1, &RandomParams { density: 0.0 }).unwrap()),
        0.0
    );
    // Very dense: still one region of at least 2 cells.
    for seed in 0..10 {
        let grid = random_map(8, seed, &RandomParams { density: 0.95 }).unwrap();
        check_map(&grid, MapKind::Random, 8, seed);
    }
}

#[test]
fn warehouse_and_maze_parameters() {
    let wide = MazeParams {
        corridor_width: 2,
        loop_fraction: 0.0,
    };
    for seed in 0..5 {
        check_map(&maze_map(31, seed, &wide).unwrap(), MapKind::Maze, 31, seed);
        let grid = warehouse_map(
            30,
            seed,
            &WarehouseParams {
                shelf_depth: 1,
                min_shelf_length: 5,
                max_shelf_length: 5,
                aisle_width: 2,
                margin: 1,
            },
        )
        .unwrap();
        check_map(&grid, MapKind::Warehouse, 30, seed);
    }
    // A perfect maze (no loops) with 1-wide corridors on 9 × 9: 4 × 4 lattice rooms, 15 passages.
    let perfect = maze_map(
        9,
        0,
        &MazeParams {
            corridor_width: 1,
            loop_fraction: 0.0,
        },
    )
    .unwrap();
    assert_eq!(perfect.free_count(), 16 + 15);
    // Warehouse: free margin all round, shelves inside.
    let grid = generate(MapKind::Warehouse, 40, 2).unwrap();
    for i in 0..40u16 {
        for cell in [
            Cell::new(0, i),
            Cell::new(1, i),
            Cell::new(i, 0),
            Cell::new(i, 39),
            Cell::new(38, i),
        ] {
            assert!(grid.is_free(cell), "margin cell {cell:?} is blocked");
        }
    }
    assert!(density(&grid) > 0.3, "warehouse density {}", density(&grid));
}

#[test]
fn bad_requests_are_errors() {
    for kind in MapKind::ALL {
        for size in [0, 1, MIN_SIZE - 1, MAX_SIZE + 1] {
            assert!(
                matches!(generate(kind, size, 0), Err(GenerateError::SizeOutOfRange { .. })),
                "{kind} {size}"
            );
        }
    }
    let bad_density = random_map(20, 0, &RandomParams { density: 1.0 });
    assert!(matches!(bad_density, Err(GenerateError::InvalidParameter { .. })));
    assert!(random_map(20, 0, &RandomParams { density: f64::NAN }).is_err());
    let bad_room = RoomParams {
        segment_removal: 1.5,
        ..RoomParams::default()
    };
    assert!(room_map(20, 0, &bad_room).is_err());
    assert!(
        room_map(
            20,
            0,
            &RoomParams {
                line_spacing: 0,
                ..RoomParams::default()
            }
        )
        .is_err()
    );
    assert!(
        maze_map(
            10,
            0,
            &MazeParams {
                corridor_width: 4,
                loop_fraction: 0.1
            }
        )
        .is_err()
    );
    assert!(
        maze_map(
            11,
            0,
            &MazeParams {
                corridor_width: 4,
                loop_fraction: 0.1
            }
        )
        .is_ok()
    );
    assert!(
        maze_map(
            20,
            0,
            &MazeParams {
                corridor_width: 0,
                loop_fraction: 0.1
            }
        )
        .is_err()
    );
    let roomy = WarehouseParams {
        margin: 4,
        ..WarehouseParams::default()
    };
    assert!(warehouse_map(8, 0, &roomy).is_err());
    let err = generate(MapKind::Room, 300, 0).unwrap_err().to_string();
    assert!(err.contains("300") && err.contains("8..=256"), "{err}");
}

#[test]
fn map_kind_names() {
    for kind in MapKind::ALL {
        assert_eq!(kind.to_string().parse::<MapKind>().unwrap(), kind);
    }
    assert_eq!("Warehouse".parse::<MapKind>().unwrap(), MapKind::Warehouse);
    assert_eq!(MapKind::Room.to_string(), "room");
    let err = "city".parse::<MapKind>().unwrap_err();
    assert_eq!(err, GenerateError::UnknownKind("city".to_owned()));
    assert!(err.to_string().contains("room, room-tree, random, warehouse or maze"));
    assert_eq!("room-tree".parse::<MapKind>().unwrap(), MapKind::RoomTree);
    assert_eq!(serde_json::to_string(&MapKind::RoomTree).unwrap(), "\"room-tree\"");
}

#[allow(clippy::unwrap_used, reason = "a test helper: a failure is a test failure")]
fn check_instance(grid: &HostGrid, agents: usize, seed: u64) {
    let instance = sample_instance(grid, agents, seed).unwrap();
    assert_eq!(instance.agents(), agents);
    assert_eq!(instance.goals().len(), agents);
    let starts: HashSet<Cell> = instance.starts().iter().copied().collect();
    let goals: HashSet<Cell> = instance.goals().iter().copied().collect();
    assert_eq!(starts.len(), agents, "starts not distinct");
    assert_eq!(goals.len(), agents, "goals not distinct");
    let mut dist = vec![0; grid.cell_count()];
    let mut queue = vec![0; grid.cell_count()];
    for (start, goal) in instance.starts().iter().zip(instance.goals()) {
        assert!(grid.is_free(*start) && grid.is_free(*goal));
        assert_ne!(start, goal);
        distance_field(grid, *start, &mut dist, &mut queue).unwrap();
        assert_ne!(
            dist[grid.index(*goal).unwrap()],
            UNREACHABLE,
            "{goal:?} unreachable from {start:?}"
        );
    }
    assert_eq!(
        instance,
        sample_instance(grid, agents, seed).unwrap(),
        "not deterministic"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn generated_maps_hold_their_invariants(
        kind in prop::sample::select(MapKind::ALL.to_vec()),
        size in MIN_SIZE..=72usize,
        seed in any::<u64>(),
    ) {
        let grid = generate(kind, size, seed).unwrap();
        check_map(&grid, kind, size, seed);
        prop_assert_eq!(&grid, &generate(kind, size, seed).unwrap());
    }

    #[test]
    fn sampled_instances_hold_their_invariants(
        kind in prop::sample::select(MapKind::ALL.to_vec()),
        size in prop::sample::select(vec![8usize, 12, 20, 32]),
        fill in 0.0..=1.0f64,
        map_seed in any::<u64>(),
        seed in any::<u64>(),
    ) {
        let grid = generate(kind, size, map_seed).unwrap();
        // From one agent up to every free cell holding an agent.
        let agents = 1 + (fill * (grid.free_count() - 1) as f64) as usize;
        check_instance(&grid, agents, seed);
    }
}

#[test]
fn instances_on_split_maps_stay_in_their_region() {
    // Two regions of 2 and 3 cells, and a lone free cell that cannot be used.
    let rows = ["..@...", "@@@@@@", "@@.@@@"];
    let mut grid = HostGrid::new(3, 6).unwrap();
    for (r, line) in rows.iter().enumerate() {
        for (c, ch) in line.bytes().enumerate() {
            grid.set_blocked(Cell::new(r as u16, c as u16), ch == b'@').unwrap();
        }
    }
    assert!(!is_connected(&grid));
    assert_eq!(free_space(&grid), FreeSpace::Split { regions: 3 });
    assert_eq!(free_space(&grid).to_string(), "split into 3 regions");
    for seed in 0..50 {
        check_instance(&grid, 5, seed);
        check_instance(&grid, 1, seed);
    }
    assert_eq!(
        sample_instance(&grid, 6, 0),
        Err(SampleError::TooFewFreeCells { agents: 6, usable: 5 })
    );
}

#[test]
fn sampling_errors_and_edge_cases() {
    let grid = generate(MapKind::Maze, 9, 0).unwrap();
    let free = grid.free_count();
    check_instance(&grid, free, 3);
    let err = sample_instance(&grid, free + 1, 3).unwrap_err();
    assert_eq!(
        err,
        SampleError::TooFewFreeCells {
            agents: free + 1,
            usable: free
        }
    );
    assert!(err.to_string().contains(&format!("{free} free cells")), "{err}");
    assert_eq!(sample_instance(&grid, 0, 3).unwrap().agents(), 0);
    let blocked = {
        let mut g = HostGrid::new(2, 2).unwrap();
        for i in 0..4 {
            g.set_blocked(g.cell(i).unwrap(), true).unwrap();
        }
        g
    };
    assert!(!is_connected(&blocked));
    assert_eq!(free_space(&blocked), FreeSpace::NoFreeCell);
    assert_eq!(free_space(&blocked).to_string(), "no free cell");
    assert_eq!(free_space(&grid), FreeSpace::Connected);
    assert!(sample_instance(&blocked, 1, 0).is_err());
    // Different seeds give different instances.
    let room = generate(MapKind::Room, 40, 1).unwrap();
    let a = sample_instance(&room, 16, 1).unwrap();
    let b = sample_instance(&room, 16, 2).unwrap();
    assert_ne!(a, b);
}
