// Triangulation of points seen in several calibrated views: N-view linear (DLT) estimate, then
// Levenberg–Marquardt refinement of the reprojection error through the full camera model
// (distortion included; a 3x3 solve per step, derivatives by Ceres' Jets, no Ceres problem per
// point), and the covariance of each 3-D point.
//
// Frames and units: observations are pixels of each camera (Camera convention, distorted, as
// detected); points are in the world frame of the cameras (`point_in_world`, world units).
// The DLT works on undistorted normalised coordinates (Hartley and Zisserman, Multiple View
// Geometry, 2nd ed., sec. 12.2), so it is already the exact answer when there is no noise.
// Covariance: sigma^2 (J^T J)^-1 with J the Jacobian of the pixel residuals at the optimum and
// sigma the observation noise (TriangulationOptions::pixel_sigma, px) — first-order
// propagation (H&Z sec. 5.2); with distortion J includes it.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/termination.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

struct TriangulationOptions {
  bool refine = true;       ///< Levenberg-Marquardt refinement after the DLT
  int max_iterations = 20;  ///< Levenberg-Marquardt iterations of the refinement, >= 1
  bool covariance = true;   ///< compute TriangulatedPoint::covariance
  /// Standard deviation of one pixel coordinate of an observation (px, > 0), the scale of the
  /// covariance. 0.1 px is what ellipse-fitted mark centres and refined chessboard corners
  /// reach on sharp images; set it to what your detector gives.
  double pixel_sigma = 0.1;
  /// Threads of triangulatePoints; the points do not depend on it.
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the bad field
};

/// One triangulated point.
struct TriangulatedPoint {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d dlt_in_world = Eigen::Vector3d::Zero();  ///< the linear estimate
  /// 3x3 covariance of point_in_world (world units^2); zero when not computed or not ok.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  double rms_px = 0;         ///< RMS reprojection error over the views (both coordinates)
  double max_angle_deg = 0;  ///< largest angle between two of its viewing rays
  int views = 0;
  bool in_front = false;  ///< in front of every camera (camera z > 0)
  bool covariance_ok = false;
  /// How the refinement stopped (Converged without refinement: the DLT is closed form).
  Termination termination = Termination::Converged;
  /// point_in_world, sigma (per axis), covariance (9 numbers, row-major), rms_px, max_angle_deg.
  nlohmann::json toJson() const;
};

/// Linear N-view triangulation (DLT on undistorted normalised coordinates, one reweighting
/// pass by 1 / depth so that every view weighs by its reprojection error). `cameras[i]` sees the point at
/// `pixels[i]`. InputError with fewer than 2 views or different list sizes.
Eigen::Vector3d triangulateDLT(const std::vector<const Camera*>& cameras,
                               const std::vector<Eigen::Vector2d>& pixels);

/// The same on undistorted camera-frame directions (x, y, 1) (Camera::pixelToCameraDirection).
Eigen::Vector3d triangulateDLTFromDirections(const std::vector<const Camera*>& cameras,
                                             const std::vector<Eigen::Vector3d>& directions_in_camera);

/// DLT, then (options.refine) Levenberg-Marquardt on the reprojection error, then the covariance.
TriangulatedPoint triangulatePoint(const std::vector<const Camera*>& cameras,
                                   const std::vector<Eigen::Vector2d>& pixels,
                                   const TriangulationOptions& options = {});

/// One point to triangulate: which cameras (indices into a CameraSet) see it, and where.
struct PointObservations {
  std::vector<int> views;
  std::vector<Eigen::Vector2d> pixels;
};

/// Triangulates many points in parallel (options.parallelism; results in input order,
/// independent of the thread count). Throws Cancelled through `progress`; InputError when a
/// view index is out of range.
std::vector<TriangulatedPoint> triangulatePoints(const CameraSet& cameras,
                                                 const std::vector<PointObservations>& points,
                                                 const TriangulationOptions& options = {},
                                                 Progress* progress = nullptr);

/// Largest angle (degrees) between the rays from the camera centres to `point_in_world`.
double triangulationAngleDeg(const std::vector<const Camera*>& cameras,
                             const Eigen::Vector3d& point_in_world);

}  // namespace vdbscan
