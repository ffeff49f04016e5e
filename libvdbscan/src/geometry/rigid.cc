#include "vdbscan/geometry/rigid.h"

#include <algorithm>
#include <cmath>

namespace vdbscan {

double rotationAngleDeg(const Eigen::Matrix3d& R) {
  Eigen::Matrix3d L = R;
  const double det = L.determinant();
  if (det != 0.0) L /= std::cbrt(det);
  const double c = std::clamp((L.trace() - 1.0) / 2.0, -1.0, 1.0);
  const Eigen::Vector3d w(L(2, 1) - L(1, 2), L(0, 2) - L(2, 0), L(1, 0) - L(0, 1));
  return std::atan2(0.5 * w.norm(), c) * 180.0 / M_PI;
}

double rotationErrorDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return rotationAngleDeg(a.transpose() * b);
}

}  // namespace vdbscan
