// Zhang calibration against OpenCV's published result on its own sample images, and against a
// simulated camera (exact ground truth).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>

#include "calib/opencv_samples.h"
#include "support/test_support.h"
#include "vdbscan/calib/zhang.h"
#include "vdbscan/core/error.h"

namespace vdbscan {
namespace {

// OpenCV's stored result (left_intrinsics.yml): fx = fy = 535.92 px; Debian 12's OpenCV 4.6
// reproduces RMS 0.409 px with the classic detector; view left02 is the outlier (~1.2 px).
TEST(ZhangRealData, OpenCvLeftImagesClassic) {
  VDBSCAN_REQUIRE_DATA(dir, "opencv-chessboard");
  const BoardSpec board = BoardSpec::parse("9x6", 25.0);
  const auto detections = detectBoards(test::opencvLeftImages(dir), board);
  ASSERT_EQ(detections.size(), 13u);
  for (const auto& d : detections) EXPECT_TRUE(d.found) << d.name;
  const IntrinsicsResult r = calibrateIntrinsics(detections, board);
  std::printf("rms %.4f (opencv %.4f) fx %.3f fy %.3f cx %.3f cy %.3f sigma fx %.3f cx %.3f\n", r.rms_px,
              r.opencv_rms_px, r.camera.fx(), r.camera.fy(), r.camera.cx(), r.camera.cy(), r.sigma[0],
              r.sigma[2]);
  for (const auto& v : r.views)
    std::printf("  %s %.3f %s\n", v.name.c_str(), v.rms_px, v.outlier ? "OUTLIER" : "");
  // docs/calibration.md's worked example prints RMS 0.409, fx 536.07, fy 536.02 (margins: the
  // rounding of the printed values).
  EXPECT_NEAR(r.rms_px, 0.409, 0.0015);
  EXPECT_NEAR(r.camera.fx(), 536.07, 0.01);
  EXPECT_NEAR(r.camera.fy(), 536.02, 0.01);
  // The peer in the same run: OpenCV's calibrateCamera on the same detections reaches the same
  // RMS (0.4088 both, measured); ours may be better, never worse by more than 0.001 px.
  EXPECT_LE(r.rms_px, r.opencv_rms_px + 1e-3);
  EXPECT_NEAR(r.opencv_rms_px, 0.409, 0.0015);
  EXPECT_NEAR(r.camera.fx(), 535.92, 0.005 * 535.92);
  EXPECT_NEAR(r.camera.fy(), 535.92, 0.005 * 535.92);
  ASSERT_EQ(r.outlier_views, std::vector<std::string>{"left02"});
  EXPECT_TRUE(r.covariance_ok);
}

}  // namespace
}  // namespace vdbscan
