#include "vdbscan/geometry/camera.h"

#include <Eigen/LU>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/lens.h"

namespace vdbscan {

namespace {

// Distorted point (the lens model of geometry/lens.h) and the Jacobian
// d(distorted)/d(undistorted) of OpenCV's model.
void distortWithJacobian(const Distortion& d, const Eigen::Vector2d& p, Eigen::Vector2d* out,
                         Eigen::Matrix2d* jac) {
  const double c[5] = {d.k1, d.k2, d.p1, d.p2, d.k3};
  double xd, yd;
  distortNormalized(c, p.x(), p.y(), &xd, &yd);
  (*out) << xd, yd;
  if (jac) {
    const double x = p.x(), y = p.y();
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
    const double dradial = d.k1 + r2 * (2.0 * d.k2 + 3.0 * d.k3 * r2);  // d radial / d r2
    const double cross = 2.0 * x * y * dradial + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
    (*jac) << radial + 2.0 * x * x * dradial + 2.0 * d.p1 * y + 6.0 * d.p2 * x, cross, cross,
        radial + 2.0 * y * y * dradial + 6.0 * d.p1 * y + 2.0 * d.p2 * x;
  }
}

// Pixel of a point in the camera frame: the lens model, then K.
Eigen::Vector2d cameraToPixel(const Eigen::Matrix3d& K, const Distortion& distortion,
                              const Eigen::Vector3d& pc) {
  const Eigen::Vector2d d = distortion.distort(Eigen::Vector2d(pc.x() / pc.z(), pc.y() / pc.z()));
  const double k[5] = {K(0, 0), K(1, 1), K(0, 2), K(1, 2), K(0, 1)};
  Eigen::Vector2d pixel;
  normalizedToPixel(k, d.x(), d.y(), &pixel.x(), &pixel.y());
  return pixel;
}

}  // namespace

Eigen::Vector2d Distortion::distort(const Eigen::Vector2d& undistorted) const {
  if (isZero()) return undistorted;
  Eigen::Vector2d out;
  distortWithJacobian(*this, undistorted, &out, nullptr);
  return out;
}

Eigen::Vector2d Distortion::undistort(const Eigen::Vector2d& distorted) const {
  if (isZero()) return distorted;
  // Newton on distort(u) = distorted, started at the distorted point (exact for small
  // coefficients to first order) and damped by step halving, so that it converges
  // quadratically in the monotonic range and never runs away outside it.
  Eigen::Vector2d u = distorted;
  Eigen::Vector2d f;
  Eigen::Matrix2d J;
  distortWithJacobian(*this, u, &f, &J);
  Eigen::Vector2d residual = f - distorted;
  double err = residual.norm();
  const double scale = 1.0 + distorted.norm();
  for (int iter = 0; iter < 100 && err > 1e-15 * scale; ++iter) {
    const double det = J.determinant();
    if (!(std::abs(det) > 1e-300)) break;
    const Eigen::Vector2d step = J.inverse() * residual;
    double lambda = 1.0;
    bool improved = false;
    for (int halving = 0; halving < 30; ++halving) {
      const Eigen::Vector2d candidate = u - lambda * step;
      Eigen::Vector2d fc;
      Eigen::Matrix2d Jc;
      distortWithJacobian(*this, candidate, &fc, &Jc);
      const Eigen::Vector2d rc = fc - distorted;
      const double ec = rc.norm();
      if (ec < err) {
        u = candidate;
        J = Jc;
        residual = rc;
        err = ec;
        improved = true;
        break;
      }
      lambda *= 0.5;
    }
    if (!improved) break;  // at machine precision, or outside the invertible range
  }
  return u;
}

Camera::Camera(const Eigen::Matrix3d& K, const Eigen::Isometry3d& cam_from_world, int width, int height,
               const Distortion& distortion)
    : K_(K), cam_from_world_(cam_from_world), distortion_(distortion), width_(width), height_(height) {
  if (width <= 0 || height <= 0) {
    std::ostringstream msg;
    msg << "camera image size " << width << "x" << height << " must be positive";
    throw InputError(msg.str());
  }
  if (!K.allFinite() || K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || std::abs(K(2, 2) - 1.0) > 1e-12 ||
      !(K(0, 0) > 0) || !(K(1, 1) > 0)) {
    std::ostringstream msg;
    msg << "camera matrix K must be upper triangular with fx, fy > 0 and K(2,2) = 1, got [" << K.row(0)
        << "; " << K.row(1) << "; " << K.row(2) << "]";
    throw InputError(msg.str());
  }
  K_(2, 2) = 1.0;
  K_inv_ = K_.inverse();
}

Camera Camera::fromProjectionMatrix(const Matrix34d& P, int width, int height) {
  const Eigen::Matrix3d M = P.leftCols<3>();
  const double norm = M.norm();
  const double det = M.determinant();
  if (!P.allFinite() || !(norm > 0) || std::abs(det) <= 1e-12 * norm * norm * norm) {
    throw InputError("projection matrix is singular (its left 3x3 block has rank < 3)");
  }
  // RQ decomposition M = U Q (U upper triangular, Q orthogonal) from the QR decomposition of
  // the row-reversed transpose: with E the exchange matrix, (E M)^T = Q' R' gives
  // M = (E R'^T E) (E Q'^T), and E R'^T E is upper triangular.
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  E(0, 2) = E(1, 1) = E(2, 0) = 1.0;
  const Eigen::Matrix3d A = (E * M).transpose();
  Eigen::HouseholderQR<Eigen::Matrix3d> qr(A);
  const Eigen::Matrix3d Qp = qr.householderQ();
  const Eigen::Matrix3d Rp = qr.matrixQR().triangularView<Eigen::Upper>();
  Eigen::Matrix3d K = E * Rp.transpose() * E;
  Eigen::Matrix3d R = E * Qp.transpose();
  // Make the diagonal of K positive: K D, D R with D = diag(+-1), D^2 = I.
  for (int i = 0; i < 3; ++i) {
    if (K(i, i) < 0) {
      K.col(i) *= -1.0;
      R.row(i) *= -1.0;
    }
  }
  // With K's diagonal positive, det R has the sign of det M: a negative scale of P shows up
  // as an improper R, and flipping R absorbs that sign into the scale s.
  double s = K(2, 2);
  if (R.determinant() < 0) {
    R = -R;
    s = -s;
  }
  K /= K(2, 2);
  K(1, 0) = K(2, 0) = K(2, 1) = 0.0;
  K(2, 2) = 1.0;
  const Eigen::Vector3d t = K.inverse() * P.col(3) / s;
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() = R;
  cam_from_world.translation() = t;
  return Camera(K, cam_from_world, width, height);
}

Camera Camera::lookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target, const Eigen::Vector3d& up,
                      const Eigen::Matrix3d& K, int width, int height, const Distortion& distortion) {
  const Eigen::Vector3d axis = target - center;
  if (!(axis.norm() > 0)) throw InputError("Camera::lookAt: the centre equals the target");
  // Camera axes in the world: z towards the target, x to the right, y down the image.
  const Eigen::Vector3d z = axis.normalized();
  const Eigen::Vector3d side = z.cross(up);
  if (!(side.norm() > 1e-12 * std::max(1.0, up.norm()))) {
    throw InputError("Camera::lookAt: the up direction is parallel to the viewing axis");
  }
  const Eigen::Vector3d x = side.normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();
  world_from_cam.linear() << x, y, z;
  world_from_cam.translation() = center;
  return Camera(K, world_from_cam.inverse(), width, height, distortion);
}

Eigen::Vector3d Camera::center() const {
  return -(cam_from_world_.linear().transpose() * cam_from_world_.translation());
}

Eigen::Vector3d Camera::viewDirection() const { return cam_from_world_.linear().row(2).transpose(); }

Matrix34d Camera::projectionMatrix() const {
  Matrix34d Rt;
  Rt.leftCols<3>() = cam_from_world_.linear();
  Rt.col(3) = cam_from_world_.translation();
  return K_ * Rt;
}

Eigen::Vector2d Camera::project(const Eigen::Vector3d& point_in_world) const {
  return cameraToPixel(K_, distortion_, cam_from_world_ * point_in_world);
}

bool Camera::project(const Eigen::Vector3d& point_in_world, Eigen::Vector2d* pixel) const {
  const Eigen::Vector3d pc = cam_from_world_ * point_in_world;
  if (!(pc.z() > 0)) return false;
  *pixel = cameraToPixel(K_, distortion_, pc);
  return true;
}

Eigen::Vector3d Camera::pixelToCameraDirection(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector3d h = K_inv_ * Eigen::Vector3d(pixel.x(), pixel.y(), 1.0);
  const Eigen::Vector2d u = distortion_.undistort(Eigen::Vector2d(h.x() / h.z(), h.y() / h.z()));
  return Eigen::Vector3d(u.x(), u.y(), 1.0);
}

Eigen::Vector3d Camera::unproject(const Eigen::Vector2d& pixel, double depth) const {
  return cam_from_world_.inverse() * (pixelToCameraDirection(pixel) * depth);
}

Ray Camera::ray(const Eigen::Vector2d& pixel) const {
  Ray r;
  r.origin = center();
  r.direction = (cam_from_world_.linear().transpose() * pixelToCameraDirection(pixel)).normalized();
  return r;
}

bool Camera::inImage(const Eigen::Vector2d& pixel) const {
  return pixel.x() >= -0.5 && pixel.x() < width_ - 0.5 && pixel.y() >= -0.5 && pixel.y() < height_ - 0.5;
}

std::array<Plane, 4> Camera::frustumPlanes() const {
  // Work on the plane z = 1 of the camera frame: the image maps to a region bounded by the
  // undistorted border curve. Each side becomes the supporting line of that curve with the
  // orientation of the side's undistorted corners; a half-plane holding the border holds the
  // region (it lies in the border's convex hull), hence every ray of the image.
  const double x0 = -0.5, y0 = -0.5, x1 = width_ - 0.5, y1 = height_ - 0.5;
  const std::array<Eigen::Vector2d, 4> corners = {Eigen::Vector2d(x0, y0), Eigen::Vector2d(x1, y0),
                                                  Eigen::Vector2d(x1, y1), Eigen::Vector2d(x0, y1)};
  auto toPlane = [this](const Eigen::Vector2d& pixel) {
    return pixelToCameraDirection(pixel).head<2>().eval();
  };
  std::array<Eigen::Vector2d, 4> q;
  for (int i = 0; i < 4; ++i) q[i] = toPlane(corners[i]);

  std::vector<Eigen::Vector2d> border(q.begin(), q.end());
  if (!distortion_.isZero()) {
    // Sample the sides about every 2 pixels (at least 64 per side) so that the curve between
    // samples cannot bulge out by more than a negligible sagitta.
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector2d a = corners[i], b = corners[(i + 1) % 4];
      const int n = std::clamp(static_cast<int>((b - a).norm() / 2.0), 64, 4096);
      for (int k = 1; k < n; ++k) border.push_back(toPlane(a + (b - a) * (double(k) / n)));
    }
  }
  const Eigen::Vector2d centre = toPlane(Eigen::Vector2d(0.5 * (x0 + x1), 0.5 * (y0 + y1)));

  const Eigen::Matrix3d world_from_cam_rot = cam_from_world_.linear().transpose();
  const Eigen::Vector3d c = center();
  std::array<Plane, 4> planes;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d e = q[(i + 1) % 4] - q[i];
    Eigen::Vector2d m(e.y(), -e.x());  // outward for a clockwise (y down) border
    if (m.dot(centre - q[i]) > 0) m = -m;
    m.normalize();
    double support = -std::numeric_limits<double>::infinity();
    for (const auto& p : border) support = std::max(support, m.dot(p));
    // Relative slack against rounding of the samples themselves.
    support += 1e-12 * (1.0 + std::abs(support));
    // m.(x/z, y/z) <= support  <=>  (-m_x, -m_y, support).(x, y, z) >= 0 for z > 0.
    const Eigen::Vector3d n_cam = Eigen::Vector3d(-m.x(), -m.y(), support).normalized();
    planes[i].normal = world_from_cam_rot * n_cam;
    planes[i].offset = -planes[i].normal.dot(c);
  }
  return planes;
}

Eigen::AlignedBox2d Camera::undistortedImageBounds() const {
  Eigen::AlignedBox2d box;
  auto add = [&](double px, double py) {
    const Eigen::Vector3d d = K_inv_ * Eigen::Vector3d(px, py, 1.0);
    box.extend(distortion_.undistort(Eigen::Vector2d(d.x() / d.z(), d.y() / d.z())));
  };
  const int n = 64;
  const double W = width_ - 0.5, H = height_ - 0.5;
  for (int s = 0; s <= n; ++s) {
    const double t = static_cast<double>(s) / n;
    add(-0.5 + t * (W + 0.5), -0.5);
    add(-0.5 + t * (W + 0.5), H);
    add(-0.5, -0.5 + t * (H + 0.5));
    add(W, -0.5 + t * (H + 0.5));
  }
  const Eigen::Vector2d pad = 0.05 * box.sizes();
  return Eigen::AlignedBox2d(box.min() - pad, box.max() + pad);
}

}  // namespace vdbscan
