//! `alpha map`: generate, draw or describe maps.

use std::path::{Path, PathBuf};

use alpha_core::{HostGrid, Thinning};
use alpha_train::features::MapFeatures;
use alpha_train::generate::{MapKind, free_space, generate, mean_detour};
use alpha_train::movingai::MovingAiMap;
use alpha_train::render::{Picture, Rgb};
use clap::Subcommand;

use super::{SkeletonArg, map_features, read_grid};

/// Random pairs of free cells behind the mean detour `map info` prints.
const DETOUR_PAIRS: usize = 2000;
/// Seed of those pairs.
const DETOUR_SEED: u64 = 0;

/// Colour of skeleton cells in `map show --nodes`.
const SKELETON_COLOUR: Rgb = Rgb::new(158, 202, 225);
/// Colour of graph nodes in `map show --nodes`.
const NODE_COLOUR: Rgb = Rgb::new(214, 39, 40);

/// The `map` subcommands.
#[derive(Subcommand, Debug)]
pub enum Args {
    /// Generate a seeded map (the same seed always gives the same map) and write it as a
    /// MovingAI `.map` file. All free cells of a generated map form one connected region.
    Gen {
        /// Map family: room (the paper's room-like maps, doors at random, rooms in loops),
        /// room-tree (the same rooms joined as a tree, one way into each), random (obstacle
        /// density 0.2), warehouse (shelf blocks and aisles) or maze (corridors).
        #[arg(long, value_parser = parse_kind)]
        kind: MapKind,
        /// Side of the square map, in cells.
        #[arg(long)]
        size: usize,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output `.map` file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Draw a map as PNG or SVG (chosen by the output's extension).
    Show {
        /// The `.map` file.
        map: PathBuf,
        /// Output `.png` or `.svg` file.
        #[arg(short, long)]
        output: PathBuf,
        /// Pixels per cell (default: about 800 pixels wide).
        #[arg(long)]
        cell_px: Option<u32>,
        /// Draw the skeleton of the free space and the graph nodes over the map (the static
        /// graph of the paper's Fig. "final graph").
        #[arg(long)]
        nodes: bool,
        /// Thinning used for the skeleton with `--nodes`.
        #[arg(long, value_enum, default_value_t = SkeletonArg::Medial)]
        skeleton: SkeletonArg,
    },
    /// Print a map's size, free cells, obstacle density, connectivity and mean detour (shortest
    /// path over Manhattan distance, averaged over random pairs of free cells).
    Info {
        /// The `.map` file.
        map: PathBuf,
    },
}

/// Runs a `map` subcommand.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    match args {
        Args::Gen {
            kind,
            size,
            seed,
            output,
        } => {
            let grid = generate(kind, size, seed)?;
            MovingAiMap::from_grid(&grid).write(&output)?;
            if let Err(e) = map_features(&grid, Thinning::MedialAxis, &output) {
                eprintln!(
                    "warning: {e:#}; `sim --policy model:`, `features` and `map show --nodes` will refuse this map"
                );
            }
            outln!(
                out,
                "wrote {} ({kind} {size}×{size}, seed {seed}, obstacle density {:.3})",
                output.display(),
                grid.obstacle_count() as f64 / grid.cell_count() as f64
            );
            Ok(())
        }
        Args::Show {
            map,
            output,
            cell_px,
            nodes,
            skeleton,
        } => {
            let grid = read_grid(&map)?;
            let graph = nodes.then(|| map_features(&grid, skeleton.into(), &map)).transpose()?;
            render_map(&grid, &output, cell_px, graph.as_ref())?;
            match graph {
                Some(g) => outln!(
                    out,
                    "wrote {} ({} skeleton cells, {} nodes)",
                    output.display(),
                    g.skeleton_cells().count(),
                    g.graph.len()
                ),
                None => outln!(out, "wrote {}", output.display()),
            }
            Ok(())
        }
        Args::Info { map } => {
            let grid = read_grid(&map)?;
            outln!(
                out,
                "{}: {} rows × {} cols, {} free cells, obstacle density {:.3}, free space {}",
                map.display(),
                grid.height(),
                grid.width(),
                grid.free_count(),
                grid.obstacle_count() as f64 / grid.cell_count() as f64,
                free_space(&grid)
            );
            match mean_detour(&grid, DETOUR_PAIRS, DETOUR_SEED) {
                Some(detour) => outln!(
                    out,
                    "mean detour {detour:.2} ({DETOUR_PAIRS} random pairs of free cells, seed {DETOUR_SEED})"
                ),
                None => outln!(out, "mean detour: no pair of connected free cells"),
            }
            Ok(())
        }
    }
}

fn parse_kind(s: &str) -> Result<MapKind, String> {
    s.parse::<MapKind>().map_err(|e| e.to_string())
}

/// Draws `grid` to `output`, with the skeleton and nodes of `graph` over it when given.
fn render_map(grid: &HostGrid, output: &Path, cell_px: Option<u32>, graph: Option<&MapFeatures>) -> anyhow::Result<()> {
    let mut picture = Picture::new(grid);
    if let Some(px) = cell_px {
        picture = picture.with_cell_px(px);
    }
    if let Some(graph) = graph {
        picture.marks(graph.skeleton_cells(), SKELETON_COLOUR);
        for node in graph.graph.nodes() {
            picture.node(*node, NODE_COLOUR);
        }
    }
    Ok(picture.write(output)?)
}
