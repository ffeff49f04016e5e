#include "vdbscan/inspect/closest_point.h"

#include <tbb/parallel_invoke.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <map>
#include <numeric>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_ops.h"

namespace vdbscan {

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric) {
  auto done = [&](double wa, double wb, double wc) {
    if (barycentric) *barycentric = Eigen::Vector3d(wa, wb, wc);
    return Eigen::Vector3d(wa * a + wb * b + wc * c);
  };
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return done(1, 0, 0);
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return done(0, 1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return done(1 - v, v, 0);
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return done(0, 0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return done(1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return done(0, 1 - w, w);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) {
    // Degenerate (zero-area) triangle that fell through every vertex and edge test: the
    // closest of its three edges.
    Eigen::Vector3d best = a, w(1, 0, 0);
    double best_d2 = (p - a).squaredNorm();
    const Eigen::Vector3d* corner[3] = {&a, &b, &c};
    for (int e = 0; e < 3; ++e) {
      const Eigen::Vector3d& u = *corner[e];
      const Eigen::Vector3d& v = *corner[(e + 1) % 3];
      const double len2 = (v - u).squaredNorm();
      const double s = len2 > 0 ? std::clamp((p - u).dot(v - u) / len2, 0.0, 1.0) : 0.0;
      const Eigen::Vector3d q = u + s * (v - u);
      if ((p - q).squaredNorm() < best_d2) {
        best_d2 = (p - q).squaredNorm();
        best = q;
        w.setZero();
        w[e] = 1 - s;
        w[(e + 1) % 3] = s;
      }
    }
    if (barycentric) *barycentric = w;
    return best;
  }
  const double v = vb / sum, w = vc / sum;
  return done(1 - v - w, v, w);
}

std::vector<std::uint32_t> mortonOrder(const std::vector<Eigen::Vector3d>& pts) {
  Eigen::AlignedBox3d box;
  for (const auto& p : pts) box.extend(p);
  const Eigen::Vector3d lo = box.min();
  const double size = std::max(box.sizes().maxCoeff(), 1e-300);
  auto spread = [](std::uint64_t v) {  // 21 bits -> every third bit of 63
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3d q = (pts[i] - lo) / size * 2097151.0;
    keyed[i] = {spread(static_cast<std::uint64_t>(q.x())) | spread(static_cast<std::uint64_t>(q.y())) << 1 |
                    spread(static_cast<std::uint64_t>(q.z())) << 2,
                static_cast<std::uint32_t>(i)};
  }
  // (key, index) pairs are unique, so the parallel sort gives the one sorted order.
  tbb::parallel_sort(keyed.begin(), keyed.end());
  std::vector<std::uint32_t> order(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) order[i] = keyed[i].second;
  return order;
}

TriangleTree::TriangleTree(const Mesh& mesh, const Parallelism& parallelism) {
  mesh.validate("reconstruction mesh");
  if (mesh.faceCount() == 0) throw InputError("closest-point tree: the mesh has no faces");
  vertices_ = mesh.vertices;
  triangles_ = triangleList(mesh);
  build(parallelism);
}

namespace {
// Ranges of more than this many triangles split their two halves in parallel.
constexpr std::int32_t kParallelTriangles = 16384;

// The tree's shape is a function of the triangle count alone (median splits down to leaves of
// at most 4), so the nodes a range needs are known before it is split, and parallel halves
// can write their nodes straight into their own part of one array.
class NodeCounts {
 public:
  explicit NodeCounts(std::int32_t n) { add(n); }
  std::int32_t operator()(std::int32_t count) const { return counts_.at(count); }

 private:
  std::int32_t add(std::int32_t count) {
    if (const auto it = counts_.find(count); it != counts_.end()) return it->second;
    const std::int32_t nodes = count <= 4 ? 1 : 1 + add(count / 2) + add(count - count / 2);
    counts_.emplace(count, nodes);
    return nodes;
  }
  std::map<std::int32_t, std::int32_t> counts_;  // at most two counts per level
};
}  // namespace

// A triangle while the tree is built: its bounds, centroid and index, moved as one so that
// the splits read memory in order.
struct TriangleTree::BuildItem {
  Eigen::AlignedBox3d box;
  Eigen::Vector3d centroid;
  std::int32_t index;
};

struct TriangleTree::SplitInput {
  BuildItem* items;
  const NodeCounts& nodes;  ///< nodes of a range of n triangles
  bool parallel;
};

void TriangleTree::split(std::int32_t node, std::int32_t children, std::int32_t begin, std::int32_t end,
                         const SplitInput& in) {
  const std::int32_t count = end - begin;
  Eigen::AlignedBox3d box, cbox;
  for (std::int32_t i = begin; i < end; ++i) {
    box.extend(in.items[i].box);
    cbox.extend(in.items[i].centroid);
  }
  nodes_[node].box = box;
  if (count <= 4) {
    nodes_[node].first = begin;
    nodes_[node].count = count;
    return;
  }
  int axis = 0;
  cbox.sizes().maxCoeff(&axis);
  const std::int32_t mid = begin + count / 2;
  std::nth_element(in.items + begin, in.items + mid, in.items + end,
                   [axis](const BuildItem& x, const BuildItem& y) {
                     const double cx = x.centroid[axis], cy = y.centroid[axis];
                     return cx < cy || (cx == cy && x.index < y.index);
                   });
  // The children are a pair at `children`; the left child's descendants follow the pair, then
  // the right child's (depth first, as a serial build appends them).
  nodes_[node].first = children;
  nodes_[node].count = 0;
  const std::int32_t left_children = children + 2, right_children = children + 2 + in.nodes(mid - begin) - 1;
  if (count > kParallelTriangles && in.parallel) {
    tbb::parallel_invoke([&] { split(children, left_children, begin, mid, in); },
                         [&] { split(children + 1, right_children, mid, end, in); });
  } else {
    split(children, left_children, begin, mid, in);
    split(children + 1, right_children, mid, end, in);
  }
}

void TriangleTree::build(const Parallelism& parallelism) {
  const std::size_t n = triangles_.size();
  const auto count = static_cast<std::int64_t>(n);
  std::vector<BuildItem> items(n);
  parallelForChunks(0, count, 65536, parallelism, {}, [&](std::int64_t lo, std::int64_t hi) {
    for (std::int64_t i = lo; i < hi; ++i) {
      const auto& t = triangles_[i];
      BuildItem& item = items[i];
      item.centroid = (vertices_[t[0]] + vertices_[t[1]] + vertices_[t[2]]) / 3.0;
      item.box = Eigen::AlignedBox3d(vertices_[t[0]]);
      item.box.extend(vertices_[t[1]]);
      item.box.extend(vertices_[t[2]]);
      item.index = static_cast<std::int32_t>(i);
    }
  });
  const NodeCounts nodes(static_cast<std::int32_t>(n));
  const std::int32_t total = nodes(static_cast<std::int32_t>(n));
  nodes_.assign(static_cast<std::size_t>(total), Node{});
  const SplitInput in{items.data(), nodes, !parallelism.serial()};
  runWithThreads(parallelism, [&] { split(0, 1, 0, static_cast<std::int32_t>(n), in); });
  order_.resize(n);
  corners_.resize(3 * n);
  parallelForChunks(0, count, 65536, parallelism, {}, [&](std::int64_t lo, std::int64_t hi) {
    for (std::int64_t i = lo; i < hi; ++i) {
      order_[i] = items[i].index;
      for (int k = 0; k < 3; ++k) corners_[3 * i + k] = vertices_[triangles_[order_[i]][k]];
    }
  });
}

namespace {
double boxDistance2(const Eigen::AlignedBox3d& box, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = (box.min() - p).cwiseMax(p - box.max()).cwiseMax(0.0);
  return d.squaredNorm();
}
}  // namespace

ClosestHit TriangleTree::closest(const Eigen::Vector3d& p, double max_distance) const {
  ClosestHit hit;
  double best2 = max_distance * max_distance;
  struct Entry {
    std::int32_t node;
    double d2;
  };
  Entry stack[128];
  int top = 0;
  const double root2 = boxDistance2(nodes_[0].box, p);
  if (root2 > best2) return hit;
  stack[top++] = {0, root2};
  while (top > 0) {
    const Entry e = stack[--top];
    if (e.d2 > best2) continue;
    const Node& node = nodes_[e.node];
    if (node.count > 0) {
      for (std::int32_t i = node.first; i < node.first + node.count; ++i) {
        const Eigen::Vector3d* c = &corners_[3 * static_cast<std::size_t>(i)];
        Eigen::Vector3d bary;
        const Eigen::Vector3d q = closestPointOnTriangle(p, c[0], c[1], c[2], &bary);
        const double d2 = (q - p).squaredNorm();
        if (d2 < best2 || (d2 == best2 && hit.triangle < 0)) {
          best2 = d2;
          hit.point = q;
          hit.triangle = order_[i];
          hit.barycentric = bary;
        }
      }
      continue;
    }
    const std::int32_t l = node.first, r = node.first + 1;
    const double dl = boxDistance2(nodes_[l].box, p), dr = boxDistance2(nodes_[r].box, p);
    // Farther child below the nearer one, so the nearer is searched first and tightens best2.
    if (dl <= dr) {
      if (dr <= best2) stack[top++] = {r, dr};
      if (dl <= best2) stack[top++] = {l, dl};
    } else {
      if (dl <= best2) stack[top++] = {l, dl};
      if (dr <= best2) stack[top++] = {r, dr};
    }
  }
  if (hit.found()) hit.distance = std::sqrt(best2);
  return hit;
}

void ClosestPointOptions::validate() const {
  if (!(max_distance > 0))
    throw InputError("closest-point option max_distance must be positive (infinity = no limit)");
}

std::vector<ClosestHit> TriangleTree::closestAll(const std::vector<Eigen::Vector3d>& points,
                                                 const ClosestPointOptions& options,
                                                 Progress* progress) const {
  options.validate();
  std::vector<ClosestHit> hits(points.size());
  ProgressStage stage(progress, "closest points");
  const std::vector<std::uint32_t> order = mortonOrder(points);
  parallelForChunks(0, static_cast<std::int64_t>(points.size()), 4096, options.parallelism, {progress},
                    [&](std::int64_t begin, std::int64_t end) {
                      for (std::int64_t k = begin; k < end; ++k) {
                        hits[order[k]] = closest(points[order[k]], options.max_distance);
                      }
                    });
  return hits;
}

Eigen::Vector3d TriangleTree::triangleNormal(int t) const {
  const auto& f = triangles_[t];
  return triangleUnitNormal(vertices_[f[0]], vertices_[f[1]], vertices_[f[2]]);
}

}  // namespace vdbscan
