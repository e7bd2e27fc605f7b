#!/usr/bin/env bash
# The viewer's benchmark (BENCHMARKS.md, "Viewer frame times" and "Recompute in the viewer
# against the CLI's bench"), in one run on the same machine:
# 1. frame times under Xvfb at 1280x800: an almost empty cloud, then 1M and 4M points moving
#    with level of detail on and off (the recompute on the CPU path, so timed frames do not
#    wait for it);
# 2. PAIRS alternations of `pcresample bench --stage job` (the CLI's whole job at 1M on the
#    GPU path) and the viewer's recompute of the same job on its own device, with the ratio.
# Needs release builds of both binaries and xvfb-run (scripts/test.sh installs it).
set -euo pipefail
cd "$(dirname "$0")/.."
pairs="${PAIRS:-3}"
cli=target/release/pcresample
viewer=target/release/pcresample-viewer
[ -x "$cli" ] && [ -x "$viewer" ] || cargo build --release --locked -p pcresample -p pcresample-viewer
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
shot="$(mktemp --suffix .png)"
run_viewer() { xvfb-run -a -s "-screen 0 1280x800x24" "$viewer" "$@" --screenshot "$shot" 2>&1; }

echo "== frame times ($(date -u +%H:%M) UTC, load $(cut -d' ' -f1-3 /proc/loadavg))"
run_viewer --points 1000 --cpu --view all --frames 30 | grep average
for n in 1000000 4000000; do
  for lod in "" "--no-lod"; do
    printf '%s moving %s: ' "$n" "${lod:-lod}"
    run_viewer --points "$n" --cpu --view all --frames 30 --orbit $lod | grep average
  done
done

echo "== recompute at 1M: CLI job (GPU path) vs the viewer on its own device"
printf '%-6s %-10s %-12s %-10s %-12s %s\n' pair cli_graph cli_job viewer_graph viewer_shown viewer/cli
for i in $(seq "$pairs"); do
  read -r cg cj < <("$cli" bench --stage job --points 1000000 --paths gpu --repeat 1 -q --json |
    python3 -c 'import json,sys; r=json.load(sys.stdin)["results"][0]; print(r["gpu_stage_seconds"]["graph"], r["gpu_seconds"])')
  line="$(run_viewer --points 1000000 --view all --frames 2 | grep '^recompute:')"
  read -r vs vg < <(python3 -c 'import re,sys; l=sys.argv[1]; print(re.search(r"shown after ([0-9.]+)", l).group(1), re.search(r"graph ([0-9.]+)", l).group(1))' "$line")
  printf '%-6s %-10.3f %-12.3f %-10.3f %-12.3f %.3f\n' "$i" "$cg" "$cj" "$vg" "$vs" "$(python3 -c "print($vs / $cj)")"
done
echo "load $(cut -d' ' -f1-3 /proc/loadavg)"
rm -f "$shot"
