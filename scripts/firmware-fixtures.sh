#!/usr/bin/env bash
# Regenerates the firmware's golden vectors under fixtures/firmware/: for each precision and team
# size, the stream robot 0 sensed and heard on fixtures/room-32-32-4.map (first agents of its
# scenario 1, veto shield) with the host's decisions, one line a step as the firmware logs them.
# The weights are the shipped model, read where it lives (fixtures/models/alpha-room.blob, int8,
# and alpha-room-f32.blob, f32): the firmware's build.rs and the tests embed those same files.
# Usage: bash scripts/firmware-fixtures.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p alpha-train --bin alpha
ALPHA=target/release/alpha
OUT=fixtures/firmware
mkdir -p "$OUT"
blob() {
  case "$1" in
    int8) echo fixtures/models/alpha-room.blob ;;
    f32) echo fixtures/models/alpha-room-f32.blob ;;
  esac
}
# agents:steps — 200 steps at 64 agents for the bit-for-bit comparison, 50 at 16 agents (the
# stream tests cut that stream at step 49), 100 at 128 agents for the cost table: the release
# build records it in about 2 s, and 100 steps keep its streams at the 64-agent ones' size
# (0.43 MB each; 200 steps would double that).
for run in 64:200 16:50 128:100; do
  agents=${run%%:*}
  steps=${run##*:}
  for precision in int8 f32; do
    "$ALPHA" record-robot --map fixtures/room-32-32-4.map --scen fixtures/room-32-32-4-random-1.scen \
      --agents "$agents" --blob "$(blob "$precision")" --steps "$steps" --shield veto \
      -o "$OUT/$precision-$agents.stream" --expected "$OUT/$precision-$agents.expected"
  done
done
