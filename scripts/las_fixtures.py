#!/usr/bin/env python3
"""The independent check of the LAS/LAZ fixtures in tests/fixtures/las: laspy (with lazrs
for LAZ) reads each one and its figures (count, first and last point, an order-sensitive
checksum of the coordinates, attribute sums) must equal expected.json, which the Rust test
`las_variants::every_variant_reads_as_laspy_reads_it` compares pcresample's reader with.

lazrs 0.8 cannot open a chunked file without a chunk table (the `*_no_table.laz` fixtures,
what a streaming writer leaves): for those, the check proves that the file is byte for byte
its `*_table_at_end.laz` sibling (which lazrs reads) with the table and the trailing offset
cut off, and records the sibling's figures.

    python3 scripts/las_fixtures.py           # check (CI, scripts/test.sh)
    python3 scripts/las_fixtures.py --write   # record expected.json after UPDATE_FIXTURES=1
"""
import json
import pathlib
import sys

import laspy
import numpy as np

DIR = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "las"


def figures(path):
    if path.name.endswith("_no_table.laz"):
        sibling = path.with_name(path.name.replace("_no_table", "_table_at_end"))
        cut, whole = path.read_bytes(), sibling.read_bytes()
        table_at = int.from_bytes(whole[-8:], "little")
        assert whole.startswith(cut) and table_at == len(cut), f"{path.name} is not {sibling.name} less its table"
        path = sibling
    las = laspy.read(path)
    pts = np.stack([np.asarray(las.X, dtype=np.int64), np.asarray(las.Y, dtype=np.int64),
                    np.asarray(las.Z, dtype=np.int64)], axis=1)
    n = len(pts)
    w = np.arange(1, n + 1, dtype=np.int64)
    names = set(las.point_format.dimension_names)

    def total(name):
        return float(np.asarray(las[name], dtype=np.float64).sum()) if name in names else None

    extra = {}
    if path.name.endswith(".copc.laz"):
        # laspy's own COPC reader: points of the nodes down to each level, and in a box.
        with laspy.CopcReader.open(path) as r:
            extra["copc_levels"] = [len(r.query(level=range(0, lv + 1))) for lv in range(3)]
            box = laspy.copc.Bounds(mins=np.array([12.0, 12.0, 12.0]), maxs=np.array([16.0, 16.0, 16.0]))
            extra["copc_box"] = len(r.query(bounds=box))
    return extra | {
        "points": n,
        "first": pts[0].tolist() if n else None,
        "last": pts[-1].tolist() if n else None,
        "weighted": int((w * (pts[:, 0] + 2 * pts[:, 1] + 3 * pts[:, 2])).sum()),
        "intensity": total("intensity"),
        "classification": total("classification"),
        "return_number": total("return_number"),
        "gps_time": total("gps_time"),
        "red": total("red"),
        "blue": total("blue"),
        "extra_u16": total("extra_u16"),
    }


def main():
    files = sorted(p for p in DIR.iterdir() if p.suffix in (".las", ".laz"))
    got = {p.name: figures(p) for p in files}
    target = DIR / "expected.json"
    if "--write" in sys.argv:
        target.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        print(f"{target}: {len(got)} fixtures recorded from laspy {laspy.__version__}")
        return 0
    want = json.loads(target.read_text())
    bad = [f"{k}: laspy reads {got.get(k)}, expected.json says {want.get(k)}"
           for k in sorted(set(got) | set(want)) if got.get(k) != want.get(k)]
    for line in bad:
        print(line)
    print(f"laspy {laspy.__version__}: {len(got) - len(bad)} of {len(got)} LAS/LAZ fixtures agree with expected.json")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
