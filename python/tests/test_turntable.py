"""Turntable: simulate, visual hull and reconstruct; the same results as the command line."""
import json

import numpy as np

import vdbscan
from conftest import data_path, run_cli


def test_visual_hull_equals_vdbscan_hull(sphere_dataset, tmp_path):
    summary = {}
    solid = vdbscan.visual_hull(str(sphere_dataset), resolution=32, summary=summary)
    assert solid.type == "bool"
    out = tmp_path / "hull.vdb"
    run_cli("hull", sphere_dataset, "--resolution", 32, "--out", out)
    cli = vdbscan.Workspace.load(str(out))["solid"]
    assert cli.active_voxel_count == solid.active_voxel_count
    assert cli.bbox == solid.bbox
    assert np.array_equal(cli.to_numpy(), solid.to_numpy())
    assert max(summary["resolution"]) == 32


def test_hull_of_the_sphere_holds_the_sphere(sphere_dataset):
    solid = vdbscan.visual_hull(str(sphere_dataset), resolution=48)
    mesh = vdbscan.mesh_grid(solid, triangles=True)
    truth = vdbscan.read_mesh(str(sphere_dataset / "ground_truth.ply"))
    lo, hi = truth.bounds()
    radius = (hi - lo).max() / 2
    centre = (hi + lo) / 2
    r = np.linalg.norm(mesh.vertices - centre, axis=1)
    voxel = solid.voxel_size[0]
    # A visual hull contains the object: no vertex more than one voxel inside the sphere, and
    # with 12 views at 30 degrees elevation the hull stays within 25 % of the radius outside.
    assert r.min() > radius - 1.5 * voxel
    assert r.max() < 1.25 * radius


def test_reconstruct_equals_vdbscan_reconstruct(sphere_dataset, tmp_path):
    summary = {}
    rec = vdbscan.reconstruct(str(sphere_dataset), resolution=32, summary=summary)
    out = tmp_path / "rec"
    run_cli("reconstruct", sphere_dataset, "--resolution", 32, "--out", out)
    report = json.loads((out / "report.json").read_text())["summary"]
    assert summary["kept_voxels"] == report["kept_voxels"]
    assert summary["mesh"] == report["mesh"]
    cli = vdbscan.read_mesh(str(out / "mesh.ply"))
    assert len(cli.vertices) == len(rec.mesh.vertices) and np.array_equal(cli.faces, rec.mesh.faces)
    assert np.array_equal(cli.colors, rec.mesh.colors)
    assert rec.workspace["solid"].active_voxel_count == summary["kept_voxels"]


def test_dino_hull_from_python():
    dino = data_path("middlebury/dinoSparseRing")
    summary = {}
    solid = vdbscan.visual_hull(dino, resolution=64, summary=summary)
    mesh = vdbscan.mesh_grid(solid, triangles=True)
    lo, hi = mesh.bounds()
    # The published tight box (data/README.md), which a hull contains, within 2 voxels.
    box_lo = np.array([-0.061897, -0.018874, -0.057845])
    box_hi = np.array([0.010897, 0.068227, 0.015495])
    voxel = solid.voxel_size[0]
    assert np.all(lo < box_lo + 2 * voxel) and np.all(hi > box_hi - 2 * voxel)
    assert np.all(hi - lo < 1.5 * (box_hi - box_lo))
