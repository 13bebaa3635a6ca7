//! Puts `memory.x` on the linker's path and copies the embedded inputs into `OUT_DIR`: the
//! weight blob and the robot stream, from `ALPHA_FW_BLOB` and `ALPHA_FW_STREAM` (paths relative
//! to this crate, or absolute), by default the shipped int8 model
//! (`fixtures/models/alpha-room.blob`) and its golden stream at 64 agents
//! (`fixtures/firmware/int8-64.stream`).

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(env::var("OUT_DIR")?);
    fs::copy("memory.x", out.join("memory.x"))?;
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    for (var, default, name) in [
        ("ALPHA_FW_BLOB", "../fixtures/models/alpha-room.blob", "model.blob"),
        ("ALPHA_FW_STREAM", "../fixtures/firmware/int8-64.stream", "robot.stream"),
    ] {
        let path = env::var(var).unwrap_or_else(|_| default.to_owned());
        println!("cargo:rerun-if-env-changed={var}");
        println!("cargo:rerun-if-changed={path}");
        fs::copy(&path, out.join(name)).map_err(|e| format!("{var}={path}: {e}"))?;
    }
    Ok(())
}
