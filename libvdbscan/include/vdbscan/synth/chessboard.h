// Simulated photographs of a planar calibration chessboard, for testing camera calibration
// against an exact answer.
//
// Board frame (millimetres or any unit, the same as `square_size`): the board lies in the
// plane z = 0; inner corner (i, j) (column i, row j, 0-based) is at (i * square, j * square, 0),
// so the inner corners are exactly calib::BoardSpec::objectPoints() of a board with
// squares_x - 1 by squares_y - 1 inner corners. The square that touches corner (0, 0) from
// the -x/-y side is black; colours alternate. A white margin surrounds the squares (the
// classic detector needs it); outside it is a uniform background.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vdbscan/core/parallel.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// The printed board.
struct ChessboardSpec {
  int squares_x = 7;          ///< squares along board x (inner corners: squares_x - 1), >= 3
  int squares_y = 9;          ///< squares along board y, >= 3
  double square_size = 30.0;  ///< edge of a square, board units (mm), > 0
  double margin = 1.0;        ///< width of the white border around the squares, in squares, >= 0
  void validate() const;      ///< InputError naming the bad field
  /// Inner corners in the board frame, row by row (x fastest), as OpenCV orders them.
  std::vector<Eigen::Vector3d> innerCorners() const;
};

struct ChessboardRenderOptions {
  /// Samples per pixel along each axis, averaged (anti-aliasing), 1..16.
  int supersampling = 4;
  /// Grey levels (0..255) of the black and white squares and of the background.
  double black = 30, white = 225, background = 110;
  /// Gaussian blur applied after sampling (optics), standard deviation in pixels; 0 = none.
  double blur_sigma_px = 0.0;
  /// Additive Gaussian noise on the grey levels, standard deviation in grey levels; 0 = none.
  double noise_sigma = 0.0;
  /// Seed of the noise (deterministic for a given seed).
  std::uint32_t seed = 1;
  /// Supersample only the pixels that may straddle an edge (those whose four corners do not
  /// all fall in one square, the margin's one cell or one side of the background); the others
  /// get their single value directly. The image is the same as with every pixel supersampled
  /// (see ChessboardRenderer::render) and several times faster to make.
  bool adaptive = true;
  void validate() const;  ///< InputError naming the bad field
};

/// Renders many views of one board through one lens. Undistortion (Camera::pixelToCameraDirection,
/// a Newton iteration) is the expensive part, so it is done once at construction on a grid of
/// every 4th pixel and interpolated bilinearly per sample: the distortion field is smooth, so
/// the error is second order in the grid step (on the 1280x960, k1 = -0.12 lens of the tests the
/// detected corners of the renders are within 0.1 px RMS of the exact projections, detector
/// error included). Each render is then a ray-plane intersection per sample. Rows are rendered in parallel; the
/// image does not depend on the thread count.
class ChessboardRenderer {
 public:
  /// `camera` gives K, distortion and image size (its pose is ignored).
  ChessboardRenderer(const ChessboardSpec& board, const Camera& camera,
                     const ChessboardRenderOptions& options = {}, Parallelism parallelism = {});

  /// 8-bit grey image (CV_8UC1) of the board at `cam_from_board` (board units). `seed`
  /// overrides options.seed for the noise so that views get independent noise.
  cv::Mat render(const Eigen::Isometry3d& cam_from_board, std::uint32_t seed) const;
  cv::Mat render(const Eigen::Isometry3d& cam_from_board) const { return render(cam_from_board, options_.seed); }

 private:
  ChessboardSpec board_;
  ChessboardRenderOptions options_;
  Parallelism parallelism_;
  int width_ = 0, height_ = 0;
  static constexpr int kGridStep = 4;  ///< pixels between exactly undistorted grid nodes
  int grid_w_ = 0, grid_h_ = 0;
  std::vector<Eigen::Vector2d> grid_;  ///< normalised (x/z, y/z) at the grid nodes, row-major
  Eigen::Vector2d ray(double px, double py) const;  ///< interpolated normalised ray at a pixel point
};

/// One view: `camera.camFromWorld()` is taken as cam_from_board.
cv::Mat renderChessboard(const ChessboardSpec& board, const Camera& camera,
                         const ChessboardRenderOptions& options = {}, Parallelism parallelism = {});

}  // namespace vdbscan
