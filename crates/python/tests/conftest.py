"""Shared fixtures: the command-line binary beside the wheel, the shared scans, and the
GPU rule of the project (GPU tests fail without an adapter unless
PCRESAMPLE_ALLOW_NO_GPU=1 is set by hand)."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import pcresample

REPO = pathlib.Path(__file__).resolve().parents[3]
SHARED = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def cli():
    """Runs the `pcresample` command line (PCRESAMPLE_BIN, else the workspace's debug or
    release build)."""
    candidates = [os.environ.get("PCRESAMPLE_BIN"), REPO / "target/debug/pcresample", REPO / "target/release/pcresample"]
    found = next((pathlib.Path(c) for c in candidates if c and pathlib.Path(c).is_file()), None)
    if found is None:
        pytest.fail("no pcresample binary: run `cargo build` first or set PCRESAMPLE_BIN")

    def run(*args):
        subprocess.run([str(found), "-q", *map(str, args)], check=True)

    return run


def shared(name):
    """A scan of ../shared/data, or a skip that says so (CI requires the folder)."""
    path = SHARED / name
    if path.is_file():
        return path
    if os.environ.get("PCRESAMPLE_SHARED_DATA") == "required":
        pytest.fail(f"{path} is missing and PCRESAMPLE_SHARED_DATA=required")
    pytest.skip(f"SKIPPED: {path} is absent (../shared/data holds the real scans)")


@pytest.fixture(scope="session")
def gpu():
    """The 'gpu' device string, after checking an adapter opens."""
    try:
        pcresample.Pipeline(device="gpu")
    except pcresample.DeviceError as e:
        if os.environ.get("PCRESAMPLE_ALLOW_NO_GPU") == "1":
            pytest.skip(f"no GPU adapter and PCRESAMPLE_ALLOW_NO_GPU=1: {e}")
        pytest.fail(f"no GPU adapter: {e}\nInstall lavapipe: apt-get install mesa-vulkan-drivers")
    return "gpu"


@pytest.fixture(scope="session")
def city(tmp_path_factory, cli):
    """A generated 60,000-point city as PLY (the CLI's own scene)."""
    path = tmp_path_factory.mktemp("city") / "city.ply"
    cli("generate", "city", "--points", 60000, "-o", path)
    return path


def cube(n=20000, seed=3):
    """Points on the surface of a unit cube, float64."""
    rng = np.random.default_rng(seed)
    p = rng.random((n, 3))
    axis = rng.integers(0, 3, n)
    p[np.arange(n), axis] = rng.integers(0, 2, n)
    return p
