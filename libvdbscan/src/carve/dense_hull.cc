#include "vdbscan/carve/dense_hull.h"

#include <atomic>
#include <chrono>
#include <cmath>

#include "vdbscan/core/error.h"

namespace vdbscan {

DenseHullResult denseVisualHull(const std::vector<cv::Mat>& masks, const std::vector<Matrix34d>& P,
                                const Eigen::Vector3d& world_min, const Eigen::Vector3d& world_max,
                                const openvdb::Coord& resolution, const DenseHullOptions& options,
                                Progress* progress) {
  options.validate();
  if (masks.empty()) throw InputError("dense hull: zero views");
  if (masks.size() != P.size())
    throw InputError("dense hull: masks and projection matrices differ in number");
  for (std::size_t v = 0; v < masks.size(); ++v) {
    if (masks[v].empty() || masks[v].type() != CV_8UC1 || !masks[v].isContinuous()) {
      throw InputError("dense hull: mask " + std::to_string(v) +
                       " must be a non-empty continuous CV_8UC1 image");
    }
  }
  for (int a = 0; a < 3; ++a) {
    if (resolution[a] < 1) throw InputError("dense hull: resolution must be >= 1");
    if (!(world_max[a] > world_min[a])) throw InputError("dense hull: empty box");
  }
  DenseHullResult r;
  r.resolution = resolution;
  const int nx = resolution[0], ny = resolution[1], nz = resolution[2];
  r.occupancy.assign(static_cast<std::size_t>(nx) * ny * nz, 0);
  const Eigen::Vector3d step = (world_max - world_min).cwiseQuotient(Eigen::Vector3d(nx, ny, nz));
  const int views = static_cast<int>(masks.size());
  // Flat per-view data, so the inner loop reads plain arrays (a fair, compiled baseline).
  struct ViewData {
    double p[12];
    const std::uint8_t* mask;
    int w, h;
  };
  std::vector<ViewData> vd(views);
  for (int v = 0; v < views; ++v) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) vd[v].p[4 * r + c] = P[v](r, c);
    vd[v].mask = masks[v].data;
    vd[v].w = masks[v].cols;
    vd[v].h = masks[v].rows;
  }
  std::atomic<std::uint64_t> kept{0}, projections{0};
  const auto t0 = std::chrono::steady_clock::now();
  parallelForChunks(0, nz, 1, options.parallelism, {progress}, [&](std::int64_t k_begin, std::int64_t k_end) {
    std::uint64_t k_kept = 0, k_proj = 0;
    for (int k = int(k_begin); k != int(k_end); ++k) {
      const double z = world_min.z() + (k + 0.5) * step.z();
      for (int j = 0; j < ny; ++j) {
        const double y = world_min.y() + (j + 0.5) * step.y();
        std::uint8_t* out =
            &r.occupancy[static_cast<std::size_t>(nx) * (j + static_cast<std::size_t>(ny) * k)];
        for (int i = 0; i < nx; ++i) {
          const double x = world_min.x() + (i + 0.5) * step.x();
          bool keep = true;
          for (int v = 0; v < views; ++v) {
            const ViewData& m = vd[v];
            const double* M = m.p;
            ++k_proj;
            const double w = M[8] * x + M[9] * y + M[10] * z + M[11];
            if (w <= 0) continue;
            const double u = M[0] * x + M[1] * y + M[2] * z + M[3];
            const double vv = M[4] * x + M[5] * y + M[6] * z + M[7];
            const double fi = std::floor(u / w + 0.5), fj = std::floor(vv / w + 0.5);
            if (!(fi >= 0 && fi < m.w && fj >= 0 && fj < m.h)) continue;
            if (m.mask[static_cast<std::size_t>(fj) * m.w + static_cast<std::size_t>(fi)] == 0) {
              keep = false;
              if (options.early_exit) break;
            }
          }
          out[i] = keep;
          k_kept += keep;
        }
      }
    }
    kept += k_kept;
    projections += k_proj;
  });
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.kept = kept;
  r.projections = projections;
  return r;
}

}  // namespace vdbscan
