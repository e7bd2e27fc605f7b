#!/usr/bin/env bash
# The project's one test command (README, CI): installs what a fresh Debian machine lacks,
# then runs fmt, clippy, every test (GPU tests on Mesa lavapipe when no GPU is present)
# and the viewer under Xvfb.
set -euo pipefail
cd "$(dirname "$0")/.."

apt_missing=()
for pkg in mesa-vulkan-drivers xvfb xauth parallel libusb-1.0-0; do
  dpkg -s "$pkg" >/dev/null 2>&1 || apt_missing+=("$pkg")
done
if [ ${#apt_missing[@]} -gt 0 ]; then
  echo "== [${SECONDS}s] installing ${apt_missing[*]} (Vulkan software driver lavapipe, virtual X server, GNU parallel, libusb for Open3D)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${apt_missing[@]}" >/dev/null
fi
for comp in rustfmt clippy; do
  rustup component list --installed 2>/dev/null | grep -q "^$comp" || rustup component add "$comp"
done
# The real scans live beside the repository (../shared/data). Without them (a clone alone),
# the tests that read them say SKIPPED and return, and so do the viewer runs below; CI sets
# PCRESAMPLE_SHARED_DATA=required (.ci/run), and there a missing folder fails.
# (PCRESAMPLE_SHARED_DATA=absent plays such a clone: every test that reads the folder
# without returning first then fails.)
if [ -f ../shared/data/README.md ] && [ "${PCRESAMPLE_SHARED_DATA:-}" != absent ]; then
  shared=yes
else
  [ "${PCRESAMPLE_SHARED_DATA:-}" = required ] && { echo "../shared/data is absent and PCRESAMPLE_SHARED_DATA=required"; exit 1; }
  shared=no
  echo "SKIPPED: ../shared/data is absent: tests and viewer runs on real scans are skipped (fixtures in the repository still run)"
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"

echo "== [${SECONDS}s] LAS/LAZ fixtures against laspy + lazrs (the independent reader)"
# laszip: the LASzip C++ decoder's bindings, the second reader of lod's COPC files below.
if ! python3 -c "import laspy, lazrs, laszip" 2>/dev/null; then
  if ! python3 -m pip --version >/dev/null 2>&1; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-pip >/dev/null
  fi
  # Debian's own Python refuses installs without --break-system-packages (PEP 668).
  python3 -m pip install --quiet laspy lazrs laszip 2>/dev/null \
    || python3 -m pip install --quiet --break-system-packages laspy lazrs laszip
fi
python3 scripts/las_fixtures.py
echo "== [${SECONDS}s] cargo fmt --check"
cargo fmt --all -- --check
echo "== [${SECONDS}s] cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== [${SECONDS}s] tests (GPU tests on the first adapter found; lavapipe here)"
log="$(mktemp)"
if cargo nextest --version >/dev/null 2>&1; then
  # cargo-nextest runs the test binaries side by side (cargo test runs them one after the
  # other); it runs no doctests, so cargo test does those.
  cargo nextest run --workspace --locked --no-fail-fast 2>&1 | tee "$log"
  cargo test --workspace --locked --doc 2>&1 | tee -a "$log"
else
  cargo test --workspace --locked 2>&1 | tee "$log"
fi
echo "== [${SECONDS}s] cargo doc (warnings denied: broken or private intra-doc links fail)"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --workspace --locked -q
echo "== [${SECONDS}s] the core example (the three calls of a Rust app)"
# Built with the whole workspace's features (as the tests were), so nothing is recompiled;
# `cargo run -p pcresample-core` would rebuild wgpu and core with other features (minutes).
cargo build -q --locked --workspace --examples
target/debug/examples/resample
echo "== [${SECONDS}s] deny.toml: licences, sources, wildcards (scripts/deny-check.py, from cargo metadata)"
python3 scripts/deny-check.py
if cargo deny --version >/dev/null 2>&1; then
  echo "== cargo deny (the same rules, by cargo-deny itself)"
  cargo deny --log-level error check bans licenses sources
else
  # CI does not install cargo-deny: building it costs more minutes on two cores than CI's
  # budget leaves, and its advisory database lives on GitHub, which CI machines cannot
  # reach (deny.toml says so). deny-check.py above enforces the licence, source and
  # wildcard rules.
  echo "note: cargo-deny is not installed (cargo install cargo-deny --locked); deny-check.py ran instead"
fi
echo "== [${SECONDS}s] tile jobs on Dask distributed (a LocalCluster of two worker processes) and GNU parallel"
if ! python3 -c "import dask.distributed" 2>/dev/null; then
  python3 -m pip install --quiet dask distributed 2>/dev/null \
    || python3 -m pip install --quiet --break-system-packages dask distributed
fi
# Without the tests' dev-dependencies only core and the two binaries compile again (the
# feature pins in the manifests keep the rest of the tests' build).
cargo build -q --locked --workspace --bins
jobs="$(mktemp -d)"
bin=target/debug/pcresample
"$bin" -q generate city --points 100000 -o "$jobs/city.ply"
"$bin" -q resample "$jobs/city.ply" -o "$jobs/memory.ply" --device cpu --ratio 0.02
python3 scripts/dask_tiles.py "$jobs/city.ply" -o "$jobs/dask.ply" --tile-points 20000 --workers 2 \
  --binary "$bin" -- --ratio 0.02
cmp "$jobs/memory.ply" "$jobs/dask.ply" || { echo "the Dask tile jobs wrote another file than resample"; exit 1; }
"$bin" -q tiles plan "$jobs/city.ply" -o "$jobs/plan.json" --tile-points 20000 --ratio 0.02
"$bin" tiles list "$jobs/plan.json" | parallel --halt now,fail=1 "$bin" -q tiles sigma "$jobs/plan.json" --tile {}
"$bin" tiles list "$jobs/plan.json" | parallel --halt now,fail=1 "$bin" -q tiles run "$jobs/plan.json" --tile {}
"$bin" -q tiles finish "$jobs/plan.json" -o "$jobs/parallel.ply"
cmp "$jobs/memory.ply" "$jobs/parallel.ply" || { echo "the GNU parallel tile jobs wrote another file than resample"; exit 1; }
echo "tile jobs on Dask and on GNU parallel: resample's file, byte for byte: ok"
echo "== [${SECONDS}s] lod: a 1M-point COPC file in memory and out of core, read node by node by laspy (lazrs) and whole by LASzip"
"$bin" -q generate city --points 1000000 -o "$jobs/city1m.ply"
"$bin" -q lod "$jobs/city1m.ply" -o "$jobs/city1m.copc.laz" --device cpu
python3 scripts/copc_check.py "$jobs/city1m.copc.laz" --source "$jobs/city1m.ply"
# The same file built out of core (buckets of 200,000 points), checked the same way.
"$bin" -q lod "$jobs/city1m.ply" -o "$jobs/city1m-tiled.copc.laz" --tile-points 200000
python3 scripts/copc_check.py "$jobs/city1m-tiled.copc.laz" --source "$jobs/city1m.ply"
echo "== [${SECONDS}s] Python bindings: the wheel (maturin), installed, then its pytest suite (against the command line)"
# The README builds with --release; --profile dev reuses the tests' build (seconds, not minutes).
if ! python3 -c "import maturin, pytest, scipy, open3d" 2>/dev/null; then
  python3 -m pip install --quiet maturin pytest scipy open3d 2>/dev/null \
    || python3 -m pip install --quiet --break-system-packages maturin pytest scipy open3d
fi
wheels="$(mktemp -d)"
maturin build --quiet --locked --profile dev -m crates/python/Cargo.toml --out "$wheels" --compatibility linux
python3 -m pip install --quiet --force-reinstall --no-deps "$wheels"/pcresample-*.whl 2>/dev/null \
  || python3 -m pip install --quiet --force-reinstall --no-deps --break-system-packages "$wheels"/pcresample-*.whl
# Run from the tests' folder, so `import pcresample` is the installed wheel.
binpath="$(pwd)/$bin"
if ! (cd crates/python/tests && PCRESAMPLE_BIN="$binpath" python3 -m pytest -q -rs -p no:cacheprovider . 2>&1) \
  | tee -a "$log"; then
  echo "the Python bindings' tests failed"; exit 1
fi
echo "== [${SECONDS}s] viewer under Xvfb (demo city, then a real scan)"
# Each run loads, recomputes scores and samples on lavapipe, draws N frames, saves the last
# and prints the average frame time; the check below decodes the PNG and requires a real
# picture: the expected size, many colours, and the point view not a single colour.
shots="$(mktemp -d)"
# Built with the workspace's features (the tests' build): `-p pcresample-viewer` would
# recompile egui and wgpu with the viewer's own feature set.
cargo build -q --locked --workspace --bins
viewer=target/debug/pcresample-viewer
echo "== [${SECONDS}s] cargo install (the README's install commands, into a temporary root)"
# --debug and the workspace's target folder reuse the binaries' build (the feature pins in the
# manifests give each package the workspace's features); the README's commands build the
# release profile, otherwise the same.
root="$(mktemp -d)"
cargo install -q --locked --debug --path . --root "$root" --target-dir target
cargo install -q --locked --debug --path crates/viewer --root "$root" --target-dir target
"$root/bin/pcresample" --version
"$root/bin/pcresample" completions bash > "$root/pcresample.bash"
grep -q "complete -F" "$root/pcresample.bash" || { echo "no bash completions"; exit 1; }
"$root/bin/pcresample" man > "$root/pcresample.1"
grep -q '^\.TH pcresample' "$root/pcresample.1" || { echo "no manual page"; exit 1; }
"$root/bin/pcresample-viewer" --help >/dev/null
echo "installed pcresample and pcresample-viewer into a temporary root: ok"
xvfb-run -a -s "-screen 0 1280x800x24" timeout 300 "$viewer" --screenshot "$shots/demo.png" --frames 3 --points 100000 \
  | tee "$shots/demo.out"
# lavapipe is a software adapter: by default the viewer renders on it and computes on the CPU
# path (several times faster there); --device gpu computes on it (the zero-copy path).
grep -q "adapter: .*compute on the CPU path (a software adapter" "$shots/demo.out" \
  || { echo "viewer on lavapipe did not choose the CPU path for compute"; exit 1; }
if [ "$shared" = yes ]; then
xvfb-run -a -s "-screen 0 1280x800x24" timeout 300 "$viewer" ../shared/data/bun_zipper.ply \
  --screenshot "$shots/bunny.png" --frames 3 --view side-by-side --color sampled --point-size 3 | tee "$shots/bunny.out"
grep -q "^eval figures: uniform: Chamfer" "$shots/bunny.out" \
  || { echo "the side-by-side view of a real scan printed no eval figures"; exit 1; }
fi
# Side by side (uniform vs graph-based at the same M) on a small demo: it must run too.
xvfb-run -a -s "-screen 0 1280x800x24" timeout 300 "$viewer" --screenshot "$shots/side.png" --frames 2 \
  --points 50000 --view side-by-side --color sampled --point-size 4 --device gpu | tee "$shots/side.out"
grep -q "adapter: .*compute on the same device" "$shots/side.out" \
  || { echo "viewer --device gpu did not compute on its device"; exit 1; }
grep -q "^eval figures: uniform: Chamfer .*; blue-noise (default): Chamfer .*features" "$shots/side.out" \
  || { echo "the side-by-side view printed no eval figures for both sides"; exit 1; }
# A coloured scan in its own colours (the rgb mode reads the file's attributes).
if [ "$shared" = yes ]; then
xvfb-run -a -s "-screen 0 1280x800x24" timeout 300 "$viewer" ../shared/data/milk_color.pcd \
  --screenshot "$shots/milk.png" --frames 3 --view all --color rgb --point-size 3
fi
# A COPC file streamed (lod's 1M-point city from above): nodes chosen by screen-space
# error, decoded on worker threads, uploaded and drawn; the moving run prints its frame time
# against the empty scene's in the same run.
xvfb-run -a -s "-screen 0 1280x800x24" timeout 300 "$viewer" "$jobs/city1m.copc.laz" \
  --screenshot "$shots/stream.png" --frames 5 | tee "$shots/stream.out"
grep -q "points drawn in [1-9][0-9]* nodes" "$shots/stream.out" || { echo "the COPC stream drew no node"; exit 1; }
xvfb-run -a -s "-screen 0 1280x800x24" timeout 300 "$viewer" "$jobs/city1m.copc.laz" \
  --screenshot "$shots/stream-moving.png" --frames 20 --orbit | tee "$shots/stream-moving.out"
grep -q "x the empty scene's .* camera moving" "$shots/stream-moving.out" \
  || { echo "the moving COPC stream printed no frame times"; exit 1; }
# Damaged COPC files: a truncated hierarchy is refused at the start and a damaged node is
# reported (the scripted run fails), each naming the file, without a panic.
python3 - "$jobs/city1m.copc.laz" "$shots" <<'PY'
import struct, sys
d = bytearray(open(sys.argv[1], "rb").read())
open(sys.argv[2] + "/trunc.copc.laz", "wb").write(d[:-100])
at = struct.unpack_from("<I", d, 96)[0] + 5000  # inside the root node's chunk
d[at:at + 4000] = bytes(b ^ 0x5A for b in d[at:at + 4000])
open(sys.argv[2] + "/bad.copc.laz", "wb").write(d)
PY
for f in trunc bad; do
  if xvfb-run -a -s "-screen 0 1280x800x24" timeout 120 "$viewer" "$shots/$f.copc.laz" \
    --screenshot "$shots/$f.png" --frames 2 2> "$shots/$f.err"; then
    echo "the viewer streamed a damaged COPC file ($f) without an error"; exit 1
  fi
  grep -q "$f.copc.laz: " "$shots/$f.err" || { echo "the stream's error does not name the file:"; cat "$shots/$f.err"; exit 1; }
  if grep -q "panicked" "$shots/$f.err"; then echo "the stream panicked on a damaged COPC file:"; cat "$shots/$f.err"; exit 1; fi
done
echo "damaged COPC files: errors naming the file, no panic: ok"
# A broken file: the error is shown (and printed) and the run fails, without a crash.
printf 'ply\nformat ascii 1.0\n' > "$shots/broken.ply"
if xvfb-run -a -s "-screen 0 1280x800x24" timeout 120 "$viewer" "$shots/broken.ply" \
  --screenshot "$shots/broken.png" 2> "$shots/broken.err"; then
  echo "viewer accepted a broken file"; exit 1
fi
grep -q "broken.ply" "$shots/broken.err" || { echo "viewer error does not name the file:"; cat "$shots/broken.err"; exit 1; }
[ -s "$shots/broken.png" ] || { echo "viewer died on a broken file instead of showing the error"; exit 1; }
echo "broken file: error shown, viewer kept running: ok"
pngs=("$shots/demo.png" "$shots/side.png" "$shots/stream.png")
[ "$shared" = yes ] && pngs+=("$shots/bunny.png" "$shots/milk.png")
python3 - "${pngs[@]}" <<'PY'
import sys, zlib, struct
def decode(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    w, h, depth, ctype = struct.unpack(">IIBB", data[16:26])
    assert (depth, ctype) == (8, 2), f"{path}: expected 8-bit RGB"
    at, idat = 8, b""
    while at < len(data):
        n, kind = struct.unpack(">I4s", data[at:at + 8])
        if kind == b"IDAT":
            idat += data[at + 8:at + 8 + n]
        at += 12 + n
    raw, stride, prev, rows = zlib.decompress(idat), w * 3, bytearray(w * 3), []
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - 3] if i >= 3 else 0
            b, c = prev[i], (prev[i - 3] if i >= 3 else 0)
            if f == 1: line[i] = (line[i] + a) & 255
            elif f == 2: line[i] = (line[i] + b) & 255
            elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c; pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line)); prev = line
    return w, h, rows
for path in sys.argv[1:]:
    w, h, rows = decode(path)
    assert (w, h) == (1280, 800), f"{path}: unexpected size {w}x{h}"
    # The point view: right of the 300-pixel side panel.
    view = [r[x * 3:x * 3 + 3] for r in rows[::4] for x in range(320, w, 4)]
    bg = max(set(view), key=view.count)
    covered = sum(p != bg for p in view) / len(view)
    colours = len(set(view))
    assert covered > 0.02 and colours > 50, f"{path}: trivial point view ({covered:.1%} off the background, {colours} colours)"
    print(f"{path}: {w}x{h}, point view {covered:.1%} covered, {colours} colours: ok")
PY
echo "== [${SECONDS}s] demo (the README's run command)"
cargo run -q --locked -- demo --points 50000
# One closing line with the totals of every test binary above (cargo test's "test result:"
# lines, nextest's "Summary" line) and of pytest's closing line.
awk '/^test result:/ { p += $4; f += $6 }
     /^ *Summary \[/ { for (i = 1; i <= NF; i++) { if ($(i) ~ /^passed/) p += $(i - 1); if ($(i) ~ /^failed/) f += $(i - 1) } }
     /^[0-9]+ (passed|failed).* in [0-9.]+s/ { for (i = 1; i <= NF; i++) { if ($(i) ~ /^passed/) p += $(i - 1); if ($(i) ~ /^failed/) f += $(i - 1) } }
     END { printf "tests: %d passed, %d failed\n", p, f; exit (f > 0) }' "$log"
