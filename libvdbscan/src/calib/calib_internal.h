// Helpers shared by the calib .cc files (not installed).
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/calib/zhang.h"

namespace vdbscan::calib_internal {

Eigen::Isometry3d poseFromVector(const double* pose);  ///< (rotation vector, translation)
Vector6d poseToVector(const Eigen::Isometry3d& T);
std::array<double, 9> intrinsicsToArray(const Camera& camera);
Camera cameraFromArray(const std::array<double, 9>& a, int width, int height);

struct BundleResult {
  Termination termination = Termination::Converged;
  std::string message;  ///< Ceres' message
  int iterations = 0;
  int corners = 0;
  int free_parameters = 0;
  double sigma0_sq = 0;  ///< SSR / (2 N - P), px^2
  std::array<double, 9> intrinsic_sigma{};
  std::vector<Vector6d> pose_sigma;
  bool covariance_ok = false;
};

/// Refines intrinsics (unless `hold_intrinsics`) and poses on the reprojection error of
/// `observations[v][k]` of `object_points[k]`, then (optionally) their covariance.
/// `held_intrinsics` are indices into the 9 intrinsics held constant; `aspect` > 0 ties
/// fy = aspect * fx.
BundleResult refineBundle(const std::vector<const std::vector<Eigen::Vector2d>*>& observations,
                          const std::vector<Eigen::Vector3d>& object_points,
                          std::array<double, 9>& intrinsics, std::vector<Vector6d>& poses,
                          const std::vector<int>& held_intrinsics, double aspect, bool hold_intrinsics,
                          bool covariance);

/// The intrinsics with their standard deviations: {"fx": {"value", "sigma"}, ...}.
nlohmann::json intrinsicsJson(const Camera& camera, const std::array<double, 9>& sigma);
/// A pose as rotation vector and translation with standard deviations: rvec, tvec, rvec_sigma,
/// tvec_sigma.
nlohmann::json poseJson(const Eigen::Isometry3d& T, const Vector6d& sigma);

}  // namespace vdbscan::calib_internal
