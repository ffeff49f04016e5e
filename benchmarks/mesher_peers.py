#!/usr/bin/python3
"""Peers of the dual marching cubes mesher on the volumes of bench_mesher.cc.

VTK vtkFlyingEdges3D (1 and 2 threads), VTK vtkMarchingCubes, scikit-image marching_cubes
(default 'lewiner'), at the issue's iso values and at iso + 0.5, from the same in-memory
dense array. For each output: time (best of 3), triangle count, and whether it is closed
(no edge with one face) and edge-manifold (no edge with three or more faces).

Run with Debian's python (it has python3-vtk9 and python3-skimage):
    VDBSCAN_DATA=/work/shared/data /usr/bin/python3 benchmarks/mesher_peers.py
"""
import os
import sys
from peers_common import best_of

import numpy as np


def synthetic():
    # Same formula as makeSynthetic() in bench_mesher.cc; array index [z, y, x].
    z, y, x = np.meshgrid(np.arange(256.0), np.arange(256.0), np.arange(256.0), indexing="ij")
    px, py, pz = x - 127.5, y - 127.5, z - 127.5
    torus = np.hypot(np.hypot(px, py) - 70.0, pz) - 25.0
    ball1 = np.sqrt((px - 40) ** 2 + (py + 30) ** 2 + (pz - 60) ** 2) - 35.0
    ball2 = np.sqrt((px + 50) ** 2 + (py - 45) ** 2 + (pz + 55) ** 2) - 28.0
    d = np.minimum(torus, np.minimum(ball1, ball2))
    return (1000.0 / (1.0 + np.exp(d))).astype(np.float32), (1.0, 1.0, 1.0), 500.0


def cthead(root):
    folder = os.path.join(root, "ct", "CThead")
    if not os.path.isdir(folder):
        return None
    slices = [np.fromfile(os.path.join(folder, "CThead.%d" % (k + 1)), dtype=">i2").reshape(256, 256)
              for k in range(113)]
    return np.stack(slices).astype(np.float32), (2.0, 1.0, 1.0), 1590.0  # spacing z, y, x


def check(faces):
    """(closed, edge-manifold, boundary edges, non-manifold edges) of a triangle list."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    key = e[:, 0] * (int(f.max()) + 1) + e[:, 1]
    _, counts = np.unique(key, return_counts=True)
    boundary = int((counts == 1).sum())
    nonmanifold = int((counts > 2).sum())
    return boundary == 0, nonmanifold == 0, boundary, nonmanifold


def vtk_runs(vol, spacing, iso):
    import vtk
    from vtk.util import numpy_support

    img = vtk.vtkImageData()
    nz, ny, nx = vol.shape
    img.SetDimensions(nx, ny, nz)
    img.SetSpacing(spacing[2], spacing[1], spacing[0])
    arr = numpy_support.numpy_to_vtk(vol.ravel(order="C"), deep=True, array_type=vtk.VTK_FLOAT)
    img.GetPointData().SetScalars(arr)

    def tris(poly):
        cells = numpy_support.vtk_to_numpy(poly.GetPolys().GetData())
        return cells.reshape(-1, 4)[:, 1:]

    rows = []
    for threads in (1, 2):
        vtk.vtkSMPTools.Initialize(threads)

        def fe():
            f = vtk.vtkFlyingEdges3D()
            f.SetInputData(img)
            f.SetValue(0, iso)
            f.ComputeNormalsOff()
            f.ComputeGradientsOff()
            f.ComputeScalarsOff()
            f.Update()
            return f.GetOutput()

        t, out = best_of(fe)
        rows.append(("VTK vtkFlyingEdges3D (backend %s)" % vtk.vtkSMPTools.GetBackend(), threads, t, tris(out)))

    def mc():
        m = vtk.vtkMarchingCubes()
        m.SetInputData(img)
        m.SetValue(0, iso)
        m.ComputeNormalsOff()
        m.ComputeScalarsOff()
        m.Update()
        return m.GetOutput()

    t, out = best_of(mc)
    rows.append(("VTK vtkMarchingCubes", 1, t, tris(out)))
    return rows


def skimage_runs(vol, spacing, iso):
    from skimage import measure

    t, (verts, faces, _, _) = best_of(lambda: measure.marching_cubes(vol, iso, spacing=spacing))
    return [("scikit-image marching_cubes (lewiner)", 1, t, faces)]


def main():
    root = os.environ.get("VDBSCAN_DATA", os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data"))
    volumes = [("synthetic 256^3", synthetic())]
    ct = cthead(root)
    if ct is None:
        print("CThead not found under %s: skipped" % root, file=sys.stderr)
    else:
        volumes.append(("CThead", ct))
    print("| volume | iso | method | threads | time (ms) | triangles | closed | edge-manifold | boundary edges | non-manifold edges |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, (vol, spacing, iso) in volumes:
        for level in (iso, iso + 0.5):
            for method, threads, t, faces in vtk_runs(vol, spacing, level) + skimage_runs(vol, spacing, level):
                closed, manifold, nb, nm = check(faces)
                print("| %s | %g | %s | %d | %.1f | %d | %s | %s | %d | %d |" % (
                    name, level, method, threads, 1000 * t, len(faces), "yes" if closed else "no",
                    "yes" if manifold else "no", nb, nm))
            sys.stdout.flush()


if __name__ == "__main__":
    main()
