#include "vdbscan/calib/board.h"

#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {

BoardSpec BoardSpec::parse(const std::string& text, double square) {
  BoardSpec b;
  b.square = square;
  const auto x = text.find_first_of("xX");
  bool ok = x != std::string::npos && x > 0 && x + 1 < text.size();
  if (ok) {
    try {
      std::size_t used1 = 0, used2 = 0;
      b.cols = std::stoi(text.substr(0, x), &used1);
      b.rows = std::stoi(text.substr(x + 1), &used2);
      ok = used1 == x && used2 == text.size() - x - 1;
    } catch (const std::exception&) {
      ok = false;
    }
  }
  if (!ok) throw InputError("board '" + text + "': expected COLSxROWS inner corners, e.g. 9x6");
  b.validate();
  return b;
}

void BoardSpec::validate() const {
  if (cols < 2 || rows < 2)
    throw InputError("board " + std::to_string(cols) + "x" + std::to_string(rows) +
                     ": needs at least 2x2 inner corners");
  if (cols == rows)
    throw InputError("board " + std::to_string(cols) + "x" + std::to_string(rows) +
                     ": square grids are ambiguous (90 degree symmetry); use a board with COLS != ROWS");
  if (!(square > 0) || !std::isfinite(square)) throw InputError("board square size must be > 0");
}

std::vector<Eigen::Vector3d> BoardSpec::objectPoints() const {
  std::vector<Eigen::Vector3d> points;
  points.reserve(cornerCount());
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < cols; ++i) points.emplace_back(i * square, j * square, 0.0);
  return points;
}

Eigen::Matrix4d BoardSpec::flip() const {
  // (x, y, z) -> (W - x, H - y, z): a rotation by pi about z through (W/2, H/2).
  Eigen::Matrix4d f = Eigen::Matrix4d::Identity();
  f(0, 0) = -1;
  f(1, 1) = -1;
  f(0, 3) = (cols - 1) * square;
  f(1, 3) = (rows - 1) * square;
  return f;
}

void DetectionOptions::validate() const {
  if (subpix_half_window < 1) throw InputError("DetectionOptions.subpix_half_window must be >= 1");
  if (subpix_max_iterations < 1) throw InputError("DetectionOptions.subpix_max_iterations must be >= 1");
  if (!(subpix_epsilon > 0)) throw InputError("DetectionOptions.subpix_epsilon must be > 0");
}

BoardDetection detectBoard(const cv::Mat& image, const BoardSpec& board, const DetectionOptions& options) {
  board.validate();
  options.validate();
  const cv::Mat grey = greyImage8(image, "detectBoard");

  BoardDetection d;
  d.image_size = grey.size();
  const cv::Size pattern(board.cols, board.rows);
  std::vector<cv::Point2f> corners;
  bool found = false;
  // OpenCV asserts (an exception naming its own source line) on images too small for the
  // board or the refinement window: say so about this image instead (issue #23 row 11).
  if (grey.cols < 2 * (board.cols + 1) || grey.rows < 2 * (board.rows + 1)) {
    d.failure = "the image (" + std::to_string(grey.cols) + "x" + std::to_string(grey.rows) +
                " px) is too small for a " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                " board";
    return d;
  }
  if (options.detector == DetectorKind::Classic &&
      (2 * options.subpix_half_window + 5 >= grey.cols || 2 * options.subpix_half_window + 5 >= grey.rows)) {
    throw InputError("subpix_half_window " + std::to_string(options.subpix_half_window) +
                     " (--subpix-window): the refinement window does not fit a " + std::to_string(grey.cols) +
                     "x" + std::to_string(grey.rows) + " image (2 x window + 5 must be below both sides)");
  }
  if (options.detector == DetectorKind::Classic) {
    int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
    if (options.fast_check) flags |= cv::CALIB_CB_FAST_CHECK;
    found = cv::findChessboardCorners(grey, pattern, corners, flags);
    if (found) {
      const int h = options.subpix_half_window;
      cv::cornerSubPix(grey, corners, cv::Size(h, h), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT,
                                        options.subpix_max_iterations, options.subpix_epsilon));
    }
  } else {
    found = cv::findChessboardCornersSB(grey, pattern, corners,
                                        cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_ACCURACY);
  }
  if (found && static_cast<int>(corners.size()) == board.cornerCount()) {
    d.found = true;
    d.corners.reserve(corners.size());
    for (const auto& c : corners) d.corners.emplace_back(c.x, c.y);
  } else {
    d.failure = "no " + std::to_string(board.cols) + "x" + std::to_string(board.rows) + " board found (" +
                toString(options.detector) + " detector)";
  }
  return d;
}

std::vector<BoardDetection> detectBoards(const std::vector<std::string>& image_paths, const BoardSpec& board,
                                         const DetectionOptions& options, Progress* progress) {
  board.validate();
  options.validate();
  const int n = static_cast<int>(image_paths.size());
  // Sizes first, from the headers, so that a mismatch is reported before any slow work.
  std::vector<cv::Size> sizes(n);
  for (int i = 0; i < n; ++i) {
    sizes[i] = readImageSize(image_paths[i]);
    if (sizes[i] != sizes[0]) {
      std::ostringstream msg;
      msg << image_paths[i] << ": image is " << sizes[i].width << "x" << sizes[i].height << " but "
          << image_paths[0] << " is " << sizes[0].width << "x" << sizes[0].height
          << "; all calibration images must come from one camera at one resolution";
      throw InputError(msg.str());
    }
  }
  std::vector<BoardDetection> out(n);
  ProgressStage stage(progress, "detecting");
  parallelFor(0, n, options.parallelism, {progress}, [&](std::int64_t i) {
    const cv::Mat grey = readImage(image_paths[i], cv::IMREAD_GRAYSCALE);
    out[i] = detectBoard(grey, board, options);
    out[i].path = image_paths[i];
    out[i].name = std::filesystem::path(image_paths[i]).stem().string();
  });
  return out;
}

std::vector<Eigen::Vector2d> projectBoard(const BoardSpec& board, const Camera& camera,
                                          const Eigen::Isometry3d& cam_from_board) {
  Camera c = camera;
  c.setCamFromWorld(cam_from_board);
  std::vector<Eigen::Vector2d> out;
  for (const auto& X : board.objectPoints()) out.push_back(c.project(X));
  return out;
}

void reverseCornerOrder(BoardDetection& detection) {
  std::reverse(detection.corners.begin(), detection.corners.end());
}

}  // namespace vdbscan
