"""Zero-copy at the NumPy boundary: a Mesh's arrays are views tied to the mesh's lifetime (and
the mesh refuses to resize under them); float32 volumes go in without a copy and give what the
copying path gives."""
import gc

import numpy as np
import pytest

import vdbscan


def pyramid():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]], dtype=np.float64)
    faces = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]], dtype=np.int32)
    quads = np.array([[3, 2, 1, 0]], dtype=np.int32)
    return vdbscan.Mesh(vertices, faces=faces, quads=quads, face_labels=np.arange(4, dtype=np.int32),
                        quad_labels=np.array([9], dtype=np.int32),
                        colors=np.full((5, 3), 7, dtype=np.uint8))


def test_mesh_arrays_are_views_of_the_mesh():
    mesh = pyramid()
    a, b = mesh.vertices, mesh.vertices
    assert np.shares_memory(a, b), "two reads see the same memory: no copy"
    assert np.shares_memory(mesh.faces, mesh.faces) and np.shares_memory(mesh.face_labels, mesh.face_labels)
    a[4, 2] = 2.5  # vertices, normals, colours and labels are writable views
    assert mesh.vertices[4, 2] == 2.5 and mesh.bounds()[1][2] == 2.5
    mesh.colors[0] = (1, 2, 3)
    assert mesh.colors[0].tolist() == [1, 2, 3]
    # Index arrays are read-only: an index out of range would break the mesh behind its back.
    with pytest.raises(ValueError, match="read-only"):
        mesh.faces[0, 0] = 99
    with pytest.raises(ValueError, match="read-only"):
        mesh.quads[0, 0] = 99
    assert mesh.faces.shape == (4, 3) and mesh.quads.shape == (1, 4) and mesh.face_labels.shape == (4,)
    assert mesh.normals.shape == (0, 3) and mesh.quad_labels.shape == (1,)


def test_a_view_keeps_its_mesh_alive():
    vertices = vdbscan.make_scene("sphere").vertices  # the mesh has no other reference
    gc.collect()
    junk = [np.ones(len(vertices) * 3) for _ in range(20)]  # reuse of freed memory would show
    r = np.linalg.norm(vertices - vertices.mean(axis=0), axis=1)
    assert np.allclose(r, r.max(), rtol=1e-6), "still the sphere's vertices"
    del junk
    # A view of a mesh that is a member of a result (Inspection.cad) keeps the result alive.
    cad = vdbscan.make_scene("box-dent")
    cad.triangulate()
    expected = np.array(cad.vertices)
    measured = vdbscan.inspect(cad, cad, register=False).cad.vertices
    gc.collect()
    junk = [np.ones(len(measured) * 3) for _ in range(20)]
    assert np.array_equal(measured, expected)
    del junk


def test_a_viewed_mesh_refuses_to_resize():
    mesh = pyramid()
    view = mesh.faces
    with pytest.raises(BufferError, match="1 NumPy array"):
        mesh.triangulate()
    with pytest.raises(BufferError, match="still view its data"):
        mesh.vertices = np.zeros((5, 3))
    assert len(mesh.quads) == 1 and np.array_equal(view, mesh.faces)
    copy = np.array(view)  # a copy does not hold the mesh
    del view
    mesh.triangulate()
    assert len(mesh.quads) == 0 and len(mesh.faces) == 6 and np.array_equal(mesh.faces[:4], copy)
    mesh.vertices = mesh.vertices + 1.0  # the temporary view is gone before the assignment
    assert mesh.vertices.min() == 1.0


def test_float32_volumes_go_in_without_a_copy_and_equal_the_copying_path():
    n = 24
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    sdf = np.sqrt((i - 11.3) ** 2 + (j - 12.1) ** 2 + (k - 10.7) ** 2) - 8.0
    sdf[2:5, 3:9, 14:16] -= 4.0  # no symmetry between the axes
    reference = vdbscan.mesh_volume(sdf)  # float64, C order: converted and transposed
    for volume in (np.asfortranarray(sdf, dtype=np.float32), np.ascontiguousarray(sdf, dtype=np.float32)):
        volume.setflags(write=False)  # read in place, never written
        mesh = vdbscan.mesh_volume(volume)
        f32 = vdbscan.mesh_volume(sdf.astype(np.float32))
        assert np.array_equal(mesh.quads, f32.quads) and np.array_equal(mesh.vertices, f32.vertices)
        assert len(mesh.quads) == len(reference.quads)
        grid = vdbscan.Grid.from_numpy(volume)
        assert np.array_equal(grid.to_numpy(), sdf.astype(np.float32))
    with pytest.raises(vdbscan.InputError, match=r"sample \(3, 4, 5\) is not finite"):
        bad = np.asfortranarray(sdf, dtype=np.float32)
        bad[3, 4, 5] = np.inf
        vdbscan.Grid.from_numpy(bad)
