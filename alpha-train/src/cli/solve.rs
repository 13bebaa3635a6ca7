//! `alpha solve` and `alpha sweep`: the expert planners on one instance, or over a folder of
//! benchmark maps.

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use alpha_core::HostGrid;
use alpha_train::data::Expert;
use alpha_train::expert::lacam::Switches;
use alpha_train::expert::lns::{self, LnsConfig, Replanner};
use alpha_train::expert::validate::metrics;
use alpha_train::expert::{Improvement, SolveOutcome, SolveReport, lacam, odrm};
use alpha_train::instance::Instance;
use alpha_train::movingai::Scenario;
use anyhow::Context;
use clap::ValueEnum;

use super::{InstanceArgs, flag_name, parse_count, parse_duration, parse_eps, progress_bar, read_grid};

/// Expert planners, as a flag value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SolverName {
    /// ODrM*: M* with operator decomposition and recursive collision sets, inflated by `--eps`.
    Odrm,
    /// LaCAM: fast, complete configuration search over PIBT successors.
    Lacam,
    /// LaCAM*: LaCAM, then anytime refinement of the sum of costs until the time limit.
    LacamStar,
    /// LaCAM's first plan refined by large neighbourhood search (MAPF-LNS) until the time limit.
    LacamLns,
}

impl SolverName {
    /// The data generator's expert of the same name (ODrM\* with `eps`).
    fn expert(self, eps: f64) -> Expert {
        match self {
            SolverName::Odrm => Expert::Odrm { eps },
            SolverName::Lacam => Expert::Lacam,
            SolverName::LacamStar => Expert::LacamStar,
            SolverName::LacamLns => Expert::LacamLns,
        }
    }
}

/// LaCAM's successor generation (the lacam3 techniques), as flags; each left out takes the
/// planner's default.
#[derive(clap::Args, Debug, Clone, Copy, Default)]
pub struct SwitchArgs {
    /// Scattering (lacam3's space-utilisation optimisation): before the search every agent gets
    /// a single-agent path that avoids the other agents' paths (at most 10 steps longer than its
    /// shortest), and PIBT steps along it where it can, so fewer agents queue in the same
    /// corridors. Costs its time before the first solution (at most half the time limit). `on`
    /// or `off`; default off (plain LaCAM). `--scatter on --monte-carlo 4` gives lacam's best
    /// first plans; for lacam-lns it helps on the MovingAI warehouse map.
    #[arg(
        long,
        value_name = "on|off",
        hide_possible_values = true,
        value_parser = clap::builder::BoolishValueParser::new()
    )]
    pub scatter: Option<bool>,
    /// Monte-Carlo generation: PIBT successors tried per expansion of the LaCAM search, each with
    /// its own random tie-breaks; the one with the lowest sum of goal distances is kept. 1 is
    /// plain LaCAM; N makes each expansion N times dearer. Default 1.
    #[arg(long, value_name = "N", value_parser = parse_count)]
    pub monte_carlo: Option<usize>,
    /// The search with which lacam-lns replans each agent of a neighbourhood against the
    /// others' paths: astar (space-time A*, one state per cell and time step) or sipp
    /// (safe-interval path planning, one state per cell and safe interval). Both find a cheapest
    /// path; they differ in speed and in which of equally cheap paths they return. Default astar.
    #[arg(long, value_name = "astar|sipp", value_parser = Replanner::from_str)]
    pub replanner: Option<Replanner>,
    /// lacam-lns: after a first plan without scattering, LaCAM once more with it in the time
    /// left, and refine the cheaper of the two plans. The first plan comes as soon as plain
    /// LaCAM's; on the MovingAI warehouse map the scattered plan starts the refinement about 0.5
    /// × the lower bound lower. `on` or `off`; default on.
    #[arg(
        long,
        value_name = "on|off",
        hide_possible_values = true,
        value_parser = clap::builder::BoolishValueParser::new()
    )]
    pub scatter_second: Option<bool>,
}

impl SwitchArgs {
    /// The successor-generation flags over `default`; `None` when neither was given.
    pub fn over(&self, default: Switches) -> Option<Switches> {
        if self.scatter.is_none() && self.monte_carlo.is_none() {
            return None;
        }
        Some(Switches {
            scatter: self.scatter.unwrap_or(default.scatter),
            monte_carlo: self.monte_carlo.unwrap_or(default.monte_carlo),
        })
    }
}

/// The arguments of `solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    instance: InstanceArgs,
    /// The planner.
    #[arg(long, value_enum, default_value_t = SolverName::LacamStar)]
    solver: SolverName,
    /// Inflation of ODrM*'s heuristic (1.0 = optimal).
    #[arg(long, default_value_t = 2.0, value_parser = parse_eps, allow_negative_numbers = true)]
    eps: f64,
    /// Time limit, e.g. `10s`, `500ms`, `2m` (plain numbers are seconds).
    #[arg(long, default_value = "10s", value_parser = parse_duration)]
    time_limit: Duration,
    /// Seed of the planner's random tie-breaks (LaCAM).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    switches: SwitchArgs,
    #[command(flatten)]
    threads: ThreadsArg,
    /// Print `time_s sum_of_costs` each time the plan improves (the first plan, then every better
    /// one of lacam-star and lacam-lns; odrm reports its one plan).
    #[arg(long)]
    anytime_log: bool,
    /// Write `{"solved": bool, "paths": [[[row, col], ...], ...]}` and the metrics here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// The arguments of `sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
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
    #[arg(long, value_delimiter = ',', default_value = "10,50", value_parser = parse_count)]
    agents: Vec<usize>,
    /// The planner.
    #[arg(long, value_enum, default_value_t = SolverName::Lacam)]
    solver: SolverName,
    /// Inflation of ODrM*'s heuristic.
    #[arg(long, default_value_t = 2.0, value_parser = parse_eps, allow_negative_numbers = true)]
    eps: f64,
    /// Time limit of each solve.
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    time_limit: Duration,
    /// Seed of the planner's random tie-breaks.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    switches: SwitchArgs,
    #[command(flatten)]
    threads: ThreadsArg,
}

/// `--threads` of `solve` and `sweep`.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct ThreadsArg {
    /// Threads of lacam-lns's refinement (LaCAM's first plan is found on one). Each round
    /// repairs one neighbourhood per thread, each on its own copy of the plan; the repairs are
    /// then applied in thread order, each that still fits the plan and still lowers its sum of
    /// costs. The same seed and thread count give the same plan when the refinement stops
    /// before the time limit; under the limit, as with one thread, the plan depends on how far
    /// it got. Default 1.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = parse_count)]
    pub threads: usize,
}

impl ThreadsArg {
    /// The thread count, refused above 1 for a planner other than lacam-lns.
    fn for_solver(self, solver: SolverName) -> anyhow::Result<usize> {
        if self.threads > 1 && solver != SolverName::LacamLns {
            anyhow::bail!(
                "--threads {} applies to --solver lacam-lns only ({} runs on one thread)",
                self.threads,
                flag_name(&solver)
            );
        }
        Ok(self.threads)
    }
}

/// Runs the chosen planner, its LaCAM's successor generation set by `switches` over the
/// planner's default, lacam-lns's refinement on `threads` threads; a returned plan has passed
/// the validator. `observer` hears the first plan
/// and every improvement of the LaCAM planners, and ODrM*'s one plan.
#[allow(clippy::too_many_arguments, reason = "the flags of one solve")]
pub fn run_solver(
    solver: SolverName,
    grid: &HostGrid,
    instance: &Instance,
    eps: f64,
    time_limit: Duration,
    seed: u64,
    switches: SwitchArgs,
    threads: usize,
    observer: &mut dyn FnMut(Improvement),
) -> anyhow::Result<SolveReport> {
    let default = solver.expert(eps).default_switches();
    let (replanner, scatter_second) = (switches.replanner, switches.scatter_second);
    let switches = switches.over(default).unwrap_or(default);
    let report = match solver {
        SolverName::Odrm => odrm::solve(grid, instance, &odrm::OdrmConfig { eps, time_limit }),
        SolverName::Lacam | SolverName::LacamStar => {
            let config = lacam::LacamConfig {
                star: solver == SolverName::LacamStar,
                switches,
                ..lacam::LacamConfig::new(time_limit, seed)
            };
            lacam::solve_observed(grid, instance, &config, observer)
        }
        SolverName::LacamLns => {
            let default = LnsConfig::new(time_limit, seed);
            let config = LnsConfig {
                switches,
                replanner: replanner.unwrap_or(default.replanner),
                scatter_second: scatter_second.unwrap_or(default.scatter_second),
                threads,
                ..default
            };
            lns::solve(grid, instance, &config, observer)
        }
    };
    if let SolveOutcome::Solved(plan) = &report.outcome {
        let m = metrics(grid, instance, plan).context("the planner returned an invalid plan")?;
        if solver == SolverName::Odrm {
            observer(Improvement {
                elapsed: report.elapsed,
                sum_of_costs: m.sum_of_costs,
            });
        }
    }
    Ok(report)
}

/// Runs `solve`.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    let threads = args.threads.for_solver(args.solver)?;
    let (grid, instance) = args.instance.load()?;
    let mut log = Vec::new();
    let report = run_solver(
        args.solver,
        &grid,
        &instance,
        args.eps,
        args.time_limit,
        args.seed,
        args.switches,
        threads,
        &mut |step| log.push(step),
    )?;
    let time = report.elapsed.as_secs_f64();
    let (solved, paths, metrics) = match &report.outcome {
        SolveOutcome::Solved(plan) => (true, plan.paths.clone(), Some(metrics(&grid, &instance, plan)?)),
        SolveOutcome::NoSolution | SolveOutcome::Timeout | SolveOutcome::InvalidInstance(_) => {
            (false, Vec::new(), None)
        }
    };
    outln!(
        out,
        "map {}  agents {}  solver {:?}  {}",
        args.instance.map.display(),
        args.instance.agents,
        args.solver,
        describe(args.solver, args.eps, args.switches, threads)
    );
    if args.anytime_log {
        outln!(out, "time_s sum_of_costs");
        for step in &log {
            outln!(out, "{:.4} {}", step.elapsed.as_secs_f64(), step.sum_of_costs);
        }
    }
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
        alpha_train::file::write(path, json.to_string().as_bytes())?;
    }
    Ok(())
}

/// Runs `sweep`.
pub fn sweep(args: SweepArgs, out: &mut String) -> anyhow::Result<()> {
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
    let (solver, eps, time_limit, seed) = (args.solver, args.eps, args.time_limit, args.seed);
    let threads = args.threads.for_solver(solver)?;
    let runs = maps.len() * args.agents.len() * args.scens.len();
    let bar = progress_bar(runs, "solves");
    outln!(
        out,
        "solver {}  time limit {:?}  {}",
        flag_name(&args.solver),
        args.time_limit,
        describe(args.solver, args.eps, args.switches, threads)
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
                let report = run_solver(
                    solver,
                    &grid,
                    &instance,
                    eps,
                    time_limit,
                    seed,
                    args.switches,
                    threads,
                    &mut |_| {},
                )?;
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

/// The successor generation a solve of `solver` uses, as its flags (empty for ODrM\*), with
/// lacam-lns's replanner and threads.
fn describe(solver: SolverName, eps: f64, switches: SwitchArgs, threads: usize) -> String {
    if solver == SolverName::Odrm {
        return String::new();
    }
    let default = solver.expert(eps).default_switches();
    let s = switches.over(default).unwrap_or(default);
    let described = format!(
        "--scatter {} --monte-carlo {}",
        if s.scatter { "on" } else { "off" },
        s.monte_carlo
    );
    if solver != SolverName::LacamLns {
        return described;
    }
    let replanner = switches.replanner.unwrap_or_default();
    let second = switches.scatter_second.unwrap_or(lns::DEFAULT_SCATTER_SECOND);
    format!(
        "{described} --scatter-second {} --replanner {} --threads {threads}",
        if second { "on" } else { "off" },
        replanner.as_str()
    )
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
