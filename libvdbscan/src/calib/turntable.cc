#include "vdbscan/calib/turntable.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/rigid.h"

namespace vdbscan {

void TurntableFitOptions::validate() const {
  if (min_positions < 2) throw InputError("TurntableFitOptions.min_positions must be >= 2");
}

namespace {

Eigen::Isometry3d axisRotation(const Eigen::Vector3d& axis, const Eigen::Vector3d& point, double angle) {
  Eigen::Isometry3d A = Eigen::Isometry3d::Identity();
  A.linear() = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  A.translation() = point - A.linear() * point;
  return A;
}

}  // namespace

std::vector<bool> resolveCornerOrder(std::vector<Eigen::Isometry3d>& poses, const BoardSpec& board) {
  board.validate();
  Eigen::Isometry3d flip;
  flip.matrix() = board.flip();
  std::vector<bool> flipped(poses.size(), false);
  for (std::size_t i = 1; i < poses.size(); ++i) {
    const Eigen::Isometry3d alt = poses[i] * flip;
    const Eigen::Matrix3d prev = poses[i - 1].linear();
    if (rotationErrorDeg(prev, alt.linear()) < rotationErrorDeg(prev, poses[i].linear())) {
      poses[i] = alt;
      flipped[i] = true;
    }
  }
  return flipped;
}

TurntableFit fitTurntable(const std::vector<Eigen::Isometry3d>& poses, const TurntableFitOptions& options) {
  options.validate();
  const int n = static_cast<int>(poses.size());
  if (n < options.min_positions)
    throw InputError("turntable: " + std::to_string(n) +
                     " positions with a detected board; the axis fit needs at least " +
                     std::to_string(options.min_positions));
  // Relative motions in the camera frame: M_i = T_i T_0^-1 = [Q_i | u_i] is a rotation about
  // the axis, so Q_i a = a. The axis is the unit vector minimising sum |(Q_i - I) a|^2.
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  std::vector<Eigen::Matrix3d> Q(n);
  std::vector<Eigen::Vector3d> u(n);
  const Eigen::Isometry3d T0inv = poses[0].inverse();
  double largest = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Isometry3d M = poses[i] * T0inv;
    Q[i] = M.linear();
    u[i] = M.translation();
    const Eigen::Matrix3d D = Q[i] - Eigen::Matrix3d::Identity();
    S += D.transpose() * D;
    largest = std::max(largest, rotationAngleDeg(Q[i]));
  }
  if (largest < 1e-6 * 180.0 / M_PI)
    throw InputError("turntable: all board poses are the same; the table did not turn");
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  Eigen::Vector3d axis = eig.eigenvectors().col(0).normalized();

  auto angleAbout = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& a) {
    // Angle of R's action on a vector perpendicular to a.
    Eigen::Vector3d p = a.unitOrthogonal();
    const Eigen::Vector3d q = R * p;
    return std::atan2(a.dot(p.cross(q)), p.dot(q));
  };
  // Sign of the axis: angles should mostly increase along the sequence.
  double step_sum = 0;
  for (int i = 1; i < n; ++i) {
    double step = angleAbout(Q[i], axis) - angleAbout(Q[i - 1], axis);
    step = std::remainder(step, 2 * M_PI);
    step_sum += step;
  }
  if (step_sum < 0) axis = -axis;

  TurntableFit fit;
  fit.axis_in_cam = axis;
  fit.angles_rad.resize(n);
  // Unwrapped angles, so that a full turn reads 0 .. 2 pi.
  double previous = 0;
  for (int i = 0; i < n; ++i) {
    double a = angleAbout(Q[i], axis);
    if (i > 0) a = previous + std::remainder(a - previous, 2 * M_PI);
    fit.angles_rad[i] = a;
    previous = a;
  }
  // Axis point c: u_i = (I - A_i) c for the exact rotations A_i of the fitted angles, plus
  // a . c = a . t_0 (the axis point at the height of the board origin).
  Eigen::MatrixXd L(3 * n + 1, 3);
  Eigen::VectorXd b(3 * n + 1);
  for (int i = 0; i < n; ++i) {
    const Eigen::Matrix3d A = Eigen::AngleAxisd(fit.angles_rad[i], axis).toRotationMatrix();
    L.block<3, 3>(3 * i, 0) = Eigen::Matrix3d::Identity() - A;
    b.segment<3>(3 * i) = u[i];
  }
  L.row(3 * n) = axis.transpose();
  b(3 * n) = axis.dot(poses[0].translation());
  fit.axis_point_in_cam = L.colPivHouseholderQr().solve(b);

  // Reference pose: the average of A(theta_i)^-1 T_i (chordal mean of the rotations).
  Eigen::Matrix3d Rsum = Eigen::Matrix3d::Zero();
  Eigen::Vector3d tsum = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const Eigen::Isometry3d B =
        axisRotation(axis, fit.axis_point_in_cam, fit.angles_rad[i]).inverse() * poses[i];
    Rsum += B.linear();
    tsum += B.translation();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(Rsum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R0 = svd.matrixU() * svd.matrixV().transpose();
  if (R0.determinant() < 0) {
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    D(2, 2) = -1;
    R0 = svd.matrixU() * D * svd.matrixV().transpose();
  }
  fit.cam_from_board0.linear() = R0;
  fit.cam_from_board0.translation() = tsum / n;

  double rot2 = 0, tr2 = 0;
  fit.cam_from_world.resize(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Isometry3d model =
        axisRotation(axis, fit.axis_point_in_cam, fit.angles_rad[i]) * fit.cam_from_board0;
    const double dr = rotationErrorDeg(model.linear(), poses[i].linear());
    rot2 += dr * dr;
    tr2 += (model.translation() - poses[i].translation()).squaredNorm();
    fit.cam_from_world[i] = options.regularize ? model : poses[i];
  }
  fit.rms_rotation_deg = std::sqrt(rot2 / n);
  fit.rms_translation = std::sqrt(tr2 / n);
  return fit;
}

}  // namespace vdbscan
