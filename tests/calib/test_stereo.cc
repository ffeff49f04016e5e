// Stereo calibration against a simulated rig with a known relative pose.
#include "vdbscan/calib/stereo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "vdbscan/core/error.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

Camera makeCamera(double f, double cx, double cy, double k1) {
  Eigen::Matrix3d K;
  K << f, 0, cx, 0, f * 0.998, cy, 0, 0, 1;
  Distortion d;
  d.k1 = k1;
  d.k2 = 0.05;
  return Camera(K, Eigen::Isometry3d::Identity(), 1280, 960, d);
}

TEST(Stereo, RecoversKnownRelativePose) {
  const Camera left = makeCamera(1800, 645.3, 478.2, -0.12), right = makeCamera(1750, 630.1, 490.4, -0.10);
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();
  right_from_left.linear() = Eigen::AngleAxisd(8 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  right_from_left.translation() = Eigen::Vector3d(-120, 2, 5);
  BoardSpec board;
  board.cols = 6;
  board.rows = 8;
  board.square = 30;
  ChessboardSpec spec;
  spec.squares_x = 7;
  spec.squares_y = 9;
  spec.square_size = 30;
  ChessboardRenderOptions ro;
  ro.supersampling = 2;
  ro.blur_sigma_px = 0.8;
  ro.noise_sigma = 2;
  const ChessboardRenderer rl(spec, left, ro), rr(spec, right, ro);
  DetectionOptions dopt;
  dopt.subpix_half_window = 7;
  std::vector<BoardDetection> dl, dr;
  const Eigen::Vector3d half(75, 105, 0);
  for (int i = 0; i < 12; ++i) {
    const double a = i * M_PI / 6;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(0.55 * std::cos(a), Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(0.55 * std::sin(a), Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(20, 0, 900) - T.linear() * half;
    // The whole board (squares and a margin) must be in both images: the classic detector
    // can take minutes on a board cut by the image border.
    for (const auto& [cam, pose] : {std::pair<const Camera*, Eigen::Isometry3d>{&left, T}, {&right, right_from_left * T}}) {
      Camera c = *cam;
      c.setCamFromWorld(pose);
      for (double x : {-60.0, 210.0})
        for (double y : {-60.0, 270.0}) {
          const Eigen::Vector2d px = c.project(Eigen::Vector3d(x, y, 0));
          ASSERT_TRUE(px.x() > 10 && px.x() < 1270 && px.y() > 10 && px.y() < 950) << "view " << i;
        }
    }
    dl.push_back(detectBoard(rl.render(T, 1 + i), board, dopt));
    dr.push_back(detectBoard(rr.render(right_from_left * T, 100 + i), board, dopt));
    dl.back().name = "L" + std::to_string(i);
    dr.back().name = "R" + std::to_string(i);
  }
  StereoOptions opt;
  opt.intrinsics.radial = 2;
  opt.intrinsics.tangential = false;
  const StereoResult s = calibrateStereo(dl, dr, board, opt);
  const double rot_err =
      Eigen::AngleAxisd(s.right_from_left.linear().transpose() * right_from_left.linear()).angle() * 180 / M_PI;
  const Eigen::Vector3d t_err = s.right_from_left.translation() - right_from_left.translation();
  std::printf("pairs %d rms %.3f px, rotation error %.4f deg, translation error %.3f mm (sigma t %.3f %.3f %.3f), "
              "baseline %.3f mm\n",
              s.pairs, s.rms_px, rot_err, t_err.norm(), s.right_from_left_sigma[3], s.right_from_left_sigma[4],
              s.right_from_left_sigma[5], s.baseline);
  EXPECT_EQ(s.pairs, 12);
  EXPECT_TRUE(s.covariance_ok);
  EXPECT_LT(rot_err, 0.05);
  EXPECT_LT(t_err.norm(), 1.0);  // mm, of a 120 mm baseline; z is the weak direction (sigma 0.6 mm)
  // The errors are consistent with the reported uncertainty (4 sigma per coordinate).
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(s.right_from_left_sigma[3 + k], 0);
    EXPECT_LT(std::abs(t_err[k]), 4 * s.right_from_left_sigma[3 + k] + 1e-3) << "t" << k;
  }
  EXPECT_NEAR(s.right_camera.fx(), 1750, 0.002 * 1750);

  std::vector<BoardDetection> fewer(dr.begin(), dr.end() - 1);
  EXPECT_THROW(calibrateStereo(dl, fewer, board, opt), InputError);
}

}  // namespace
}  // namespace vdbscan
