// Stereo calibration against a simulated rig with a known relative pose.
#include "vdbscan/calib/stereo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "vdbscan/core/error.h"
#include "vdbscan/synth/calibration_rig.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

TEST(Stereo, RecoversKnownRelativePose) {
  // 120 mm baseline, 8 degrees convergence, 12 board poses 900 mm away (synth/calibration_rig.h);
  // every board is wholly inside both images (the classic detector can take minutes on a
  // board cut by the image border).
  const ChessboardSpec spec;  // 7x9 squares of 30 mm
  const StereoRig rig = makeStereoRig(StereoRigSpec{}, spec);
  const Eigen::Isometry3d& right_from_left = rig.right_from_left;
  BoardSpec board;
  board.cols = 6;
  board.rows = 8;
  board.square = 30;
  ChessboardRenderOptions ro;
  ro.supersampling = 2;
  ro.blur_sigma_px = 0.8;
  ro.noise_sigma = 2;
  const ChessboardRenderer rl(spec, rig.left, ro), rr(spec, rig.right, ro);
  DetectionOptions dopt;
  dopt.subpix_half_window = 7;
  std::vector<BoardDetection> dl, dr;
  for (std::size_t i = 0; i < rig.left_from_board.size(); ++i) {
    const Eigen::Isometry3d& T = rig.left_from_board[i];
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
