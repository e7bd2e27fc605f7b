#!/usr/bin/env bash
# The scale issue's budget run: a generated city of 10^8 points resampled to 1% under a
# 2 GiB memory budget (so in tiles), against 100 times the in-memory run on 1M points of
# the same scene, each a whole process; peak RSS from /usr/bin/time.
#   bash scripts/bench-tiles.sh            # BIG_POINTS=100000000 SMALL_POINTS=1000000
# Needs ~6 GB of disk beside DIR (default /tmp/pcresample-bench-tiles): the input, the
# tiles' buckets and the output.
set -euo pipefail
cd "$(dirname "$0")/.."
BIG="${BIG_POINTS:-100000000}"
SMALL="${SMALL_POINTS:-1000000}"
MEMORY="${MEMORY:-2G}"
DIR="${DIR:-/tmp/pcresample-bench-tiles}"
BIN="${BIN:-target/release/pcresample}"
[ -x "$BIN" ] || cargo build --release --locked
mkdir -p "$DIR"
[ -f "$DIR/small.ply" ] || "$BIN" -q generate city --points "$SMALL" -o "$DIR/small.ply"
[ -f "$DIR/big.ply" ] || "$BIN" -q generate city --points "$BIG" -o "$DIR/big.ply"
run() { # label, then the command; prints "label seconds peak-KiB"
  local label="$1"; shift
  /usr/bin/time -f "%e %M" -o "$DIR/time.txt" "$@" >/dev/null
  echo "$label $(cat "$DIR/time.txt")"
}
best=""
for _ in 1 2 3; do
  line="$(run small "$BIN" -q resample "$DIR/small.ply" -o "$DIR/small-out.ply" --ratio 0.01 --device cpu)"
  echo "$line"
  t="$(echo "$line" | cut -d' ' -f2)"
  if [ -z "$best" ] || awk "BEGIN{exit !($t < $best)}"; then best="$t"; fi
done
line="$(run big "$BIN" -q resample "$DIR/big.ply" -o "$DIR/big-out.ply" --ratio 0.01 --device cpu --memory "$MEMORY")"
echo "$line"
big_t="$(echo "$line" | cut -d' ' -f2)"
big_kib="$(echo "$line" | cut -d' ' -f3)"
awk -v s="$best" -v b="$big_t" -v k="$big_kib" -v n="$BIG" -v m="$SMALL" 'BEGIN {
  printf "in memory %d points: %.2f s (best of 3); tiled %d points: %.1f s, peak %.0f MiB\n", m, s, n, b, k / 1024
  printf "ratio to %d x the small run: %.2f (goal <= 1.2); peak RSS goal <= 2048 MiB\n", n / m, b / (s * n / m)
}'
