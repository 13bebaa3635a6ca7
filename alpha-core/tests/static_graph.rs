//! Static graph features against a brute-force reference: an independent BFS (written here) from
//! every node, on every benchmark map and on random small grids.

use std::collections::VecDeque;

mod common;

use alpha_core::capacity::{MAX_MAP_NODES, MAX_NODES};
use alpha_core::static_graph::{EGO_TOKEN, GOAL_TOKEN, MAX_KEPT_NODES};
use alpha_core::{Cell, Error, FirmwareGrid, Grid, HostGrid, NodeFeature, UNREACHABLE, distance_field, static_graph};
use common::{Rng, grid_from, map_paths, maps_dir, read_movingai};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------------
// Reference

/// Plain BFS over the grid's free cells, written independently of `distance_field`.
fn bfs<const W: usize>(grid: &Grid<W>, source: Cell) -> Vec<Option<u32>> {
    let (h, w) = (grid.height(), grid.width());
    let mut dist = vec![None; h * w];
    if !grid.is_free(source) {
        return dist;
    }
    let at = |c: Cell| c.row as usize * w + c.col as usize;
    dist[at(source)] = Some(0);
    let mut queue = VecDeque::from([source]);
    while let Some(c) = queue.pop_front() {
        let d = dist[at(c)].unwrap();
        let (r, k) = (c.row as i64, c.col as i64);
        for (nr, nc) in [(r - 1, k), (r + 1, k), (r, k - 1), (r, k + 1)] {
            if nr < 0 || nc < 0 || nr >= h as i64 || nc >= w as i64 {
                continue;
            }
            let n = Cell::new(nr as u16, nc as u16);
            if grid.is_free(n) && dist[at(n)].is_none() {
                dist[at(n)] = Some(d + 1);
                queue.push_back(n);
            }
        }
    }
    dist
}

fn manhattan(a: Cell, b: Cell) -> i64 {
    (a.row as i64 - b.row as i64).abs() + (a.col as i64 - b.col as i64).abs()
}

/// Features of a token at `v` from the pairwise lengths, straight from the paper's equations.
fn reference_feature(v: Cell, agent: Cell, goal: Cell, a_sv: u32, a_gv: u32, a_sg: u32) -> NodeFeature {
    let na = a_sv as i64 - manhattan(agent, v);
    let dg = a_gv as i64 - manhattan(goal, v);
    let od = a_sv as i64 + a_gv as i64 - a_sg as i64;
    assert!(na >= 0 && dg >= 0 && od >= 0, "features are non-negative");
    NodeFeature {
        cell: v,
        rel_row: (v.row as i64 - agent.row as i64) as i16,
        rel_col: (v.col as i64 - agent.col as i64) as i16,
        na: na as u16,
        dg: dg as u16,
        od: od as u16,
    }
}

/// The expected tokens and map-node indices. `node_fields[k]` is the reference BFS from node k.
fn reference_graph<const W: usize>(
    grid: &Grid<W>,
    nodes: &[Cell],
    node_fields: &[Vec<Option<u32>>],
    agent: Cell,
    goal: Cell,
) -> Option<(Vec<NodeFeature>, Vec<Option<usize>>)> {
    let w = grid.width();
    let at = |c: Cell| c.row as usize * w + c.col as usize;
    let from_agent = bfs(grid, agent);
    let from_goal = bfs(grid, goal);
    let a_sg = from_agent[at(goal)]?;
    let mut candidates: Vec<(u32, u32, usize)> = Vec::new();
    for (k, field) in node_fields.iter().enumerate() {
        let (Some(a_sv), Some(a_gv)) = (field[at(agent)], field[at(goal)]) else {
            assert_eq!(field[at(agent)], None, "goal and agent share a component");
            continue;
        };
        candidates.push((a_sv + a_gv - a_sg, a_sv, k));
    }
    candidates.sort();
    candidates.truncate(MAX_KEPT_NODES);
    candidates.sort_by_key(|c| c.2);
    let mut tokens = vec![
        reference_feature(agent, agent, goal, 0, from_goal[at(agent)].unwrap(), a_sg),
        reference_feature(goal, agent, goal, from_agent[at(goal)].unwrap(), 0, a_sg),
    ];
    let mut map_nodes = vec![None, None];
    for &(_, _, k) in &candidates {
        let v = nodes[k];
        let field = &node_fields[k];
        tokens.push(reference_feature(
            v,
            agent,
            goal,
            field[at(agent)].unwrap(),
            field[at(goal)].unwrap(),
            a_sg,
        ));
        map_nodes.push(Some(k));
    }
    Some((tokens, map_nodes))
}

/// Runs `static_graph` and compares it with the reference; returns (kept, reachable) node counts.
fn check<const W: usize>(
    grid: &Grid<W>,
    nodes: &[Cell],
    node_fields: &[Vec<Option<u32>>],
    agent: Cell,
    goal: Cell,
) -> (usize, usize) {
    let cells = grid.cell_count();
    let (mut goal_field, mut agent_field, mut queue) = (vec![0; cells], vec![0; cells], vec![0; cells]);
    distance_field(grid, goal, &mut goal_field, &mut queue).unwrap();
    let got = static_graph(grid, nodes, agent, goal, &goal_field, &mut agent_field, &mut queue);
    let Some((tokens, map_nodes)) = reference_graph(grid, nodes, node_fields, agent, goal) else {
        assert_eq!(got, Err(Error::Unreachable(agent)), "goal cut off from the agent");
        return (0, 0);
    };
    let graph = got.unwrap();
    assert_eq!(graph.nodes(), tokens.as_slice(), "agent {agent:?}, goal {goal:?}");
    let got_map_nodes: Vec<_> = (0..graph.len()).map(|t| graph.map_node(t)).collect();
    assert_eq!(got_map_nodes, map_nodes);
    assert_eq!((graph.ego(), graph.goal()), (EGO_TOKEN, GOAL_TOKEN));
    assert_eq!(graph.ego_node().cell, agent);
    assert_eq!(graph.goal_node().cell, goal);
    assert!(graph.len() <= MAX_NODES);
    // The agent's field is left in the scratch buffer.
    let w = grid.width();
    let from_agent = bfs(grid, agent);
    for (i, d) in from_agent.iter().enumerate() {
        assert_eq!(
            agent_field[i],
            d.map_or(UNREACHABLE, |d| d as u16),
            "cell {i} of {w}-wide map"
        );
    }
    let at = |c: Cell| c.row as usize * w + c.col as usize;
    let reachable = node_fields.iter().filter(|f| f[at(agent)].is_some()).count();
    (graph.len() - 2, reachable)
}

// ---------------------------------------------------------------------------------------------
// Maps

fn free_cells<const W: usize>(grid: &Grid<W>) -> Vec<Cell> {
    (0..grid.cell_count())
        .map(|i| grid.cell(i).unwrap())
        .filter(|c| grid.is_free(*c))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Tests

#[test]
fn every_feature_matches_brute_force_on_every_benchmark_map() {
    let maps = map_paths();
    assert!(
        maps.len() >= 8,
        "expected the benchmark maps in {}",
        maps_dir().display()
    );
    let (mut selections, mut exclusions, mut cut_off_goals, mut checked) = (0, 0, 0, 0);
    // Every benchmark map is one connected region; each also runs split in two by a wall down
    // its middle column, for nodes the agent cannot reach and goals cut off from it.
    let grids = maps.iter().flat_map(|path| {
        let grid = read_movingai(path);
        let mut split = grid.clone();
        for row in 0..grid.height() {
            split
                .set_blocked(Cell::new(row as u16, (grid.width() / 2) as u16), true)
                .unwrap();
        }
        [grid, split]
    });
    for (m, grid) in grids.enumerate() {
        let free = free_cells(&grid);
        let mut rng = Rng(0xA1FA + m as u64);
        // The cells outside the largest connected component of the free space.
        let mut component = vec![usize::MAX; grid.cell_count()];
        let mut sizes = Vec::new();
        for c in &free {
            if component[grid.index(*c).unwrap()] == usize::MAX {
                let field = bfs(&grid, *c);
                let members: Vec<usize> = (0..field.len()).filter(|i| field[*i].is_some()).collect();
                for i in &members {
                    component[*i] = sizes.len();
                }
                sizes.push(members.len());
            }
        }
        let largest = (0..sizes.len()).max_by_key(|k| sizes[*k]).unwrap();
        let outside: Vec<Cell> = free
            .iter()
            .copied()
            .filter(|c| component[grid.index(*c).unwrap()] != largest)
            .collect();
        // 80 distinct pseudo-random free cells as the map's nodes (more than MAX_KEPT_NODES), a
        // few of them outside the largest component.
        let mut pool = free.clone();
        let mut nodes: Vec<Cell> = Vec::new();
        for _ in 0..outside.len().min(8) {
            let c = outside[rng.below(outside.len())];
            if !nodes.contains(&c) {
                nodes.push(c);
            }
        }
        pool.retain(|c| !nodes.contains(c));
        while nodes.len() < 80 && !pool.is_empty() {
            nodes.push(pool.swap_remove(rng.below(pool.len())));
        }
        let node_fields: Vec<_> = nodes.iter().map(|n| bfs(&grid, *n)).collect();
        for t in 0..100 {
            // Every eighth agent outside the largest component, where the map has one.
            let agent = if t % 8 == 7 && !outside.is_empty() {
                outside[rng.below(outside.len())]
            } else {
                free[rng.below(free.len())]
            };
            // Mostly goals in the agent's component, sometimes anywhere (maybe cut off).
            let goal = if rng.below(4) == 0 {
                free[rng.below(free.len())]
            } else {
                let field = bfs(&grid, agent);
                let reach: Vec<Cell> = free
                    .iter()
                    .copied()
                    .filter(|c| field[grid.index(*c).unwrap()].is_some())
                    .collect();
                reach[rng.below(reach.len())]
            };
            let (kept, reachable) = check(&grid, &nodes, &node_fields, agent, goal);
            if reachable == 0 && kept == 0 && bfs(&grid, agent)[grid.index(goal).unwrap()].is_none() {
                cut_off_goals += 1;
                continue;
            }
            assert_eq!(kept, reachable.min(MAX_KEPT_NODES));
            selections += usize::from(reachable > MAX_KEPT_NODES);
            exclusions += usize::from(reachable < nodes.len());
            checked += 1;
        }
    }
    eprintln!(
        "{checked} agents checked: {selections} selections, {exclusions} with unreachable nodes, {cut_off_goals} cut-off goals"
    );
    assert!(checked > 1200, "{checked} agents checked");
    assert!(selections > 100, "the selection must kick in ({selections} times)");
    assert!(exclusions > 10, "unreachable nodes must occur ({exclusions} times)");
    assert!(cut_off_goals > 0, "cut-off goals must occur");
}

#[test]
fn kept_nodes_are_the_smallest_by_off_route_then_distance_then_index() {
    // An open 20 × 20 room, agent at a corner, goal at the opposite corner: every node inside
    // the rectangle is on a shortest route (od = 0). With 60 such nodes, ties are broken by
    // distance from the agent, then index.
    let grid = HostGrid::new(20, 20).unwrap();
    let (agent, goal) = (Cell::new(0, 0), Cell::new(19, 19));
    let mut nodes: Vec<Cell> = (0..60)
        .map(|k| Cell::new((k * 7 % 20) as u16, (k * 3 % 20) as u16))
        .collect();
    nodes.push(Cell::new(10, 10)); // duplicate cells are ordinary nodes
    nodes.push(Cell::new(10, 10));
    let (mut gf, mut af, mut q) = (vec![0; 400], vec![0; 400], vec![0; 400]);
    distance_field(&grid, goal, &mut gf, &mut q).unwrap();
    let graph = static_graph(&grid, &nodes, agent, goal, &gf, &mut af, &mut q).unwrap();
    assert_eq!(graph.len(), MAX_NODES);
    let mut keys: Vec<(u32, usize)> = nodes
        .iter()
        .enumerate()
        .map(|(k, n)| (agent.manhattan(*n), k))
        .collect();
    keys.sort();
    let mut expected: Vec<usize> = keys[..MAX_KEPT_NODES].iter().map(|k| k.1).collect();
    expected.sort();
    let kept: Vec<usize> = (2..graph.len()).map(|t| graph.map_node(t).unwrap()).collect();
    assert_eq!(kept, expected, "kept in node-index order");
    assert!(graph.nodes()[2..].iter().all(|n| n.od == 0 && n.na == 0 && n.dg == 0));
    assert_eq!(graph.map_node(0), None);
    assert_eq!(graph.map_node(1), None);
    assert_eq!(graph.map_node(MAX_NODES), None);
}

#[test]
fn hand_computed_features_around_a_wall() {
    // Agent at s, goal at g; the wall forces a detour.
    //   s . . . .
    //   @ @ @ @ .
    //   g . . . .
    let grid = grid_from(&[".....", "@@@@.", "....."]);
    let (agent, goal) = (Cell::new(0, 0), Cell::new(2, 0));
    let nodes = [Cell::new(0, 4), Cell::new(2, 2), Cell::new(0, 2)];
    let (mut gf, mut af, mut q) = (vec![0; 15], vec![0; 15], vec![0; 15]);
    distance_field(&grid, goal, &mut gf, &mut q).unwrap();
    let graph = static_graph(&grid, &nodes, agent, goal, &gf, &mut af, &mut q).unwrap();
    let f = |cell: Cell, rel_row, rel_col, na, dg, od| NodeFeature {
        cell,
        rel_row,
        rel_col,
        na,
        dg,
        od,
    };
    assert_eq!(
        graph.nodes(),
        &[
            // Ego: A(g, s) = 10, M = 2.
            f(agent, 0, 0, 0, 8, 0),
            // Goal: A(s, g) = 10, M = 2.
            f(goal, 2, 0, 8, 0, 0),
            // (0, 4): A(s) = 4 = M; A(g) = 6 = M; on the route.
            f(Cell::new(0, 4), 0, 4, 0, 0, 0),
            // (2, 2): A(s) = 8, M = 4; A(g) = 2 = M; on the route.
            f(Cell::new(2, 2), 2, 2, 4, 0, 0),
            // (0, 2): A(s) = 2 = M; A(g) = 8, M = 4; on the route.
            f(Cell::new(0, 2), 0, 2, 0, 4, 0),
        ]
    );
}

#[test]
fn unreachable_nodes_are_left_out() {
    // Two rooms; the right one is sealed off.
    let grid = grid_from(&["..@..", "..@..", "..@.."]);
    let nodes = [Cell::new(0, 4), Cell::new(2, 1), Cell::new(1, 3), Cell::new(0, 0)];
    let (agent, goal) = (Cell::new(1, 0), Cell::new(2, 0));
    let (mut gf, mut af, mut q) = (vec![0; 15], vec![0; 15], vec![0; 15]);
    distance_field(&grid, goal, &mut gf, &mut q).unwrap();
    let graph = static_graph(&grid, &nodes, agent, goal, &gf, &mut af, &mut q).unwrap();
    let kept: Vec<_> = (0..graph.len()).map(|t| graph.map_node(t)).collect();
    assert_eq!(kept, [None, None, Some(1), Some(3)]);
    // A goal in the sealed room is an error, not an empty graph.
    distance_field(&grid, Cell::new(0, 3), &mut gf, &mut q).unwrap();
    assert_eq!(
        static_graph(&grid, &nodes, agent, Cell::new(0, 3), &gf, &mut af, &mut q),
        Err(Error::Unreachable(agent))
    );
}

#[test]
fn agent_on_goal_and_no_nodes() {
    let grid = grid_from(&["...", ".@.", "..."]);
    let cell = Cell::new(2, 2);
    let (mut gf, mut af, mut q) = (vec![0; 9], vec![0; 9], vec![0; 9]);
    distance_field(&grid, cell, &mut gf, &mut q).unwrap();
    let graph = static_graph(&grid, &[], cell, cell, &gf, &mut af, &mut q).unwrap();
    let token = NodeFeature {
        cell,
        rel_row: 0,
        rel_col: 0,
        na: 0,
        dg: 0,
        od: 0,
    };
    assert_eq!(graph.nodes(), &[token, token]);
    assert!(!graph.is_empty());
    // Around the pillar: A(agent, (0, 0)) = 4 = M, od = 4 + 4 − 0 = 8.
    let graph = static_graph(&grid, &[Cell::new(0, 0)], cell, cell, &gf, &mut af, &mut q).unwrap();
    assert_eq!(graph.nodes()[2].od, 8);
}

#[test]
fn caller_mistakes_are_errors() {
    let grid = grid_from(&["...", ".@.", "..."]);
    let (agent, goal) = (Cell::new(0, 0), Cell::new(2, 2));
    let (mut gf, mut af, mut q) = (vec![0; 9], vec![0; 9], vec![0; 9]);
    distance_field(&grid, goal, &mut gf, &mut q).unwrap();
    let nodes = [Cell::new(0, 2)];
    let run = |nodes: &[Cell], agent, goal, gf: &[u16], af: &mut [u16], q: &mut [u16]| {
        static_graph(&grid, nodes, agent, goal, gf, af, q)
    };
    assert!(run(&nodes, agent, goal, &gf, &mut af, &mut q).is_ok());
    // Agent or goal on an obstacle or off the map.
    let wall = Cell::new(1, 1);
    assert_eq!(
        run(&nodes, wall, goal, &gf, &mut af, &mut q),
        Err(Error::CellBlocked(wall))
    );
    let off = Cell::new(3, 0);
    assert_eq!(
        run(&nodes, off, goal, &gf, &mut af, &mut q),
        Err(Error::CellOutOfMap(off))
    );
    assert_eq!(
        run(&nodes, agent, wall, &gf, &mut af, &mut q),
        Err(Error::CellBlocked(wall))
    );
    assert_eq!(
        run(&nodes, agent, off, &gf, &mut af, &mut q),
        Err(Error::CellOutOfMap(off))
    );
    // Nodes on an obstacle or off the map.
    assert_eq!(
        run(&[wall], agent, goal, &gf, &mut af, &mut q),
        Err(Error::CellBlocked(wall))
    );
    assert_eq!(
        run(&[off], agent, goal, &gf, &mut af, &mut q),
        Err(Error::CellOutOfMap(off))
    );
    // Buffers too short.
    let short = Err(Error::BufferTooSmall { needed: 9, got: 8 });
    assert_eq!(run(&nodes, agent, goal, &gf[..8], &mut af, &mut q), short);
    assert_eq!(run(&nodes, agent, goal, &gf, &mut af[..8], &mut q), short);
    assert_eq!(run(&nodes, agent, goal, &gf, &mut af, &mut q[..8]), short);
    // Too many map nodes.
    let many = vec![Cell::new(0, 1); MAX_MAP_NODES + 1];
    assert!(matches!(
        run(&many, agent, goal, &gf, &mut af, &mut q),
        Err(Error::CapacityExceeded {
            capacity: MAX_MAP_NODES,
            ..
        })
    ));
    assert!(run(&many[1..], agent, goal, &gf, &mut af, &mut q).is_ok());
    // A field that is not the goal's.
    let mut other = vec![0; 9];
    distance_field(&grid, Cell::new(0, 2), &mut other, &mut q).unwrap();
    assert_eq!(
        run(&nodes, agent, goal, &other, &mut af, &mut q),
        Err(Error::FieldMismatch(goal))
    );
    distance_field(&grid, goal, &mut other, &mut q).unwrap();
    other[0] = 3; // the agent's distance to the goal is 4
    assert_eq!(
        run(&nodes, agent, goal, &other, &mut af, &mut q),
        Err(Error::FieldMismatch(agent))
    );
    distance_field(&grid, goal, &mut other, &mut q).unwrap();
    other[2] = UNREACHABLE;
    assert_eq!(
        run(&nodes, agent, goal, &other, &mut af, &mut q),
        Err(Error::FieldMismatch(Cell::new(0, 2)))
    );
    other[2] = 1; // below the Manhattan distance 2 from the goal
    assert_eq!(
        run(&nodes, agent, goal, &other, &mut af, &mut q),
        Err(Error::FieldMismatch(Cell::new(0, 2)))
    );
}

#[test]
fn offsets_beyond_i16_are_an_error() {
    let grid = HostGrid::new(1, 40_000).unwrap();
    let (agent, goal) = (Cell::new(0, 0), Cell::new(0, 39_999));
    let cells = grid.cell_count();
    let (mut gf, mut af, mut q) = (vec![0; cells], vec![0; cells], vec![0; cells]);
    distance_field(&grid, goal, &mut gf, &mut q).unwrap();
    assert_eq!(
        static_graph(&grid, &[], agent, goal, &gf, &mut af, &mut q),
        Err(Error::DistanceOverflow)
    );
    let near = Cell::new(0, 30_000);
    distance_field(&grid, near, &mut gf, &mut q).unwrap();
    let graph = static_graph(&grid, &[Cell::new(0, 32_767)], agent, near, &gf, &mut af, &mut q).unwrap();
    assert_eq!(graph.nodes()[2].rel_col, i16::MAX);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn matches_reference_on_random_grids(
        h in 1usize..12,
        w in 1usize..12,
        bits in proptest::collection::vec(0u8..10, 144),
        picks in proptest::collection::vec(0usize..144, 0..70),
        s in 0usize..144,
        g in 0usize..144,
    ) {
        let mut grid = FirmwareGrid::new(h, w).unwrap();
        for (i, bit) in bits.iter().enumerate().take(h * w) {
            grid.set_blocked(grid.cell(i).unwrap(), *bit < 3).unwrap();
        }
        let agent = grid.cell(s % (h * w)).unwrap();
        let goal = grid.cell(g % (h * w)).unwrap();
        grid.set_blocked(agent, false).unwrap();
        grid.set_blocked(goal, false).unwrap();
        let free = free_cells(&grid);
        // Free cells, duplicates allowed.
        let nodes: Vec<Cell> = picks.iter().map(|p| free[p % free.len()]).collect();
        let node_fields: Vec<_> = nodes.iter().map(|n| bfs(&grid, *n)).collect();
        check(&grid, &nodes, &node_fields, agent, goal);
    }
}
