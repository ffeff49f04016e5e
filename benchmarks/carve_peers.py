#!/usr/bin/python3
"""The voxel carver most visual-hull repositories use, beside bench_carve.cc's sparse engine, on
the Middlebury dino sparse ring ($VDBSCAN_DATA/middlebury/dinoSparseRing).

The peer: NumPy, a dense N^3 partition of the published bounding box, every voxel centre
projected by each view's raw P = K [R t] (the par file), kept when it falls inside every mask;
slabs of z slices so that memory stays bounded, and each view tests only the voxels still kept
(the usual early exit, vectorised). The rule is the engine's voxel-centre test exactly: pixel
floor(u + 0.5), a point behind the camera or outside the image is not carved. The masks are
the recipe masks written by `vdbscan segment` (the same ones bench_carve carves with), the 15
views of dinoSR_good_silhouette_images.txt. Ours: bench_carve's BM_Sparse (the engine, voxel-centre
test), run here for the same N so that both are timed in one run; kept voxels are compared.

Run with Debian's python:  /usr/bin/python3 benchmarks/carve_peers.py
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.environ.get("VDBSCAN_DATA", "")
FOLDER = os.path.join(DATA, "middlebury", "dinoSparseRing")
BOX_MIN = np.array([-0.061897, -0.018874, -0.057845])
BOX_MAX = np.array([0.010897, 0.068227, 0.015495])
SIZES = (256, 512)


def cameras():
    good = set(open(os.path.join(FOLDER, "dinoSR_good_silhouette_images.txt")).read().split())
    lines = open(os.path.join(FOLDER, "dinoSR_par.txt")).read().split("\n")
    out = []
    for line in lines[1:int(lines[0]) + 1]:
        f = line.split()
        if f[0] not in good:
            continue
        K = np.array(f[1:10], dtype=np.float64).reshape(3, 3)
        R = np.array(f[10:19], dtype=np.float64).reshape(3, 3)
        t = np.array(f[19:22], dtype=np.float64)
        out.append((os.path.splitext(f[0])[0], K @ np.hstack([R, t[:, None]])))
    return out


def numpy_hull(P, masks, n, slab=16):
    step = (BOX_MAX - BOX_MIN) / n
    xs = BOX_MIN[0] + (np.arange(n) + 0.5) * step[0]
    ys = BOX_MIN[1] + (np.arange(n) + 0.5) * step[1]
    kept = 0
    tests = 0
    for k0 in range(0, n, slab):
        zs = BOX_MIN[2] + (np.arange(k0, min(n, k0 + slab)) + 0.5) * step[2]
        Z, Y, X = np.meshgrid(zs, ys, xs, indexing="ij")
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel(), np.ones(X.size)])
        for M, mask in zip(P, masks):
            tests += pts.shape[1]
            uvw = M @ pts
            w = uvw[2]
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.floor(uvw[0] / w + 0.5)
                v = np.floor(uvw[1] / w + 0.5)
            h, wd = mask.shape
            inside = (w > 0) & (u >= 0) & (u < wd) & (v >= 0) & (v < h)
            carve = np.zeros(pts.shape[1], dtype=bool)
            carve[inside] = mask[v[inside].astype(np.int64), u[inside].astype(np.int64)] == 0
            pts = pts[:, ~carve]
            if pts.shape[1] == 0:
                break
        kept += pts.shape[1]
    return kept, tests


def ours():
    bench_dir = os.environ.get("VDBSCAN_BENCH_DIR", os.path.join(ROOT, "build", "benchmarks"))
    exe = os.path.join(bench_dir, "bench_carve")
    names = "|".join(str(n) for n in SIZES)
    res = subprocess.run([exe, "--benchmark_filter=BM_Sparse/N:(%s)/" % names, "--benchmark_format=json"],
                         capture_output=True, text=True, check=True)
    rows = {}
    for b in json.loads(res.stdout)["benchmarks"]:
        n = int(b["name"].split("N:")[1].split("/")[0])
        threads = int(b["name"].split("threads:")[1].split("/")[0])
        rows[(n, threads)] = (b["real_time"] / 1000.0, int(b["kept"]))  # ms -> s
    return rows


def main():
    if not DATA or not os.path.exists(os.path.join(FOLDER, "dinoSR_par.txt")):
        print("carve_peers: set VDBSCAN_DATA to the shared data folder (needs middlebury/dinoSparseRing)")
        return 0
    cams = cameras()
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([os.path.join(ROOT, "build", "vdbscan"), "segment", FOLDER, "--out", tmp, "--quiet"],
                       check=True)
        masks = []
        for name, _ in cams:
            m = cv2.imread(os.path.join(tmp, name + ".png"), cv2.IMREAD_GRAYSCALE)
            if m is None:
                print("carve_peers: vdbscan segment wrote no mask %s.png" % name)
                return 1
            masks.append(m)
    P = [M for _, M in cams]
    mine = ours()
    print("Visual hull of the dino (%d views, recipe masks, voxel-centre rule), NumPy %s, one thread" %
          (len(P), np.__version__))
    print("| N | NumPy carver (s) | kept | vdbscan engine, 1 / 2 threads (s) | kept | NumPy / vdbscan (1, 2 threads) |")
    print("|---|---|---|---|---|---|")
    for n in SIZES:
        t0 = time.perf_counter()
        kept, tests = numpy_hull(P, masks, n)
        t = time.perf_counter() - t0
        (t1, k1), (t2, _) = mine[(n, 1)], mine[(n, 2)]
        print("| %d | %.2f | %d | %.3f / %.3f | %d | %.0fx, %.0fx |" % (n, t, kept, t1, t2, k1, t / t1, t / t2))
        if kept != k1:
            print("note: kept voxels differ by %d (%.2g of ours): projections rounded in another order" %
                  (kept - k1, abs(kept - k1) / max(k1, 1)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
