#!/usr/bin/python3
"""Peer of the TSDF integration of bench_fusion.cc (BM_IntegrateTsdf): Open3D's
ScalableTSDFVolume on the same eight 320 x 240 depth views of `city` (the 3DMatch folder
bench_fusion writes to /tmp/vdbscan_bench_fusion_city), the same voxel size (1 mm) and
truncation (3 mm), no colour. Open3D integrates serially per frame (its own threads inside);
reported: best of 3 wall time for all eight frames, rays (returns), scans and rays per second,
and the active voxels of the result.

Run bench_fusion first (it writes the folder), then with Debian's python (python3-open3d):
    /usr/bin/python3 benchmarks/fusion_peers.py
"""
import glob
import os
import sys

import numpy as np
from peers_common import best_of

FOLDER = "/tmp/vdbscan_bench_fusion_city"
VOXEL = 0.001
TRUNCATION = 3 * VOXEL


def main():
    import open3d as o3d

    if not os.path.isfile(os.path.join(FOLDER, "camera-intrinsics.txt")):
        sys.exit("fusion_peers: %s missing; run build/benchmarks/bench_fusion first" % FOLDER)
    K = np.loadtxt(os.path.join(FOLDER, "camera-intrinsics.txt"))
    depths = sorted(glob.glob(os.path.join(FOLDER, "seq-01", "frame-*.depth.png")))
    frames = []
    returns = 0
    for path in depths:
        depth = o3d.io.read_image(path)
        arr = np.asarray(depth)
        returns += int(np.count_nonzero(arr))
        h, w = arr.shape
        colour = o3d.geometry.Image(np.zeros((h, w, 3), dtype=np.uint8))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            colour, depth, depth_scale=1000.0, depth_trunc=100.0, convert_rgb_to_intensity=False)
        pose = np.loadtxt(path.replace(".depth.png", ".pose.txt"))
        frames.append((rgbd, np.linalg.inv(pose), w, h))
    _, _, w, h = frames[0]
    intr = o3d.camera.PinholeCameraIntrinsic(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])

    def run():
        vol = o3d.pipelines.integration.ScalableTSDFVolume(
            voxel_length=VOXEL, sdf_trunc=TRUNCATION,
            color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor)
        for rgbd, extrinsic, _, _ in frames:
            vol.integrate(rgbd, intr, extrinsic)
        return vol

    seconds, vol = best_of(run)
    voxels = len(vol.extract_voxel_point_cloud().points)
    print("open3d ScalableTSDFVolume %s: %d scans, %d rays, %.1f ms, %.3g rays/s, %.3g scans/s, "
          "%d voxels with a point" % (o3d.__version__, len(frames), returns, 1e3 * seconds,
                                     returns / seconds, len(frames) / seconds, voxels))


if __name__ == "__main__":
    main()
