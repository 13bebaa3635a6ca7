//! `alpha render`: draw an episode record.

use std::path::{Path, PathBuf};

use alpha_core::HostGrid;
use alpha_train::episode::{EpisodeRecord, RecordError};
use alpha_train::render::{AnimationOptions, Trajectory};
use anyhow::{Context, anyhow};

/// The arguments of `render`.
#[derive(clap::Args, Debug)]
pub struct Args {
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

/// Runs `render`.
pub fn run(args: Args, out: &mut String) -> anyhow::Result<()> {
    let record = EpisodeRecord::read(&args.episode)?;
    let grid = embedded_grid(&record, &args.episode)?;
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
    trajectory.write(&args.output, &options)?;
    outln!(
        out,
        "wrote {} ({} steps, {} agents)",
        args.output.display(),
        record.steps.len(),
        record.starts.len()
    );
    Ok(())
}

/// The map embedded in `record`, read from `path`. A malformed one is blamed on the record, not
/// on the `.map` file it was recorded from: the parser's message names that file, so its name
/// is replaced by "embedded map" (the line numbers count the 4 header lines of a `.map` file).
fn embedded_grid(record: &EpisodeRecord, path: &Path) -> anyhow::Result<HostGrid> {
    record.grid().map_err(|e| {
        let message = match &e {
            RecordError::Map(format) => format.to_string(),
            other => other.to_string(),
        };
        let cause = message
            .strip_prefix(record.map_name.as_str())
            .map_or_else(|| message.clone(), |rest| format!("embedded map{rest}"));
        anyhow!(
            "{}: the map embedded in this record is malformed: {cause}",
            path.display()
        )
    })
}
