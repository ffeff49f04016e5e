// The support plane as carving evidence (docs/carving-engine.md, "Support plane"): the object
// stands on a turntable (or a table), so everything on the far side of that plane is empty.
// It removes what no camera above the plane can carve: the cone under the object.
#pragma once

#include <string>

#include "vdbscan/carve/evidence.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// One view: a point x is on the object's side when plane.signedDistance(x) >= 0 (the normal
/// points from the support into the object, world frame). A box is Empty when all of it is
/// strictly on the far side (its voxel centres in VoxelTest::Centre mode, its voxels' whole
/// cubes in Footprint mode), Full when none of it is. The plane observes nothing, so its
/// verdicts are never `seen`: it never counts towards CarveOptions::min_views.
class SupportPlaneEvidence : public Evidence {
 public:
  /// InputError when the normal is zero or not finite, or the offset is not finite.
  explicit SupportPlaneEvidence(const Plane& plane);

  std::string name() const override { return "support plane"; }
  int viewCount() const override { return 1; }
  std::string viewName(int) const override { return "support plane"; }
  /// Asked first: one dot product per box corner, and it carves a whole half-space.
  double carvePrior(int) const override { return 1.0; }

  void bind(const EvidenceFrame& frame) override;
  Classification classifyBox(int view, const openvdb::CoordBBox& box, EvidenceState* state) const override;
  Classification classifyVoxel(int view, const openvdb::Coord& ijk, EvidenceState* state) const override;

  /// The plane with a unit normal.
  const Plane& plane() const { return plane_; }

 private:
  Classification classifyIndexBox(const openvdb::Vec3d& lo, const openvdb::Vec3d& hi) const;

  Plane plane_;
  // After bind(): signed distance as an affine function of index coordinates, a . ijk + b.
  openvdb::Vec3d a_{0, 0, 0};
  double b_ = 0;
  VoxelTest voxel_test_ = VoxelTest::Footprint;
  bool bound_ = false;
};

/// Parses "nx,ny,nz,d" (the plane n . x + d = 0, object where n . x + d >= 0; world units) as
/// given to --support-plane. InputError naming `what` (the option) on anything else.
Plane parseSupportPlane(const std::string& text, const std::string& what);

}  // namespace vdbscan
