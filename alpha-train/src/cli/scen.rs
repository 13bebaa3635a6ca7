//! `alpha scen`: generate scenario files.

use std::path::PathBuf;

use alpha_train::instance::sample_instance;
use alpha_train::movingai::Scenario;
use alpha_train::policy::GoalFields;
use clap::Subcommand;

use super::{parse_count, read_grid};

/// The `scen` subcommands.
#[derive(Subcommand, Debug)]
pub enum Args {
    /// Sample a seeded instance (distinct starts, distinct goals, each goal reachable from its
    /// start) and write it as a MovingAI `.scen` file; the optimal-length column holds the
    /// 4-connected shortest-path length.
    Gen {
        /// The `.map` file the scenario is for.
        #[arg(long)]
        map: PathBuf,
        /// Number of agents.
        #[arg(long, value_parser = parse_count)]
        agents: usize,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output `.scen` file.
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// Runs a `scen` subcommand.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    let Args::Gen {
        map,
        agents,
        seed,
        output,
    } = args;
    let grid = read_grid(&map)?;
    let instance = sample_instance(&grid, agents, seed)?;
    let fields = GoalFields::new(&grid, instance.goals())?;
    let lengths: Vec<f64> = fields
        .path_lengths(&grid, instance.starts())
        .into_iter()
        .map(f64::from)
        .collect();
    let name = map
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    Scenario::from_instance(&instance, &name, &grid, &lengths)?.write(&output)?;
    outln!(out, "wrote {} ({agents} agents, seed {seed})", output.display());
    Ok(())
}
