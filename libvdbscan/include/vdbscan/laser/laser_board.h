// Laser–camera calibration with a chessboard as the common target (Zhang & Pless 2004): in
// every pose the camera finds the board plane (board pose under known intrinsics), the laser
// profile crosses the board, and the laser points on the board must lie on that plane.
// Built on laser_profile.h (segments of the profile), calib/zhang.h (board poses) and
// laser_camera.h (the estimator).
//
// Which laser points are on the board: without a guess, the straight profile segment whose
// distance from the laser matches the camera's distance to the board best (the sensors sit
// close together, so the two distances differ by the lever arm only), then, with the first
// estimate, every beam within `inlier_distance` of the board plane and inside the board's
// outline grown by two more squares (the board is larger than its checkered area); a few
// rounds. With a guess, the second rule from the start.
//
// Point-file scans (any 3-D scanner) have no profile: in each, the planar patches are found
// (laser/scan_planes.h) and those of the board's size kept as candidates; the board is the
// candidate, one per view, that makes the transform consistent over all views: every triple
// of views and candidates gives a transform (rotation from the three normals, translation
// from the three offsets), scored by how many views have a candidate that it maps onto the
// camera's board plane (normal within `plane_match_angle_deg`, offset within
// `inlier_distance`, the patch centre inside the board outline); the best one's patches are
// the board points, then the closed-form start, LM and the rounds of reselection as above.
// No guess is needed; a guess is used only when no consistent assignment exists (a 2-D
// scanner's profiles written as point files, whose points lie in one plane).
//
// Units: the board's (mm, from --square) for translations and residuals; frames as in
// laser_camera.h; pixels with the Camera convention.
#pragma once

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vdbscan/calib/board.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/laser/laser_camera.h"
#include "vdbscan/laser/laser_profile.h"

namespace vdbscan {

struct BoardLaserOptions {
  BoardSpec board;
  DetectionOptions detection;
  ProfileOptions profile;
  LaserCalibrationOptions calibration;
  /// The board's usable outline: the inner-corner grid grown by this many squares on every
  /// side (1 = the checkered area of a board whose outer squares are whole).
  double outline_margin_squares = 1.0;
  /// After the first estimate, beams within this distance of the board plane (board units)
  /// and inside the outline are the board's.
  double inlier_distance = 40.0;
  int rounds = 3;
  /// Point-file scans: the inlier distance of the plane search (about 3 range-noise sigmas,
  /// scan units) and the largest angle between a candidate's normal, mapped by a hypothesis,
  /// and the camera's board normal, degrees.
  double plane_distance = 10.0;
  double plane_match_angle_deg = 3.0;
  /// Threads of every stage (the board detection); detection.parallelism is not used. The
  /// result does not depend on it.
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the bad field
};

struct BoardLaserView {
  std::string image, scan;  ///< paths
  bool board_found = false;
  std::string failure;  ///< why the view was not used
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  double board_rms_px = 0;  ///< reprojection RMS of the board pose
  PlaneConstraint plane;    ///< board plane in the camera frame and the laser points on it
  std::vector<int> beams;   ///< the beams of those points (indices into a point file's points)
  /// Board outline in the image (pixels, 4 corners, distortion applied).
  std::vector<Eigen::Vector2d> outline_px;
  /// Of the laser points on the board, projected with the estimate: how many fall inside the
  /// outline in the image.
  int projected_inside = 0;
  double rms = 0;  ///< point-to-plane RMS at the estimate
};

struct BoardLaserResult {
  std::vector<BoardLaserView> views;
  /// Point-file scans: how the board points were found ("planes assigned over N of M views",
  /// or "guess" / "profile segments"), and the views whose board patch was assigned.
  std::string board_points_from;
  int assigned_views = 0;
  LaserCalibrationSummary summary;
  int used_views = 0;
  double fraction_inside = 0;  ///< over all board points of the used views
  /// The independent check: with a right transform the board's laser points project onto the
  /// board in the images. Below this fraction the transform is wrong, whatever the residuals
  /// say (e.g. a near-degenerate problem that drifted along its weak direction).
  static constexpr double kMinFractionInside = 0.5;
  bool checkFailed() const { return fraction_inside < kMinFractionInside; }
  /// "only N % of the board's laser points project inside the board outline (at least 50 %
  /// expected): the transform is wrong"; empty when the check passes.
  std::string checkFailure() const;
  /// "failed" (checkFailed), "check" (near-degenerate data), else "ok": the report's status.
  const char* status() const { return checkFailed() ? "failed" : summary.degenerate ? "check" : "ok"; }
  /// "N of M views used, P laser points on the boards; RMS before -> after (max), iterations,
  /// termination", then the estimate, its standard deviations and rcond, the fraction of the
  /// board points that project inside the outline, and a line per view not used (why).
  std::string briefReport() const;
  /// The solver's LaserCalibrationSummary::toJson() with used_views, fraction_inside and per
  /// view: image, scan, used, failure, board RMS, board distance, laser points, how many
  /// project inside the outline, point-to-plane RMS.
  nlohmann::json toJson() const;
};

/// Calibrates from pairs (scan k with image k). 2-D profiles (Hokuyo logs) locate the board by
/// their straight segments; point-file scans (.xyz, PLY; any 3-D scanner) by the plane
/// assignment above, or, when none is consistent, by the guess
/// (options.calibration.use_initial_guess) with the second rule from the start. Board
/// detection and the plane search run in parallel over views (options.parallelism); the
/// result does not depend on the thread count. InputError for different list lengths, fewer
/// than 3 usable views, or point-file scans without a consistent plane assignment and
/// without a guess.
BoardLaserResult calibrateWithBoard(const std::vector<LaserScan>& scans,
                                    const std::vector<std::string>& images, const Camera& intrinsics,
                                    const BoardLaserOptions& options = {}, Progress* progress = nullptr);

/// The image of view `index` with the board outline (green), the detected corners (blue) and
/// the scan's points projected with the estimate (red: on the board, yellow: the rest), 8-bit
/// BGR, read from the view's image path.
cv::Mat drawBoardLaserOverlay(const BoardLaserResult& result, const std::vector<LaserScan>& scans,
                              const Camera& intrinsics, int index);

/// Whether `p` lies inside the convex polygon `poly` (either orientation).
bool insideConvexPolygon(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p);

}  // namespace vdbscan
