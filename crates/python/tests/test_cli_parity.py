"""The bindings give what the command line gives on the same file and seed."""

import numpy as np
import pytest

import pcresample
from conftest import shared


def _in_input_order(table, name):
    return table[name][np.argsort(table["index"])]


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"sampler": "distinct", "seed": 7},
        {"filter": "high-pass", "graph": "knn:10", "ratio": 0.02},
        {"filter": "pairwise", "sampler": "iid", "count": 1000, "seed": 3},
    ],
)
def test_resample_keeps_the_points_of_the_cli(cli, city, tmp_path, options):
    flags = []
    for key, value in options.items():
        flags += [f"--{key.replace('_', '-')}", value]
    out = tmp_path / "out.ply"
    cli("resample", city, "-o", out, "--device", "cpu", *flags)
    written = pcresample.read(out)
    result = pcresample.resample(pcresample.read(city)["xyz"], device="cpu", **options)
    assert np.array_equal(result.indices, written["index"])
    assert np.array_equal(result.weights, written["weight"])
    assert np.array_equal(result.multiplicity, written["multiplicity"])
    assert np.array_equal(result.scores[result.indices], written["score"])


def test_score_and_denoise_equal_the_cli(cli, city, tmp_path):
    xyz = pcresample.read(city)["xyz"]
    cli("score", city, "-o", tmp_path / "s.ply", "--device", "cpu", "--filter", "high-pass")
    scored = pcresample.read(tmp_path / "s.ply")
    assert np.array_equal(_in_input_order(scored, "score"), pcresample.score(xyz, filter="high-pass", device="cpu"))
    cli("denoise", city, "-o", tmp_path / "d.ply", "--device", "cpu", "--graph", "knn:12")
    denoised = pcresample.read(tmp_path / "d.ply")
    assert np.array_equal(denoised["xyz"], pcresample.denoise(xyz, graph="knn:12", device="cpu"))


def test_a_real_scan_keeps_the_points_of_the_cli(cli, tmp_path):
    bunny = shared("bun_zipper.ply")
    cli("resample", bunny, "-o", tmp_path / "b.ply", "--device", "cpu", "--ratio", "0.05", "--seed", "5")
    written = pcresample.read(tmp_path / "b.ply")
    result = pcresample.resample(pcresample.read(bunny)["xyz"], 0.05, seed=5, device="cpu")
    assert np.array_equal(result.indices, written["index"])


def test_eval_reports_what_the_cli_reports(cli, city, tmp_path):
    import json
    import subprocess

    from conftest import REPO

    xyz = pcresample.read(city)["xyz"]
    rows = pcresample.eval(xyz, methods=["uniform", "default"], trials=1)
    binary = next(p for p in [REPO / "target/debug/pcresample", REPO / "target/release/pcresample"] if p.is_file())
    printed = subprocess.run(
        [str(binary), "-q", "eval", str(city), "--methods", "uniform,default", "--trials", "1", "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    report = json.loads(printed)
    by_name = {m["method"]: m for m in report["methods"]}
    for row in rows:
        theirs = by_name[row["method"]]
        assert row["kept"] == theirs["kept"]
        assert row["hausdorff95_h"] == pytest.approx(theirs["hausdorff95_h"], rel=1e-12)
        assert row["feature_share"] == pytest.approx(theirs["feature_share"], rel=1e-12)
