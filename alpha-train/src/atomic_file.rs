//! Writing a file so that a failure never leaves a half-written file behind.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Symbolic links followed at most before [`write`] gives up (as Linux's `ELOOP` limit).
const MAX_LINKS: usize = 40;

/// Writes `bytes` to a new temporary file beside the target, syncs it, then renames it over the
/// target. On any failure the temporary file is removed and the target is left as it was.
///
/// - A symbolic link is written through: the file it points to is replaced, the link stays.
/// - An existing target keeps its permissions (a `600` file stays `600`).
/// - An existing target that cannot be written (no write permission bit, or opening it for
///   writing is refused) is not replaced: [`io::ErrorKind::PermissionDenied`]. The permission
///   bits are checked explicitly, so a read-only file is refused even for a user (root) whom
///   the system would let write it.
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut writer = AtomicWriter::create(path)?;
    writer.write_all(bytes)?;
    writer.commit()
}

/// A file written in pieces (a stream too large to hold in memory) that appears at its path
/// only on [`AtomicWriter::commit`], with the guarantees of [`write`]: until then the target is
/// left as it was, and a writer dropped without a commit removes its temporary file.
#[derive(Debug)]
pub struct AtomicWriter {
    target: PathBuf,
    tmp: PathBuf,
    file: Option<io::BufWriter<fs::File>>,
}

impl AtomicWriter {
    /// Opens a new temporary file beside `path` (links followed, permissions kept, a read-only
    /// target refused, as [`write`] does).
    pub fn create(path: &Path) -> io::Result<Self> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let target = resolve_links(path)?;
        let permissions = match fs::metadata(&target) {
            Ok(metadata) => {
                check_writable(path, &target, &metadata)?;
                Some(metadata.permissions())
            }
            Err(error) if error.kind() == io::ErrorKind::NotFound => None,
            Err(error) => return Err(error),
        };
        let name = target
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path names no file"))?;
        let unique = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = parent_dir(&target).join(format!(
            ".{}.{}-{unique}.tmp",
            name.to_string_lossy(),
            std::process::id()
        ));
        let file = fs::File::create_new(&tmp)?;
        let mut writer = AtomicWriter {
            target,
            tmp,
            file: None,
        };
        // From here on, a failure drops `writer`, which removes the temporary file.
        if let Some(permissions) = permissions {
            file.set_permissions(permissions)?;
        }
        writer.file = Some(io::BufWriter::new(file));
        Ok(writer)
    }

    /// Flushes and syncs the temporary file and renames it over the target.
    pub fn commit(mut self) -> io::Result<()> {
        let file = self
            .file
            .take()
            .ok_or_else(|| io::Error::other("the writer was already closed"))?;
        let file = file.into_inner().map_err(io::IntoInnerError::into_error)?;
        file.sync_all()?;
        drop(file);
        fs::rename(&self.tmp, &self.target)?;
        // Renamed: nothing is left for `drop` to remove.
        self.tmp = PathBuf::new();
        Ok(())
    }

    fn file(&mut self) -> io::Result<&mut io::BufWriter<fs::File>> {
        self.file
            .as_mut()
            .ok_or_else(|| io::Error::other("the writer was already closed"))
    }
}

impl Write for AtomicWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file()?.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file()?.flush()
    }
}

impl Drop for AtomicWriter {
    fn drop(&mut self) {
        self.file = None;
        if !self.tmp.as_os_str().is_empty() {
            // Best effort: nothing else can be done about a file that cannot be removed.
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// The folder `path` lies in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

/// `path` with every symbolic link in its last component followed (a dangling link gives the
/// path it points to, which [`write`] then creates).
fn resolve_links(path: &Path) -> io::Result<PathBuf> {
    let mut current = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match fs::symlink_metadata(&current) {
            Ok(metadata) if metadata.file_type().is_symlink() => {
                let link = fs::read_link(&current)?;
                current = parent_dir(&current).join(link);
            }
            Ok(_) => return Ok(current),
            Err(error) if error.kind() == io::ErrorKind::NotFound => return Ok(current),
            Err(error) => return Err(error),
        }
    }
    Err(io::Error::other(format!(
        "more than {MAX_LINKS} symbolic links to follow (a loop?)"
    )))
}

/// Refuses a target without any write permission bit, or a regular file that cannot be opened
/// for writing. The message names the target when it differs from `path` (a symbolic link's).
fn check_writable(path: &Path, target: &Path, metadata: &fs::Metadata) -> io::Result<()> {
    let refused = |why: &str| {
        let what = if target == path {
            "the file".to_string()
        } else {
            format!("{} (the link's target)", target.display())
        };
        io::Error::new(io::ErrorKind::PermissionDenied, format!("{what} {why}: not replaced"))
    };
    if metadata.permissions().readonly() {
        return Err(refused("is read-only"));
    }
    if !metadata.is_file() {
        return Ok(());
    }
    match fs::OpenOptions::new().write(true).open(target) {
        Ok(_) => Ok(()),
        Err(error) if error.kind() == io::ErrorKind::PermissionDenied => Err(refused("is not writable by this user")),
        Err(error) => Err(error),
    }
}
