"""read and write through the core's readers and writers, and the interop recipes of the
README: Open3D, laspy, PyTorch (each tested where the package is installed)."""

import numpy as np
import pytest

import pcresample
from conftest import REPO, cube, shared

LAS_FIXTURE = REPO / "tests/fixtures/las/v11_f1.las"


def test_a_ply_written_and_read_back_keeps_every_column(tmp_path):
    xyz = cube(1000)
    cols = {
        "xyz": xyz,
        "intensity": np.arange(1000, dtype=np.uint16),
        "label": (np.arange(1000) % 7).astype(np.int8),
        "score": np.linspace(0, 1, 1000, dtype=np.float32),
    }
    keep = np.array([5, 1, 999, 500])
    pcresample.write(tmp_path / "a.ply", cols, keep)
    back = pcresample.read(tmp_path / "a.ply")
    assert list(back) == ["xyz", "intensity", "label", "score"]
    assert np.array_equal(back["xyz"], xyz[keep])
    for name in ("intensity", "label", "score"):
        assert back[name].dtype == cols[name].dtype
        assert np.array_equal(back[name], cols[name][keep])
    pcresample.write(tmp_path / "a.csv", cols)
    assert np.array_equal(pcresample.read(tmp_path / "a.csv")["intensity"], cols["intensity"])


def test_bad_writes_fail_clearly_and_leave_no_file(tmp_path):
    xyz = cube(100)
    with pytest.raises(pcresample.FileError) as e:
        pcresample.write(tmp_path / "missing" / "a.ply", {"xyz": xyz})
    assert "missing" in str(e.value)
    with pytest.raises(pcresample.FileError, match="unknown extension"):
        pcresample.write(tmp_path / "a.obj", {"xyz": xyz})
    with pytest.raises(pcresample.FileError, match="pass source="):
        pcresample.write(tmp_path / "a.las", {"xyz": xyz})
    with pytest.raises(pcresample.ParameterError, match="has 99 values for 100 points"):
        pcresample.write(tmp_path / "a.ply", {"xyz": xyz, "bad": np.zeros(99)})
    with pytest.raises(pcresample.InputError, match="index 100"):
        pcresample.write(tmp_path / "a.ply", {"xyz": xyz}, [0, 100])
    assert list(tmp_path.iterdir()) == []


def test_read_errors_name_the_file(tmp_path):
    broken = tmp_path / "broken.ply"
    broken.write_text("ply\nformat ascii 1.0\n")
    with pytest.raises(pcresample.FileError) as e:
        pcresample.read(broken)
    assert e.value.path == str(broken) and "broken.ply" in str(e.value)
    with pytest.raises(OSError):
        pcresample.read(tmp_path / "none.las")


def test_las_records_are_copied_with_every_dimension_and_the_new_columns(tmp_path):
    laspy = pytest.importorskip("laspy")
    table = pcresample.read(LAS_FIXTURE)
    out = pcresample.resample(table["xyz"], ratio=0.3, device="cpu")
    table["score"] = out.scores
    pcresample.write(tmp_path / "kept.las", table, out.indices, source=LAS_FIXTURE)
    original, kept = laspy.read(LAS_FIXTURE), laspy.read(tmp_path / "kept.las")
    assert len(kept.points) == len(out.indices)
    for dim in original.point_format.dimension_names:
        assert np.array_equal(np.asarray(kept[dim]), np.asarray(original[dim])[out.indices]), dim
    assert np.allclose(np.asarray(kept["score"]), out.scores[out.indices])
    moved = dict(table, xyz=table["xyz"] + 1.0)
    with pytest.raises(pcresample.FileError, match="coordinates differ"):
        pcresample.write(tmp_path / "moved.las", moved, source=LAS_FIXTURE)


def test_laspy_lasdata_to_resample_to_a_file_with_all_dimensions(tmp_path):
    laspy = pytest.importorskip("laspy")
    path = shared("autzen_trim.las")
    las = laspy.read(path)
    xyz = np.column_stack([las.x, las.y, las.z])
    out = pcresample.resample(xyz, ratio=0.05, device="cpu")
    kept = laspy.LasData(las.header)
    kept.points = las.points[out.indices]
    kept.write(tmp_path / "kept.las")
    back = laspy.read(tmp_path / "kept.las")
    for dim in las.point_format.dimension_names:
        assert np.array_equal(np.asarray(back[dim]), np.asarray(las[dim])[out.indices]), dim
    # The same points as pcresample's own reader and the command line's seed.
    assert np.array_equal(out.indices, pcresample.resample(pcresample.read(path)["xyz"], ratio=0.05, device="cpu").indices)


def test_open3d_point_cloud_to_resample_to_select_by_index():
    o3d = pytest.importorskip("open3d")
    xyz = cube(20000)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    pts = np.asarray(pcd.points)
    out = pcresample.resample(pts, ratio=0.05, device="cpu")
    sub = pcd.select_by_index(out.indices.tolist())
    assert np.array_equal(np.asarray(sub.points), xyz[np.sort(out.indices)]) or np.array_equal(
        np.asarray(sub.points), xyz[out.indices]
    )
    assert len(sub.points) == 1000


def test_a_pytorch_tensor_through_numpy():
    torch = pytest.importorskip("torch")
    t = torch.from_numpy(cube(5000).astype(np.float32))
    out = pcresample.resample(t.numpy(), count=200, device="cpu")
    kept = t[torch.from_numpy(out.indices)]
    assert kept.shape == (200, 3)
