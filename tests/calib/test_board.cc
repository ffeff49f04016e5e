// Chessboards (calib/board.h): the board type and its corner order, the one corner projector,
// detection on a rendered board against the exact projections, on OpenCV's sample images
// serially and in parallel, and bad input.
#include <gtest/gtest.h>

#include <cstdio>

#include "calib/opencv_samples.h"
#include "support/test_support.h"
#include "vdbscan/calib/board.h"
#include "vdbscan/core/error.h"
#include "vdbscan/synth/calibration_rig.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

TEST(Board, SpecParseCornersAndFlip) {
  const BoardSpec b = BoardSpec::parse("9x6", 25);
  EXPECT_EQ(b.cols, 9);
  EXPECT_EQ(b.rows, 6);
  EXPECT_EQ(b.cornerCount(), 54);
  const auto pts = b.objectPoints();
  ASSERT_EQ(pts.size(), 54u);
  EXPECT_EQ(pts[1], Eigen::Vector3d(25, 0, 0));  // column fastest
  EXPECT_EQ(pts[9], Eigen::Vector3d(0, 25, 0));
  EXPECT_FALSE(b.symmetric());
  EXPECT_TRUE(simulatedBoard().symmetric());  // 7 x 9 squares
  // The flip maps corner k onto corner N-1-k.
  const Eigen::Matrix4d f = b.flip();
  for (std::size_t k = 0; k < pts.size(); ++k)
    EXPECT_LT(((f * pts[k].homogeneous()).head<3>() - pts[pts.size() - 1 - k]).norm(), 1e-12) << k;
  EXPECT_THROW(BoardSpec::parse("9by6", 25), InputError);
  EXPECT_THROW(BoardSpec::parse("6x6", 25), InputError);
  EXPECT_THROW(BoardSpec::parse("9x6", 0), InputError);
  EXPECT_EQ(parseEnum<DetectorKind>("sb"), DetectorKind::SectorBased);
  EXPECT_EQ(toString(DetectorKind::Classic), "classic");
  EXPECT_THROW(parseEnum<DetectorKind>("fast"), InputError);
}

TEST(Board, ProjectionIsTheCameraModelAtThePose) {
  const Camera camera = StereoRigSpec::defaultLeft();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(-60, -90, 800);
  const BoardSpec b = simulatedBoard();
  const auto px = projectBoard(b, camera, pose);
  ASSERT_EQ(px.size(), 48u);
  Camera posed = camera;
  posed.setCamFromWorld(pose);
  const auto pts = b.objectPoints();
  for (std::size_t k = 0; k < px.size(); ++k) EXPECT_EQ(px[k], posed.project(pts[k])) << k;
}

TEST(Board, DetectedCornersOfARenderAreTheProjections) {
  const BoardSpec b = simulatedBoard();
  const StereoRig rig = makeStereoRig(StereoRigSpec{}, b);
  const StereoImages images = renderStereoRig(rig, b, simulatedPhotoOptions());
  DetectionOptions o;
  o.subpix_half_window = 7;
  const BoardDetection d = detectBoard(images.left[0], b, o);
  ASSERT_TRUE(d.found) << d.failure;
  EXPECT_EQ(d.image_size, cv::Size(rig.left.width(), rig.left.height()));
  auto truth = projectBoard(b, rig.left, rig.left_from_board[0]);
  Eigen::Isometry3d flip;
  flip.matrix() = b.flip();
  const auto flipped = projectBoard(b, rig.left, rig.left_from_board[0] * flip);
  if ((flipped[0] - d.corners[0]).norm() < (truth[0] - d.corners[0]).norm()) truth = flipped;
  double ss = 0;
  for (std::size_t k = 0; k < truth.size(); ++k) ss += (truth[k] - d.corners[k]).squaredNorm();
  EXPECT_LT(std::sqrt(ss / truth.size()), 0.2);
  BoardDetection reversed = d;
  reverseCornerOrder(reversed);
  EXPECT_EQ(reversed.corners.front(), d.corners.back());
  // Nothing to find in a blank image; grey conversion of colour images; bad images refused.
  EXPECT_FALSE(detectBoard(cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90)), b, o).found);
  EXPECT_NE(test::inputErrorOf([&] { detectBoard(cv::Mat(), b, o); }).find("empty image"), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { detectBoard(cv::Mat(8, 8, CV_32F), b, o); }).find("8-bit"),
            std::string::npos);
  o.subpix_half_window = 0;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("subpix_half_window"), std::string::npos);
}

TEST(BoardRealData, SerialAndParallelDetectionAgree) {
  VDBSCAN_REQUIRE_DATA(dir, "opencv-chessboard");
  const BoardSpec board = BoardSpec::parse("9x6", 25);
  DetectionOptions one, two;
  one.parallelism = Parallelism{1};
  two.parallelism = Parallelism{2};
  const auto serial = detectBoards(test::opencvLeftImages(dir, 6), board, one);
  const auto parallel = detectBoards(test::opencvLeftImages(dir, 6), board, two);
  ASSERT_EQ(serial.size(), parallel.size());
  for (std::size_t i = 0; i < serial.size(); ++i) {
    EXPECT_EQ(serial[i].name, parallel[i].name);
    EXPECT_EQ(serial[i].corners, parallel[i].corners);  // bit for bit
  }
}

}  // namespace
}  // namespace vdbscan
