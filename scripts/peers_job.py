#!/usr/bin/env python3
"""The whole resample job against Open3D's voxel downsampling, process against process.

For each input file: `pcresample -q resample FILE -o OUT --ratio R` (default options) and a
fresh Python process that reads the file with Open3D, runs `voxel_down_sample` with a voxel
size found beforehand (untimed) to keep about the same share, and writes the result. The two
alternate, best wall time of --repeat runs each; then one more run of each under
/usr/bin/time for its peak RSS. Prints one JSON object: per file, both walls, RSS, bytes per
point and the ratio.

Usage: scripts/peers_job.py FILE.ply [FILE.ply ...] [--ratio 0.05] [--repeat 3]
       [--pcresample target/release/pcresample] [--args "--device cpu"]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

O3D_JOB = """
import sys, open3d as o3d
pcd = o3d.io.read_point_cloud(sys.argv[1])
down = pcd.voxel_down_sample(float(sys.argv[2]))
o3d.io.write_point_cloud(sys.argv[3], down)
print(len(pcd.points), len(down.points))
"""


def run(cmd):
    """Wall seconds of one child process."""
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return time.perf_counter() - t


def voxel_for_ratio(path, ratio):
    """A voxel size that keeps about `ratio` of the points (bisection on the log scale)."""
    import numpy as np
    import open3d as o3d

    pcd = o3d.io.read_point_cloud(path)
    n = len(pcd.points)
    lo_pt, hi_pt = pcd.get_min_bound(), pcd.get_max_bound()
    lo, hi = 1e-6 * float(np.max(hi_pt - lo_pt)), float(np.max(hi_pt - lo_pt))
    target = ratio * n
    for _ in range(40):
        mid = (lo * hi) ** 0.5
        m = len(pcd.voxel_down_sample(mid).points)
        if m > target:
            lo = mid
        else:
            hi = mid
        if abs(m - target) <= 0.01 * target:
            break
    return mid, m, n


def rss_of(cmd):
    """Peak RSS of one child, measured alone through /usr/bin/time when present."""
    if os.path.exists("/usr/bin/time"):
        out = subprocess.run(["/usr/bin/time", "-f", "%M"] + cmd, check=True, capture_output=True, text=True)
        return int(out.stderr.strip().splitlines()[-1]) * 1024
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--ratio", type=float, default=0.05)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pcresample", default="target/release/pcresample")
    ap.add_argument("--args", default="", help="extra pcresample resample arguments")
    a = ap.parse_args()
    try:
        import open3d as o3d
    except Exception as e:  # noqa: BLE001 - any import failure skips the peer
        print(json.dumps({"skipped": f"open3d does not import: {e}"}))
        return 0
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in a.files:
            voxel, m_o3d, n = voxel_for_ratio(path, a.ratio)
            ours = [a.pcresample, "-q", "resample", path, "-o", os.path.join(tmp, "ours.ply"),
                    "--ratio", str(a.ratio)] + a.args.split()
            peer = [sys.executable, "-c", O3D_JOB, path, repr(voxel), os.path.join(tmp, "o3d.ply")]
            walls_ours, walls_peer = [], []
            for _ in range(a.repeat):
                walls_ours.append(run(ours))
                walls_peer.append(run(peer))
            t_ours, t_peer = min(walls_ours), min(walls_peer)
            rss_ours, rss_peer = rss_of(ours), rss_of(peer)
            rows.append({
                "file": path,
                "points": n,
                "pcresample_seconds": t_ours,
                "open3d_voxel_seconds": t_peer,
                "ratio": t_ours / t_peer,
                "pcresample_rss_bytes": rss_ours,
                "pcresample_bytes_per_point": rss_ours / n if rss_ours else None,
                "open3d_rss_bytes": rss_peer,
                "open3d_points_kept": m_o3d,
                "voxel": voxel,
            })
            print(f"{path}: {n} points, pcresample {t_ours:.2f} s, Open3D voxel {t_peer:.2f} s, "
                  f"ratio {t_ours / t_peer:.2f}", file=sys.stderr)
    print(json.dumps({"open3d": o3d.__version__, "ratio": a.ratio, "repeat": a.repeat,
                      "args": a.args, "results": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
