#!/usr/bin/env python3
"""Checks a COPC file written by `pcresample lod` with readers that are not ours.

* The raw header: LAS 1.4, point format 6-8, the `copc` info VLR first (at byte 375), the
  hierarchy EVLR.
* laspy's CopcReader (LAZ decoding by lazrs): the hierarchy's counts sum to the header's;
  every node decoded on its own holds the points the hierarchy says, inside its cube; a
  query per level returns that level's count.
* LASzip itself (laspy's `laszip` backend, the reference C++ decoder) reads every point, and
  they equal the source's points (`--source`, a binary little-endian PLY with float or double
  x, y, z, or a LAS/LAZ file) as a multiset, at the file's scale and offset.

Exit status 0 when everything holds, 1 with the first failure otherwise.
"""

import argparse
import struct
import sys

import laspy
import numpy as np
from laspy.copc import load_octree_for_query


def fail(why):
    print(f"copc_check: {why}", file=sys.stderr)
    sys.exit(1)


def raw_header(path):
    with open(path, "rb") as f:
        head = f.read(375 + 54 + 160)
    if head[:4] != b"LASF":
        fail(f"{path}: no LASF magic")
    if (head[24], head[25]) != (1, 4):
        fail(f"{path}: LAS {head[24]}.{head[25]}, COPC needs 1.4")
    fmt = head[104] & 0x3F
    if fmt not in (6, 7, 8):
        fail(f"{path}: point format {fmt}, COPC needs 6, 7 or 8")
    user = head[375 + 2 : 375 + 18].rstrip(b"\0")
    (record,) = struct.unpack_from("<H", head, 375 + 18)
    if (user, record) != (b"copc", 1):
        fail(f"{path}: the first VLR is {user!r}/{record}, not the COPC info (copc/1)")
    return fmt


def ply_points(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in lines:
        fail(f"{path}: only binary little-endian PLY sources are read here")
    count, props, in_vertex = 0, [], False
    for line in lines:
        parts = line.split()
        if parts[:2] == ["element", "vertex"]:
            count, in_vertex = int(parts[2]), True
        elif parts and parts[0] == "element":
            in_vertex = False
        elif in_vertex and parts and parts[0] == "property":
            props.append((parts[2], {"float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8"}.get(parts[1])))
    if any(t is None for _, t in props):
        fail(f"{path}: only float and double vertex properties are read here")
    rows = np.frombuffer(data, dtype=np.dtype(props), count=count, offset=end)
    return np.stack([rows["x"], rows["y"], rows["z"]], axis=1).astype(np.float64)


def source_points(path):
    if path.lower().endswith((".las", ".laz")):
        las = laspy.read(path)
        return np.stack([las.x, las.y, las.z], axis=1)
    return ply_points(path)


def sorted_rows(a):
    return a[np.lexsort(a.T[::-1])]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("copc")
    parser.add_argument("--source", help="the file lod read (PLY or LAS/LAZ)")
    args = parser.parse_args()

    fmt = raw_header(args.copc)
    with laspy.CopcReader.open(args.copc) as r:
        total = r.header.point_count
        nodes = load_octree_for_query(r.source, r.copc_info, r.root_page)
        with_points = [n for n in nodes if n.point_count > 0]
        if sum(n.point_count for n in with_points) != total:
            fail(f"the hierarchy holds {sum(n.point_count for n in with_points)} points, the header {total}")
        per_level = {}
        scale = np.array(r.header.scales)
        for n in with_points:
            pts = r._fetch_and_decompress_points_of_nodes([n])
            if len(pts) != n.point_count:
                fail(f"node {n.key}: {len(pts)} points decoded, the hierarchy says {n.point_count}")
            xyz = np.stack([pts.x, pts.y, pts.z], axis=1)
            lo, hi = np.array(n.bounds.mins) - scale, np.array(n.bounds.maxs) + scale
            if not ((xyz >= lo) & (xyz <= hi)).all():
                fail(f"node {n.key}: a point outside its cube {lo}..{hi}")
            per_level[n.key.level] = per_level.get(n.key.level, 0) + n.point_count
        for level, want in sorted(per_level.items()):
            got = len(r.query(level=range(level, level + 1)))
            if got != want:
                fail(f"level {level}: a query returns {got} points, the hierarchy says {want}")
        lazrs_all = r.query()
    las = laspy.read(args.copc, laz_backend=laspy.LazBackend.Laszip)
    if len(las.points) != total:
        fail(f"LASzip reads {len(las.points)} points, the header says {total}")
    ours = np.stack([las.X, las.Y, las.Z], axis=1).astype(np.int64)
    if not np.array_equal(sorted_rows(ours), sorted_rows(np.stack([lazrs_all.X, lazrs_all.Y, lazrs_all.Z], axis=1))):
        fail("LASzip and lazrs decode different points")
    if "score" not in las.point_format.extra_dimension_names:
        fail("no `score` extra-bytes field")
    print(
        f"{args.copc}: COPC point format {fmt}, {total} points in {len(with_points)} nodes, "
        f"{len(per_level)} levels {[per_level[k] for k in sorted(per_level)]}: laspy/lazrs node by node and LASzip agree"
    )
    if args.source:
        src = source_points(args.source)
        # Rounded half away from zero, as the writer rounds (numpy's round goes to even).
        t = (src - np.array(las.header.offsets)) / np.array(las.header.scales)
        ints = (np.sign(t) * np.floor(np.abs(t) + 0.5)).astype(np.int64)
        if len(ints) != total or not np.array_equal(sorted_rows(ints), sorted_rows(ours)):
            fail(f"the points are not the source's {len(ints)} points (as a multiset, at the file's scale)")
        print(f"{args.source}: the same {total} points as a multiset: ok")


if __name__ == "__main__":
    main()
