#!/usr/bin/python3
"""Open3D beside bench_inspect.cc, on the point sets and meshes it wrote to $VDBSCAN_BENCH_TMP
(default /tmp/vdbscan-bench-inspect); run bench_inspect first (benchmarks/run.sh inspect does).

ICP: open3d.pipelines.registration.registration_icp, point-to-plane, max correspondence
distance 5, at most 30 iterations (its default criteria), from the identity, with the target
normals bench_inspect wrote (so neither side estimates normals; Open3D's estimate_normals
time is printed apart). Time: best of 3, the k-d tree build included (registration_icp builds
it inside). Both results are then scored the same way: Open3D's evaluate_registration
(inlier RMSE and fitness at distance 5) and the error against the known transform.

Distances: open3d.t.geometry.RaycastingScene.compute_distance (unsigned distance to the
mesh) for the same 1M points on the same 1M-triangle sphere, best of 3, BVH build apart.

Run with Debian's python (python3-open3d):  /usr/bin/python3 benchmarks/inspect_peers.py
"""
import json
import os
from peers_common import best_of

import numpy as np
import open3d as o3d

tmp = os.environ.get("VDBSCAN_BENCH_TMP", "/tmp/vdbscan-bench-inspect")
reg = o3d.pipelines.registration


def rot_deg(T):
    R = T[:3, :3]
    c = np.clip((np.trace(R) - 1) / 2, -1, 1)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return np.degrees(np.arctan2(0.5 * np.linalg.norm(w), c))


def icp():
    src = o3d.io.read_point_cloud(os.path.join(tmp, "icp_source.ply"))
    tgt = o3d.io.read_point_cloud(os.path.join(tmp, "icp_target.ply"))
    if not src.has_points() or not tgt.has_normals():
        print("inspect_peers: run bench_inspect first (no point sets in %s)" % tmp)
        return
    dist = 5.0
    crit = reg.ICPConvergenceCriteria(max_iteration=30)
    t, res = best_of(lambda: reg.registration_icp(src, tgt, dist, np.eye(4), reg.TransformationEstimationPointToPlane(), crit))
    est = o3d.geometry.PointCloud(tgt.points)
    tn, _ = best_of(lambda: est.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30)), 1)
    print("ICP, 100k + 100k points, point-to-plane (Open3D %s, %d OpenMP threads)" % (o3d.__version__, os.cpu_count()))
    print("| implementation | threads | time (s) | iterations | inlier RMSE | fitness | rotation error (deg) | translation error |")
    print("|---|---|---|---|---|---|---|---|")
    rows = []
    truth = None
    for threads in (1, 2):
        path = os.path.join(tmp, "icp_ours_%d.json" % threads)
        if not os.path.exists(path):
            continue
        ours = json.load(open(path))
        T = np.array(ours["target_from_source"])
        truth = np.array(ours["truth"])
        ev = reg.evaluate_registration(src, tgt, dist, T)
        rows.append(("vdbscan alignIcp", threads, ours["seconds"], ours["iterations"], ev.inlier_rmse, ev.fitness, T))
    ev = reg.evaluate_registration(src, tgt, dist, res.transformation)
    rows.append(("Open3D registration_icp", os.cpu_count(), t, "<= 30", ev.inlier_rmse, ev.fitness, res.transformation))
    for name, th, sec, it, rmse, fit, T in rows:
        err = np.linalg.inv(truth) @ T if truth is not None else np.eye(4)
        print("| %s | %s | %.3f | %s | %.5f | %.4f | %.5f | %.5f |" % (name, th, sec, it, rmse, fit, rot_deg(err),
                                                                     np.linalg.norm(T[:3, 3] - truth[:3, 3]) if truth is not None else 0))
    for name, th, sec, *_ in rows[:-1]:
        print("time ratio vdbscan (%s threads) / Open3D: %.2f" % (th, sec / t))
    print("Open3D estimate_normals (30 nearest) on the target: %.3f s" % tn)


def distances():
    mesh_path = os.path.join(tmp, "dist_mesh.ply")
    if not os.path.exists(mesh_path):
        return
    mesh = o3d.io.read_triangle_mesh(mesh_path)
    q = np.asarray(o3d.io.read_point_cloud(os.path.join(tmp, "dist_queries.ply")).points, dtype=np.float32)
    tmesh = o3d.t.geometry.TriangleMesh.from_legacy(mesh)
    tb, scene = best_of(lambda: _scene(tmesh), 1)
    t, d = best_of(lambda: scene.compute_distance(o3d.core.Tensor(q)).numpy())
    print("Distances, %d triangles, %d queries: Open3D RaycastingScene build %.3f s, compute_distance %.3f s "
          "(%.2f M queries/s), mean distance %.6f" % (len(mesh.triangles), len(q), tb, t, len(q) / t / 1e6, d.mean()))


def _scene(tmesh):
    s = o3d.t.geometry.RaycastingScene()
    s.add_triangles(tmesh)
    s.compute_distance(o3d.core.Tensor(np.zeros((1, 3), dtype=np.float32)))  # forces the BVH build
    return s


icp()
distances()
