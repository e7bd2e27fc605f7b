#!/usr/bin/env bash
# Frame times of the viewer streaming a COPC file under Xvfb at 1280x800: one still run
# (every wanted node loaded) and REPEATS moving runs (--orbit), each printing its frame
# time against the empty scene's in the same run (blocks of frames that draw nothing,
# alternating with the streaming blocks), mean and median.
# Usage: scripts/bench-stream.sh FILE.copc.laz [REPEATS] [VIEWER]
set -euo pipefail
file="$1"
repeats="${2:-3}"
viewer="${3:-target/release/pcresample-viewer}"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
shot="$(mktemp -d)"
# A pause before each run: a moving run started right after the still one measured 3-4x
# slower on lavapipe (the previous run's X server and viewer still exiting).
run() {
  sleep 5
  xvfb-run -a -s "-screen 0 1280x800x24" timeout 600 "$viewer" "$file" --screenshot "$shot/s.png" "$@" 2>/dev/null \
    | grep "^average frame time"
}
echo "still:"
run --frames 20
for k in $(seq "$repeats"); do
  echo "moving, run $k:"
  run --frames 60 --orbit
done
