"""Interoperability with Debian's pyopenvdb (python3-openvdb): through .vdb files, and grids
shared in memory (one C++ grid seen from both modules)."""
import os
import subprocess
import sys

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


def test_a_grid_is_shared_in_memory_with_pyopenvdb():
    values = np.arange(3 * 4 * 5, dtype=np.float32).reshape(3, 4, 5) + 1.0
    grid = vdbscan.Grid.from_numpy(values, spacing=(0.5, 0.5, 0.5), name="density")
    theirs = grid.to_pyopenvdb()
    assert isinstance(theirs, pyopenvdb.FloatGrid) and theirs.name == "density"
    assert theirs.activeVoxelCount() == values.size
    assert np.allclose(theirs.transform.voxelSize(), (0.5, 0.5, 0.5))
    # One grid, not a copy: a voxel set through pyopenvdb is what vdbscan reads.
    theirs.getAccessor().setValueOn((1, 2, 3), -7.0)
    assert grid.to_numpy(bbox=((1, 2, 3), (1, 2, 3)))[0, 0, 0] == -7.0
    del grid  # the pyopenvdb object holds the C++ grid on its own
    assert theirs.getAccessor().getValue((1, 2, 3)) == -7.0


def test_a_pyopenvdb_grid_is_shared_in_memory_with_vdbscan():
    values = np.random.default_rng(5).uniform(1, 2, size=(6, 5, 4)).astype(np.float32)
    theirs = pyopenvdb.FloatGrid()
    theirs.copyFromArray(values)
    ws = vdbscan.Workspace(1.0)
    ws.insert("density", vdbscan.Grid.from_pyopenvdb(theirs))
    assert np.array_equal(ws["density"].to_numpy(), values)
    theirs.getAccessor().setValueOn((0, 0, 0), 9.0)
    assert ws["density"].to_numpy()[0, 0, 0] == 9.0
    # Back again: the same Python object pyopenvdb made (Boost.Python keeps the owner).
    assert ws["density"].to_pyopenvdb().getAccessor().getValue((0, 0, 0)) == 9.0


def test_a_solid_goes_to_pyopenvdb_and_other_types_name_the_file_route(sphere_dataset, tmp_path):
    solid = vdbscan.visual_hull(str(sphere_dataset), resolution=24)
    theirs = solid.to_pyopenvdb()
    assert isinstance(theirs, pyopenvdb.BoolGrid)
    assert theirs.activeVoxelCount() == solid.active_voxel_count
    # Debian's pyopenvdb wraps float, bool and vec3s grids only: fusion's int32 labels go
    # through a .vdb file, as the message says.
    vdbscan.simulate_range("sphere", str(tmp_path / "scans"), views=2, width=48, height=36, focal_px=45.0)
    labels = vdbscan.fuse(str(tmp_path / "scans"), resolution=16).workspace["labels"]
    assert labels.type == "int32"
    with pytest.raises(vdbscan.InputError, match="no pyopenvdb class.*vdb file"):
        labels.to_pyopenvdb()
    with pytest.raises(vdbscan.InputError, match="expected a pyopenvdb grid"):
        vdbscan.Grid.from_pyopenvdb(np.zeros(3))


def test_either_import_order_shares_and_exits_cleanly(tmp_path):
    # pyopenvdb first, then vdbscan; grids of both alive at exit: the interpreter exits 0.
    code = (
        "import pyopenvdb, numpy as np, vdbscan\n"
        "g = pyopenvdb.FloatGrid(); g.copyFromArray(np.ones((2, 3, 4), dtype=np.float32))\n"
        "ours = vdbscan.Grid.from_pyopenvdb(g)\n"
        "back = ours.to_pyopenvdb()\n"
        "print(ours.active_voxel_count, back.activeVoxelCount())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         cwd=str(tmp_path), env=dict(os.environ, PYTHONPATH=os.path.dirname(vdbscan.__file__)))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["24", "24"]
