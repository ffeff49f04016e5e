// Exact closest points on a triangle mesh: the point-to-triangle distance in double precision
// and a bounding-volume hierarchy (an AABB tree) over the mesh's triangles, so that a query
// costs O(log triangles) instead of O(triangles). Used by the ICP (inspect/icp.h) and by the
// deviation measurement (inspect/deviation.h).
//
// Frames and units: every point is in the frame of the mesh the tree was built from, in its
// world units. Quads are split as Mesh::triangulate() does; triangle indices count the mesh's
// triangles first, then two per quad.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// The point of triangle (a, b, c) closest to `p`, exact up to double rounding (Ericson,
/// "Real-Time Collision Detection", 5.1.5: Voronoi regions of the vertices, edges and face).
/// `barycentric` (optional) receives the weights of a, b, c. A degenerate triangle gives the
/// closest point of its longest edge (or of its point).
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric = nullptr);

/// The indices of `points` sorted along a Morton (Z-order) curve of their bounding box (21
/// bits per axis): neighbours in space become neighbours in the order, so queries issued in
/// it reuse the tree nodes and cache lines of the previous one.
std::vector<std::uint32_t> mortonOrder(const std::vector<Eigen::Vector3d>& points);

/// What TriangleTree::closest() found.
struct ClosestHit {
  double distance = std::numeric_limits<double>::infinity();  ///< world units; inf when none
  Eigen::Vector3d point = Eigen::Vector3d::Zero();            ///< on the mesh
  int triangle = -1;                                          ///< -1 when none within reach
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();      ///< of the triangle's corners
  bool found() const { return triangle >= 0; }
};

/// How TriangleTree::closestAll() searches.
struct ClosestPointOptions {
  /// Search only within this distance (world units); a point farther from every triangle gets
  /// a miss (found() false). Infinity: always the closest point.
  double max_distance = std::numeric_limits<double>::infinity();
  Parallelism parallelism;  ///< any thread count gives the same hits
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// An AABB tree over a mesh's triangles: median split of the triangle centroids along the
/// longest axis of their bounds, leaves of at most 4 triangles; queries visit the nearer child
/// first and skip every box farther than the best distance so far. Construction copies the
/// vertices and triangles (quads split) and splits the two halves of large ranges in parallel
/// (the tree and its node layout do not depend on the thread count); queries are const and
/// thread-safe.
class TriangleTree {
 public:
  /// Throws InputError when the mesh is invalid (Mesh::validate) or has no faces. The build
  /// runs on up to `parallelism.threads` threads; the tree is the same for any thread count.
  explicit TriangleTree(const Mesh& mesh, const Parallelism& parallelism = {});

  /// The closest point of the mesh to `p`, searching only within `max_distance` (world
  /// units); a miss leaves `found()` false.
  ClosestHit closest(const Eigen::Vector3d& p,
                     double max_distance = std::numeric_limits<double>::infinity()) const;

  /// closest() for every point, in parallel (same result for any thread count), visited in
  /// Morton (Z-curve) order so that consecutive queries share tree nodes in cache. Reports to
  /// `progress` every 4096 points; throws Cancelled, and InputError for bad options.
  std::vector<ClosestHit> closestAll(const std::vector<Eigen::Vector3d>& points,
                                     const ClosestPointOptions& options = {},
                                     Progress* progress = nullptr) const;

  /// Unit geometric normal of triangle `t` ((v1-v0) x (v2-v0)); zero for a degenerate one.
  Eigen::Vector3d triangleNormal(int t) const;

  const std::vector<Eigen::Vector3d>& vertices() const { return vertices_; }
  const std::vector<Eigen::Vector3i>& triangles() const { return triangles_; }
  std::size_t nodeCount() const { return nodes_.size(); }

 private:
  struct Node {
    Eigen::AlignedBox3d box;
    std::int32_t first = 0;  ///< leaf: first index into order_; inner: left child
    std::int32_t count = 0;  ///< leaf: triangle count; inner: 0 (right child = left + 1)
  };
  struct BuildItem;
  struct SplitInput;
  void build(const Parallelism& parallelism);
  /// Splits items [begin, end) into the subtree rooted at nodes_[node], whose children pair
  /// (when it is not a leaf) goes at nodes_[children].
  void split(std::int32_t node, std::int32_t children, std::int32_t begin, std::int32_t end,
             const SplitInput& in);

  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3i> triangles_;
  std::vector<std::int32_t> order_;  ///< triangle indices, grouped by leaf
  /// The corners of triangle order_[i] at [3i, 3i+3): leaves read their triangles from one
  /// contiguous block instead of chasing indices (queries are memory-bound on big meshes).
  std::vector<Eigen::Vector3d> corners_;
  std::vector<Node> nodes_;
};

}  // namespace vdbscan
