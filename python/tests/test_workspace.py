"""Workspaces and grids: NumPy in, .vdb out and back, dense copies of index boxes."""
import numpy as np

import vdbscan


def test_grid_from_numpy_round_trips_through_a_workspace_file(tmp_path):
    rng = np.random.default_rng(7)
    values = rng.uniform(1.0, 5.0, size=(9, 7, 5)).astype(np.float32)
    grid = vdbscan.Grid.from_numpy(values, spacing=(0.5, 0.5, 0.5), origin=(1.0, 2.0, 3.0))
    assert grid.type == "float" and grid.active_voxel_count == values.size
    assert grid.voxel_size == (0.5, 0.5, 0.5)
    assert grid.index_to_world((2, 0, 4)) == (2.0, 2.0, 5.0)
    ws = vdbscan.Workspace(0.5, origin=(1.0, 2.0, 3.0))
    ws.insert("density", grid)
    ws.set_meta("units", "mm")
    path = str(tmp_path / "ws.vdb")
    ws.save(path)
    back = vdbscan.Workspace.load(path)
    assert back.names() == ["density"] and "density" in back
    assert back.meta["units"] == "mm"
    dense = back["density"].to_numpy()
    assert dense.dtype == np.float32 and np.array_equal(dense, values)
    # An explicit box: inclusive corners, samples outside the data are the background (0).
    part = back["density"].to_numpy(bbox=((1, 2, 3), (9, 3, 4)))
    assert part.shape == (9, 2, 2)
    assert np.array_equal(part[:8], values[1:9, 2:4, 3:5])
    assert np.all(part[8] == 0)


def test_mesh_grid_of_a_level_set_equals_mesh_volume():
    n, r = 24, 7.0
    c = (n - 1) / 2
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    sdf = (np.sqrt((i - c) ** 2 + (j - c) ** 2 + (k - c) ** 2) - r).astype(np.float32)
    grid = vdbscan.Grid.from_numpy(sdf, background=100.0)
    a = vdbscan.mesh_grid(grid)
    b = vdbscan.mesh_volume(sdf)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.quads, b.quads)
