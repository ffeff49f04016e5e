// The dense visual-hull baseline: every voxel centre of an N_x x N_y x N_z partition projected
// into every view, the way common visual-hull codes do it. It is the reference of the sparse
// engine's exactness test (same kept set in VoxelTest::Centre mode) and the benchmark's
// baseline (benchmarks/bench_carve.cc). Compiled and parallel over z slices.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

struct DenseHullOptions {
  /// Stop projecting a voxel at the first view that carves it (the faster common variant);
  /// false projects every voxel into every view.
  bool early_exit = true;
  Parallelism parallelism;  ///< threads, over z slices
  void validate() const {}  ///< every value is valid
};

struct DenseHullResult {
  openvdb::Coord resolution;  ///< N per axis (openvdb::Coord for convenience)
  /// 1 = kept, index i + N_x (j + N_y k).
  std::vector<std::uint8_t> occupancy;
  std::uint64_t kept = 0;         ///< kept voxels
  std::uint64_t projections = 0;  ///< voxel-view projections computed
  double seconds = 0;             ///< wall time of the voxel loop

  bool at(int i, int j, int k) const {
    return occupancy[static_cast<std::size_t>(i) + static_cast<std::size_t>(resolution[0]) *
                                                       (j + static_cast<std::size_t>(resolution[1]) * k)] !=
           0;
  }
};

/// The dense rule: voxel (i, j, k) is centred at X = min + (i + 0.5) (max - min) / N; in
/// view v, with (u, v, w) = P_v [X; 1], it lands on pixel (floor(u/w + 0.5), floor(v/w + 0.5));
/// a view carves it when that pixel is inside the image and background (mask 0); a pixel
/// outside the image or w <= 0 keeps it. `masks` CV_8UC1, `P` the views' projection matrices
/// (no distortion). InputError on empty inputs, a mismatched count or a bad resolution.
DenseHullResult denseVisualHull(const std::vector<cv::Mat>& masks, const std::vector<Matrix34d>& P,
                                const Eigen::Vector3d& world_min, const Eigen::Vector3d& world_max,
                                const openvdb::Coord& resolution, const DenseHullOptions& options = {},
                                Progress* progress = nullptr);

}  // namespace vdbscan
