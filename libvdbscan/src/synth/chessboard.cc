#include "vdbscan/synth/chessboard.h"

#include <cmath>
#include <cstdint>
#include <limits>

#include "photo_internal.h"
#include "vdbscan/core/error.h"

namespace vdbscan {

BoardSpec simulatedBoard() {
  BoardSpec b;
  b.cols = 6;
  b.rows = 8;
  b.square = 30.0;
  return b;
}

ChessboardRenderOptions simulatedPhotoOptions() {
  ChessboardRenderOptions o;
  o.supersampling = 2;
  o.blur_sigma_px = 0.8;
  o.noise_sigma = 2.0;
  return o;
}

void ChessboardRenderOptions::validate() const {
  if (supersampling < 1 || supersampling > 16)
    throw InputError("ChessboardRenderOptions.supersampling must be in 1..16");
  for (double v : {black, white, background})
    if (!(v >= 0 && v <= 255)) throw InputError("ChessboardRenderOptions grey levels must be in 0..255");
  if (!(blur_sigma_px >= 0)) throw InputError("ChessboardRenderOptions.blur_sigma_px must be >= 0");
  if (!(noise_sigma >= 0)) throw InputError("ChessboardRenderOptions.noise_sigma must be >= 0");
  if (!(border_squares >= 0)) throw InputError("ChessboardRenderOptions.border_squares must be >= 0");
}

ChessboardRenderer::ChessboardRenderer(const BoardSpec& board, const Camera& camera,
                                       const ChessboardRenderOptions& options)
    : board_(board), options_(options), width_(camera.width()), height_(camera.height()) {
  board_.validate();
  options_.validate();
  if (width_ <= 0 || height_ <= 0) throw InputError("ChessboardRenderer: camera has no image size");
  // Nodes at pixel points -0.5 + g * step, covering the whole image [-0.5, size - 0.5].
  grid_w_ = (width_ + kGridStep - 1) / kGridStep + 1;
  grid_h_ = (height_ + kGridStep - 1) / kGridStep + 1;
  grid_.resize(static_cast<std::size_t>(grid_w_) * grid_h_);
  parallelFor(0, grid_h_, options_.parallelism, {}, [&](std::int64_t gy) {
    const double py = -0.5 + static_cast<double>(gy) * kGridStep;
    for (int gx = 0; gx < grid_w_; ++gx) {
      const Eigen::Vector3d d = camera.pixelToCameraDirection(Eigen::Vector2d(-0.5 + gx * kGridStep, py));
      grid_[static_cast<std::size_t>(gy) * grid_w_ + gx] = Eigen::Vector2d(d.x() / d.z(), d.y() / d.z());
    }
  });
}

Eigen::Vector2d ChessboardRenderer::ray(double px, double py) const {
  const double u = (px + 0.5) / kGridStep, v = (py + 0.5) / kGridStep;
  const int gx = std::min(static_cast<int>(u), grid_w_ - 2), gy = std::min(static_cast<int>(v), grid_h_ - 2);
  const double fx = u - gx, fy = v - gy;
  const Eigen::Vector2d* row0 = &grid_[static_cast<std::size_t>(gy) * grid_w_ + gx];
  const Eigen::Vector2d* row1 = row0 + grid_w_;
  return (1 - fy) * ((1 - fx) * row0[0] + fx * row0[1]) + fy * ((1 - fx) * row1[0] + fx * row1[1]);
}

cv::Mat ChessboardRenderer::render(const Eigen::Isometry3d& cam_from_board, std::uint32_t seed) const {
  const int n = options_.supersampling;
  const Eigen::Matrix3d R = cam_from_board.linear();
  const Eigen::Vector3d t = cam_from_board.translation();
  const Eigen::Vector3d normal = R.col(2);
  const double plane = normal.dot(t);
  const double s = board_.square;
  // Squares span [-s, cols s] x [-s, rows s] from corner (0,0); the border adds border_squares.
  const double m = options_.border_squares * s;
  const double x0 = -s - m, x1 = board_.cols * s + m;
  const double y0 = -s - m, y1 = board_.rows * s + m;
  const double sx_max = board_.cols * s, sy_max = board_.rows * s;
  // Region of a board point: the cell (a, b) of the square grid inside the printed outline
  // (squares and margin; every cell clipped to the outline is convex), else one of four
  // convex background pieces (left of, right of, above, below the outline), or no hit.
  constexpr std::int64_t kNoHit = std::numeric_limits<std::int64_t>::min();
  auto region = [&](const Eigen::Vector2d& r) -> std::int64_t {
    const Eigen::Vector3d d(r.x(), r.y(), 1.0);
    const double denom = normal.dot(d);
    if (!(std::abs(denom) > 1e-12)) return kNoHit;
    const double lambda = plane / denom;
    if (!(lambda > 0)) return kNoHit;
    const Eigen::Vector3d p = R.transpose() * (lambda * d - t);
    if (p.x() < x0) return -1;
    if (p.x() >= x1) return -2;
    if (p.y() < y0) return -3;
    if (p.y() >= y1) return -4;
    const std::int64_t a = static_cast<std::int64_t>(std::floor(p.x() / s)) + 1;
    const std::int64_t b = static_cast<std::int64_t>(std::floor(p.y() / s)) + 1;
    return (a + (1 << 20)) * (std::int64_t(1) << 32) + (b + (1 << 20));
  };
  // The grey level of a board point, as one sample.
  auto sample = [&](const Eigen::Vector2d& r) {
    const Eigen::Vector3d d(r.x(), r.y(), 1.0);
    const double denom = normal.dot(d);
    double value = options_.background;
    if (std::abs(denom) > 1e-12) {
      const double lambda = plane / denom;
      if (lambda > 0) {
        const Eigen::Vector3d p = R.transpose() * (lambda * d - t);
        if (p.x() >= x0 && p.x() < x1 && p.y() >= y0 && p.y() < y1) {
          value = options_.white;
          if (p.x() >= -s && p.x() < sx_max && p.y() >= -s && p.y() < sy_max) {
            const long a = static_cast<long>(std::floor(p.x() / s)) + 1;
            const long b = static_cast<long>(std::floor(p.y() / s)) + 1;
            if ((a + b) % 2 == 0) value = options_.black;
          }
        }
      }
    }
    return value;
  };
  // Adaptive supersampling: the rays of a pixel's samples are convex combinations of the rays
  // of its four corners (the ray field is bilinear within a grid cell, and a pixel never
  // straddles two cells), so their board points lie in the convex hull of the corners' board
  // points. When all four corners are in the same convex region, every sample has that
  // region's grey level and one sample gives the pixel's value exactly.
  const bool adaptive = options_.adaptive && n > 1;
  std::vector<std::int64_t> corner_region;
  const std::size_t stride = static_cast<std::size_t>(width_) + 1;
  if (adaptive) {
    corner_region.resize(stride * (height_ + 1));
    parallelFor(0, height_ + 1, options_.parallelism, {}, [&](std::int64_t y) {
      for (int x = 0; x <= width_; ++x) corner_region[y * stride + x] = region(ray(x - 0.5, y - 0.5));
    });
  }
  cv::Mat image(height_, width_, CV_32FC1);
  parallelFor(0, height_, options_.parallelism, {}, [&](std::int64_t yy) {
    const int y = static_cast<int>(yy);
    float* out = image.ptr<float>(y);
    for (int x = 0; x < width_; ++x) {
      if (adaptive) {
        const std::int64_t c = corner_region[y * stride + x];
        if (c != kNoHit && c == corner_region[y * stride + x + 1] &&
            c == corner_region[(y + 1) * stride + x] && c == corner_region[(y + 1) * stride + x + 1]) {
          out[x] = static_cast<float>(sample(ray(x, y)));
          continue;
        }
      }
      double sum = 0;
      for (int q = 0; q < n * n; ++q)
        sum += sample(ray(x + (q % n + 0.5) / n - 0.5, y + (q / n + 0.5) / n - 0.5));
      out[x] = static_cast<float>(sum / (n * n));
    }
  });
  return photo_internal::photograph(image, options_.blur_sigma_px, options_.noise_sigma, seed);
}

cv::Mat renderChessboard(const BoardSpec& board, const Camera& camera,
                         const ChessboardRenderOptions& options) {
  return ChessboardRenderer(board, camera, options).render(camera.camFromWorld());
}

}  // namespace vdbscan
