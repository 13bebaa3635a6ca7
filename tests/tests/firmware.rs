//! The firmware example in QEMU (Cortex-M4F, mps2-an386) against the host: the same stream, the
//! same blob, every decision equal action by action and logit bit by logit bit (with `--features
//! micromath` also for both built with micromath); a corrupt blob is reported over defmt and
//! halts the firmware. Skips loudly without `qemu-system-arm` and
//! `defmt-print` (`scripts/test.sh` installs them). Run with `--nocapture` to see the stack
//! high-water mark and the instructions per decision.

use std::path::Path;

use alpha_core::{Blob, Network};
use alpha_train::robot_stream::{decision_line, replay};

mod common;
use common::{build_firmware, fixture, model_blob, qemu_available, run_firmware};

/// Builds and runs the firmware on the shipped model at `precision` and the stream of `agents`
/// agents, and checks every decision against the host's replay of the stream (without micromath
/// also against the decisions of the recorded simulation).
fn compare(precision: &str, agents: usize, micromath: bool) {
    let name = format!("qemu_matches_host ({precision}, {agents} agents, micromath {micromath})");
    if !qemu_available(&name) {
        return;
    }
    let blob_path = model_blob(precision);
    let stream_path = fixture(&format!("{precision}-{agents}.stream"));
    let dir = tempfile::tempdir().expect("a temporary folder");
    let elf = dir.path().join("firmware.elf");
    build_firmware(&blob_path, &stream_path, micromath, &elf);
    let run = run_firmware(&elf);
    assert!(run.success, "the firmware failed:\n{}", run.lines.join("\n"));

    let bytes = std::fs::read(&blob_path).expect("the blob");
    let blob = Blob::read(&bytes).expect("a valid blob");
    let network = Network::new(&blob).expect("a network");
    let stream = std::fs::read(&stream_path).expect("the stream");
    let host = replay(&stream, &network, blob.precision()).expect("the host replay");
    let host: Vec<String> = host.iter().enumerate().map(|(k, d)| decision_line(k, d)).collect();
    let firmware = run.decisions();
    assert_eq!(firmware.len(), host.len(), "steps logged by the firmware");
    for (k, (fw, h)) in firmware.iter().zip(&host).enumerate() {
        assert_eq!(fw, h, "step {k}: firmware (left) and host (right) differ");
    }
    if !micromath {
        let recorded = std::fs::read_to_string(stream_path.with_extension("expected")).expect("the expected decisions");
        let recorded: Vec<&str> = recorded.lines().collect();
        assert_eq!(host, recorded, "the host replay differs from the recorded simulation");
    }

    let instructions = run.instructions();
    let mean = instructions.iter().sum::<u64>() / instructions.len().max(1) as u64;
    let max = instructions.iter().max().copied().unwrap_or(0);
    println!(
        "{name}: {} steps bit-identical; instructions per decision mean {mean}, max {max}; stack high-water {} bytes",
        firmware.len(),
        run.stack().unwrap_or(0)
    );
}

#[test]
fn qemu_matches_host_int8_64_agents() {
    compare("int8", 64, false);
}

#[test]
fn qemu_matches_host_f32_64_agents() {
    compare("f32", 64, false);
}

/// Needs the host built with micromath too: `--features micromath`.
#[cfg(feature = "micromath")]
#[test]
fn qemu_matches_host_int8_64_agents_micromath() {
    compare("int8", 64, true);
}

#[test]
fn corrupt_blob_is_reported_and_halts() {
    if !qemu_available("corrupt_blob_is_reported_and_halts") {
        return;
    }
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mut bytes = std::fs::read(model_blob("int8")).expect("the blob");
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0xFF;
    let corrupt = dir.path().join("corrupt.blob");
    std::fs::write(&corrupt, &bytes).expect("write the corrupt blob");
    let expected = match Blob::read(&bytes) {
        Err(e) => format!("{e:?}"),
        Ok(_) => panic!("the corrupted blob still reads"),
    };
    let elf = dir.path().join("firmware.elf");
    build_firmware(&corrupt, Path::new(&fixture("int8-16.stream")), false, &elf);
    let run = run_firmware(&elf);
    assert!(!run.success, "the firmware must halt with a failure status");
    let message = format!("halt: the weight blob: {expected}");
    assert!(
        run.lines.iter().any(|l| l.contains(&message)),
        "no line holds {message:?}:\n{}",
        run.lines.join("\n")
    );
    assert!(run.decisions().is_empty(), "no decision after a corrupt blob");
}
