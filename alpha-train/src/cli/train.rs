//! `alpha train` (behaviour cloning of expert demonstrations and DAgger; needs the `torch`
//! feature) and
//! `alpha export` (a checkpoint's weights as a blob; works without it).

use std::path::PathBuf;

use alpha_train::model;
use alpha_train::run_folder::{WEIGHTS_FILE, checkpoint_dir, checkpoints};
use anyhow::bail;

use super::PrecisionArg;

/// The arguments of `alpha train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// The configuration (TOML; see `alpha_train::train::config`). With --resume and without
    /// it, the run folder's own copy.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The run folder: configuration copy, generated demonstrations, log.csv, curves.svg,
    /// checkpoints.
    #[arg(long)]
    out: PathBuf,
    /// Continue from the run folder's last checkpoint.
    #[arg(long)]
    resume: bool,
    /// libtorch's, the data generator's and the validation's threads.
    #[arg(long, default_value_t = 2, value_parser = super::parse_count)]
    threads: usize,
    /// Stop (with a checkpoint) after this many optimizer steps in all.
    #[arg(long, value_parser = super::parse_count)]
    stop_after: Option<usize>,
    /// Stop (with a checkpoint) after this many PPO updates in all (modes "ppo", "il+ppo").
    #[arg(long, value_parser = super::parse_count)]
    stop_after_updates: Option<usize>,
}

/// The arguments of `alpha export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// The run folder of `alpha train`.
    run: PathBuf,
    /// The checkpoint's step (default: the last).
    #[arg(long)]
    checkpoint: Option<u64>,
    /// The blob file to write.
    #[arg(short, long)]
    output: PathBuf,
    /// int8 (the robot's) or f32 weights.
    #[arg(long, value_enum, default_value_t = PrecisionArg::Int8)]
    precision: PrecisionArg,
}

/// Runs `alpha train`.
#[cfg(feature = "torch")]
pub fn run(args: TrainArgs, out: &mut String) -> anyhow::Result<()> {
    use alpha_train::train::{Mode, TrainConfig, TrainOptions, train, train_ppo, trainer::CONFIG_FILE};
    use anyhow::Context;

    let config = match (&args.config, args.resume) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
            TrainConfig::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
        }
        (None, true) => {
            let path = args.out.join(CONFIG_FILE);
            let bytes = std::fs::read(&path).with_context(|| format!("{}", path.display()))?;
            serde_json::from_slice(&bytes).with_context(|| format!("{}", path.display()))?
        }
        (None, false) => bail!("give --config FILE (or --resume to continue a run with its own)"),
    };
    let options = TrainOptions {
        resume: args.resume,
        threads: args.threads,
        progress: true,
        stop_after: args.stop_after.map(|s| s as u64),
        stop_after_updates: args.stop_after_updates.map(|s| s as u64),
    };
    if config.mode != Mode::Imitation {
        let report = train_ppo(&config, &args.out, &options)?;
        let last = &report.last;
        outln!(
            out,
            "{} PPO updates, {} agent-steps, {:.1} min: last rollout return {:.3}, rollout SR {:.2}, entropy {:.3}, validation SR {:.2} AR {:.3} MS {:.1}",
            report.updates,
            last.agent_steps,
            last.time_s / 60.0,
            last.mean_return,
            last.rollout_sr,
            last.entropy,
            last.val_sr,
            last.val_ar,
            last.val_ms
        );
        outln!(out, "checkpoint {}", report.checkpoint.display());
        return Ok(());
    }
    let report = train(&config, &args.out, &options)?;
    let last = &report.last;
    outln!(
        out,
        "{} steps, {} samples, {:.1} min: loss {:.4}, accuracy {:.3} (off goal {:.3}), held out {:.4} / {:.3} / {:.3}, validation SR {:.2} AR {:.3} MS {:.1}",
        report.steps,
        last.samples,
        last.time_s / 60.0,
        last.loss,
        last.accuracy,
        last.off_goal_accuracy,
        last.held_out_loss,
        last.held_out_accuracy,
        last.held_out_off_goal_accuracy,
        last.val_sr,
        last.val_ar,
        last.val_ms
    );
    outln!(out, "checkpoint {}", report.checkpoint.display());
    Ok(())
}

/// Refuses `alpha train` in a build without the trainer.
#[cfg(not(feature = "torch"))]
pub fn run(args: TrainArgs, _out: &mut String) -> anyhow::Result<()> {
    let _ = args;
    bail!("alpha train needs the trainer: build with `--features torch` (see the README)")
}

/// Runs `alpha export`.
pub fn export(args: ExportArgs, out: &mut String) -> anyhow::Result<()> {
    let dir = match args.checkpoint {
        Some(step) => checkpoint_dir(&args.run, step),
        None => match checkpoints(&args.run).pop() {
            Some((_, dir)) => dir,
            None => bail!("{}: no checkpoint", args.run.display()),
        },
    };
    let bytes = model::load(&dir.join(WEIGHTS_FILE))?;
    let bytes = match args.precision {
        PrecisionArg::F32 => bytes,
        PrecisionArg::Int8 => model::quantize_blob(&bytes)?,
    };
    model::write(&args.output, &bytes)?;
    outln!(
        out,
        "{} ({} bytes, {}) from {}",
        args.output.display(),
        bytes.len(),
        super::flag_name(&args.precision),
        dir.display()
    );
    Ok(())
}
