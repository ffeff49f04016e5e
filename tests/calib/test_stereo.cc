// Stereo calibration against a simulated rig with a known relative pose.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "support/test_support.h"
#include "vdbscan/calib/stereo.h"
#include "vdbscan/core/error.h"
#include "vdbscan/synth/calibration_rig.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

TEST(Stereo, RecoversKnownRelativePose) {
  // 120 mm baseline, 8 degrees convergence, 12 board poses 900 mm away (synth/calibration_rig.h);
  // every board is wholly inside both images (the classic detector can take minutes on a
  // board cut by the image border).
  const BoardSpec board = simulatedBoard();  // 7x9 squares of 30 mm
  const StereoRig rig = makeStereoRig(StereoRigSpec{}, board);
  const Eigen::Isometry3d& right_from_left = rig.right_from_left;
  const StereoImages images = renderStereoRig(rig, board, simulatedPhotoOptions());
  DetectionOptions dopt;
  dopt.subpix_half_window = 7;
  std::vector<BoardDetection> dl, dr;
  for (std::size_t i = 0; i < rig.left_from_board.size(); ++i) {
    dl.push_back(detectBoard(images.left[i], board, dopt));
    dr.push_back(detectBoard(images.right[i], board, dopt));
    dl.back().name = "L" + std::to_string(i);
    dr.back().name = "R" + std::to_string(i);
  }
  StereoOptions opt;
  opt.intrinsics.radial = 2;
  opt.intrinsics.tangential = false;
  const StereoResult s = calibrateStereo(dl, dr, board, opt);
  const double rot_err =
      Eigen::AngleAxisd(s.right_from_left.linear().transpose() * right_from_left.linear()).angle() * 180 /
      M_PI;
  const Eigen::Vector3d t_err = s.right_from_left.translation() - right_from_left.translation();
  std::printf(
      "pairs %d rms %.3f px, rotation error %.4f deg, translation error %.3f mm (sigma t %.3f %.3f %.3f), "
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

  // A view with 3 px errors is an outlier of its camera; with exclude_outliers its pair stays
  // out of the joint fit, and the relative pose is still recovered.
  std::vector<BoardDetection> bad = dl;
  for (std::size_t k = 0; k < bad[4].corners.size(); ++k)
    bad[4].corners[k] += Eigen::Vector2d(k % 2 ? 3 : -3, k % 3 ? 2 : -2);
  opt.intrinsics.exclude_outliers = true;
  const StereoResult e = calibrateStereo(bad, dr, board, opt);
  EXPECT_EQ(e.left.outlier_views, std::vector<std::string>{"L4"});
  // The right camera's own rule may flag a clean view as well: R0's corners are 0.17 px off
  // against a median of 0.05 px (more than the rule's 3 x median); its pair is left out too.
  EXPECT_NE(std::find(e.skipped_pairs.begin(), e.skipped_pairs.end(), "L4/R4"), e.skipped_pairs.end());
  EXPECT_EQ(e.pairs + static_cast<int>(e.skipped_pairs.size()), 12);
  EXPECT_LE(e.skipped_pairs.size(), 2u);
  EXPECT_LT((e.right_from_left.translation() - right_from_left.translation()).norm(), 1.0);

  std::vector<BoardDetection> fewer(dr.begin(), dr.end() - 1);
  EXPECT_THROW(calibrateStereo(dl, fewer, board, opt), InputError);
}

// E and F follow cv::stereoCalibrate's conventions: exact pinhole projections of any point
// satisfy x_right^T F x_left = 0, E = [t]x R, F(2,2) = 1.
TEST(Stereo, EssentialAndFundamentalMatrices) {
  const StereoRig rig = makeStereoRig(StereoRigSpec{}, simulatedBoard());
  StereoResult r;
  r.left_camera = Camera(rig.left.K(), Eigen::Isometry3d::Identity(), 1280, 960);
  r.right_camera = Camera(rig.right.K(), rig.right_from_left, 1280, 960);
  r.right_from_left = rig.right_from_left;
  const Eigen::Matrix3d F = fundamentalMatrix(r);
  EXPECT_NEAR(F(2, 2), 1.0, 1e-12);
  const Eigen::Vector3d t = r.right_from_left.translation();
  EXPECT_LT((essentialMatrix(r) * r.right_from_left.linear().transpose() * t).norm(),
            1e-9);  // E = [t]x R, not R [t]x
  for (const Eigen::Vector3d& X :
       {Eigen::Vector3d(0, 0, 900), Eigen::Vector3d(-150, 80, 700), Eigen::Vector3d(90, -60, 1500)}) {
    const Eigen::Vector2d a = r.left_camera.project(X), b = r.right_camera.project(X);
    const Eigen::Vector3d line = F * Eigen::Vector3d(a.x(), a.y(), 1);
    EXPECT_LT(std::abs(Eigen::Vector3d(b.x(), b.y(), 1).dot(line)) / line.head<2>().norm(), 1e-9);
  }
}

}  // namespace
}  // namespace vdbscan
