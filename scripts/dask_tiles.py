#!/usr/bin/env python3
"""A tiled `pcresample resample` on Dask distributed: the tiles' jobs as Dask tasks.

    python3 scripts/dask_tiles.py city.ply -o kept.ply --tile-points 4000000 -- --ratio 0.01

writes what `pcresample resample city.ply -o kept.ply --ratio 0.01` writes, byte for byte.
The steps are pcresample's own (`pcresample tiles --help`): `tiles plan` here, then one
`tiles sigma` task per tile, one `tiles run` task per tile once every sigma pass is in,
and `tiles finish` here. Each task is a process that reads the plan and the input and
writes one small file beside the plan, so Dask only schedules: a failed task is retried
(the jobs are idempotent) and a lost worker's tiles run elsewhere.

Without --scheduler a LocalCluster of --workers processes runs on this machine. On a
cluster, every worker must see the input, the plan's folder and the `pcresample` binary
at the same paths (a shared file system), then:

- SLURM, with dask-jobqueue: start `SLURMCluster(cores=8, memory="32GB")`, call
  `cluster.scale(jobs=10)`, and pass `--scheduler` the cluster's `scheduler_address`.
- Kubernetes, with dask-kubernetes: create a `KubeCluster` whose worker image holds
  pcresample and mounts the data volume, scale it, and pass its scheduler address.
- Any running scheduler: `--scheduler tcp://host:8786`.

Give each worker thread one tile at a time (`--nthreads 1` per worker process, or
`resources`): a tile job uses every core of its machine already.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path


def tile_job(binary, plan, step, tile):
    """One tile's step as a process; raises (so Dask retries) when it fails."""
    done = subprocess.run(
        [binary, "-q", "tiles", step, str(plan), "--tile", str(tile)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise RuntimeError(f"tile {tile} {step}: {done.stderr.strip()}")
    return tile


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("input", type=Path)
    p.add_argument("-o", "--output", type=Path, required=True)
    p.add_argument("--tile-points", type=int, default=4_000_000)
    p.add_argument("--plan", type=Path, help="the plan's path (default: OUTPUT.plan.json)")
    p.add_argument("--scheduler", help="a running Dask scheduler's address")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    p.add_argument("--binary", default="pcresample", help="the pcresample executable")
    p.add_argument("--retries", type=int, default=2)
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    a = p.parse_args(argv[:cut])
    a.options = argv[cut + 1:]  # resample's options, after --

    from dask.distributed import Client, LocalCluster

    plan = a.plan or a.output.with_name(a.output.name + ".plan.json")
    binary = str(Path(a.binary).resolve()) if Path(a.binary).exists() else a.binary
    subprocess.run(
        [binary, "-q", "tiles", "plan", str(a.input), "-o", str(plan), "--tile-points", str(a.tile_points)]
        + a.options,
        check=True,
    )
    tiles = len(json.loads(plan.read_text())["tiles"])
    print(f"{plan}: {tiles} tiles", file=sys.stderr)

    cluster = None
    if a.scheduler:
        client = Client(a.scheduler)
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True)
        client = Client(cluster)
    try:
        t0 = time.perf_counter()
        for step in ("sigma", "run"):
            futures = client.map(
                tile_job,
                [binary] * tiles,
                [str(plan.resolve())] * tiles,
                [step] * tiles,
                range(tiles),
                pure=False,
                retries=a.retries,
            )
            client.gather(futures)
            print(f"{step}: {tiles} tiles done, {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    subprocess.run([binary, "-q", "tiles", "finish", str(plan), "-o", str(a.output)], check=True)
    print(f"{a.output}: written", file=sys.stderr)


if __name__ == "__main__":
    main()
