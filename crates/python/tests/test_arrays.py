"""Arrays in and out: dtypes, orders, shapes, errors, and no copy of a C-contiguous
float32 or float64 input."""

import tracemalloc

import numpy as np
import pytest

import pcresample
from conftest import cube


@pytest.fixture(scope="module")
def points32():
    return cube(30000).astype(np.float32)


def test_every_layout_of_the_same_values_keeps_the_same_points(points32):
    expected = pcresample.resample(points32.astype(np.float64), device="cpu").indices
    layouts = {
        "float32 C": points32,
        "float32 Fortran": np.asfortranarray(points32),
        "float64 Fortran": np.asfortranarray(points32.astype(np.float64)),
        "strided view": np.hstack([points32, points32])[:, ::2][:, [0, 1, 2]] * 0 + points32,
        "list": points32.tolist(),
    }
    for name, xyz in layouts.items():
        got = pcresample.resample(xyz, device="cpu").indices
        assert np.array_equal(got, expected), name
    ints = np.round(points32 * 1000).astype(np.int32)
    assert np.array_equal(
        pcresample.resample(ints, device="cpu").indices,
        pcresample.resample(ints.astype(np.float64), device="cpu").indices,
    )


def test_outputs_have_documented_dtypes_and_lengths(points32):
    r = pcresample.resample(points32, count=500, device="cpu")
    assert r.indices.dtype == np.int64 and len(r.indices) == 500 == r.draws
    assert r.weights.dtype == np.float32 and len(r.weights) == 500
    assert r.scores.dtype == np.float32 and r.scores.shape == (len(points32),)
    assert r.multiplicity.dtype == np.uint32
    assert len(np.unique(r.indices)) == 500
    assert r.sigma > 0 and set(r.timings) == {"graph", "filter", "sample"}
    assert r.device.startswith("CPU")
    d = pcresample.denoise(points32, device="cpu")
    assert d.dtype == np.float64 and d.shape == points32.shape


def _peak_numpy_bytes(call):
    """Peak bytes Python and numpy allocated during `call` (the core's Rust allocations,
    including its own recentred cloud, are not traced)."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        call()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_c_contiguous_input_is_not_copied(dtype):
    xyz = cube(400000).astype(dtype)
    size = xyz.nbytes
    in_place = _peak_numpy_bytes(lambda: pcresample.resample(xyz, count=100, sampler="distinct", device="cpu"))
    assert in_place < size / 10, f"{in_place} bytes allocated for a {size}-byte input"
    # The check can fail: a Fortran-ordered array is copied, and the copy shows.
    fortran = np.asfortranarray(xyz)
    copied = _peak_numpy_bytes(lambda: pcresample.resample(fortran, count=100, sampler="distinct", device="cpu"))
    assert copied >= size


def test_nan_rows_are_rejected_with_the_row():
    xyz = cube(1000)
    xyz[417, 2] = np.nan
    xyz[900, 0] = np.inf
    with pytest.raises(pcresample.InputError) as e:
        pcresample.resample(xyz, device="cpu")
    assert e.value.row == 417
    assert isinstance(e.value, ValueError)
    assert "2 point(s) have NaN or infinite coordinates (the first at index 417)" in str(e.value)


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda x: pcresample.resample(x[:, :2]), "expected (N, 3)"),
        (lambda x: pcresample.resample(x.astype(np.complex64)), "real numbers"),
        (lambda x: pcresample.resample(x, ratio=1.5), "ratio"),
        (lambda x: pcresample.resample(x, ratio=0.1, count=10), "one of ratio and count"),
        (lambda x: pcresample.resample(x, count=0), "count"),
        (lambda x: pcresample.resample(x, graph="knn:0"), "k must be 1 to 64"),
        (lambda x: pcresample.resample(x, sampler="best"), "sampler"),
        (lambda x: pcresample.resample(x, sigma=-1), "sigma"),
        (lambda x: pcresample.resample(x, uniform_floor=2), "uniform floor"),
        (lambda x: pcresample.resample(x, device="tpu"), "device"),
        (lambda x: pcresample.resample(x, attributes={"i": np.ones(5)}), "attribute 'i'"),
        (lambda x: pcresample.eval(x, methods=["magic"]), "unknown method `magic`"),
        (lambda x: pcresample.measure(x, [0, len(x)]), "is not a point of"),
    ],
)
def test_bad_arguments_raise_value_errors_that_say_what_is_wrong(call, words):
    with pytest.raises(ValueError) as e:
        call(cube(2000))
    assert isinstance(e.value, pcresample.Error)
    assert words in str(e.value)


def test_attributes_change_the_scores_and_follow_their_weight():
    xyz = cube(5000)
    colour = (xyz[:, 0] > 0.5).astype(np.float32)
    plain = pcresample.score(xyz, filter="high-pass", device="cpu")
    with_colour = pcresample.score(xyz, attributes={"rgb": (np.stack([colour] * 3, 1), 2.0)}, device="cpu")
    assert not np.array_equal(plain, with_colour)
    # The colour edge at x = 0.5 now scores, where the coordinates alone were flat.
    edge = np.abs(xyz[:, 0] - 0.5) < 0.02
    inner = (np.abs(xyz[:, 0] - 0.25) < 0.02) & (xyz[:, 1] > 0.1) & (xyz[:, 1] < 0.9)
    assert with_colour[edge].mean() > 10 * with_colour[inner].mean()
    zero = pcresample.score(xyz, attributes={"rgb": (np.stack([colour] * 3, 1), 0.0)}, device="cpu")
    # A zero weight leaves the coordinates' scores (scaled by the signals' normalisation).
    assert np.allclose(zero / zero.sum(), plain / plain.sum(), rtol=1e-4, atol=0)


def test_graph_is_a_scipy_csr_matrix_of_the_weights():
    scipy = pytest.importorskip("scipy.sparse")
    xyz = cube(3000)
    g = pcresample.graph(xyz, graph="knn:8", device="cpu")
    assert isinstance(g, scipy.csr_matrix) and g.shape == (3000, 3000)
    assert np.all(np.diff(g.indptr) == 8)
    i = 123
    row = g.getrow(i)
    d2 = ((xyz[row.indices] - xyz[i]) ** 2).sum(1)
    assert np.allclose(row.data, np.exp(-d2 / g.sigma**2), rtol=1e-4)
    # They are the 8 nearest.
    nearest = np.argsort(((xyz - xyz[i]) ** 2).sum(1))[1:9]
    assert set(nearest) == set(row.indices)
