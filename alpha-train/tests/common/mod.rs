//! Support shared by the integration tests and benchmarks of `alpha-train`.

use std::path::PathBuf;

/// The public MovingAI benchmark folder: `$ALPHA_MAPS_DIR`, else `shared/maps` beside the
/// workspace. Panics, naming the path, when it is missing: a test must never pass silently
/// without its data.
pub fn maps_dir() -> PathBuf {
    let dir = std::env::var_os("ALPHA_MAPS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/maps")));
    assert!(
        dir.is_dir(),
        "MovingAI benchmark folder not found at {} (set ALPHA_MAPS_DIR)",
        dir.display()
    );
    dir
}
