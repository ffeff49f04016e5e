"""Workspaces and grids: NumPy in, .vdb out and back, dense copies of index boxes."""
import json

import numpy as np

import vdbscan
from conftest import run_cli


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


def test_mesh_grid_equals_vdbscan_mesh_on_a_workspace(tmp_path, sphere_dataset):
    n, r = 24, 7.0
    c = (n - 1) / 2
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    sdf = (np.sqrt((i - c) ** 2 + (j - c) ** 2 + (k - c) ** 2) - r).astype(np.float32)
    ws = vdbscan.Workspace(0.5)
    ws.insert("sdf", vdbscan.Grid.from_numpy(sdf, spacing=(0.5, 0.5, 0.5), background=100.0, name="sdf"))
    path = tmp_path / "ws.vdb"
    ws.save(str(path))
    hull = tmp_path / "hull.vdb"  # a solid (bool grid) as `vdbscan hull` writes it
    run_cli("hull", sphere_dataset, "--resolution", 24, "--out", hull)
    for name, file in (("sdf", path), ("solid", hull)):
        summary = {}
        mesh = vdbscan.mesh_grid(vdbscan.Workspace.load(str(file))[name], summary=summary)
        out, report = tmp_path / f"{name}.ply", tmp_path / f"{name}.json"
        run_cli("mesh", file, "--grid", name, "--out", out, "--json", report)
        cli = vdbscan.read_mesh(str(out))
        assert len(mesh.quads) > 0 and np.array_equal(cli.quads, mesh.quads), name
        assert np.array_equal(cli.vertices, mesh.vertices.astype(np.float32).astype(np.float64)), name
        stats = json.loads(report.read_text())["summary"]
        # The mesher's summary is the report's (the command adds topology, area and volume).
        for key, value in summary.items():
            if "seconds" not in key:
                assert stats[key] == value, (name, key)
