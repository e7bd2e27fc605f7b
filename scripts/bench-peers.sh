#!/usr/bin/env bash
# kNN graph (k = 10) of the same 1M-point cloud by pcresample's CPU path and by the peers
# (pykdtree, scipy cKDTree, Open3D), in one run on one machine; prints the ratio table.
# Then the sparse mat-vec against scipy, and `pcresample eval` of a real scan with Open3D's
# voxel centroids and farthest points as rows (scripts/peers_eval.py). Last, the whole
# default `resample` process against Open3D's voxel downsampling (scripts/peers_job.py).
# Usage: scripts/bench-peers.sh [POINTS] [SCENE] [EVAL_SCAN]
#   (defaults 1000000 city ../shared/data/bun_zipper.ply)
set -euo pipefail
cd "$(dirname "$0")/.."
n="${1:-1000000}"
scene="${2:-city}"
eval_scan="${3:-../shared/data/bun_zipper.ply}"
bash scripts/install-peers.sh >/dev/null
cargo build -q --release --locked
dir="$(mktemp -d)"
./target/release/pcresample -q bench --stage graph --scene "$scene" --points "$n" --paths cpu --repeat 3 --json \
  --write-points "$dir" > "$dir/ours.json"
python3 scripts/peers_knn.py "$dir/${scene}_${n}.f32" --k 10 --repeat 3 > "$dir/peers.json"
python3 - "$dir/ours.json" "$dir/peers.json" <<'PY'
import json, sys
ours = json.load(open(sys.argv[1]))["results"][0]
peers = json.load(open(sys.argv[2]))["peers"]
t = ours["cpu_seconds"]
print(f"kNN graph, k = 10, {ours['points']} points ({ours['input']}), best of 3, same run:")
print(f"| tool | seconds | pcresample CPU speed-up |")
print(f"|---|---|---|")
print(f"| pcresample CPU (graph with weights, {ours['cpu_threads']} threads) | {t:.3f} | 1.00 |")
for name, p in peers.items():
    if "total_s" in p:
        print(f"| {name} {p['version']} (build + query) | {p['total_s']:.3f} | {p['total_s'] / t:.2f} |")
    else:
        print(f"| {name} | skipped: {p.get('skipped')} | |")
PY

# The sparse mat-vec D^-1 W X (N x 3) on the same cloud: pcresample's CPU path against
# scipy.sparse (graph built untimed by each side, same k and sigma rule).
./target/release/pcresample -q bench --stage filter --scene "$scene" --points "$n" --repeat 3 --json > "$dir/filter.json"
python3 scripts/peers_matvec.py "$dir/${scene}_${n}.f32" --k 10 --repeat 3 > "$dir/scipy_matvec.json"
python3 - "$dir/filter.json" "$dir/scipy_matvec.json" <<'PY'
import json, sys
rows = json.load(open(sys.argv[1]))["results"]
mv = [r for r in rows if r.get("bench") == "matvec"][0]
sc = json.load(open(sys.argv[2]))
t = mv["cpu_seconds_3_columns"]
print()
print(f"Sparse mat-vec D^-1 W X, X = N x 3 coordinates, {mv['points']} points, {mv['edges']} edges, best of 3, same run:")
print("| tool | seconds | pcresample CPU speed-up |")
print("|---|---|---|")
print(f"| pcresample CPU (matvec3_cpu, f32) | {t:.4f} | 1.00 |")
print(f"| scipy {sc['scipy']} csr @ dense (f32) | {sc['matvec_s']:.4f} | {sc['matvec_s'] / t:.2f} |")
print(f"GPU ({mv['adapter']}): mat-vec {mv['gpu_matvec_seconds']:.4f} s, effective bandwidth {mv['gpu_bandwidth_ratio_to_copy']:.2f} of a copy kernel")
PY

# Open3D's samplers beside eval's methods on a real scan, at 5% (the same M for all).
echo
python3 scripts/peers_eval.py "$eval_scan" --ratio 0.05 --pcresample ./target/release/pcresample

# The whole default `resample` process against Open3D's read + voxel_down_sample + write at
# the same share, on generated cities (sizes from JOB_POINTS), wall time and peak RSS.
job_points="${JOB_POINTS:-1000000 4000000 16000000}"
files=()
for p in $job_points; do
  ./target/release/pcresample -q generate city --points "$p" -o "$dir/city_job_$p.ply"
  files+=("$dir/city_job_$p.ply")
done
echo
python3 scripts/peers_job.py "${files[@]}" --ratio 0.05 --repeat 3 --pcresample ./target/release/pcresample > "$dir/job.json"
python3 - "$dir/job.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
if "skipped" in j:
    print(f"whole job against Open3D: skipped ({j['skipped']})")
    sys.exit(0)
print(f"Whole `resample --ratio 0.05` process (defaults) against Open3D {j['open3d']} read + voxel_down_sample + write, best of {j['repeat']}, alternated:")
print("| points | pcresample s | peak RSS | bytes/point | Open3D voxel s | ratio |")
print("|---|---|---|---|---|---|")
for r in j["results"]:
    print(f"| {r['points']:,} | {r['pcresample_seconds']:.2f} | {r['pcresample_rss_bytes'] / 2**20:,.0f} MiB | "
          f"{r['pcresample_bytes_per_point']:.0f} | {r['open3d_voxel_seconds']:.2f} | {r['ratio']:.2f} |")
PY
