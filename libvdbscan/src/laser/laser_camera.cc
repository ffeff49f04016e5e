#include "vdbscan/laser/laser_camera.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/geometry/rigid.h"

namespace vdbscan {
namespace laser_camera_internal {

using Se3Manifold = ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>;

/// Parameter block: quaternion x y z w (Eigen's memory order), then translation.
using Pose7 = std::array<double, 7>;

Pose7 toPose7(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.rotation());
  return {q.x(), q.y(), q.z(), q.w(), T.translation().x(), T.translation().y(), T.translation().z()};
}

Eigen::Isometry3d fromPose7(const Pose7& x) {
  Eigen::Quaterniond q(x[3], x[0], x[1], x[2]);
  q.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(x[4], x[5], x[6]);
  return T;
}

/// Signed distance n . (R p + t) + d, automatic derivatives.
struct PointPlaneAuto {
  Eigen::Vector3d n, p;
  double d;
  template <typename T>
  bool operator()(const T* x, T* r) const {
    const T q_wxyz[4] = {x[3], x[0], x[1], x[2]};
    const T pt[3] = {T(p.x()), T(p.y()), T(p.z())};
    T rp[3];
    ceres::QuaternionRotatePoint(q_wxyz, pt, rp);
    r[0] = T(n.x()) * (rp[0] + x[4]) + T(n.y()) * (rp[1] + x[5]) + T(n.z()) * (rp[2] + x[6]) + T(d);
    return true;
  }
};

/// The same residual with its Jacobian written out. For a left rotation increment w (a
/// rotation vector) and translation increment v, dr/dw = (R p) x n and dr/dv = n. Ceres'
/// quaternion manifold's tangent delta is half the rotation vector (Plus multiplies by the
/// quaternion [cos|delta|, sin|delta| delta/|delta|], a turn by 2|delta|), so
/// dr/ddelta = 2 dr/dw. Ceres wants the Jacobian in the 7 ambient coordinates, and
/// J_ambient = J_delta * P^T (P the 4x3 PlusJacobian at delta = 0, the matrix of
/// left-multiplying the quaternion by (0, delta), whose columns are orthonormal at a unit
/// quaternion) satisfies J_ambient * P = J_delta, which is all Ceres uses.
class PointPlaneAnalytic final : public ceres::SizedCostFunction<1, 7> {
 public:
  PointPlaneAnalytic(const Eigen::Vector3d& n, double d, const Eigen::Vector3d& p) : n_(n), p_(p), d_(d) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* x = parameters[0];
    const Eigen::Quaterniond q = Eigen::Quaterniond(x[3], x[0], x[1], x[2]).normalized();
    const Eigen::Vector3d rp = q * p_;
    const Eigen::Vector3d t(x[4], x[5], x[6]);
    residuals[0] = n_.dot(rp + t) + d_;
    if (jacobians && jacobians[0]) {
      const Eigen::Vector3d dw = rp.cross(n_);
      double P[12];
      ceres::EigenQuaternionManifold().PlusJacobian(x, P);
      Eigen::Map<const Eigen::Matrix<double, 4, 3, Eigen::RowMajor>> Pm(P);
      const Eigen::Vector4d dq = Pm * (2.0 * dw);
      for (int i = 0; i < 4; ++i) jacobians[0][i] = dq[i];
      for (int i = 0; i < 3; ++i) jacobians[0][4 + i] = n_[i];
    }
    return true;
  }

 private:
  Eigen::Vector3d n_, p_;
  double d_;
};

Eigen::Matrix3d nearestRotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

int countPairs(const std::vector<PlaneConstraint>& constraints) {
  int n = 0;
  for (const auto& c : constraints) n += static_cast<int>(c.points_in_laser.size());
  return n;
}

void checkConstraints(const std::vector<PlaneConstraint>& constraints) {
  for (std::size_t i = 0; i < constraints.size(); ++i) {
    const auto& c = constraints[i];
    const std::string name = c.label.empty() ? "constraint " + std::to_string(i) : c.label;
    if (c.points_in_laser.empty()) throw InputError(name + ": no laser point");
    if (!(std::abs(c.normal_in_cam.norm() - 1.0) < 1e-6))
      throw InputError(name + ": plane normal is not unit length (norm " +
                       std::to_string(c.normal_in_cam.norm()) + ")");
    if (!std::isfinite(c.offset)) throw InputError(name + ": plane offset is not finite");
    for (const auto& p : c.points_in_laser)
      if (!p.allFinite()) throw InputError(name + ": a laser point is not finite");
  }
}

}  // namespace laser_camera_internal

using namespace laser_camera_internal;

PlaneConstraint planeThroughCameraCenter(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector3d n = Eigen::Vector3d(a.x(), a.y(), 1.0).cross(Eigen::Vector3d(b.x(), b.y(), 1.0));
  if (n.norm() < 1e-15) throw InputError("image line: its two points coincide");
  PlaneConstraint c;
  c.normal_in_cam = n.normalized();
  c.offset = 0;
  return c;
}

void LaserCalibrationOptions::validate() const {
  if (!(loss_scale > 0)) throw InputError("LaserCalibrationOptions.loss_scale must be > 0");
  if (max_iterations < 1) throw InputError("LaserCalibrationOptions.max_iterations must be >= 1");
  if (!(min_rcond >= 0 && min_rcond < 1))
    throw InputError("LaserCalibrationOptions.min_rcond must be in [0, 1)");
  if (!(singular_rcond >= 0 && singular_rcond <= min_rcond))
    throw InputError("LaserCalibrationOptions.singular_rcond must be in [0, min_rcond]");
  const Eigen::Matrix3d R = initial_cam_from_laser.rotation();
  if (use_initial_guess && !((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6))
    throw InputError("LaserCalibrationOptions.initial_cam_from_laser is not a rigid transform");
}

Eigen::Isometry3d closedFormCamFromLaser(const std::vector<PlaneConstraint>& constraints) {
  checkConstraints(constraints);
  bool planar = true, offsets = false;
  double scale = 0;
  int n = 0;
  for (const auto& c : constraints) {
    offsets = offsets || c.offset != 0;
    for (const auto& p : c.points_in_laser) {
      planar = planar && p.z() == 0;
      scale += p.norm();
      ++n;
    }
  }
  scale = n > 0 ? scale / n : 1.0;
  if (!(scale > 0)) scale = 1.0;
  const int rot_cols = planar ? 2 : 3;
  const int unknowns = 3 * rot_cols + 3 + (offsets ? 1 : 0);
  // A homogeneous system in `unknowns` entries has a unique null vector (up to scale) with at
  // least unknowns - 1 independent rows.
  if (n < unknowns - 1)
    throw InputError("closed-form start: " + std::to_string(n) + " point-plane pairs, at least " +
                     std::to_string(unknowns - 1) + " needed (" +
                     (planar ? "points in the laser's z = 0 plane" : "3-D points") +
                     "); give an initial guess");
  // Points and offsets divided by their mean size so that every column is of order 1.
  Eigen::MatrixXd A(n, unknowns);
  int row = 0;
  for (const auto& c : constraints)
    for (const auto& p : c.points_in_laser) {
      const Eigen::Vector3d ps = p / scale;
      int col = 0;
      for (int j = 0; j < rot_cols; ++j)
        for (int i = 0; i < 3; ++i) A(row, col++) = c.normal_in_cam[i] * ps[j];  // R(i, j) * p_j
      for (int i = 0; i < 3; ++i) A(row, col++) = c.normal_in_cam[i];
      if (offsets) A(row, col++) = c.offset / scale;
      ++row;
    }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);  // full: A may have fewer rows than columns
  Eigen::VectorXd x = svd.matrixV().col(unknowns - 1);
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (int j = 0; j < rot_cols; ++j) M.col(j) = x.segment<3>(3 * j);
  Eigen::Vector3d t = x.segment<3>(3 * rot_cols);
  double lambda;  // the factor that makes x the true (R, t / scale, 1)
  if (offsets) {
    lambda = 1.0 / x[unknowns - 1];
  } else {
    lambda = 0;
    for (int j = 0; j < rot_cols; ++j) lambda += M.col(j).norm();
    lambda = rot_cols / lambda;
    // The sign: the points must be in front of the camera.
    int in_front = 0;
    for (const auto& c : constraints)
      for (const auto& p : c.points_in_laser) in_front += ((lambda * (M * (p / scale) + t)).z() > 0) ? 1 : -1;
    if (in_front < 0) lambda = -lambda;
  }
  M *= lambda;
  t *= lambda * scale;
  if (planar) {
    M.col(2) = M.col(0).cross(M.col(1));
    // |c0 x c1| ~ 1 for near-orthonormal columns; normalise so the projection sees a scaled rotation.
    if (M.col(2).norm() > 0) M.col(2).normalize();
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = nearestRotation(M);
  T.translation() = t;
  if (!T.matrix().allFinite())
    throw InputError(
        "closed-form start: the linear system has no usable solution (degenerate data); give an initial "
        "guess");
  return T;
}

Eigen::Isometry3d calibrateLaserCamera(const std::vector<PlaneConstraint>& constraints,
                                       const LaserCalibrationOptions& options,
                                       LaserCalibrationSummary* summary, Progress* progress) {
  const auto start = std::chrono::steady_clock::now();
  options.validate();
  checkConstraints(constraints);
  const int n = countPairs(constraints);
  if (n < 6)
    throw InputError("laser-camera calibration: " + std::to_string(n) +
                     " point-plane pairs, at least 6 needed (6 unknowns)");
  ProgressStage stage(progress, "laser-camera calibration");

  LaserCalibrationSummary s;
  s.constraints = n;
  s.planes = static_cast<int>(constraints.size());
  if (options.use_initial_guess) {
    s.initial_cam_from_laser = options.initial_cam_from_laser;
    s.initialisation = "user guess";
  } else {
    s.initial_cam_from_laser = closedFormCamFromLaser(constraints);
    s.initialisation = "closed form";
  }
  stage.update(0.1);

  Pose7 x = toPose7(s.initial_cam_from_laser);
  ceres::Problem problem;
  for (const auto& c : constraints)
    for (const auto& p : c.points_in_laser) {
      ceres::CostFunction* cost =
          options.analytic_jacobian
              ? static_cast<ceres::CostFunction*>(new PointPlaneAnalytic(c.normal_in_cam, c.offset, p))
              : new ceres::AutoDiffCostFunction<PointPlaneAuto, 1, 7>(
                    new PointPlaneAuto{c.normal_in_cam, p, c.offset});
      ceres::LossFunction* loss = nullptr;
      if (options.loss == LaserLoss::Huber) loss = new ceres::HuberLoss(options.loss_scale);
      if (options.loss == LaserLoss::Cauchy) loss = new ceres::CauchyLoss(options.loss_scale);
      problem.AddResidualBlock(cost, loss, x.data());
    }
  problem.SetManifold(x.data(), new Se3Manifold);

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = 1e-15;
  so.gradient_tolerance = 1e-15;
  so.parameter_tolerance = 1e-15;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary cs;
  ceres::Solve(so, &problem, &cs);
  stage.update(0.8);

  s.cam_from_laser = fromPose7(x);
  s.termination = terminationOfCeres(cs);
  s.message = cs.message;
  s.iterations = static_cast<int>(cs.iterations.size());

  // Plain (non-robust) residuals at the start and at the estimate.
  auto residualsAt = [&](const Eigen::Isometry3d& T) {
    std::vector<std::vector<double>> r;
    for (const auto& c : constraints) {
      r.emplace_back();
      for (const auto& p : c.points_in_laser) r.back().push_back(c.normal_in_cam.dot(T * p) + c.offset);
    }
    return r;
  };
  auto rms = [&](const std::vector<std::vector<double>>& r) {
    double ss = 0;
    for (const auto& v : r)
      for (double e : v) ss += e * e;
    return std::sqrt(ss / n);
  };
  s.initial_rms = rms(residualsAt(s.initial_cam_from_laser));
  s.residuals = residualsAt(s.cam_from_laser);
  s.final_rms = rms(s.residuals);
  for (const auto& v : s.residuals)
    for (double e : v) s.max_abs_residual = std::max(s.max_abs_residual, std::abs(e));

  // Jacobian in the tangent space (Ceres evaluates through the manifold), unweighted.
  Eigen::MatrixXd J(n, 6);
  {
    int row = 0;
    const Eigen::Matrix3d R = s.cam_from_laser.rotation();
    for (const auto& c : constraints)
      for (const auto& p : c.points_in_laser) {
        J.block<1, 3>(row, 0) = (R * p).cross(c.normal_in_cam).transpose();
        J.block<1, 3>(row, 3) = c.normal_in_cam.transpose();
        ++row;
      }
  }
  Eigen::VectorXd norms = J.colwise().norm();
  Eigen::MatrixXd Jn = J;
  for (int j = 0; j < 6; ++j) Jn.col(j) /= std::max(norms[j], 1e-300);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Jn, Eigen::ComputeThinV);
  const auto& sv = svd.singularValues();
  s.rcond = sv[0] > 0 ? sv[5] / sv[0] : 0;
  Eigen::Matrix<double, 6, 1> weak = svd.matrixV().col(5);
  for (int j = 0; j < 6; ++j) weak[j] /= std::max(norms[j], 1e-300);
  s.weakest_direction = weak.normalized();
  if (s.rcond < options.min_rcond) {
    s.degenerate = true;
    s.singular = s.rcond < options.singular_rcond;
    std::ostringstream why;
    const Eigen::Vector3d wr = s.weakest_direction.head<3>(), wt = s.weakest_direction.tail<3>();
    why << "the constraints do not fix the transform: reciprocal condition number " << s.rcond << " < "
        << options.min_rcond << "; weakest along ";
    if (wt.norm() >= wr.norm())
      why << "translation (" << wt.x() / wt.norm() << ", " << wt.y() / wt.norm() << ", " << wt.z() / wt.norm()
          << ") in the camera frame (e.g. all lines parallel to it)";
    else
      why << "rotation about (" << wr.x() / wr.norm() << ", " << wr.y() / wr.norm() << ", "
          << wr.z() / wr.norm() << ") in the camera frame";
    s.degeneracy = why.str();
  }

  if (options.covariance && n > 6 && !s.singular) {
    // The residual noise is not the same for every point: an error of the image line turns
    // the plane by an angle, and the distance error grows with the point's distance from the
    // camera. The usual sigma0^2 (J^T J)^-1 then understates the spread by about 2x on the
    // synthetic protocol, so the covariance is the heteroscedasticity-consistent sandwich
    // (J^T J)^-1 J^T diag(r^2) J (J^T J)^-1 with the small-sample factor N / (N - 6) (HC1,
    // MacKinnon & White 1985); with equal noise it equals the usual one.
    Eigen::VectorXd r(n);
    int row = 0;
    for (const auto& v : s.residuals)
      for (double e : v) r[row++] = e;
    // (J^T J)^-1 from the column-normalised Jacobian, D^-1 (Jn^T Jn)^-1 D^-1: its condition
    // is rcond^-2, so every data set not singular by the rule above has one (the raw J^T J
    // mixes radians and laser units, and its own conditioning would refuse near-degenerate
    // sets the rule keeps).
    const Matrix6d JntJn = Jn.transpose() * Jn;
    Eigen::JacobiSVD<Matrix6d> js(JntJn, Eigen::ComputeFullU | Eigen::ComputeFullV);
    if (js.singularValues()[5] > 1e-15 * js.singularValues()[0]) {
      Matrix6d bread = js.solve(Matrix6d::Identity());
      for (int a = 0; a < 6; ++a)
        for (int b = 0; b < 6; ++b) bread(a, b) /= std::max(norms[a], 1e-300) * std::max(norms[b], 1e-300);
      const Matrix6d meat = J.transpose() * r.array().square().matrix().asDiagonal() * J;
      s.covariance = bread * meat * bread * (static_cast<double>(n) / (n - 6));
      s.covariance = 0.5 * (s.covariance + s.covariance.transpose()).eval();
      s.covariance_ok = true;
      s.rotation_sigma_deg =
          std::sqrt(std::max(0.0, s.covariance.topLeftCorner<3, 3>().trace())) * 180.0 / M_PI;
      s.translation_sigma = std::sqrt(std::max(0.0, s.covariance.bottomRightCorner<3, 3>().trace()));
    }
  }
  if (s.degenerate && s.covariance_ok) {
    s.weakest_sigma = std::sqrt(std::max(0.0, s.weakest_direction.dot(s.covariance * s.weakest_direction)));
    std::ostringstream more;
    more << "; standard deviation along it " << s.weakest_sigma << " (rotation " << s.rotation_sigma_deg
         << " deg, translation " << s.translation_sigma << " overall)";
    s.degeneracy += more.str();
  } else if (s.singular) {
    s.degeneracy += "; singular: the transform is not determined";
  }
  stage.update(1.0);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary) *summary = std::move(s);
  return fromPose7(x);
}

std::string LaserCalibrationSummary::briefReport() const {
  std::ostringstream o;
  const Eigen::AngleAxisd aa(cam_from_laser.rotation());
  const Eigen::Vector3d t = cam_from_laser.translation();
  o << "cam_from_laser: rotation " << aa.angle() * 180.0 / M_PI << " deg about (" << aa.axis().x() << ", "
    << aa.axis().y() << ", " << aa.axis().z() << "), translation (" << t.x() << ", " << t.y() << ", " << t.z()
    << "); " << constraints << " point-plane pairs on " << planes << " planes; RMS " << initial_rms << " -> "
    << final_rms << " (max " << max_abs_residual << "); " << iterations << " iterations, "
    << toString(termination) << " (start: " << initialisation << ")";
  if (covariance_ok)
    o << "; sigma rotation " << rotation_sigma_deg << " deg, translation " << translation_sigma;
  o << "; rcond " << rcond;
  if (degenerate) o << "; DEGENERATE: " << degeneracy;
  return o.str();
}

void PlaneMatchOptions::validate() const {
  if (!(max_angle_deg > 0)) throw InputError("PlaneMatchOptions.max_angle_deg must be > 0");
  if (!(ambiguity >= 1)) throw InputError("PlaneMatchOptions.ambiguity must be >= 1");
}

nlohmann::json LaserCalibrationSummary::toJson() const {
  nlohmann::json j;
  const Eigen::Quaterniond q(cam_from_laser.rotation());
  j["cam_from_laser"] = {{"rotation", matrixJson(cam_from_laser.rotation())},
                         {"quaternion_xyzw", {q.x(), q.y(), q.z(), q.w()}},
                         {"translation", vectorJson(cam_from_laser.translation())}};
  j["initialisation"] = initialisation;
  j["termination"] = toString(termination);
  j["message"] = message;
  j["iterations"] = iterations;
  j["constraints"] = constraints;
  j["planes"] = planes;
  j["initial_rms"] = initial_rms;
  j["rms"] = final_rms;
  j["max_abs_residual"] = max_abs_residual;
  j["rcond"] = rcond;
  j["weakest_direction"] = vectorJson(weakest_direction);
  j["degenerate"] = degenerate;
  j["singular"] = singular;
  j["weakest_sigma"] = weakest_sigma;
  if (degenerate) j["degeneracy"] = degeneracy;
  j["covariance_ok"] = covariance_ok;
  j["covariance_tangent"] = matrixJson(covariance);
  j["rotation_sigma_deg"] = rotation_sigma_deg;
  j["translation_sigma"] = translation_sigma;
  j["seconds"] = seconds;
  return j;
}

std::vector<PlaneConstraint> matchPointsToPlanes(
    const std::vector<PlaneConstraint>& planes, const std::vector<Eigen::Vector3d>& points,
    const Eigen::Isometry3d& guess, const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& extents,
    const PlaneMatchOptions& options) {
  options.validate();
  const double max_angle_deg = options.max_angle_deg, ambiguity = options.ambiguity;
  if (!extents.empty() && extents.size() != planes.size())
    throw InputError("matchPointsToPlanes: " + std::to_string(extents.size()) + " extents for " +
                     std::to_string(planes.size()) + " planes");
  for (const auto& p : planes)
    if (p.offset != 0)
      throw InputError("matchPointsToPlanes: '" + p.label + "' does not pass through the camera centre");
  std::vector<PlaneConstraint> out(planes);
  for (auto& p : out) p.points_in_laser.clear();
  const double max_sin = std::sin(max_angle_deg * M_PI / 180.0);
  for (const auto& p : points) {
    const Eigen::Vector3d X = guess * p;
    if (!(X.norm() > 0)) continue;
    int best = -1;
    double b1 = 1e300, b2 = 1e300;
    for (std::size_t i = 0; i < planes.size(); ++i) {
      if (!extents.empty()) {
        if (X.z() <= 0) continue;
        const Eigen::Vector2d a = extents[i].first, b = extents[i].second, x(X.x() / X.z(), X.y() / X.z());
        const double len2 = (b - a).squaredNorm();
        const double u = len2 > 0 ? (x - a).dot(b - a) / len2 : 0.0;
        if (u < -0.25 || u > 1.25) continue;
      }
      const double s = std::abs(planes[i].normal_in_cam.dot(X)) / X.norm();
      if (s < b1) {
        b2 = b1;
        b1 = s;
        best = static_cast<int>(i);
      } else if (s < b2) {
        b2 = s;
      }
    }
    if (best >= 0 && b1 < max_sin && b2 >= ambiguity * b1) out[best].points_in_laser.push_back(p);
  }
  out.erase(std::remove_if(out.begin(), out.end(),
                           [](const PlaneConstraint& c) { return c.points_in_laser.empty(); }),
            out.end());
  return out;
}

double rotationErrorDeg(const Eigen::Isometry3d& truth, const Eigen::Isometry3d& estimate) {
  return rotationErrorDeg(truth.rotation(), estimate.rotation());
}

double translationErrorPercent(const Eigen::Isometry3d& truth, const Eigen::Isometry3d& estimate) {
  return (truth.translation() - estimate.translation()).norm() / truth.translation().norm() * 100.0;
}

}  // namespace vdbscan
