// `vdbscan calibrate` end to end: one camera on OpenCV's sample images, a stereo rig from
// simulated pairs (known relative pose) and from OpenCV's stereo_calib.xml list (epipolar
// consistency of the written R, T, E, F with the images), and the errors a user meets.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/calib/board.h"
#include "vdbscan/calib/stereo.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/opencv_calibration.h"
#include "vdbscan/synth/calibration_rig.h"

namespace vdbscan::test {
namespace {

Eigen::Matrix3d readMatrix(const cv::FileStorage& fs, const char* name) {
  cv::Mat m;
  fs[name] >> m;
  EXPECT_EQ(m.rows * m.cols, 9) << name;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  if (m.rows * m.cols != 9) return M;
  m = m.reshape(1, 3);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) M(a, b) = m.at<double>(a, b);
  return M;
}

TEST(CliCalibrate, OpenCvLeftImages) {
  VDBSCAN_REQUIRE_DATA(data, "opencv-chessboard");
  const std::string dir = tempDir("cli_calib");
  std::string images;
  for (const char* n : {"01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"})
    images += " " + shellQuote(data + "/left" + n + ".jpg");
  const auto r = runCli("calibrate" + images + " --board 9x6 --square 25 --out " +
                        shellQuote(dir + "/cam.yml") + " --json " + shellQuote(dir + "/r.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  const auto report = readJson(dir + "/r.json");
  // Debian 12's OpenCV 4.6 gives 0.409 px with the classic detector (issue 5); left02 is the
  // set's known outlier; fx within 0.5 % of OpenCV's stored 535.92.
  EXPECT_NEAR(report["summary"]["rms_px"].get<double>(), 0.409, 0.03);
  EXPECT_EQ(report["summary"]["outlier_views"], nlohmann::json::array({"left02"}));
  EXPECT_NEAR(report["summary"]["intrinsics"]["fx"]["value"].get<double>(), 535.92, 0.005 * 535.92);
  EXPECT_GT(report["summary"]["intrinsics"]["fx"]["sigma"].get<double>(), 0);
  EXPECT_NE(r.out.find("outlier views: left02"), std::string::npos) << r.out;
}

// Simulated rig (synth/calibration_rig.h, 6 of its board poses): the relative pose from the
// command line is the true one within 4 of its reported standard deviations.
TEST(CliCalibrate, StereoFromSimulatedPairs) {
  const std::string dir = tempDir("cli_stereo_sim");
  const BoardSpec board = simulatedBoard();
  StereoRigSpec rs;
  rs.pairs = 6;
  const StereoRig rig = makeStereoRig(rs, board);
  const StereoImages images = renderStereoRig(rig, board, simulatedPhotoOptions());
  std::string left, right;
  for (std::size_t i = 0; i < rig.left_from_board.size(); ++i) {
    const std::string l = dir + "/L" + std::to_string(i) + ".png",
                      r = dir + "/R" + std::to_string(i) + ".png";
    writeImage(l, images.left[i]);
    writeImage(r, images.right[i]);
    left += " " + shellQuote(l);
    right += " " + shellQuote(r);
  }
  const auto r = runCli("calibrate" + left + " --right" + right +
                        " --board 6x8 --square 30 --subpix-window 7 --radial 2 --no-tangential --out " +
                        shellQuote(dir + "/rig.json") + " --json " + shellQuote(dir + "/r.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  const auto s = readJson(dir + "/r.json")["summary"];
  EXPECT_EQ(s["pairs"], 6);
  const CameraSet cams = readCamerasJson(dir + "/rig.json");
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[0].name(), "left");
  EXPECT_EQ(cams[1].name(), "right");
  EXPECT_TRUE(cams[0].camFromWorld().isApprox(Eigen::Isometry3d::Identity()));
  const Eigen::Isometry3d est = cams[1].camFromWorld();
  const double rot_deg =
      Eigen::AngleAxisd(est.linear().transpose() * rig.right_from_left.linear()).angle() * 180 / M_PI;
  EXPECT_LT(rot_deg, 0.2);  // 6 pairs, about 0.1 px corner error: under a tenth of a degree
  const Eigen::AngleAxisd est_aa(est.rotation()), true_aa(rig.right_from_left.rotation());
  const Eigen::Vector3d drvec = est_aa.angle() * est_aa.axis() - true_aa.angle() * true_aa.axis();
  std::printf("rotation error %.4f deg, rvec error %.2e %.2e %.2e rad (sigma %.2e %.2e %.2e)\n", rot_deg,
              drvec[0], drvec[1], drvec[2], s["right_from_left"]["rvec_sigma"][0].get<double>(),
              s["right_from_left"]["rvec_sigma"][1].get<double>(),
              s["right_from_left"]["rvec_sigma"][2].get<double>());
  for (int k = 0; k < 3; ++k) {
    const double sigma = s["right_from_left"]["rvec_sigma"][k].get<double>();
    EXPECT_GT(sigma, 0) << k;
    EXPECT_LT(std::abs(drvec[k]), 4 * sigma) << "rvec" << k;
  }
  for (int k = 0; k < 3; ++k) {
    const double sigma = s["right_from_left"]["tvec_sigma"][k].get<double>();
    EXPECT_GT(sigma, 0) << k;
    EXPECT_LT(std::abs(est.translation()[k] - rig.right_from_left.translation()[k]), 4 * sigma) << "t" << k;
  }
  EXPECT_NEAR(s["baseline"].get<double>(), rig.right_from_left.translation().norm(), 1.5);
  EXPECT_NEAR(cams[1].fx(), rig.right.fx(), 0.003 * rig.right.fx());
}

// OpenCV's own pair list: the written F (and R, T, E) must agree with the images: the right
// corners lie on the epipolar lines of the left ones (undistorted with the written lenses).
TEST(CliCalibrate, StereoFromOpenCvList) {
  VDBSCAN_REQUIRE_DATA(list, "opencv-chessboard/stereo_calib.xml");
  const std::string dir = tempDir("cli_stereo_cv");
  const auto r = runCli("calibrate --stereo-list " + shellQuote(list) + " --board 9x6 --square 25 --out " +
                        shellQuote(dir + "/stereo.yml") + " --json " + shellQuote(dir + "/r.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  const auto s = readJson(dir + "/r.json")["summary"];
  EXPECT_EQ(s["pairs"], 13);
  cv::FileStorage fs(dir + "/stereo.yml", cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  const Eigen::Matrix3d R = readMatrix(fs, "R"), E = readMatrix(fs, "E"), F = readMatrix(fs, "F");
  cv::Mat T, M1, D1, M2, D2;
  fs["T"] >> T;
  fs["M1"] >> M1;
  fs["D1"] >> D1;
  fs["M2"] >> M2;
  fs["D2"] >> D2;
  ASSERT_EQ(T.total(), 3u);
  const Eigen::Vector3d t(T.at<double>(0), T.at<double>(1), T.at<double>(2));
  EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-9);
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  EXPECT_LT((E - tx * R).norm(), 1e-9 * E.norm());
  EXPECT_NEAR(s["baseline"].get<double>(), t.norm(), 1e-9);
  // docs/calibration.md's stereo example prints baseline 83.453 mm and joint RMS 0.445 px
  // (Debian 12's OpenCV 4.6; margins: the rounding of the printed values).
  EXPECT_NEAR(t.norm(), 83.453, 0.0015);
  EXPECT_NEAR(s["rms_px"].get<double>(), 0.445, 0.0015);
  EXPECT_NEAR(s["rms_px_alone"]["left"].get<double>(), 0.409, 0.0015);
  EXPECT_NEAR(s["rms_px_alone"]["right"].get<double>(), 0.459, 0.0015);

  const BoardSpec board = BoardSpec::parse("9x6", 25);
  const auto pairs = readStereoImageList(list);
  double ss = 0;
  int n = 0;
  for (const auto& [l, rt] : pairs) {
    const BoardDetection dl = detectBoard(readImage(l, 0), board), dr = detectBoard(readImage(rt, 0), board);
    ASSERT_TRUE(dl.found && dr.found) << l;
    std::vector<cv::Point2d> pl, pr, ul, ur;
    for (const auto& c : dl.corners) pl.emplace_back(c.x(), c.y());
    for (const auto& c : dr.corners) pr.emplace_back(c.x(), c.y());
    cv::undistortPoints(pl, ul, M1, D1, cv::noArray(), M1);
    cv::undistortPoints(pr, ur, M2, D2, cv::noArray(), M2);
    for (std::size_t k = 0; k < ul.size(); ++k) {
      const Eigen::Vector3d a(ul[k].x, ul[k].y, 1), b(ur[k].x, ur[k].y, 1);
      const Eigen::Vector3d line = F * a;  // in the right image
      const double d = b.dot(line) / line.head<2>().norm();
      ss += d * d;
      ++n;
    }
  }
  // The corners' own error is about 0.4 px RMS (the single-camera RMS of this set), so the
  // distance to the epipolar line is of that order; a wrong F or a swapped pair gives pixels.
  const double rms = std::sqrt(ss / n);
  std::printf("epipolar distance of %d right corners: rms %.3f px\n", n, rms);
  EXPECT_LT(rms, 0.35);  // measured 0.271 px; 0.6 allowed twice that
  // The JSON camera set holds the same rig.
  const auto rj = runCli("calibrate --stereo-list " + shellQuote(list) + " --board 9x6 --square 25 --out " +
                         shellQuote(dir + "/rig.json") + " --quiet");
  ASSERT_EQ(rj.status, 0) << rj.err;
  const CameraSet cams = readCamerasJson(dir + "/rig.json");
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_LT((cams[1].camFromWorld().linear() - R).norm(), 1e-12);
  EXPECT_LT((cams[1].camFromWorld().translation() - t).norm(), 1e-9);
}

TEST(CliCalibrate, StereoBadInput) {
  VDBSCAN_REQUIRE_DATA(data, "opencv-chessboard");
  const std::string dir = tempDir("cli_stereo_bad");
  const std::string l1 = shellQuote(data + "/left01.jpg"), l2 = shellQuote(data + "/left03.jpg"),
                    l3 = shellQuote(data + "/left04.jpg"), r1 = shellQuote(data + "/right01.jpg"),
                    r2 = shellQuote(data + "/right03.jpg");
  const std::string common = " --board 9x6 --square 25 --out " + shellQuote(dir + "/s.yml");
  auto r = runCli("calibrate " + l1 + " " + l2 + " " + l3 + " --right " + r1 + " " + r2 + common);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("3 left images but 2 right images"), std::string::npos) << r.err;
  {
    std::ofstream odd(dir + "/odd.xml");
    odd << "<?xml "
           "version=\"1.0\"?>\n<opencv_storage>\n<imagelist>\n\"left01.jpg\"\n</imagelist>\n</"
           "opencv_storage>\n";
  }
  r = runCli("calibrate --stereo-list " + shellQuote(dir + "/odd.xml") + common);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("odd.xml"), std::string::npos) << r.err;
  r = runCli("calibrate " + l1 + " --right " + r1 + " --turntable 1" + common);
  EXPECT_EQ(r.status, 2);
  EXPECT_FALSE(std::filesystem::exists(dir + "/s.yml"));
}

}  // namespace
}  // namespace vdbscan::test
