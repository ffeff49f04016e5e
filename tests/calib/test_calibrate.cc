// The pipeline's error handling and outputs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "calib/opencv_samples.h"
#include "support/test_support.h"
#include "vdbscan/calib/board.h"
#include "vdbscan/calib/calibrate.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

template <typename F>
std::string inputErrorMessage(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

/// `n` rendered photographs of the simulated board (6 x 8 inner corners) about 0.9 m in front
/// of a 320x240 camera, each turned a little, as PNG files in a fresh folder: the error paths
/// need no real data (and small images, since a search that finds no board takes seconds each).
std::vector<std::string> renderedBoardImages(int n) {
  const std::string dir = test::tempDir("calib-rendered");
  Eigen::Matrix3d K;
  K << 350, 0, 160, 0, 350, 120, 0, 0, 1;
  const Camera camera(K, Eigen::Isometry3d::Identity(), 320, 240);
  const ChessboardRenderer renderer(simulatedBoard(), camera, simulatedPhotoOptions());
  std::vector<std::string> paths;
  for (int i = 0; i < n; ++i) {
    Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
    cam_from_board.linear() =
        Eigen::AngleAxisd(0.15 * (i - 1), Eigen::Vector3d(1, 1, 0).normalized()).matrix();
    cam_from_board.translation() = Eigen::Vector3d(-90, -120, 900);
    paths.push_back(dir + "/view" + std::to_string(i) + ".png");
    writeImage(paths.back(), renderer.render(cam_from_board, 10 + i));
  }
  return paths;
}

TEST(CalibrateErrors, TooFewViews) {
  const BoardSpec board = simulatedBoard();
  const std::vector<std::string> images = renderedBoardImages(2);
  ASSERT_TRUE(detectBoard(readImage(images[0], cv::IMREAD_GRAYSCALE), board).found)
      << "the render must show the board";
  const std::string msg = inputErrorMessage([&] { calibrateImages(images, board); });
  EXPECT_NE(msg.find("only 2 of 2 views"), std::string::npos) << msg;
  EXPECT_NE(msg.find("at least 3"), std::string::npos) << msg;
}

TEST(CalibrateErrors, BoardThatNeverDetects) {
  const std::string msg =
      inputErrorMessage([&] { calibrateImages(renderedBoardImages(3), BoardSpec::parse("8x5", 25)); });
  EXPECT_NE(msg.find("only 0 of 3 views show the 8x5 board"), std::string::npos) << msg;
  EXPECT_NE(msg.find("view0"), std::string::npos) << msg;  // the failed views are named
}

TEST(CalibrateErrors, ImagesOfDifferentSizes) {
  const std::string dir = test::tempDir("calib-sizes");
  writeImage(dir + "/a.png", cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  writeImage(dir + "/b.png", cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  writeImage(dir + "/c.png", cv::Mat(600, 800, CV_8UC1, cv::Scalar(128)));
  const std::string msg = inputErrorMessage([&] {
    calibrateImages({dir + "/a.png", dir + "/b.png", dir + "/c.png"}, BoardSpec::parse("9x6", 25));
  });
  EXPECT_NE(msg.find("c.png: image is 800x600 but"), std::string::npos) << msg;
}

TEST(CalibrateErrors, BadOptions) {
  CalibrationOptions o;
  o.mode = CalibrationMode::ExtrinsicsOnly;
  EXPECT_THROW(o.validate(), InputError);  // no intrinsics
}

// Outputs, outlier exclusion, extrinsics-only and sector-based detection on the real images.
TEST(CalibrateRealData, OutputsAndModes) {
  VDBSCAN_REQUIRE_DATA(dir, "opencv-chessboard");
  const BoardSpec board = BoardSpec::parse("9x6", 25);
  CalibrationOptions opt;
  opt.intrinsics.exclude_outliers = true;
  const CalibrationResult r = calibrateImages(test::opencvLeftImages(dir, 13), board, opt);
  EXPECT_TRUE(r.intrinsics.refit);
  EXPECT_EQ(r.intrinsics.used_views, 12);
  // docs/calibration.md's worked example: RMS 0.234 px and fx 534.13 on the 12 views without
  // left02 (Debian 12's OpenCV 4.6; the margins allow a rounding of the printed values).
  EXPECT_NEAR(r.intrinsics.rms_px, 0.234, 0.0015);
  EXPECT_NEAR(r.intrinsics.camera.fx(), 534.13, 0.01);
  EXPECT_EQ(r.cameras.size(), 13u);  // left02 still gets its pose
  const std::string out = test::tempDir("calib-out");
  writeCalibration(out + "/cameras.json", r);
  const CameraSet back = readCamerasJson(out + "/cameras.json");
  ASSERT_EQ(back.size(), 13u);
  EXPECT_NEAR(back[3].fx(), r.intrinsics.camera.fx(), 1e-9);
  EXPECT_NEAR((back[3].camFromWorld().translation() - r.cameras[3].camFromWorld().translation()).norm(), 0,
              1e-9);
  writeCalibration(out + "/cameras.yml", r);
  cv::FileStorage fs(out + "/cameras.yml", cv::FileStorage::READ);
  cv::Mat K;
  fs["camera_matrix"] >> K;
  EXPECT_NEAR(K.at<double>(0, 0), r.intrinsics.camera.fx(), 1e-6);
  EXPECT_THROW(writeCalibration(out + "/cams_par.txt", r), InputError);  // distortion
  EXPECT_THROW(writeCalibration(out + "/cams.txt", r), InputError);
  const nlohmann::json report = r.toJson();
  EXPECT_EQ(report["outlier_views"], nlohmann::json::array({"left02"}));
  EXPECT_GT(report["intrinsics"]["fx"]["sigma"].get<double>(), 0.0);
  const auto overlays = writeCalibrationOverlays(out + "/overlays", r);
  EXPECT_EQ(overlays.size(), 13u);
  EXPECT_EQ(readImageSize(overlays[0]), cv::Size(640, 480));

  // Extrinsics only, with these intrinsics: the same poses.
  CalibrationOptions ext;
  ext.mode = CalibrationMode::ExtrinsicsOnly;
  ext.known_intrinsics = r.intrinsics.camera;
  const CalibrationResult e = calibrateImages(test::opencvLeftImages(dir, 13), board, ext);
  for (std::size_t i = 0; i < 13; ++i) {
    if (i == 1) continue;  // left02 was excluded from the joint fit
    EXPECT_LT((e.cameras[i].camFromWorld().translation() - r.cameras[i].camFromWorld().translation()).norm(),
              0.05);
  }

  // Sector-based detector: docs/calibration.md says 0.256 px with Debian 12's OpenCV 4.6.
  CalibrationOptions sb;
  sb.detection.detector = DetectorKind::SectorBased;
  const CalibrationResult s = calibrateImages(test::opencvLeftImages(dir, 13), board, sb);
  std::printf("sb: rms %.4f fx %.3f\n", s.intrinsics.rms_px, s.intrinsics.camera.fx());
  EXPECT_NEAR(s.intrinsics.rms_px, 0.256, 0.0015);
}

}  // namespace
}  // namespace vdbscan
