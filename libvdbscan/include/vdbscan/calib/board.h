// Chessboard calibration targets and their detection in images.
//
// Board frame (units of `square`, millimetres by convention): the board is the plane z = 0;
// inner corner (i, j) (column i along the COLS direction, row j, 0-based) is at
// (i * square, j * square, 0). Detected corners are returned in the same order (row by row,
// column fastest), in pixels with the Camera convention ((0,0) is the centre of the top-left
// pixel, as OpenCV).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// A planar chessboard given by its inner corners.
struct BoardSpec {
  int cols = 9;         ///< inner corners along board x (squares: cols + 1), >= 2
  int rows = 6;         ///< inner corners along board y (squares: rows + 1), >= 2
  double square = 1.0;  ///< edge of one square, board units (mm), > 0

  /// Parses "COLSxROWS" ("9x6"); InputError on anything else.
  static BoardSpec parse(const std::string& text, double square);
  /// InputError naming the bad field. cols == rows is refused: a square grid has a 90 degree
  /// symmetry the corner order cannot resolve.
  void validate() const;
  int cornerCount() const { return cols * rows; }
  /// Inner corners in the board frame, in detection order.
  std::vector<Eigen::Vector3d> objectPoints() const;
  /// True when the board looks the same turned through 180 degrees, squares' colours included
  /// (an odd number of squares both ways, e.g. 7x9 squares = 6x8 inner corners).
  bool symmetric() const { return (cols + rows) % 2 == 0; }
  /// The pose change of the 180-degree corner-order reversal: corner k of a reversed
  /// detection is corner N-1-k, i.e. the board point p becomes flip * p (a half turn about
  /// the board normal through the board's centre). cam_from_board * flip() is the pose that
  /// goes with the reversed order.
  Eigen::Matrix4d flip() const;
};

enum class DetectorKind {
  Classic,      ///< cv::findChessboardCorners (adaptive threshold, quads) + cv::cornerSubPix
  SectorBased,  ///< cv::findChessboardCornersSB (Duda and Frese 2018), sub-pixel by design
};

/// Names "classic" and "sb" (toString, parseEnum: core/enum_names.h).
template <>
struct EnumNames<DetectorKind> {
  static constexpr const char* what = "detector";
  static constexpr std::pair<DetectorKind, const char*> table[] = {{DetectorKind::Classic, "classic"},
                                                                   {DetectorKind::SectorBased, "sb"}};
};

struct DetectionOptions {
  DetectorKind detector = DetectorKind::Classic;
  /// cornerSubPix half window, pixels (the search window is 2 h + 1 wide); classic only. The
  /// default is OpenCV's calibration sample's (11, a 23 px window), which reproduces the
  /// published results on its images (RMS 0.409 px on the left set); on those 640x480 images
  /// a window of 5 gives better corners (0.195 px) because the large one reaches neighbouring
  /// corners in the strongly foreshortened views.
  int subpix_half_window = 11;
  /// cornerSubPix stopping rule: at most this many iterations or a step below `subpix_epsilon`
  /// pixels (OpenCV's sample: 30 and 0.0001).
  int subpix_max_iterations = 30;
  double subpix_epsilon = 1e-4;
  /// Pass CALIB_CB_FAST_CHECK to the classic detector: faster on images without a board.
  bool fast_check = false;
  /// Threads of detectBoards (one image per task); the detections do not depend on it.
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the bad field
};

/// The outcome of detecting a board in one image.
struct BoardDetection {
  std::string name;     ///< base name of the image without extension ("left01")
  std::string path;     ///< file it came from ("" when detected from memory)
  cv::Size image_size;  ///< pixels
  bool found = false;
  /// Corners in pixels, BoardSpec order; empty when not found.
  std::vector<Eigen::Vector2d> corners;
  std::string failure;  ///< why not found (for the report); "" when found
};

/// Detects `board` in an 8-bit grey or colour image. The whole board should be in the image:
/// OpenCV 4.6's classic detector can take minutes on a board cut by the image border.
BoardDetection detectBoard(const cv::Mat& image, const BoardSpec& board,
                           const DetectionOptions& options = {});

/// Reads every image (grey) and detects the board in each, in parallel over images
/// (options.parallelism); the result is in input order and does not depend on the thread
/// count. Throws IoError/InputError for an unreadable file, InputError when the images do not
/// all have the same size (naming the first two that differ), Cancelled through `progress`.
std::vector<BoardDetection> detectBoards(const std::vector<std::string>& image_paths, const BoardSpec& board,
                                         const DetectionOptions& options = {}, Progress* progress = nullptr);

/// The board's inner corners projected with `camera` (its intrinsics and distortion; its pose
/// is ignored) at `cam_from_board`, pixels, in BoardSpec::objectPoints() order.
std::vector<Eigen::Vector2d> projectBoard(const BoardSpec& board, const Camera& camera,
                                          const Eigen::Isometry3d& cam_from_board);

/// Reverses the corner order of a detection (see BoardSpec::flip()).
void reverseCornerOrder(BoardDetection& detection);

}  // namespace vdbscan
