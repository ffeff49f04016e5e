// The chessboard renderer's adaptive supersampling gives the same image as supersampling
// every pixel: the pixels it renders with one sample are exactly those whose samples would
// all have had the same grey level.
#include <gtest/gtest.h>

#include "vdbscan/synth/calibration_rig.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

TEST(ChessboardRenderer, AdaptiveSupersamplingChangesNothing) {
  // A 640x480 wide-angle camera with barrel distortion (curved edges), boards at the
  // turntable positions and tilted views of the test capture, scaled to this camera.
  TurntableCaptureSpec spec;
  Eigen::Matrix3d K;
  K << 350, 0, 321.3, 0, 349, 238.2, 0, 0, 1;
  Distortion d;
  d.k1 = -0.12;
  d.k2 = 0.09;
  spec.camera = Camera(K, Eigen::Isometry3d::Identity(), 640, 480, d);
  spec.tilted_views = 4;
  const BoardSpec board = simulatedBoard();
  const TurntableCapture capture = makeTurntableCapture(spec, board);
  for (int n : {2, 3}) {
    ChessboardRenderOptions full, adaptive;
    full.supersampling = adaptive.supersampling = n;
    full.adaptive = false;
    full.blur_sigma_px = adaptive.blur_sigma_px = 0.8;
    full.noise_sigma = adaptive.noise_sigma = 2;
    const ChessboardRenderer rf(board, capture.camera, full), ra(board, capture.camera, adaptive);
    for (int i : {0, 7, 24, 25, 27}) {
      const cv::Mat a = rf.render(capture.cam_from_board[i], 5 + i);
      const cv::Mat b = ra.render(capture.cam_from_board[i], 5 + i);
      cv::Mat diff;
      cv::absdiff(a, b, diff);
      double worst = 0;
      cv::minMaxLoc(diff, nullptr, &worst);
      // 0: the same samples are averaged; a float rounding of the average (n = 3) could move
      // a pixel by one grey level at most.
      EXPECT_LE(worst, n == 2 ? 0.0 : 1.0) << "view " << i << ", " << n << "x" << n;
      EXPECT_LT(cv::countNonZero(diff), 10) << "view " << i;
    }
  }
}

}  // namespace
}  // namespace vdbscan
