// Laser–camera extrinsic calibration: the rigid transform `cam_from_laser` that puts the points
// of a laser range scanner on geometry the calibrated camera sees (Sorg, "Metric alignment of
// laser range scans and calibrated images using linear structures"; Zhang & Pless 2004 for
// the board-plane constraint).
//
// Every constraint is "these laser points lie on this plane of the camera frame":
// - a 3-D straight line seen by both sensors: the image line back-projects to a plane through
//   the camera centre (offset 0, normal K^T l for a pixel line l, distortion removed), and the
//   laser point(s) on that line must lie on it (one point per line for a 2-D scanner whose
//   scan plane crosses the line);
// - a calibration board: the camera's board pose gives the board plane, and the laser points
//   that hit the board must lie on it.
// The estimate minimises the sum of squared signed distances n . (R p + t) + d over all
// points (Levenberg–Marquardt, Ceres, on SE(3) = unit quaternion x R^3).
//
// Frames and units: laser frame = the scanner's (a 2-D scanner measures in its z = 0 plane);
// camera frame as geometry/camera.h (x right, y down, z forward). Lengths in the unit of the
// laser points (mm for the Hokuyo logs); residuals in that unit; angles in radians unless the
// name says _deg. Covariances in the tangent space: rotation as a small rotation vector in
// the camera frame (left perturbation, cam_from_laser' = Exp(w) * cam_from_laser), then
// translation.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/termination.h"

namespace vdbscan {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// Laser points constrained to one plane of the camera frame: n . x + offset = 0.
struct PlaneConstraint {
  std::string label;                                         ///< for reports ("line 3", "Image-06 board")
  Eigen::Vector3d normal_in_cam = Eigen::Vector3d::UnitZ();  ///< unit length
  double offset = 0;                                         ///< 0 for a plane through the camera centre
  std::vector<Eigen::Vector3d> points_in_laser;              ///< at least one
};

/// The plane through the camera centre and an image line given by two (undistorted,
/// normalised) points x/z, y/z. InputError when the points coincide.
PlaneConstraint planeThroughCameraCenter(const Eigen::Vector2d& a_normalised,
                                         const Eigen::Vector2d& b_normalised);

enum class LaserLoss { None, Huber, Cauchy };

/// Names "none", "huber" and "cauchy" (toString, parseEnum: core/enum_names.h).
template <>
struct EnumNames<LaserLoss> {
  static constexpr const char* what = "loss";
  static constexpr std::pair<LaserLoss, const char*> table[] = {
      {LaserLoss::None, "none"}, {LaserLoss::Huber, "huber"}, {LaserLoss::Cauchy, "cauchy"}};
};

struct LaserCalibrationOptions {
  /// Start from `initial_cam_from_laser` instead of the closed-form linear estimate.
  bool use_initial_guess = false;
  Eigen::Isometry3d initial_cam_from_laser = Eigen::Isometry3d::Identity();
  /// Robust loss on the point-to-plane distance and its scale (laser units): quadratic up to
  /// about loss_scale, then linear (Huber) or logarithmic (Cauchy).
  LaserLoss loss = LaserLoss::None;
  double loss_scale = 10.0;
  /// Analytic Jacobians (default) or Ceres automatic differentiation: same results to
  /// rounding, the analytic one is faster.
  bool analytic_jacobian = true;
  int max_iterations = 100;
  /// Degeneracy rule: the data is reported degenerate when the reciprocal condition number
  /// of the column-normalised Jacobian (smallest over largest singular value) is below this.
  /// Measured on the synthetic protocol (30 scenes each): random lines 0.056 to 0.13;
  /// lines all parallel 1e-16 without noise and 0.006 to 0.015 at 3 px (the noise of the
  /// plane normals). So parallel lines are caught up to about 5 px of image noise; beyond,
  /// their conditioning looks like that of random lines. See docs/laser-camera.md.
  double min_rcond = 0.03;
  /// Below this reciprocal condition number the data is singular (the transform is not
  /// determined at all, e.g. noise-free parallel lines: 1e-16); between it and min_rcond it is
  /// near-degenerate: the estimate and its covariance are still computed, and the summary names
  /// the weak direction and its standard deviation, for the caller to warn. In [0, min_rcond].
  double singular_rcond = 1e-9;
  bool covariance = true;
  void validate() const;  ///< InputError naming the bad field
};

struct LaserCalibrationSummary {
  Eigen::Isometry3d cam_from_laser = Eigen::Isometry3d::Identity();  ///< the estimate (as returned)
  Eigen::Isometry3d initial_cam_from_laser = Eigen::Isometry3d::Identity();
  std::string initialisation;  ///< "closed form" or "user guess"
  /// How Levenberg-Marquardt stopped, and Ceres' message.
  Termination termination = Termination::Converged;
  std::string message;
  int iterations = 0;
  int constraints = 0;                    ///< point-plane pairs
  int planes = 0;                         ///< PlaneConstraint entries
  double initial_rms = 0, final_rms = 0;  ///< sqrt(mean squared distance), laser units
  double max_abs_residual = 0;
  /// Signed distances at the estimate, per plane constraint, per point (laser units).
  std::vector<std::vector<double>> residuals;
  /// Reciprocal condition number of the column-normalised Jacobian at the estimate, and the
  /// tangent direction (rotation vector, translation; unit length) it is weakest in.
  double rcond = 0;
  Eigen::Matrix<double, 6, 1> weakest_direction = Eigen::Matrix<double, 6, 1>::Zero();
  bool degenerate = false;  ///< rcond < min_rcond: weakly determined along weakest_direction
  bool singular = false;    ///< rcond < singular_rcond: not determined (no covariance either)
  std::string degeneracy;   ///< why, when degenerate (with the weak direction's sigma when known)
  /// Standard deviation along weakest_direction (sqrt of w^T C w, tangent units: radians and
  /// laser units mixed as in the direction); 0 when the covariance is not computed.
  double weakest_sigma = 0;
  /// sigma0^2 (J^T J)^-1 with sigma0^2 = SSR / (N - 6); zero when not computed.
  Matrix6d covariance = Matrix6d::Zero();
  bool covariance_ok = false;
  double rotation_sigma_deg = 0;  ///< sqrt of the trace of the rotation block, degrees
  double translation_sigma = 0;   ///< sqrt of the trace of the translation block
  double seconds = 0;
  /// One line: the estimate (angle, axis, translation), pairs and planes, RMS before and after,
  /// iterations and termination, standard deviations, rcond, degeneracy.
  std::string briefReport() const;
  /// cam_from_laser (rotation matrix, quaternion x y z w, translation), the RMS values,
  /// termination, iterations, start, rcond, degeneracy, standard deviations and the covariance.
  nlohmann::json toJson() const;
};

/// Estimates cam_from_laser from plane constraints. InputError when there are fewer than 6
/// point-plane pairs (6 unknowns), when a plane has no point or a zero normal, or when the
/// closed-form start is asked for with too few pairs (9 for points in a plane z = 0 of the
/// laser, 12 otherwise; give a guess instead). Degenerate data (rank loss) is not an error:
/// the summary says degenerate = true and why, and singular = true when the estimate is not
/// unique at all; near-degenerate (not singular) data keeps its covariance.
Eigen::Isometry3d calibrateLaserCamera(const std::vector<PlaneConstraint>& constraints,
                                       const LaserCalibrationOptions& options = {},
                                       LaserCalibrationSummary* summary = nullptr,
                                       Progress* progress = nullptr);

/// The closed-form linear estimate used as the start: n^T (R p + t) + d = 0 is linear in the
/// entries of R (its first two columns when every z is 0) and t; the null vector of the
/// stacked system is scaled, R projected on SO(3), and the sign chosen that puts the points in
/// front of the camera. Same InputErrors as calibrateLaserCamera's closed-form start.
Eigen::Isometry3d closedFormCamFromLaser(const std::vector<PlaneConstraint>& constraints);

struct PlaneMatchOptions {
  double max_angle_deg = 1.0;  ///< largest angle of a point from its plane, degrees, > 0
  double ambiguity = 2.0;      ///< the second-closest plane must be this many times as far, >= 1
  void validate() const;       ///< InputError naming the bad field
};

/// Correspondences from a rough guess: each laser point (a profile's break point) is given to
/// the plane through the camera centre (an image line's) it lies closest to in angle, seen
/// from the camera with `guess` — asin(|n . X| / |X|) for X = guess * p — when that angle is
/// below options.max_angle_deg and the second-closest plane is at least options.ambiguity
/// times as far; other points are left out. With `extents` (one image segment per plane, normalised end
/// points, e.g. ImageLine::start/end_normalised), a plane is a candidate only when X/z falls
/// along its segment, within a quarter of its length beyond either end: lines that only
/// meet in the image far from where they were seen are not confused. Returns copies of
/// `planes` holding their points (planes without any point are dropped). `planes` must pass
/// through the centre (offset 0).
std::vector<PlaneConstraint> matchPointsToPlanes(
    const std::vector<PlaneConstraint>& planes, const std::vector<Eigen::Vector3d>& points_in_laser,
    const Eigen::Isometry3d& guess,
    const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& extents = {},
    const PlaneMatchOptions& options = {});

/// The paper's e_rot and e_tr: the rotation error angle(R_true^T R_est) in degrees (geometry/
/// rigid.h's rotationErrorDeg on the rotations), and the translation error |t - t_est| / |t| in
/// percent.
double rotationErrorDeg(const Eigen::Isometry3d& truth, const Eigen::Isometry3d& estimate);
double translationErrorPercent(const Eigen::Isometry3d& truth, const Eigen::Isometry3d& estimate);

}  // namespace vdbscan
