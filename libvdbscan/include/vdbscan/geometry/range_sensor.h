// Range sensors beside Camera (DESIGN.md, "Sensors and simulation"): the pinhole depth camera
// and its range image, and the conservative footprint of a box in that image that range
// evidence (fusion/range_evidence.h) classifies with.
//
// A depth image stores camera-z depth (not distance along the ray), in world units, per pixel,
// row-major from the top-left pixel; 0 means "no return". Pixel convention as Camera: pixel
// (i, j) covers [i - 0.5, i + 0.5) x [j - 0.5, j + 0.5) of the image plane and its reading is
// taken along the ray through its centre.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// One range image of a pinhole depth camera (OpenCV distortion model, geometry/lens.h).
struct DepthImage {
  Camera camera;             ///< intrinsics, distortion, cam_from_world; its size is the image's
  std::vector<float> depth;  ///< camera z, world units, width * height row by row; 0 = no return
  std::string name;          ///< where it came from (file name), for messages and reports

  int width() const { return camera.width(); }
  int height() const { return camera.height(); }
  float at(int i, int j) const { return depth[static_cast<std::size_t>(j) * camera.width() + i]; }
  /// Readings > 0.
  std::size_t returns() const;
  /// Throws InputError naming `name` when the camera has no image size, the depth array is not
  /// width * height long, or a reading is NaN, infinite or negative (with its pixel).
  void validate() const;
};

/// An inclusive pixel rectangle; `clipped` when the enclosed footprint reaches outside the
/// image (the rectangle is then already cut to the image); empty when i0 > i1 or j0 > j1.
struct PixelRect {
  int i0 = 0, j0 = 0, i1 = -1, j1 = -1;
  bool clipped = false;
  bool empty() const { return i0 > i1 || j0 > j1; }
};

/// The footprint of a pinhole depth camera for conservative box tests: precomputes where
/// undistorted normalised coordinates can still reach the image.
class DepthFootprint {
 public:
  explicit DepthFootprint(const Camera& camera);
  /// A rectangle enclosing every pixel that a point of the convex hull of `corners_in_cam`
  /// (camera frame, all with z > 0) projects to, distortion included (interval arithmetic on
  /// the lens model, so the bound is guaranteed and inclusion-monotone: the rectangle of a
  /// sub-box lies inside the rectangle of the box).
  PixelRect rect(const Eigen::Vector3d* corners_in_cam, int count) const;

 private:
  double fx_, fy_, cx_, cy_, skew_;
  double lens_[5];
  bool distorted_;
  int width_, height_;
  double nx0_ = -1e300, nx1_ = 1e300, ny0_ = -1e300, ny1_ = 1e300;
};

/// A 4x4 rigid pose matrix as an isometry. InputError, prefixed with `what` (the file), when
/// the bottom row is not 0 0 0 1, an entry is not finite, or the 3x3 block is not a rotation
/// (|R^T R - I| > `tolerance` in any entry, or det R < 0).
Eigen::Isometry3d rigidFromMatrix(const Eigen::Matrix4d& m, const std::string& what, double tolerance = 1e-4);

}  // namespace vdbscan
