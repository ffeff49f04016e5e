#include "vdbscan/calib/calibrate.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "calib_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/opencv_calibration.h"

namespace vdbscan {

void CalibrationOptions::validate() const {
  detection.validate();
  intrinsics.validate();
  turntable.validate();
  if (turntable_views < 0) throw InputError("CalibrationOptions.turntable_views must be >= 0");
  if (mode == CalibrationMode::ExtrinsicsOnly && !known_intrinsics)
    throw InputError("extrinsics mode needs known intrinsics (--intrinsics FILE)");
  if (mode == CalibrationMode::IntrinsicsOnly && turntable_views > 0)
    throw InputError("a turntable needs the board poses: use mode full or extrinsics, not intrinsics");
}

namespace {

// Extrinsics-only: poses under the known camera, summarised like an intrinsic calibration.
IntrinsicsResult posesUnderKnownIntrinsics(const std::vector<BoardDetection>& detections,
                                           const BoardSpec& board, const Camera& known, bool covariance) {
  IntrinsicsResult r;
  r.camera =
      Camera(known.K(), Eigen::Isometry3d::Identity(), known.width(), known.height(), known.distortion());
  r.views = estimateBoardPoses(detections, board, r.camera, covariance);
  double ss = 0, sx = 0, sy = 0, sxx = 0, syy = 0;
  int n = 0;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    const BoardDetection& d = detections[i];
    if (!d.found) {
      r.failed_views.push_back(d.name);
      continue;
    }
    if (d.image_size.width != known.width() || d.image_size.height != known.height())
      throw InputError(d.name + ": image is " + std::to_string(d.image_size.width) + "x" +
                       std::to_string(d.image_size.height) + " but the intrinsics are for " +
                       std::to_string(known.width()) + "x" + std::to_string(known.height()));
    ++r.used_views;
    for (const auto& e : r.views[i].residuals) {
      ss += e.squaredNorm();
      sx += e.x();
      sy += e.y();
      sxx += e.x() * e.x();
      syy += e.y() * e.y();
      ++n;
    }
  }
  if (r.used_views == 0) throw InputError("no image shows the board; nothing to calibrate");
  r.corners = n;
  r.free_parameters = 6 * r.used_views;
  r.rms_px = std::sqrt(ss / n);
  r.sigma0_px = 2 * n > r.free_parameters ? std::sqrt(ss / (2 * n - r.free_parameters)) : 0.0;
  r.residual_sigma_x = n > 1 ? std::sqrt(std::max(0.0, (sxx - sx * sx / n) / (n - 1))) : 0.0;
  r.residual_sigma_y = n > 1 ? std::sqrt(std::max(0.0, (syy - sy * sy / n) / (n - 1))) : 0.0;
  r.covariance_ok = covariance;
  for (const ViewCalibration& v : r.views)
    if (v.detected) r.termination = std::max(r.termination, v.termination);
  r.message = "poses refined view by view under the known intrinsics";
  return r;
}

IntrinsicsResult solve(const std::vector<BoardDetection>& detections, const BoardSpec& board,
                       const CalibrationOptions& options, Progress* progress) {
  if (options.mode == CalibrationMode::ExtrinsicsOnly)
    return posesUnderKnownIntrinsics(detections, board, *options.known_intrinsics,
                                     options.intrinsics.covariance);
  return calibrateIntrinsics(detections, board, options.intrinsics, progress);
}

}  // namespace

CalibrationResult calibrateDetections(std::vector<BoardDetection> detections, const BoardSpec& board,
                                      const CalibrationOptions& options, Progress* progress) {
  board.validate();
  options.validate();
  const int n = static_cast<int>(detections.size());
  if (options.turntable_views > n)
    throw InputError("turntable of " + std::to_string(options.turntable_views) + " positions but only " +
                     std::to_string(n) + " images");
  for (int i = 0; i < options.turntable_views; ++i)
    if (!detections[i].found)
      throw InputError((detections[i].path.empty() ? detections[i].name : detections[i].path) +
                       ": turntable position " + std::to_string(i) +
                       " shows no board; every position needs one");
  CalibrationResult result;
  result.mode = options.mode;
  result.board = board;
  result.flipped.assign(n, false);
  result.intrinsics = solve(detections, board, options, progress);

  if (options.turntable_views > 0) {
    std::vector<Eigen::Isometry3d> poses;
    for (int i = 0; i < options.turntable_views; ++i)
      poses.push_back(result.intrinsics.views[i].cam_from_board);
    const std::vector<bool> flipped = resolveCornerOrder(poses, board);
    if (std::find(flipped.begin(), flipped.end(), true) != flipped.end()) {
      // Same intrinsics (the grid maps onto itself), but the poses and their covariance are
      // those of the reversed numbering: solve again rather than transform the covariance.
      for (int i = 0; i < options.turntable_views; ++i)
        if (flipped[i]) {
          reverseCornerOrder(detections[i]);
          result.flipped[i] = true;
        }
      result.intrinsics = solve(detections, board, options, progress);
      poses.clear();
      for (int i = 0; i < options.turntable_views; ++i)
        poses.push_back(result.intrinsics.views[i].cam_from_board);
    }
    result.turntable = fitTurntable(poses, options.turntable);
  }

  const Camera& K = result.intrinsics.camera;
  auto viewCamera = [&](int i, const Eigen::Isometry3d& pose) {
    Camera c(K.K(), pose, K.width(), K.height(), K.distortion());
    c.setName(detections[i].name);
    return c;
  };
  if (options.mode == CalibrationMode::IntrinsicsOnly) {
    Camera c = K;
    c.setName("camera");
    result.cameras.push_back(c);
  } else if (result.turntable) {
    for (int i = 0; i < options.turntable_views; ++i)
      result.cameras.push_back(viewCamera(i, result.turntable->cam_from_world[i]));
    // The board lies on the table: the object is on the cameras' side of its plane.
    double side = 0;
    for (const Camera& c : result.cameras) side += c.center().z();
    Plane plane;
    plane.normal = Eigen::Vector3d(0, 0, side >= 0 ? 1.0 : -1.0);
    plane.offset = 0;
    result.support_plane = plane;
  } else {
    for (int i = 0; i < n; ++i)
      if (detections[i].found)
        result.cameras.push_back(viewCamera(i, result.intrinsics.views[i].cam_from_board));
  }
  result.detections = std::move(detections);
  return result;
}

CalibrationResult calibrateImages(const std::vector<std::string>& image_paths, const BoardSpec& board,
                                  const CalibrationOptions& options, Progress* progress) {
  options.validate();
  if (image_paths.empty()) throw InputError("no calibration images given");
  DetectionOptions detection = options.detection;
  detection.parallelism = options.parallelism;
  auto detections = detectBoards(image_paths, board, detection, progress);
  return calibrateDetections(std::move(detections), board, options, progress);
}

nlohmann::json CalibrationResult::toJson() const {
  nlohmann::json j = intrinsics.toJson();
  j["mode"] = toString(mode);
  j["board"] = {{"cols", board.cols}, {"rows", board.rows}, {"square", board.square}, {"units", "mm"}};
  for (std::size_t i = 0; i < j["views"].size(); ++i) {
    nlohmann::json& jv = j["views"][i];
    if (i < detections.size() && !detections[i].path.empty()) jv["image"] = detections[i].path;
    if (!intrinsics.views[i].detected && i < detections.size()) jv["failure"] = detections[i].failure;
    if (i < flipped.size()) jv["corner_order_reversed"] = static_cast<bool>(flipped[i]);
  }
  if (turntable) {
    const TurntableFit& t = *turntable;
    nlohmann::json jt;
    jt["axis_in_cam"] = vectorJson(t.axis_in_cam);
    jt["axis_point_in_cam"] = vectorJson(t.axis_point_in_cam);
    std::vector<double> deg;
    for (double a : t.angles_rad) deg.push_back(a * 180.0 / M_PI);
    jt["angles_deg"] = deg;
    jt["rms_rotation_deg"] = t.rms_rotation_deg;
    jt["rms_translation_mm"] = t.rms_translation;
    if (support_plane)
      jt["support_plane"] = {{"normal", vectorJson(support_plane->normal)},
                             {"offset", support_plane->offset}};
    j["turntable"] = jt;
  }
  return j;
}

std::string CalibrationResult::briefReport() const {
  std::string out = intrinsics.briefReport(mode != CalibrationMode::ExtrinsicsOnly);
  if (turntable) {
    const TurntableFit& t = *turntable;
    const auto& a = t.axis_in_cam;
    std::ostringstream line;
    line << "\n  turntable axis (camera frame) " << a.x() << " " << a.y() << " " << a.z()
         << ", off-circle RMS " << t.rms_rotation_deg << " deg " << t.rms_translation << " mm";
    out += line.str();
  }
  return out;
}

namespace {

OpenCvCalibration openCvCalibration(const CalibrationResult& r) {
  const IntrinsicsResult& in = r.intrinsics;
  OpenCvCalibration c;
  c.camera = in.camera;
  c.board_width = r.board.cols;
  c.board_height = r.board.rows;
  c.square_size = r.board.square;
  c.intrinsics_sigma = in.sigma;
  c.avg_reprojection_error = in.rms_px;
  c.residual_std_x = in.residual_sigma_x;
  c.residual_std_y = in.residual_sigma_y;
  if (r.mode != CalibrationMode::IntrinsicsOnly)
    for (const Camera& cam : r.cameras)
      c.extrinsics.push_back(calib_internal::poseToVector(cam.camFromWorld()));
  for (const Camera& cam : r.cameras) c.camera_names.push_back(cam.name());
  return c;
}

}  // namespace

void writeCalibration(const std::string& path, const CalibrationResult& result) {
  switch (calibrationFileFormat(path)) {
    case CalibrationFileFormat::CamerasJson: {
      nlohmann::json doc = camerasToJson(result.cameras, "mm");
      if (result.support_plane) {
        doc["support_plane"] = {{"normal", vectorJson(result.support_plane->normal)},
                                {"offset", result.support_plane->offset}};
      }
      writeTextAtomically(path, doc.dump(2) + "\n");
      return;
    }
    case CalibrationFileFormat::MiddleburyPar:
      if (!result.intrinsics.camera.distortion().isZero())
        throw InputError(path +
                         ": the Middlebury _par.txt format cannot hold lens distortion; calibrate without "
                         "distortion (--radial 0 --no-tangential) or write .json or .yml");
      writeMiddleburyPar(path, result.cameras, ".png");
      return;
    case CalibrationFileFormat::OpenCvYaml:
    case CalibrationFileFormat::OpenCvXml:
      writeOpenCvCalibration(path, openCvCalibration(result));
      return;
    case CalibrationFileFormat::Unknown:
      break;
  }
  throw InputError(path + ": unknown camera-set format; use .json, _par.txt, .yml/.yaml or .xml");
}

cv::Mat drawCalibrationOverlay(const CalibrationResult& result, int index) {
  if (index < 0 || index >= static_cast<int>(result.detections.size()))
    throw InputError("overlay: view index out of range");
  const BoardDetection& d = result.detections[index];
  if (d.path.empty()) throw InputError(d.name + ": no image file to draw on");
  cv::Mat image = readImage(d.path, cv::IMREAD_COLOR);
  const ViewCalibration& v = result.intrinsics.views[index];
  for (std::size_t k = 0; k < d.corners.size(); ++k) {
    const cv::Point2d c(d.corners[k].x(), d.corners[k].y());
    cv::circle(image, c, 4, cv::Scalar(0, 200, 0), 1, cv::LINE_AA);
    if (k < v.residuals.size()) {
      const cv::Point2d p = c + cv::Point2d(v.residuals[k].x(), v.residuals[k].y());
      cv::drawMarker(image, p, cv::Scalar(0, 0, 255), cv::MARKER_CROSS, 7, 1, cv::LINE_AA);
    }
  }
  if (!d.corners.empty())  // the first corner marks the numbering (board origin)
    cv::circle(image, cv::Point2d(d.corners[0].x(), d.corners[0].y()), 8, cv::Scalar(255, 0, 0), 2,
               cv::LINE_AA);
  const std::string label =
      d.found ? d.name + "  rms " + cv::format("%.3f px", v.rms_px) + (v.outlier ? "  OUTLIER" : "")
              : d.name + "  no board";
  cv::putText(image, label, cv::Point(10, 24), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 255), 2,
              cv::LINE_AA);
  return image;
}

std::vector<std::string> writeCalibrationOverlays(const std::string& dir, const CalibrationResult& result) {
  makeDirectories(dir);
  std::vector<std::string> paths;
  for (int i = 0; i < static_cast<int>(result.detections.size()); ++i) {
    if (result.detections[i].path.empty()) continue;
    const std::string path = (std::filesystem::path(dir) / (result.detections[i].name + ".png")).string();
    writeImage(path, drawCalibrationOverlay(result, i));
    paths.push_back(path);
  }
  return paths;
}

}  // namespace vdbscan
