"""Hostile calls raise the mapped exception with the library's message; none crashes."""
import os

import numpy as np
import pytest

import vdbscan


def test_exception_hierarchy():
    assert issubclass(vdbscan.InputError, ValueError)
    assert issubclass(vdbscan.InputError, vdbscan.Error)
    assert issubclass(vdbscan.IoError, OSError)
    assert issubclass(vdbscan.IoError, vdbscan.Error)
    assert issubclass(vdbscan.Cancelled, vdbscan.Error)


def test_wrong_dtype_shape_and_layout():
    with pytest.raises(vdbscan.InputError, match="dtype must be float32 or float64, got int64"):
        vdbscan.mesh_volume(np.zeros((4, 4, 4), dtype=np.int64))
    with pytest.raises(vdbscan.InputError, match="must be 3-D"):
        vdbscan.mesh_volume(np.zeros((4, 4), dtype=np.float32))
    with pytest.raises(vdbscan.InputError, match="not contiguous"):
        vdbscan.mesh_volume(np.zeros((8, 8, 8), dtype=np.float32)[::2])
    with pytest.raises(vdbscan.InputError, match="must be a NumPy array"):
        vdbscan.mesh_volume([[[0.0]]])
    bad = np.zeros((4, 4, 4), dtype=np.float32)
    bad[1, 2, 3] = np.nan
    with pytest.raises(vdbscan.InputError, match=r"sample \(1, 2, 3\) is not finite"):
        vdbscan.mesh_volume(bad)
    vertices = np.zeros((3, 3))
    with pytest.raises(vdbscan.InputError, match="vertices: dtype must be float64, got float32"):
        vdbscan.Mesh(vertices.astype(np.float32))
    with pytest.raises(vdbscan.InputError, match=r"faces: shape must be \(N, 3\), got \(1, 4\)"):
        vdbscan.Mesh(vertices, faces=np.zeros((1, 4), dtype=np.int32))
    with pytest.raises(vdbscan.InputError, match="faces: dtype must be int32, got int64"):
        vdbscan.Mesh(vertices, faces=np.zeros((1, 3), dtype=np.int64))
    with pytest.raises(vdbscan.InputError, match="faces: array is not C-contiguous"):
        vdbscan.Mesh(vertices, faces=np.zeros((3, 2), dtype=np.int32).T)
    with pytest.raises(vdbscan.InputError, match="mesh"):  # Mesh::validate: index out of range
        vdbscan.Mesh(vertices, faces=np.array([[0, 1, 5]], dtype=np.int32))


def test_missing_files_raise_io_error_naming_the_file(tmp_path):
    missing = str(tmp_path / "nothing.ply")
    with pytest.raises(vdbscan.IoError, match="nothing.ply") as info:
        vdbscan.read_mesh(missing)
    assert isinstance(info.value, OSError)
    with pytest.raises(OSError, match="nothing.vdb"):
        vdbscan.Workspace.load(str(tmp_path / "nothing.vdb"))
    with pytest.raises(OSError, match="nothing.nrrd"):
        vdbscan.read_volume(str(tmp_path / "nothing.nrrd"))
    with pytest.raises(vdbscan.Error, match="nothing"):
        vdbscan.reconstruct(str(tmp_path / "nothing"))
    assert not os.path.exists(missing)


def test_bad_options_raise_input_error():
    volume = np.zeros((4, 4, 4), dtype=np.float32)
    with pytest.raises(vdbscan.InputError, match="spacing"):
        vdbscan.mesh_volume(volume, spacing=(1.0, 0.0, 1.0))
    with pytest.raises(vdbscan.InputError, match="spacing: must have 3 values"):
        vdbscan.mesh_volume(volume, spacing=(1.0, 1.0))
    grid = vdbscan.Grid.from_numpy(volume + 1.0)
    with pytest.raises(vdbscan.InputError, match="threshold"):
        vdbscan.ct_surface(grid, threshold="bogus")
    with pytest.raises(vdbscan.InputError, match="mesher"):
        vdbscan.ct_surface(grid, mesher="bogus")
    with pytest.raises(vdbscan.InputError, match="summary: must be a dict"):
        vdbscan.mesh_volume(volume, summary=[])
    with pytest.raises(vdbscan.InputError, match="progress: must be a callable"):
        vdbscan.mesh_volume(volume, progress=3)
    with pytest.raises(vdbscan.InputError, match="bbox"):
        grid.to_numpy(bbox=((0, 0, 0), (1, 1)))
    ws = vdbscan.Workspace()
    with pytest.raises(vdbscan.InputError, match="nope"):
        ws["nope"]
    with pytest.raises(vdbscan.InputError):  # another transform than the workspace's
        ws.insert("density", vdbscan.Grid.from_numpy(volume, spacing=(2, 2, 2)))


def test_unwritable_paths_are_refused(tmp_path):
    mesh = vdbscan.Mesh(np.zeros((3, 3)), faces=np.array([[0, 1, 2]], dtype=np.int32))
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(vdbscan.Error):
        vdbscan.write_mesh(mesh, str(target / "m.ply"))  # parent is a file
    with pytest.raises(vdbscan.InputError, match="cannot write mesh format"):
        vdbscan.write_mesh(mesh, str(tmp_path / "m.xyz"))
