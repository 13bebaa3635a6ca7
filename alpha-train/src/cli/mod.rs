//! The command line of `alpha`: the [`Cli`] that clap parses, the argument groups and value
//! parsers that several commands share, and [`run`], which hands each command to its module.
//!
//! One file per command, each with its `Args` (a clap `Args` struct, or a `Subcommand` enum for
//! a command group) and a `run` function that appends the command's output text to a `String`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use alpha_core::nn::Precision;
use alpha_core::{HostGrid, Thinning};
use alpha_train::expert::SolveOutcome;
use alpha_train::expert::plan_policy::PlanPolicy;
use alpha_train::features::MapFeatures;
use alpha_train::instance::{Instance, InstanceError};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::{Pibt, Policy, ShortestPath, Stay};
use anyhow::anyhow;
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

/// Appends one line to the command's output text (writing to a `String` cannot fail).
macro_rules! outln {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($arg)*);
    }};
}

mod data;
mod eval;
mod features;
mod map;
mod model;
mod record_robot;
mod render;
mod scen;
mod sim;
mod solve;
mod train;

use solve::SolverName;

/// alpha: the ALPHA multi-agent pathfinding planner, host tools.
///
/// Maps are MovingAI `.map` files (x = column, y = row; `.` `G` `S` free, `@` `O` `T` `W`
/// blocked), instances are MovingAI `.scen` files. Agents move on a 4-connected grid with five
/// actions (wait, up, down, left, right) in synchronous joint steps; vertex and swap conflicts
/// keep the agents involved in place.
///
/// A first session:
///
///   alpha map gen --kind room --size 40 --seed 1 -o room.map
///   alpha map show room.map -o room.png
///   alpha scen gen --map room.map --agents 32 --seed 1 -o room.scen
///   alpha sim --map room.map --scen room.scen --agents 32 --record ep.json
///   alpha render ep.json -o ep.gif
///   alpha model init --seed 1 -o m.blob
///   alpha sim --map room.map --scen room.scen --agents 32 --policy model:m.blob
#[derive(Parser, Debug)]
#[command(name = "alpha", version, verbatim_doc_comment)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate, draw or describe maps.
    #[command(subcommand)]
    Map(map::Args),
    /// Generate scenario (instance) files.
    #[command(subcommand)]
    Scen(scen::Args),
    /// Run a policy on one or many instances and print MS, AR and SR as the paper defines them.
    ///
    /// MS: steps until all agents stand on their goals (the step limit for a failed episode);
    /// AR: fraction of agents on their goal at the end; SR: fraction of episodes solved.
    /// Instances come from `--scen` files (the first `--agents` lines of each) or, without one,
    /// from `--instances K` random instances sampled with `--seed`.
    ///
    ///   alpha sim --map m.map --scen a.scen --scen b.scen --agents 64
    ///   alpha sim --map m.map --instances 100 --seed 7 --agents 16 --json
    ///   alpha sim --map m.map --scen a.scen --agents 32 --policy model:m.blob --precision f32
    ///
    /// With `--policy model:FILE` the output also counts vetoes: moves a robot's own collision
    /// checker turned into waits.
    #[command(verbatim_doc_comment)]
    Sim(sim::Args),
    /// Solve an instance with an expert planner and print solved, time, sum of costs, makespan
    /// and their lower bounds (sum and max of single-agent distances). Every plan is checked by
    /// the validator before it is reported.
    ///
    ///   alpha solve --map m.map --scen m.scen --agents 64 --solver lacam-star --time-limit 1s
    ///   alpha solve --map m.map --scen m.scen --agents 8 --solver odrm --eps 2.0 --json plan.json
    #[command(verbatim_doc_comment)]
    Solve(solve::Args),
    /// Sweep an expert planner over benchmark maps, scenarios and team sizes and print a table
    /// per map and team size: solved %, median time, median sum of costs over its lower bound.
    /// Maps are the `NAME.map` files of `--maps-dir` with scenarios `NAME-random-K.scen`.
    ///
    ///   alpha sweep --maps-dir ../shared/maps --solver lacam --agents 10,50,100 --scens 1,2,3
    #[command(verbatim_doc_comment)]
    Sweep(solve::SweepArgs),
    /// Print one agent's observation: the static graph (nodes with node accessibility `na`,
    /// detour-to-goal `dg` and off-route degree `od`, raw distances), the intent records it
    /// holds, its 9×9 field of view (channels: agents, own goal, others' goals, obstacles) and
    /// goal vector, and its valid actions. `--steps K` first runs K simulator steps.
    ///
    ///   alpha features --map m.map --scen m.scen --agents 8 --agent 0 --steps 5 --json
    #[command(verbatim_doc_comment)]
    Features(features::Args),
    /// Draw an episode record (from `alpha sim --record`) as an animated GIF or SVG, or its last
    /// state as a PNG: agents as discs, goals as squares of the same colour, fading trails.
    Render(render::Args),
    /// Create, describe, check, change (the intent records seen) and quantize network weight blobs.
    #[command(subcommand)]
    Model(model::Args),
    /// Evaluate policies side by side on a suite of instances: a row per policy, a column per
    /// team size, SR / AR / MS as the paper's table, with sum of costs over its lower bound,
    /// collisions, vetoes and time per agent-step. Every finished episode is appended to
    /// DIR/episodes.csv at once: a killed run continues with --resume; --shard I/N runs a slice
    /// of it and `alpha eval merge` joins the slices.
    ///
    ///   alpha eval --suite paper-room --policy shortest-path --policy pibt --policy expert:lacam --out runs/paper
    ///   alpha eval --suite paper-room --policy model:alpha.blob@int8@none --policy model:alpha.blob@int8@pibt --out runs/alpha --gifs 2
    ///   alpha eval --suite movingai --maps-dir ../shared/maps --policy pibt --out runs/mai --shard 0/4
    ///   alpha eval merge runs/mai-0 runs/mai-1 runs/mai-2 runs/mai-3 -o runs/mai
    ///   alpha eval instances --suite paper-room -o instances/   (then --suite dir:instances)
    #[command(verbatim_doc_comment)]
    Eval(Box<eval::Args>),
    /// Demonstrations for imitation learning: `alpha data gen` solves instances with an expert
    /// and stores every agent-step (network input, expert action, valid actions, blocking label,
    /// episode / agent / step ids) in a compact checksummed file; `alpha data info` describes one.
    ///
    ///   alpha data gen --kind room --sizes 10,20,30,40 --agents 8,16,32 --instances 200 -o room.demo
    ///   alpha data info room.demo
    #[command(subcommand, verbatim_doc_comment)]
    Data(data::Args),
    /// Record what one robot senses and hears over a host simulation of its team (the stream
    /// the firmware example replays; format in `alpha_core::stream`), and its decisions, one line
    /// a step as the firmware logs them.
    ///
    ///   alpha record-robot --map m.map --scen m.scen --agents 64 --blob m.blob --steps 200 -o robot.stream --expected robot.expected
    #[command(verbatim_doc_comment)]
    RecordRobot(record_robot::Args),
    /// Train the network by behaviour cloning of expert demonstrations, with DAgger rounds
    /// where the configuration has a `[dagger]` table (needs a build with
    /// `--features torch`): the configuration names or generates the demonstrations; every few
    /// minutes the run folder gets a line in log.csv, the plot curves.svg (loss, accuracy,
    /// validation SR against time) and a checkpoint that --resume continues from exactly.
    /// With `mode = "ppo"` (or `"il+ppo"`: imitation first) and a `[ppo]` table, PPO with the
    /// paper's five losses on rollouts of the current weights, a line in log.csv per update.
    ///
    ///   alpha train --config fixtures/train/room.toml --out runs/room
    ///   alpha train --config fixtures/train/room-ppo.toml --out runs/room-ppo
    ///   alpha train --out runs/room --resume
    #[command(verbatim_doc_comment)]
    Train(train::TrainArgs),
    /// Write a checkpoint of an `alpha train` run as a blob (int8 by default, or f32).
    ///
    ///   alpha export runs/room -o alpha-room.blob
    ///   alpha export runs/room --checkpoint 4000 --precision f32 -o alpha-room-f32.blob
    #[command(verbatim_doc_comment)]
    Export(train::ExportArgs),
}

/// Runs the parsed command, appending its output text to `out`.
pub fn run(cli: Cli, out: &mut String) -> anyhow::Result<()> {
    match cli.command {
        Command::Map(args) => map::run(args, out),
        Command::Scen(args) => scen::run(args, out),
        Command::Sim(args) => sim::run(args, out),
        Command::Solve(args) => solve::run(args, out),
        Command::Sweep(args) => solve::sweep(args, out),
        Command::Features(args) => features::run(args, out),
        Command::Render(args) => render::run(args, out),
        Command::Model(args) => model::run(args, out),
        Command::Eval(args) => eval::run(*args, out),
        Command::Data(args) => data::run(args, out),
        Command::RecordRobot(args) => record_robot::run(args, out),
        Command::Train(args) => train::run(args, out),
        Command::Export(args) => train::export(args, out),
    }
}

/// One instance: a map and the first agents of a scenario.
#[derive(clap::Args, Debug)]
struct InstanceArgs {
    /// The `.map` file.
    #[arg(long)]
    map: PathBuf,
    /// The `.scen` file; its first `--agents` agents form the team.
    #[arg(long)]
    scen: PathBuf,
    /// Number of agents.
    #[arg(long, value_parser = parse_count)]
    agents: usize,
}

impl InstanceArgs {
    /// Reads the map and the scenario and takes the first `agents` agents.
    fn load(&self) -> anyhow::Result<(HostGrid, Instance)> {
        let grid = read_grid(&self.map)?;
        let scen = Scenario::read(&self.scen)?;
        scen.validate(&grid)?;
        let instance = scen.instance(&grid, self.agents)?;
        Ok((grid, instance))
    }
}

/// Arithmetic of the network, as a flag value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PrecisionArg {
    /// f32 weights and arithmetic: the reference.
    F32,
    /// int8 weights and activations in every weight product, as on the robot.
    Int8,
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Precision {
        match p {
            PrecisionArg::F32 => Precision::F32,
            PrecisionArg::Int8 => Precision::Int8,
        }
    }
}

impl From<Precision> for PrecisionArg {
    fn from(p: Precision) -> PrecisionArg {
        match p {
            Precision::F32 => PrecisionArg::F32,
            Precision::Int8 => PrecisionArg::Int8,
        }
    }
}

/// How a ranking by distance orders the actions of equal distance, as a flag value
/// ([`alpha_core::Ties`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum TiesArg {
    /// In a random order, as plain PIBT.
    Random,
    /// The moves into a cell no other robot stands on first, then the others, at random within
    /// each: a robot pushes another only where no free cell brings it as close.
    Free,
}

impl From<TiesArg> for alpha_core::Ties {
    fn from(t: TiesArg) -> alpha_core::Ties {
        match t {
            TiesArg::Random => alpha_core::Ties::Random,
            TiesArg::Free => alpha_core::Ties::Free,
        }
    }
}

/// Skeleton thinning, as a flag value.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum SkeletonArg {
    /// Medial axis (what the paper used): the ridge of the distance-to-obstacle map.
    Medial,
    /// Zhang–Suen thinning: fewer branches.
    ZhangSuen,
}

impl From<SkeletonArg> for Thinning {
    fn from(s: SkeletonArg) -> Thinning {
        match s {
            SkeletonArg::Medial => Thinning::MedialAxis,
            SkeletonArg::ZhangSuen => Thinning::ZhangSuen,
        }
    }
}

/// The built-in policies of `sim` and `features`.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum PolicyName {
    /// Every agent follows its own shortest path and waits when blocked (the naive baseline).
    ShortestPath,
    /// Plain PIBT with shortest-path preferences (the classical decentralized baseline).
    Pibt,
    /// Execute a LaCAM* plan (the instance is solved first, within `--time-limit`).
    #[value(name = "expert:lacam-star")]
    ExpertLacamStar,
    /// Execute a plan of LaCAM refined by LNS (solved first, within `--time-limit`).
    #[value(name = "expert:lacam-lns")]
    ExpertLacamLns,
    /// Execute a LaCAM plan.
    #[value(name = "expert:lacam")]
    ExpertLacam,
    /// Execute an ODrM* plan (eps 2.0).
    #[value(name = "expert:odrm")]
    ExpertOdrm,
}

impl PolicyName {
    /// The planner of an `expert:` policy; `None` for a policy that does not plan.
    fn solver(self) -> Option<SolverName> {
        match self {
            PolicyName::ShortestPath | PolicyName::Pibt => None,
            PolicyName::ExpertLacamStar => Some(SolverName::LacamStar),
            PolicyName::ExpertLacamLns => Some(SolverName::LacamLns),
            PolicyName::ExpertLacam => Some(SolverName::Lacam),
            PolicyName::ExpertOdrm => Some(SolverName::Odrm),
        }
    }
}

/// Time limit of an `expert:` policy's planner when `--time-limit` is not given.
const DEFAULT_PLANNING_TIME: Duration = Duration::from_secs(10);

/// ODrM*'s inflation in an `expert:odrm` policy.
const EXPERT_ODRM_EPS: f64 = 2.0;

/// Why the planner of an `expert:` policy gave no plan.
#[derive(Debug)]
enum PlannerFailure {
    /// The time limit ran out first.
    Timeout(Duration),
    /// The search space was exhausted.
    NoSolution,
    /// The instance does not fit the map the planner was given.
    InvalidInstance(InstanceError),
}

impl PlannerFailure {
    /// The reason as a JSON value: `timeout`, `no solution` or `invalid instance`.
    fn kind(&self) -> &'static str {
        match self {
            PlannerFailure::Timeout(_) => "timeout",
            PlannerFailure::NoSolution => "no solution",
            PlannerFailure::InvalidInstance(_) => "invalid instance",
        }
    }

    /// The reason in words.
    fn describe(&self) -> String {
        match self {
            PlannerFailure::Timeout(limit) => format!("time limit of {limit:?} reached before a plan was found"),
            PlannerFailure::NoSolution => "no solution exists (search space exhausted)".to_owned(),
            PlannerFailure::InvalidInstance(why) => format!("invalid instance: {why}"),
        }
    }
}

/// The policy of `--policy` and, for an `expert:` policy whose planner gave no plan, why: then
/// every agent waits, so the episode counts as a failure. `seed` seeds `pibt`'s tie-breaks.
fn make_policy(
    name: PolicyName,
    grid: &HostGrid,
    instance: &Instance,
    time_limit: Duration,
    seed: u64,
) -> anyhow::Result<(Box<dyn Policy>, Option<PlannerFailure>)> {
    let Some(solver) = name.solver() else {
        let goals = instance.goals();
        let policy: Box<dyn Policy> = match name {
            PolicyName::Pibt => Box::new(Pibt::new(grid, goals, seed)?),
            _ => Box::new(ShortestPath::new(grid, goals)?),
        };
        return Ok((policy, None));
    };
    let report = solve::run_solver(
        solver,
        grid,
        instance,
        EXPERT_ODRM_EPS,
        time_limit,
        0,
        solve::SwitchArgs::default(),
        1,
        &mut |_| {},
    )?;
    match report.outcome {
        SolveOutcome::Solved(plan) => Ok((Box::new(PlanPolicy::new(grid, instance, plan)?), None)),
        SolveOutcome::Timeout => Ok((Box::new(Stay), Some(PlannerFailure::Timeout(time_limit)))),
        SolveOutcome::NoSolution => Ok((Box::new(Stay), Some(PlannerFailure::NoSolution))),
        SolveOutcome::InvalidInstance(e) => Ok((Box::new(Stay), Some(PlannerFailure::InvalidInstance(e)))),
    }
}

/// Refuses `--time-limit` for a policy that does not plan.
fn check_time_limit(policy: &str, time_limit: Option<Duration>) -> anyhow::Result<()> {
    if time_limit.is_some() {
        anyhow::bail!(
            "--time-limit applies only to a policy that plans first (expert:lacam-star, expert:lacam \
             or expert:odrm), not to {policy}"
        );
    }
    Ok(())
}

/// The flag spelling of a value-enum value (`shortest-path`, `lacam-star`, `int8`, …).
fn flag_name<T: ValueEnum>(value: &T) -> String {
    value
        .to_possible_value()
        .map(|v| v.get_name().to_owned())
        .unwrap_or_default()
}

/// Parses a duration: a number with the unit `ms`, `s` or `m` (`min`); a plain number is seconds.
fn parse_duration(s: &str) -> Result<Duration, String> {
    let (number, unit) = match s.find(|c: char| c.is_ascii_alphabetic()) {
        Some(i) => s.split_at(i),
        None => (s, "s"),
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a duration like 10s, 500ms or 2m"))?;
    let seconds = match unit {
        "ms" => value / 1000.0,
        "s" => value,
        "m" | "min" => value * 60.0,
        _ => return Err(format!("'{s}': unknown unit '{unit}' (use ms, s or m)")),
    };
    Duration::try_from_secs_f64(seconds).map_err(|_| format!("'{s}' is not a valid duration"))
}

/// Parses a count that must be at least 1 (agents, instances, steps).
fn parse_count(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("0 is not allowed: give at least 1".to_owned()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("'{s}' is not a whole number (give at least 1)")),
    }
}

/// Parses ODrM*'s inflation: a finite number of at least 1 (1 = optimal).
fn parse_eps(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(eps) if eps.is_finite() && eps >= 1.0 => Ok(eps),
        _ => Err(format!(
            "'{s}' is not allowed: give a finite number of at least 1.0 (1.0 = optimal)"
        )),
    }
}

/// Reads a MovingAI map file as a grid.
fn read_grid(path: &Path) -> anyhow::Result<HostGrid> {
    Ok(MovingAiMap::read(path)?.grid()?)
}

/// The skeleton and graph nodes of the map read from `path`; an error (for example more nodes
/// than the map graph holds) names the file.
fn map_features(grid: &HostGrid, thinning: Thinning, path: &Path) -> anyhow::Result<MapFeatures> {
    MapFeatures::build(grid, thinning).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// A progress bar over `len` items called `what` (drawn on standard error, hidden when that is
/// not a terminal).
fn progress_bar(len: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {what}, {{elapsed}} elapsed, eta {{eta}}");
    bar.set_style(ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    bar
}
