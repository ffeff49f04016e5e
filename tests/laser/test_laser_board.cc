// Laser–camera calibration with a chessboard (laser/laser_board.h) on the real TAPAS data:
// a Hokuyo UTM-30LX and a camera, 14 poses of a board of 100 mm squares (8x5 inner corners).
// No reference extrinsic exists; the checks are the ones the data allows: the laser points
// found on the board lie on the camera's board plane to the scanner's noise, and projected
// with the estimate they fall on the board in the images.
#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/laser/laser_board.h"

namespace vdbscan {
namespace {

struct Tapas {
  std::vector<LaserScan> scans;
  std::vector<std::string> images;
  Camera camera;
};

Tapas load(const std::string& dir, int offset) {
  Tapas t;
  for (int k = 0; k < 14; ++k) {
    const int j = k + offset;  // scan k with Image-(06 + j)
    if (j < 0 || j >= 14) continue;
    char s[32], i[32];
    std::snprintf(s, sizeof(s), "/%03d_hokuyo.log", k);
    std::snprintf(i, sizeof(i), "/Image-%02d.png", 6 + j);
    t.scans.push_back(readLaserScan(dir + s));
    t.images.push_back(dir + i);
  }
  t.camera = readBouguetIntrinsics(dir + "/camera_intrinsics.txt", 640, 480);
  return t;
}

BoardLaserOptions options() {
  BoardLaserOptions o;
  o.board = BoardSpec::parse("8x5", 100);
  return o;
}

TEST(LaserBoard, TapasEstimatePutsTheLaserOnTheBoard) {
  VDBSCAN_REQUIRE_DATA(dir, "tapas-laser-camera");
  const Tapas t = load(dir, 0);
  const BoardLaserResult r = calibrateWithBoard(t.scans, t.images, t.camera, options());
  // Image-15 has no complete board (the classic detector finds none); the other 13 are used.
  EXPECT_EQ(r.used_views, 13);
  EXPECT_FALSE(r.views[9].board_found);
  EXPECT_FALSE(r.summary.degenerate) << r.summary.degeneracy;
  EXPECT_TRUE(converged(r.summary.termination)) << r.summary.message;
  // The UTM-30LX's noise is about 10 mm (its specification: +-30 mm); the residual RMS over
  // some 3000 board points is 6.4 mm (measured). 10 mm bounds it.
  EXPECT_LT(r.summary.final_rms, 10.0);
  EXPECT_GT(r.summary.constraints, 2000);
  // 83 % of the board's points project inside the checkered area grown by one square
  // (measured); the rest fall on the board's white margin and the frame beside it, which
  // are coplanar with the board (see the overlays in docs/laser-camera.md). Every view must
  // have most of its points inside.
  EXPECT_GT(r.fraction_inside, 0.75);
  for (const auto& v : r.views) {
    if (!v.board_found) continue;
    EXPECT_GT(v.projected_inside, 0.6 * v.plane.points_in_laser.size()) << v.image;
    EXPECT_LT(v.rms, 15.0) << v.image;
  }
  // One thread gives the same estimate (board detection is the parallel part).
  BoardLaserOptions one_thread = options();
  one_thread.parallelism = Parallelism{1};
  const BoardLaserResult serial = calibrateWithBoard(t.scans, t.images, t.camera, one_thread);
  EXPECT_EQ(serial.summary.cam_from_laser.matrix(), r.summary.cam_from_laser.matrix());
  EXPECT_EQ(serial.summary.constraints, r.summary.constraints);
  // The laser is below and in front of the camera: its origin projects below the image
  // centre and ahead of the camera (a sanity check on the sign of the solution).
  EXPECT_GT(r.summary.cam_from_laser.translation().z(), 0);
  EXPECT_LT(r.summary.rotation_sigma_deg, 0.5);
  EXPECT_LT(r.summary.translation_sigma, 5.0);
}

TEST(LaserBoard, TapasPairingIsScanKWithImage06PlusK) {
  VDBSCAN_REQUIRE_DATA(dir, "tapas-laser-camera");
  // The data README assumes scan 000 goes with Image-06. Shifting the pairing by one either
  // way must give a clearly worse fit than the assumed one (6.4 mm RMS, 3178 board points,
  // 83 % inside the board in the images). Measured: shift -1: 17.6 mm, 913 points, 50 %;
  // shift +1: 10.3 mm, 575 points, 38 %. Asserted: 1.4x the RMS, half the points, 20 points
  // of percentage fewer inside (or a refusal).
  const Tapas assumed = load(dir, 0);
  const BoardLaserResult right = calibrateWithBoard(assumed.scans, assumed.images, assumed.camera, options());
  for (int offset : {-1, 1}) {
    const Tapas t = load(dir, offset);
    try {
      const BoardLaserResult r = calibrateWithBoard(t.scans, t.images, t.camera, options());
      if (r.summary.degenerate) continue;
      EXPECT_GT(r.summary.final_rms, 1.4 * right.summary.final_rms)
          << "offset " << offset << ": " << r.briefReport();
      EXPECT_LT(r.summary.constraints, right.summary.constraints / 2) << "offset " << offset;
      EXPECT_LT(r.fraction_inside, right.fraction_inside - 0.2) << "offset " << offset;
    } catch (const InputError& e) {
      SUCCEED() << "offset " << offset << ": " << e.what();
    }
  }
}

TEST(LaserBoard, TapasFromPointFilesWithAGuess) {
  VDBSCAN_REQUIRE_DATA(dir, "tapas-laser-camera");
  // The same scans as .xyz point files (the route of a 3-D scanner): no profile, and all points
  // of a scan in one plane, so no board patch is found (refused without a guess, naming the
  // first file); the board points come from a guess ("turned 120 degrees about x, 30 cm down, 60 cm ahead").
  // The estimate must be the one from the logs: same points (the zero ranges are not in the files), same
  // transform to 0.05 degrees and 0.5 mm (measured: 3177 points against 3178, 0.025 degrees and 0.4 mm apart;
  // the logs without a guess start from the closed form).
  const Tapas t = load(dir, 0);
  const BoardLaserResult logs = calibrateWithBoard(t.scans, t.images, t.camera, options());
  const std::string tmp = test::tempDir("laser_xyz");
  std::vector<LaserScan> files;
  for (const auto& s : t.scans) {
    std::string text;
    for (const auto& p : s.points_in_laser)
      text += std::to_string(p.x()) + " " + std::to_string(p.y()) + " " + std::to_string(p.z()) + "\n";
    writeTextAtomically(tmp + "/" + s.name + ".xyz", text);
    files.push_back(readLaserScan(tmp + "/" + s.name + ".xyz"));
  }
  BoardLaserOptions o = options();
  EXPECT_NE(test::inputErrorOf([&] {
              calibrateWithBoard(files, t.images, t.camera, o);
            }).find("give an initial guess"),
            std::string::npos);
  o.calibration.use_initial_guess = true;
  o.calibration.initial_cam_from_laser.linear() =
      Eigen::AngleAxisd(120 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  o.calibration.initial_cam_from_laser.translation() = Eigen::Vector3d(0, 300, 600);
  const BoardLaserResult pts = calibrateWithBoard(files, t.images, t.camera, o);
  EXPECT_NEAR(pts.summary.constraints, logs.summary.constraints, 5);
  EXPECT_LT(rotationErrorDeg(logs.summary.cam_from_laser, pts.summary.cam_from_laser), 0.05);
  EXPECT_LT((logs.summary.cam_from_laser.translation() - pts.summary.cam_from_laser.translation()).norm(),
            0.5);
  EXPECT_GT(pts.fraction_inside, 0.75);
}

TEST(LaserBoard, BadInput) {
  EXPECT_NE(test::inputErrorOf([] {
              calibrateWithBoard({LaserScan{}}, {}, Camera(), options());
            }).find("1 scans but 0 images"),
            std::string::npos);
}

}  // namespace
}  // namespace vdbscan
