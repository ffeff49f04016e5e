// Simulated photographs of a planar calibration chessboard, for testing camera calibration
// against an exact answer.
//
// The board is calib/board.h's BoardSpec (board frame, units of `square`): the board lies in
// the plane z = 0 and inner corner (i, j) is at (i * square, j * square, 0), so a board of
// cols x rows inner corners has (cols + 1) x (rows + 1) squares. The square that touches
// corner (0, 0) from the -x/-y side is black; colours alternate. A white border surrounds the
// squares (the classic detector needs it); outside it is a uniform background.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "vdbscan/calib/board.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// The board of the simulated captures (tests, benchmarks): 7 x 9 squares of 30 mm, i.e. 6 x 8
/// inner corners.
BoardSpec simulatedBoard();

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
  /// Width of the white border around the squares, in squares, >= 0.
  double border_squares = 1.0;
  /// Threads for the undistortion grid and the rows of a render; the image does not depend on it.
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the bad field
};

/// The render options of the simulated photographs of the tests and benchmarks: 2 x 2
/// supersampling, 0.8 px of optical blur, noise of 2 grey levels (the classic detector finds
/// the corners of such renders within about 0.1 px of their exact projections).
ChessboardRenderOptions simulatedPhotoOptions();

/// Renders many views of one board through one lens. Undistortion (Camera::pixelToCameraDirection,
/// a Newton iteration) is the expensive part, so it is done once at construction on a grid of
/// every 4th pixel and interpolated bilinearly per sample: the distortion field is smooth, so
/// the error is second order in the grid step (on the 1280x960, k1 = -0.12 lens of the tests the
/// detected corners of the renders are within 0.1 px RMS of the exact projections, detector
/// error included). Each render is then a ray-plane intersection per sample. Rows are rendered in parallel;
/// the image does not depend on the thread count.
class ChessboardRenderer {
 public:
  /// `camera` gives K, distortion and image size (its pose is ignored).
  ChessboardRenderer(const BoardSpec& board, const Camera& camera,
                     const ChessboardRenderOptions& options = {});

  /// 8-bit grey image (CV_8UC1) of the board at `cam_from_board` (board units). `seed`
  /// overrides options.seed for the noise so that views get independent noise.
  cv::Mat render(const Eigen::Isometry3d& cam_from_board, std::uint32_t seed) const;
  cv::Mat render(const Eigen::Isometry3d& cam_from_board) const {
    return render(cam_from_board, options_.seed);
  }

 private:
  BoardSpec board_;
  ChessboardRenderOptions options_;
  int width_ = 0, height_ = 0;
  static constexpr int kGridStep = 4;  ///< pixels between exactly undistorted grid nodes
  int grid_w_ = 0, grid_h_ = 0;
  std::vector<Eigen::Vector2d> grid_;               ///< normalised (x/z, y/z) at the grid nodes, row-major
  Eigen::Vector2d ray(double px, double py) const;  ///< interpolated normalised ray at a pixel point
};

/// One view: `camera.camFromWorld()` is taken as cam_from_board.
cv::Mat renderChessboard(const BoardSpec& board, const Camera& camera,
                         const ChessboardRenderOptions& options = {});

}  // namespace vdbscan
