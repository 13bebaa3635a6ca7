//! `alpha features`: print one agent's observation.

use std::time::Duration;

use alpha_core::Action;
use alpha_core::capacity::DEFAULT_INTENT_HORIZON;
use alpha_train::features::{TeamObserver, features_json};
use alpha_train::sim::Simulator;
use anyhow::{anyhow, bail};

use super::{
    DEFAULT_PLANNING_TIME, InstanceArgs, PolicyName, SkeletonArg, check_time_limit, flag_name, make_policy,
    parse_duration,
};

/// The arguments of `features`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    instance: InstanceArgs,
    /// The agent whose observation is printed (0-based).
    #[arg(long, default_value_t = 0)]
    agent: usize,
    /// Simulator steps to run first.
    #[arg(long, default_value_t = 0)]
    steps: usize,
    /// The policy that acts during those steps (pibt breaks its ties with seed 0).
    #[arg(long, value_enum, default_value_t = PolicyName::ShortestPath)]
    policy: PolicyName,
    /// Planning time limit of an `expert:` policy (default 10s).
    #[arg(long, value_parser = parse_duration)]
    time_limit: Option<Duration>,
    /// Thinning of the map's skeleton.
    #[arg(long, value_enum, default_value_t = SkeletonArg::Medial)]
    skeleton: SkeletonArg,
    /// Path cells summarised by each intent record.
    #[arg(long, default_value_t = DEFAULT_INTENT_HORIZON)]
    horizon: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `features`.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    if args.policy.solver().is_none() {
        check_time_limit(&flag_name(&args.policy), args.time_limit)?;
    }
    let (grid, instance) = args.instance.load()?;
    let agents = instance.agents();
    if args.agent >= agents {
        bail!(
            "--agent {} does not exist: the team has agents 0 to {}",
            args.agent,
            agents.saturating_sub(1)
        );
    }
    let mut observer = TeamObserver::new(&grid, instance.goals(), args.skeleton.into(), args.horizon)
        .map_err(|e| anyhow!("{}: {e}", args.instance.map.display()))?;
    let mut sim = Simulator::new(grid.clone(), &instance, Default::default())?;
    let time_limit = args.time_limit.unwrap_or(DEFAULT_PLANNING_TIME);
    let (mut policy, failure) = make_policy(args.policy, &grid, &instance, time_limit, 0)?;
    if let Some(failure) = failure {
        eprintln!(
            "warning: the planner of {} failed ({}): every agent waits",
            flag_name(&args.policy),
            failure.describe()
        );
    }
    let mut actions = vec![Action::Wait; agents];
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
