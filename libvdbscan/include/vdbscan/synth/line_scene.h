// The synthetic protocol of the laser-camera paper (Sorg): random 3-D lines seen by a simulated
// camera and crossing the scan plane of a simulated 2-D laser, with exact ground truth, for
// the tests and benchmarks of laser/laser_camera.h.
//
// Frames and units as laser/laser_camera.h: millimetres, camera frame x right, y down, z
// forward; laser frame with the scan plane z = 0.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <random>
#include <utility>
#include <vector>

#include "vdbscan/laser/laser_camera.h"

namespace vdbscan {

struct LineSceneOptions {
  int lines = 20;
  double image_noise_px = 0;  ///< std. dev. of the Gaussian noise on each image end point
  double range_noise = 0;     ///< std. dev. of the laser point along its beam (laser units)
  /// A 640x480 camera (the TAPAS camera's K) and a laser 120 mm to the side of it, rotated by
  /// a few degrees; lines cross the scan plane 1 to 3 m away in the camera's view.
  double focal_px = 646.0;
  int width = 640, height = 480;
  Eigen::Isometry3d cam_from_laser = Eigen::Isometry3d::Identity();  ///< set by the constructor
  /// All lines parallel to one direction (the degenerate case) instead of random directions.
  bool parallel = false;
  LineSceneOptions();
  void validate() const;  ///< InputError naming the bad field
};

struct LineScene {
  Eigen::Isometry3d cam_from_laser;                                         ///< ground truth
  std::vector<PlaneConstraint> constraints;                                 ///< one laser point per line
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> image_segments;  ///< noisy, pixels
};

/// One random scene of the protocol: each 3-D line crosses the laser's scan plane at a point
/// in front of both sensors; its image is the segment between the projections of the points
/// 250 mm either side of the crossing (kept inside the image), with noise added to both end
/// points; the plane constraint is built from the noisy segment.
LineScene simulateLineScene(const LineSceneOptions& options, std::mt19937& rng);

}  // namespace vdbscan
