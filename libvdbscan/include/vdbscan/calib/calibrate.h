// The calibration pipeline behind `vdbscan calibrate`: detection, Zhang intrinsics (or known
// ones), board poses with uncertainties, and the turntable model; plus its outputs (camera
// set, OpenCV YAML, JSON report, overlays).
//
// Units: pixels for intrinsics, board units (the square size's, mm) for translations, so the
// camera set's world unit is "mm". Frames: each view's camera has cam_from_world =
// cam_from_board of that view (calib/board.h); for a turntable, world = the board frame, which
// turns with the object.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/calib/board.h"
#include "vdbscan/calib/turntable.h"
#include "vdbscan/calib/zhang.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

enum class CalibrationMode {
  Full,            ///< intrinsics and every view's pose
  IntrinsicsOnly,  ///< intrinsics only (the camera set is one camera with identity pose)
  ExtrinsicsOnly,  ///< poses under known intrinsics (CalibrationOptions::known_intrinsics)
};

/// Names "full", "intrinsics" and "extrinsics" (toString, parseEnum: core/enum_names.h).
template <>
struct EnumNames<CalibrationMode> {
  static constexpr const char* what = "calibration mode";
  static constexpr std::pair<CalibrationMode, const char*> table[] = {
      {CalibrationMode::Full, "full"},
      {CalibrationMode::IntrinsicsOnly, "intrinsics"},
      {CalibrationMode::ExtrinsicsOnly, "extrinsics"}};
};

struct CalibrationOptions {
  CalibrationMode mode = CalibrationMode::Full;
  DetectionOptions detection;
  IntrinsicsOptions intrinsics;
  /// The first `turntable_views` images are the turntable positions, in table order (the rest
  /// are extra pattern views, for the intrinsics only); 0 = no turntable. With a turntable the
  /// camera set holds one camera per position, corner order is made consistent along the
  /// sequence and the axis is fitted.
  int turntable_views = 0;
  TurntableFitOptions turntable;
  /// Intrinsics for ExtrinsicsOnly (K, distortion, image size; the pose is ignored).
  std::optional<Camera> known_intrinsics;
  /// Threads of every stage (the board detection of calibrateImages); detection.parallelism is
  /// not used. The result does not depend on it.
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the bad field
};

struct CalibrationResult {
  CalibrationMode mode = CalibrationMode::Full;
  BoardSpec board;
  std::vector<BoardDetection> detections;  ///< per image, corner order as used (after flips)
  IntrinsicsResult intrinsics;             ///< for ExtrinsicsOnly: the known camera, sigma 0
  std::vector<bool> flipped;               ///< per image: corner order reversed for consistency
  std::optional<TurntableFit> turntable;
  /// The camera set written to --out: see CalibrationOptions::turntable_views and the modes.
  CameraSet cameras;
  /// Turntable: the plane the object stands on, in the world (= board) frame of `cameras`: the
  /// board plane z = 0, its normal towards the cameras (the object's side; all camera centres
  /// are on it). Written to cameras.json as "support_plane", where `openDataset` finds it.
  std::optional<Plane> support_plane;

  /// The intrinsics' report (IntrinsicsResult::briefReport; for ExtrinsicsOnly without the
  /// intrinsics, which were given) and the turntable axis with its off-circle RMS.
  std::string briefReport() const;
  /// The JSON report: mode, board, RMS values, per-view errors and poses with standard
  /// deviations (with the image, the failure and the corner-order flip), intrinsics with
  /// standard deviations, turntable axis and angles.
  nlohmann::json toJson() const;
};

/// Detects the board in `image_paths` and calibrates. Errors: IoError/InputError for
/// unreadable images, InputError for images of different sizes, too few views with a board,
/// a turntable position without a board, or ExtrinsicsOnly without (or with mismatched)
/// intrinsics.
CalibrationResult calibrateImages(const std::vector<std::string>& image_paths, const BoardSpec& board,
                                  const CalibrationOptions& options = {}, Progress* progress = nullptr);

/// The same from detections already made (image order = detection order).
CalibrationResult calibrateDetections(std::vector<BoardDetection> detections, const BoardSpec& board,
                                      const CalibrationOptions& options = {}, Progress* progress = nullptr);

/// Writes the camera set atomically in the format its name asks for: `*.json` the project's
/// cameras.json (units "mm"), `*_par.txt` Middlebury (InputError when the lens has distortion,
/// which that format cannot hold: calibrate with radial 0 and no tangential terms), `*.yml`,
/// `*.yaml` or `*.xml` OpenCV FileStorage (io/opencv_calibration.h: camera_matrix,
/// distortion_coefficients, image size, the intrinsics' standard deviations, per view rvec and
/// tvec). InputError for another extension. Known intrinsics for CalibrationOptions come from
/// io/opencv_calibration.h's readIntrinsics().
void writeCalibration(const std::string& path, const CalibrationResult& result);

/// Draws the detected corners (green circles) and the reprojected ones (red crosses) on the
/// image of view `index` (read from its path), 8-bit BGR.
cv::Mat drawCalibrationOverlay(const CalibrationResult& result, int index);

/// Writes one overlay PNG per view with a board into `dir` ("NAME.png"); returns the paths.
std::vector<std::string> writeCalibrationOverlays(const std::string& dir, const CalibrationResult& result);

}  // namespace vdbscan
