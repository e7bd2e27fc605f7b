#!/usr/bin/env python3
"""What the Python bindings add to the core's time, and how they compare with a numpy/scipy
pipeline of the same job, on one generated city (default 1M points), in one run.

  1. `pcresample.resample(xyz)` (the default job: covariance on kNN k = 30, 5% stratified,
     CPU path) against `pcresample bench --stage job` on the same file: the same core job
     timed inside the command line (the best of --repeat runs in one process, as the
     bindings' best of --repeat calls in this one). The pair runs twice, alternating.
  2. The high-pass job (kNN k = 10, sigma the mean edge length, ‖x_i − Σ_j A_ij x_j‖²,
     5% drawn without replacement in proportion to the score) through the bindings and
     through scipy's cKDTree plus numpy (workers=-1: every core).

Usage: scripts/bench-python.py [--points N] [--repeat R] [--binary target/release/pcresample]
Needs the wheel installed (README, "Python") and scipy.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def reference_high_pass(xyz, m, seed):
    """The high-pass job in numpy and scipy."""
    from scipy.spatial import cKDTree

    tree = cKDTree(xyz)
    d, j = tree.query(xyz, k=11, workers=-1)
    d, j = d[:, 1:], j[:, 1:]
    sigma = d.mean()
    w = np.exp(-(d**2) / sigma**2)
    deg = w.sum(1, keepdims=True)
    mean = np.einsum("nk,nkd->nd", w / np.where(deg > 0, deg, 1), xyz[j])
    score = ((xyz - mean) ** 2).sum(1)
    p = score / score.sum()
    rng = np.random.default_rng(seed)
    return rng.choice(len(xyz), size=m, replace=False, p=p)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--binary", default="target/release/pcresample")
    args = ap.parse_args()
    import pcresample

    with tempfile.TemporaryDirectory() as tmp:
        city = os.path.join(tmp, "city.ply")
        subprocess.run([args.binary, "-q", "generate", "city", "--points", str(args.points), "-o", city], check=True)
        xyz = pcresample.read(city)["xyz"]
        pcresample.resample(xyz, device="cpu")  # opens the engine, warms the caches
        py, cli = [], []
        for _ in range(2):
            py.append(best(lambda: pcresample.resample(xyz, device="cpu"), args.repeat))
            out = subprocess.run(
                [args.binary, "-q", "bench", "--stage", "job", city, "--paths", "cpu", "--repeat", str(args.repeat), "--json"],
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            cli.append(json.loads(out)["results"][0]["cpu_seconds"])
        job = {"filter": "high-pass", "graph": "knn:10", "sampler": "distinct", "ratio": 0.05}
        m = round(len(xyz) * 0.05)
        ours = best(lambda: pcresample.resample(xyz, device="cpu", **job), args.repeat)
        theirs = best(lambda: reference_high_pass(xyz, m, 1), max(1, args.repeat // 2))
    print(f"points: {len(xyz):,}; python {sys.version.split()[0]}; numpy {np.__version__}; cores {os.cpu_count()}")
    print(f"default job: bindings {min(py):.3f} s, core inside the CLI (bench --stage job) {min(cli):.3f} s, "
          f"ratio {min(py) / min(cli):.3f}")
    print(f"high-pass job: bindings {ours:.3f} s, scipy cKDTree + numpy {theirs:.3f} s, "
          f"ratio {ours / theirs:.3f} (bindings / reference)")


if __name__ == "__main__":
    main()
