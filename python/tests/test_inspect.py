"""ICP and inspection on a scene moved by a known rigid transform."""
import json

import numpy as np

import vdbscan
from conftest import run_cli


def rotation(axis, deg):
    """Rodrigues: rotation by `deg` about `axis`."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    t = np.radians(deg)
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def moved_part():
    # The block with a dent has no symmetry ICP could slide along.
    cad = vdbscan.make_scene("box-dent")
    cad.triangulate()
    t = np.eye(4)
    t[:3, :3] = rotation((1, 2, 3), 3.0)
    t[:3, 3] = [0.01, -0.005, 0.002]
    vertices = cad.vertices @ t[:3, :3].T + t[:3, 3]
    moved = vdbscan.Mesh(np.ascontiguousarray(vertices), faces=cad.faces)
    return cad, moved, t


def test_icp_recovers_a_known_motion():
    cad, moved, t = moved_part()
    summary = {}
    cad_from_moved = vdbscan.icp(moved, cad, summary=summary)
    assert cad_from_moved.shape == (4, 4)
    # Exact correspondences exist: the recovered transform is the inverse within 1e-6.
    assert np.allclose(cad_from_moved @ t, np.eye(4), atol=1e-6)
    assert summary["termination"] == "converged"


def test_inspection_of_the_moved_scene_finds_no_deviation():
    cad, moved, t = moved_part()
    summary = {}
    result = vdbscan.inspect(moved, cad, summary=summary)
    assert np.allclose(result.cad_from_reconstruction @ t, np.eye(4), atol=1e-6)
    d = result.signed_distance
    assert d.shape == (len(result.cad.vertices),)
    size = np.linalg.norm(np.subtract(*cad.bounds()))
    assert np.nanmax(np.abs(d)) < 1e-6 * size
    assert summary["registered"] is True


def test_inspection_equals_vdbscan_inspect(tmp_path):
    cad, moved, t = moved_part()
    path = tmp_path / "moved.ply"
    vdbscan.write_mesh(moved, str(path), double_precision=True)  # the same numbers for both
    summary = {}
    result = vdbscan.inspect(moved, cad, summary=summary)
    report = tmp_path / "report.json"
    run_cli("inspect", path, "box-dent", "--out", tmp_path / "out", "--json", report)
    cli = json.loads(report.read_text())["summary"]["inspection"]
    # The same registration (to rounding: the CAD is triangulated here, inside the command
    # there) and the same deviation statistics per vertex class.
    assert np.allclose(result.cad_from_reconstruction, cli["cad_from_reconstruction"], rtol=0, atol=1e-12)
    assert summary["registered"] == cli["registered"] is True
    assert summary["cad_vertices"] == cli["cad_vertices"]
    for name, stats in cli["classes"].items():
        assert summary["classes"][name]["count"] == stats["count"], name
        assert abs(summary["classes"][name]["max_abs"] - stats["max_abs"]) < 1e-12, name


def test_inspection_arrays_are_read_only_views_of_the_result():
    cad, moved, _ = moved_part()
    result = vdbscan.inspect(moved, cad)
    d = result.signed_distance
    assert np.shares_memory(d, result.signed_distance) and not d.flags.writeable
    classes = result.classes
    assert classes.dtype == np.int32 and classes.shape == d.shape == (len(result.cad.vertices),)
    assert set(np.unique(classes)) <= {0, 1, 2, 3}
    del result  # the views hold the result
    assert np.nanmax(np.abs(d)) < 1e-6
