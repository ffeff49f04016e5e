"""ICP and inspection on a scene moved by a known rigid transform."""
import numpy as np

import vdbscan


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
