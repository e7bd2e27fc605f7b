#!/usr/bin/env python3
"""Time peer libraries building an exact k-NN graph on a point cloud.

Usage:
    python3 scripts/peers_knn.py FILE.f32 [--k 10] [--repeat 3]
                                 [--peers pykdtree,scipy,open3d]

FILE is raw little-endian float32, N x 3 (x y z per point, no header).
For each peer, times building the index and querying the k nearest OTHER
points of every point (query k+1, drop self), best of --repeat runs.
Install the peers with scripts/install-peers.sh.

Prints one JSON object on stdout:
    {"n", "k", "peers": {NAME: {...} | {"skipped": REASON}}, "machine"}
Per peer: total_s (best build+query), build_s / query_s (best of each),
points_per_s (n / total_s), version, dtype used, and agreement: the fraction
of the first 1000 rows whose neighbour set equals the reference peer's
(pykdtree, else scipy); ties at equal distance may legitimately differ.
machine.loadavg_* flags runs disturbed by other work on the host.
"""
import argparse
import json
import os
import sys
import time
from importlib.metadata import version as dist_version

import numpy as np

CHECK_ROWS = 1000


def peer_pykdtree(pts, k):
    from pykdtree.kdtree import KDTree

    def build():
        return KDTree(pts)

    def query(tree):
        return tree.query(pts, k=k + 1)[1]

    return dist_version("pykdtree"), "float32", build, query


def peer_scipy(pts, k):
    import scipy
    from scipy.spatial import cKDTree

    def build():
        return cKDTree(pts)

    def query(tree):
        return tree.query(pts, k=k + 1, workers=-1)[1]

    # cKDTree converts the input to float64 internally.
    return scipy.__version__, "float64 (internal)", build, query


def peer_open3d(pts, k):
    import open3d as o3d

    t = o3d.core.Tensor.from_numpy(pts)  # zero-copy, CPU:0, Float32

    def build():
        nns = o3d.core.nns.NearestNeighborSearch(t)
        if not nns.knn_index():
            raise RuntimeError("knn_index() failed")
        return nns

    def query(nns):
        return nns.knn_search(t, k + 1)[0].numpy()

    return o3d.__version__, "float32", build, query


PEERS = {"pykdtree": peer_pykdtree, "scipy": peer_scipy, "open3d": peer_open3d}


def drop_self(idx):
    """Remove each row's own index (or, if absent because of duplicates, the
    farthest column) from a (n, k+1) neighbour array -> (n, k)."""
    idx = np.asarray(idx).astype(np.int64, copy=False)
    mask = idx == np.arange(idx.shape[0])[:, None]
    mask[~mask.any(axis=1), -1] = True
    return idx[~mask].reshape(idx.shape[0], idx.shape[1] - 1)


def time_peer(pts, k, repeat, make):
    ver, dtype, build, query = make(pts, k)
    builds, queries, totals, idx = [], [], [], None
    for _ in range(repeat):
        idx = None  # free the previous result before timing again
        t0 = time.perf_counter()
        index = build()
        t1 = time.perf_counter()
        idx = query(index)
        t2 = time.perf_counter()
        del index
        builds.append(t1 - t0)
        queries.append(t2 - t1)
        totals.append(t2 - t0)
    best = min(totals)
    res = {
        "version": ver,
        "dtype": dtype,
        "total_s": round(best, 4),
        "build_s": round(min(builds), 4),
        "query_s": round(min(queries), 4),
        "points_per_s": round(len(pts) / best),
        "all_total_s": [round(t, 4) for t in totals],
    }
    return res, drop_self(idx[:CHECK_ROWS])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file")
    ap.add_argument("--k", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--peers", default="pykdtree,scipy,open3d")
    a = ap.parse_args()

    pts = np.ascontiguousarray(np.fromfile(a.file, dtype="<f4").reshape(-1, 3))
    pts = pts.astype(np.float32, copy=False)  # native byte order
    machine = {"cores": os.cpu_count(), "loadavg_1m_before": round(os.getloadavg()[0], 2)}
    out = {"n": len(pts), "k": a.k, "peers": {}, "machine": machine}
    rows = {}
    for name in [p.strip() for p in a.peers.split(",") if p.strip()]:
        if name not in PEERS:
            out["peers"][name] = {"skipped": "unknown peer"}
            continue
        try:
            out["peers"][name], rows[name] = time_peer(pts, a.k, a.repeat, PEERS[name])
        except Exception as e:  # import failure or runtime error: note it, go on
            out["peers"][name] = {"skipped": f"{type(e).__name__}: {e}"}
        print(f"{name}: {out['peers'][name]}", file=sys.stderr)

    ref = next((r for r in ("pykdtree", "scipy") if r in rows), None)
    for name, r in rows.items():
        if ref is None:
            break
        same = np.all(np.sort(r, axis=1) == np.sort(rows[ref], axis=1), axis=1)
        out["peers"][name]["agreement"] = {
            "reference": ref, "rows": len(same), "identical_frac": float(same.mean())}
    machine["loadavg_1m_after"] = round(os.getloadavg()[0], 2)  # >0.5 before: busy host
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
