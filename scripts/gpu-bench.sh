#!/usr/bin/env bash
# Graph construction on a real GPU: 10M points of the generated city scene, kNN k = 10,
# GPU path, plus the CPU path at 1M for reference; prints one JSON object per size. Then
# the sampler stage: CDF and general scan (portable and subgroup paths) against a copy
# kernel for 2^20 .. 2^26 elements, and the samplers at M = 5% of 1M and 10M points.
# Meant to finish in under 5 minutes on an H100-class machine. Uses target/release/
# pcresample when present (carry it to a machine without Rust), else builds it.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${PCRESAMPLE_BIN:-target/release/pcresample}"
if [ ! -x "$bin" ]; then
  cargo build --release --locked
fi
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || true
"$bin" -v bench --stage graph --scene city --points 10000000 --paths gpu --repeat 3 --json
"$bin" bench --stage graph --scene city --points 1000000 --paths both --repeat 3 --json
"$bin" bench --stage sample --repeat 3 --json
