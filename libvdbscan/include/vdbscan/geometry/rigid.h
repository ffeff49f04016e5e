// Rigid (and similarity) transforms: the one rotation angle of the library and the errors
// between two poses that tests, reports and solvers quote.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace vdbscan {

/// Angle of the rotation `R`, degrees in [0, 180]. A uniform scale in R is divided out (R may
/// be the linear part of a similarity). Exact for small angles (atan2 of the skew part's
/// norm and the trace, not acos of the trace).
double rotationAngleDeg(const Eigen::Matrix3d& R);

/// Angle of the rotation that takes `a`'s to `b`'s, degrees.
double rotationErrorDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

}  // namespace vdbscan
