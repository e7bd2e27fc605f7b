#!/usr/bin/env python3
"""Open3D's samplers as rows of `pcresample eval`, on the same scan and the same M.

Usage:
    python3 scripts/peers_eval.py [INPUT] [--ratio 0.05] [--pcresample PATH]
                                  [--trials 5] [--seed 1] [--json] [--keep DIR]

INPUT defaults to ../shared/data/bun_zipper.ply (relative to the repository).
M = round(N x ratio) with N the finite points pcresample reads (`pcresample info`),
the M every built-in method of `pcresample eval` is asked for. Then, with Open3D:

  open3d-voxel  PointCloud.voxel_down_sample(size): the centroid of each occupied voxel
                (not points of the scan). The size is bisected (geometric midpoints)
                until the count is within 1% of M; the seconds are the whole bisection's,
                as pcresample's own voxel row counts its bisection.
  open3d-fps    PointCloud.farthest_point_down_sample(M) (starts at point 0); original
                points. Its seconds are the one call.

Both samples are written as binary PLY (double x y z) into a temporary folder (--keep DIR
to keep them there instead), then `pcresample eval INPUT --ratio R --extra
open3d-voxel=FILE@SECONDS --extra open3d-fps=FILE@SECONDS` prints its table (or its JSON
with --json), every built-in method included. Open3D runs in this process, pcresample
after it: their timings are of the same machine, one after the other.
Install Open3D with scripts/install-peers.sh.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def fail(msg):
    print(f"peers_eval.py: {msg}", file=sys.stderr)
    sys.exit(1)


def pcresample_points(exe, path):
    """The finite points pcresample reads from `path`."""
    out = subprocess.run([exe, "-q", "info", str(path), "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        fail(f"{exe} info {path} failed: {out.stderr.strip()}")
    return json.loads(out.stdout)["points"]


def voxel_bisected(pcd, m, tolerance=0.01, max_steps=60):
    """The voxel size whose centroid count is nearest M (within `tolerance` of M when the
    bisection reaches it), its sample, the steps, and the bisection's seconds."""
    lo_box, hi_box = pcd.get_min_bound(), pcd.get_max_bound()
    diag = float(math.dist(lo_box, hi_box))
    if diag == 0.0:
        fail("the scan's points all coincide: no voxel size to bisect")
    t = time.perf_counter()
    # The count falls as the size grows: `lo` keeps >= M voxels, `hi` fewer.
    lo, hi = diag * 1e-6, diag
    best = None
    for step in range(1, max_steps + 1):
        size = math.sqrt(lo * hi)
        sample = pcd.voxel_down_sample(size)
        n = len(sample.points)
        if best is None or abs(n - m) < abs(len(best[1].points) - m):
            best = (size, sample)
        if abs(n - m) <= tolerance * m:
            break
        if n > m:
            lo = size
        else:
            hi = size
    seconds = time.perf_counter() - t
    return best[0], best[1], step, seconds


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("input", nargs="?", default=str(REPO / "../shared/data/bun_zipper.ply"))
    ap.add_argument("--ratio", type=float, default=0.05)
    ap.add_argument("--pcresample", default=str(REPO / "target/release/pcresample"),
                    help="the binary (default target/release/pcresample)")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="print eval's JSON instead of its table")
    ap.add_argument("--keep", help="write the samples into DIR and keep them")
    args = ap.parse_args()

    try:
        import open3d as o3d
    except ImportError as e:
        fail(f"{e}: run `bash scripts/install-peers.sh` first")
    path = Path(args.input)
    if not path.is_file():
        fail(f"{path}: no such file")
    if not os.access(args.pcresample, os.X_OK):
        fail(f"{args.pcresample}: not an executable (build it, or pass --pcresample PATH)")
    if not 0.0 < args.ratio <= 1.0:
        fail(f"--ratio {args.ratio}: must be in (0, 1]")

    n = pcresample_points(args.pcresample, path)
    m = max(1, math.floor(n * args.ratio + 0.5))  # Rust's f64::round: half away from zero
    pcd = o3d.io.read_point_cloud(str(path), remove_nan_points=True, remove_infinite_points=True)
    if len(pcd.points) != n:
        fail(f"{path}: Open3D reads {len(pcd.points)} finite points, pcresample {n}: not the same cloud")
    # Coordinates only: the samples carry no colours or normals into the files.
    pcd = o3d.geometry.PointCloud(pcd.points)

    size, voxel, steps, voxel_s = voxel_bisected(pcd, m)
    t = time.perf_counter()
    pcd.voxel_down_sample(size)
    voxel_once_s = time.perf_counter() - t
    t = time.perf_counter()
    fps = pcd.farthest_point_down_sample(m)
    fps_s = time.perf_counter() - t

    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="peers-eval-"))
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, sample in (("open3d-voxel", voxel), ("open3d-fps", fps)):
        files[name] = folder / f"{path.stem}_{name}.ply"
        if not o3d.io.write_point_cloud(str(files[name]), sample, write_ascii=False):
            fail(f"{files[name]}: Open3D could not write it")

    print(
        f"Open3D {o3d.__version__} on {path.name}: N = {n}, M = {m} (ratio {args.ratio}); "
        f"voxel size {size:.6g} -> {len(voxel.points)} centroids after {steps} bisection steps "
        f"({voxel_s:.3f} s; one call {voxel_once_s:.3f} s); fps {len(fps.points)} points in {fps_s:.3f} s",
        file=sys.stderr if args.json else sys.stdout,
        flush=True,
    )
    cmd = [
        args.pcresample, "-q", "eval", str(path), f"--ratio={args.ratio}",
        f"--trials={args.trials}", f"--seed={args.seed}",
        f"--extra=open3d-voxel={files['open3d-voxel']}@{voxel_s:.6f}",
        f"--extra=open3d-fps={files['open3d-fps']}@{fps_s:.6f}",
    ] + (["--json"] if args.json else [])
    code = subprocess.run(cmd).returncode
    if not args.keep:
        for f in files.values():
            f.unlink(missing_ok=True)
        folder.rmdir()
    sys.exit(code)


if __name__ == "__main__":
    main()
