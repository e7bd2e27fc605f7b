#!/usr/bin/env bash
# The long mutation campaign of the readers (tests/fuzz.rs): `scripts/fuzz.sh HOURS [SEED]`.
# Runs mutants of every seed file for HOURS (fractions allowed: 0.25), one line of figures at
# the end (mutants tried, failures: put them in README's reliability section). A mutant that
# fails is kept in target/fuzz-failures/; copy it into tests/fixtures/fuzz/ as a regression.
set -euo pipefail
cd "$(dirname "$0")/.."
hours="${1:?usage: scripts/fuzz.sh HOURS [SEED]}"
seed="${2:-$(date +%s)}"
secs="$(python3 -c "print(int(float('$hours') * 3600))")"
cargo build -q --locked --tests
echo "== mutation campaign: ${hours} h, seed ${seed} (debug build: the decoders' debug assertions are on)"
PCRESAMPLE_FUZZ_SECONDS="$secs" PCRESAMPLE_FUZZ_SEED="$seed" \
  cargo test -q --locked --test fuzz mutation_campaign -- --nocapture 2>&1 | grep -a "mutation campaign\|^/\|test result"
