#!/usr/bin/env bash
# The project's one test command (README, CI): installs what a fresh Debian machine lacks,
# then runs fmt, clippy, every test (GPU tests on Mesa lavapipe when no GPU is present)
# and the viewer under Xvfb.
set -euo pipefail
cd "$(dirname "$0")/.."

apt_missing=()
for pkg in mesa-vulkan-drivers xvfb xauth; do
  dpkg -s "$pkg" >/dev/null 2>&1 || apt_missing+=("$pkg")
done
if [ ${#apt_missing[@]} -gt 0 ]; then
  echo "== installing ${apt_missing[*]} (Vulkan software driver lavapipe, virtual X server)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${apt_missing[@]}" >/dev/null
fi
for comp in rustfmt clippy; do
  rustup component list --installed 2>/dev/null | grep -q "^$comp" || rustup component add "$comp"
done
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo test (GPU tests on the first adapter found; lavapipe here)"
log="$(mktemp)"
cargo test --workspace --locked 2>&1 | tee "$log"
echo "== viewer under Xvfb"
shot="$(mktemp -d)/viewer.png"
xvfb-run -a -s "-screen 0 1280x800x24" timeout 300 cargo run -q --locked -p pcresample-viewer -- --screenshot "$shot" --frames 3
python3 - "$shot" <<'PY'
import sys, zlib, struct
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
w, h = struct.unpack(">II", data[16:24])
assert (w, h) == (1280, 800), f"unexpected size {w}x{h}"
print(f"viewer screenshot {w}x{h}, {len(data)} bytes: ok")
PY
echo "== demo (the README's run command)"
cargo run -q --locked -- demo --points 50000
# One closing line with the totals of every cargo test binary above.
awk '/^test result:/ { p += $4; f += $6 } END { printf "tests: %d passed, %d failed\n", p, f; exit (f > 0) }' "$log"
