// The one camera model of vdbscan: pinhole with radial-tangential (Brown-Conrady, OpenCV
// order k1 k2 p1 p2 k3) distortion and a rigid pose `cam_from_world`.
//
// Frames: world (metres or whatever unit the data set uses), camera (x right, y down, z along
// the optical axis), image (pixels). Pixel convention, as OpenCV and Middlebury: (0,0) is the
// centre of the top-left pixel, so pixel (i, j) covers [i-0.5, i+0.5) x [j-0.5, j+0.5) and
// the image covers [-0.5, width-0.5) x [-0.5, height-0.5).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

namespace vdbscan {

using Matrix34d = Eigen::Matrix<double, 3, 4>;

/// Lens distortion on normalised image coordinates (x/z, y/z), OpenCV's model.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;

  bool isZero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
  /// Undistorted normalised point -> distorted normalised point.
  Eigen::Vector2d distort(const Eigen::Vector2d& undistorted) const;
  /// Inverse of distort() by fixed-point / Newton iteration, to about 1e-12 within the
  /// model's monotonic range.
  Eigen::Vector2d undistort(const Eigen::Vector2d& distorted) const;
};

/// A ray in world coordinates; `direction` has unit length.
struct Ray {
  Eigen::Vector3d origin;
  Eigen::Vector3d direction;
  Eigen::Vector3d at(double t) const { return origin + t * direction; }
};

/// A half-space n.x + d >= 0 (n unit length, world frame).
struct Plane {
  Eigen::Vector3d normal;
  double offset = 0;
  double signedDistance(const Eigen::Vector3d& x) const { return normal.dot(x) + offset; }
};

class Camera {
 public:
  Camera() = default;
  /// `K` upper triangular with K(2,2) = 1 and fx, fy > 0 (pixels); `width`, `height` in pixels
  /// (> 0). Throws InputError otherwise.
  Camera(const Eigen::Matrix3d& K, const Eigen::Isometry3d& cam_from_world, int width, int height,
         const Distortion& distortion = {});

  /// Decomposes P = s K [R | t] (RQ decomposition): K with positive focal lengths and
  /// K(2,2) = 1, R a proper rotation. Throws InputError when P's left 3x3 block is singular.
  static Camera fromProjectionMatrix(const Matrix34d& P, int width, int height);

  /// A camera at `center_in_world` whose optical axis points at `target_in_world`, with the
  /// image's up direction (camera -y) as close to `up_in_world` as the axis allows. InputError
  /// when the centre equals the target or `up_in_world` is parallel to the axis.
  static Camera lookAt(const Eigen::Vector3d& center_in_world, const Eigen::Vector3d& target_in_world,
                       const Eigen::Vector3d& up_in_world, const Eigen::Matrix3d& K, int width, int height,
                       const Distortion& distortion = {});

  const Eigen::Matrix3d& K() const { return K_; }
  double fx() const { return K_(0, 0); }
  double fy() const { return K_(1, 1); }
  double cx() const { return K_(0, 2); }
  double cy() const { return K_(1, 2); }
  double skew() const { return K_(0, 1); }
  const Distortion& distortion() const { return distortion_; }
  const Eigen::Isometry3d& camFromWorld() const { return cam_from_world_; }
  Eigen::Isometry3d worldFromCam() const { return cam_from_world_.inverse(); }
  int width() const { return width_; }
  int height() const { return height_; }

  /// Optional label, usually the image's base name ("dinoSR0001").
  const std::string& name() const { return name_; }
  void setName(const std::string& name) { name_ = name; }

  void setDistortion(const Distortion& d) { distortion_ = d; }
  void setCamFromWorld(const Eigen::Isometry3d& cam_from_world) { cam_from_world_ = cam_from_world; }

  /// Camera centre in world coordinates.
  Eigen::Vector3d center() const;
  /// Unit optical axis (camera +z) in world coordinates.
  Eigen::Vector3d viewDirection() const;
  /// K [R | t] (distortion not included).
  Matrix34d projectionMatrix() const;

  /// World point -> pixel, distortion applied. No visibility check.
  Eigen::Vector2d project(const Eigen::Vector3d& point_in_world) const;
  /// As project(); returns false (and leaves `pixel` unset) when the point is not in front of
  /// the camera (camera z <= 0).
  bool project(const Eigen::Vector3d& point_in_world, Eigen::Vector2d* pixel) const;
  /// Pixel + depth (camera z, world units) -> world point; inverse of project().
  Eigen::Vector3d unproject(const Eigen::Vector2d& pixel, double depth) const;
  /// Normalised undistorted direction (x, y, 1) in the camera frame for a pixel.
  Eigen::Vector3d pixelToCameraDirection(const Eigen::Vector2d& pixel) const;
  /// World ray from the centre through `pixel` (distortion removed).
  Ray ray(const Eigen::Vector2d& pixel) const;
  /// Whether `pixel` lies in [-0.5, width-0.5) x [-0.5, height-0.5).
  bool inImage(const Eigen::Vector2d& pixel) const;

  /// The four side planes of the viewing frustum (inside: signedDistance >= 0), through the
  /// camera centre; with distortion they enclose the rays of the whole image border (sampled),
  /// so every point that projects into the image is inside all four.
  std::array<Plane, 4> frustumPlanes() const;

  /// Where undistorted normalised coordinates (x/z, y/z) can still reach the image: the
  /// bounding box of the undistorted image border (65 samples per side), padded by 5 % of its
  /// size for that sampling. A point outside it projects outside the image. Without
  /// distortion, the exact box of the image's corners, padded the same way.
  Eigen::AlignedBox2d undistortedImageBounds() const;

 private:
  Eigen::Matrix3d K_ = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d K_inv_ = Eigen::Matrix3d::Identity();
  Eigen::Isometry3d cam_from_world_ = Eigen::Isometry3d::Identity();
  Distortion distortion_;
  int width_ = 0;
  int height_ = 0;
  std::string name_;
};

/// An ordered set of cameras, one per image of a data set.
using CameraSet = std::vector<Camera>;

}  // namespace vdbscan
