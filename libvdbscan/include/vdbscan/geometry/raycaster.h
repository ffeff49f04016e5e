// Exact ray casting against a triangle mesh: the ground truth of every simulated sensor and
// the visibility test of the turntable pipeline's colouring.
//
// Embree (kept out of this header) finds the hit triangle with a watertight float traversal;
// the distance, barycentrics and normal are then recomputed in double against that triangle,
// so planes come out exact to double precision whatever the float error of the traversal.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <memory>

#include "vdbscan/geometry/camera.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// The closest intersection of a ray with the mesh.
struct RayHit {
  double t = 0;         ///< distance along the (unit) ray direction, world units
  int triangle = -1;    ///< index into RayCaster::triangles() (quads come after the triangles,
                        ///< two per quad, as Mesh::triangulate orders them)
  double u = 0, v = 0;  ///< barycentrics: point = (1-u-v) v0 + u v1 + v v2
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< world frame
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< unit geometric normal, world frame,
                                                     ///< (v1-v0) x (v2-v0): outward for an
                                                     ///< outward-oriented mesh
  /// True when the ray enters the surface (normal against the ray direction).
  bool frontFacing(const Eigen::Vector3d& direction) const { return normal.dot(direction) < 0; }
};

/// Ray queries against one mesh. Construction copies and triangulates the mesh and builds the
/// acceleration structure; all queries are const and thread-safe.
class RayCaster {
 public:
  /// Throws InputError when the mesh is invalid (Mesh::validate) or has no faces.
  explicit RayCaster(const Mesh& mesh);
  ~RayCaster();
  RayCaster(RayCaster&&) noexcept;
  RayCaster& operator=(RayCaster&&) noexcept;
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// Closest hit with t in (t_min, t_max); false (and `hit` untouched) when there is none.
  /// `ray.direction` must have unit length (Camera::ray gives that).
  bool intersect(const Ray& ray, RayHit* hit, double t_min = 0,
                 double t_max = std::numeric_limits<double>::infinity()) const;

  /// Whether anything is hit with t in (t_min, t_max) (cheaper than intersect).
  bool occluded(const Ray& ray, double t_min = 0,
                double t_max = std::numeric_limits<double>::infinity()) const;

  /// Whether `point_in_world` is inside the closed, outward-oriented surface: the majority of
  /// three rays in fixed skew directions must first meet the surface from behind.
  bool contains(const Eigen::Vector3d& point_in_world) const;

  /// The mesh as cast against: its vertices and triangles (quads split).
  const Mesh& mesh() const;
  std::size_t triangleCount() const;
  /// Axis-aligned bounds of the mesh, world units.
  Eigen::AlignedBox3d bounds() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vdbscan
