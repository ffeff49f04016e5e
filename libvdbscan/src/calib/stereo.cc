#include "vdbscan/calib/stereo.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/calib3d.hpp>

#include "calib_internal.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/geometry/lens.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/opencv_calibration.h"

namespace vdbscan {

using namespace calib_internal;

namespace {

// Pixel of a camera-frame point p by the lens model (geometry/lens.h) on intrinsics[9] (fx fy
// cx cy, then k1 k2 p1 p2 k3).
template <typename T>
void projectCamera(const T* intr, const T* p, T* uv) {
  T xd, yd;
  distortNormalized(intr + 4, p[0] / p[2], p[1] / p[2], &xd, &yd);
  const T k[5] = {intr[0], intr[1], intr[2], intr[3], T(0)};
  normalizedToPixel(k, xd, yd, &uv[0], &uv[1]);
}

template <typename T>
void transform(const T* pose, const T* X, T* out) {
  ceres::AngleAxisRotatePoint(pose, X, out);
  out[0] += pose[3];
  out[1] += pose[4];
  out[2] += pose[5];
}

struct LeftCost {
  Eigen::Vector2d obs;
  Eigen::Vector3d X;
  template <typename T>
  bool operator()(const T* intr, const T* pose, T* res) const {
    const T Xb[3] = {T(X.x()), T(X.y()), T(X.z())};
    T p[3], uv[2];
    transform(pose, Xb, p);
    projectCamera(intr, p, uv);
    res[0] = uv[0] - T(obs.x());
    res[1] = uv[1] - T(obs.y());
    return true;
  }
};

struct RightCost {
  Eigen::Vector2d obs;
  Eigen::Vector3d X;
  template <typename T>
  bool operator()(const T* intr, const T* pose, const T* rel, T* res) const {
    const T Xb[3] = {T(X.x()), T(X.y()), T(X.z())};
    T pl[3], pr[3], uv[2];
    transform(pose, Xb, pl);
    transform(rel, pl, pr);
    projectCamera(intr, pr, uv);
    res[0] = uv[0] - T(obs.x());
    res[1] = uv[1] - T(obs.y());
    return true;
  }
};

std::vector<int> heldIntrinsics(const IntrinsicsOptions& o) {
  std::vector<int> held;
  if (o.fix_principal_point) held.insert(held.end(), {2, 3});
  if (o.radial < 1) held.push_back(4);
  if (o.radial < 2) held.push_back(5);
  if (!o.tangential) held.insert(held.end(), {6, 7});
  if (o.radial < 3) held.push_back(8);
  return held;
}

}  // namespace

void StereoOptions::validate() const {
  intrinsics.validate();
  if (intrinsics.fix_aspect_ratio)
    throw InputError("StereoOptions: fix_aspect_ratio is not supported in the joint fit");
}

StereoResult calibrateStereo(const std::vector<BoardDetection>& left,
                             const std::vector<BoardDetection>& right, const BoardSpec& board,
                             const StereoOptions& options, Progress* progress) {
  board.validate();
  options.validate();
  if (left.size() != right.size())
    throw InputError("stereo: " + std::to_string(left.size()) + " left images but " +
                     std::to_string(right.size()) + " right images; they must come in pairs");
  ProgressStage stage(progress, "stereo");
  StereoResult r;
  r.board = board;
  r.left = calibrateIntrinsics(left, board, options.intrinsics, nullptr);
  stage.update(0.3);
  r.right = calibrateIntrinsics(right, board, options.intrinsics, nullptr);
  stage.update(0.6);
  std::vector<int> pairs;
  for (std::size_t i = 0; i < left.size(); ++i) {
    // With exclude_outliers, a pair whose left or right view was dropped as an outlier by its
    // camera's own fit stays out of the joint fit too.
    const bool excluded = options.intrinsics.exclude_outliers && left[i].found && right[i].found &&
                          !(r.left.views[i].used && r.right.views[i].used);
    if (left[i].found && right[i].found && !excluded)
      pairs.push_back(static_cast<int>(i));
    else
      r.skipped_pairs.push_back(left[i].name + "/" + right[i].name);
  }
  r.pairs = static_cast<int>(pairs.size());
  if (r.pairs < 3)
    throw InputError("stereo: only " + std::to_string(r.pairs) +
                     " pairs show the board in both images; need at least 3");

  // Initial relative pose: OpenCV with both intrinsics fixed.
  const auto object = board.objectPoints();
  std::vector<cv::Point3f> obj_cv;
  for (const auto& X : object) obj_cv.emplace_back(float(X.x()), float(X.y()), float(X.z()));
  std::vector<std::vector<cv::Point3f>> objs(pairs.size(), obj_cv);
  std::vector<std::vector<cv::Point2f>> pl, pr;
  for (int i : pairs) {
    std::vector<cv::Point2f> a, b;
    for (const auto& c : left[i].corners) a.emplace_back(float(c.x()), float(c.y()));
    for (const auto& c : right[i].corners) b.emplace_back(float(c.x()), float(c.y()));
    pl.push_back(a);
    pr.push_back(b);
  }
  cv::Mat Kl = cvCameraMatrix(r.left.camera), Dl = cvDistortion(r.left.camera),
          Kr = cvCameraMatrix(r.right.camera), Dr = cvDistortion(r.right.camera), R, T, E, F;
  cv::stereoCalibrate(objs, pl, pr, Kl, Dl, Kr, Dr, left[pairs[0]].image_size, R, T, E, F,
                      cv::CALIB_FIX_INTRINSIC);
  Eigen::Isometry3d rel = Eigen::Isometry3d::Identity();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) rel.linear()(a, b) = R.at<double>(a, b);
    rel.translation()[a] = T.at<double>(a);
  }

  // Joint refinement.
  std::array<double, 9> il = intrinsicsToArray(r.left.camera), ir = intrinsicsToArray(r.right.camera);
  std::vector<Vector6d> poses;
  for (int i : pairs) poses.push_back(poseToVector(r.left.views[i].cam_from_board));
  Vector6d relv = poseToVector(rel);
  ceres::Problem problem;
  for (std::size_t v = 0; v < pairs.size(); ++v) {
    const int i = pairs[v];
    for (std::size_t k = 0; k < object.size(); ++k) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<LeftCost, 2, 9, 6>(new LeftCost{left[i].corners[k], object[k]}),
          nullptr, il.data(), poses[v].data());
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RightCost, 2, 9, 6, 6>(
                                   new RightCost{right[i].corners[k], object[k]}),
                               nullptr, ir.data(), poses[v].data(), relv.data());
    }
  }
  const std::vector<int> held = heldIntrinsics(options.intrinsics);
  if (!held.empty()) {
    problem.SetManifold(il.data(), new ceres::SubsetManifold(9, held));
    problem.SetManifold(ir.data(), new ceres::SubsetManifold(9, held));
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;
  so.max_num_iterations = 100;
  so.function_tolerance = so.gradient_tolerance = so.parameter_tolerance = 1e-14;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  r.termination = terminationOfCeres(summary);
  r.message = summary.message;
  stage.update(0.9);

  const int n = 2 * r.pairs * static_cast<int>(object.size());
  const int p = 2 * (9 - static_cast<int>(held.size())) + 6 * r.pairs + 6;
  const double sigma0_sq = 2 * summary.final_cost / (2 * n - p);
  r.rms_px = std::sqrt(2 * summary.final_cost / n);
  r.left_camera = cameraFromArray(il, r.left.camera.width(), r.left.camera.height());
  r.right_camera = cameraFromArray(ir, r.right.camera.width(), r.right.camera.height());
  r.right_from_left = poseFromVector(relv.data());
  r.baseline = r.right_from_left.translation().norm();

  ceres::Covariance::Options co;
  co.algorithm_type = ceres::SPARSE_QR;
  co.num_threads = 1;
  std::vector<std::pair<const double*, const double*>> blocks = {
      {il.data(), il.data()}, {ir.data(), ir.data()}, {relv.data(), relv.data()}};
  auto cov = std::make_unique<ceres::Covariance>(co);
  bool ok = cov->Compute(blocks, &problem);
  if (!ok) {
    co.algorithm_type = ceres::DENSE_SVD;
    cov = std::make_unique<ceres::Covariance>(co);
    ok = cov->Compute(blocks, &problem);
  }
  if (ok) {
    Eigen::Matrix<double, 9, 9, Eigen::RowMajor> C9;
    cov->GetCovarianceBlock(il.data(), il.data(), C9.data());
    for (int k = 0; k < 9; ++k) r.left_sigma[k] = std::sqrt(std::max(0.0, C9(k, k) * sigma0_sq));
    cov->GetCovarianceBlock(ir.data(), ir.data(), C9.data());
    for (int k = 0; k < 9; ++k) r.right_sigma[k] = std::sqrt(std::max(0.0, C9(k, k) * sigma0_sq));
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> C6;
    cov->GetCovarianceBlock(relv.data(), relv.data(), C6.data());
    for (int k = 0; k < 6; ++k) r.right_from_left_sigma[k] = std::sqrt(std::max(0.0, C6(k, k) * sigma0_sq));
    r.covariance_ok = true;
  }
  stage.update(1.0);
  return r;
}

Eigen::Matrix3d essentialMatrix(const StereoResult& r) {
  const Eigen::Vector3d t = r.right_from_left.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return tx * r.right_from_left.linear();
}

Eigen::Matrix3d fundamentalMatrix(const StereoResult& r) {
  Eigen::Matrix3d F =
      r.right_camera.K().inverse().transpose() * essentialMatrix(r) * r.left_camera.K().inverse();
  if (std::abs(F(2, 2)) > 0) F /= F(2, 2);
  return F;
}

nlohmann::json StereoResult::toJson() const {
  nlohmann::json j;
  j["board"] = {{"cols", board.cols}, {"rows", board.rows}, {"square", board.square}, {"units", "mm"}};
  j["image_size"] = {{"left", {left_camera.width(), left_camera.height()}},
                     {"right", {right_camera.width(), right_camera.height()}}};
  j["pairs"] = pairs;
  j["skipped_pairs"] = skipped_pairs;
  j["rms_px"] = rms_px;
  j["rms_px_alone"] = {{"left", left.rms_px}, {"right", right.rms_px}};
  j["outlier_views"] = {{"left", left.outlier_views}, {"right", right.outlier_views}};
  j["covariance"] = covariance_ok;
  j["termination"] = toString(termination);
  j["message"] = message;
  j["intrinsics"] = {{"left", intrinsicsJson(left_camera, left_sigma)},
                     {"right", intrinsicsJson(right_camera, right_sigma)}};
  nlohmann::json rel = poseJson(right_from_left, right_from_left_sigma);
  rel["R"] = matrixJson(right_from_left.linear());
  rel["angle_deg"] = rotationAngleDeg(right_from_left.linear());
  j["right_from_left"] = rel;
  j["baseline"] = baseline;
  j["E"] = matrixJson(essentialMatrix(*this));
  j["F"] = matrixJson(fundamentalMatrix(*this));
  return j;
}

namespace {

std::string fmt(const char* f, double a, double b = 0) {
  char buf[128];
  std::snprintf(buf, sizeof(buf), f, a, b);
  return buf;
}

std::string vec3(const double* v, const char* f) {
  return "(" + fmt(f, v[0]) + ", " + fmt(f, v[1]) + ", " + fmt(f, v[2]) + ")";
}

std::string intrinsicsLine(const char* label, const Camera& c, const std::array<double, 9>& sigma) {
  return std::string("  ") + label + " fx " + fmt("%.2f +- %.2f", c.fx(), sigma[0]) + "  fy " +
         fmt("%.2f +- %.2f", c.fy(), sigma[1]) + "  cx " + fmt("%.2f +- %.2f", c.cx(), sigma[2]) + "  cy " +
         fmt("%.2f +- %.2f", c.cy(), sigma[3]) + "  k1 " + fmt("%.4f +- %.4f", c.distortion().k1, sigma[4]);
}

}  // namespace

std::string StereoResult::briefReport() const {
  std::string out = std::to_string(pairs) + " of " + std::to_string(pairs + skipped_pairs.size()) +
                    " pairs used, joint RMS " + fmt("%.3f px", rms_px) + " (each camera alone: left " +
                    fmt("%.3f", left.rms_px) + ", right " + fmt("%.3f px)", right.rms_px);
  out += "\n" + intrinsicsLine("left ", left_camera, left_sigma);
  out += "\n" + intrinsicsLine("right", right_camera, right_sigma);
  const Vector6d v = poseToVector(right_from_left);
  const Vector6d& sg = right_from_left_sigma;
  out += "\n  right_from_left: rotation " + fmt("%.3f deg", rotationAngleDeg(right_from_left.linear())) +
         ", rvec " + vec3(v.data(), "%.5f") + " +- " + vec3(sg.data(), "%.5f") + " rad";
  out += "\n    t " + vec3(v.data() + 3, "%.3f") + " +- " + vec3(sg.data() + 3, "%.3f") + " mm, baseline " +
         fmt("%.3f mm", baseline);
  for (const auto& [side, res] :
       {std::pair<const char*, const IntrinsicsResult*>{"left", &left}, {"right", &right}})
    if (!res->outlier_views.empty()) {
      out += std::string("\n  outlier views of the ") + side + " camera" +
             (res->refit ? " (their pairs left out):" : ":");
      for (const auto& n : res->outlier_views) out += " " + n;
    }
  if (!skipped_pairs.empty()) {
    out += "\n  pairs left out:";
    for (const auto& n : skipped_pairs) out += " " + n;
  }
  if (!converged(termination)) out += "\n  joint refinement: " + toString(termination) + " (" + message + ")";
  return out;
}

void writeStereoCalibration(const std::string& path, const StereoResult& r) {
  const CalibrationFileFormat format = calibrationFileFormat(path);
  if (format == CalibrationFileFormat::CamerasJson) {
    Camera left = r.left_camera, right = r.right_camera;
    left.setCamFromWorld(Eigen::Isometry3d::Identity());
    right.setCamFromWorld(r.right_from_left);
    left.setName("left");
    right.setName("right");
    writeCamerasJson(path, {left, right}, "mm");
    return;
  }
  if (format != CalibrationFileFormat::OpenCvYaml && format != CalibrationFileFormat::OpenCvXml)
    throw InputError(path + ": unknown stereo output format; use .json, .yml/.yaml or .xml");
  OpenCvStereoCalibration c;
  c.left = r.left_camera;
  c.right = r.right_camera;
  c.board_width = r.board.cols;
  c.board_height = r.board.rows;
  c.square_size = r.board.square;
  c.right_from_left = r.right_from_left;
  c.E = essentialMatrix(r);
  c.F = fundamentalMatrix(r);
  c.rms = r.rms_px;
  c.pairs = r.pairs;
  c.left_sigma = r.left_sigma;
  c.right_sigma = r.right_sigma;
  c.right_from_left_sigma = r.right_from_left_sigma;
  writeOpenCvStereoCalibration(path, c);
}

}  // namespace vdbscan
