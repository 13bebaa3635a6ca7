#!/usr/bin/env bash
# Runs every check of alpha-rs on a fresh machine, installing what the checks need first.
# Usage: bash scripts/test.sh        (CI runs exactly this through .ci/run)
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== set-up: Rust components and the Cortex-M target"
rustup component add rustfmt clippy
rustup target add thumbv7em-none-eabihf

echo "== formatting"
cargo fmt --all -- --check

echo "== lints (warnings are errors)"
cargo clippy --workspace --all-targets --locked -- -D warnings

echo "== alpha-core builds for the robot (thumbv7em-none-eabihf, no_std, no alloc)"
cargo build -p alpha-core --target thumbv7em-none-eabihf --release --locked
cargo build -p alpha-core --target thumbv7em-none-eabihf --release --locked --features micromath

echo "== the firmware example's tools: QEMU (Cortex-M4F, mps2-an386) and the defmt decoder"
if ! command -v qemu-system-arm >/dev/null; then
  if [ "$(id -u)" = 0 ]; then apt-get update && apt-get install -y qemu-system-arm; else sudo apt-get update && sudo apt-get install -y qemu-system-arm; fi
fi
command -v defmt-print >/dev/null || cargo install defmt-print --locked

echo "== the firmware example (its own workspace): lints and the release build"
(cd firmware-example && cargo fmt -- --check && cargo clippy --release --locked -- -D warnings && cargo build --release --locked)

echo "== tests"
cargo test --workspace --locked --exclude alpha-tests

echo "== cross-crate tests: the firmware in QEMU against the host (their cost figures stay in the log)"
cargo test -p alpha-tests --locked -- --nocapture
cargo test -p alpha-tests --locked --features micromath --test firmware -- --nocapture qemu_matches_host_int8_64_agents_micromath

echo "== the layers with micromath's approximations (their measured error bounds)"
cargo clippy -p alpha-core --all-targets --locked --features micromath -- -D warnings
cargo test -p alpha-core --locked --features micromath --test nn_layers --test nn_attention --test network

echo "== the trainer on libtorch (alpha-train's torch feature): PyTorch in a virtual environment of its own"
# tch 0.26 links the libtorch of PyTorch 2.13.0; the environment is reused while its version is right.
TORCH_VERSION=2.13.0
VENV=.venv-torch
if ! "$VENV/bin/python" -c "import sys, torch; sys.exit(torch.__version__.split('+')[0] != '$TORCH_VERSION')" 2>/dev/null; then
  rm -rf "$VENV"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet "torch==$TORCH_VERSION"
fi
TORCH_LIB="$("$VENV/bin/python" -c "import os, torch; print(os.path.join(os.path.dirname(torch.__file__), 'lib'))" 2>/dev/null)"
export LIBTORCH_USE_PYTORCH=1
export PATH="$PWD/$VENV/bin:$PATH"
export LD_LIBRARY_PATH="$TORCH_LIB${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
cargo clippy -p alpha-train --all-targets --locked --features torch -- -D warnings
cargo test -p alpha-train --locked --features torch --test train --test trainer --test ppo
