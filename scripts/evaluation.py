#!/usr/bin/env python3
"""Runs `pcresample eval` on every scan of a data folder and writes EVALUATION.md.

Usage: scripts/evaluation.py [--bin target/release/pcresample] [--data ../shared/data]
                             [--out EVALUATION.md] [--json-dir DIR] [--seed 1] [--trials 5]
                             [--ratio 0.05] [--reuse]

Each scan is evaluated once (all methods, the command's defaults), its JSON kept in
--json-dir; --reuse renders from the JSON already there. The goal checked is issue 13's:
the default's Chamfer and Hausdorff-95 no worse than the uniform sample's, and its feature
share at least twice the 10% a uniform sample keeps in expectation.
"""

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time

POINT_FILES = (".las", ".laz", ".ply", ".pcd", ".xyz", ".csv", ".txt", ".f32")


SLOW = ("fps", "poisson")
LOD_BEGIN, LOD_END = "<!-- lod: begin -->", "<!-- lod: end -->"


def methods_for(args, points):
    """Every method, less FPS and Poisson-disk above --slow-above points (O(N M) each)."""
    r = subprocess.run([args.bin, "eval", "--help"], capture_output=True, text=True)
    line = next((l for l in r.stdout.splitlines() if "[default: uniform" in l), "")
    every = line.split("[default:", 1)[1].rstrip("]").split() if line else []
    if points <= args.slow_above or not every:
        return None
    return [m for m in every if m not in SLOW]


def points_of(args, scan):
    r = subprocess.run([args.bin, "-q", "info", scan, "--json"], capture_output=True, text=True)
    try:
        return int(json.loads(r.stdout)["points"])
    except (ValueError, KeyError, TypeError):
        return 0


def run_eval(args, scan, out):
    cmd = [args.bin, "-q", "eval", scan, "--json", "--seed", str(args.seed),
           "--trials", str(args.trials), "--ratio", str(args.ratio)]
    methods = methods_for(args, points_of(args, scan))
    if methods:
        cmd += ["--methods", ",".join(methods)]
    t = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.time() - t
    if r.returncode != 0:
        return {"error": r.stderr.strip() or f"exit {r.returncode}", "command": " ".join(cmd)}
    d = json.loads(r.stdout)
    d["wall_seconds"] = seconds
    with open(out, "w") as f:
        json.dump(d, f, indent=1)
    return d


def machine():
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def commit():
    r = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    return r.stdout.strip() or "unknown"


def rows_by_method(d):
    return {m["method"]: m for m in d["methods"]}


def goal(d, method="default"):
    """(chamfer ok, h95 ok, features ok, moonshot ok) of `method` against uniform/voxel."""
    r = rows_by_method(d)
    u, dflt, vox = r["uniform"], r[method], r.get("voxel")
    c = dflt["chamfer_h"] <= u["chamfer_h"]
    h = dflt["hausdorff95_h"] <= u["hausdorff95_h"]
    f = dflt["feature_ratio"] >= 2.0
    moon = dflt["feature_ratio"] >= 2.5 and vox is not None and dflt["hausdorff95_h"] <= 1.2 * vox["hausdorff95_h"]
    return c, h, f, moon


def mark(ok):
    return "yes" if ok else "**no**"


def summary_table(results):
    lines = [
        "| scan | N | M | uniform Chamfer / H95 | default Chamfer / H95 | voxel H95 | default features (× 10%) | stratified features (× 10%) | graph-auto features (× 10%), goal | Chamfer ≤ uniform | H95 ≤ uniform | features ≥ 2× | moonshot |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, d in results:
        if "error" in d:
            lines.append(f"| {name} | | | eval failed: {d['error']} | | | | | | | | | |")
            continue
        r = rows_by_method(d)
        u, dflt, vox, dist = r["uniform"], r["default"], r["voxel"], r.get("stratified")
        c, h, f, moon = goal(d)
        dist_f = f"{dist['feature_ratio']:.2f}" if dist else "-"
        auto = r.get("graph-auto")
        auto_f = f"{auto['feature_ratio']:.2f}, {mark(all(goal(d, 'graph-auto')[:3]))}" if auto else "-"
        lines.append(
            f"| {name} | {d['points']:,} | {d['target']:,} | {u['chamfer_h']:.3f} / {u['hausdorff95_h']:.2f} | "
            f"{dflt['chamfer_h']:.3f} / {dflt['hausdorff95_h']:.2f} | {vox['hausdorff95_h']:.2f} | "
            f"{dflt['feature_ratio']:.2f} | {dist_f} | {auto_f} | {mark(c)} | {mark(h)} | {mark(f)} | {mark(moon)} |"
        )
    return "\n".join(lines)


def scan_table(d):
    lines = [
        "| method | kept | seconds | Chamfer (h) | H95 (h) | features | × 10% | normal ° | ICP shift (h), median [min, max] | ICP rotation (°), median [min, max] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in d["methods"]:
        t, rot = m["icp_translation_h"], m["icp_rotation_deg"]
        secs = "-" if m.get("seconds") is None else f"{m['seconds']:.3f}"
        lines.append(
            f"| {m['method']} | {m['kept']} | {secs} | {m['chamfer_h']:.3f} | {m['hausdorff95_h']:.2f} | "
            f"{m['feature_share']:.3f} | {m['feature_ratio']:.2f} | {m['normal_deviation_deg']:.2f} | "
            f"{t['median']:.3f} [{t['min']:.3f}, {t['max']:.3f}] | {rot['median']:.3f} [{rot['min']:.3f}, {rot['max']:.3f}] |"
        )
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bin", default="target/release/pcresample")
    p.add_argument("--data", default="../shared/data")
    p.add_argument("--out", default="EVALUATION.md")
    p.add_argument("--json-dir", default="target/evaluation")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--trials", type=int, default=5)
    p.add_argument("--ratio", type=float, default=0.05)
    p.add_argument("--slow-above", type=int, default=300_000,
                   help="skip FPS and Poisson-disk (O(N M)) on scans of more points")
    p.add_argument("--reuse", action="store_true", help="render from the JSON already in --json-dir")
    p.add_argument("--intro", default=None, help="a Markdown file whose text goes after the header")
    args = p.parse_args()

    scans = sorted(f for f in os.listdir(args.data) if f.lower().endswith(POINT_FILES))
    if not scans:
        sys.exit(f"{args.data}: no point files")
    os.makedirs(args.json_dir, exist_ok=True)
    results = []
    for k, scan in enumerate(scans, 1):
        out = os.path.join(args.json_dir, scan + ".json")
        if args.reuse and os.path.exists(out):
            with open(out) as f:
                d = json.load(f)
        else:
            print(f"[{k}/{len(scans)}] {scan} ...", file=sys.stderr, flush=True)
            d = run_eval(args, os.path.join(args.data, scan), out)
            if "error" in d:
                print(f"  failed: {d['error']}", file=sys.stderr)
            else:
                print(f"  {d['wall_seconds']:.1f} s", file=sys.stderr)
        results.append((scan, d))

    ok = [n for n, d in results if "error" not in d and all(goal(d)[:3])]
    ok_auto = [n for n, d in results if "error" not in d and "graph-auto" in rows_by_method(d) and all(goal(d, "graph-auto")[:3])]
    evaluated = [n for n, d in results if "error" not in d]
    date = datetime.date.today().isoformat()
    text = [
        "# Evaluation on the real scans",
        "",
        f"`pcresample eval` on every scan in `../shared/data` at ratio {args.ratio}, seed {args.seed}, "
        f"{args.trials} ICP trials; {date}, commit {commit()}, {machine()}. Written by",
        "",
        "```",
        f"python3 scripts/evaluation.py --bin {args.bin} --data {args.data} --seed {args.seed} --trials {args.trials} --ratio {args.ratio}",
        "```",
        "",
    ]
    if args.intro:
        with open(args.intro) as f:
            text += [f.read().rstrip(), ""]
    text += [
        "## The goal, per scan",
        "",
        f"The default meets all three of Chamfer ≤ uniform, H95 ≤ uniform and features ≥ 2× on "
        f"{len(ok)} of {len(evaluated)} scans (`graph-auto`, the default on `--graph auto`: {len(ok_auto)}). Features are counted against the 10% a uniform "
        "sample keeps in expectation (one uniform draw of a few dozen points strays far from it). "
        "The moonshot is features ≥ 2.5× with H95 within 1.2× the voxel sample's.",
        "",
        summary_table(results),
        "",
        "## Every method, per scan",
        "",
        f"FPS and Poisson-disk sampling (O(N M)) are left out on scans of more than {args.slow_above:,} points.",
        "",
    ]
    for name, d in results:
        text += [f"### {name}", ""]
        if "error" in d:
            text += [f"eval failed: {d['error']}", ""]
            continue
        text += [
            f"N = {d['points']:,}, M = {d['target']:,}, h = {d['spacing_h']:.4g}; reference geometry "
            f"{d['seconds_reference']:.2f} s; {d['device']}.",
            "",
            scan_table(d),
            "",
        ]
    # The level-of-detail section (scripts/lod_evaluation.py) is kept as it was, before the
    # per-scan tables.
    if os.path.exists(args.out):
        with open(args.out) as f:
            old = f.read()
        if LOD_BEGIN in old and LOD_END in old:
            block = LOD_BEGIN + old.split(LOD_BEGIN, 1)[1].split(LOD_END, 1)[0] + LOD_END
            at = text.index("## Every method, per scan")
            text[at:at] = [block, ""]
    with open(args.out, "w") as f:
        f.write("\n".join(text))
    print(f"wrote {args.out}: goal met on {len(ok)} of {len(evaluated)} scans", file=sys.stderr)


if __name__ == "__main__":
    main()
