//! `alpha data gen` and `alpha data info`: demonstration files for imitation learning.

use std::path::PathBuf;
use std::time::Duration;

use alpha_core::capacity::DEFAULT_INTENT_HORIZON;
use alpha_train::data::{BlockingScope, DataReader, Expert, GenConfig, LabelStats, generate_file};
use alpha_train::eval::run::Shard;
use alpha_train::generate::MapKind;
use clap::ValueEnum;

use super::eval::parse_shard;
use super::solve::SwitchArgs;
use super::{SkeletonArg, parse_count, parse_duration, parse_eps, progress_bar};

/// `alpha data`'s commands.
#[derive(clap::Subcommand, Debug)]
pub enum Args {
    /// Solve instances of a generator mix with an expert, replay each plan in the simulator and
    /// write every agent-step: the network input exactly as the robot's observation code builds
    /// it, the expert's action, the valid-action mask, the blocking label and the episode,
    /// agent and step ids (samples are stored episode by episode, step-major, so a trainer runs
    /// each agent's recurrent state along its trajectory in order).
    ///
    /// The mix cycles through every (kind, size, team size); instance K's map, agents and
    /// expert seed derive from --seed and K alone, so --shard I/N (every N-th instance from I)
    /// on N machines gives the same instances as one run, and the file does not depend on
    /// --threads. An instance whose expert runs out of time, that has no solution or whose map
    /// has too few free cells for the team is skipped and counted.
    ///
    /// Labels a robot cannot carry out are kept and flagged, not dropped: moves outside the
    /// valid-action mask (back-steps), and moves that follow another agent into the cell it
    /// leaves (the robot's veto turns them into waits). The trainer decides what to do with
    /// them; the summary reports their fractions.
    ///
    ///   alpha data gen --kind room --sizes 10,20,30,40 --agents 8,16,32 --instances 200 \
    ///       --expert lacam-star --time-limit 1s -o room.demo
    ///   alpha data gen --kind room,random,warehouse --sizes 20,40 --agents 16,64 --instances 1000 \
    ///       --expert lacam --shard 0/4 -o part0.demo
    #[command(verbatim_doc_comment)]
    Gen(Box<GenArgs>),
    /// Describe a demonstration file: what made it, episodes and samples, bytes per sample, the
    /// expert's action distribution, the fractions of labels the robot cannot carry out, and
    /// the blocking labels. Reading it checks every checksum: a truncated or corrupted file is
    /// refused with its name and the byte where it goes wrong.
    ///
    ///   alpha data info room.demo
    #[command(verbatim_doc_comment)]
    Info {
        /// The demonstration file.
        file: PathBuf,
    },
}

/// The expert planner, as a flag value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExpertArg {
    /// LaCAM: the first plan found; fast and reproducible.
    Lacam,
    /// LaCAM*: LaCAM refined until the time limit (near-optimal sum of costs; the plans, and so
    /// the file, depend on how far the refinement got).
    LacamStar,
    /// LaCAM refined by LNS until the time limit (like lacam-star, the plans depend on how far
    /// the refinement got).
    LacamLns,
    /// ODrM* inflated by --eps: near-optimal, reproducible, slow for large teams.
    Odrm,
}

/// The arguments of `data gen`.
#[derive(clap::Args, Debug)]
pub struct GenArgs {
    /// Output file (written atomically: it appears only when complete).
    #[arg(short, long)]
    output: PathBuf,
    /// Map families of the mix: room (the paper's), room-tree, random, warehouse, maze.
    #[arg(long, value_delimiter = ',', default_value = "room", value_parser = parse_kind)]
    kind: Vec<MapKind>,
    /// Map sides of the mix.
    #[arg(long, value_delimiter = ',', default_value = "10,20,30,40", value_parser = parse_count)]
    sizes: Vec<usize>,
    /// Team sizes of the mix.
    #[arg(long, value_delimiter = ',', default_value = "8,16,32", value_parser = parse_count)]
    agents: Vec<usize>,
    /// Instances in the whole run (all shards together).
    #[arg(long, default_value_t = 100, value_parser = parse_count)]
    instances: usize,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The expert whose plans are the labels.
    #[arg(long, value_enum, default_value_t = ExpertArg::LacamStar)]
    expert: ExpertArg,
    /// Inflation of ODrM*'s heuristic (1.0 = optimal).
    #[arg(long, default_value_t = 2.0, value_parser = parse_eps, allow_negative_numbers = true)]
    eps: f64,
    /// The expert's time limit per instance, e.g. 1s, 500ms.
    #[arg(long, default_value = "1s", value_parser = parse_duration)]
    time_limit: Duration,
    #[command(flatten)]
    switches: SwitchArgs,
    /// Generate only every N-th instance, starting at I (0-based): I/N.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Worker threads (default: all cores). The file does not depend on it.
    #[arg(long, value_parser = parse_count)]
    threads: Option<usize>,
    /// Blocking labels only in teams of fewer agents than this (0: every team). The reference
    /// code's default is 32.
    #[arg(long, default_value_t = 32)]
    blocking_below: usize,
    /// Blocking labels for every agent that waits, not only one waiting on its own goal.
    #[arg(long)]
    blocking_any_wait: bool,
    /// Cells of path ahead in each intent record.
    #[arg(long, default_value_t = DEFAULT_INTENT_HORIZON)]
    horizon: usize,
    /// Skeleton thinning of the static graph.
    #[arg(long, value_enum, default_value_t = SkeletonArg::Medial)]
    skeleton: SkeletonArg,
}

fn parse_kind(s: &str) -> Result<MapKind, String> {
    s.parse::<MapKind>().map_err(|e| e.to_string())
}

/// Runs `data`.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    match args {
        Args::Gen(args) => generate(*args, out),
        Args::Info { file } => info(&file, out),
    }
}

fn generate(args: GenArgs, out: &mut String) -> anyhow::Result<()> {
    let expert = match args.expert {
        ExpertArg::Lacam => Expert::Lacam,
        ExpertArg::LacamStar => Expert::LacamStar,
        ExpertArg::LacamLns => Expert::LacamLns,
        ExpertArg::Odrm => Expert::Odrm { eps: args.eps },
    };
    if args.switches.replanner.is_some() || args.switches.scatter_second.is_some() {
        anyhow::bail!(
            "--replanner and --scatter-second apply to alpha solve and alpha sweep; data gen runs lacam-lns with their \
             defaults"
        );
    }
    let config = GenConfig {
        kinds: args.kind,
        sizes: args.sizes,
        agents: args.agents,
        instances: args.instances,
        seed: args.seed,
        expert,
        time_limit: args.time_limit,
        switches: args.switches.over(expert.default_switches()),
        blocking: BlockingScope {
            on_goal_only: !args.blocking_any_wait,
            below_agents: (args.blocking_below > 0).then_some(args.blocking_below),
        },
        horizon: args.horizon,
        thinning: args.skeleton.into(),
    };
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let bar = progress_bar(config.ids(args.shard).len(), "instances");
    let report = generate_file(&config, args.shard, threads, &args.output, &|_| bar.inc(1))?;
    bar.finish_and_clear();
    let samples = report.stats.samples;
    let per_s = |seconds: f64| samples as f64 / seconds.max(1e-9);
    outln!(
        out,
        "{}: {} episodes of {} instances (skipped: {} expert timeouts, {} without solution, {} with too few free cells)",
        args.output.display(),
        report.episodes,
        report.instances,
        report.timeouts,
        report.no_solution,
        report.unplaceable
    );
    outln!(
        out,
        "{samples} samples, {} bytes, {:.1} bytes per sample",
        report.file_bytes,
        report.file_bytes as f64 / samples.max(1) as f64
    );
    outln!(
        out,
        "wall {:.1} s on {threads} threads: {:.0} samples/s with planning; planning {:.1} s, replay and encoding {:.1} s \
         (thread time): {:.0} samples/s per thread without planning",
        report.wall_time.as_secs_f64(),
        per_s(report.wall_time.as_secs_f64()),
        report.plan_time.as_secs_f64(),
        report.record_time.as_secs_f64(),
        per_s(report.record_time.as_secs_f64())
    );
    if let Some(mean) = report.mean_soc_ratio() {
        outln!(
            out,
            "expert plans: sum of costs / lower bound mean {mean:.3}, max {:.3} ({} plans)",
            report.soc_ratio_max,
            report.rated_plans
        );
    }
    for line in report.stats.report() {
        outln!(out, "{line}");
    }
    Ok(())
}

fn info(file: &std::path::Path, out: &mut String) -> anyhow::Result<()> {
    let mut reader = DataReader::open(file)?;
    let header = reader.header().clone();
    let bytes = std::fs::metadata(file).map(|m| m.len()).unwrap_or(0);
    let (mut stats, mut episodes, mut steps) = (LabelStats::default(), 0usize, 0usize);
    let mut teams = std::collections::BTreeMap::<(String, usize, usize), (usize, u64)>::new();
    while let Some(episode) = reader.next_episode()? {
        episodes += 1;
        steps += episode.info.steps;
        let cell = teams
            .entry((episode.info.kind.to_string(), episode.info.size, episode.info.agents))
            .or_default();
        cell.0 += 1;
        cell.1 += episode.samples.len() as u64;
        for sample in &episode.samples {
            stats.add_sample(sample);
        }
    }
    outln!(
        out,
        "{}: demonstration file, format version {}",
        file.display(),
        alpha_train::data::format::VERSION
    );
    outln!(out, "made by: {}", header.source);
    outln!(
        out,
        "{episodes} episodes, {steps} steps, {} samples, {bytes} bytes, {:.1} bytes per sample",
        stats.samples,
        bytes as f64 / stats.samples.max(1) as f64
    );
    outln!(out, "| map | agents | episodes | samples |");
    outln!(out, "|---|---|---|---|");
    for ((kind, size, agents), (n, samples)) in &teams {
        outln!(out, "| {kind} {size}x{size} | {agents} | {n} | {samples} |");
    }
    for line in stats.report() {
        outln!(out, "{line}");
    }
    Ok(())
}
