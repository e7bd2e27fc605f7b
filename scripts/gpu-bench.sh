#!/usr/bin/env bash
# Real-GPU figures, one JSON object per run: graph construction (kNN k = 10) at 1M, 10M and
# 30M points of the generated city on the GPU path, with the CPU path at 1M for reference;
# the filter stage at 1M and 10M; the whole default job (covariance on k = 30, 5% by the
# blue-noise sampler) at 1M, 10M and 30M on the GPU path; then the sampler stage: CDF and
# general scan (portable and subgroup paths) against a copy kernel for 2^20 .. 2^26
# elements, and the samplers at M = 5% of 1M and 10M points. Record the card (printed
# first) with every figure. Sizes: GPU_BENCH_POINTS (comma separated) overrides 1M,10M,30M.
# Meant to finish in under 5 minutes on an H100-class machine. Uses target/release/
# pcresample when present (carry it to a machine without Rust), else builds it.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${PCRESAMPLE_BIN:-target/release/pcresample}"
if [ ! -x "$bin" ]; then
  cargo build --release --locked
fi
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || true
sizes="${GPU_BENCH_POINTS:-1000000,10000000,30000000}"
small="${sizes%%,*}"
"$bin" -v bench --stage graph --scene city --points "$sizes" --paths gpu --repeat 3 --json
"$bin" bench --stage graph --scene city --points "$small" --paths both --repeat 3 --json
"$bin" bench --stage filter --scene city --points "$(echo "$sizes" | cut -d, -f1-2)" --repeat 3 --json
"$bin" bench --stage job --scene city --points "$sizes" --paths gpu --repeat 3 --json
"$bin" bench --stage sample --repeat 3 --json
