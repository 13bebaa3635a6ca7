#!/usr/bin/env bash
# Regenerates the firmware's golden vectors under fixtures/firmware/: the seeded random weight
# blobs (int8 and f32), and for each precision and team size the stream robot 0 sensed and heard
# on fixtures/room-32-32-4.map (first agents of its scenario 1, veto shield) with the host's
# decisions, one line a step as the firmware logs them.
# Usage: bash scripts/firmware-fixtures.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build -p alpha-train --bin alpha
ALPHA=target/debug/alpha
OUT=fixtures/firmware
mkdir -p "$OUT"
"$ALPHA" model init --seed 1 --precision int8 -o "$OUT/int8.blob"
"$ALPHA" model init --seed 1 --precision f32 -o "$OUT/f32.blob"
# agents:steps — 200 steps at 64 agents for the bit-for-bit comparison, fewer for the cost table
# (the recording runs the whole team in a debug build; 20 steps keep 128 agents to minutes).
for run in 64:200 16:50 128:20; do
  agents=${run%%:*}
  steps=${run##*:}
  for precision in int8 f32; do
    "$ALPHA" record-robot --map fixtures/room-32-32-4.map --scen fixtures/room-32-32-4-random-1.scen \
      --agents "$agents" --blob "$OUT/$precision.blob" --steps "$steps" --shield veto \
      -o "$OUT/$precision-$agents.stream" --expected "$OUT/$precision-$agents.expected"
  done
done
