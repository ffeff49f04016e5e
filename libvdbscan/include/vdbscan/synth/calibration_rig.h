// Simulated calibration captures with exact ground truth: where the chessboard is in each
// photograph of a turntable calibration (the board lying on the turning table, plus tilted
// views held in front of the camera) and of a two-camera stereo rig.
//
// Frames and units: millimetres. The board frame is BoardSpec's (calib/board.h: inner corner
// (0, 0) at the origin, board plane z = 0, z pointing away from a camera that sees the board's
// front).
// Camera frames are the project's (x right, y down the image, z along the optical axis). The
// table frame has z up along the turntable axis and its origin on the table top at the axis.
// Poses are cam_from_board, so the exact corner projections of view i are
// projectBoard(board, camera, cam_from_board[i]) (calib/board.h).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "vdbscan/geometry/camera.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {

/// A turntable calibration capture (the turntable paper's set-up): one fixed camera looking
/// down at the table; for every table position a photograph of the board lying on the table;
/// then extra photographs of the board held up at other orientations, so that not all board
/// views are coplanar (which is what pins down the principal point and the focal length).
struct TurntableCaptureSpec {
  /// Intrinsics and image size of the camera (its pose is ignored). The default is a 5 MP
  /// (2560x1920) camera with a 1400 px focal length (85 by 69 degrees, a wide-angle lens, so
  /// that the board can fill the frame from close by), barrel distortion, principal point off
  /// the image centre.
  Camera camera = defaultCamera();
  double distance = 400;      ///< camera centre to the table origin, mm, > 0
  double elevation_deg = 40;  ///< of the camera above the table plane, degrees, (0, 90)
  int positions = 24;         ///< table positions, equally spaced over a full turn, >= 1
  double board_offset = 20;   ///< board centre from the axis (along table x at angle 0), mm
  /// Tilted views: `tilted_views` poses with the board centre at `tilted_distance` mm in front
  /// of the camera, the board normal tilted by `tilt_deg` from the optical axis, the tilt
  /// direction going round the circle, each view also turned about the board normal and
  /// shifted in the image plane by `tilted_shift` mm (every other view half that) towards its
  /// far side (so the boards also cover the image's edges).
  int tilted_views = 48;
  double tilt_deg = 45;
  double tilted_distance = 600;
  double tilted_shift = 80;
  /// Bring each tilted view closer along its line of sight until the board (margin included)
  /// just fits in the image, as a user filling the frame would: large boards in the image pin
  /// the principal point down best.
  bool fill_image = true;
  /// The printed white border around the squares, in squares (as the renderer's
  /// ChessboardRenderOptions::border_squares): it must be inside the image too.
  double border_squares = 1.0;
  void validate() const;  ///< InputError naming the bad field

  static Camera defaultCamera();
};

struct TurntableCapture {
  Camera camera;  ///< intrinsics, identity pose
  Eigen::Isometry3d cam_from_table = Eigen::Isometry3d::Identity();
  int positions = 0;  ///< the first `positions` poses are the table positions, in order
  std::vector<Eigen::Isometry3d> cam_from_board;  ///< table positions, then the tilted views
  /// Table angle of each position, radians about the table's z axis (i * 2 pi / positions).
  std::vector<double> angles_rad;
};

/// Renders every view of the capture with `options` (view i with noise seed first_seed + i).
std::vector<cv::Mat> renderTurntableCapture(const TurntableCapture& capture, const BoardSpec& board,
                                            const ChessboardRenderOptions& options,
                                            std::uint32_t first_seed = 1);

/// Builds the capture for `board`. InputError when a view would put part of the board (its
/// margin included) closer than `margin_px` to the image border or behind the camera: the
/// classic detector is slow and unreliable on cut boards, so a usable capture keeps every
/// board whole in the image.
TurntableCapture makeTurntableCapture(const TurntableCaptureSpec& spec, const BoardSpec& board,
                                      double margin_px = 10);

/// A stereo rig: two cameras, `right_from_left` between them, both seeing the board at each of
/// `pairs` poses: the board centre at `board_centre_in_left`, its normal tilted by `tilt_deg`
/// from the optical axis in a direction going round the circle, turned about its normal.
struct StereoRigSpec {
  Camera left = defaultLeft(), right = defaultRight();  ///< intrinsics (poses ignored)
  /// Default: 120 mm baseline, converging by 8 degrees (about the y axis).
  Eigen::Isometry3d right_from_left = defaultRightFromLeft();
  int pairs = 12;  ///< >= 1
  /// mm, left camera frame; z > 0. Default: 900 mm ahead, 20 mm right (between the cameras).
  Eigen::Vector3d board_centre_in_left = Eigen::Vector3d(20, 0, 900);
  double tilt_deg = 31.5;       ///< board normal from the optical axis
  double border_squares = 1.0;  ///< as TurntableCaptureSpec::border_squares
  void validate() const;        ///< InputError naming the bad field

  static Camera defaultLeft();
  static Camera defaultRight();
  static Eigen::Isometry3d defaultRightFromLeft();
};

struct StereoRig {
  Camera left, right;  ///< intrinsics, identity pose
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Isometry3d> left_from_board;  ///< per pair; right: right_from_left * this
};

/// Builds the rig's poses for `board`; InputError as makeTurntableCapture() when a board is not
/// wholly inside both images.
StereoRig makeStereoRig(const StereoRigSpec& spec, const BoardSpec& board, double margin_px = 10);

/// The rig's photographs, pair by pair.
struct StereoImages {
  std::vector<cv::Mat> left, right;
};
/// Renders every pair of `rig` with `options` (pair i: noise seed 1 + i on the left image,
/// 100 + i on the right one).
StereoImages renderStereoRig(const StereoRig& rig, const BoardSpec& board,
                             const ChessboardRenderOptions& options);

/// True when the whole printed board (squares and a white border of `border_squares`) at
/// `cam_from_board` is in front of `camera` and at least `margin_px` inside its image.
bool boardInsideImage(const Camera& camera, const Eigen::Isometry3d& cam_from_board, const BoardSpec& board,
                      double margin_px, double border_squares = 1.0);

}  // namespace vdbscan
