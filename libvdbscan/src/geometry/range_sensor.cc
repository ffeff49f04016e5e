#include "vdbscan/geometry/range_sensor.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/interval.h"
#include "vdbscan/geometry/lens.h"

namespace vdbscan {

namespace {

// Slack of the rounding to pixels: corners of a box and of its voxels are projected with
// different floating-point operations; far more than their differences, far less than a pixel.
constexpr double kSlack = 1e-6;

int toInt(double x) { return static_cast<int>(std::clamp(x, -1e9, 1e9)); }

}  // namespace

std::size_t DepthImage::returns() const {
  return static_cast<std::size_t>(std::count_if(depth.begin(), depth.end(), [](float d) { return d > 0; }));
}

void DepthImage::validate() const {
  const std::string who = name.empty() ? std::string("depth image") : name;
  if (camera.width() <= 0 || camera.height() <= 0) throw InputError(who + ": the camera has no image size");
  const std::size_t n = static_cast<std::size_t>(camera.width()) * camera.height();
  if (depth.size() != n) {
    throw InputError(who + ": " + std::to_string(depth.size()) + " depth values for a " +
                     std::to_string(camera.width()) + "x" + std::to_string(camera.height()) + " camera");
  }
  if (model != RangeModel::Pinhole) {
    const double last = fan.angle0 + fan.angle_step * (camera.width() - 1);
    const double limit = M_PI / 2 - 1e-9;
    if (!(fan.angle_step > 0) || !std::isfinite(fan.angle_step) || !std::isfinite(fan.angle0))
      throw InputError(who + ": the fan's angle step must be > 0");
    if (!(std::abs(fan.angle0) < limit) || !(std::abs(last) < limit))
      throw InputError(who + ": the fan must lie within 90 degrees of the sensor's +z axis (columns from " +
                       std::to_string(fan.angle0 * 180 / M_PI) + " to " + std::to_string(last * 180 / M_PI) +
                       " degrees)");
    if (!(fan.pitch > 0) || !std::isfinite(fan.pitch))
      throw InputError(who + (model == RangeModel::Stripe ? ": the stripe pitch must be > 0"
                                                          : ": the profile thickness must be > 0"));
    if (model == RangeModel::Line && fan.profiles.size() != static_cast<std::size_t>(camera.height()))
      throw InputError(who + ": " + std::to_string(fan.profiles.size()) + " profile poses for " +
                       std::to_string(camera.height()) + " profiles");
  }
  for (std::size_t k = 0; k < n; ++k) {
    const float d = depth[k];
    if (!std::isfinite(d) || d < 0) {
      std::ostringstream ss;
      ss << who << ": pixel (" << k % camera.width() << ", " << k / camera.width() << ") has depth " << d
         << " (readings must be finite and >= 0; 0 = no return)";
      throw InputError(ss.str());
    }
  }
}

Eigen::Isometry3d DepthImage::sensorFromWorld(int j) const {
  return model == RangeModel::Line ? fan.profiles[static_cast<std::size_t>(j)] : camera.camFromWorld();
}

Eigen::Vector3d DepthImage::point(int i, int j, double range) const {
  if (model == RangeModel::Pinhole) return camera.unproject(Eigen::Vector2d(i, j), range);
  const double a = fan.angle0 + fan.angle_step * i;
  const double y = model == RangeModel::Stripe ? fan.pitch * j : 0.0;
  return sensorFromWorld(j).inverse() * Eigen::Vector3d(range * std::sin(a), y, range * std::cos(a));
}

bool DepthImage::project(const Eigen::Vector3d& w, Eigen::Vector2d* px, double* range) const {
  if (model == RangeModel::Pinhole) {
    const double z = (camera.camFromWorld() * w).z();
    if (!(z > 0) || !camera.project(w, px)) return false;
    *range = z;
    return true;
  }
  if (model == RangeModel::Line) throw InputError(name + ": a line scan projects per profile (rangeViews)");
  const Eigen::Vector3d p = camera.camFromWorld() * w;
  if (!(p.z() > 0)) return false;
  *px = Eigen::Vector2d((std::atan2(p.x(), p.z()) - fan.angle0) / fan.angle_step, p.y() / fan.pitch);
  *range = std::hypot(p.x(), p.z());
  return true;
}

std::vector<DepthImage> rangeViews(const DepthImage& image) {
  if (image.model != RangeModel::Line) return {image};
  std::vector<DepthImage> out;
  out.reserve(static_cast<std::size_t>(image.height()));
  for (int j = 0; j < image.height(); ++j) {
    DepthImage v;
    v.model = RangeModel::Stripe;
    v.fan.angle0 = image.fan.angle0;
    v.fan.angle_step = image.fan.angle_step;
    v.fan.pitch = image.fan.pitch;
    v.camera = Camera(Eigen::Matrix3d::Identity(), image.fan.profiles[static_cast<std::size_t>(j)],
                      image.width(), 1);
    v.name = image.name + " row " + std::to_string(j);
    const auto row = image.depth.begin() + static_cast<std::ptrdiff_t>(j) * image.width();
    v.depth.assign(row, row + image.width());
    out.push_back(std::move(v));
  }
  return out;
}

RangeFootprint::RangeFootprint(const DepthImage& image, bool profile)
    : model_(image.model),
      profile_(profile),
      pinhole_(image.camera),
      angle0_(image.fan.angle0),
      angle_step_(image.fan.angle_step),
      pitch_(image.fan.pitch),
      width_(image.width()),
      height_(image.height()) {
  if (model_ == RangeModel::Line)
    throw InputError(image.name + ": a line scan has one footprint per profile (rangeViews)");
}

RangeBox RangeFootprint::box(const Eigen::Vector3d* c) const {
  RangeBox b;
  double zmin = 1e300, zmax = -1e300;
  for (int k = 0; k < 8; ++k) {
    zmin = std::min(zmin, c[k].z());
    zmax = std::max(zmax, c[k].z());
  }
  if (zmax <= 0) return b;
  if (zmin <= 0) {
    b.place = RangeBox::Place::Straddles;
    return b;
  }
  b.place = RangeBox::Place::InView;
  if (model_ == RangeModel::Pinhole) {
    b.rect = pinhole_.rect(c, 8);
    b.near = zmin;
    b.far = zmax;
    return b;
  }
  // Fan: with z > 0 the angle atan(x / z) is monotone in x / z, whose range over a convex set is
  // that of its corners (a perspective map); the distance from the y axis is convex (largest at
  // a corner) and smallest on the box's outline in the x-z plane (its 12 edges there).
  double t0 = 1e300, t1 = -1e300, y0 = 1e300, y1 = -1e300, far2 = 0;
  for (int k = 0; k < 8; ++k) {
    const double t = c[k].x() / c[k].z();
    t0 = std::min(t0, t);
    t1 = std::max(t1, t);
    y0 = std::min(y0, c[k].y());
    y1 = std::max(y1, c[k].y());
    far2 = std::max(far2, c[k].x() * c[k].x() + c[k].z() * c[k].z());
  }
  double near2 = 1e300;
  for (int k = 0; k < 8; ++k) {
    for (int bit = 1; bit < 8; bit <<= 1) {
      if (k & bit) continue;
      const Eigen::Vector2d a(c[k].x(), c[k].z()), e = Eigen::Vector2d(c[k | bit].x(), c[k | bit].z()) - a;
      const double len2 = e.squaredNorm();
      const double s = len2 > 0 ? std::clamp(-a.dot(e) / len2, 0.0, 1.0) : 0.0;
      near2 = std::min(near2, (a + s * e).squaredNorm());
    }
  }
  b.near = std::sqrt(near2);
  b.far = std::sqrt(far2);
  const double u0 = (std::atan(t0) - angle0_) / angle_step_, u1 = (std::atan(t1) - angle0_) / angle_step_;
  const double v0 = y0 / pitch_, v1 = y1 / pitch_;
  PixelRect& r = b.rect;
  r.i0 = toInt(std::floor(u0 + 0.5 - kSlack));
  r.i1 = toInt(std::floor(u1 + 0.5 + kSlack));
  r.j0 = profile_ ? 0 : toInt(std::floor(v0 + 0.5 - kSlack));
  r.j1 = profile_ ? 0 : toInt(std::floor(v1 + 0.5 + kSlack));
  r.clipped = r.i0 < 0 || r.j0 < 0 || r.i1 >= width_ || r.j1 >= height_;
  r.i0 = std::max(r.i0, 0);
  r.j0 = std::max(r.j0, 0);
  r.i1 = std::min(r.i1, width_ - 1);
  r.j1 = std::min(r.j1, height_ - 1);
  return b;
}

DepthFootprint::DepthFootprint(const Camera& cam)
    : fx_(cam.fx()),
      fy_(cam.fy()),
      cx_(cam.cx()),
      cy_(cam.cy()),
      skew_(cam.skew()),
      lens_{cam.distortion().k1, cam.distortion().k2, cam.distortion().p1, cam.distortion().p2,
            cam.distortion().k3},
      distorted_(!cam.distortion().isZero()),
      width_(cam.width()),
      height_(cam.height()) {
  if (!distorted_) return;
  // Undistorted normalised coordinates that can still reach the image (Camera's padded box of
  // the undistorted border). Outside it a point projects outside the image, where a range
  // image proves nothing.
  const Eigen::AlignedBox2d bounds = cam.undistortedImageBounds();
  nx0_ = bounds.min().x();
  nx1_ = bounds.max().x();
  ny0_ = bounds.min().y();
  ny1_ = bounds.max().y();
}

PixelRect DepthFootprint::rect(const Eigen::Vector3d* c, int count) const {
  // The perspective image of a convex hull is the hull of the corner images.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (int k = 0; k < count; ++k) {
    const double inv = 1.0 / c[k].z();
    x0 = std::min(x0, c[k].x() * inv);
    x1 = std::max(x1, c[k].x() * inv);
    y0 = std::min(y0, c[k].y() * inv);
    y1 = std::max(y1, c[k].y() * inv);
  }
  double u0, u1, v0, v1;
  bool partial = false;
  if (!distorted_) {
    u0 = fx_ * x0 + skew_ * (skew_ >= 0 ? y0 : y1) + cx_;
    u1 = fx_ * x1 + skew_ * (skew_ >= 0 ? y1 : y0) + cx_;
    v0 = fy_ * y0 + cy_;
    v1 = fy_ * y1 + cy_;
  } else {
    if (x1 < nx0_ || x0 > nx1_ || y1 < ny0_ || y0 > ny1_) return PixelRect{0, 0, -1, -1, true};
    partial = x0 < nx0_ || x1 > nx1_ || y0 < ny0_ || y1 > ny1_;
    Interval xd, yd, u, v;
    distortNormalized(lens_, Interval{std::max(x0, nx0_), std::min(x1, nx1_)},
                      Interval{std::max(y0, ny0_), std::min(y1, ny1_)}, &xd, &yd);
    const double k[5] = {fx_, fy_, cx_, cy_, skew_};
    normalizedToPixel(k, xd, yd, &u, &v);
    u0 = u.lo;
    u1 = u.hi;
    v0 = v.lo;
    v1 = v.hi;
  }
  PixelRect r;
  r.i0 = toInt(std::floor(u0 + 0.5 - kSlack));
  r.i1 = toInt(std::floor(u1 + 0.5 + kSlack));
  r.j0 = toInt(std::floor(v0 + 0.5 - kSlack));
  r.j1 = toInt(std::floor(v1 + 0.5 + kSlack));
  r.clipped = partial || r.i0 < 0 || r.j0 < 0 || r.i1 >= width_ || r.j1 >= height_;
  r.i0 = std::max(r.i0, 0);
  r.j0 = std::max(r.j0, 0);
  r.i1 = std::min(r.i1, width_ - 1);
  r.j1 = std::min(r.j1, height_ - 1);
  return r;
}

Eigen::Isometry3d rigidFromMatrix(const Eigen::Matrix4d& m, const std::string& what, double tolerance) {
  if (!m.allFinite()) throw InputError(what + ": the pose has a non-finite entry");
  if (std::abs(m(3, 0)) > tolerance || std::abs(m(3, 1)) > tolerance || std::abs(m(3, 2)) > tolerance ||
      std::abs(m(3, 3) - 1) > tolerance) {
    throw InputError(what + ": the pose's bottom row is not 0 0 0 1");
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (err > tolerance || R.determinant() < 0) {
    std::ostringstream ss;
    ss << what << ": the pose's 3x3 block is not a rotation (|R^T R - I| = " << err << ", det "
       << R.determinant() << ")";
    throw InputError(ss.str());
  }
  // Files round their entries: the nearest rotation, so that Camera holds an exact one.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = m.block<3, 1>(0, 3);
  return T;
}

}  // namespace vdbscan
