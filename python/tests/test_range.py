"""Range scans from Python: simulate, fuse and plan; the same results as `vdbscan simulate range`,
`vdbscan fuse` and `vdbscan plan` on the same input, and the fused sphere against its geometry."""
import filecmp
import json
import os

import numpy as np
import pytest

import vdbscan
from conftest import run_cli

CITY = dict(views=4, width=160, height=120, focal_px=150.0)


def city_cli_flags():
    return ["--views", CITY["views"], "--width", CITY["width"], "--height", CITY["height"], "--focal",
            CITY["focal_px"]]


@pytest.fixture(scope="module")
def city(tmp_path_factory):
    """The city scene (three boxes hiding each other) seen by 4 depth cameras, fused by the
    command line at resolution 48: (scan folder, fuse output folder)."""
    root = tmp_path_factory.mktemp("city")
    scans = root / "scans"
    vdbscan.simulate_range("city", str(scans), **CITY)
    run_cli("fuse", scans, "--resolution", 48, "--out", root / "fused", "--no-view")
    return scans, root / "fused"


def files_under(folder):
    return sorted(os.path.relpath(os.path.join(d, f), folder) for d, _, fs in os.walk(folder) for f in fs)


def test_simulate_range_writes_what_the_command_line_writes(city, tmp_path):
    scans, _ = city
    run_cli("simulate", "range", "--scene", "city", *city_cli_flags(), "--out", tmp_path / "cli")
    names = files_under(scans)
    assert names == files_under(tmp_path / "cli")
    assert "seq-01/frame-000003.depth.png" in names and "camera-intrinsics.txt" in names
    # Byte for byte: the depth PNGs, the poses, the intrinsics and the ground truth.
    match, mismatch, errors = filecmp.cmpfiles(scans, tmp_path / "cli", names, shallow=False)
    assert mismatch == [] and errors == [] and len(match) == len(names)


def test_fuse_equals_vdbscan_fuse(city):
    scans, fused = city
    summary = {}
    result = vdbscan.fuse(str(scans), resolution=48, summary=summary)
    assert result.layout == "3dmatch"
    cli_ws = vdbscan.Workspace.load(str(fused / "workspace.vdb"))
    ws = result.workspace
    assert sorted(ws.names()) == sorted(cli_ws.names()) == ["labels", "solid"]
    # The same voxels: solid and labels, voxel for voxel.
    for name in ("solid", "labels"):
        assert ws[name].active_voxel_count == cli_ws[name].active_voxel_count
        assert ws[name].bbox == cli_ws[name].bbox
        assert np.array_equal(ws[name].to_numpy(), cli_ws[name].to_numpy())
    assert ws.voxel_size == cli_ws.voxel_size and ws.meta["units"] == cli_ws.meta["units"] == "m"
    # The same tagged mesh (the PLY holds float32 vertices) and the same summary figures.
    cli_mesh = vdbscan.read_mesh(str(fused / "mesh.ply"))
    assert np.array_equal(cli_mesh.quads, result.mesh.quads)
    assert np.array_equal(cli_mesh.quad_labels, result.mesh.quad_labels)
    assert np.array_equal(cli_mesh.vertices, result.mesh.vertices.astype(np.float32).astype(np.float64))
    report = json.loads((fused / "report.json").read_text())["summary"]
    for key in ("free_voxels", "occupied_voxels", "unknown_voxels", "volume_voxels", "faces", "imaged_area",
                "occlusion_area"):
        assert summary[key] == report[key], key
    assert [s["voxels_carved"] for s in summary["scans"]] == [s["voxels_carved"] for s in report["scans"]]
    # Labels: free + occupied + unknown is the working volume.
    labels = ws["labels"].to_numpy()
    counts = [int(np.sum(labels == v)) for v in (1, 2, 0)]
    assert counts == [summary["free_voxels"], summary["occupied_voxels"], summary["unknown_voxels"]]
    assert set(np.unique(result.mesh.quad_labels)) == {0, 1}


def test_scans_added_twice_carve_nothing_more(city):
    scans, _ = city
    first = vdbscan.fuse(str(scans), resolution=48)
    summary = {}
    again = vdbscan.fuse(str(scans), workspace=first.workspace, summary=summary)
    assert [s["voxels_carved"] for s in summary["scans"]] == [0] * CITY["views"]
    assert np.array_equal(again.workspace["solid"].to_numpy(), first.workspace["solid"].to_numpy())


def test_fused_sphere_holds_the_sphere_and_tags_what_was_seen(tmp_path):
    # Noise-free readings on the scene mesh, stored in millimetres (the 3DMatch PNGs: +-0.5 mm
    # along the ray): every imaged face lies within the tag tolerance (1 voxel) of a reading,
    # so within 1 voxel + 0.5 mm (+ the facet sag of the 64-segment sphere, below 0.1 % of the
    # radius) of the sphere; the solid contains the whole sphere.
    scans = tmp_path / "scans"
    vdbscan.simulate_range("sphere", str(scans), views=3, width=96, height=72, focal_px=90.0)
    truth = vdbscan.read_mesh(str(scans / "ground_truth.ply"))
    lo, hi = truth.bounds()
    centre, radius = (lo + hi) / 2, (hi - lo).max() / 2
    # The working box: the sphere and a margin (the automatic one, the returns' bounds, leaves
    # out the bottom no camera sees).
    box = tuple(lo - 0.2 * radius) + tuple(hi + 0.2 * radius)
    result = vdbscan.fuse(str(scans), resolution=40, box=box)
    voxel = result.workspace.voxel_size[0]
    mesh = result.mesh
    imaged = mesh.quads[mesh.quad_labels == 1]
    assert len(imaged) > 0 and np.any(mesh.quad_labels == 0)  # 3 views leave parts unseen
    centroids = mesh.vertices[imaged].mean(axis=1)
    r = np.linalg.norm(centroids - centre, axis=1)
    assert np.abs(r - radius).max() < voxel + 0.5e-3 + 1e-3 * radius
    solid = result.workspace["solid"]
    (i0, j0, k0), _ = solid.bbox
    inside = solid.to_numpy()
    # Index of the voxel holding each ground-truth vertex (voxel centres at integer indices).
    ijk = np.rint((truth.vertices - np.array(solid.index_to_world((0, 0, 0)))) / voxel).astype(int)
    ijk -= (i0, j0, k0)
    assert ijk.min() >= 0 and np.all(ijk < inside.shape)
    assert np.all(inside[ijk[:, 0], ijk[:, 1], ijk[:, 2]])


def test_plan_equals_vdbscan_plan(city, tmp_path):
    _, fused = city
    views = tmp_path / "views.json"
    run_cli("plan", fused / "workspace.vdb", "--mesh", fused / "mesh.ply", "--elevation", "0,90", "--views", 3,
            "--out", views)
    cli = json.loads(views.read_text())
    summary = {}
    ws = vdbscan.Workspace.load(str(fused / "workspace.vdb"))
    mesh = vdbscan.read_mesh(str(fused / "mesh.ply"))
    plan = vdbscan.plan(ws, mesh=mesh, elevation=(0, 90), views=3, summary=summary)
    assert plan["plan_volume"] is None
    for key in ("views", "targets", "unreachable"):
        assert plan[key] == cli[key], key
    assert summary == cli["summary"] | {k: summary[k] for k in summary if k.endswith("seconds")}
    # Ranked by predicted gain, from the upper hemisphere; the floor under the boxes is unreachable.
    gains = [v["predicted_gain"] for v in plan["views"]]
    assert len(gains) == 3 and gains[-1] > 0 and gains == sorted(gains, reverse=True)
    assert all(v["position"][2] >= v["look_at"][2] - 1e-9 for v in plan["views"])
    assert len(plan["unreachable"]) > 0 and summary["unreachable_area"] > 0


def test_plan_volume_and_mask_placement(city):
    _, fused = city
    ws = vdbscan.Workspace.load(str(fused / "workspace.vdb"))
    plan = vdbscan.plan(ws, plan_volume_cells=8, views=2)
    volume = plan["plan_volume"]
    assert volume.type == "float" and 0 < volume.active_voxel_count <= 8 ** 3
    # Visible target area from a cell: at most the whole target area.
    total = sum(t["area"] for t in plan["targets"])
    assert 0 < volume.to_numpy().max() <= total * (1 + 1e-9)
    with pytest.raises(vdbscan.InputError, match="mask: must be a bool grid, got 'plan_volume'"):
        vdbscan.plan(ws, placement="mask", mask=volume)
    with pytest.raises(vdbscan.InputError, match="give mask="):
        vdbscan.plan(ws, placement="mask")
    # One target's own plan volume: a subset of the plan volume's cells, valued at its area;
    # density scoring ranks by a score other than the area.
    name, area = plan["targets"][0]["name"], plan["targets"][0]["area"]
    one = vdbscan.plan(ws, plan_volume_cells=8, views=2, plan_volume_targets=[name])
    grid = one["target_plan_volumes"]["plan_volume_" + name]
    values = grid.to_numpy()
    assert 0 < grid.active_voxel_count <= volume.active_voxel_count
    assert np.allclose(values[values > 0], area, rtol=1e-6)
    dense = vdbscan.plan(ws, views=2, score="density")
    assert dense["views"][0]["score"] != dense["views"][0]["predicted_gain"]
    with pytest.raises(vdbscan.InputError, match="no target 'nothing'"):
        vdbscan.plan(ws, plan_volume_cells=8, plan_volume_targets=["nothing"])


def test_range_errors_are_the_librarys(city, tmp_path):
    scans, fused = city
    with pytest.raises(vdbscan.Error, match="nowhere"):
        vdbscan.fuse(str(tmp_path / "nowhere"))
    with pytest.raises(vdbscan.InputError, match="resolution"):
        vdbscan.fuse(str(scans), resolution=2)
    with pytest.raises(vdbscan.InputError, match="no-return rule"):
        vdbscan.fuse(str(scans), no_return="maybe")
    with pytest.raises(vdbscan.InputError, match="box: must be"):
        vdbscan.fuse(str(scans), box=(0, 0, 0, 1, 1))
    with pytest.raises(vdbscan.InputError, match="not a fused workspace"):
        vdbscan.plan(vdbscan.Workspace())
    ws = vdbscan.Workspace.load(str(fused / "workspace.vdb"))
    with pytest.raises(vdbscan.InputError, match="no face labels"):
        vdbscan.plan(ws, mesh=vdbscan.make_scene("sphere"))
    with pytest.raises(vdbscan.InputError, match="positions: dtype must be float64, got int64"):
        vdbscan.plan(ws, placement="poses", positions=np.zeros((2, 3), dtype=np.int64))
    with pytest.raises(vdbscan.InputError, match="placement"):
        vdbscan.plan(ws, placement="orbit")
    with pytest.raises(vdbscan.InputError, match="views"):
        vdbscan.plan(ws, views=0)


def test_tsdf_fusion_equals_vdbscan_fuse_tsdf(city, tmp_path):
    scans, _ = city
    run_cli("fuse", scans, "--resolution", 48, "--tsdf", "--out", tmp_path / "cli", "--no-view")
    result = vdbscan.fuse(str(scans), resolution=48, tsdf=True)
    cli_ws = vdbscan.Workspace.load(str(tmp_path / "cli" / "workspace.vdb"))
    assert sorted(result.workspace.names()) == sorted(cli_ws.names()) == ["labels", "solid", "tsdf", "tsdf_weight"]
    for name in ("tsdf", "tsdf_weight"):
        assert np.array_equal(result.workspace[name].to_numpy(), cli_ws[name].to_numpy()), name
    # The TSDF is distance / truncation: within [-1, 1].
    assert np.abs(result.workspace["tsdf"].to_numpy()).max() <= 1.0
    cli_mesh = vdbscan.read_mesh(str(tmp_path / "cli" / "mesh.ply"))
    assert np.array_equal(cli_mesh.quads, result.mesh.quads)
    assert np.array_equal(cli_mesh.vertices, result.mesh.vertices.astype(np.float32).astype(np.float64))


def test_plan_from_given_positions_ranks_only_those(city):
    _, fused = city
    ws = vdbscan.Workspace.load(str(fused / "workspace.vdb"))
    centre = np.array(vdbscan.plan(ws, views=1)["views"][0]["look_at"])  # the working box's centre
    positions = centre + np.array([[0.5, 0, 0.3], [-0.5, 0, 0.3], [0, 0.5, 0.3], [0, 0, 0.6]])
    plan = vdbscan.plan(ws, placement="poses", positions=positions, views=4)
    assert 1 <= len(plan["views"]) <= 4
    for view in plan["views"]:
        assert np.min(np.linalg.norm(positions - view["position"], axis=1)) < 1e-12


def test_point_clouds_have_no_free_no_return(tmp_path):
    scans = tmp_path / "clouds"
    vdbscan.simulate_range("sphere", str(scans), views=2, width=48, height=36, focal_px=45.0, format="ply")
    assert (scans / "cloud-000001.ply").exists() and (scans / "cloud-000001.pose.txt").exists()
    assert vdbscan.fuse(str(scans), resolution=16).layout == "ply"
    with pytest.raises(vdbscan.InputError, match="point clouds"):
        vdbscan.fuse(str(scans), no_return="free", max_range=1.0)


def test_simulating_again_replaces_the_scans_and_refuses_other_folders(tmp_path):
    scans = tmp_path / "scans"
    vdbscan.simulate_range("sphere", str(scans), views=4, width=48, height=36, focal_px=45.0)
    vdbscan.simulate_range("sphere", str(scans), views=2, width=48, height=36, focal_px=45.0)
    frames = sorted(p.name for p in (scans / "seq-01").iterdir() if p.name.endswith(".depth.png"))
    assert frames == ["frame-000000.depth.png", "frame-000001.depth.png"]  # no stale frame 2, 3
    summary = {}
    vdbscan.fuse(str(scans), resolution=16, summary=summary)
    assert len(summary["scans"]) == 2
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    with pytest.raises(vdbscan.InputError, match="not empty"):
        vdbscan.simulate_range("sphere", str(other), views=2)
    assert (other / "keep.txt").read_text() == "mine"
