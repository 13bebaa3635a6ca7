//! The `alpha` command: maps, scenarios, simulation and pictures for the ALPHA MAPF planner.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use alpha_core::{HostGrid, Thinning};
use alpha_train::episode::{EpisodeRecord, run_episode};
use alpha_train::expert::plan_policy::PlanPolicy;
use alpha_train::expert::validate::{metrics, validate};
use alpha_train::expert::{SolveOutcome, SolveReport, lacam, odrm};
use alpha_train::features::{MapFeatures, TeamObserver, features_json};
use alpha_train::generate::{MapKind, generate};
use alpha_train::instance::{Instance, sample_instance};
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
    /// The policy that acts for every agent.
    #[arg(long, value_enum, default_value_t = PolicyName::ShortestPath)]
    policy: PolicyName,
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
        let instance = scen.instance(self.agents)?;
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
                if alpha_train::generate::is_connected(&grid) {
                    "connected"
                } else {
                    "split into several regions"
                }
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
            let fields = GoalFields::new(&grid, &instance.goals)?;
            let lengths: Vec<f64> = instance
                .starts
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
            Ok((path.display().to_string(), scen.instance(args.agents)?))
        })
        .collect()
}

fn simulate(args: SimArgs, out: &mut String) -> anyhow::Result<()> {
    let grid = read_grid(&args.map)?;
    let episodes = instances(&args, &grid)?;
    if args.record.is_some() && episodes.len() != 1 {
        bail!(
            "--record writes one episode, but this run has {} (give one --scen or --instances 1)",
            episodes.len()
        );
    }
    let bar = progress_bar(episodes.len(), "episodes");
    if episodes.len() < 2 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let mut metrics = Vec::new();
    let mut times = Vec::new();
    let mut labels = Vec::new();
    for (label, instance) in &episodes {
        let mut policy = make_policy(args.policy, &grid, instance, args.time_limit)?;
        let episode = run_episode(&grid, instance, policy.as_mut(), args.max_steps, args.record.is_some())
            .with_context(|| label.clone())?;
        if let (Some(path), Some(steps)) = (&args.record, episode.steps) {
            let record = EpisodeRecord {
                map_name: args.map.display().to_string(),
                map: MovingAiMap::from_grid(&grid).rows(),
                starts: instance.starts.clone(),
                goals: instance.goals.clone(),
                policy: policy_name(args.policy),
                steps,
                metrics: episode.metrics.clone(),
            };
            record.write(path)?;
        }
        metrics.push(episode.metrics);
        times.push(episode.step_time_us);
        labels.push(label.clone());
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary = Summary::of(&metrics, &times);
    if args.json {
        let episodes: Vec<_> = labels
            .iter()
            .zip(&metrics)
            .map(|(l, m)| serde_json::json!({"instance": l, "metrics": m}))
            .collect();
        outln!(
            out,
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"summary": summary, "episodes": episodes}))?
        );
    } else {
        outln!(
            out,
            "map {}  agents {}  policy {}  episodes {}  step limit {}",
            args.map.display(),
            args.agents,
            policy_name(args.policy),
            summary.episodes,
            args.max_steps
        );
        if metrics.len() > 1 {
            outln!(out, "{:<40} {:>6} {:>6} {:>4}", "instance", "MS", "AR", "SR");
            for (l, m) in labels.iter().zip(&metrics) {
                outln!(
                    out,
                    "{:<40} {:>6} {:>6.3} {:>4}",
                    l,
                    m.makespan,
                    m.arrival_rate,
                    u8::from(m.success)
                );
            }
        }
        outln!(
            out,
            "MS {:.1}  AR {:.3}  SR {:.3}  executed collisions {}  wall time {:.1} µs/step",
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
    let mut observer = TeamObserver::new(&grid, &instance.goals, args.skeleton.into(), args.horizon)?;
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
        instance.goals[args.agent].row,
        instance.goals[args.agent].col,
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
    Ok(report)
}

fn solve(args: SolveArgs, out: &mut String) -> anyhow::Result<()> {
    let (grid, instance) = args.instance.load()?;
    let report = run_solver(args.solver, &grid, &instance, args.eps, args.time_limit, args.seed)?;
    let time = report.elapsed.as_secs_f64();
    let (solved, paths, metrics) = match &report.outcome {
        SolveOutcome::Solved(plan) => (true, plan.paths.clone(), Some(metrics(&grid, &instance, plan)?)),
        SolveOutcome::NoSolution | SolveOutcome::Timeout => (false, Vec::new(), None),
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
                let instance = scen.instance(agents)?;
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
        PolicyName::ShortestPath => return Ok(Box::new(ShortestPath::new(grid, &instance.goals)?)),
        PolicyName::ExpertLacamStar => SolverName::LacamStar,
        PolicyName::ExpertLacam => SolverName::Lacam,
        PolicyName::ExpertOdrm => SolverName::Odrm,
    };
    let report = run_solver(solver, grid, instance, 2.0, time_limit, 0)?;
    Ok(match report.outcome {
        SolveOutcome::Solved(plan) => Box::new(PlanPolicy::new(grid, instance, plan)?),
        SolveOutcome::NoSolution | SolveOutcome::Timeout => Box::new(Stay),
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
