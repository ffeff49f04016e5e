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


def test_open_dataset_gives_the_simulated_cameras(sphere_dataset):
    ds = vdbscan.open_dataset(str(sphere_dataset))
    assert len(ds["images"]) == len(ds["masks"]) == len(ds["cameras"]) == 12
    assert ds["units"] == "m" and ds["good_views"] == list(range(12))
    normal, offset = ds["support_plane"]
    assert np.array_equal(normal, [0, 0, 1])
    truth = vdbscan.read_mesh(str(sphere_dataset / "ground_truth.ply"))
    lo, hi = truth.bounds()
    centre = np.append((lo + hi) / 2, 1.0)
    for camera in ds["cameras"]:
        # The simulator's ring: f = 200 px, principal point at the image centre, every camera
        # aimed at the object's centre, which projects onto the principal point.
        assert np.array_equal(camera["K"], [[200, 0, 79.5], [0, 200, 59.5], [0, 0, 1]])
        assert (camera["width"], camera["height"]) == (160, 120)
        x = camera["K"] @ (camera["cam_from_world"] @ centre)[:3]
        assert np.allclose(x[:2] / x[2], [79.5, 59.5], atol=1e-9)
    image = vdbscan.read_image(ds["images"][0])
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8


def test_segmentation_finds_the_exact_masks_up_to_their_edge(sphere_dataset):
    # The sphere on a black (0) backdrop, thresholded at 0.05 (13 of 255: below the darkest
    # shading of the lit sphere, about 40) without clean-up: only the antialiased pixels along
    # the silhouette's edge (supersampled renders) may differ from the exact masks.
    ds = vdbscan.open_dataset(str(sphere_dataset))
    summary = {}
    masks = vdbscan.segment(str(sphere_dataset), threshold=0.05, dilate=0, erode=0, summary=summary)
    assert len(masks) == 12 and summary["status"] == "ok"
    for mask, path in zip(masks, ds["masks"]):
        truth = vdbscan.read_image(path, grey=True) > 0
        assert mask.shape == truth.shape and set(np.unique(mask)) <= {0, 255}
        padded = np.pad(truth, 1, mode="edge")
        edge = np.zeros_like(truth)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                edge |= padded[1 + di:padded.shape[0] - 1 + di, 1 + dj:padded.shape[1] - 1 + dj] != truth
        wrong = (mask > 0) != truth
        assert np.all(edge[wrong]), "every differing pixel lies on the silhouette's edge"
        assert wrong.sum() < 0.03 * truth.sum()


def test_segment_equals_vdbscan_segment_on_the_dino(tmp_path):
    dino = data_path("middlebury/dinoSparseRing")
    masks = vdbscan.segment(dino, out=str(tmp_path / "py"))
    run_cli("segment", dino, "--out", tmp_path / "cli")
    names = sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert len(names) == len(masks) == 16 and names == sorted(p.name for p in (tmp_path / "py").iterdir())
    for name, mask in zip(names, masks):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
        assert np.array_equal(vdbscan.read_image(str(tmp_path / "cli" / name), grey=True), mask)


def test_stray_pieces_as_vdbscan_hull(tmp_path):
    # 8 views in the sphere's centre plane leave pieces that only 4 of the 8 views see
    # (tests/carve/test_visual_hull.cc); the default drops them, stray_view_fraction=0 keeps them,
    # both as `vdbscan hull` with the same flag.
    folder = tmp_path / "ring8"
    vdbscan.simulate_turntable("sphere", str(folder), views=8, width=160, height=120, focal_px=200.0,
                               elevation_deg=0.0)
    for fraction in (None, 0.0):
        summary = {}
        kw = {} if fraction is None else {"stray_view_fraction": fraction}
        solid = vdbscan.visual_hull(str(folder), resolution=64, summary=summary, **kw)
        out = tmp_path / f"hull{fraction}.vdb"
        flags = [] if fraction is None else ["--stray-view-fraction", fraction]
        run_cli("hull", folder, "--resolution", 64, *flags, "--out", out)
        cli = vdbscan.Workspace.load(str(out))["solid"]
        assert cli.active_voxel_count == solid.active_voxel_count
        if fraction is None:
            assert summary["stray_pieces"] >= 4 and summary["stray_most_views"] == 4
            assert summary["best_piece_views"] == 8
            assert summary["pieces"] == 1
        else:
            # The pieces stay (and the automatic box grows around them).
            assert summary["stray_pieces"] == 0 and summary["pieces"] >= 2
