//! `alpha eval`: policies side by side on a suite, with tables, plots and GIFs; `instances` and
//! `merge`.

use std::path::PathBuf;
use std::time::Duration;

use alpha_train::eval::outputs::{merge, write_gifs, write_instances, write_plots, write_tables};
use alpha_train::eval::policy::{LoadedPolicy, PolicySpec};
use alpha_train::eval::run::{EPISODES_FILE, RunOptions, Shard};
use alpha_train::eval::suite::BUILT_IN;
use alpha_train::eval::{self, Suite, episodes};
use anyhow::{Context, bail};
use clap::Subcommand;

use super::{DEFAULT_PLANNING_TIME, parse_count, parse_duration};

/// The arguments of `eval`: a run, or one of its subcommands.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<EvalCommand>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum EvalCommand {
    /// Write a suite's instances as MovingAI files (`BLOCK.iK.map`, `BLOCK.iK-AGENTS.scen`), so
    /// that other tools run exactly the same instances; `--suite dir:DIR` runs them back.
    Instances {
        #[command(flatten)]
        suite: SuiteArgs,
        /// The folder to write into.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Join run folders (the shards of one run, or runs of other policies on the same suite)
    /// into one: episodes.csv, summary.md, summary.json and the plots in `--output`.
    Merge {
        /// The run folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The folder of the joined run.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// List the built-in suites.
    Suites,
}

/// Which suite, and how much of it.
#[derive(clap::Args, Debug)]
struct SuiteArgs {
    /// The suite: paper-room, movingai, mixed (see `alpha eval suites`), or dir:PATH (every
    /// NAME.map of a folder with its NAME.scen or NAME-*.scen files).
    #[arg(long, default_value = "paper-room", conflicts_with = "suite_file")]
    suite: String,
    /// A suite file (TOML with `name` and `[[block]]` tables) instead of `--suite`.
    #[arg(long)]
    suite_file: Option<PathBuf>,
    /// Where the movingai suite finds its maps and scenarios.
    #[arg(long, default_value = "../shared/maps")]
    maps_dir: PathBuf,
    /// Team sizes instead of the suite's own (comma-separated), e.g. 8,16,32.
    #[arg(long, value_delimiter = ',', value_parser = parse_count)]
    agents: Option<Vec<usize>>,
    /// Only the first K instances of each block and team size (a quick look at a big suite).
    #[arg(long, value_parser = parse_count)]
    instances: Option<usize>,
    /// Only these blocks of the suite (repeatable), e.g. --block "room 40x40".
    #[arg(long)]
    block: Vec<String>,
}

impl SuiteArgs {
    fn load(&self) -> anyhow::Result<Suite> {
        let mut suite = match &self.suite_file {
            Some(path) => {
                let mut suite = Suite::read(path)?;
                if let Some(agents) = &self.agents {
                    for block in &mut suite.blocks {
                        block.agents.clone_from(agents);
                    }
                }
                suite
            }
            None => Suite::named(&self.suite, &self.maps_dir, self.agents.as_deref())?,
        };
        if !self.block.is_empty() {
            suite.keep_blocks(&self.block)?;
        }
        if let Some(k) = self.instances {
            suite.truncate_instances(k);
        }
        Ok(suite)
    }
}

/// The arguments of an evaluation run.
#[derive(clap::Args, Debug)]
struct RunArgs {
    #[command(flatten)]
    suite: SuiteArgs,
    /// A policy to evaluate; repeat for a row per policy: shortest-path (optionally @veto, or
    /// @pibt, which is pibt), pibt (plain PIBT), pibt@escape:N, pibt@escape:N:R,
    /// pibt@escape:N:R:S or pibt@escape:N:R:S:P (plain PIBT that plans escapes: an agent that
    /// has not come closer to its goal for N steps, has stood on one cell off its goal for S
    /// steps in a row (default 32), or whose cells repeat with a period of at most P steps off
    /// its goal, a livelock (default 32), gets a short LaCAM plan for itself and its neighbours
    /// within R steps, default 24, which they follow first; S or P 0 turns that trigger off),
    /// pibt@ties:free (among moves equally close to the goal, those into a cell no other agent
    /// stands on first, so that an agent pushes another only where no free cell is as close;
    /// combines with @escape), pibt@priority:distance (among agents off their goals for as
    /// many steps, the one whose goal was farther at the start goes first, as LaCAM orders
    /// them, instead of the lower index: the last arrival comes sooner; combines with the
    /// others), expert:lacam, expert:lacam-star,
    /// expert:lacam-lns, expert:odrm, or model:FILE with options @f32 / @int8 (default int8),
    /// @greedy / @sampled:SEED or @sampled:SEED:T (the logits divided by the temperature T
    /// before the draw, default 1; below 1 closer to greedy; default greedy) and the shield:
    /// @none (the robots' own checker off, the simulator settles conflicts: the paper's
    /// environment; alias @paper) / @veto (default: each robot's checker turns a conflicting
    /// move into a wait, as deployed today; alias @onboard) / @pibt (CS-PIBT: one PIBT step over
    /// the actions ranked by the policy's probabilities), and @patience:N (a robot that stood
    /// still off its goal for N steps ranks its actions by distance, as plain PIBT, until it
    /// reaches its goal; default never), @fallback:distance (under @pibt, the actions after the
    /// policy's choice ranked by distance, as plain PIBT, instead of by probability; default
    /// @fallback:policy), @ties:free (those rankings by distance put the cells another robot
    /// stands on after the free ones of equal distance; default @ties:random, as plain PIBT),
    /// @confidence:P (a robot whose policy gives its choice a probability
    /// below P ranks its actions by distance that step; default 0, the policy always leads),
    /// @unstick:K:T or @unstick:K:T:M (a robot that stood still off its goal for K steps in a
    /// row draws its action at temperature T until it moves, greedy or not: the way out of a jam
    /// under @none; with M, also one that went M steps off its goal without coming closer, until
    /// it does; default never), @escape:N[:R[:S[:P]]] (under @pibt, escapes as for pibt),
    /// @priority:distance (under @pibt, as for pibt; default @priority:index) and @horizon:N
    /// (the intent horizon the model was trained with, the `horizon` of its
    /// training configuration; default 10), e.g. model:alpha.blob@f32@pibt@patience:3.
    #[arg(long, required = true, value_parser = PolicySpec::parse)]
    policy: Vec<PolicySpec>,
    /// Planning time limit of each expert: policy, per episode (default 10s); a timeout is a
    /// failed episode, counted apart.
    #[arg(long, value_parser = parse_duration)]
    time_limit: Option<Duration>,
    /// The run's folder: episodes.csv (a row per episode, written as each finishes), run.json,
    /// summary.md, summary.json, the plots and gifs/.
    #[arg(short, long, required = true)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores). The table does not depend on it.
    #[arg(long, value_parser = parse_count)]
    threads: Option<usize>,
    /// Continue the run in --out: the episodes already in its episodes.csv are not run again.
    #[arg(long)]
    resume: bool,
    /// Run only every N-th job, starting at I (0-based): I/N. Join the shards with `alpha eval
    /// merge`.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<Shard>,
    /// GIFs of the first K failed episodes of each cell, in gifs/.
    #[arg(long, default_value_t = 0)]
    gifs: usize,
}

/// Parses `I/N` with `I < N`.
pub(super) fn parse_shard(s: &str) -> Result<Shard, String> {
    let bad = || format!("'{s}' is not a shard: give I/N with 0 <= I < N, e.g. 0/4");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (index, count): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if count == 0 || index >= count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

/// Runs `eval`.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    match args.command {
        Some(EvalCommand::Suites) => {
            for (name, what) in BUILT_IN {
                outln!(out, "{name:<12} {what}");
            }
            outln!(
                out,
                "{:<12} every NAME.map of a folder with its NAME.scen / NAME-*.scen",
                "dir:PATH"
            );
            Ok(())
        }
        Some(EvalCommand::Instances { suite, output }) => {
            let suite = suite.load()?;
            let scens = write_instances(&suite, &output)?;
            outln!(
                out,
                "wrote {scens} scenarios of suite {} into {} (run them with --suite dir:{})",
                suite.name,
                output.display(),
                output.display()
            );
            Ok(())
        }
        Some(EvalCommand::Merge { dirs, output }) => {
            let (info, rows, missing) = merge(&dirs)?;
            std::fs::create_dir_all(&output).with_context(|| format!("{}: cannot create", output.display()))?;
            info.write(&output)?;
            episodes::write_rows(&output.join(EPISODES_FILE), &rows)?;
            let cells = write_tables(&output, &info.suite.name, &rows)?;
            write_plots(&output, &cells)?;
            out.push_str(&std::fs::read_to_string(output.join("summary.md")).unwrap_or_default());
            outln!(
                out,
                "merged {} folders: {} episodes in {} cells into {}",
                dirs.len(),
                rows.len(),
                cells.len(),
                output.display()
            );
            if missing > 0 {
                outln!(out, "warning: {missing} jobs of the suite are in none of the folders");
            }
            Ok(())
        }
        None => run_suite(args.run, out),
    }
}

fn run_suite(args: RunArgs, out: &mut String) -> anyhow::Result<()> {
    let Some(dir) = args.out else {
        bail!("--out DIR is required");
    };
    if args.time_limit.is_some() && !args.policy.iter().any(PolicySpec::plans) {
        bail!("--time-limit applies only to expert: policies, and none is given");
    }
    let mut labels: Vec<String> = args.policy.iter().map(ToString::to_string).collect();
    labels.sort();
    if let Some(twice) = labels.windows(2).find(|w| w[0] == w[1]) {
        bail!("--policy {} is given twice", twice[0]);
    }
    let suite = args.suite.load()?;
    let time_limit = args.time_limit.unwrap_or(DEFAULT_PLANNING_TIME);
    let policies = args
        .policy
        .into_iter()
        .map(|spec| LoadedPolicy::load(spec, time_limit))
        .collect::<Result<Vec<_>, _>>()?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let options = RunOptions {
        out: dir.clone(),
        threads,
        resume: args.resume,
        shard: args.shard,
        progress: true,
    };
    let started = std::time::Instant::now();
    let rows = eval::run(&suite, &policies, &options)?;
    let cells = write_tables(&dir, &suite.name, &rows)?;
    write_plots(&dir, &cells)?;
    let gifs = if args.gifs > 0 {
        write_gifs(&dir, &suite, &policies, &rows, args.gifs)?
    } else {
        Vec::new()
    };
    out.push_str(&std::fs::read_to_string(dir.join("summary.md")).unwrap_or_default());
    outln!(
        out,
        "{} episodes in {} cells, {:.1} s on {threads} threads; wrote {}/episodes.csv, summary.md, summary.json, success_rate.svg, arrival_rate.svg, makespan.svg{}",
        rows.len(),
        cells.len(),
        started.elapsed().as_secs_f64(),
        dir.display(),
        if gifs.is_empty() {
            String::new()
        } else {
            format!(" and {} GIFs in gifs/", gifs.len())
        }
    );
    Ok(())
}
