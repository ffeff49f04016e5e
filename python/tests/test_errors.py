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


def test_hostile_calls_raise_and_never_crash(tmp_path):
    garbage = tmp_path / "garbage"
    garbage.write_bytes(b"\x00\xff not a file of any format \x01" * 40)
    for suffix, reader in ((".vdb", vdbscan.Workspace.load), (".ply", vdbscan.read_mesh),
                           (".nrrd", vdbscan.read_volume)):
        path = tmp_path / ("garbage" + suffix)
        path.write_bytes(garbage.read_bytes())
        with pytest.raises(vdbscan.Error, match="garbage"):
            reader(str(path))
    # A raw volume larger than its file, a dense copy too large to allocate, an empty axis.
    with pytest.raises(vdbscan.Error, match="garbage"):
        vdbscan.read_volume(str(garbage), raw_dims=(100, 100, 100), raw_type="uint8", spacing=(1, 1, 1))
    grid = vdbscan.Grid.from_numpy(np.ones((2, 2, 2), dtype=np.float32))
    with pytest.raises(vdbscan.InputError, match="too large"):
        grid.to_numpy(bbox=((0, 0, 0), (100000, 100000, 100000)))
    with pytest.raises(vdbscan.InputError, match="empty or too large dimension"):
        vdbscan.Grid.from_numpy(np.zeros((0, 3, 3), dtype=np.float32))
    # A mesh made inconsistent one array at a time is refused wherever it is used.
    mesh = vdbscan.Mesh(np.eye(3), faces=np.array([[0, 1, 2]], dtype=np.int32))
    mesh.vertices = np.zeros((2, 3))  # the face now names vertex 2 of 2
    for call in (mesh.triangulate, lambda: vdbscan.write_mesh(mesh, str(tmp_path / "m.ply")),
                 lambda: vdbscan.icp(np.zeros((3, 3)), mesh),
                 lambda: vdbscan.inspect(mesh, mesh)):
        with pytest.raises(vdbscan.InputError, match="out of range|index"):
            call()
    assert not (tmp_path / "m.ply").exists()
    # Wrong Python types are TypeErrors from the binding layer, not crashes.
    with pytest.raises(TypeError):
        vdbscan.mesh_volume(np.zeros((4, 4, 4)), iso="high")
    with pytest.raises(TypeError):
        vdbscan.Workspace.load(None)
    with pytest.raises(vdbscan.InputError, match="must be a NumPy array"):
        vdbscan.Mesh([[0.0, 0.0, 0.0]])
