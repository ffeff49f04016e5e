"""NumPy volume -> dual marching cubes -> PLY -> read back, against an analytic sphere."""
import numpy as np
import pytest

import vdbscan


def sphere_sdf(n=40, radius=12.0):
    c = (n - 1) / 2.0
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    return np.sqrt((i - c) ** 2 + (j - c) ** 2 + (k - c) ** 2) - radius, c, radius


def euler_characteristic(faces):
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2), "every edge of a closed manifold mesh has two faces"
    vertices = np.unique(faces).size
    return vertices - len(unique) + len(faces)


def test_sphere_mesh_is_on_the_sphere_and_closed():
    volume, c, r = sphere_sdf()
    summary = {}
    mesh = vdbscan.mesh_volume(volume.astype(np.float32), triangles=True, summary=summary)
    assert mesh.vertices.dtype == np.float64 and mesh.vertices.shape[1] == 3
    assert mesh.faces.dtype == np.int32 and mesh.faces.shape[1] == 3
    assert len(mesh.quads) == 0
    # Vertices are centroids of the edge crossings of an exact distance field: within 0.1
    # voxel of the sphere at radius 12 voxels (chord sag (sqrt(3))^2 / (8 r) = 0.03).
    distance = np.linalg.norm(mesh.vertices - c, axis=1) - r
    assert np.abs(distance).max() < 0.1
    assert euler_characteristic(mesh.faces) == 2
    assert summary["triangles"] == len(mesh.faces)
    assert summary["quads"] == 0
    # Normals point outside.
    radial = (mesh.vertices - c) / np.linalg.norm(mesh.vertices - c, axis=1)[:, None]
    assert np.all(np.sum(radial * mesh.normals, axis=1) > 0.95)


def test_ply_round_trip_is_exact(tmp_path):
    volume, _, _ = sphere_sdf(24, 7.0)
    mesh = vdbscan.mesh_volume(volume, triangles=True)
    path = str(tmp_path / "sphere.ply")
    vdbscan.write_mesh(mesh, path, double_precision=True)
    back = vdbscan.read_mesh(path)
    assert np.array_equal(back.vertices, mesh.vertices)
    assert np.array_equal(back.faces, mesh.faces)
    assert np.array_equal(back.normals, mesh.normals)
    # The default (float) PLY stores what float32 holds, exactly.
    vdbscan.write_mesh(mesh, path)
    back = vdbscan.read_mesh(path)
    assert np.array_equal(back.vertices, mesh.vertices.astype(np.float32).astype(np.float64))
    assert np.array_equal(back.faces, mesh.faces)


def test_colours_labels_and_quads_round_trip(tmp_path):
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]], dtype=np.float64)
    quads = np.array([[3, 2, 1, 0]], dtype=np.int32)
    faces = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]], dtype=np.int32)
    colors = np.arange(15, dtype=np.uint8).reshape(5, 3) * 10
    mesh = vdbscan.Mesh(vertices, faces=faces, quads=quads, colors=colors,
                        face_labels=np.array([1, 2, 3, 4], dtype=np.int32),
                        quad_labels=np.array([7], dtype=np.int32))
    path = str(tmp_path / "pyramid.ply")
    vdbscan.write_mesh(mesh, path, double_precision=True)
    back = vdbscan.read_mesh(path)
    assert np.array_equal(back.vertices, vertices)
    assert np.array_equal(back.colors, colors)
    assert np.array_equal(back.faces, faces)
    assert np.array_equal(back.quads, quads)
    assert np.array_equal(back.face_labels, [1, 2, 3, 4])
    assert np.array_equal(back.quad_labels, [7])


def test_spacing_and_origin_scale_the_index_positions():
    volume, _, _ = sphere_sdf(20, 6.0)
    unit = vdbscan.mesh_volume(volume)
    spacing, origin = (2.0, 1.0, 0.5), (10.0, -3.0, 1.0)
    scaled = vdbscan.mesh_volume(volume / 1.0, spacing=spacing, origin=origin)
    assert np.array_equal(scaled.quads, unit.quads)
    assert np.allclose(scaled.vertices, unit.vertices * spacing + origin, rtol=0, atol=1e-12)


def test_fortran_order_gives_the_same_mesh():
    volume, _, _ = sphere_sdf(20, 6.0)
    volume[3:6, 2:9, 10:12] -= 3.0  # break the symmetry between the axes
    c_mesh = vdbscan.mesh_volume(np.ascontiguousarray(volume))
    f_mesh = vdbscan.mesh_volume(np.asfortranarray(volume))
    assert np.array_equal(c_mesh.vertices, f_mesh.vertices)
    assert np.array_equal(c_mesh.quads, f_mesh.quads)


def test_inside_above_meshes_a_density():
    sdf, c, r = sphere_sdf(30, 9.0)
    density = (1000.0 * (sdf < 0)).astype(np.float32)
    mesh = vdbscan.mesh_volume(density, iso=500.0, inside_above=True, triangles=True)
    distance = np.linalg.norm(mesh.vertices - c, axis=1) - r
    # A step field: crossings half-way between samples, within one voxel of the sphere.
    assert np.abs(distance).max() < 1.0
    assert euler_characteristic(mesh.faces) == 2
