#!/usr/bin/env bash
# The level-of-detail issue's budget run: a generated city of 10^8 points becomes one COPC
# file under a 2 GiB memory budget (so out of core), whole process, peak RSS from
# /usr/bin/time; then the file is checked by an independent reader (laspy + lazrs, when
# installed: point count and the hierarchy's counts).
#   bash scripts/bench-lod.sh             # BIG_POINTS=100000000 MEMORY=2G
# Needs ~10 GB of disk in DIR (default /tmp/pcresample-bench-tiles, shared with
# bench-tiles.sh): the input, the tiles' and the octree's buckets, the output.
set -euo pipefail
cd "$(dirname "$0")/.."
BIG="${BIG_POINTS:-100000000}"
MEMORY="${MEMORY:-2G}"
DIR="${DIR:-/tmp/pcresample-bench-tiles}"
BIN="${BIN:-target/release/pcresample}"
[ -x "$BIN" ] || cargo build --release --locked
mkdir -p "$DIR"
[ -f "$DIR/big.ply" ] || "$BIN" -q generate city --points "$BIG" -o "$DIR/big.ply"
/usr/bin/time -f "%e %M" -o "$DIR/lod-time.txt" \
  "$BIN" -q lod "$DIR/big.ply" -o "$DIR/big.copc.laz" --memory "$MEMORY" --json > "$DIR/lod.json"
read -r secs kib < "$DIR/lod-time.txt"
python3 - "$DIR/lod.json" "$secs" "$kib" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
secs, kib = float(sys.argv[2]), int(sys.argv[3])
t = s["tiled"]
print(f"lod {s['points']} points: {secs:.1f} s, peak {kib / 1024:.0f} MiB (goal <= 2048 MiB); "
      f"{s['nodes']} nodes, {len(s['points_per_level'])} levels, {s['bytes'] / 2**20:.0f} MiB file")
print(f"  out of core: {t['buckets']} buckets of at most {t['tile_points']} points, "
      f"{t['coarse_nodes']} nodes above them; seconds {s['seconds']}")
PY
# The independent readers (scripts/copc_check.py: laspy/lazrs node by node, LASzip whole;
# about 10 GB of memory at 10^8 points); CHECK_SOURCE=1 also compares every point with the
# input as a multiset (some 15 GB more).
if python3 -c "import laspy, lazrs, laszip" 2>/dev/null; then
  if [ "${CHECK_SOURCE:-0}" = 1 ]; then
    python3 scripts/copc_check.py "$DIR/big.copc.laz" --source "$DIR/big.ply"
  else
    python3 scripts/copc_check.py "$DIR/big.copc.laz"
  fi
else
  echo "independent check skipped: pip install laspy lazrs laszip"
fi
