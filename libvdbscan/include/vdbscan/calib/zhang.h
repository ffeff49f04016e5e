// Camera intrinsics from views of a planar chessboard (Zhang 2000, via cv::calibrateCamera),
// with outlier views and standard deviations of every parameter.
//
// Model: the project's Camera (pinhole, zero skew, OpenCV distortion k1 k2 p1 p2 k3). Units:
// pixels for the intrinsics and residuals, board units (mm) for translations, radians for
// rotation vectors. Pose of view v: `cam_from_board` (board frame as in calib/board.h).
//
// Uncertainty: OpenCV's solution is refined once more with Ceres on the same reprojection
// model (it moves by far less than its standard deviation; the refinement only makes sure the
// Jacobian is taken at the optimum), and the covariance of all parameters is
// sigma^2 (J^T J)^-1 with sigma^2 = SSR / (2 N - P) (N corners, P free parameters), computed
// with ceres::Covariance. OpenCV 4.6's own stdDeviations are not used (opencv issue 19803).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/calib/board.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/termination.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Names of the nine intrinsic parameters in IntrinsicsResult::sigma order.
const std::array<const char*, 9>& intrinsicParameterNames();  // fx fy cx cy k1 k2 p1 p2 k3

struct IntrinsicsOptions {
  /// Radial coefficients estimated: 0 (none), 1 (k1), 2 (k1 k2) or 3 (k1 k2 k3); the others
  /// are held at zero.
  int radial = 3;
  /// Estimate the tangential coefficients p1 p2 (else held at zero).
  bool tangential = true;
  /// Hold fy / fx at its initial value, 1 (OpenCV CALIB_FIX_ASPECT_RATIO).
  bool fix_aspect_ratio = false;
  /// Hold the principal point at the image centre.
  bool fix_principal_point = false;
  /// Outlier rule: a view is flagged when its RMS exceeds both median + outlier_k * 1.4826 *
  /// MAD of the per-view RMS values (a robust 3-sigma rule) and outlier_min_ratio * median
  /// (the MAD of an all-good set can be tiny; a view must also be several times worse than the
  /// typical one). Both are relative, so the rule works at any noise level. On OpenCV's left
  /// images it flags left02 (1.22 px, 6.3 x median) and not left13 (0.46 px, 2.4 x median).
  double outlier_k = 3.0;
  double outlier_min_ratio = 3.0;
  /// Drop flagged views and fit again (their poses are then estimated with the final
  /// intrinsics, and they are reported with used = false).
  bool exclude_outliers = false;
  /// Compute the standard deviations (a Ceres covariance; cheap below a few hundred views).
  bool covariance = true;
  /// Fewest views with a detected board; fewer is an InputError.
  int min_views = 3;
  /// cv::calibrateCamera initialises on at most this many views, spread evenly through the
  /// list (0 = all); the other views' poses come from solvePnP under its intrinsics, and the
  /// Ceres refinement of all views together then reaches the joint optimum. OpenCV's
  /// Levenberg-Marquardt forms a dense normal matrix over every view's pose, so its cost
  /// grows with the cube of the view count; above a few dozen views this is the faster way
  /// to the same answer.
  int max_initial_views = 24;
  void validate() const;  ///< InputError naming the bad field
};

/// One view's result.
struct ViewCalibration {
  std::string name;
  bool detected = false;  ///< the board was found
  bool used = false;      ///< took part in the final fit
  bool outlier = false;   ///< flagged by the outlier rule
  double rms_px = 0;      ///< sqrt(mean squared reprojection distance), pixels; 0 when not detected
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  /// Standard deviations of (rotation vector, rad; translation, board units); 0 when unknown.
  Vector6d pose_sigma = Vector6d::Zero();
  /// Reprojection residuals (projected - detected), pixels, per corner; empty when not detected.
  std::vector<Eigen::Vector2d> residuals;
  /// How the Ceres refinement this pose comes from stopped (the joint fit's, or the view's own
  /// in estimateBoardPoses).
  Termination termination = Termination::Converged;
};

/// Everything calibrateIntrinsics() found out.
struct IntrinsicsResult {
  /// K, distortion and image size; identity pose.
  Camera camera;
  /// Standard deviations of fx fy cx cy (px) and k1 k2 p1 p2 k3; 0 for held parameters.
  std::array<double, 9> sigma{};
  std::vector<ViewCalibration> views;  ///< one per input detection, same order
  double rms_px = 0;                   ///< over all corners of the used views
  double opencv_rms_px = 0;            ///< what cv::calibrateCamera returned for the final fit (its views)
  /// Standard deviations of the residuals in x and in y, pixels (as the turntable paper reports).
  double residual_sigma_x = 0, residual_sigma_y = 0;
  /// sqrt(SSR / (2 N - P)): the noise level the standard deviations are scaled by, pixels.
  double sigma0_px = 0;
  int corners = 0;          ///< N, corners in the final fit
  int free_parameters = 0;  ///< P
  int used_views = 0;
  std::vector<std::string> failed_views;   ///< names of views without a detected board
  std::vector<std::string> outlier_views;  ///< names flagged by the outlier rule
  bool refit = false;                      ///< outliers were excluded and the fit repeated
  /// How the joint Ceres refinement of the final fit stopped (for known intrinsics: the worst
  /// of the views' own refinements), and Ceres' message.
  Termination termination = Termination::Converged;
  std::string message;
  int ceres_iterations = 0;
  bool covariance_ok = false;  ///< false when the covariance was off or rank deficient

  /// "N of M views used, RMS ... px (sigma x ..., y ... px)", then (`with_intrinsics`) the
  /// intrinsics with their standard deviations, the views without a board and the outlier
  /// views, one line each.
  std::string briefReport(bool with_intrinsics = true) const;
  /// RMS values, counts, failed and outlier views, termination, the intrinsics with standard
  /// deviations ({"fx": {"value", "sigma"}, ...}) and per view its errors and pose (rvec and
  /// tvec with standard deviations).
  nlohmann::json toJson() const;
};

/// Zhang's calibration of one camera from board detections (all from images of one size).
/// InputError when fewer than options.min_views views have a board (the message lists the
/// failed views), or when the views are of different sizes.
IntrinsicsResult calibrateIntrinsics(const std::vector<BoardDetection>& detections, const BoardSpec& board,
                                     const IntrinsicsOptions& options = {}, Progress* progress = nullptr);

/// Extrinsics only: the pose of each detected board under known intrinsics (cv::solvePnP,
/// then a Ceres refinement), with per-view RMS and pose standard deviations (sigma^2 from that
/// view's residuals, 2 n - 6 degrees of freedom). Views without a board keep detected = false.
std::vector<ViewCalibration> estimateBoardPoses(const std::vector<BoardDetection>& detections,
                                                const BoardSpec& board, const Camera& intrinsics,
                                                bool covariance = true);

}  // namespace vdbscan
