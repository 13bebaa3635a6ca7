#!/usr/bin/env bash
# Measures the firmware's cost per decision on a Cortex-M4F (QEMU mps2-an386, -icount shift=0:
# one instruction a nanosecond of virtual time, read from SysTick around each Robot::step) for
# each golden stream of fixtures/firmware/, on the shipped model it was recorded with
# (fixtures/models/alpha-room.blob, int8; alpha-room-f32.blob, f32), with and without micromath,
# and prints a Markdown table: instructions per decision (mean, max), flash (code + blob, the
# embedded stream excluded), static RAM, stack high-water (painted stack) and RAM in all.
# Needs qemu-system-arm, defmt-print, llvm-size (or arm-none-eabi-size) and the thumbv7em target.
# Usage: bash scripts/firmware-cost.sh [AGENTS...]      (default: every team size with a stream)
set -euo pipefail
cd "$(dirname "$0")/.."
FW=firmware-example
ELF="$FW/target/thumbv7em-none-eabihf/release/alpha-firmware-example"
SIZE=$(command -v llvm-size || command -v arm-none-eabi-size)
if [ $# -gt 0 ]; then
  teams="$*"
else
  teams=$(ls fixtures/firmware/int8-*.stream | sed 's/.*int8-\([0-9]*\)\.stream/\1/' | sort -n | tr '\n' ' ')
fi
section() { "$SIZE" -A "$ELF" | awk -v s="$1" '$1 == s { print $2 }'; }
echo "| agents | precision | math | instructions / decision (mean) | max | flash: code + blob (KiB) | static RAM (B) | stack high-water (KiB) | RAM with stack (KiB) |"
echo "|---|---|---|---|---|---|---|---|---|"
for agents in $teams; do
  for precision in int8 f32; do
    for math in libm micromath; do
      blob="$PWD/fixtures/models/alpha-room.blob"
      [ "$precision" = f32 ] && blob="$PWD/fixtures/models/alpha-room-f32.blob"
      stream="$PWD/fixtures/firmware/$precision-$agents.stream"
      features=()
      [ "$math" = micromath ] && features=(--features micromath)
      (cd "$FW" && ALPHA_FW_BLOB="$blob" ALPHA_FW_STREAM="$stream" cargo build --release --locked --quiet "${features[@]}")
      log=$(qemu-system-arm -M mps2-an386 -cpu cortex-m4 -icount shift=0 \
        -semihosting-config enable=on,target=native -nographic -monitor none -serial none \
        -kernel "$ELF" | defmt-print -e "$ELF")
      read -r mean max < <(echo "$log" | awk '/^cost step/ { s += $5; n++; if ($5 > m) m = $5 } END { printf "%d %d\n", s / n, m }')
      stack=$(echo "$log" | awk '/^done steps/ { print $5 }')
      image=$(( $(section .vector_table) + $(section .text) + $(section .rodata) + $(section .data) ))
      flash=$(( image - $(stat -c %s "$stream") ))
      static=$(( $(section .data) + $(section .bss) + $(section .uninit) ))
      awk -v a="$agents" -v p="$precision" -v m="$math" -v mean="$mean" -v max="$max" -v f="$flash" \
        -v s="$static" -v st="$stack" 'BEGIN { printf "| %s | %s | %s | %.2f M | %.2f M | %.1f | %d | %.1f | %.1f |\n",
        a, p, m, mean / 1e6, max / 1e6, f / 1024, s, st / 1024, (s + st) / 1024 }'
    done
  done
done
