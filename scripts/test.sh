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

echo "== tests"
cargo test --workspace --locked

echo "== the layers with micromath's approximations (their measured error bounds)"
cargo clippy -p alpha-core --all-targets --locked --features micromath -- -D warnings
cargo test -p alpha-core --locked --features micromath --test nn_layers --test nn_attention --test network
