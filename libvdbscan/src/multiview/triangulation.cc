#include "vdbscan/multiview/triangulation.h"

#include <ceres/jet.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/geometry/lens.h"

namespace vdbscan {

void TriangulationOptions::validate() const {
  if (max_iterations < 1) throw InputError("TriangulationOptions::max_iterations must be >= 1");
  if (!(pixel_sigma > 0) || !std::isfinite(pixel_sigma))
    throw InputError("TriangulationOptions::pixel_sigma must be a positive number of pixels");
}

namespace {

void checkInput(const std::vector<const Camera*>& cameras, const std::vector<Eigen::Vector2d>& pixels) {
  if (cameras.size() != pixels.size())
    throw InputError("triangulation: " + std::to_string(cameras.size()) + " cameras for " +
                     std::to_string(pixels.size()) + " observations");
  if (cameras.size() < 2) throw InputError("triangulation needs at least 2 views");
}

/// The camera model (geometry/lens.h) for Ceres, on a fixed camera; the point is free.
struct PointReprojection {
  PointReprojection(const Camera& cam, const Eigen::Vector2d& observed) : observed_(observed) {
    const Eigen::Matrix3d R = cam.camFromWorld().linear();
    for (int i = 0; i < 9; ++i) R_[i] = R(i / 3, i % 3);
    const Eigen::Vector3d t = cam.camFromWorld().translation();
    for (int i = 0; i < 3; ++i) t_[i] = t[i];
    const Distortion& d = cam.distortion();
    k_[0] = cam.fx(), k_[1] = cam.fy(), k_[2] = cam.cx(), k_[3] = cam.cy(), k_[4] = cam.skew();
    d_[0] = d.k1, d_[1] = d.k2, d_[2] = d.p1, d_[3] = d.p2, d_[4] = d.k3;
  }

  template <typename T>
  bool operator()(const T* X, T* residual) const {
    T p[3];
    for (int r = 0; r < 3; ++r)
      p[r] = T(R_[3 * r]) * X[0] + T(R_[3 * r + 1]) * X[1] + T(R_[3 * r + 2]) * X[2] + T(t_[r]);
    T xd, yd, u, v;
    distortNormalized(d_, p[0] / p[2], p[1] / p[2], &xd, &yd);
    normalizedToPixel(k_, xd, yd, &u, &v);
    residual[0] = u - T(observed_.x());
    residual[1] = v - T(observed_.y());
    return true;
  }

  Eigen::Vector2d observed_;
  double R_[9], t_[3], k_[5], d_[5];
};

/// Half the sum of squared residuals at `X`; infinity where a residual is not finite.
double halfCost(const std::vector<PointReprojection>& costs, const Eigen::Vector3d& X) {
  double c = 0;
  for (const PointReprojection& f : costs) {
    double r[2];
    f(X.data(), r);
    c += 0.5 * (r[0] * r[0] + r[1] * r[1]);
  }
  return std::isfinite(c) ? c : std::numeric_limits<double>::infinity();
}

/// J^T J and J^T r at `X` (forward-mode derivatives through the same camera model); returns
/// half the sum of squared residuals.
double normalEquations(const std::vector<PointReprojection>& costs, const Eigen::Vector3d& X,
                       Eigen::Matrix3d* JtJ, Eigen::Vector3d* Jtr) {
  using Jet = ceres::Jet<double, 3>;
  const Jet x[3] = {Jet(X[0], 0), Jet(X[1], 1), Jet(X[2], 2)};
  JtJ->setZero();
  Jtr->setZero();
  double c = 0;
  for (const PointReprojection& f : costs) {
    Jet r[2];
    f(x, r);
    for (const Jet& ri : r) {
      *JtJ += ri.v * ri.v.transpose();
      *Jtr += ri.v * ri.a;
      c += 0.5 * ri.a * ri.a;
    }
  }
  return std::isfinite(c) ? c : std::numeric_limits<double>::infinity();
}

/// Levenberg–Marquardt on the reprojection error of one point (3 unknowns: the normal
/// equations are 3x3, so a Ceres problem per point costs more than the solve). Stops like
/// Ceres' defaults: a step below 1e-8 of |X| (parameter tolerance), a relative decrease of
/// the cost below 1e-6 (function tolerance), or a gradient below 1e-10 is Converged; the
/// iteration cap is IterationLimit; a cost that no damping can decrease is Converged when the
/// gradient is already at rounding level and NoProgress otherwise.
Termination refinePoint(const std::vector<PointReprojection>& costs, int max_iterations, Eigen::Vector3d* X) {
  Eigen::Matrix3d H;
  Eigen::Vector3d g;
  double cost = normalEquations(costs, *X, &H, &g);
  if (!std::isfinite(cost)) return Termination::Failed;
  double lambda = 1e-4;
  for (int it = 0; it < max_iterations; ++it) {
    if (g.lpNorm<Eigen::Infinity>() <= 1e-10) return Termination::Converged;
    for (;;) {
      Eigen::Matrix3d A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12);
      const Eigen::Vector3d step = A.ldlt().solve(-g);
      if (!step.allFinite()) return Termination::Failed;
      if (step.norm() <= 1e-8 * (X->norm() + 1e-8)) return Termination::Converged;
      const Eigen::Vector3d next = *X + step;
      const double next_cost = halfCost(costs, next);
      if (next_cost < cost) {
        const double decrease = (cost - next_cost) / cost;
        *X = next;
        lambda = std::max(lambda * 0.1, 1e-12);
        cost = normalEquations(costs, *X, &H, &g);
        if (decrease <= 1e-6) return Termination::Converged;
        break;
      }
      lambda *= 10;
      if (lambda > 1e12)
        return g.norm() <= 1e-6 * (std::sqrt(2 * cost) + 1) ? Termination::Converged
                                                            : Termination::NoProgress;
    }
  }
  return Termination::IterationLimit;
}

}  // namespace

Eigen::Vector3d triangulateDLT(const std::vector<const Camera*>& cameras,
                               const std::vector<Eigen::Vector2d>& pixels) {
  checkInput(cameras, pixels);
  std::vector<Eigen::Vector3d> dirs;
  dirs.reserve(pixels.size());
  for (size_t i = 0; i < pixels.size(); ++i) dirs.push_back(cameras[i]->pixelToCameraDirection(pixels[i]));
  return triangulateDLTFromDirections(cameras, dirs);
}

Eigen::Vector3d triangulateDLTFromDirections(const std::vector<const Camera*>& cameras,
                                             const std::vector<Eigen::Vector3d>& directions_in_camera) {
  if (cameras.size() != directions_in_camera.size() || cameras.size() < 2)
    throw InputError("triangulation needs at least 2 views and one direction per view");
  const int n = static_cast<int>(cameras.size());
  // Rows x P3 - P1 and y P3 - P2 on normalised coordinates: their residual at X is the depth of
  // X times its reprojection error in normalised units. A second pass divides each view's
  // rows by the depth from the first, so that every view weighs by its reprojection error
  // (Hartley and Sturm 1997, iterative linear). Normalising the rows to unit length instead
  // would weigh by the image position (the row's norm grows with |x| t_z) and was measured
  // 15 % worse on the mirror rig.
  std::vector<Eigen::Matrix<double, 3, 4>> P(static_cast<size_t>(n));
  std::vector<Eigen::Vector3d> x(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const Camera& cam = *cameras[static_cast<size_t>(i)];
    P[static_cast<size_t>(i)].leftCols<3>() = cam.camFromWorld().linear();
    P[static_cast<size_t>(i)].col(3) = cam.camFromWorld().translation();
    x[static_cast<size_t>(i)] =
        directions_in_camera[static_cast<size_t>(i)] / directions_in_camera[static_cast<size_t>(i)].z();
  }
  std::vector<double> weight(static_cast<size_t>(n), 1.0);
  Eigen::Vector4d X = Eigen::Vector4d::Zero();
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
    for (size_t i = 0; i < static_cast<size_t>(n); ++i) {
      const Eigen::RowVector4d r0 = (x[i].x() * P[i].row(2) - P[i].row(0)) * weight[i];
      const Eigen::RowVector4d r1 = (x[i].y() * P[i].row(2) - P[i].row(1)) * weight[i];
      AtA += r0.transpose() * r0 + r1.transpose() * r1;
    }
    // Inhomogeneous solve (X = (x, 1), H&Z sec. 12.2): the 3x3 normal equations, which is
    // the weighted reprojection error this pass minimises; a tenth of the cost of the 4x4
    // eigen-decomposition. Points (nearly) at infinity, where that system is singular, take
    // the homogeneous least eigenvector instead.
    const Eigen::Matrix3d M = AtA.topLeftCorner<3, 3>();
    Eigen::Matrix3d M_inv;
    double det = 0;
    bool invertible = false;
    M.computeInverseAndDetWithCheck(M_inv, det, invertible, 0.0);
    const double scale = M.trace();
    if (invertible && det > 1e-14 * scale * scale * scale) {
      X << -(M_inv * AtA.topRightCorner<3, 1>()), 1.0;
    } else {
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(AtA);
      X = eig.eigenvectors().col(0);
    }
    if (!X.allFinite() || std::abs(X[3]) < 1e-300)
      return Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    bool ok = true;
    for (size_t i = 0; i < static_cast<size_t>(n); ++i) {
      const double depth = P[i].row(2).dot(X) / X[3];
      if (!(depth > 0))
        ok = false;
      else
        weight[i] = 1.0 / depth;
    }
    if (!ok) break;
  }
  return X.head<3>() / X[3];
}

double triangulationAngleDeg(const std::vector<const Camera*>& cameras,
                             const Eigen::Vector3d& point_in_world) {
  double best = 0;
  for (size_t i = 0; i < cameras.size(); ++i)
    for (size_t j = i + 1; j < cameras.size(); ++j) {
      const Eigen::Vector3d a = (point_in_world - cameras[i]->center()).normalized();
      const Eigen::Vector3d b = (point_in_world - cameras[j]->center()).normalized();
      best = std::max(best, std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI);
    }
  return best;
}

TriangulatedPoint triangulatePoint(const std::vector<const Camera*>& cameras,
                                   const std::vector<Eigen::Vector2d>& pixels,
                                   const TriangulationOptions& options) {
  options.validate();
  TriangulatedPoint out;
  out.views = static_cast<int>(cameras.size());
  out.dlt_in_world = triangulateDLT(cameras, pixels);
  double X[3] = {out.dlt_in_world.x(), out.dlt_in_world.y(), out.dlt_in_world.z()};
  const bool finite = out.dlt_in_world.allFinite();
  if (finite && (options.refine || options.covariance)) {
    const std::vector<PointReprojection> costs = [&] {
      std::vector<PointReprojection> c;
      c.reserve(cameras.size());
      for (size_t i = 0; i < cameras.size(); ++i) c.emplace_back(*cameras[i], pixels[i]);
      return c;
    }();
    Eigen::Vector3d point(X[0], X[1], X[2]);
    if (options.refine) out.termination = refinePoint(costs, options.max_iterations, &point);
    if (options.covariance) {
      Eigen::Matrix3d JtJ;
      Eigen::Vector3d Jtr;
      normalEquations(costs, point, &JtJ, &Jtr);
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(JtJ);
      const double cond = eig.eigenvalues()(0) / eig.eigenvalues()(2);
      if (cond > 1e-14) {
        out.covariance = options.pixel_sigma * options.pixel_sigma * JtJ.inverse();
        out.covariance_ok = true;
      }
    }
    for (int k = 0; k < 3; ++k) X[k] = point[k];
  }
  out.point_in_world = Eigen::Vector3d(X[0], X[1], X[2]);
  double ss = 0;
  out.in_front = finite;
  for (size_t i = 0; i < cameras.size(); ++i) {
    Eigen::Vector2d px;
    if (!finite || !cameras[i]->project(out.point_in_world, &px)) {
      out.in_front = false;
      continue;
    }
    ss += (px - pixels[i]).squaredNorm();
  }
  out.rms_px = std::sqrt(ss / (2.0 * static_cast<double>(cameras.size())));
  out.max_angle_deg = finite ? triangulationAngleDeg(cameras, out.point_in_world) : 0;
  return out;
}

std::vector<TriangulatedPoint> triangulatePoints(const CameraSet& cameras,
                                                 const std::vector<PointObservations>& points,
                                                 const TriangulationOptions& options, Progress* progress) {
  options.validate();
  for (size_t p = 0; p < points.size(); ++p) {
    for (int v : points[p].views)
      if (v < 0 || v >= static_cast<int>(cameras.size()))
        throw InputError("triangulatePoints: point " + std::to_string(p) + " names view " +
                         std::to_string(v) + " of " + std::to_string(cameras.size()));
  }
  std::vector<TriangulatedPoint> out(points.size());
  const std::int64_t n = static_cast<std::int64_t>(points.size());
  parallelForChunks(0, n, 256, options.parallelism, {progress}, [&](std::int64_t lo, std::int64_t hi) {
    std::vector<const Camera*> cams;
    for (std::int64_t p = lo; p < hi; ++p) {
      cams.clear();
      for (int v : points[static_cast<size_t>(p)].views) cams.push_back(&cameras[static_cast<size_t>(v)]);
      out[static_cast<size_t>(p)] = triangulatePoint(cams, points[static_cast<size_t>(p)].pixels, options);
    }
  });
  return out;
}

nlohmann::json TriangulatedPoint::toJson() const {
  nlohmann::json cov = nlohmann::json::array();
  for (int k = 0; k < 9; ++k) cov.push_back(covariance(k / 3, k % 3));
  return {{"point_in_world", vectorJson(point_in_world)},
          {"sigma", vectorJson(Eigen::Vector3d(covariance.diagonal().cwiseSqrt()))},
          {"covariance", cov},
          {"rms_px", rms_px},
          {"max_angle_deg", max_angle_deg}};
}

}  // namespace vdbscan
