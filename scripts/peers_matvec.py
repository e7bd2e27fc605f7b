#!/usr/bin/env python3
"""Time scipy's sparse matrix times the coordinates, D^-1 W X, on a point cloud.

Usage:
    python3 scripts/peers_matvec.py FILE.f32 [--k 10] [--repeat 3]

FILE is raw little-endian float32, N x 3. Builds (untimed) the same graph pcresample's
default builds: the k nearest OTHER points (scipy cKDTree), weights exp(-d^2 / sigma^2)
with sigma the mean edge length, the transition matrix D^-1 W as a float32 CSR matrix.
Then times A @ X for the N x 3 coordinates (float32), best of --repeat runs.

Prints one JSON object: n, k, nnz, scipy and numpy versions, matvec_s (best), threads
note (scipy's sparse product is single-threaded).
"""
import argparse
import json
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--k", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    import scipy
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    pts = np.fromfile(a.file, dtype="<f4").reshape(-1, 3)
    n = len(pts)
    dist, idx = cKDTree(pts).query(pts, k=a.k + 1)
    dist, idx = dist[:, 1:], idx[:, 1:]
    sigma = float(np.mean(dist))
    w = np.exp(-(dist.astype(np.float64) ** 2) / sigma**2)
    w /= w.sum(axis=1, keepdims=True)
    rows = np.repeat(np.arange(n), a.k)
    mat = sp.csr_matrix((w.ravel().astype(np.float32), (rows, idx.ravel())), shape=(n, n))
    x = np.ascontiguousarray(pts, dtype=np.float32)
    best = float("inf")
    for _ in range(max(1, a.repeat)):
        t = time.perf_counter()
        y = mat @ x
        best = min(best, time.perf_counter() - t)
    assert y.shape == (n, 3)
    print(json.dumps({
        "n": n, "k": a.k, "nnz": int(mat.nnz), "matvec_s": best,
        "scipy": scipy.__version__, "numpy": np.__version__,
        "note": "scipy.sparse csr @ dense (N x 3), float32, single-threaded",
    }))


if __name__ == "__main__":
    main()
