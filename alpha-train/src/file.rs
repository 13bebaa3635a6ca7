//! Whole-file reads and atomic writes whose error names the file: the one I/O path of the
//! library's readers and writers (maps, scenarios, episode records, weight blobs, pictures).

use std::io;
use std::path::{Path, PathBuf};

/// Reading or writing a file failed. The message names the file and what was being done; the
/// cause is its [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot {op}", path.display())]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// What was being done: `read` or `write`.
    pub op: &'static str,
    /// The underlying error.
    #[source]
    pub source: io::Error,
}

/// The bytes of the file `path`.
pub fn read(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(|source| FileError {
        path: path.to_path_buf(),
        op: "read",
        source,
    })
}

/// Writes `bytes` to `path` with [`crate::atomic_file::write`]: a failure leaves nothing behind
/// and `path` as it was.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    crate::atomic_file::write(path, bytes).map_err(|source| FileError {
        path: path.to_path_buf(),
        op: "write",
        source,
    })
}
