// A linear OpenVDB transform as an Eigen matrix: what evidences (carve, fusion) and the
// reprojection of solids use to map index space into a camera.
#pragma once

#include <openvdb/openvdb.h>

#include <Eigen/Core>

namespace vdbscan {

/// index -> world as a 4x4 affine matrix, built from the images of the basis (so it does not
/// depend on OpenVDB's row-vector matrix layout).
inline Eigen::Matrix4d indexToWorldMatrix(const openvdb::math::Transform& xform) {
  const openvdb::Vec3d o = xform.indexToWorld(openvdb::Vec3d(0, 0, 0));
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  for (int a = 0; a < 3; ++a) {
    openvdb::Vec3d e(0, 0, 0);
    e[a] = 1;
    const openvdb::Vec3d w = xform.indexToWorld(e) - o;
    A.block<3, 1>(0, a) = Eigen::Vector3d(w[0], w[1], w[2]);
  }
  A.block<3, 1>(0, 3) = Eigen::Vector3d(o[0], o[1], o[2]);
  return A;
}

}  // namespace vdbscan
