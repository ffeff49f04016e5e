// Laser–camera calibration from 3-D point-file scans of a board in clutter
// (synth/board_scans.h: the 7x5 board of 30 mm squares, 15 poses, 3 mm range noise, a
// room with two boxes), against the simulator's exact cam_from_laser: the board is found by
// plane segmentation and the assignment of planes to poses, without a guess.
#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/laser/laser_board.h"
#include "vdbscan/laser/scan_planes.h"
#include "vdbscan/synth/board_scans.h"

namespace vdbscan {
namespace {

struct Written {
  BoardScans set;
  std::vector<LaserScan> scans;
  std::vector<std::string> images;
};

Written simulate(const BoardScanOptions& o, const std::string& tag) {
  Written w;
  w.set = simulateBoardScans(o);
  const auto paths = writeBoardScans(w.set, o, test::tempDir(tag));
  for (const auto& p : paths.first) w.scans.push_back(readLaserScan(p));  // through the reader
  w.images = paths.second;
  return w;
}

BoardLaserOptions options() {
  BoardLaserOptions o;
  o.board = BoardSpec::parse("7x5", 30.0);
  return o;
}

double translationError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

TEST(ScanPlanes, FindsTheBoardPatchInClutter) {
  BoardScanOptions o;
  o.poses = 3;
  const BoardScans set = simulateBoardScans(o);
  for (int k = 0; k < 3; ++k) {
    const std::vector<ScanPlane> planes = findScanPlanes(set.scans[k]);
    ASSERT_FALSE(planes.empty());
    // The exact board plane in the laser frame, normal towards the scanner.
    const Eigen::Isometry3d laser_from_board = set.cam_from_laser.inverse() * set.cam_from_board[k];
    Eigen::Vector3d n = -laser_from_board.rotation().col(2);
    double d = -n.dot(laser_from_board.translation());
    ASSERT_GT(d, 0);
    // The patch holding most of the true board returns.
    std::vector<char> on(set.scans[k].size(), 0);
    for (int i : set.board_points[k]) on[i] = 1;
    const ScanPlane* best = nullptr;
    int best_hits = 0;
    for (const auto& p : planes) {
      int hits = 0;
      for (int i : p.points) hits += on[i];
      if (hits > best_hits) best_hits = hits, best = &p;
    }
    ASSERT_NE(best, nullptr);
    // Recall and precision: the patch misses only returns near the edges, where the noise
    // of 3 mm cannot tell the plate's rim from the floor behind it, and takes almost nothing
    // else (measured: 98-99 % and over 99.5 %). Asserted: 95 % and 98 %.
    EXPECT_GT(best_hits, 0.95 * set.board_points[k].size()) << "view " << k;
    EXPECT_GT(best_hits, 0.98 * best->points.size()) << "view " << k;
    // Its plane: over some 2000 points with 3 mm noise, the normal is within 0.5 degrees and
    // the offset within 2 mm.
    EXPECT_LT(std::acos(std::min(1.0, best->normal.dot(n))) * 180 / M_PI, 0.5) << "view " << k;
    EXPECT_NEAR(best->offset, d, 2.0) << "view " << k;
    EXPECT_LT(best->rms, 4.0);
  }
}

TEST(ScanPlanes, BadOptions) {
  ScanPlaneOptions o;
  o.distance = 0;
  EXPECT_NE(test::inputErrorOf([&] { findScanPlanes({{0, 0, 0}}, o); }).find("distance"), std::string::npos);
}

TEST(BoardScans, CalibratesWithoutAGuessOrFromAFarGuess) {
  // The acceptance: within 2 mm and 0.1 degrees at 3 mm range noise, with no guess or
  // from a guess at least 30 degrees off (here 35 degrees and a zero translation).
  const Written w = simulate(BoardScanOptions{}, "board_scans");
  const Eigen::Isometry3d truth = w.set.cam_from_laser;
  BoardLaserOptions o = options();
  const BoardLaserResult r = calibrateWithBoard(w.scans, w.images, w.set.camera, o);
  SCOPED_TRACE(r.briefReport());
  EXPECT_EQ(r.used_views, 15);
  EXPECT_GE(r.assigned_views, 13);  // measured: all 15
  EXPECT_FALSE(r.summary.degenerate) << r.summary.degeneracy;
  EXPECT_TRUE(converged(r.summary.termination)) << r.summary.message;
  EXPECT_LT(rotationErrorDeg(truth, r.summary.cam_from_laser), 0.1);
  EXPECT_LT(translationError(truth, r.summary.cam_from_laser), 2.0);
  // The residual is the range noise (3 mm along rays oblique to the boards: a little less
  // than 3 mm across them).
  EXPECT_LT(r.summary.final_rms, 3.3);
  // The selected points are the board's: at most 1 % not on the plate.
  for (std::size_t k = 0; k < w.scans.size(); ++k) {
    std::vector<char> on(w.scans[k].points_in_laser.size(), 0);
    for (int i : w.set.board_points[k]) on[i] = 1;
    int good = 0;
    for (int i : r.views[k].beams) good += on[i];
    EXPECT_GT(good, 0.99 * r.views[k].beams.size()) << "view " << k;
    EXPECT_GT(good, 0.9 * w.set.board_points[k].size()) << "view " << k;
  }

  o.calibration.use_initial_guess = true;
  Eigen::Isometry3d guess = truth;
  guess.linear() =
      Eigen::AngleAxisd(35 * M_PI / 180, Eigen::Vector3d(1, -1, 0.5).normalized()) * truth.linear();
  guess.translation().setZero();
  ASSERT_GT(rotationErrorDeg(truth, guess), 30.0);
  o.calibration.initial_cam_from_laser = guess;
  const BoardLaserResult g = calibrateWithBoard(w.scans, w.images, w.set.camera, o);
  EXPECT_LT(rotationErrorDeg(truth, g.summary.cam_from_laser), 0.1) << g.briefReport();
  EXPECT_LT(translationError(truth, g.summary.cam_from_laser), 2.0) << g.briefReport();
  // One thread gives the same estimate.
  BoardLaserOptions serial = options();
  serial.parallelism = Parallelism{1};
  const BoardLaserResult s = calibrateWithBoard(w.scans, w.images, w.set.camera, serial);
  EXPECT_EQ(s.summary.cam_from_laser.matrix(), r.summary.cam_from_laser.matrix());
}

TEST(BoardScans, ParallelBoardsAreNearDegenerateAndNeedAGuess) {
  // Boards all with one normal: the laser does not fix the translation along them. No
  // plane assignment can fix a translation either, so without a guess the input is refused
  // (naming a scan); with a guess the estimate is computed and reported near-degenerate,
  // with its covariance, and the weak direction is one that keeps every board plane: a
  // translation along the boards and a turn about their normal (no tilt of the normal, no
  // shift across the boards).
  BoardScanOptions so;
  so.parallel = true;
  so.min_tilt_deg = so.max_tilt_deg = 20;
  so.poses = 8;
  so.rays = 100;
  const Written w = simulate(so, "board_scans_parallel");
  BoardLaserOptions o = options();
  EXPECT_NE(
      test::inputErrorOf([&] { calibrateWithBoard(w.scans, w.images, w.set.camera, o); }).find("scan_00.xyz"),
      std::string::npos);
  o.calibration.use_initial_guess = true;
  Eigen::Isometry3d guess = w.set.cam_from_laser;
  guess.linear() = Eigen::AngleAxisd(2 * M_PI / 180, Eigen::Vector3d::UnitY()) * guess.linear();
  guess.translation() += Eigen::Vector3d(10, -10, 10);
  o.calibration.initial_cam_from_laser = guess;
  const BoardLaserResult r = calibrateWithBoard(w.scans, w.images, w.set.camera, o);
  EXPECT_TRUE(r.summary.degenerate) << r.briefReport();
  EXPECT_FALSE(r.summary.singular) << r.briefReport();
  EXPECT_TRUE(r.summary.covariance_ok);
  EXPECT_GT(r.summary.weakest_sigma, 0);
  const Eigen::Vector3d n =
      Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d wr = r.summary.weakest_direction.head<3>(),
                        wt = r.summary.weakest_direction.tail<3>();
  EXPECT_LT(wr.cross(n).norm(), 0.05) << r.summary.weakest_direction.transpose();
  EXPECT_LT(std::abs(wt.dot(n)), 0.05) << r.summary.weakest_direction.transpose();
  EXPECT_EQ(r.board_points_from, "guess");
}

}  // namespace
}  // namespace vdbscan
