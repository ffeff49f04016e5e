// Range sensors beside Camera (DESIGN.md, "Sensors and simulation"): the pinhole depth camera,
// the laser stripe scanner and the 2-D line scanner, their range images, and the conservative
// footprint of a box in such an image that range evidence (fusion/range_evidence.h) classifies
// with.
//
// Fan sensors (RangeModel::Stripe and Line, Reed & Allen's laser stripe scanner): a point source
// sweeps a fan of rays in a plane. In the sensor frame the fan lies in the x-z plane, the ray of
// column i leaves the origin at angle a_i = angle0 + i * angle_step from +z towards +x
// (|a_i| < 90 degrees), and a reading is the distance along the ray (the distance from the
// sensor's y axis). A stripe scanner is moved linearly perpendicular to its plane: row j is the
// fan at y = j * pitch, and its reading stands for the slab [(j - 0.5) pitch, (j + 0.5) pitch)
// as a pixel's stands for its square. A line scanner (on a turntable or an arm) gives a sequence
// of profiles, each one row with its own pose (FanGeometry::profiles), its reading standing for
// the slab |y| < pitch / 2 of its own frame (pitch: the profile's thickness).
//
// A depth image stores camera-z depth (not distance along the ray), in world units, per pixel,
// row-major from the top-left pixel; 0 means "no return". Pixel convention as Camera: pixel
// (i, j) covers [i - 0.5, i + 0.5) x [j - 0.5, j + 0.5) of the image plane and its reading is
// taken along the ray through its centre.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// The geometry of a range image.
enum class RangeModel : std::uint8_t {
  Pinhole,  ///< a depth camera: camera z per pixel (Camera's intrinsics and distortion)
  Stripe,   ///< a laser stripe scanner: rows = stripe positions, columns = fan angles
  Line      ///< a 2-D line scanner: each row a profile (a fan) with its own pose
};

template <>
struct EnumNames<RangeModel> {
  static constexpr const char* what = "range sensor";
  static constexpr std::pair<RangeModel, const char*> table[] = {
      {RangeModel::Pinhole, "depth"}, {RangeModel::Stripe, "stripe"}, {RangeModel::Line, "line"}};
};

/// The fan of RangeModel::Stripe and Line (see the file comment for the frame).
struct FanGeometry {
  double angle0 = 0;      ///< angle of column 0 from +z towards +x, radians
  double angle_step = 0;  ///< radians per column, > 0
  /// World units, > 0: Stripe, the spacing of the stripe positions along y; Line, the
  /// thickness of the slab a profile's readings stand for.
  double pitch = 0;
  /// Line only: sensor_from_world of each row (profile), one per row.
  std::vector<Eigen::Isometry3d> profiles;
};

/// One range image: of a pinhole depth camera (OpenCV distortion model, geometry/lens.h) by
/// default, or of a fan sensor (`model`, `fan`).
struct DepthImage {
  /// Pinhole: intrinsics, distortion, cam_from_world. Fan sensors: only the image size
  /// (columns x rows) and, for Stripe, the pose (sensor_from_world as cam_from_world; for Line
  /// the first profile's, for previews). Its size is the image's.
  Camera camera;
  /// Pinhole: camera z; fan sensors: distance along the ray. World units, width * height row by
  /// row; 0 = no return.
  std::vector<float> depth;
  std::string name;  ///< where it came from (file name), for messages and reports
  RangeModel model = RangeModel::Pinhole;
  FanGeometry fan;  ///< Stripe and Line

  int width() const { return camera.width(); }
  int height() const { return camera.height(); }
  float at(int i, int j) const { return depth[static_cast<std::size_t>(j) * camera.width() + i]; }
  /// Readings > 0.
  std::size_t returns() const;
  /// Throws InputError naming `name` when the camera has no image size, the depth array is not
  /// width * height long, or a reading is NaN, infinite or negative (with its pixel); for fan
  /// sensors also when the fan reaches 90 degrees from +z, angle_step or pitch is not > 0, or a
  /// Line scan has not one profile pose per row.
  void validate() const;

  /// sensor_from_world of row `j` (Pinhole and Stripe: the camera's pose, any row).
  Eigen::Isometry3d sensorFromWorld(int j) const;
  /// The world point of a reading `range` (camera z or distance along the ray) at pixel (i, j).
  Eigen::Vector3d point(int i, int j, double range) const;
  /// Pinhole and Stripe: the continuous pixel (i, j) of a world point and its range (camera z,
  /// or distance from the sensor's y axis); false when the point is not in front of the sensor
  /// (z <= 0). Line scans: use rangeViews() (a point has no single row).
  bool project(const Eigen::Vector3d& point_in_world, Eigen::Vector2d* pixel, double* range) const;
};

/// The images a range image is made of for projection: a Line scan as one single-row Stripe
/// image per profile (its pose, `pitch` its slab's thickness, named "NAME row J"); any other
/// image as itself.
std::vector<DepthImage> rangeViews(const DepthImage& image);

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

/// A parallelepiped of a range image, as seen by RangeFootprint::box.
struct RangeBox {
  enum class Place : std::uint8_t {
    InView,     ///< wholly in front of the sensor: `rect`, `near` and `far` hold
    Behind,     ///< wholly behind it (z <= 0): not observed
    Straddles,  ///< crosses the sensor's z = 0 plane
  };
  Place place = Place::Behind;
  PixelRect rect;            ///< every cell a point of the box falls in (clipped to the image)
  double near = 0, far = 0;  ///< lower and upper bound of the range over the box, world units
};

/// The footprint of a box in a Pinhole or Stripe range image (for a Line scan, one per
/// rangeViews() image), for conservative box tests.
class RangeFootprint {
 public:
  /// `profile`: the image is one profile of a line scan (one row): the box's extent across the
  /// profile plane is ignored (rows are always 0 and never clipped; the line scan's evidence
  /// decides which profile stands for which part of the box).
  explicit RangeFootprint(const DepthImage& image, bool profile = false);
  /// `corners_in_sensor`: the 8 corners of a parallelepiped in the sensor frame, corner k =
  /// c0 + (k & 1) e0 + (k & 2 ? e1 : 0) + (k & 4 ? e2 : 0). Pinhole: DepthFootprint's rectangle
  /// and camera-z range. Stripe: rows from the y range, columns from the fan-angle range (exact:
  /// the angle is monotone in x / z), `far` the largest corner distance from the y axis, `near`
  /// the distance from the y axis to the box (over its 12 edges; exact).
  RangeBox box(const Eigen::Vector3d* corners_in_sensor) const;

 private:
  RangeModel model_;
  bool profile_;
  DepthFootprint pinhole_;
  double angle0_ = 0, angle_step_ = 1, pitch_ = 1;
  int width_, height_;
};

/// A 4x4 rigid pose matrix as an isometry. InputError, prefixed with `what` (the file), when
/// the bottom row is not 0 0 0 1, an entry is not finite, or the 3x3 block is not a rotation
/// (|R^T R - I| > `tolerance` in any entry, or det R < 0).
Eigen::Isometry3d rigidFromMatrix(const Eigen::Matrix4d& m, const std::string& what, double tolerance = 1e-4);

}  // namespace vdbscan
