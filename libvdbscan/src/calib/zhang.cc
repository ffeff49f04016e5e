#include "vdbscan/calib/zhang.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <sstream>

#include "calib_internal.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/lens.h"
#include "vdbscan/io/opencv_calibration.h"

namespace vdbscan {

const std::array<const char*, 9>& intrinsicParameterNames() {
  static const std::array<const char*, 9> names = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  return names;
}

void IntrinsicsOptions::validate() const {
  if (radial < 0 || radial > 3) throw InputError("IntrinsicsOptions.radial must be 0, 1, 2 or 3");
  if (!(outlier_k > 0)) throw InputError("IntrinsicsOptions.outlier_k must be > 0");
  if (!(outlier_min_ratio >= 1)) throw InputError("IntrinsicsOptions.outlier_min_ratio must be >= 1");
  if (min_views < 3)
    throw InputError("IntrinsicsOptions.min_views must be >= 3 (Zhang needs three views of a plane)");
  if (max_initial_views != 0 && max_initial_views < 3)
    throw InputError("IntrinsicsOptions.max_initial_views must be 0 (all) or >= 3");
}

namespace calib_internal {

Eigen::Isometry3d poseFromVector(const double* pose) {
  const Eigen::Vector3d r(pose[0], pose[1], pose[2]);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const double angle = r.norm();
  if (angle > 0) T.linear() = Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
  T.translation() = Eigen::Vector3d(pose[3], pose[4], pose[5]);
  return T;
}

Vector6d poseToVector(const Eigen::Isometry3d& T) {
  const Eigen::AngleAxisd aa(T.rotation());
  Vector6d v;
  v.head<3>() = aa.angle() * aa.axis();
  v.tail<3>() = T.translation();
  return v;
}

std::array<double, 9> intrinsicsToArray(const Camera& c) {
  const Distortion& d = c.distortion();
  return {c.fx(), c.fy(), c.cx(), c.cy(), d.k1, d.k2, d.p1, d.p2, d.k3};
}

Camera cameraFromArray(const std::array<double, 9>& a, int width, int height) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = a[0];
  K(1, 1) = a[1];
  K(0, 2) = a[2];
  K(1, 2) = a[3];
  Distortion d;
  d.k1 = a[4];
  d.k2 = a[5];
  d.p1 = a[6];
  d.p2 = a[7];
  d.k3 = a[8];
  return Camera(K, Eigen::Isometry3d::Identity(), width, height, d);
}

/// The lens model (geometry/lens.h) on (intrinsics[9], pose[6]). When `aspect_` > 0, fy is
/// fx * aspect_ and intrinsics[1] is ignored (and held constant by the caller).
struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& observed, const Eigen::Vector3d& point, double aspect)
      : observed_(observed), point_(point), aspect_(aspect) {}

  template <typename T>
  bool operator()(const T* intr, const T* pose, T* residual) const {
    const T X[3] = {T(point_.x()), T(point_.y()), T(point_.z())};
    T p[3];
    ceres::AngleAxisRotatePoint(pose, X, p);
    p[0] += pose[3];
    p[1] += pose[4];
    p[2] += pose[5];
    T xd, yd, u, v;
    distortNormalized(intr + 4, p[0] / p[2], p[1] / p[2], &xd, &yd);  // k1 k2 p1 p2 k3 follow fx fy cx cy
    const T k[5] = {intr[0], aspect_ > 0 ? intr[0] * T(aspect_) : intr[1], intr[2], intr[3], T(0)};
    normalizedToPixel(k, xd, yd, &u, &v);
    residual[0] = u - T(observed_.x());
    residual[1] = v - T(observed_.y());
    return true;
  }

  static ceres::CostFunction* create(const Eigen::Vector2d& observed, const Eigen::Vector3d& point,
                                     double aspect) {
    return new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 9, 6>(
        new ReprojectionCost(observed, point, aspect));
  }

  Eigen::Vector2d observed_;
  Eigen::Vector3d point_;
  double aspect_;
};

BundleResult refineBundle(const std::vector<const std::vector<Eigen::Vector2d>*>& observations,
                          const std::vector<Eigen::Vector3d>& object_points,
                          std::array<double, 9>& intrinsics, std::vector<Vector6d>& poses,
                          const std::vector<int>& held_intrinsics, double aspect, bool hold_intrinsics,
                          bool covariance) {
  ceres::Problem::Options problem_options;
  ceres::Problem problem(problem_options);
  int n_corners = 0;
  for (std::size_t v = 0; v < observations.size(); ++v) {
    for (std::size_t k = 0; k < object_points.size(); ++k) {
      problem.AddResidualBlock(ReprojectionCost::create((*observations[v])[k], object_points[k], aspect),
                               nullptr, intrinsics.data(), poses[v].data());
      ++n_corners;
    }
  }
  int free_intrinsics = 0;
  if (hold_intrinsics) {
    problem.SetParameterBlockConstant(intrinsics.data());
  } else {
    free_intrinsics = 9 - static_cast<int>(held_intrinsics.size());
    if (!held_intrinsics.empty())
      problem.SetManifold(intrinsics.data(), new ceres::SubsetManifold(9, held_intrinsics));
  }

  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_SCHUR;
  options.max_num_iterations = 100;
  options.function_tolerance = 1e-14;
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  options.num_threads = 1;  // same result whatever the caller's thread count
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  BundleResult r;
  r.termination = terminationOfCeres(summary);
  r.message = summary.message;
  r.iterations = static_cast<int>(summary.iterations.size());
  r.corners = n_corners;
  r.free_parameters = free_intrinsics + 6 * static_cast<int>(poses.size());
  const int dof = 2 * n_corners - r.free_parameters;
  r.sigma0_sq = dof > 0 ? 2.0 * summary.final_cost / dof : 0.0;
  r.pose_sigma.assign(poses.size(), Vector6d::Zero());
  r.intrinsic_sigma.fill(0.0);
  if (!covariance || dof <= 0) return r;

  std::vector<std::pair<const double*, const double*>> blocks;
  if (!hold_intrinsics) blocks.emplace_back(intrinsics.data(), intrinsics.data());
  for (auto& p : poses) blocks.emplace_back(p.data(), p.data());
  // Sparse QR is fast (the Jacobian is block sparse) but refuses a rank-deficient Jacobian;
  // dense SVD then gives the answer (or reports the deficiency) at a higher cost.
  ceres::Covariance::Options cov_options;
  cov_options.algorithm_type = ceres::SPARSE_QR;
  cov_options.num_threads = 1;
  auto cov = std::make_unique<ceres::Covariance>(cov_options);
  if (!cov->Compute(blocks, &problem)) {
    cov_options.algorithm_type = ceres::DENSE_SVD;
    cov = std::make_unique<ceres::Covariance>(cov_options);
    if (!cov->Compute(blocks, &problem)) return r;
  }
  if (!hold_intrinsics) {
    Eigen::Matrix<double, 9, 9, Eigen::RowMajor> C;
    cov->GetCovarianceBlock(intrinsics.data(), intrinsics.data(), C.data());
    for (int i = 0; i < 9; ++i) r.intrinsic_sigma[i] = std::sqrt(std::max(0.0, C(i, i) * r.sigma0_sq));
    if (aspect > 0) r.intrinsic_sigma[1] = r.intrinsic_sigma[0] * aspect;
  }
  for (std::size_t v = 0; v < poses.size(); ++v) {
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> C;
    cov->GetCovarianceBlock(poses[v].data(), poses[v].data(), C.data());
    for (int i = 0; i < 6; ++i) r.pose_sigma[v][i] = std::sqrt(std::max(0.0, C(i, i) * r.sigma0_sq));
  }
  r.covariance_ok = true;
  return r;
}

nlohmann::json intrinsicsJson(const Camera& camera, const std::array<double, 9>& sigma) {
  const auto values = intrinsicsToArray(camera);
  nlohmann::json j = nlohmann::json::object();
  for (int k = 0; k < 9; ++k) j[intrinsicParameterNames()[k]] = {{"value", values[k]}, {"sigma", sigma[k]}};
  return j;
}

nlohmann::json poseJson(const Eigen::Isometry3d& T, const Vector6d& sigma) {
  const Vector6d v = poseToVector(T);
  nlohmann::json j;
  j["rvec"] = {v[0], v[1], v[2]};
  j["tvec"] = {v[3], v[4], v[5]};
  j["rvec_sigma"] = {sigma[0], sigma[1], sigma[2]};
  j["tvec_sigma"] = {sigma[3], sigma[4], sigma[5]};
  return j;
}

}  // namespace calib_internal

using namespace calib_internal;

namespace {

void fillResiduals(ViewCalibration& view, const BoardDetection& det, const BoardSpec& board,
                   const Camera& camera) {
  const auto projected = projectBoard(board, camera, view.cam_from_board);
  view.residuals.resize(projected.size());
  double ss = 0;
  for (std::size_t k = 0; k < projected.size(); ++k) {
    view.residuals[k] = projected[k] - det.corners[k];
    ss += view.residuals[k].squaredNorm();
  }
  view.rms_px = std::sqrt(ss / projected.size());
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Fit {
  std::array<double, 9> intrinsics{};
  std::vector<Vector6d> poses;  // per fitted view
  double opencv_rms = 0;
  BundleResult bundle;
};

// Which views initialise: all of them, or `max_views` spread evenly through the list.
std::vector<std::size_t> initialViews(std::size_t n, int max_views) {
  std::vector<std::size_t> idx;
  if (max_views <= 0 || n <= static_cast<std::size_t>(max_views)) {
    for (std::size_t v = 0; v < n; ++v) idx.push_back(v);
    return idx;
  }
  for (int k = 0; k < max_views; ++k) idx.push_back(static_cast<std::size_t>(k) * n / max_views);
  return idx;
}

// cv::calibrateCamera on the given views (or an evenly spread subset of them, the other
// views' poses then from solvePnP under its intrinsics), then the Ceres refinement of all
// views together and the covariance.
Fit fitViews(const std::vector<const BoardDetection*>& views, const BoardSpec& board,
             const IntrinsicsOptions& opt, cv::Size size) {
  const auto object = board.objectPoints();
  std::vector<cv::Point3f> obj_cv;
  for (const auto& X : object) obj_cv.emplace_back(float(X.x()), float(X.y()), float(X.z()));
  const std::vector<std::size_t> init = initialViews(views.size(), opt.max_initial_views);
  std::vector<std::vector<cv::Point3f>> object_points(init.size(), obj_cv);
  std::vector<std::vector<cv::Point2f>> image_points;
  for (std::size_t v : init) {
    std::vector<cv::Point2f> pts;
    for (const auto& c : views[v]->corners) pts.emplace_back(float(c.x()), float(c.y()));
    image_points.push_back(std::move(pts));
  }
  // LU instead of OpenCV's default SVD in its Levenberg-Marquardt steps: several times
  // faster with many views, and the Ceres refinement that follows lands on the same optimum.
  int flags = cv::CALIB_USE_LU;
  if (!opt.tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (opt.radial < 3) flags |= cv::CALIB_FIX_K3;
  if (opt.radial < 2) flags |= cv::CALIB_FIX_K2;
  if (opt.radial < 1) flags |= cv::CALIB_FIX_K1;
  if (opt.fix_aspect_ratio) flags |= cv::CALIB_FIX_ASPECT_RATIO;
  if (opt.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  cv::Mat K = cv::Mat::eye(3, 3, CV_64F), dist = cv::Mat::zeros(5, 1, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  Fit fit;
  fit.opencv_rms =
      cv::calibrateCamera(object_points, image_points, size, K, dist, rvecs, tvecs, flags,
                          cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, DBL_EPSILON));
  fit.intrinsics = {K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
                    K.at<double>(1, 2), dist.at<double>(0), dist.at<double>(1),
                    dist.at<double>(2), dist.at<double>(3), dist.at<double>(4)};
  fit.poses.assign(views.size(), Vector6d::Zero());
  std::vector<bool> have(views.size(), false);
  for (std::size_t k = 0; k < init.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      fit.poses[init[k]][i] = rvecs[k].at<double>(i);
      fit.poses[init[k]][3 + i] = tvecs[k].at<double>(i);
    }
    have[init[k]] = true;
  }
  std::vector<cv::Point3d> obj_d(object.size());
  for (std::size_t k = 0; k < object.size(); ++k)
    obj_d[k] = cv::Point3d(object[k].x(), object[k].y(), object[k].z());
  for (std::size_t v = 0; v < views.size(); ++v) {
    if (have[v]) continue;
    std::vector<cv::Point2d> pts;
    for (const auto& c : views[v]->corners) pts.emplace_back(c.x(), c.y());
    cv::Mat rvec, tvec;
    cv::solvePnP(obj_d, pts, K, dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
    for (int i = 0; i < 3; ++i) {
      fit.poses[v][i] = rvec.at<double>(i);
      fit.poses[v][3 + i] = tvec.at<double>(i);
    }
  }
  std::vector<int> held;
  const double aspect = opt.fix_aspect_ratio ? fit.intrinsics[1] / fit.intrinsics[0] : 0.0;
  if (opt.fix_aspect_ratio) held.push_back(1);
  if (opt.fix_principal_point) {
    held.push_back(2);
    held.push_back(3);
  }
  if (opt.radial < 1) held.push_back(4);
  if (opt.radial < 2) held.push_back(5);
  if (!opt.tangential) {
    held.push_back(6);
    held.push_back(7);
  }
  if (opt.radial < 3) held.push_back(8);
  std::vector<const std::vector<Eigen::Vector2d>*> obs;
  for (const auto* d : views) obs.push_back(&d->corners);
  fit.bundle = refineBundle(obs, object, fit.intrinsics, fit.poses, held, aspect, false, opt.covariance);
  return fit;
}

}  // namespace

IntrinsicsResult calibrateIntrinsics(const std::vector<BoardDetection>& detections, const BoardSpec& board,
                                     const IntrinsicsOptions& options, Progress* progress) {
  board.validate();
  options.validate();
  ProgressStage stage(progress, "calibrating");
  IntrinsicsResult result;
  std::vector<int> found;
  cv::Size size;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    const BoardDetection& d = detections[i];
    if (!d.found) {
      result.failed_views.push_back(d.name);
      continue;
    }
    if (static_cast<int>(d.corners.size()) != board.cornerCount())
      throw InputError(d.name + ": detection has " + std::to_string(d.corners.size()) +
                       " corners, board has " + std::to_string(board.cornerCount()));
    if (found.empty()) size = d.image_size;
    if (d.image_size != size)
      throw InputError(d.name + ": image size differs from " + detections[found.front()].name +
                       "; all calibration images must have one size");
    found.push_back(static_cast<int>(i));
  }
  if (static_cast<int>(found.size()) < options.min_views) {
    std::ostringstream msg;
    msg << "only " << found.size() << " of " << detections.size() << " views show the " << board.cols << "x"
        << board.rows << " board; calibration needs at least " << options.min_views;
    if (!result.failed_views.empty()) {
      msg << " (no board in:";
      for (std::size_t i = 0; i < result.failed_views.size() && i < 10; ++i)
        msg << " " << result.failed_views[i];
      if (result.failed_views.size() > 10) msg << " ...";
      msg << ")";
    }
    throw InputError(msg.str());
  }

  auto pointers = [&](const std::vector<int>& idx) {
    std::vector<const BoardDetection*> p;
    for (int i : idx) p.push_back(&detections[i]);
    return p;
  };
  Fit fit = fitViews(pointers(found), board, options, size);
  stage.update(0.5);

  result.views.resize(detections.size());
  for (std::size_t i = 0; i < detections.size(); ++i) {
    result.views[i].name = detections[i].name;
    result.views[i].detected = detections[i].found;
  }
  // Outlier rule on the first fit's per-view RMS.
  Camera camera = cameraFromArray(fit.intrinsics, size.width, size.height);
  std::vector<double> rms;
  for (std::size_t v = 0; v < found.size(); ++v) {
    ViewCalibration& view = result.views[found[v]];
    view.cam_from_board = poseFromVector(fit.poses[v].data());
    fillResiduals(view, detections[found[v]], board, camera);
    rms.push_back(view.rms_px);
  }
  const double med = median(rms);
  std::vector<double> dev;
  for (double r : rms) dev.push_back(std::abs(r - med));
  const double mad = median(dev);
  const double threshold = std::max(med + options.outlier_k * 1.4826 * mad, options.outlier_min_ratio * med);
  std::vector<int> kept;
  for (std::size_t v = 0; v < found.size(); ++v) {
    ViewCalibration& view = result.views[found[v]];
    view.outlier = rms[v] > threshold;
    if (view.outlier) result.outlier_views.push_back(view.name);
    if (!(view.outlier && options.exclude_outliers)) kept.push_back(found[v]);
  }

  std::vector<int> used = found;
  if (options.exclude_outliers && kept.size() < found.size()) {
    if (static_cast<int>(kept.size()) < options.min_views)
      throw InputError("after excluding " + std::to_string(found.size() - kept.size()) +
                       " outlier views only " + std::to_string(kept.size()) +
                       " remain; calibration needs at least " + std::to_string(options.min_views));
    fit = fitViews(pointers(kept), board, options, size);
    result.refit = true;
    used = kept;
    camera = cameraFromArray(fit.intrinsics, size.width, size.height);
  }
  stage.update(0.9);

  result.camera = camera;
  result.sigma = fit.bundle.intrinsic_sigma;
  result.opencv_rms_px = fit.opencv_rms;
  result.sigma0_px = std::sqrt(fit.bundle.sigma0_sq);
  result.corners = fit.bundle.corners;
  result.free_parameters = fit.bundle.free_parameters;
  result.used_views = static_cast<int>(used.size());
  result.termination = fit.bundle.termination;
  result.message = fit.bundle.message;
  result.ceres_iterations = fit.bundle.iterations;
  result.covariance_ok = fit.bundle.covariance_ok;
  double ss = 0, sx = 0, sy = 0, sxx = 0, syy = 0;
  int n = 0;
  for (std::size_t v = 0; v < used.size(); ++v) {
    ViewCalibration& view = result.views[used[v]];
    view.used = true;
    view.cam_from_board = poseFromVector(fit.poses[v].data());
    view.pose_sigma = fit.bundle.pose_sigma[v];
    view.termination = fit.bundle.termination;
    fillResiduals(view, detections[used[v]], board, camera);
    for (const auto& r : view.residuals) {
      ss += r.squaredNorm();
      sx += r.x();
      sy += r.y();
      sxx += r.x() * r.x();
      syy += r.y() * r.y();
      ++n;
    }
  }
  result.rms_px = std::sqrt(ss / n);
  result.residual_sigma_x = std::sqrt(std::max(0.0, (sxx - sx * sx / n) / (n - 1)));
  result.residual_sigma_y = std::sqrt(std::max(0.0, (syy - sy * sy / n) / (n - 1)));
  if (result.refit) {
    // Excluded views: their pose under the final intrinsics, for the report and overlays.
    std::vector<BoardDetection> excluded;
    std::vector<int> where;
    for (int i : found)
      if (!result.views[i].used) {
        excluded.push_back(detections[i]);
        where.push_back(i);
      }
    const auto poses = estimateBoardPoses(excluded, board, camera, options.covariance);
    for (std::size_t k = 0; k < where.size(); ++k) {
      ViewCalibration& view = result.views[where[k]];
      view.cam_from_board = poses[k].cam_from_board;
      view.pose_sigma = poses[k].pose_sigma;
      view.residuals = poses[k].residuals;
      view.rms_px = poses[k].rms_px;
      view.termination = poses[k].termination;
    }
  }
  stage.update(1.0);
  return result;
}

std::vector<ViewCalibration> estimateBoardPoses(const std::vector<BoardDetection>& detections,
                                                const BoardSpec& board, const Camera& intrinsics,
                                                bool covariance) {
  board.validate();
  const auto object = board.objectPoints();
  std::vector<cv::Point3d> obj_cv;
  for (const auto& X : object) obj_cv.emplace_back(X.x(), X.y(), X.z());
  const cv::Mat K = cvCameraMatrix(intrinsics), dist = cvDistortion(intrinsics);
  std::array<double, 9> intr = intrinsicsToArray(intrinsics);
  std::vector<ViewCalibration> out(detections.size());
  for (std::size_t i = 0; i < detections.size(); ++i) {
    const BoardDetection& det = detections[i];
    ViewCalibration& view = out[i];
    view.name = det.name;
    view.detected = det.found;
    if (!det.found) continue;
    if (static_cast<int>(det.corners.size()) != board.cornerCount())
      throw InputError(det.name + ": detection has " + std::to_string(det.corners.size()) +
                       " corners, board has " + std::to_string(board.cornerCount()));
    std::vector<cv::Point2d> pts;
    for (const auto& c : det.corners) pts.emplace_back(c.x(), c.y());
    cv::Mat rvec, tvec;
    cv::solvePnP(obj_cv, pts, K, dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
    std::vector<Vector6d> pose(1);
    for (int k = 0; k < 3; ++k) {
      pose[0][k] = rvec.at<double>(k);
      pose[0][3 + k] = tvec.at<double>(k);
    }
    std::vector<const std::vector<Eigen::Vector2d>*> obs = {&det.corners};
    const BundleResult b = refineBundle(obs, object, intr, pose, {}, 0.0, true, covariance);
    view.used = true;
    view.cam_from_board = poseFromVector(pose[0].data());
    view.pose_sigma = b.pose_sigma[0];
    view.termination = b.termination;
    fillResiduals(view, det, board, intrinsics);
  }
  return out;
}

namespace {

std::string fmt(const char* f, double a, double b) {
  char buf[96];
  std::snprintf(buf, sizeof(buf), f, a, b);
  return buf;
}

}  // namespace

std::string IntrinsicsResult::briefReport(bool with_intrinsics) const {
  std::ostringstream o;
  o << used_views << " of " << views.size() << " views used, RMS " << fmt("%.3f px", rms_px, 0)
    << " (sigma x " << fmt("%.3f", residual_sigma_x, 0) << ", y " << fmt("%.3f px)", residual_sigma_y, 0);
  if (with_intrinsics) {
    const Camera& c = camera;
    const Distortion& d = c.distortion();
    o << "\n  fx " << fmt("%.2f +- %.2f", c.fx(), sigma[0]) << "  fy "
      << fmt("%.2f +- %.2f", c.fy(), sigma[1]) << "  cx " << fmt("%.2f +- %.2f", c.cx(), sigma[2]) << "  cy "
      << fmt("%.2f +- %.2f px", c.cy(), sigma[3]);
    o << "\n  k1 " << fmt("%.4f +- %.4f", d.k1, sigma[4]) << "  k2 " << fmt("%.4f +- %.4f", d.k2, sigma[5])
      << "  p1 " << fmt("%.5f +- %.5f", d.p1, sigma[6]) << "  p2 " << fmt("%.5f +- %.5f", d.p2, sigma[7])
      << "  k3 " << fmt("%.4f +- %.4f", d.k3, sigma[8]);
  }
  if (!failed_views.empty()) {
    o << "\n  no board in:";
    for (const auto& n : failed_views) o << " " << n;
  }
  if (!outlier_views.empty()) {
    o << "\n  outlier views" << (refit ? " (excluded, refitted):" : ":");
    for (const auto& n : outlier_views) o << " " << n;
  }
  if (!converged(termination)) o << "\n  refinement: " << toString(termination) << " (" << message << ")";
  return o.str();
}

nlohmann::json IntrinsicsResult::toJson() const {
  nlohmann::json j;
  j["image_size"] = {camera.width(), camera.height()};
  j["rms_px"] = rms_px;
  j["opencv_rms_px"] = opencv_rms_px;
  j["residual_sigma_px"] = {{"x", residual_sigma_x}, {"y", residual_sigma_y}};
  j["sigma0_px"] = sigma0_px;
  j["corners"] = corners;
  j["free_parameters"] = free_parameters;
  j["used_views"] = used_views;
  j["failed_views"] = failed_views;
  j["outlier_views"] = outlier_views;
  j["refit"] = refit;
  j["covariance"] = covariance_ok;
  j["termination"] = toString(termination);
  j["message"] = message;
  j["ceres_iterations"] = ceres_iterations;
  j["intrinsics"] = intrinsicsJson(camera, sigma);
  j["views"] = nlohmann::json::array();
  for (const ViewCalibration& v : views) {
    nlohmann::json jv;
    jv["name"] = v.name;
    jv["detected"] = v.detected;
    jv["used"] = v.used;
    jv["outlier"] = v.outlier;
    if (v.detected) {
      jv["rms_px"] = v.rms_px;
      jv["cam_from_board"] = poseJson(v.cam_from_board, v.pose_sigma);
    }
    j["views"].push_back(jv);
  }
  return j;
}

}  // namespace vdbscan
