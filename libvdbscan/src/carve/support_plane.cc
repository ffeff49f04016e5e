#include "vdbscan/carve/support_plane.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/grid_transform.h"

namespace vdbscan {

SupportPlaneEvidence::SupportPlaneEvidence(const Plane& plane) {
  const double n = plane.normal.norm();
  if (!(n > 0) || !plane.normal.allFinite() || !std::isfinite(plane.offset)) {
    throw InputError("support plane: the normal must be non-zero and finite and the offset finite");
  }
  plane_.normal = plane.normal / n;
  plane_.offset = plane.offset / n;
}

void SupportPlaneEvidence::bind(const EvidenceFrame& frame) {
  const Eigen::Matrix4d A = indexToWorldMatrix(*frame.index_to_world);
  // d(ijk) = n . (L ijk + t) + offset.
  const Eigen::Vector3d a = A.block<3, 3>(0, 0).transpose() * plane_.normal;
  a_ = openvdb::Vec3d(a.x(), a.y(), a.z());
  b_ = plane_.normal.dot(A.block<3, 1>(0, 3)) + plane_.offset;
  voxel_test_ = frame.voxel_test;
  bound_ = true;
}

Classification SupportPlaneEvidence::classifyIndexBox(const openvdb::Vec3d& lo,
                                                      const openvdb::Vec3d& hi) const {
  // An affine function's extremes over a box are at its corners: pick per axis by the sign.
  double dmin = b_, dmax = b_;
  for (int k = 0; k < 3; ++k) {
    const double p = a_[k] * lo[k], q = a_[k] * hi[k];
    dmin += std::min(p, q);
    dmax += std::max(p, q);
  }
  Classification c;
  c.seen = false;
  if (dmax < 0) {
    c.verdict = Verdict::Empty;
  } else if (dmin >= 0) {
    c.verdict = Verdict::Full;
  } else {
    c.verdict = Verdict::Split;
  }
  return c;
}

Classification SupportPlaneEvidence::classifyBox(int, const openvdb::CoordBBox& box, EvidenceState*) const {
  if (!bound_) throw std::logic_error("SupportPlaneEvidence::classifyBox before bind()");
  const double h = voxel_test_ == VoxelTest::Footprint ? 0.5 : 0.0;
  return classifyIndexBox(box.min().asVec3d() - openvdb::Vec3d(h), box.max().asVec3d() + openvdb::Vec3d(h));
}

Classification SupportPlaneEvidence::classifyVoxel(int view, const openvdb::Coord& ijk,
                                                   EvidenceState* state) const {
  Classification c = classifyBox(view, openvdb::CoordBBox(ijk, ijk), state);
  // A single voxel: what is not carved is kept.
  if (c.verdict == Verdict::Split) c.verdict = Verdict::Full;
  return c;
}

Plane parseSupportPlane(const std::string& text, const std::string& what) {
  std::vector<double> values;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      values.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError(what + ": '" + text + "' is not four numbers nx,ny,nz,d");
    }
  }
  if (values.size() != 4) throw InputError(what + ": '" + text + "' is not four numbers nx,ny,nz,d");
  Plane p;
  p.normal = Eigen::Vector3d(values[0], values[1], values[2]);
  p.offset = values[3];
  try {
    return SupportPlaneEvidence(p).plane();
  } catch (const InputError& e) {
    throw InputError(what + ": " + e.what());
  }
}

}  // namespace vdbscan
