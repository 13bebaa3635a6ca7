#!/usr/bin/env bash
# Cargo's runner for the firmware: starts the ELF in QEMU's mps2-an386 (Cortex-M4F) with
# semihosting on, one instruction per nanosecond of virtual time (-icount shift=0, so the
# SysTick readings count instructions), and decodes the defmt frames on the host.
# Usage: ./qemu-run.sh path/to/elf      (what `cargo run --release` calls)
set -euo pipefail
elf="$1"
qemu-system-arm -M mps2-an386 -cpu cortex-m4 -icount shift=0 \
  -semihosting-config enable=on,target=native -nographic -monitor none -serial none \
  -kernel "$elf" | defmt-print -e "$elf"
