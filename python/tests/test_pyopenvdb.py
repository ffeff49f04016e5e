"""Interoperability with Debian's pyopenvdb (python3-openvdb) through .vdb files."""
import numpy as np
import pytest

import vdbscan

pyopenvdb = pytest.importorskip("pyopenvdb", reason="python3-openvdb is not installed")


def test_a_vdbscan_workspace_reads_in_pyopenvdb(tmp_path):
    values = np.arange(4 * 5 * 6, dtype=np.float32).reshape(4, 5, 6) + 1.0
    ws = vdbscan.Workspace(0.25)
    ws.insert("density", vdbscan.Grid.from_numpy(values, spacing=(0.25, 0.25, 0.25)))
    path = str(tmp_path / "ws.vdb")
    ws.save(path)
    grid = pyopenvdb.read(path, "density")
    assert grid.activeVoxelCount() == values.size
    assert np.allclose(grid.transform.voxelSize(), (0.25, 0.25, 0.25))
    dense = np.zeros(values.shape, dtype=np.float32)
    grid.copyToArray(dense, ijk=(0, 0, 0))
    assert np.array_equal(dense, values)


def test_a_pyopenvdb_grid_reads_in_vdbscan(tmp_path):
    values = np.random.default_rng(3).uniform(1, 2, size=(7, 3, 5)).astype(np.float32)
    grid = pyopenvdb.FloatGrid()
    grid.copyFromArray(values, ijk=(2, 3, 4))
    grid.name = "density"
    grid.transform = pyopenvdb.createLinearTransform(voxelSize=0.5)
    path = str(tmp_path / "py.vdb")
    pyopenvdb.write(path, grids=[grid])
    back = vdbscan.Workspace.load(path)["density"]
    assert back.voxel_size == (0.5, 0.5, 0.5)
    assert back.bbox == ((2, 3, 4), (8, 5, 8))
    assert np.array_equal(back.to_numpy(), values)
