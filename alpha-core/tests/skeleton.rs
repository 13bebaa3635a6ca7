//! Skeletons and map-graph nodes: hand-drawn maps, invariants on random maps, capacities, and
//! every shared MovingAI map.

mod common;

use alpha_core::capacity::MAX_MAP_NODES;
use alpha_core::skeleton::{SCRATCH_BYTES_PER_CELL, SKELETON_BYTES_PER_CELL};
use alpha_core::{Cell, Error, HostGrid, MapGraph, SkeletonScratch, Thinning, skeletonize};
use common::{map_paths, maps_dir, read_movingai};
use proptest::prelude::*;

const BOTH: [Thinning; 2] = [Thinning::MedialAxis, Thinning::ZhangSuen];

/// A map drawn in ASCII: `.` free, anything else (`#`) blocked; blank lines and indentation
/// ignored.
fn parse(ascii: &str) -> HostGrid {
    let rows: Vec<&str> = ascii.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let width = rows[0].len();
    let mut grid = HostGrid::new(rows.len(), width).unwrap();
    for (r, line) in rows.iter().enumerate() {
        assert_eq!(line.len(), width, "ragged map row {r}");
        for (c, ch) in line.bytes().enumerate() {
            grid.set_blocked(Cell::new(r as u16, c as u16), ch != b'.').unwrap();
        }
    }
    grid
}

/// The skeleton (one byte a cell) and the graph.
fn run(grid: &HostGrid, thinning: Thinning) -> (Vec<u8>, MapGraph) {
    let cells = grid.cell_count();
    let mut skeleton = vec![0u8; cells];
    let (mut distance, mut order) = (vec![0u16; cells], vec![0u16; cells]);
    let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
    let graph = MapGraph::build(grid, thinning, &mut skeleton, &mut scratch).unwrap();
    (skeleton, graph)
}

/// `#` obstacle, `.` free, `+` skeleton, `O` node.
fn picture(grid: &HostGrid, skeleton: &[u8], graph: &MapGraph) -> String {
    let mut out = String::new();
    for r in 0..grid.height() {
        for c in 0..grid.width() {
            let cell = Cell::new(r as u16, c as u16);
            let i = grid.index(cell).unwrap();
            out.push(if graph.nodes().contains(&cell) {
                'O'
            } else if skeleton[i] != 0 {
                '+'
            } else if grid.is_free(cell) {
                '.'
            } else {
                '#'
            });
        }
        out.push('\n');
    }
    out
}

/// The eight neighbours of cell `i` on the map, clockwise from north; `None` off the map.
fn neighbours8(grid: &HostGrid, i: usize) -> [Option<usize>; 8] {
    let (w, h) = (grid.width() as isize, grid.height() as isize);
    let (r, c) = (i as isize / w, i as isize % w);
    let offsets = [(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)];
    offsets.map(|(dr, dc)| {
        let (rr, cc) = (r + dr, c + dc);
        (rr >= 0 && rr < h && cc >= 0 && cc < w).then(|| (rr * w + cc) as usize)
    })
}

/// Components of the set `member` (one flag a cell) under 8- or 4-connectivity: a label per
/// cell (`usize::MAX` outside the set) and the count.
fn components(grid: &HostGrid, member: &[bool], eight: bool) -> (Vec<usize>, usize) {
    let mut label = vec![usize::MAX; member.len()];
    let mut count = 0;
    for s in 0..member.len() {
        if !member[s] || label[s] != usize::MAX {
            continue;
        }
        label[s] = count;
        let mut stack = vec![s];
        while let Some(i) = stack.pop() {
            for (k, j) in neighbours8(grid, i).into_iter().enumerate() {
                let Some(j) = j else { continue };
                if (eight || k % 2 == 0) && member[j] && label[j] == usize::MAX {
                    label[j] = count;
                    stack.push(j);
                }
            }
        }
        count += 1;
    }
    (label, count)
}

/// Holes of the set: 4-connected components of its complement that do not touch the map edge
/// (off-map is background).
fn holes(grid: &HostGrid, member: &[bool]) -> usize {
    let background: Vec<bool> = member.iter().map(|m| !m).collect();
    let (label, count) = components(grid, &background, false);
    let mut touches_edge = vec![false; count];
    for i in 0..member.len() {
        if label[i] != usize::MAX && neighbours8(grid, i).iter().step_by(2).any(Option::is_none) {
            touches_edge[label[i]] = true;
        }
    }
    touches_edge.iter().filter(|t| !**t).count()
}

/// Simple point test written from the definition (not Yokoi's formula): the foreground
/// neighbours form one 8-connected group and the background neighbours 4-adjacent to the centre
/// lie in one 4-connected group of the background ring (off-map counts as background).
fn is_simple(fg: [bool; 8]) -> bool {
    // Components of the foreground ring: neighbours k, k+1 are adjacent; so are k, k+2 when k is
    // a side (even), through the shared corner of the 3 × 3 window.
    let fg_groups = ring_groups(fg, true);
    let bg: [bool; 8] = fg.map(|f| !f);
    // Background: adjacent only when 4-adjacent, i.e. consecutive in the ring; count the groups
    // that contain a side neighbour.
    let bg_groups = ring_groups_touching_side(bg);
    fg_groups == 1 && bg_groups == 1
}

fn ring_groups(set: [bool; 8], eight: bool) -> usize {
    let mut label = [usize::MAX; 8];
    let mut count = 0;
    for s in 0..8 {
        if !set[s] || label[s] != usize::MAX {
            continue;
        }
        let mut stack = vec![s];
        label[s] = count;
        while let Some(k) = stack.pop() {
            let mut adjacent = vec![(k + 1) % 8, (k + 7) % 8];
            if eight && k % 2 == 0 {
                adjacent.extend([(k + 2) % 8, (k + 6) % 8]);
            }
            for j in adjacent {
                if set[j] && label[j] == usize::MAX {
                    label[j] = count;
                    stack.push(j);
                }
            }
        }
        count += 1;
    }
    count
}

fn ring_groups_touching_side(set: [bool; 8]) -> usize {
    let mut seen = [false; 8];
    let mut count = 0;
    for s in (0..8).step_by(2) {
        if !set[s] || seen[s] {
            continue;
        }
        count += 1;
        let mut stack = vec![s];
        seen[s] = true;
        while let Some(k) = stack.pop() {
            for j in [(k + 1) % 8, (k + 7) % 8] {
                if set[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    count
}

/// The invariants every skeleton and graph must meet.
fn check(grid: &HostGrid, thinning: Thinning, skeleton: &[u8], graph: &MapGraph) {
    let cells = grid.cell_count();
    let free: Vec<bool> = (0..cells).map(|i| grid.is_free_index(i)).collect();
    let skel: Vec<bool> = skeleton.iter().map(|p| *p != 0).collect();
    let shown = || picture(grid, skeleton, graph);
    assert!(
        skeleton.iter().all(|p| *p <= 1),
        "{thinning:?}: skeleton bytes are 0 or 1"
    );
    for i in 0..cells {
        assert!(
            !skel[i] || free[i],
            "{thinning:?}: skeleton pixel {i} on an obstacle\n{}",
            shown()
        );
    }
    // One non-empty 8-connected skeleton per 8-connected free region.
    let (region, regions) = components(grid, &free, true);
    let (piece, _) = components(grid, &skel, true);
    for r in 0..regions {
        let pieces: std::collections::BTreeSet<usize> = (0..cells)
            .filter(|i| region[*i] == r && skel[*i])
            .map(|i| piece[i])
            .collect();
        assert_eq!(
            pieces.len(),
            1,
            "{thinning:?}: free region {r} has {} skeleton pieces\n{}",
            pieces.len(),
            shown()
        );
    }
    // Every 4-connected free region keeps a skeleton pixel.
    let (region4, regions4) = components(grid, &free, false);
    for r in 0..regions4 {
        assert!(
            (0..cells).any(|i| region4[i] == r && skel[i]),
            "{thinning:?}: 4-region {r} lost\n{}",
            shown()
        );
    }
    // Holes kept.
    assert_eq!(
        holes(grid, &skel),
        holes(grid, &free),
        "{thinning:?}: holes changed\n{}",
        shown()
    );
    // Thin: every pixel is an end point or not simple.
    for i in (0..cells).filter(|i| skel[*i]) {
        let fg = neighbours8(grid, i).map(|j| j.is_some_and(|j| skel[j]));
        let degree = fg.iter().filter(|f| **f).count();
        assert!(
            degree <= 1 || !is_simple(fg),
            "{thinning:?}: pixel {i} could be removed\n{}",
            shown()
        );
    }
    // Nodes: skeleton pixels, strictly increasing row-major, at least one per skeleton piece.
    for n in graph.nodes() {
        assert!(
            skel[grid.index(*n).unwrap()],
            "{thinning:?}: node {n:?} off the skeleton\n{}",
            shown()
        );
    }
    assert!(
        graph.nodes().windows(2).all(|w| w[0] < w[1]),
        "{thinning:?}: nodes not sorted"
    );
    for r in 0..regions {
        assert!(
            graph.nodes().iter().any(|n| region[grid.index(*n).unwrap()] == r),
            "{thinning:?}: free region {r} without a node\n{}",
            shown()
        );
    }
    // Deterministic, and the two-step API gives the same nodes.
    let (again, graph_again) = run(grid, thinning);
    assert_eq!(again, skeleton);
    assert_eq!(&graph_again, graph);
    let (mut distance, mut order) = (vec![7u16; cells], vec![9u16; cells]);
    let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
    let mut out = vec![5u8; cells + 3];
    let count = skeletonize(grid, thinning, &mut out, &mut scratch).unwrap();
    assert_eq!(&out[..cells], skeleton);
    assert_eq!(&out[cells..], &[5, 5, 5], "bytes past the map left alone");
    assert_eq!(count, skel.iter().filter(|s| **s).count());
    assert_eq!(MapGraph::from_skeleton(grid, skeleton, &mut scratch).unwrap(), *graph);
}

/// Skeleton pixels with at most one (leaf) and at least three (branch) skeleton neighbours.
fn leaves_and_branches(grid: &HostGrid, skeleton: &[u8]) -> (usize, usize) {
    let (mut leaves, mut branches) = (0, 0);
    for i in (0..grid.cell_count()).filter(|i| skeleton[*i] != 0) {
        let degree = neighbours8(grid, i)
            .into_iter()
            .flatten()
            .filter(|j| skeleton[*j] != 0)
            .count();
        if degree <= 1 {
            leaves += 1;
        } else if degree >= 3 {
            branches += 1;
        }
    }
    (leaves, branches)
}

/// The picture with the node pixels (before merging) as `o` and the nodes as `O`.
fn picture_with_node_pixels(grid: &HostGrid, skeleton: &[u8], graph: &MapGraph) -> String {
    let mut pic = picture(grid, skeleton, graph).into_bytes();
    for i in 0..grid.cell_count() {
        let degree = neighbours8(grid, i)
            .into_iter()
            .flatten()
            .filter(|j| skeleton[*j] != 0)
            .count();
        let at = i + i / grid.width();
        if skeleton[i] != 0 && degree != 2 && pic[at] == b'+' {
            pic[at] = b'o';
        }
    }
    String::from_utf8(pic).unwrap()
}

/// Runs both thinnings on a hand-drawn map, checks the invariants, prints the pictures and
/// returns the node counts (medial axis, Zhang–Suen).
fn hand_drawn(name: &str, map: &str) -> (HostGrid, [MapGraph; 2]) {
    let grid = parse(map);
    let graphs = BOTH.map(|thinning| {
        let (skeleton, graph) = run(&grid, thinning);
        println!(
            "{name}, {thinning:?}: {} nodes, (leaf, branch) pixels {:?}\n{}",
            graph.len(),
            leaves_and_branches(&grid, &skeleton),
            picture_with_node_pixels(&grid, &skeleton, &graph)
        );
        check(&grid, thinning, &skeleton, &graph);
        graph
    });
    (grid, graphs)
}

fn counts(graphs: &[MapGraph; 2]) -> [usize; 2] {
    [graphs[0].len(), graphs[1].len()]
}

fn cells(list: &[(u16, u16)]) -> Vec<Cell> {
    list.iter().map(|&(r, c)| Cell::new(r, c)).collect()
}

#[test]
fn corridors_have_two_leaves() {
    let (_, g) = hand_drawn("corridor 1 wide", CORRIDOR_1);
    for graph in &g {
        assert_eq!(graph.nodes(), cells(&[(1, 1), (1, 10)]));
    }
    let (_, g) = hand_drawn("vertical corridor 1 wide", VERTICAL_CORRIDOR);
    for graph in &g {
        assert_eq!(graph.nodes(), cells(&[(1, 1), (5, 1)]));
    }
    // The medial axis branches into the four corners; each short corner branch merges with its
    // end of the middle line, so two nodes remain, on the middle row.
    let (_, g) = hand_drawn("corridor 3 wide", CORRIDOR_3);
    assert_eq!(counts(&g), [2, 2]);
    for graph in &g {
        assert!(graph.nodes().iter().all(|n| n.row == 2), "{:?}", graph.nodes());
    }
}

#[test]
fn t_junction_has_three_leaves_and_a_branch() {
    let (_, g) = hand_drawn("T junction", T_JUNCTION);
    assert_eq!(counts(&g), [4, 4]);
    for graph in &g {
        // The branch node sits where the stem meets the bar.
        assert!(graph.nodes().contains(&Cell::new(3, 8)), "{:?}", graph.nodes());
    }
}

#[test]
fn plus_has_four_leaves_and_a_branch() {
    let (_, g) = hand_drawn("plus", PLUS);
    assert_eq!(counts(&g), [5, 5]);
    for graph in &g {
        assert!(graph.nodes().contains(&Cell::new(6, 8)), "{:?}", graph.nodes());
    }
}

#[test]
fn two_rooms_joined_by_a_door() {
    // Medial axis: an X in the left room whose centre joins the door line, a line with an X at
    // each end in the right room: 4 corner leaves and 3 branch nodes. Zhang–Suen: one line
    // through the door, 2 leaves.
    let (_, g) = hand_drawn("two rooms and a door", TWO_ROOMS);
    assert_eq!(counts(&g), [7, 2]);
    for graph in &g {
        let left = graph.nodes().iter().filter(|n| n.col < 6).count();
        let right = graph.nodes().iter().filter(|n| n.col > 6).count();
        assert!(
            left >= 1 && right >= 1,
            "a node on each side of the door: {:?}",
            graph.nodes()
        );
    }
}

#[test]
fn open_room() {
    // 8 × 12 room. Medial axis: the middle line with branches into the four corners, 4 corner
    // leaves + 2 branch nodes. Zhang–Suen: a short middle line, 2 leaves.
    let (_, g) = hand_drawn("open room", OPEN_ROOM);
    assert_eq!(counts(&g), [6, 2]);
    assert_eq!(g[0].nodes(), cells(&[(1, 1), (1, 12), (5, 4), (5, 9), (8, 1), (8, 12)]));
}

#[test]
fn room_with_a_pillar_keeps_the_loop() {
    // Medial axis: the loop around the pillar plus four corner branches; the two junctions on the
    // wider right side touch and merge: 4 leaves + 3 branch nodes. Zhang–Suen: the loop alone,
    // no branch or leaf pixel, so its first pixel is its one node.
    let (grid, g) = hand_drawn("room with a pillar", PILLAR);
    assert_eq!(counts(&g), [7, 1]);
    for thinning in BOTH {
        let (skeleton, _) = run(&grid, thinning);
        let skel: Vec<bool> = skeleton.iter().map(|p| *p != 0).collect();
        assert_eq!(holes(&grid, &skel), 1, "{thinning:?} loop around the pillar");
    }
    assert_eq!(g[1].nodes(), cells(&[(2, 3)]));
}

#[test]
fn small_regions_and_loops() {
    // A single free cell, a 2 × 2 block, a ring one cell wide, a diagonal pair: each gets one node.
    let (_, g) = hand_drawn("single cell", "###\n#.#\n###");
    assert_eq!(counts(&g), [1, 1]);
    let (_, g) = hand_drawn("2 x 2 block", "####\n#..#\n#..#\n####");
    assert_eq!(counts(&g), [1, 1]);
    let (_, g) = hand_drawn("ring", RING);
    assert_eq!(counts(&g), [1, 1]);
    let (_, g) = hand_drawn("diagonal pair", "####\n#.##\n##.#\n####");
    assert_eq!(counts(&g), [1, 1]);
    let (_, g) = hand_drawn("two regions", "#####\n#.#.#\n#####");
    assert_eq!(counts(&g), [2, 2]);
    let (_, g) = hand_drawn("no free cell", "###\n###");
    assert!(g.iter().all(MapGraph::is_empty));
    let (_, g) = hand_drawn("all free, no border", "....\n....");
    assert!(g.iter().all(|graph| !graph.is_empty()));
}

#[test]
fn more_nodes_than_the_capacity_is_an_error() {
    // Isolated free cells at even rows and columns: one node each.
    let lattice = |height: usize, width: usize| {
        let mut grid = HostGrid::new(height, width).unwrap();
        for r in 0..height {
            for c in 0..width {
                grid.set_blocked(Cell::new(r as u16, c as u16), r % 2 == 1 || c % 2 == 1)
                    .unwrap();
            }
        }
        grid
    };
    let cells = 66 * 64;
    let mut skeleton = vec![0u8; cells];
    let (mut distance, mut order) = (vec![0u16; cells], vec![0u16; cells]);
    let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
    for thinning in BOTH {
        let exactly = MapGraph::build(&lattice(64, 64), thinning, &mut skeleton, &mut scratch).unwrap();
        assert_eq!(exactly.len(), MAX_MAP_NODES);
        let over = MapGraph::build(&lattice(66, 64), thinning, &mut skeleton, &mut scratch);
        let Err(Error::TooManyMapNodes { nodes, capacity }) = over else {
            panic!("{over:?}");
        };
        assert_eq!(capacity, MAX_MAP_NODES);
        // The lattice's nodes grow with its rows: two more rows, more nodes than fit.
        assert!(
            nodes > MAX_MAP_NODES && nodes <= MAX_MAP_NODES * 66 / 64 + 64,
            "{nodes}"
        );
        let message = over.unwrap_err().to_string();
        assert!(message.contains(&format!("{nodes} graph nodes")), "{message}");
        assert!(message.contains("1024"), "{message}");
    }
}

#[test]
fn short_buffers_are_errors() {
    let grid = parse(OPEN_ROOM);
    let cells = grid.cell_count();
    let too_small = |got| Some(Error::BufferTooSmall { needed: cells, got });
    for thinning in BOTH {
        let (mut distance, mut order) = (vec![0u16; cells], vec![0u16; cells]);
        let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
        let mut short = vec![0u8; cells - 1];
        assert_eq!(
            skeletonize(&grid, thinning, &mut short, &mut scratch).err(),
            too_small(cells - 1)
        );
        assert_eq!(
            MapGraph::build(&grid, thinning, &mut short, &mut scratch).err(),
            too_small(cells - 1)
        );
        assert_eq!(
            MapGraph::from_skeleton(&grid, &short, &mut scratch).err(),
            too_small(cells - 1)
        );

        let mut skeleton = vec![0u8; cells];
        for (d, o) in [(cells - 1, cells), (cells, 0)] {
            let (mut distance, mut order) = (vec![0u16; d], vec![0u16; o]);
            let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
            assert_eq!(scratch.cells(), d.min(o));
            assert_eq!(
                skeletonize(&grid, thinning, &mut skeleton, &mut scratch).err(),
                too_small(d.min(o))
            );
            assert_eq!(
                MapGraph::build(&grid, thinning, &mut skeleton, &mut scratch).err(),
                too_small(d.min(o))
            );
        }
    }
    // A skeleton pixel on an obstacle is rejected.
    let mut skeleton = vec![0u8; cells];
    skeleton[0] = 1;
    let (mut distance, mut order) = (vec![0u16; cells], vec![0u16; cells]);
    let mut scratch = SkeletonScratch::new(&mut distance, &mut order);
    assert_eq!(
        MapGraph::from_skeleton(&grid, &skeleton, &mut scratch),
        Err(Error::CellBlocked(Cell::new(0, 0)))
    );
    assert_eq!(SCRATCH_BYTES_PER_CELL + SKELETON_BYTES_PER_CELL, 5);
}

/// A random map of up to 14 × 14 cells; `density` in percent.
fn random_map() -> impl Strategy<Value = HostGrid> {
    (1usize..=14, 1usize..=14, 0u32..=60, any::<u64>()).prop_map(|(h, w, density, seed)| {
        let mut grid = HostGrid::new(h, w).unwrap();
        let mut state = seed | 1;
        for r in 0..h {
            for c in 0..w {
                // xorshift64
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let blocked = (state % 100) < u64::from(density);
                grid.set_blocked(Cell::new(r as u16, c as u16), blocked).unwrap();
            }
        }
        grid
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Skeleton pixels are free, each free region keeps one 8-connected skeleton, holes are kept,
    /// the skeleton is thin, every node is a skeleton pixel, and everything is deterministic.
    #[test]
    fn invariants_on_random_maps(grid in random_map()) {
        for thinning in BOTH {
            let (skeleton, graph) = run(&grid, thinning);
            check(&grid, thinning, &skeleton, &graph);
        }
    }
}

#[test]
fn shared_maps() {
    let paths = map_paths();
    assert!(!paths.is_empty(), "no .map file in {}", maps_dir().display());
    for path in paths {
        let grid = read_movingai(&path);
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let mut line = format!("{name} ({}x{}):", grid.height(), grid.width());
        for thinning in BOTH {
            let (skeleton, graph) = run(&grid, thinning);
            check(&grid, thinning, &skeleton, &graph);
            assert!(graph.len() <= MAX_MAP_NODES);
            let pixels = skeleton.iter().filter(|p| **p != 0).count();
            line += &format!(" {thinning:?} {} nodes ({pixels} skeleton pixels);", graph.len());
            if (name == "room-32-32-4.map" && thinning == Thinning::MedialAxis)
                || std::env::var("SHOW").is_ok_and(|s| name.starts_with(&s))
            {
                println!("{name}, medial axis (# obstacle, + skeleton, o node pixel, O node):");
                println!("{}", picture_with_node_pixels(&grid, &skeleton, &graph));
            }
        }
        println!("{line}");
    }
}

const CORRIDOR_1: &str = "
    ############
    #..........#
    ############
";

const CORRIDOR_3: &str = "
    ##############
    #............#
    #............#
    #............#
    ##############
";

const T_JUNCTION: &str = "
    #################
    #...............#
    #...............#
    #...............#
    #######...#######
    #######...#######
    #######...#######
    #######...#######
    #######...#######
    #################
";

const PLUS: &str = "
    #################
    #######...#######
    #######...#######
    #######...#######
    #######...#######
    #...............#
    #...............#
    #...............#
    #######...#######
    #######...#######
    #######...#######
    #######...#######
    #################
";

const TWO_ROOMS: &str = "
    ###############
    #.....#.......#
    #.....#.......#
    #.............#
    #.....#.......#
    #.....#.......#
    ###############
";

const OPEN_ROOM: &str = "
    ##############
    #............#
    #............#
    #............#
    #............#
    #............#
    #............#
    #............#
    #............#
    ##############
";

const PILLAR: &str = "
    ##############
    #............#
    #............#
    #............#
    #....###.....#
    #....###.....#
    #............#
    #............#
    #............#
    ##############
";

const VERTICAL_CORRIDOR: &str = "
    ###
    #.#
    #.#
    #.#
    #.#
    #.#
    ###
";

const RING: &str = "
    #####
    #...#
    #.#.#
    #...#
    #####
";
