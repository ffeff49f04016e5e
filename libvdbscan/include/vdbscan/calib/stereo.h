// Stereo calibration: two cameras seeing the same chessboard poses (left/right image pairs)
// -> each camera's intrinsics and the relative pose right_from_left, with uncertainties.
//
// Frames: right_from_left maps left-camera coordinates to right-camera coordinates (board
// units, mm): a point X_left = cam_from_board_left X is X_right = right_from_left X_left.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/calib/zhang.h"
#include "vdbscan/core/termination.h"

namespace vdbscan {

struct StereoOptions {
  /// Lens model and outlier rule of each camera's own calibration (applied to all its views);
  /// with exclude_outliers the pairs with an outlier view are left out of the joint fit.
  /// fix_aspect_ratio is not supported here (InputError).
  IntrinsicsOptions intrinsics;
  void validate() const;  ///< InputError naming the bad field
};

struct StereoResult {
  BoardSpec board;  ///< the board the pairs were calibrated with
  /// Each camera calibrated alone, from all its views with a board (first step).
  IntrinsicsResult left, right;
  /// Both cameras' intrinsics after the joint fit (K, distortion, size; identity pose).
  Camera left_camera, right_camera;
  std::array<double, 9> left_sigma{}, right_sigma{};  ///< as IntrinsicsResult::sigma
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();
  /// Standard deviations of right_from_left: rotation vector (rad), translation (board units).
  Vector6d right_from_left_sigma = Vector6d::Zero();
  double baseline = 0;  ///< |translation|, board units
  double rms_px = 0;    ///< joint RMS over both cameras' corners of the pairs
  int pairs = 0;        ///< pairs with the board found in both images
  /// "left/right" names of the pairs left out: a board missing in either image, or (with
  /// intrinsics.exclude_outliers) either view an outlier of its camera's own fit.
  std::vector<std::string> skipped_pairs;
  bool covariance_ok = false;
  /// How the joint Ceres refinement stopped, and Ceres' message.
  Termination termination = Termination::Converged;
  std::string message;

  /// The pairs used and the joint RMS, both cameras' intrinsics with standard deviations,
  /// right_from_left with standard deviations and the baseline, the outlier views and the pairs
  /// left out, one line each.
  std::string briefReport() const;
  /// The JSON report: pairs used and skipped, joint RMS, each camera's intrinsics with standard
  /// deviations (after the joint fit), right_from_left as rotation vector (rad) and translation
  /// (board units) with standard deviations, baseline, E and F, termination.
  nlohmann::json toJson() const;
};

/// Calibrates each camera (calibrateIntrinsics), initialises the relative pose with
/// cv::stereoCalibrate (intrinsics fixed), then refines everything jointly with Ceres — both
/// intrinsics, every pair's left board pose and right_from_left, on the reprojection error in
/// both images — and takes the covariance there (sigma^2 = SSR / (2N - P)), so the relative
/// pose's uncertainty includes that of the intrinsics. `left[i]` and `right[i]` are a pair.
/// InputError when the lists differ in length or fewer than 3 pairs show the board in both.
StereoResult calibrateStereo(const std::vector<BoardDetection>& left,
                             const std::vector<BoardDetection>& right, const BoardSpec& board,
                             const StereoOptions& options = {}, Progress* progress = nullptr);

/// The essential matrix E = [t]x R and the fundamental matrix F = K_r^-T E K_l^-1 (scaled so
/// that F(2,2) = 1, as cv::stereoCalibrate) of right_from_left = [R | t]: corresponding
/// undistorted pixels satisfy x_right^T F x_left = 0.
Eigen::Matrix3d essentialMatrix(const StereoResult& result);
Eigen::Matrix3d fundamentalMatrix(const StereoResult& result);

/// Writes the rig atomically by the name's extension: `*.json` the project's camera set with
/// two cameras, "left" (world = the left camera frame, identity pose) and "right"
/// (cam_from_world = right_from_left), units mm; `*.yml`, `*.yaml` or `*.xml` OpenCV
/// FileStorage with the names of OpenCV's stereo sample and of cv::stereoCalibrate (M1 D1 M2
/// D2 R T E F, image size, rms; io/opencv_calibration.h) plus the standard deviations.
/// InputError for another extension.
void writeStereoCalibration(const std::string& path, const StereoResult& result);

}  // namespace vdbscan
