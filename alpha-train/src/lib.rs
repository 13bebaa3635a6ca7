//! `alpha-train`: the host side of alpha-rs.
//!
//! Map files and generators, instance sampling, the multi-agent simulator, pictures, and the
//! `alpha` command. Every observation and every joint move goes through `alpha-core`.

#![deny(clippy::unwrap_used, clippy::expect_used)]

pub mod episode;
pub mod generate;
pub mod instance;
pub mod movingai;
pub mod policy;
pub mod render;
pub mod sim;

use std::io::Write;
use std::path::Path;

use anyhow::Context;

/// Writes `bytes` to `path` through a temporary file in the same folder renamed into place, so
/// that a failure never leaves a half-written file behind.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?;
    let tmp = folder.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("{}: cannot write", path.display()))
}
