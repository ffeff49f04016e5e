// `vdbscan calib-laser` end to end on the TAPAS data (skipped without it), and the errors a
// user meets first.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"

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

TEST(CliCalibLaser, PointFilesNeedAGuess) {
  VDBSCAN_REQUIRE_DATA(d, "tapas-laser-camera");
  // .xyz scans carry no profile to find the board in: refused without --guess, by name.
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
  EXPECT_NE(r.err.find("s0.xyz: a point-file scan needs an initial guess"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/T.json"));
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
