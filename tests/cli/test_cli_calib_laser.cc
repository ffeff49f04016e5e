// `vdbscan calib-laser` end to end on the TAPAS data (skipped without it), and the errors a
// user meets first.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/synth/board_scans.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

std::string tapasArgs(const std::string& d, int first, int last) {
  std::string scans = " --scans", images = " --images";
  for (int k = first; k <= last; ++k) {
    char s[32], i[32];
    std::snprintf(s, sizeof(s), "/%03d_hokuyo.log", k);
    std::snprintf(i, sizeof(i), "/Image-%02d.png", 6 + k);
    scans += " " + shellQuote(d + s);
    images += " " + shellQuote(d + i);
  }
  return scans + images + " --intrinsics " + shellQuote(d + "/camera_intrinsics.txt") +
         " --board 8x5 --square 100";
}

TEST(CliCalibLaser, Tapas) {
  VDBSCAN_REQUIRE_DATA(d, "tapas-laser-camera");
  const std::string dir = tempDir("cli_laser");
  auto r = runCli("calib-laser" + tapasArgs(d, 0, 13) + " --out " + shellQuote(dir + "/T.json") +
                  " --overlays " + shellQuote(dir + "/ov") + " --json " + shellQuote(dir + "/r.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("13 of 14 views used"), std::string::npos) << r.out;
  const auto T = readJson(dir + "/T.json");
  const auto rep = readJson(dir + "/r.json");
  // The same numbers as the library test (tests/laser/test_laser_board.cc): RMS below 10 mm,
  // more than 75 % of the board's points inside the board in the images.
  EXPECT_LT(T["rms"].get<double>(), 10.0);
  EXPECT_EQ(T["cam_from_laser"]["rotation"].size(), 3u);
  EXPECT_EQ(T["covariance_tangent"].size(), 6u);
  EXPECT_EQ(rep["command"], "calib-laser");
  EXPECT_GT(rep["summary"]["fraction_inside"].get<double>(), 0.75);
  EXPECT_EQ(rep["summary"]["termination"], "converged");
  EXPECT_EQ(rep["summary"]["views"].size(), 14u);
  EXPECT_TRUE(rep["timings_s"].contains("calibrate"));
  // One image overlay and one profile view per view with a board (Image-15 has none).
  int images = 0, profiles = 0;
  for (const auto& e : fs::directory_iterator(dir + "/ov")) {
    const std::string name = e.path().filename().string();
    images += name.rfind("Image-", 0) == 0;
    profiles += name.find("_profile.png") != std::string::npos;
  }
  EXPECT_EQ(images, 13);
  EXPECT_EQ(profiles, 13);
  EXPECT_FALSE(fs::exists(dir + "/ov/Image-15.png"));
  EXPECT_FALSE(fs::exists(dir + "/ov/009_hokuyo_profile.png"));
}

TEST(CliCalibLaser, TooFewPosesAreRefusedWithoutOutput) {
  VDBSCAN_REQUIRE_DATA(d, "tapas-laser-camera");
  // Two poses: a line on each of two planes does not fix six unknowns.
  const std::string dir = tempDir("cli_laser_few");
  auto r = runCli("calib-laser" + tapasArgs(d, 0, 1) + " --out " + shellQuote(dir + "/T.json"));
  EXPECT_EQ(r.status, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("at least 3"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/T.json"));
}

TEST(CliCalibLaser, PointFilesWithoutBoardPlanesNeedAGuess) {
  VDBSCAN_REQUIRE_DATA(d, "tapas-laser-camera");
  // .xyz scans of two points hold no plane to find the board by: refused without --guess, by
  // name.
  const std::string dir = tempDir("cli_laser_xyz");
  std::string scans;
  for (int k = 0; k < 3; ++k) {
    const std::string p = dir + "/s" + std::to_string(k) + ".xyz";
    std::ofstream(p) << "100 700 0\n-100 700 0\n";
    scans += " " + shellQuote(p);
  }
  auto r = runCli("calib-laser --scans" + scans + " --images " + shellQuote(d + "/Image-06.png") + " " +
                  shellQuote(d + "/Image-07.png") + " " + shellQuote(d + "/Image-08.png") + " --intrinsics " +
                  shellQuote(d + "/camera_intrinsics.txt") + " --board 8x5 --square 100 --out " +
                  shellQuote(dir + "/T.json"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("s0.xyz: no board plane found"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/T.json"));
}

// Simulated 3-D scans (synth/board_scans.h) written as point files, with their photographs and
// intrinsics: the command end to end against the simulator's exact transform.
struct Simulated {
  std::string args;
  Eigen::Isometry3d truth;
};

Simulated simulated(const BoardScanOptions& o, const std::string& dir) {
  const BoardScans set = simulateBoardScans(o);
  const auto paths = writeBoardScans(set, o, dir);
  std::string scans = " --scans", images = " --images";
  for (const auto& p : paths.first) scans += " " + shellQuote(p);
  for (const auto& p : paths.second) images += " " + shellQuote(p);
  return {
      scans + images + " --intrinsics " + shellQuote(dir + "/intrinsics.yml") + " --board 7x5 --square 30",
      set.cam_from_laser};
}

Eigen::Isometry3d transformOf(const nlohmann::json& j) {
  const auto& q = j["cam_from_laser"]["quaternion_xyzw"];
  const auto& t = j["cam_from_laser"]["translation"];
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      Eigen::Quaterniond(q[3].get<double>(), q[0].get<double>(), q[1].get<double>(), q[2].get<double>())
          .normalized()
          .toRotationMatrix();
  T.translation() = Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(), t[2].get<double>());
  return T;
}

TEST(CliCalibLaser, SimulatedPointFilesWithoutAGuess) {
  // 10 poses of the 7x5 board in clutter, 3 mm range noise: no guess, the transform within
  // 0.1 degrees and 2 mm of the truth (the library test has the 15 poses).
  const std::string dir = tempDir("cli_laser_sim");
  BoardScanOptions o;
  o.poses = 10;
  const Simulated sim = simulated(o, dir + "/data");
  auto r = runCli("calib-laser" + sim.args + " --out " + shellQuote(dir + "/T.json") + " --json " +
                  shellQuote(dir + "/r.json"));
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("10 of 10 views used"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("board points from board planes assigned"), std::string::npos) << r.out;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  const auto T = readJson(dir + "/T.json");
  EXPECT_FALSE(T.contains("warning"));
  const Eigen::Isometry3d est = transformOf(T);
  EXPECT_LT(rotationErrorDeg(sim.truth.rotation(), est.rotation()), 0.1);
  EXPECT_LT((est.translation() - sim.truth.translation()).norm(), 2.0);
  const auto rep = readJson(dir + "/r.json");
  EXPECT_EQ(rep["summary"]["status"], "ok");
  EXPECT_EQ(rep["summary"]["assigned_views"], 10);
}

TEST(CliCalibLaser, NearDegenerateWarnsAndWritesUnlessStrict) {
  // Parallel boards: the laser cannot fix the translation along them. Without a guess no
  // consistent plane assignment exists (exit 2, the first scan named); with one the transform
  // is written with the warning (stderr, the file, the report), and since the solver drifts
  // along the weak direction until 71 % of the board's points project off the board, the
  // check fails it: status failed, exit 1, the file written and marked; with --strict exit 2
  // and nothing written.
  const std::string dir = tempDir("cli_laser_degenerate");
  BoardScanOptions o;
  o.parallel = true;
  o.min_tilt_deg = o.max_tilt_deg = 20;
  o.poses = 8;
  o.rays = 100;
  const Simulated sim = simulated(o, dir + "/data");
  auto r = runCli("calib-laser" + sim.args + " --out " + shellQuote(dir + "/T0.json"));
  EXPECT_EQ(r.status, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("scan_00.xyz"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/T0.json"));

  // The guess: the truth turned by 2 degrees and shifted by 17 mm.
  Eigen::Isometry3d g = sim.truth;
  g.linear() = Eigen::AngleAxisd(2 * M_PI / 180, Eigen::Vector3d::UnitY()) * g.linear();
  g.translation() += Eigen::Vector3d(10, -10, 10);
  const Eigen::AngleAxisd aa(g.rotation());
  const Eigen::Vector3d rv = aa.axis() * aa.angle() * 180 / M_PI;
  char guess[200];
  std::snprintf(guess, sizeof(guess), " --guess %.6f,%.6f,%.6f,%.6f,%.6f,%.6f", rv.x(), rv.y(), rv.z(),
                g.translation().x(), g.translation().y(), g.translation().z());
  r = runCli("calib-laser" + sim.args + guess + " --out " + shellQuote(dir + "/T.json") + " --json " +
             shellQuote(dir + "/r.json"));
  ASSERT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("warning: near-degenerate data"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("DEGENERATE"), std::string::npos) << r.out;
  const auto T = readJson(dir + "/T.json");
  EXPECT_NE(T.value("warning", "").find("near-degenerate"), std::string::npos);
  EXPECT_GT(T["weakest_sigma"].get<double>(), 0);
  const auto rep = readJson(dir + "/r.json");
  EXPECT_EQ(rep["summary"]["status"], "failed");
  EXPECT_EQ(rep["summary"]["warnings"].size(), 2u);  // near-degenerate, and the failed check
  EXPECT_LT(rep["summary"]["fraction_inside"].get<double>(), 0.5);
  EXPECT_TRUE(rep["summary"]["degenerate"].get<bool>());

  r = runCli("calib-laser" + sim.args + guess + " --strict --out " + shellQuote(dir + "/T2.json"));
  EXPECT_EQ(r.status, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("--strict"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/T2.json"));
}

// The same degenerate set-up with the simulator's default scan window: started from the exact
// transform, the solver drifts along the weak direction until none of the board's laser points
// project onto the board. That result must not look like a success: exit 1, status failed,
// the transform file written and marked.
TEST(CliCalibLaser, ATransformThatMissesTheBoardIsAFailure) {
  const std::string dir = tempDir("cli_laser_missed");
  BoardScanOptions o;
  o.parallel = true;
  o.min_tilt_deg = o.max_tilt_deg = 20;
  const Simulated sim = simulated(o, dir + "/data");
  const Eigen::AngleAxisd aa(sim.truth.rotation());
  const Eigen::Vector3d rv = aa.axis() * aa.angle() * 180 / M_PI;
  char guess[200];
  std::snprintf(guess, sizeof(guess), " --guess %.6f,%.6f,%.6f,%.6f,%.6f,%.6f", rv.x(), rv.y(), rv.z(),
                sim.truth.translation().x(), sim.truth.translation().y(), sim.truth.translation().z());
  auto r = runCli("calib-laser" + sim.args + guess + " --out " + shellQuote(dir + "/T.json") + " --json " +
                  shellQuote(dir + "/r.json"));
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("failed: only"), std::string::npos) << r.err;
  const auto rep = readJson(dir + "/r.json");
  EXPECT_EQ(rep["summary"]["status"], "failed");
  EXPECT_LT(rep["summary"]["fraction_inside"].get<double>(), 0.5);
  EXPECT_NE(readJson(dir + "/T.json").value("failed", "").find("board outline"), std::string::npos);
}

TEST(CliCalibLaser, SimulateLaserBoardWritesTheSetCalibLaserReads) {
  // `vdbscan simulate laser-board` writes the library simulator's set: the same points (the
  // .xyz files at 9 significant digits) and the exact transform in truth.json; bad flags exit 2.
  const std::string dir = tempDir("cli_laser_simulate");
  auto r = runCli("simulate laser-board --board-poses 3 --board-seed 7 --out " + shellQuote(dir + "/set"));
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  BoardScanOptions o;
  o.poses = 3;
  o.seed = 7;
  const BoardScans set = simulateBoardScans(o);
  for (int k = 0; k < 3; ++k) {
    const auto pts = readPointFile(dir + "/set/scan_0" + std::to_string(k) + ".xyz");
    ASSERT_EQ(pts.size(), set.scans[k].size());
    for (std::size_t i = 0; i < pts.size(); i += 97) EXPECT_LT((pts[i] - set.scans[k][i]).norm(), 1e-5);
    EXPECT_TRUE(fs::exists(dir + "/set/image_0" + std::to_string(k) + ".png"));
  }
  const auto truth = readJson(dir + "/set/truth.json");
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(truth["cam_from_laser"][i][3].get<double>(), set.cam_from_laser.translation()[i], 1e-12);
  EXPECT_TRUE(fs::exists(dir + "/set/intrinsics.yml"));
  r = runCli("simulate laser-board --range-noise -1 --out " + shellQuote(dir + "/bad"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--range-noise"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/bad"));
}

TEST(CliCalibLaser, BadInput) {
  const std::string dir = tempDir("cli_laser_bad");
  {
    std::ofstream(dir + "/a.log") << "1000\n1000\n1000\n";
    std::ofstream(dir + "/k.txt") << "K = [1 0 0; 0 1 0];\n";
  }
  // Counts differ.
  auto r =
      runCli("calib-laser --scans " + shellQuote(dir + "/a.log") + " --images x.png y.png --intrinsics " +
             shellQuote(dir + "/k.txt") + " --board 8x5 --square 100 --out " + shellQuote(dir + "/T.json"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("1 scans but 2 images"), std::string::npos) << r.err;
  // A missing image is named.
  r = runCli("calib-laser --scans " + shellQuote(dir + "/a.log") + " --images " +
             shellQuote(dir + "/none.png") + " --intrinsics " + shellQuote(dir + "/k.txt") +
             " --board 8x5 --square 100 --out " + shellQuote(dir + "/T.json"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("none.png"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/T.json"));
}

}  // namespace
}  // namespace vdbscan::test
