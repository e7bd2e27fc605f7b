#!/usr/bin/env bash
# Install the peer libraries timed by scripts/peers_knn.py and peers_matvec.py, and Open3D
# for scripts/peers_eval.py.
# Idempotent; meant for a fresh Debian 12 machine, run as root.
#   bash scripts/install-peers.sh
# Env: PYTHON (default python3).
set -euo pipefail

PY="${PYTHON:-python3}"
say() { echo "+ $*" >&2; }

# open3d's CPU wheel links libusb-1.0 and fails to import without it.
if ! dpkg -s libusb-1.0-0 >/dev/null 2>&1; then
    say "apt-get update && apt-get install -y libusb-1.0-0"
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y libusb-1.0-0
else
    say "libusb-1.0-0 already installed"
fi

say "$PY -m pip install numpy scipy pykdtree"
"$PY" -m pip install numpy scipy pykdtree

# Prefer open3d 0.20; fall back to the newest release with a wheel for this Python.
say "$PY -m pip install 'open3d==0.20.*'"
if ! "$PY" -m pip install 'open3d==0.20.*'; then
    say "open3d 0.20 unavailable for this Python; installing newest open3d"
    "$PY" -m pip install open3d
fi

say "installed versions:"
"$PY" - <<'EOF'
import importlib
for m in ("numpy", "scipy", "pykdtree", "open3d"):
    try:
        mod = importlib.import_module(m)
        v = getattr(mod, "__version__", None)
        if v is None:
            from importlib.metadata import version
            v = version(m)
        print(f"  {m} {v}")
    except Exception as e:  # report, keep going
        print(f"  {m} FAILED: {type(e).__name__}: {e}")
EOF
