//! The checkpoints of an `alpha train` run folder, read without the `torch` feature (by
//! `alpha export`): `checkpoints/step-N/` with the f32 weights in [`WEIGHTS_FILE`].

use std::fs;
use std::path::{Path, PathBuf};

/// A checkpoint's weights: an f32 blob `alpha-core` reads.
pub const WEIGHTS_FILE: &str = "weights.blob";
/// A checkpoint's step, epoch and data position: written last, so a checkpoint without it is
/// incomplete and ignored.
pub const STATE_FILE: &str = "state.json";

/// The folder that holds a run's checkpoints.
pub fn checkpoints_dir(run: &Path) -> PathBuf {
    run.join("checkpoints")
}

/// The folder of the checkpoint at `step`.
pub fn checkpoint_dir(run: &Path, step: u64) -> PathBuf {
    checkpoints_dir(run).join(format!("step-{step:08}"))
}

/// The complete checkpoints of a run, `(step, folder)` by step, ascending (none for a folder
/// that does not exist).
pub fn checkpoints(run: &Path) -> Vec<(u64, PathBuf)> {
    let mut found: Vec<(u64, PathBuf)> = fs::read_dir(checkpoints_dir(run))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|entry| {
            let name = entry.file_name().into_string().ok()?;
            let step = name.strip_prefix("step-")?.parse().ok()?;
            entry.path().join(STATE_FILE).exists().then(|| (step, entry.path()))
        })
        .collect();
    found.sort();
    found
}
