//! Support shared by the cross-crate tests: the fixture paths, the firmware build, its QEMU run
//! and the decoding of its defmt log.

#![allow(dead_code, reason = "each test binary uses only some of the helpers")]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// A file of `fixtures/firmware/`.
pub fn fixture(name: &str) -> PathBuf {
    root().join("fixtures/firmware").join(name)
}

/// The shipped model at `precision` (`"int8"` or `"f32"`), the blob the golden vectors of
/// `fixtures/firmware/` were recorded with: `fixtures/models/alpha-room.blob` or
/// `fixtures/models/alpha-room-f32.blob`.
pub fn model_blob(precision: &str) -> PathBuf {
    let name = match precision {
        "int8" => "alpha-room.blob",
        "f32" => "alpha-room-f32.blob",
        other => panic!("no shipped model at precision {other:?}"),
    };
    root().join("fixtures/models").join(name)
}

/// Whether `program` runs on this machine (`program --version` succeeds).
fn available(program: &str) -> bool {
    Command::new(program)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Whether the QEMU tests can run: `qemu-system-arm` and `defmt-print` are installed. Prints a
/// loud SKIPPED line naming what is missing when they are not (`scripts/test.sh` installs both,
/// so CI always runs them).
pub fn qemu_available(test: &str) -> bool {
    let missing: Vec<&str> = ["qemu-system-arm", "defmt-print"]
        .into_iter()
        .filter(|p| !available(p))
        .collect();
    if missing.is_empty() {
        return true;
    }
    eprintln!(
        "\n!!!!!!!! SKIPPED {test}: {} not installed (apt-get install qemu-system-arm; cargo install defmt-print; \
         scripts/test.sh does both) !!!!!!!!\n",
        missing.join(" and ")
    );
    false
}

/// One firmware build at a time: the builds share the firmware's target folder.
static FIRMWARE_BUILD: Mutex<()> = Mutex::new(());

/// Builds the firmware (release, thumbv7em-none-eabihf) embedding `blob` and `stream`, with
/// alpha-core's micromath approximations when `micromath`, and copies the ELF to `out`.
pub fn build_firmware(blob: &Path, stream: &Path, micromath: bool, out: &Path) {
    let _guard = FIRMWARE_BUILD.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let dir = root().join("firmware-example");
    let mut cargo = Command::new(env!("CARGO"));
    cargo
        .current_dir(&dir)
        .args(["build", "--release", "--locked"])
        .env("ALPHA_FW_BLOB", blob)
        .env("ALPHA_FW_STREAM", stream)
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_TARGET_DIR");
    if micromath {
        cargo.args(["--features", "micromath"]);
    }
    let status = cargo.status().expect("cargo runs");
    assert!(status.success(), "the firmware build failed");
    std::fs::copy(
        dir.join("target/thumbv7em-none-eabihf/release/alpha-firmware-example"),
        out,
    )
    .expect("copy the firmware ELF");
}

/// What one QEMU run of the firmware logged.
#[derive(Debug)]
pub struct FirmwareRun {
    /// Whether QEMU exited with success (the firmware's semihosting exit status).
    pub success: bool,
    /// The decoded defmt log, one line a message.
    pub lines: Vec<String>,
}

impl FirmwareRun {
    /// The decision lines (`step K action ...`), as `decision_line` writes them.
    pub fn decisions(&self) -> Vec<&str> {
        self.lines
            .iter()
            .map(String::as_str)
            .filter(|l| l.starts_with("step "))
            .collect()
    }

    /// Instructions of each decision, from the `cost` lines.
    pub fn instructions(&self) -> Vec<u64> {
        self.lines
            .iter()
            .filter_map(|l| l.strip_prefix("cost step "))
            .filter_map(|l| l.split_whitespace().nth(2))
            .map(|n| n.parse().expect("an instruction count"))
            .collect()
    }

    /// The stack high-water mark in bytes, from the `done` line.
    pub fn stack(&self) -> Option<u64> {
        self.lines
            .iter()
            .find_map(|l| l.strip_prefix("done steps "))
            .and_then(|l| l.split_whitespace().nth(2))
            .map(|n| n.parse().expect("a stack size"))
    }
}

/// Runs `elf` in QEMU's mps2-an386 as `firmware-example/qemu-run.sh` does (icount, semihosting)
/// and decodes its defmt frames with defmt-print.
pub fn run_firmware(elf: &Path) -> FirmwareRun {
    let qemu = Command::new("qemu-system-arm")
        .args(["-M", "mps2-an386", "-cpu", "cortex-m4", "-icount", "shift=0"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-nographic", "-monitor", "none", "-serial", "none", "-kernel"])
        .arg(elf)
        .output()
        .expect("qemu-system-arm runs");
    let frames = tempfile::NamedTempFile::new().expect("a temporary file");
    std::fs::write(frames.path(), &qemu.stdout).expect("write the frames");
    let decoded = Command::new("defmt-print")
        .arg("-e")
        .arg(elf)
        .stdin(std::fs::File::open(frames.path()).expect("open the frames"))
        .output()
        .expect("defmt-print runs");
    let lines = String::from_utf8_lossy(&decoded.stdout)
        .lines()
        .map(str::to_owned)
        .collect();
    FirmwareRun {
        success: qemu.status.success(),
        lines,
    }
}
