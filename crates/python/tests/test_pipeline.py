"""A Pipeline keeps its device; the GPU path equals the CPU path; the GIL is released;
Ctrl-C interrupts; progress is reported."""

import _thread
import inspect
import threading
import time

import numpy as np
import pytest

import pcresample
from pcresample import _native
from conftest import cube


def test_a_pipeline_opens_its_gpu_once_and_the_functions_share_one(gpu):
    xyz = cube(20000)
    before = _native.gpu_engines_opened()
    p = pcresample.Pipeline(device=gpu, count=300, seed=4)
    assert _native.gpu_engines_opened() == before + 1
    first = p.run(xyz)
    second = p.run(xyz)
    p.score(xyz)
    assert _native.gpu_engines_opened() == before + 1, "a later call opened (and compiled) again"
    assert np.array_equal(first.indices, second.indices)
    assert first.device.startswith("GPU")
    pcresample.resample(xyz, device=gpu)
    opened = _native.gpu_engines_opened()
    pcresample.resample(xyz, device=gpu)
    pcresample.score(xyz, device=gpu)
    assert _native.gpu_engines_opened() == opened


@pytest.mark.parametrize("options", [{}, {"sampler": "distinct", "filter": "high-pass"}])
def test_the_gpu_keeps_the_points_of_the_cpu(gpu, options):
    xyz = cube(20000)
    on_gpu = pcresample.resample(xyz, device=gpu, **options)
    on_cpu = pcresample.resample(xyz, device="cpu", **options)
    assert np.array_equal(on_gpu.indices, on_cpu.indices)


def test_other_threads_run_while_a_resample_computes():
    xyz = cube(600000)
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    try:
        before = len(ticks)
        start = time.perf_counter()
        pcresample.resample(xyz, device="cpu")
        elapsed = time.perf_counter() - start
        during = len(ticks) - before
    finally:
        stop.set()
        t.join()
    # Holding the GIL would leave the counter at a tick or two; released, it ticks about
    # once a millisecond.
    assert during > 0.2 * elapsed * 1000 * 0.5, f"{during} ticks in {elapsed:.2f} s"


def test_progress_reaches_one_and_a_raising_callback_stops_the_run():
    xyz = cube(400000)
    seen = []
    pcresample.resample(xyz, device="cpu", progress=seen.append)
    assert seen[-1] == 1.0 and all(0 <= f <= 1 for f in seen)
    assert seen == sorted(seen)

    class Stop(Exception):
        pass

    def stop(fraction):
        raise Stop()

    with pytest.raises(Stop):
        pcresample.resample(xyz, device="cpu", progress=stop)


def test_ctrl_c_interrupts_a_long_run_and_cancels_its_work():
    xyz = cube(3_000_000)
    start = time.perf_counter()
    pcresample.resample(xyz, device="cpu")
    full = time.perf_counter() - start

    timer = threading.Timer(0.1 * full, _thread.interrupt_main)
    start = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        pcresample.resample(xyz, device="cpu")
    interrupted = time.perf_counter() - start
    timer.cancel()
    # The worker's remaining rows are skipped: the call returns long before a full run.
    assert interrupted < 0.6 * full, f"interrupted after {interrupted:.2f} s of a {full:.2f} s run"
    # And the module still works afterwards.
    assert len(pcresample.resample(cube(2000), device="cpu")) == 100


@pytest.mark.parametrize(
    "function",
    [pcresample.resample, pcresample.score, pcresample.denoise, pcresample.graph, pcresample.read,
     pcresample.write, pcresample.eval, pcresample.measure],
)
def test_help_explains_every_argument(function):
    doc = inspect.getdoc(function)
    assert doc
    for name in inspect.signature(function).parameters:
        assert name in doc, f"{function.__name__}'s docstring does not mention {name}"


def test_graph_auto_chooses_k_from_the_cloud_and_none_is_the_default():
    # A smooth sphere on a golden-angle spiral: curvature dominates, so k = 24.
    n = 20000
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    a = np.pi * (3 - np.sqrt(5)) * np.arange(n)
    xyz = np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)
    chosen = pcresample.resample(xyz, count=500, graph="auto", device="cpu")
    assert chosen.graph == "knn:24"
    fixed = pcresample.resample(xyz, count=500, graph="knn:24", device="cpu")
    assert np.array_equal(chosen.indices, fixed.indices)
    assert pcresample.resample(xyz, count=500, device="cpu").graph == "knn:30"
