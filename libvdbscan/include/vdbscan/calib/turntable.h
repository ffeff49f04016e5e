// Turntable geometry from the chessboard poses of a rotating-table sequence.
//
// Set-up (the turntable paper): one fixed camera; the board lies on the table, so for each
// table position i its pose cam_from_board_i is also the pose of the object standing on the
// table: the object view's cam_from_world, with the world frame the board frame. All poses
// of a turntable are rotations of one another about a fixed axis:
//   cam_from_board_i = A(theta_i) * cam_from_board_0,
// with A(theta) the rotation by theta about the axis (a line in the camera frame).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "vdbscan/calib/board.h"

namespace vdbscan {

struct TurntableFitOptions {
  /// Replace the measured poses by the exact circle model A(theta_i) * cam_from_board_0
  /// (axis, angles and the reference pose fitted to all positions), which averages the pose
  /// noise of the single views out of the axis-parallel components.
  bool regularize = false;
  /// Fewest positions for an axis fit (two give an axis, three check it).
  int min_positions = 3;
  void validate() const;  ///< InputError naming the bad field
};

/// The fitted turntable.
struct TurntableFit {
  Eigen::Vector3d axis_in_cam = Eigen::Vector3d::UnitZ();  ///< unit direction, camera frame
  /// The point of the axis nearest to the board origin at position 0, camera frame (board units).
  Eigen::Vector3d axis_point_in_cam = Eigen::Vector3d::Zero();
  /// Table angle of each position relative to position 0, radians, right-handed about
  /// axis_in_cam; the axis sign is chosen so that the angles mostly increase.
  std::vector<double> angles_rad;
  /// cam_from_board_0 of the circle model.
  Eigen::Isometry3d cam_from_board0 = Eigen::Isometry3d::Identity();
  /// Deviation of the measured poses from the circle model: RMS over positions of the
  /// rotation angle between them (degrees) and of the board-origin distance (board units).
  double rms_rotation_deg = 0, rms_translation = 0;
  /// The object views' cam_from_world: the measured poses, or the circle model's when
  /// TurntableFitOptions::regularize.
  std::vector<Eigen::Isometry3d> cam_from_world;
};

/// Fits the axis, the angles and the reference pose to a sequence of board poses (in table
/// order). InputError with fewer than options.min_positions poses or when the poses are not
/// rotations about a common axis (all identical).
TurntableFit fitTurntable(const std::vector<Eigen::Isometry3d>& cam_from_board,
                          const TurntableFitOptions& options = {});

/// Resolves the 180-degree corner-order ambiguity along a sequence: each pose after the first
/// is replaced by pose * board.flip() when that is closer in rotation to the (resolved)
/// previous pose, i.e. when the detector numbered the corners from the other end. Returns, per
/// pose, whether it was flipped; the caller reverses those detections' corners to match. The
/// first pose fixes the convention for the whole sequence.
std::vector<bool> resolveCornerOrder(std::vector<Eigen::Isometry3d>& cam_from_board, const BoardSpec& board);

}  // namespace vdbscan
