//! `alpha sim`: run a policy on one or many instances and print MS, AR and SR.

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

use alpha_core::blob::Blob;
use alpha_core::network::Network;
use alpha_core::nn::Precision;
use alpha_core::robot::{ActionChoice, Fallback, Unstick};
use alpha_core::{HostGrid, PriorityTieBreak, Thinning, Ties};
use alpha_train::episode::{EpisodeRecord, run_episode};
use alpha_train::eval::policy::{parse_escape_period, parse_probability, parse_temperature, parse_unstick};
use alpha_train::instance::{Instance, sample_instance};
use alpha_train::model;
use alpha_train::model_policy::{ModelPolicy, ModelSettings, TeamBuffers};
use alpha_train::movingai::{MovingAiMap, Scenario};
use alpha_train::policy::{Pibt, ShortestPath};
use alpha_train::shield::{
    DEFAULT_ESCAPE_PERIOD, DEFAULT_ESCAPE_RADIUS, DEFAULT_ESCAPE_STILL, EscapeSettings, EscapeStats, Shield,
};
use alpha_train::sim::{EVALUATION_STEP_LIMIT, Summary};
use anyhow::{Context, anyhow, bail};
use clap::ValueEnum;

use super::{
    DEFAULT_PLANNING_TIME, PolicyName, PrecisionArg, TiesArg, check_time_limit, flag_name, make_policy, map_features,
    parse_count, parse_duration, progress_bar, read_grid,
};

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
        format!(
            "'{s}' is not a policy: use shortest-path, pibt, expert:lacam-star, expert:lacam, expert:odrm or model:FILE"
        )
    })
}

/// The flag spelling of `sim`'s `--policy`.
fn policy_name(policy: &PolicyArg) -> String {
    match policy {
        PolicyArg::Builtin(name) => flag_name(name),
        PolicyArg::Model(path) => format!("model:{}", path.display()),
    }
}

/// The arguments of `sim`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.map` file.
    #[arg(long)]
    map: PathBuf,
    /// Scenario files; each gives one episode with its first `--agents` agents.
    #[arg(long)]
    scen: Vec<PathBuf>,
    /// Without `--scen`: number of random instances to sample.
    #[arg(long, default_value_t = 1, value_parser = parse_count, conflicts_with = "scen")]
    instances: usize,
    /// Without `--scen`: seed of the first sampled instance (instance k uses seed + k). With
    /// `--policy pibt`, episode k also seeds its tie-breaks with seed + k.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of agents.
    #[arg(long, value_parser = parse_count)]
    agents: usize,
    /// The policy that acts for every agent: shortest-path (each agent follows its own shortest
    /// path, waiting when blocked), pibt (plain PIBT with shortest-path preferences, ties broken
    /// at random with `--seed`), expert:lacam-star, expert:lacam, expert:odrm (execute the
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
    /// With `--sample-seed`: divide the logits by this temperature before the draw (below 1:
    /// closer to the greedy choice, fewer wasted moves; default 1, the policy's own
    /// distribution).
    #[arg(long, requires = "sample_seed", value_parser = parse_temperature)]
    temperature: Option<f32>,
    /// How proposals become moves, for model:FILE and shortest-path: none (the paper's
    /// environment: the simulator keeps colliding agents in place), veto (each robot's own
    /// checker turns a move into an occupied or lower-id-announced cell into a wait) or pibt
    /// (CS-PIBT: one PIBT step over the actions ranked by the policy). Default veto for model:FILE,
    /// none for shortest-path; shortest-path with pibt is --policy pibt.
    #[arg(long, value_parser = Shield::from_str)]
    shield: Option<Shield>,
    /// With `model:`: a robot that stood still off its goal for this many steps ranks its
    /// actions by distance, as plain PIBT does, until it reaches its goal (under --shield pibt
    /// the robots it pushes make way). Default: never.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    patience: Option<u16>,
    /// With `model:` under --shield pibt: how a robot ranks the actions after its choice, the
    /// ones the shield falls back on when that choice is taken: policy (by the policy's
    /// probabilities, CS-PIBT) or distance (by the goal distance of the cell each leads to, as
    /// plain PIBT ranks them). Default policy.
    #[arg(long, value_enum)]
    fallback: Option<FallbackArg>,
    /// With `model:`, or --policy pibt: how a ranking by distance (a robot out of patience,
    /// below its confidence, or its fallback by distance; every agent of plain PIBT) orders the
    /// actions whose cells lie equally far from the goal: random (as plain PIBT) or free (the
    /// moves into a cell no other robot stands on first, so that under the PIBT shield a robot
    /// pushes another only where no free cell brings it as close). Default random.
    #[arg(long, value_enum)]
    ties: Option<TiesArg>,
    /// With --policy pibt, or model:FILE under --shield pibt: how PIBT orders the agents that
    /// have been off their goals for as many steps: index (the lower index first, as plain
    /// PIBT) or distance (the agent whose goal was farther at the start first, as LaCAM orders
    /// them, so that the last arrival comes sooner). Default index.
    #[arg(long, value_enum)]
    priority: Option<PriorityArg>,
    /// With `model:`: a robot whose policy gives its choice a probability below this (0 to 1)
    /// ranks its actions by distance that step, as plain PIBT does: the heuristic decides where
    /// the policy is unsure. Default 0: the policy always leads.
    #[arg(long, value_parser = parse_probability)]
    confidence: Option<f32>,
    /// With `model:`: K:T or K:T:M, a robot that stood still off its goal for K steps in a row
    /// draws its action from the policy's softmax at temperature T (greedy or not) until it
    /// moves: the way out of a jam under --shield none, where a policy sure of its blocked move
    /// keeps trying it; with M, one that has gone M steps off its goal without coming closer to
    /// it draws too, until it does (two robots stepping round each other in a doorway). E.g. 1:3
    /// or 1:3:32. Default: never.
    #[arg(long, value_parser = parse_unstick, value_name = "K:T[:M]")]
    unstick: Option<Unstick>,
    /// With --policy pibt, or model:FILE under --shield pibt: an agent that has not come closer
    /// to its goal for this many steps is stuck, and gets an escape plan for itself and the
    /// agents around it (a small LaCAM search over the cells within --escape-radius steps), which they
    /// follow with the highest PIBT priority. It solves what one-step PIBT cannot: a head-on
    /// meeting in a corridor on a loop, goals in the wrong order in a dead end. Default: never.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    escape: Option<u16>,
    /// With --escape: how far the window the escape plans in reaches from the stuck agent, 1 to
    /// 31 steps.
    #[arg(long, requires = "escape", default_value_t = DEFAULT_ESCAPE_RADIUS,
          value_parser = clap::value_parser!(u16).range(1..=31))]
    escape_radius: u16,
    /// With --escape: an agent that has stood on one cell off its goal for this many steps in a
    /// row is stuck too, however recently it came closer (a frozen deadlock, which PIBT never
    /// frees by itself). 0: off.
    #[arg(long, requires = "escape", default_value_t = DEFAULT_ESCAPE_STILL)]
    escape_still: u16,
    /// With --escape: an agent whose cells off its goal repeat with a period of at most this
    /// many steps is stuck too (a livelock: two agents pushing each other back and forth along a
    /// corridor, each reaching its goal in turn, which come closer on every lap and so never
    /// trip --escape). 0: off, else 2 to 256.
    #[arg(long, requires = "escape", default_value_t = DEFAULT_ESCAPE_PERIOD, value_parser = parse_escape_period)]
    escape_period: u16,
    /// Step limit of an episode.
    #[arg(long, default_value_t = EVALUATION_STEP_LIMIT, value_parser = parse_count)]
    max_steps: usize,
    /// Planning time limit of an `expert:` policy, per instance (default 10s).
    #[arg(long, value_parser = parse_duration)]
    time_limit: Option<Duration>,
    /// Write the episode record (JSON) here; needs exactly one episode.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the summary and every episode's metrics as JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// The values of `--priority`.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum PriorityArg {
    /// By index, as plain PIBT.
    Index,
    /// The farthest from its goal at the start first.
    Distance,
}

impl From<PriorityArg> for PriorityTieBreak {
    fn from(arg: PriorityArg) -> PriorityTieBreak {
        match arg {
            PriorityArg::Index => PriorityTieBreak::Index,
            PriorityArg::Distance => PriorityTieBreak::StartDistance,
        }
    }
}

/// The values of `--fallback`.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum FallbackArg {
    /// By the policy's probabilities.
    Policy,
    /// By the goal distance, as plain PIBT.
    Distance,
}

impl From<FallbackArg> for Fallback {
    fn from(arg: FallbackArg) -> Fallback {
        match arg {
            FallbackArg::Policy => Fallback::Policy,
            FallbackArg::Distance => Fallback::Distance,
        }
    }
}

/// The episodes of a `sim` run, each with the label printed for it.
fn instances(args: &Args, grid: &HostGrid) -> anyhow::Result<Vec<(String, Instance)>> {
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
    fn load(path: &Path, args: &Args) -> anyhow::Result<Self> {
        let precision: Precision = args.precision.unwrap_or(PrecisionArg::Int8).into();
        let bytes = model::load(path)?;
        let stored = Blob::read(&bytes)
            .map_err(|e| anyhow!("{}: {e}", path.display()))?
            .precision();
        let quantized = precision == Precision::Int8 && stored == Precision::F32;
        let bytes = if quantized {
            model::quantize_blob(&bytes).with_context(|| format!("{}: cannot quantize", path.display()))?
        } else {
            bytes
        };
        let choice = match args.sample_seed {
            Some(seed) => ActionChoice::Sampled {
                seed,
                temperature: args.temperature.unwrap_or(1.0),
            },
            None => ActionChoice::Greedy,
        };
        Ok(SimModel {
            bytes,
            settings: ModelSettings {
                precision,
                choice,
                shield: args.shield.unwrap_or(Shield::Veto),
                patience: args.patience.unwrap_or(0),
                fallback: args.fallback.map_or(Fallback::Policy, Fallback::from),
                ties: args.ties.map_or(Ties::Random, Ties::from),
                confidence: args.confidence.unwrap_or(0.0),
                unstick: args.unstick.unwrap_or(Unstick::OFF),
                escape: escape_settings(args),
                priority: args.priority.map_or(PriorityTieBreak::Index, PriorityTieBreak::from),
                ..ModelSettings::default()
            },
            quantized,
        })
    }

    /// How the model runs, for the output.
    fn describe(&self) -> String {
        let choice = match self.settings.choice {
            ActionChoice::Greedy => "greedy".to_owned(),
            ActionChoice::Sampled { seed, temperature } => format!("sampled, seed {seed}, temperature {temperature}"),
        };
        let quantized = if self.quantized { ", quantized in memory" } else { "" };
        let patience = match self.settings.patience {
            0 => String::new(),
            n => format!(", patience {n}"),
        };
        let fallback = match self.settings.fallback {
            Fallback::Policy => "",
            Fallback::Distance => ", fallback by distance",
        };
        let ties = match self.settings.ties {
            Ties::Random => "",
            Ties::Free => ", free cells first among equal distances",
        };
        let confidence = match self.settings.confidence {
            0.0 => String::new(),
            p => format!(", confidence {p}"),
        };
        let unstick = match self.settings.unstick {
            Unstick { after: 0, .. } => String::new(),
            Unstick {
                after,
                temperature,
                stalled,
            } => {
                let stalled = match stalled {
                    0 => String::new(),
                    m => format!(" or {m} without progress"),
                };
                format!(", drawing at temperature {temperature} after {after} steps standing still{stalled}")
            }
        };
        let escape = self.settings.escape.map_or_else(String::new, describe_escape);
        let priority = match self.settings.priority {
            PriorityTieBreak::Index => "",
            PriorityTieBreak::StartDistance => ", the farthest start first among equal priorities",
        };
        format!(
            "{}{quantized}, {choice}, shield {}{patience}{fallback}{ties}{confidence}{unstick}{escape}{priority}",
            flag_name(&PrecisionArg::from(self.settings.precision)),
            self.settings.shield
        )
    }
}

/// The escapes of `--escape` and its `--escape-…` flags.
fn escape_settings(args: &Args) -> Option<EscapeSettings> {
    args.escape.map(|after| EscapeSettings {
        after,
        radius: args.escape_radius,
        still: args.escape_still,
        period: args.escape_period,
    })
}

/// Adds one episode's escape counts to the run's.
fn add_escapes(total: &mut Option<EscapeStats>, episode: Option<EscapeStats>) {
    if let Some(e) = episode {
        *total.get_or_insert_with(EscapeStats::default) += e;
    }
}

/// The output's words for the escapes.
fn describe_escape(escape: EscapeSettings) -> String {
    let still = match escape.still {
        0 => String::new(),
        s => format!(", or after {s} steps standing still"),
    };
    let period = match escape.period {
        0 => String::new(),
        p => format!(", or in a loop of at most {p} steps"),
    };
    format!(
        ", escape after {} steps within {} steps{still}{period}",
        escape.after, escape.radius
    )
}

/// Refuses the flags that the chosen policy does not use.
fn check_flags(args: &Args) -> anyhow::Result<()> {
    let pibt = match &args.policy {
        PolicyArg::Model(_) => args.shield == Some(Shield::Pibt),
        PolicyArg::Builtin(name) => {
            matches!(name, PolicyName::Pibt)
                || (matches!(name, PolicyName::ShortestPath) && args.shield == Some(Shield::Pibt))
        }
    };
    if args.escape.is_some() && !pibt {
        bail!("--escape needs the PIBT shield: --policy pibt, or model:FILE with --shield pibt");
    }
    if args.ties.is_some() && matches!(args.policy, PolicyArg::Builtin(_)) && !pibt {
        bail!("--ties applies only to --policy pibt and model:FILE");
    }
    if args.priority.is_some() && !pibt {
        bail!("--priority needs the PIBT shield: --policy pibt, or model:FILE with --shield pibt");
    }
    match &args.policy {
        PolicyArg::Model(_) => check_time_limit(&policy_name(&args.policy), args.time_limit),
        PolicyArg::Builtin(name) => {
            if args.precision.is_some()
                || args.sample_seed.is_some()
                || args.patience.is_some()
                || args.fallback.is_some()
                || args.confidence.is_some()
                || args.unstick.is_some()
            {
                bail!(
                    "--precision, --sample-seed, --patience, --fallback, --confidence and --unstick apply only to --policy model:FILE"
                );
            }
            match (name, args.shield) {
                (_, None) | (PolicyName::ShortestPath, _) | (PolicyName::Pibt, Some(Shield::Pibt)) => {}
                (PolicyName::Pibt, Some(_)) => bail!("--policy pibt is shortest-path with --shield pibt"),
                _ => bail!("--shield applies only to --policy model:FILE, shortest-path and pibt"),
            }
            match name.solver() {
                Some(_) => Ok(()),
                None => check_time_limit(&policy_name(&args.policy), args.time_limit),
            }
        }
    }
}

/// Runs `sim`.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    check_flags(&args)?;
    let grid = read_grid(&args.map)?;
    let model = match &args.policy {
        PolicyArg::Model(path) => Some(SimModel::load(path, &args)?),
        PolicyArg::Builtin(_) => None,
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
        .map(|_| map_features(&grid, Thinning::MedialAxis, &args.map))
        .transpose()?;
    let time_limit = args.time_limit.unwrap_or(DEFAULT_PLANNING_TIME);
    let bar = progress_bar(episodes.len(), "episodes");
    if episodes.len() < 2 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let mut metrics = Vec::new();
    let mut times = Vec::new();
    let mut labels = Vec::new();
    let mut vetoes = Vec::new();
    let mut failures = Vec::new();
    let mut escapes: Option<EscapeStats> = None;
    for (k, (label, instance)) in episodes.iter().enumerate() {
        let record = args.record.is_some();
        let (episode, episode_vetoes, failure) = match (&args.policy, &model, &network, &map_features) {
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
                add_escapes(&mut escapes, policy.escape_stats());
                (episode, Some(policy.vetoes()), None)
            }
            (PolicyArg::Builtin(_), ..) if args.escape.is_some() || args.ties.is_some() || args.priority.is_some() => {
                let ties = args.ties.map_or(Ties::Random, Ties::from);
                let priority = args.priority.map_or(PriorityTieBreak::Index, PriorityTieBreak::from);
                let mut policy = Pibt::new(&grid, instance.goals(), args.seed.wrapping_add(k as u64))?
                    .with_ties(ties)
                    .with_tie_break(priority);
                if let Some(escape) = escape_settings(&args) {
                    policy = policy.with_escape(&grid, escape)?;
                }
                let episode =
                    run_episode(&grid, instance, &mut policy, args.max_steps, record).with_context(|| label.clone())?;
                add_escapes(&mut escapes, policy.escape_stats());
                (episode, None, None)
            }
            (PolicyArg::Builtin(PolicyName::ShortestPath), ..) if args.shield == Some(Shield::Veto) => {
                let mut policy = ShortestPath::with_veto(&grid, instance.goals())?;
                let episode =
                    run_episode(&grid, instance, &mut policy, args.max_steps, record).with_context(|| label.clone())?;
                (episode, Some(policy.vetoes()), None)
            }
            (PolicyArg::Builtin(name), ..) => {
                let name = match (name, args.shield) {
                    (PolicyName::ShortestPath, Some(Shield::Pibt)) => PolicyName::Pibt,
                    _ => *name,
                };
                let (mut policy, failure) =
                    make_policy(name, &grid, instance, time_limit, args.seed.wrapping_add(k as u64))?;
                let episode = run_episode(&grid, instance, policy.as_mut(), args.max_steps, record)
                    .with_context(|| label.clone())?;
                (episode, None, failure)
            }
            _ => bail!("internal error: the model of --policy was not loaded"),
        };
        if let (Some(path), Some(steps)) = (&args.record, episode.steps) {
            let record = EpisodeRecord {
                map_name: args.map.display().to_string(),
                map: MovingAiMap::from_grid(&grid).rows(),
                starts: instance.starts().to_vec(),
                goals: instance.goals().to_vec(),
                policy: policy_name(&args.policy),
                steps,
                metrics: episode.metrics.clone(),
            };
            record.write(path)?;
        }
        metrics.push(episode.metrics);
        times.push((episode.step_time_us, episode.policy_time_us));
        labels.push(label.clone());
        vetoes.push(episode_vetoes);
        failures.push(failure);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let step_times: Vec<f64> = times.iter().map(|t| t.0).collect();
    let summary = Summary::of(&metrics, &step_times);
    let vetoed = vetoes.iter().any(Option::is_some);
    let total_vetoes: Option<usize> = vetoed.then(|| vetoes.iter().flatten().sum());
    let plans = matches!(&args.policy, PolicyArg::Builtin(name) if name.solver().is_some());
    let total_failures: Option<usize> = plans.then(|| failures.iter().flatten().count());
    if args.json {
        let episodes: Vec<_> = labels
            .iter()
            .zip(&metrics)
            .zip(&vetoes)
            .zip(&failures)
            .zip(&times)
            .map(|((((l, m), v), f), (step, policy))| {
                let failure = f
                    .as_ref()
                    .map(|f| serde_json::json!({"reason": f.kind(), "message": f.describe()}));
                serde_json::json!({
                    "instance": l,
                    "metrics": m,
                    "step_time_us": step,
                    "policy_time_us": policy,
                    "vetoes": v,
                    "planner_failure": failure,
                })
            })
            .collect();
        outln!(
            out,
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "summary": summary,
                "vetoes": total_vetoes,
                "planner_failures": total_failures,
                "escapes": escapes,
                "episodes": episodes,
            }))?
        );
    } else {
        // `--escape` runs only under PIBT, which `--policy pibt` is without `--shield`.
        let shield = args.shield.or(args.escape.map(|_| Shield::Pibt));
        let escape = escape_settings(&args).map_or_else(String::new, describe_escape);
        let how = match (&model, shield) {
            (Some(m), _) => format!(" ({})", m.describe()),
            (None, Some(shield)) => format!(" (shield {shield}{escape})"),
            (None, None) => String::new(),
        };
        outln!(
            out,
            "map {}  agents {}  policy {}{how}  episodes {}  step limit {}",
            args.map.display(),
            args.agents,
            policy_name(&args.policy),
            summary.episodes,
            args.max_steps
        );
        if let Some(e) = escapes {
            outln!(out, "escapes: {e}");
        }
        for (l, f) in labels.iter().zip(&failures) {
            if let Some(f) = f {
                outln!(out, "{l}: the planner failed: {}; every agent waited", f.describe());
            }
        }
        if metrics.len() > 1 {
            let veto_head = if vetoed {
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
