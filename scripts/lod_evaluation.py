#!/usr/bin/env python3
"""Measures the coarse levels of `pcresample lod` against the usual COPC (random points per
node) and writes the result into EVALUATION.md, between the `lod` markers.

Usage: scripts/lod_evaluation.py [--bin target/release/pcresample] [--data ../shared/data]
                                 [--out EVALUATION.md] [--node-points 4096] [--seed 1]
                                 [--city 1000000] [--work-dir target/lod-evaluation] [--reuse]

For every scan with more points than one node holds (and a generated city): `lod` twice,
once by default (blue-noise nodes over the covariance scores) and once with
`--sampler uniform`, the same octree filled with random points. The points of levels 0,
0-1 and 0-2 of each file are read back by laspy (the files users get), and `pcresample
eval --extra` measures them against the whole scan: Chamfer and Hausdorff-95 in units of
the median spacing h, the share of features kept (against the 10% a random subset keeps),
the normal deviation.
"""

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys

import laspy
import numpy as np

POINT_FILES = (".las", ".laz", ".ply", ".pcd", ".xyz", ".csv", ".txt", ".f32")
BEGIN, END = "<!-- lod: begin -->", "<!-- lod: end -->"
LEVELS = 3


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {r.stderr.strip()}")
    return r.stdout


def write_ply(path, xyz):
    with open(path, "wb") as f:
        f.write(
            f"ply\nformat binary_little_endian 1.0\nelement vertex {len(xyz)}\n"
            "property double x\nproperty double y\nproperty double z\nend_header\n".encode()
        )
        f.write(np.ascontiguousarray(xyz, dtype="<f8").tobytes())


def levels(copc, stem):
    """PLY files of the points of levels 0..d for d < LEVELS (as far as the file goes)."""
    out = []
    with laspy.CopcReader.open(copc) as r:
        for d in range(LEVELS):
            p = r.query(level=range(0, d + 1))
            if out and len(p) == out[-1][1]:
                break
            path = f"{stem}-{d}.ply"
            write_ply(path, np.stack([p.x, p.y, p.z], axis=1))
            out.append((path, len(p)))
    return out


def evaluate(args, scan, name):
    work = os.path.join(args.work_dir, name)
    os.makedirs(work, exist_ok=True)
    kept = os.path.join(work, "result.json")
    if args.reuse and os.path.exists(kept):
        with open(kept) as f:
            return json.load(f)
    files = {}
    for kind, extra in (("ours", []), ("random", ["--sampler", "uniform"])):
        copc = os.path.join(work, f"{kind}.copc.laz")
        run([args.bin, "-q", "lod", scan, "-o", copc, "--node-points", str(args.node_points),
             "--seed", str(args.seed), "--device", "cpu"] + extra)
        files[kind] = levels(copc, os.path.join(work, kind))
    depth = min(len(files["ours"]), len(files["random"]))
    cmd = [args.bin, "-q", "eval", scan, "--methods", "uniform", "--trials", "1", "--json",
           "--seed", str(args.seed)]
    for kind in files:
        for d in range(depth):
            cmd += ["--extra", f"{kind}-{d}={files[kind][d][0]}"]
    d = json.loads(run(cmd))
    rows = {r["method"]: r for r in d["methods"]}
    result = {"points": d["points"], "levels": [(rows[f"ours-{k}"], rows[f"random-{k}"]) for k in range(depth)]}
    with open(kept, "w") as f:
        json.dump(result, f)
    return result


def row(name, k, ours, rnd):
    def pair(key, fmt):
        return f"{format(ours[key], fmt)} / {format(rnd[key], fmt)}"

    return (f"| {name} | 0–{k} | {ours['kept']:,} / {rnd['kept']:,} | {pair('chamfer_h', '.2f')} | "
            f"{pair('hausdorff95_h', '.2f')} | {pair('feature_ratio', '.2f')}× | "
            f"{pair('normal_deviation_deg', '.1f')} |")


def section(args, results, skipped):
    date = datetime.date.today().isoformat()
    wins = {"chamfer_h": 0, "hausdorff95_h": 0, "feature_ratio": 0}
    cells = 0
    lines = []
    whole = []
    for name, r in results:
        for k, (ours, rnd) in enumerate(r["levels"]):
            if ours["kept"] == r["points"] and rnd["kept"] == r["points"]:
                whole.append(f"{name} (0–{k})")
                continue
            cells += 1
            wins["chamfer_h"] += ours["chamfer_h"] <= rnd["chamfer_h"]
            wins["hausdorff95_h"] += ours["hausdorff95_h"] <= rnd["hausdorff95_h"]
            wins["feature_ratio"] += ours["feature_ratio"] >= rnd["feature_ratio"]
            lines.append(row(name if k == 0 else "", k, ours, rnd))
    head = [
        BEGIN,
        "## Level of detail (COPC): coarse levels against random ones",
        "",
        f"`pcresample lod` fills every octree node with the default sampler over the default scores; the usual "
        f"COPC fills it with random points (here the same octree with `--sampler uniform`). For each scan with "
        f"more than {args.node_points:,} points (one node), the points of the root, of levels 0–1 and of levels "
        f"0–2 are read back from the files by laspy and measured by `pcresample eval --extra` against the whole "
        f"scan. Each cell is ours / random; Chamfer and Hausdorff-95 (H95) in units of the median spacing h "
        f"(lower is better), features as the share of the top 10% by surface variation against 10% "
        f"(higher is better), normal deviation in degrees. {date}, commit {commit()}, {machine()}. Written by",
        "",
        "```",
        f"python3 scripts/lod_evaluation.py --bin {args.bin} --data {args.data} --node-points {args.node_points} "
        f"--seed {args.seed} --city {args.city}",
        "```",
        "",
        f"Over the {cells} (scan, level) cells, ours is at least as close in Chamfer on {wins['chamfer_h']}, in "
        f"H95 on {wins['hausdorff95_h']}, and keeps at least as many features on {wins['feature_ratio']}.",
        "",
        "| scan | levels | points | Chamfer h | H95 h | features | normals ° |",
        "|---|---|---|---|---|---|---|",
    ]
    tail = [""]
    if whole:
        tail += [f"Levels that hold the whole scan (equal by construction, not counted): {', '.join(whole)}.", ""]
    if skipped:
        tail += [f"One node holds the whole scan (nothing to compare): {', '.join(skipped)}.", ""]
    return "\n".join(head + lines + tail + [END])


def commit():
    try:
        return run(["git", "rev-parse", "--short", "HEAD"]).strip()
    except (RuntimeError, FileNotFoundError):
        return "unknown"


def machine():
    return f"{platform.machine()}, {os.cpu_count()} cores"


def insert(path, block):
    text = open(path).read() if os.path.exists(path) else "# Evaluation on the real scans\n"
    if BEGIN in text and END in text:
        a, rest = text.split(BEGIN, 1)
        text = a + block + rest.split(END, 1)[1]
    elif "## Every method, per scan" in text:
        a, b = text.split("## Every method, per scan", 1)
        text = a + block + "\n\n## Every method, per scan" + b
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    with open(path, "w") as f:
        f.write(text)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bin", default="target/release/pcresample")
    p.add_argument("--data", default="../shared/data")
    p.add_argument("--out", default="EVALUATION.md")
    p.add_argument("--node-points", type=int, default=4096)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--city", type=int, default=1_000_000, help="also a generated city of this many points (0: none)")
    p.add_argument("--work-dir", default="target/lod-evaluation")
    p.add_argument("--reuse", action="store_true", help="render from the results already in --work-dir")
    args = p.parse_args()

    scans = [(f, os.path.join(args.data, f)) for f in sorted(os.listdir(args.data)) if f.lower().endswith(POINT_FILES)]
    if args.city:
        os.makedirs(args.work_dir, exist_ok=True)
        city = os.path.join(args.work_dir, f"city-{args.city}.ply")
        if not os.path.exists(city):
            run([args.bin, "-q", "generate", "city", "--points", str(args.city), "-o", city])
        scans.append((f"generated city ({args.city:,})", city))
    results, skipped = [], []
    for k, (name, path) in enumerate(scans, 1):
        n = json.loads(run([args.bin, "-q", "info", path, "--json"]))["points"]
        if n <= args.node_points:
            skipped.append(name)
            continue
        print(f"[{k}/{len(scans)}] {name} ({n:,} points) ...", file=sys.stderr, flush=True)
        results.append((name, evaluate(args, path, name.replace(" ", "-"))))
    insert(args.out, section(args, results, skipped))
    print(f"wrote the level-of-detail section of {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
