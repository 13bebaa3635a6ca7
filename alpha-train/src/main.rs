//! The `alpha` command: maps, scenarios, simulation and pictures for the ALPHA MAPF planner.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use alpha_core::blob::Blob;
use alpha_core::net_config::NetConfig;
use alpha_core::network::{LstmState, Network, Workspace};
use alpha_core::nn::Precision;
use alpha_core::nn::encoder::FullLayerScratch;
use alpha_core::robot::ActionChoice;
use alpha_core::{HostGrid, Thinning};
use alpha_train::episode::{EpisodeRecord, run_episode};
use alpha_train::expert::plan_policy::PlanPolicy;
use alpha_train::expert::validate::{metrics, validate};
use alpha_train::expert::{SolveOutcome, SolveReport, lacam, odrm};
use alpha_train::features::{MapFeatures, TeamObserver, features_json};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::{Instance, sample_instance};
use alpha_train::model;
use alpha_train::model_policy::{ModelPolicy, ModelSettings, TeamBuffers};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::{GoalFields, Policy, ShortestPath, Stay};
use alpha_train::render::{AnimationOptions, Picture, Rgb, Trajectory};
use alpha_train::sim::{EVALUATION_STEP_LIMIT, Simulator, Summary};
use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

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
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate, draw or describe maps.
    #[command(subcommand)]
    Map(MapCommand),
    /// Generate scenario (instance) files.
    #[command(subcommand)]
    Scen(ScenCommand),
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
    Sim(SimArgs),
    /// Solve an instance with an expert planner and print solved, time, sum of costs, makespan
    /// and their lower bounds (sum and max of single-agent distances). Every plan is checked by
    /// the validator before it is reported.
    ///
    ///   alpha solve --map m.map --scen m.scen --agents 64 --solver lacam-star --time-limit 1s
    ///   alpha solve --map m.map --scen m.scen --agents 8 --solver odrm --eps 2.0 --json plan.json
    #[command(verbatim_doc_comment)]
    Solve(SolveArgs),
    /// Sweep an expert planner over benchmark maps, scenarios and team sizes and print a table
    /// per map and team size: solved %, median time, median sum of costs over its lower bound.
    /// Maps are the `NAME.map` files of `--maps-dir` with scenarios `NAME-random-K.scen`.
    ///
    ///   alpha sweep --maps-dir ../shared/maps --solver lacam --agents 10,50,100 --scens 1,2,3
    #[command(verbatim_doc_comment)]
    Sweep(SweepArgs),
    /// Print one agent's observation: the static graph (nodes with node accessibility `na`,
    /// detour-to-goal `dg` and off-route degree `od`, raw distances), the intent records it
    /// holds, its 9×9 field of view (channels: agents, own goal, others' goals, obstacles) and
    /// goal vector, and its valid actions. `--steps K` first runs K simulator steps.
    ///
    ///   alpha features --map m.map --scen m.scen --agents 8 --agent 0 --steps 5 --json
    #[command(verbatim_doc_comment)]
    Features(FeaturesArgs),
    /// Draw an episode record (from `alpha sim --record`) as an animated GIF or SVG, or its last
    /// state as a PNG: agents as discs, goals as squares of the same colour, fading trails.
    Render(RenderArgs),
    /// Create, describe, check and quantize network weight blobs.
    #[command(subcommand)]
    Model(ModelCommand),
}

#[derive(Subcommand, Debug)]
enum ModelCommand {
    /// Write a blob of seeded random weights for the default network configuration (the same
    /// seed gives the same bytes): matrices and biases uniform in ±1/√fan-in, LayerNorm gains 1
    /// and shifts 0. Int8 blobs are quantized with one scale per stored row.
    ///
    ///   alpha model init --seed 1 -o m.blob
    ///   alpha model init --seed 1 --precision f32 -o m-f32.blob
    #[command(verbatim_doc_comment)]
    Init {
        /// Seed of every random weight.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Storage of the weight matrices.
        #[arg(long, value_enum, default_value_t = PrecisionArg::Int8)]
        precision: PrecisionArg,
        /// Output blob file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Print a blob's network configuration, parameter count, sizes (file, and the tensor bytes at
    /// f32 and int8) and the multiply-accumulates of one decision.
    ///
    ///   alpha model info m.blob
    ///   alpha model info m.blob --agents 128 --nodes 50 --tensors
    #[command(verbatim_doc_comment)]
    Info {
        /// The blob file.
        blob: PathBuf,
        /// Dynamic-graph tokens (intent records, the robot's own included) for the MAC count.
        #[arg(long, default_value_t = 64)]
        agents: usize,
        /// Static-graph tokens (map nodes, ego and goal included) for the MAC count.
        #[arg(long, default_value_t = 50)]
        nodes: usize,
        /// Also list every tensor: name, shape, storage and bytes.
        #[arg(long)]
        tensors: bool,
    },
    /// Validate a blob (magic, version, checksum, every shape against the configuration) and
    /// run one forward pass on a generated observation at every precision the blob supports.
    /// Prints OK, or the error, and exits non-zero on failure.
    ///
    ///   alpha model check m.blob
    #[command(verbatim_doc_comment)]
    Check {
        /// The blob file.
        blob: PathBuf,
    },
    /// Quantize an f32 blob to int8: symmetric, one scale per stored row (s = max|w| / 127),
    /// weights rounded half away from zero; vectors stay f32.
    ///
    ///   alpha model quantize m-f32.blob -o m.blob
    #[command(verbatim_doc_comment)]
    Quantize {
        /// The f32 blob file.
        input: PathBuf,
        /// Output int8 blob file.
        #[arg(short, long)]
        output: PathBuf,
    },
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

/// The name of a precision, as its flag value.
fn precision_name(p: Precision) -> &'static str {
    match p {
        Precision::F32 => "f32",
        Precision::Int8 => "int8",
    }
}

#[derive(Subcommand, Debug)]
enum MapCommand {
    /// Generate a seeded map (the same seed always gives the same map) and write it as a
    /// MovingAI `.map` file. All free cells of a generated map form one connected region.
    Gen {
        /// Map family: room (the paper's room-like maps), random (obstacle density 0.2),
        /// warehouse (shelf blocks and aisles) or maze (corridors).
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
    /// Print a map's size, free cells and obstacle density.
    Info {
        /// The `.map` file.
        map: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
enum ScenCommand {
    /// Sample a seeded instance (distinct starts, distinct goals, each goal reachable from its
    /// start) and write it as a MovingAI `.scen` file; the optimal-length column holds the
    /// 4-connected shortest-path length.
    Gen {
        /// The `.map` file the scenario is for.
        #[arg(long)]
        map: PathBuf,
        /// Number of agents.
        #[arg(long)]
        agents: usize,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output `.scen` file.
        #[arg(short, long)]
        output: PathBuf,
    },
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

/// Colour of skeleton cells in `map show --nodes`.
const SKELETON_COLOUR: Rgb = Rgb::new(158, 202, 225);
/// Colour of graph nodes in `map show --nodes`.
const NODE_COLOUR: Rgb = Rgb::new(214, 39, 40);

#[derive(Clone, Copy, Debug, ValueEnum)]
enum PolicyName {
    /// Every agent follows its own shortest path and waits when blocked (the naive baseline).
    ShortestPath,
    /// Execute a LaCAM* plan (the instance is solved first, within `--time-limit`).
    #[value(name = "expert:lacam-star")]
    ExpertLacamStar,
    /// Execute a LaCAM plan.
    #[value(name = "expert:lacam")]
    ExpertLacam,
    /// Execute an ODrM* plan (eps 2.0).
    #[value(name = "expert:odrm")]
    ExpertOdrm,
}

/// The `--policy` of `sim`: a built-in policy or a model blob.
#[derive(Clone, Debug)]
enum PolicyArg {
    /// A built-in policy.
    Builtin(PolicyName),
    /// The learned policy with the weights of this blob file.
    Model(PathBuf),
}

fn parse_policy(s: &str) -> Result<PolicyArg, String> {
    if let Some(path) = s.strip_prefix("model:") {
        if path.is_empty() {
            return Err("'model:' needs a blob file, e.g. model:m.blob".to_owned());
        }
        return Ok(PolicyArg::Model(PathBuf::from(path)));
    }
    PolicyName::from_str(s, false).map(PolicyArg::Builtin).map_err(|_| {
        format!("'{s}' is not a policy: use shortest-path, expert:lacam-star, expert:lacam, expert:odrm or model:FILE")
    })
}

#[derive(clap::Args, Debug)]
struct SimArgs {
    /// The `.map` file.
    #[arg(long)]
    map: PathBuf,
    /// Scenario files; each gives one episode with its first `--agents` agents.
    #[arg(long)]
    scen: Vec<PathBuf>,
    /// Without `--scen`: number of random instances to sample.
    #[arg(long, default_value_t = 1)]
    instances: usize,
    /// Without `--scen`: seed of the first sampled instance (instance k uses seed + k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of agents.
    #[arg(long)]
    agents: usize,
    /// The policy that acts for every agent: shortest-path (each agent follows its own shortest
    /// path, waiting when blocked), expert:lacam-star, expert:lacam, expert:odrm (execute the
    /// planner's plan, solved first within `--time-limit`), or model:FILE (the learned policy with
    /// the weights of blob FILE, one decentralized robot per agent).
    #[arg(long, default_value = "shortest-path", value_parser = parse_policy)]
    policy: PolicyArg,
    /// With `model:`: arithmetic of the forward pass (int8 on an f32 blob quantizes it in memory
    /// first; f32 on an int8 blob runs its dequantized weights). Default int8.
    #[arg(long, value_enum)]
    precision: Option<PrecisionArg>,
    /// With `model:`: sample each action from the policy's softmax with this seed (each robot
    /// mixes in its id) instead of taking the most likely one.
    #[arg(long)]
    sample_seed: Option<u64>,
    /// Step limit of an episode.
    #[arg(long, default_value_t = EVALUATION_STEP_LIMIT)]
    max_steps: usize,
    /// Planning time limit of an `expert:` policy, per instance.
    #[arg(long, default_value = "10s", value_parser = parse_duration)]
    time_limit: Duration,
    /// Write the episode record (JSON) here; needs exactly one episode.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the summary and every episode's metrics as JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Expert planners, as a flag value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum SolverName {
    /// ODrM*: M* with operator decomposition and recursive collision sets, inflated by `--eps`.
    Odrm,
    /// LaCAM: fast, complete configuration search over PIBT successors.
    Lacam,
    /// LaCAM*: LaCAM, then anytime refinement of the sum of costs until the time limit.
    LacamStar,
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
    #[arg(long)]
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

#[derive(clap::Args, Debug)]
struct SolveArgs {
    #[command(flatten)]
    instance: InstanceArgs,
    /// The planner.
    #[arg(long, value_enum, default_value_t = SolverName::LacamStar)]
    solver: SolverName,
    /// Inflation of ODrM*'s heuristic (1.0 = optimal).
    #[arg(long, default_value_t = 2.0)]
    eps: f64,
    /// Time limit, e.g. `10s`, `500ms`, `2m` (plain numbers are seconds).
    #[arg(long, default_value = "10s", value_parser = parse_duration)]
    time_limit: Duration,
    /// Seed of the planner's random tie-breaks (LaCAM).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write `{"solved": bool, "paths": [[[row, col], ...], ...]}` and the metrics here.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
struct SweepArgs {
    /// Folder of MovingAI maps and their `NAME-random-K.scen` scenarios.
    #[arg(long)]
    maps_dir: PathBuf,
    /// Only these maps (names without `.map`); all maps of the folder by default.
    #[arg(long, value_delimiter = ',')]
    maps: Vec<String>,
    /// Scenario numbers K of `NAME-random-K.scen`.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    scens: Vec<u32>,
    /// Team sizes.
    #[arg(long, value_delimiter = ',', default_value = "10,50")]
    agents: Vec<usize>,
    /// The planner.
    #[arg(long, value_enum, default_value_t = SolverName::Lacam)]
    solver: SolverName,
    /// Inflation of ODrM*'s heuristic.
    #[arg(long, default_value_t = 2.0)]
    eps: f64,
    /// Time limit of each solve.
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    time_limit: Duration,
    /// Seed of the planner's random tie-breaks.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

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

#[derive(clap::Args, Debug)]
struct FeaturesArgs {
    #[command(flatten)]
    instance: InstanceArgs,
    /// The agent whose observation is printed (0-based).
    #[arg(long, default_value_t = 0)]
    agent: usize,
    /// Simulator steps to run first.
    #[arg(long, default_value_t = 0)]
    steps: usize,
    /// The policy that acts during those steps.
    #[arg(long, value_enum, default_value_t = PolicyName::ShortestPath)]
    policy: PolicyName,
    /// Planning time limit of an `expert:` policy.
    #[arg(long, default_value = "10s", value_parser = parse_duration)]
    time_limit: Duration,
    /// Thinning of the map's skeleton.
    #[arg(long, value_enum, default_value_t = SkeletonArg::Medial)]
    skeleton: SkeletonArg,
    /// Path cells summarised by each intent record.
    #[arg(long, default_value_t = alpha_core::capacity::DEFAULT_INTENT_HORIZON)]
    horizon: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// Episode record written by `alpha sim --record`.
    episode: PathBuf,
    /// Output file: `.gif` (animation), `.svg` (animation) or `.png` (last state).
    #[arg(short, long)]
    output: PathBuf,
    /// Pixels per cell (default: about 800 pixels wide).
    #[arg(long)]
    cell_px: Option<u32>,
    /// Milliseconds per frame.
    #[arg(long, default_value_t = 150)]
    delay_ms: u32,
}

fn parse_kind(s: &str) -> Result<MapKind, String> {
    s.parse::<MapKind>().map_err(|e| e.to_string())
}

/// Appends one line to the command's output text (writing to a `String` cannot fail).
macro_rules! outln {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($arg)*);
    }};
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut out = String::new();
    let result = run(cli, &mut out);
    // The output is written once, at the end; a closed pipe (`alpha … | head`) is not an error.
    match std::io::stdout().lock().write_all(out.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            eprintln!("error: cannot write the output: {e}");
            return ExitCode::FAILURE;
        }
        _ => {}
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli, out: &mut String) -> anyhow::Result<()> {
    match cli.command {
        Command::Map(MapCommand::Gen {
            kind,
            size,
            seed,
            output,
        }) => {
            let grid = generate(kind, size, seed)?;
            MovingAiMap::from_grid(&grid).write(&output)?;
            outln!(
                out,
                "wrote {} ({kind} {size}×{size}, seed {seed}, obstacle density {:.3})",
                output.display(),
                grid.obstacle_count() as f64 / grid.cell_count() as f64
            );
            Ok(())
        }
        Command::Map(MapCommand::Show {
            map,
            output,
            cell_px,
            nodes,
            skeleton,
        }) => {
            let grid = read_grid(&map)?;
            let graph = nodes.then(|| MapFeatures::build(&grid, skeleton.into())).transpose()?;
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
        Command::Map(MapCommand::Info { map }) => {
            let grid = read_grid(&map)?;
            outln!(
                out,
                "{}: {} rows × {} cols, {} free cells, obstacle density {:.3}, free space {}",
                map.display(),
                grid.height(),
                grid.width(),
                grid.free_count(),
                grid.obstacle_count() as f64 / grid.cell_count() as f64,
                alpha_train::generate::free_space(&grid)
            );
            Ok(())
        }
        Command::Scen(ScenCommand::Gen {
            map,
            agents,
            seed,
            output,
        }) => {
            let grid = read_grid(&map)?;
            let instance = sample_instance(&grid, agents, seed)?;
            let fields = GoalFields::new(&grid, instance.goals())?;
            let lengths: Vec<f64> = instance
                .starts()
                .iter()
                .enumerate()
                .map(|(i, s)| f64::from(fields.distance(i, *s)))
                .collect();
            let name = map
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            Scenario::from_instance(&instance, &name, &grid, &lengths)?.write(&output)?;
            outln!(out, "wrote {} ({agents} agents, seed {seed})", output.display());
            Ok(())
        }
        Command::Sim(args) => simulate(args, out),
        Command::Features(args) => features(args, out),
        Command::Solve(args) => solve(args, out),
        Command::Sweep(args) => sweep(args, out),
        Command::Model(command) => model_command(command, out),
        Command::Render(args) => {
            let record = EpisodeRecord::read(&args.episode)?;
            render_episode(&record, &args)?;
            outln!(
                out,
                "wrote {} ({} steps, {} agents)",
                args.output.display(),
                record.steps.len(),
                record.starts.len()
            );
            Ok(())
        }
    }
}

fn read_grid(path: &Path) -> anyhow::Result<HostGrid> {
    Ok(MovingAiMap::read(path)?.grid()?)
}

/// The episodes of a `sim` run, each with the label printed for it.
fn instances(args: &SimArgs, grid: &HostGrid) -> anyhow::Result<Vec<(String, Instance)>> {
    if args.scen.is_empty() {
        return (0..args.instances as u64)
            .map(|k| {
                let seed = args.seed + k;
                Ok((format!("seed {seed}"), sample_instance(grid, args.agents, seed)?))
            })
            .collect();
    }
    args.scen
        .iter()
        .map(|path| {
            let scen = Scenario::read(path)?;
            scen.validate(grid)?;
            Ok((path.display().to_string(), scen.instance(grid, args.agents)?))
        })
        .collect()
}

/// The model of `sim --policy model:FILE`: the blob bytes at the precision asked for.
struct SimModel {
    bytes: Vec<u8>,
    settings: ModelSettings,
    /// Whether an f32 blob was quantized in memory for an int8 run.
    quantized: bool,
}

impl SimModel {
    /// Reads and validates the blob; quantizes an f32 blob in memory for an int8 run.
    fn load(path: &Path, args: &SimArgs) -> anyhow::Result<Self> {
        let precision: Precision = args.precision.unwrap_or(PrecisionArg::Int8).into();
        let bytes = model::load(path)?;
        let stored = Blob::read(&bytes)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
            .precision();
        let quantized = precision == Precision::Int8 && stored == Precision::F32;
        let bytes = if quantized {
            model::quantize_blob(&bytes).with_context(|| format!("{}: cannot quantize", path.display()))?
        } else {
            bytes
        };
        let choice = match args.sample_seed {
            Some(seed) => ActionChoice::Sampled { seed },
            None => ActionChoice::Greedy,
        };
        Ok(SimModel {
            bytes,
            settings: ModelSettings {
                precision,
                choice,
                ..ModelSettings::default()
            },
            quantized,
        })
    }

    /// How the model runs, for the output.
    fn describe(&self) -> String {
        let choice = match self.settings.choice {
            ActionChoice::Greedy => "greedy".to_owned(),
            ActionChoice::Sampled { seed } => format!("sampled, seed {seed}"),
        };
        let quantized = if self.quantized { ", quantized in memory" } else { "" };
        format!("{}{quantized}, {choice}", precision_name(self.settings.precision))
    }
}

fn simulate(args: SimArgs, out: &mut String) -> anyhow::Result<()> {
    let grid = read_grid(&args.map)?;
    let model = match &args.policy {
        PolicyArg::Model(path) => Some(SimModel::load(path, &args)?),
        PolicyArg::Builtin(_) => {
            if args.precision.is_some() || args.sample_seed.is_some() {
                bail!("--precision and --sample-seed apply only to --policy model:FILE");
            }
            None
        }
    };
    let episodes = instances(&args, &grid)?;
    if args.record.is_some() && episodes.len() != 1 {
        bail!(
            "--record writes one episode, but this run has {} (give one --scen or --instances 1)",
            episodes.len()
        );
    }
    // The network and the map's graph nodes are built once and borrowed by every episode's robots.
    let blob = model
        .as_ref()
        .map(|m| Blob::read(&m.bytes))
        .transpose()
        .context("the model blob")?;
    let network = blob.as_ref().map(Network::new).transpose().context("the model blob")?;
    let map_features = network
        .as_ref()
        .map(|_| MapFeatures::build(&grid, Thinning::MedialAxis))
        .transpose()?;
    let bar = progress_bar(episodes.len(), "episodes");
    if episodes.len() < 2 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let mut metrics = Vec::new();
    let mut times = Vec::new();
    let mut labels = Vec::new();
    let mut vetoes = Vec::new();
    for (label, instance) in &episodes {
        let record = args.record.is_some();
        let (episode, episode_vetoes) = match (&args.policy, &model, &network, &map_features) {
            (PolicyArg::Model(_), Some(model), Some(network), Some(map)) => {
                let mut buffers = TeamBuffers::new(instance.agents(), grid.cell_count(), network.needs_full_layers());
                let mut policy = ModelPolicy::new(
                    &grid,
                    map.graph.nodes(),
                    network,
                    instance.goals(),
                    model.settings,
                    &mut buffers,
                )
                .with_context(|| label.clone())?;
                let episode =
                    run_episode(&grid, instance, &mut policy, args.max_steps, record).with_context(|| label.clone())?;
                (episode, Some(policy.vetoes()))
            }
            (PolicyArg::Builtin(name), ..) => {
                let mut policy = make_policy(*name, &grid, instance, args.time_limit)?;
                let episode = run_episode(&grid, instance, policy.as_mut(), args.max_steps, record)
                    .with_context(|| label.clone())?;
                (episode, None)
            }
            _ => bail!("internal error: the model of --policy was not loaded"),
        };
        if let (Some(path), Some(steps)) = (&args.record, episode.steps) {
            let record = EpisodeRecord {
                map_name: args.map.display().to_string(),
                map: MovingAiMap::from_grid(&grid).rows(),
                starts: instance.starts().to_vec(),
                goals: instance.goals().to_vec(),
                policy: sim_policy_name(&args.policy),
                steps,
                metrics: episode.metrics.clone(),
            };
            record.write(path)?;
        }
        metrics.push(episode.metrics);
        times.push(episode.step_time_us);
        labels.push(label.clone());
        vetoes.push(episode_vetoes);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary = Summary::of(&metrics, &times);
    let total_vetoes: Option<usize> = model.as_ref().map(|_| vetoes.iter().flatten().sum());
    if args.json {
        let episodes: Vec<_> = labels
            .iter()
            .zip(&metrics)
            .zip(&vetoes)
            .map(|((l, m), v)| serde_json::json!({"instance": l, "metrics": m, "vetoes": v}))
            .collect();
        outln!(
            out,
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "summary": summary,
                "vetoes": total_vetoes,
                "episodes": episodes,
            }))?
        );
    } else {
        let how = model
            .as_ref()
            .map_or_else(String::new, |m| format!(" ({})", m.describe()));
        outln!(
            out,
            "map {}  agents {}  policy {}{how}  episodes {}  step limit {}",
            args.map.display(),
            args.agents,
            sim_policy_name(&args.policy),
            summary.episodes,
            args.max_steps
        );
        if metrics.len() > 1 {
            let veto_head = if model.is_some() {
                format!(" {:>7}", "vetoes")
            } else {
                String::new()
            };
            outln!(out, "{:<40} {:>6} {:>6} {:>4}{veto_head}", "instance", "MS", "AR", "SR");
            for ((l, m), v) in labels.iter().zip(&metrics).zip(&vetoes) {
                let veto = v.map_or_else(String::new, |v| format!(" {v:>7}"));
                outln!(
                    out,
                    "{:<40} {:>6} {:>6.3} {:>4}{veto}",
                    l,
                    m.makespan,
                    m.arrival_rate,
                    u8::from(m.success)
                );
            }
        }
        let veto = total_vetoes.map_or_else(String::new, |v| format!("  vetoes {v}"));
        outln!(
            out,
            "MS {:.1}  AR {:.3}  SR {:.3}  executed collisions {}{veto}  wall time {:.1} µs/step",
            summary.makespan,
            summary.arrival_rate,
            summary.success_rate,
            summary.executed_collisions,
            summary.step_time_us
        );
    }
    if let Some(path) = &args.record {
        eprintln!("recorded {}", path.display());
    }
    Ok(())
}

/// The flag spelling of `sim`'s `--policy`.
fn sim_policy_name(policy: &PolicyArg) -> String {
    match policy {
        PolicyArg::Builtin(name) => policy_name(*name),
        PolicyArg::Model(path) => format!("model:{}", path.display()),
    }
}

fn model_command(command: ModelCommand, out: &mut String) -> anyhow::Result<()> {
    match command {
        ModelCommand::Init {
            seed,
            precision,
            output,
        } => {
            let config = NetConfig::default();
            let bytes = model::random_blob(&config, seed, precision.into())?;
            model::write(&output, &bytes)?;
            outln!(
                out,
                "wrote {} ({} blob, seed {seed}, {} parameters, {} bytes)",
                output.display(),
                precision_name(precision.into()),
                config.parameters()?,
                bytes.len()
            );
            Ok(())
        }
        ModelCommand::Info {
            blob,
            agents,
            nodes,
            tensors,
        } => model_info(&blob, agents, nodes, tensors, out),
        ModelCommand::Check { blob } => model_check(&blob, out),
        ModelCommand::Quantize { input, output } => {
            let bytes = model::load(&input)?;
            let int8 = model::quantize_blob(&bytes).with_context(|| format!("{}: cannot quantize", input.display()))?;
            model::write(&output, &int8)?;
            outln!(
                out,
                "wrote {} (int8 blob, {} bytes; the f32 blob has {})",
                output.display(),
                int8.len(),
                bytes.len()
            );
            Ok(())
        }
    }
}

/// A typed blob error, prefixed with the file.
fn blob_error(path: &Path) -> impl Fn(alpha_core::Error) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("{}: {e}", path.display())
}

fn model_info(path: &Path, agents: usize, nodes: usize, tensors: bool, out: &mut String) -> anyhow::Result<()> {
    let bytes = model::load(path)?;
    let blob = Blob::read(&bytes).map_err(blob_error(path))?;
    let c = *blob.config();
    if !(1..=usize::from(c.max_agents)).contains(&agents) {
        bail!(
            "--agents {agents} is outside 1..={} (the network's max_agents)",
            c.max_agents
        );
    }
    if !(1..=usize::from(c.max_nodes)).contains(&nodes) {
        bail!(
            "--nodes {nodes} is outside 1..={} (the network's max_nodes)",
            c.max_nodes
        );
    }
    let scales = blob.feature_scales();
    outln!(
        out,
        "{}: {} blob, {} bytes",
        path.display(),
        precision_name(blob.precision()),
        bytes.len()
    );
    outln!(out, "configuration:");
    let on = |b: bool| if b { "yes" } else { "no" };
    let rows: [(&str, String); 15] = [
        ("cnn_channels", format!("{}, {}", c.cnn_channels[0], c.cnn_channels[1])),
        ("cnn_out", c.cnn_out.to_string()),
        ("vector_out", c.vector_out.to_string()),
        ("embed", c.embed.to_string()),
        ("heads", c.heads.to_string()),
        ("ffn", c.ffn.to_string()),
        ("focus_layers", c.focus_layers.to_string()),
        ("encoder_layers", c.encoder_layers.to_string()),
        ("share_encoder", on(c.share_encoder).to_owned()),
        ("use_static", on(c.use_static).to_owned()),
        ("use_dynamic", on(c.use_dynamic).to_owned()),
        ("hidden", c.hidden.to_string()),
        ("max_nodes", c.max_nodes.to_string()),
        ("max_agents", c.max_agents.to_string()),
        ("fov", c.fov.to_string()),
    ];
    for (name, value) in rows {
        outln!(out, "  {name:<16} {value}");
    }
    outln!(
        out,
        "feature scales: distance {} cells, variance {} cells²",
        scales.distance,
        scales.variance
    );
    outln!(out, "parameters {}", c.parameters()?);
    outln!(
        out,
        "tensor bytes: f32 {}, int8 {}",
        model::payload_bytes(&c, Precision::F32)?,
        model::payload_bytes(&c, Precision::Int8)?
    );
    outln!(
        out,
        "MACs per decision at {agents} agents and {nodes} nodes: {}",
        c.macs(agents, nodes)
    );
    if tensors {
        outln!(out, "{:<32} {:>10} {:>5} {:>8}", "tensor", "shape", "type", "bytes");
        for t in blob.tensors() {
            let shape: Vec<String> = t.shape.iter().map(u32::to_string).collect();
            let storage = if t.scales.is_empty() { "f32" } else { "int8" };
            outln!(
                out,
                "{:<32} {:>10} {:>5} {:>8}",
                t.name,
                shape.join("×"),
                storage,
                t.data.len() + t.scales.len()
            );
        }
    }
    Ok(())
}

/// The observation `model check` runs the network on: agent 0 at its start, on a 20 × 20 room
/// map (seed 1) with 8 agents (seed 1), built by the simulator's observation code.
fn check_input(
    scales: &alpha_core::observation::FeatureScales,
) -> anyhow::Result<alpha_core::observation::NetworkInput> {
    let grid = generate(MapKind::Room, 20, 1)?;
    let instance = sample_instance(&grid, 8, 1)?;
    let mut observer = TeamObserver::new(
        &grid,
        instance.goals(),
        Thinning::MedialAxis,
        alpha_core::capacity::DEFAULT_INTENT_HORIZON,
    )?;
    let sim = Simulator::new(grid.clone(), &instance, Default::default())?;
    let intents = observer.intents(&sim)?;
    Ok(observer.observe(&sim, &intents, 0)?.normalise(scales))
}

fn model_check(path: &Path, out: &mut String) -> anyhow::Result<()> {
    let bytes = model::load(path)?;
    let blob = Blob::read(&bytes).map_err(blob_error(path))?;
    let network = Network::new(&blob).map_err(blob_error(path))?;
    let input = check_input(network.feature_scales()).context("building the check observation")?;
    let precisions: &[Precision] = match blob.precision() {
        Precision::Int8 => &[Precision::Int8, Precision::F32],
        Precision::F32 => &[Precision::F32],
    };
    let mut workspace = Box::new(Workspace::default());
    let mut full = Box::new(FullLayerScratch::new());
    for &p in precisions {
        let mut state = LstmState::default();
        let o = network
            .forward_with(p, &input, &mut state, &mut workspace, &mut full)
            .map_err(blob_error(path))?;
        if !(o.logits.iter().all(|l| l.is_finite()) && o.value.is_finite() && o.blocking.is_finite()) {
            bail!(
                "{}: the {} forward pass gave non-finite outputs (logits {:?}, value {}, blocking {})",
                path.display(),
                precision_name(p),
                o.logits,
                o.value,
                o.blocking
            );
        }
        outln!(
            out,
            "{:<4} forward pass: logits [{}], value {:.4}, blocking logit {:.4}",
            precision_name(p),
            o.logits.map(|l| format!("{l:.4}")).join(", "),
            o.value,
            o.blocking
        );
    }
    outln!(out, "{}: OK", path.display());
    Ok(())
}

fn features(args: FeaturesArgs, out: &mut String) -> anyhow::Result<()> {
    let (grid, instance) = args.instance.load()?;
    let agents = instance.agents();
    if args.agent >= agents {
        bail!(
            "--agent {} does not exist: the team has agents 0 to {}",
            args.agent,
            agents.saturating_sub(1)
        );
    }
    let mut observer = TeamObserver::new(&grid, instance.goals(), args.skeleton.into(), args.horizon)?;
    let mut sim = Simulator::new(grid.clone(), &instance, Default::default())?;
    let mut policy = make_policy(args.policy, &grid, &instance, args.time_limit)?;
    let mut actions = vec![alpha_core::Action::Wait; agents];
    for _ in 0..args.steps {
        policy.act(&sim, &mut actions)?;
        sim.step(&actions)?;
    }
    let intents = observer.intents(&sim)?;
    let obs = observer.observe(&sim, &intents, args.agent)?;
    if args.json {
        outln!(out, "{}", features_json(&obs));
        return Ok(());
    }
    let cell = sim.positions()[args.agent];
    outln!(
        out,
        "agent {} at (row {}, col {}), goal (row {}, col {}), after {} steps",
        args.agent,
        cell.row,
        cell.col,
        instance.goals()[args.agent].row,
        instance.goals()[args.agent].col,
        args.steps
    );
    outln!(
        out,
        "static graph: {} tokens ({} map nodes)",
        obs.static_graph.len(),
        observer.map.graph.len()
    );
    outln!(
        out,
        "{:>5} {:>5} {:>5} {:>5} {:>5} {:>5}",
        "token",
        "row",
        "col",
        "na",
        "dg",
        "od"
    );
    for (k, n) in obs.static_graph.nodes().iter().enumerate() {
        let tag = if k == obs.static_graph.ego() {
            " ego"
        } else if k == obs.static_graph.goal() {
            " goal"
        } else {
            ""
        };
        outln!(
            out,
            "{k:>5} {:>5} {:>5} {:>5} {:>5} {:>5}{tag}",
            n.cell.row,
            n.cell.col,
            n.na,
            n.dg,
            n.od
        );
    }
    outln!(out, "intent records held: {}", obs.intents.len());
    let names = ["agents", "own goal", "others' goals", "obstacles"];
    for (name, plane) in names.iter().zip(&obs.local.channels) {
        outln!(out, "fov {name}:");
        for row in plane {
            outln!(
                out,
                "  {}",
                row.iter().map(|v| if *v != 0 { '#' } else { '.' }).collect::<String>()
            );
        }
    }
    outln!(
        out,
        "goal vector [dx, dy, distance, previous action]: {:?}",
        obs.local.vector
    );
    outln!(out, "valid actions: {:?}", obs.valid.iter().collect::<Vec<_>>());
    Ok(())
}

/// Runs the chosen planner; a returned plan has passed the validator.
fn run_solver(
    solver: SolverName,
    grid: &HostGrid,
    instance: &Instance,
    eps: f64,
    time_limit: Duration,
    seed: u64,
) -> anyhow::Result<SolveReport> {
    let report = match solver {
        SolverName::Odrm => odrm::solve(grid, instance, &odrm::OdrmConfig { eps, time_limit }),
        SolverName::Lacam | SolverName::LacamStar => {
            let config = lacam::LacamConfig {
                star: solver == SolverName::LacamStar,
                time_limit,
                seed,
            };
            lacam::solve(grid, instance, &config)
        }
    };
    if let SolveOutcome::Solved(plan) = &report.outcome {
        validate(grid, instance, plan).context("the planner returned an invalid plan")?;
    }
    if let SolveOutcome::InvalidInstance(error) = &report.outcome {
        anyhow::bail!("the instance does not fit the map: {error}");
    }
    Ok(report)
}

fn solve(args: SolveArgs, out: &mut String) -> anyhow::Result<()> {
    let (grid, instance) = args.instance.load()?;
    let report = run_solver(args.solver, &grid, &instance, args.eps, args.time_limit, args.seed)?;
    let time = report.elapsed.as_secs_f64();
    let (solved, paths, metrics) = match &report.outcome {
        SolveOutcome::Solved(plan) => (true, plan.paths.clone(), Some(metrics(&grid, &instance, plan)?)),
        SolveOutcome::NoSolution | SolveOutcome::Timeout | SolveOutcome::InvalidInstance(_) => {
            (false, Vec::new(), None)
        }
    };
    outln!(
        out,
        "map {}  agents {}  solver {:?}",
        args.instance.map.display(),
        args.instance.agents,
        args.solver
    );
    match (&report.outcome, &metrics) {
        (SolveOutcome::Solved(_), Some(m)) => outln!(
            out,
            "solved in {time:.3} s  sum of costs {} (lower bound {}, ratio {:.3})  makespan {} (lower bound {})  expanded {}",
            m.sum_of_costs,
            m.soc_lower_bound,
            m.sum_of_costs as f64 / m.soc_lower_bound.max(1) as f64,
            m.makespan,
            m.makespan_lower_bound,
            report.expanded
        ),
        (SolveOutcome::NoSolution, _) => outln!(out, "no solution exists (search space exhausted in {time:.3} s)"),
        _ => outln!(out, "not solved: time limit of {:?} reached", args.time_limit),
    }
    if let Some(path) = &args.json {
        let json = serde_json::json!({
            "solved": solved,
            "paths": paths,
            "time_s": time,
            "sum_of_costs": metrics.map(|m| m.sum_of_costs),
            "makespan": metrics.map(|m| m.makespan),
            "soc_lower_bound": metrics.map(|m| m.soc_lower_bound),
            "makespan_lower_bound": metrics.map(|m| m.makespan_lower_bound),
        });
        alpha_train::atomic_file::write(path, json.to_string().as_bytes())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    Ok(())
}

/// The policy of `--policy`; an expert that finds no plan within `time_limit` leaves every agent
/// waiting, so the episode counts as a failure.
/// The flag spelling of a policy (`shortest-path`, `expert:lacam-star`, …).
fn policy_name(name: PolicyName) -> String {
    name.to_possible_value()
        .map_or_else(|| format!("{name:?}"), |v| v.get_name().to_owned())
}

fn sweep(args: SweepArgs, out: &mut String) -> anyhow::Result<()> {
    let mut maps = args.maps.clone();
    if maps.is_empty() {
        for entry in std::fs::read_dir(&args.maps_dir).with_context(|| format!("{}", args.maps_dir.display()))? {
            let path = entry?.path();
            if path.extension().is_some_and(|e| e == "map")
                && let Some(stem) = path.file_stem()
            {
                maps.push(stem.to_string_lossy().into_owned());
            }
        }
        maps.sort();
    }
    let runs = maps.len() * args.agents.len() * args.scens.len();
    let bar = progress_bar(runs, "solves");
    outln!(
        out,
        "solver {}  time limit {:?}",
        solver_name(args.solver),
        args.time_limit
    );
    outln!(out, "| map | agents | solved | median time (ms) | median SoC / LB |");
    outln!(out, "|---|---|---|---|---|");
    for name in &maps {
        let grid = read_grid(&args.maps_dir.join(format!("{name}.map")))?;
        for &agents in &args.agents {
            let (mut times, mut ratios) = (Vec::new(), Vec::new());
            for k in &args.scens {
                let scen = Scenario::read(&args.maps_dir.join(format!("{name}-random-{k}.scen")))?;
                scen.validate(&grid)?;
                let instance = scen.instance(&grid, agents)?;
                let report = run_solver(args.solver, &grid, &instance, args.eps, args.time_limit, args.seed)?;
                times.push(report.elapsed.as_secs_f64());
                if let SolveOutcome::Solved(plan) = &report.outcome {
                    let m = metrics(&grid, &instance, plan)?;
                    ratios.push(m.sum_of_costs as f64 / m.soc_lower_bound.max(1) as f64);
                }
                bar.inc(1);
            }
            let ratio = median(&mut ratios).map_or_else(|| "–".to_owned(), |r| format!("{r:.3}"));
            outln!(
                out,
                "| {name} | {agents} | {:.0}% | {:.2} | {ratio} |",
                100.0 * ratios.len() as f64 / times.len().max(1) as f64,
                1000.0 * median(&mut times).unwrap_or(0.0)
            );
        }
    }
    bar.finish_and_clear();
    Ok(())
}

/// A progress bar over `len` items called `what` (drawn on standard error, hidden when that is
/// not a terminal).
fn progress_bar(len: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {what}, {{elapsed}} elapsed, eta {{eta}}");
    bar.set_style(ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    bar
}

/// The median of `values` (mean of the middle two for an even count), `None` when empty.
fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some((values[n / 2 - 1] + values[n / 2]) / 2.0),
    }
}

/// The flag spelling of a solver.
fn solver_name(solver: SolverName) -> String {
    solver
        .to_possible_value()
        .map_or_else(|| format!("{solver:?}"), |v| v.get_name().to_owned())
}

fn make_policy(
    name: PolicyName,
    grid: &HostGrid,
    instance: &Instance,
    time_limit: Duration,
) -> anyhow::Result<Box<dyn Policy>> {
    let solver = match name {
        PolicyName::ShortestPath => return Ok(Box::new(ShortestPath::new(grid, instance.goals())?)),
        PolicyName::ExpertLacamStar => SolverName::LacamStar,
        PolicyName::ExpertLacam => SolverName::Lacam,
        PolicyName::ExpertOdrm => SolverName::Odrm,
    };
    let report = run_solver(solver, grid, instance, 2.0, time_limit, 0)?;
    Ok(match report.outcome {
        SolveOutcome::Solved(plan) => Box::new(PlanPolicy::new(grid, instance, plan)?),
        SolveOutcome::NoSolution | SolveOutcome::Timeout | SolveOutcome::InvalidInstance(_) => Box::new(Stay),
    })
}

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

fn render_episode(record: &EpisodeRecord, args: &RenderArgs) -> anyhow::Result<()> {
    let grid = record.grid()?;
    let states = record
        .replay()
        .with_context(|| format!("{}: the record does not replay", args.episode.display()))?;
    let trajectory = Trajectory {
        grid: &grid,
        goals: &record.goals,
        states: &states,
    };
    let options = AnimationOptions {
        cell_px: args.cell_px,
        frame_delay_ms: args.delay_ms,
        ..Default::default()
    };
    Ok(trajectory.write(&args.output, &options)?)
}
