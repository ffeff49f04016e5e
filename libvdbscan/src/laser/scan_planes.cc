#include "vdbscan/laser/scan_planes.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <random>
#include <unordered_map>
#include <unordered_set>

#include "vdbscan/core/error.h"

namespace vdbscan {
namespace {

using Key = std::int64_t;

Key cellKey(const Eigen::Vector3d& p, double cell) {
  const auto c = [&](double v) { return static_cast<std::int64_t>(std::floor(v / cell)) & 0x1FFFFF; };
  return (c(p.x()) << 42) | (c(p.y()) << 21) | c(p.z());
}

Key neighbour(Key k, int dx, int dy, int dz) {
  const auto add = [](std::int64_t v, int d) { return (v + d) & 0x1FFFFF; };
  return (add(k >> 42, dx) << 42) | (add((k >> 21) & 0x1FFFFF, dy) << 21) | add(k & 0x1FFFFF, dz);
}

/// The largest set of `idx` (point indices) connected through adjacent cells.
std::vector<int> largestComponent(const std::vector<Eigen::Vector3d>& pts, const std::vector<int>& idx,
                                  double cell) {
  std::unordered_map<Key, std::vector<int>> cells;
  for (int i : idx) cells[cellKey(pts[i], cell)].push_back(i);
  std::unordered_set<Key> seen;
  std::vector<int> best;
  for (const auto& kv : cells) {
    if (seen.count(kv.first)) continue;
    std::vector<int> comp;
    std::vector<Key> stack{kv.first};
    seen.insert(kv.first);
    while (!stack.empty()) {
      const Key k = stack.back();
      stack.pop_back();
      const auto& v = cells[k];
      comp.insert(comp.end(), v.begin(), v.end());
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            const Key n = neighbour(k, dx, dy, dz);
            if (cells.count(n) && seen.insert(n).second) stack.push_back(n);
          }
    }
    // Ties by the smallest index so the result does not depend on the map's order.
    if (comp.size() > best.size() ||
        (comp.size() == best.size() && !comp.empty() &&
         *std::min_element(comp.begin(), comp.end()) < *std::min_element(best.begin(), best.end())))
      best = std::move(comp);
  }
  std::sort(best.begin(), best.end());
  return best;
}

/// Total least squares plane of the points `idx`: normal, offset, centroid, eigenvectors.
void fitPlane(const std::vector<Eigen::Vector3d>& pts, const std::vector<int>& idx, ScanPlane* plane,
              Eigen::Matrix3d* axes) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int i : idx) c += pts[i];
  c /= static_cast<double>(idx.size());
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (int i : idx) S += (pts[i] - c) * (pts[i] - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
  plane->normal = es.eigenvectors().col(0);
  plane->offset = -plane->normal.dot(c);
  if (plane->offset < 0) {
    plane->normal = -plane->normal;
    plane->offset = -plane->offset;
  }
  plane->centroid = c;
  *axes = es.eigenvectors();
}

}  // namespace

void ScanPlaneOptions::validate() const {
  if (!(distance > 0) || !std::isfinite(distance)) throw InputError("ScanPlaneOptions.distance must be > 0");
  if (!(cell > 0) || !std::isfinite(cell)) throw InputError("ScanPlaneOptions.cell must be > 0");
  if (min_points < 3) throw InputError("ScanPlaneOptions.min_points must be >= 3");
  if (max_planes < 1) throw InputError("ScanPlaneOptions.max_planes must be >= 1");
  if (samples < 1) throw InputError("ScanPlaneOptions.samples must be >= 1");
  if (score_points < 100) throw InputError("ScanPlaneOptions.score_points must be >= 100");
}

std::vector<ScanPlane> findScanPlanes(const std::vector<Eigen::Vector3d>& pts, const ScanPlaneOptions& o) {
  o.validate();
  const int n = static_cast<int>(pts.size());
  std::unordered_map<Key, std::vector<int>> cells;
  for (int i = 0; i < n; ++i) cells[cellKey(pts[i], o.cell)].push_back(i);
  std::vector<char> alive(n, 1);
  std::mt19937 rng(o.seed);
  std::vector<ScanPlane> planes;
  std::vector<int> nb, subset, alive_list;
  for (int round = 0; round < o.max_planes; ++round) {
    alive_list.clear();
    for (int i = 0; i < n; ++i)
      if (alive[i]) alive_list.push_back(i);
    if (static_cast<int>(alive_list.size()) < o.min_points) break;
    subset = alive_list;
    if (static_cast<int>(subset.size()) > o.score_points) {
      std::shuffle(subset.begin(), subset.end(), rng);
      subset.resize(o.score_points);
    }
    std::uniform_int_distribution<std::size_t> pick(0, alive_list.size() - 1);
    int best_count = 0;
    Eigen::Vector3d best_n = Eigen::Vector3d::Zero();
    double best_d = 0;
    for (int s = 0; s < o.samples; ++s) {
      const int i = alive_list[pick(rng)];
      nb.clear();
      const Key k = cellKey(pts[i], o.cell);
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            const auto it = cells.find(neighbour(k, dx, dy, dz));
            if (it == cells.end()) continue;
            for (int j : it->second)
              if (alive[j] && j != i) nb.push_back(j);
          }
      if (nb.size() < 2) continue;
      std::uniform_int_distribution<std::size_t> pn(0, nb.size() - 1);
      const int j = nb[pn(rng)], l = nb[pn(rng)];
      const Eigen::Vector3d a = pts[j] - pts[i], b = pts[l] - pts[i];
      Eigen::Vector3d nrm = a.cross(b);
      // Skip near-collinear triples (sine of the angle below 0.2).
      if (!(nrm.norm() > 0.2 * a.norm() * b.norm())) continue;
      nrm.normalize();
      const double d = -nrm.dot(pts[i]);
      int count = 0;
      for (int q : subset)
        if (std::abs(nrm.dot(pts[q]) + d) < o.distance) ++count;
      if (count > best_count) {
        best_count = count;
        best_n = nrm;
        best_d = d;
      }
    }
    if (best_count == 0) break;
    // Inliers, largest patch, refit, and once more with the refitted plane.
    std::vector<int> comp;
    for (int pass = 0; pass < 2; ++pass) {
      std::vector<int> in;
      for (int i : alive_list)
        if (std::abs(best_n.dot(pts[i]) + best_d) < o.distance) in.push_back(i);
      comp = largestComponent(pts, in, o.cell);
      if (static_cast<int>(comp.size()) < 3) break;
      ScanPlane tmp;
      Eigen::Matrix3d axes;
      fitPlane(pts, comp, &tmp, &axes);
      best_n = tmp.normal;
      best_d = tmp.offset;
    }
    if (static_cast<int>(comp.size()) < o.min_points) break;
    ScanPlane plane;
    Eigen::Matrix3d axes;
    fitPlane(pts, comp, &plane, &axes);
    plane.points = comp;
    double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300}, ss = 0;
    for (int i : comp) {
      const Eigen::Vector3d q = pts[i] - plane.centroid;
      for (int a = 0; a < 2; ++a) {
        const double v = q.dot(axes.col(2 - a));
        lo[a] = std::min(lo[a], v);
        hi[a] = std::max(hi[a], v);
      }
      const double r = plane.normal.dot(pts[i]) + plane.offset;
      ss += r * r;
      alive[i] = 0;
    }
    plane.extent_major = hi[0] - lo[0];
    plane.extent_minor = hi[1] - lo[1];
    plane.rms = std::sqrt(ss / comp.size());
    planes.push_back(std::move(plane));
  }
  return planes;
}

}  // namespace vdbscan
