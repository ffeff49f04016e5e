// Simulated 3-D laser scans of a chessboard in clutter, with the camera's photographs of the
// board, for the laser–camera calibration with point-file scans (laser/laser_board.h), with
// exact ground truth.
//
// The scene, in the camera frame (mm; x right, y down, z forward): a room (floor 900 mm below
// the camera, ceiling 1200 mm above, side walls 1500 mm either side, back wall 3 m ahead), two
// boxes standing on the floor, and the board (the checkered squares and a white border of
// `border_squares`, a flat plate) in a different pose for every view, 0.5 to 1 m ahead,
// tilted towards the sensors. The 3-D scanner has its own frame (x forward, y left, z up,
// turned by a few degrees and shifted from the camera: `cam_from_laser`) and scans a square
// window of rays around the board (as a scan cropped around the board), each return with
// Gaussian range noise along its ray; the board, the walls, the floor and the boxes all
// return. The photographs are synth/chessboard.h renders of the board alone.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/calib/board.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

struct BoardScanOptions {
  BoardSpec board = BoardSpec::parse("7x5", 30.0);  ///< the issue's board: 7x5 inner corners, 30 mm
  double border_squares = 1.0;                      ///< white border of the plate, in squares, >= 0
  int poses = 15;                                   ///< board poses (views), >= 1
  double range_noise = 3.0;                         ///< std. dev. along each ray, mm, >= 0
  double min_distance = 500, max_distance = 1000;   ///< board centre from the camera, mm
  /// Tilt of the board normal from the line of sight, degrees, uniform in [min, max]; in a
  /// random direction per view. Equal values of 0 give parallel boards (degenerate data).
  double min_tilt_deg = 15, max_tilt_deg = 45;
  /// Every board with the same normal (the camera's -z axis turned by min_tilt_deg about the
  /// camera's x axis), only its position and its turn about the normal varying: the
  /// translation along the boards is not determined by the laser (degenerate data).
  bool parallel = false;
  /// Rays per side of the scan window and the window's size in board diagonals.
  int rays = 160;
  double window_diagonals = 2.5;
  bool clutter = true;  ///< the room and the boxes (false: the board alone)
  /// Camera (intrinsics, image size; the pose is ignored): 1024x768, f = 900 px.
  Camera camera = defaultCamera();
  /// The scanner in the camera frame; the default: the axes of a scanner looking along the
  /// camera's axis (laser x = camera z, y = -x, z = -y), turned 4 degrees about (1, 2, 3),
  /// its origin 120 mm to the right of, 80 mm above and 30 mm ahead of the camera centre.
  Eigen::Isometry3d cam_from_laser = defaultCamFromLaser();
  std::uint32_t seed = 1;
  void validate() const;  ///< InputError naming the bad field

  static Camera defaultCamera();
  static Eigen::Isometry3d defaultCamFromLaser();
};

struct BoardScans {
  Camera camera;
  Eigen::Isometry3d cam_from_laser = Eigen::Isometry3d::Identity();  ///< ground truth
  std::vector<Eigen::Isometry3d> cam_from_board;                     ///< per view
  std::vector<std::vector<Eigen::Vector3d>> scans;                   ///< points in the laser frame, mm
  std::vector<std::vector<int>> board_points;                        ///< indices of the returns off the board
  std::vector<cv::Mat> images;                                       ///< 8-bit grey photographs
};

/// One simulated data set (deterministic for options.seed). The board poses are drawn until
/// the whole plate is in the image (10 px inside) and the scanner sees its front.
BoardScans simulateBoardScans(const BoardScanOptions& options = {});

/// Writes the set as `vdbscan calib-laser` reads it: `scan_NN.xyz` (io/laser_io.h),
/// `image_NN.png`, `intrinsics.yml` (io/opencv_calibration.h) and `truth.json` (cam_from_laser
/// as a 4x4 row-major matrix, the board poses, the options' board, noise and seed) in `dir`
/// (created). Returns the paths of the scans and images, in order.
std::pair<std::vector<std::string>, std::vector<std::string>> writeBoardScans(const BoardScans& set,
                                                                              const BoardScanOptions& options,
                                                                              const std::string& dir);

}  // namespace vdbscan
