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

Registration from any pose (issue #18's size, the pair BM_InspectFromAnyPose wrote): Open3D's
global pipeline as its tutorial gives it (voxel down-sampling to 1/50 of the diagonal, normals,
FPFH at 5 voxels, RANSAC on feature matches with the mutual filter, 100k iterations at 0.999,
then point-to-plane ICP at 1.5 voxels), one run with the down-sampling included; beside it
`vdbscan inspect --coarse global --min-component 0.01` on the same two PLY files (reading,
registration, deviations and the report; --no-view), and bench_inspect's in-memory time. All
three are scored against the known pose.

Run with Debian's python (python3-open3d):  /usr/bin/python3 benchmarks/inspect_peers.py
"""
import json
import os
import subprocess
import time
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


def any_pose():
    truth_path = os.path.join(tmp, "anypose_truth.json")
    if not os.path.exists(truth_path):
        return
    truth = np.array(json.load(open(truth_path))["recon_from_cad"])
    recon_path, cad_path = os.path.join(tmp, "anypose_recon.ply"), os.path.join(tmp, "anypose_cad.ply")
    rows = []
    ours_path = os.path.join(tmp, "anypose_ours.json")
    if os.path.exists(ours_path):
        ours = json.load(open(ours_path))
        rows.append(("vdbscan inspectMesh (in memory)", ours["threads"], ours["seconds"], ours["rotation_error_deg"],
                     ours["translation_error"], "failed" if ours["failed"] else "ok"))
    exe = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build", "vdbscan")
    if os.path.exists(exe):
        out = os.path.join(tmp, "anypose_cli")
        report = os.path.join(tmp, "anypose_cli.json")
        t0 = time.perf_counter()
        status = subprocess.run([exe, "inspect", recon_path, cad_path, "--coarse", "global", "--min-component", "0.01",
                                 "--out", out, "--no-view", "--quiet", "--json", report]).returncode
        t = time.perf_counter() - t0
        T = np.array(json.load(open(report))["summary"]["inspection"]["cad_from_reconstruction"])
        err = T @ truth
        rows.append(("vdbscan inspect (files to report)", os.cpu_count(), t, rot_deg(err), np.linalg.norm(err[:3, 3]),
                     "exit %d" % status))
    recon = o3d.io.read_triangle_mesh(recon_path)
    cad = o3d.io.read_triangle_mesh(cad_path)
    src = o3d.geometry.PointCloud(recon.vertices)
    tgt = o3d.geometry.PointCloud(cad.vertices)
    diag = np.linalg.norm(tgt.get_max_bound() - tgt.get_min_bound())
    voxel = diag / 50

    def pipeline():
        feats = []
        for pc in (src, tgt):
            down = pc.voxel_down_sample(voxel)
            down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
            f = reg.compute_fpfh_feature(down, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100))
            feats.append((down, f))
        (sd, sf), (td, tf) = feats
        coarse = reg.registration_ransac_based_on_feature_matching(
            sd, td, sf, tf, True, 1.5 * voxel, reg.TransformationEstimationPointToPoint(False), 3,
            [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(1.5 * voxel)],
            reg.RANSACConvergenceCriteria(100000, 0.999))
        tgt.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
        return reg.registration_icp(src, tgt, 1.5 * voxel, coarse.transformation,
                                    reg.TransformationEstimationPointToPlane())

    o3d.utility.random.seed(18)
    t, res = best_of(pipeline, 1)
    err = res.transformation @ truth
    rows.append(("Open3D FPFH + RANSAC + ICP", os.cpu_count(), t, rot_deg(err), np.linalg.norm(err[:3, 3]),
                 "fitness %.3f" % res.fitness))
    print("Registration from any pose: %d-face reconstruction (%d vertices) against a %d-vertex CAD, "
          "known pose (Open3D %s)" % (len(recon.triangles), len(recon.vertices), len(cad.vertices), o3d.__version__))
    print("| implementation | threads | wall (s) | rotation error (deg) | translation error | result |")
    print("|---|---|---|---|---|---|")
    for name, th, sec, deg, dist, res_text in rows:
        print("| %s | %s | %.2f | %.3g | %.3g | %s |" % (name, th, sec, deg, dist, res_text))
    for name, th, sec, *_ in rows[:-1]:
        print("time ratio %s / Open3D: %.2f" % (name, sec / t))


icp()
distances()
any_pose()
