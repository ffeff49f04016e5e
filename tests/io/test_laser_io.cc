// Laser scan and intrinsics files (io/laser_io.h): values read back exactly, bad files
// refused with the file (and line) named.
#include <gtest/gtest.h>

#include <fstream>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {
namespace {

std::string write(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  writeTextAtomically(path, text);
  return path;
}

TEST(LaserIo, HokuyoLog) {
  const std::string dir = test::tempDir("laser_io");
  const RangeProfile p = readHokuyoLog(write(dir, "000_hokuyo.log", "1000\n\n2000\r\n0\n1500\n"));
  ASSERT_EQ(p.size(), 4);
  EXPECT_EQ(p.name, "000_hokuyo");
  EXPECT_DOUBLE_EQ(p.ranges[1], 2000);
  EXPECT_NEAR(p.angles[3], 0.75 * M_PI / 180.0, 1e-15);
  // Beam 1 at 0.25 degrees: r (cos, sin, 0).
  EXPECT_NEAR((p.point(1) - 2000 * Eigen::Vector3d(std::cos(M_PI / 720), std::sin(M_PI / 720), 0)).norm(), 0,
              1e-9);
  const LaserScan s = readLaserScan(dir + "/000_hokuyo.log");
  EXPECT_EQ(s.points_in_laser.size(), 3u);  // the 0 (no return) is left out
  EXPECT_NE(
      test::inputErrorOf([&] { readHokuyoLog(write(dir, "bad.log", "1000\n12x\n")); }).find("bad.log:2"),
      std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { readHokuyoLog(write(dir, "neg.log", "1\n2\n-3\n")); }).find("neg.log:3"),
            std::string::npos);
  EXPECT_THROW(readHokuyoLog(dir + "/missing.log"), IoError);
}

TEST(LaserIo, WrittenPointFilesReadBack) {
  // writePointFile at 9 significant digits: each coordinate back within 5e-9 of its magnitude
  // (half a unit of the 9th digit); other extensions are refused by name.
  const std::string dir = test::tempDir("laser_io_write");
  const std::vector<Eigen::Vector3d> pts = {{1234.56789012, -0.000123456789, 3e5}, {-1.5, 2.25, -1e-3}};
  writePointFile(dir + "/p.xyz", pts);
  const auto back = readPointFile(dir + "/p.xyz");
  ASSERT_EQ(back.size(), pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(back[i][k], pts[i][k], 5e-9 * std::abs(pts[i][k])) << i << "," << k;
  EXPECT_NE(test::inputErrorOf([&] { writePointFile(dir + "/p.ply", pts); }).find("p.ply"),
            std::string::npos);
}

TEST(LaserIo, PointFiles) {
  const std::string dir = test::tempDir("laser_io_pts");
  const auto xyz = readPointFile(write(dir, "a.xyz", "# scan\n1 2 3\n4 5 6 255 0 0\n\n"));
  ASSERT_EQ(xyz.size(), 2u);
  EXPECT_EQ(xyz[1], Eigen::Vector3d(4, 5, 6));
  EXPECT_NE(test::inputErrorOf([&] { readPointFile(write(dir, "b.xyz", "1 2\n")); }).find("b.xyz:1"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              readLaserScan(write(dir, "c.csv", "1,2,3\n"));
            }).find("unknown scan extension"),
            std::string::npos);
  Mesh m;
  m.vertices = {{1, 2, 3}, {-1, 0.5, 7}, {0, 0, 1}};
  m.triangles = {{0, 1, 2}};
  writeMesh(dir + "/p.ply", m);
  const auto ply = readLaserScan(dir + "/p.ply");
  EXPECT_FALSE(ply.profile.has_value());
  ASSERT_EQ(ply.points_in_laser.size(), 3u);
  EXPECT_EQ(ply.points_in_laser[1], Eigen::Vector3d(-1, 0.5, 7));
}

TEST(LaserIo, BouguetIntrinsics) {
  const std::string dir = test::tempDir("laser_io_k");
  // The TAPAS file's layout.
  const std::string path = write(dir, "camera_intrinsics.txt",
                                 "K = [ 646.3459 0 312.5318;\n 0 645.6505 244.9611;\n 0 0 1.0000];\n\n"
                                 "kc = [ -0.0023 ; 0.0420 ; -0.00028 ; 0.00128 ; 0.0 ]';");
  const Camera c = readBouguetIntrinsics(path, 640, 480);
  EXPECT_DOUBLE_EQ(c.fx(), 646.3459);
  EXPECT_DOUBLE_EQ(c.cy(), 244.9611);
  EXPECT_DOUBLE_EQ(c.distortion().k2, 0.0420);
  EXPECT_DOUBLE_EQ(c.distortion().p2, 0.00128);
  EXPECT_EQ(c.width(), 640);
  EXPECT_DOUBLE_EQ(readBouguetIntrinsics(path, 640, 480, true).cx(), 311.5318);
  EXPECT_NE(test::inputErrorOf([&] {
              readBouguetIntrinsics(write(dir, "k.txt", "K = [1 0 0; 0 1 0];"), 640, 480);
            }).find("K has 6 numbers"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              readBouguetIntrinsics(write(dir, "n.txt", "kc = [0 0 0 0 0];"), 640, 480);
            }).find("n.txt: no 'K = [ ... ]'"),
            std::string::npos);
}

TEST(LaserIo, TapasFilesRead) {
  VDBSCAN_REQUIRE_DATA(dir, "tapas-laser-camera");
  // The data README: 721 ranges, 0 to 180 degrees in 0.25 degree steps, mm.
  const RangeProfile p = readHokuyoLog(dir + "/000_hokuyo.log");
  EXPECT_EQ(p.size(), 721);
  EXPECT_NEAR(p.angles.back(), M_PI, 1e-12);
  const Camera c = readBouguetIntrinsics(dir + "/camera_intrinsics.txt", 640, 480);
  EXPECT_NEAR(c.fx(), 646.346, 1e-3);
  EXPECT_NEAR(c.distortion().k2, 0.042019, 1e-6);
}

TEST(LaserIo, BouguetIntrinsicsLongBracketIsLinear) {
  // ~1 MB inside "K = [": std::regex recursed once per character there (GCC) and overflowed
  // the stack; the plain parser reads it and counts the numbers.
  const std::string dir = test::tempDir("laser_io_long");
  std::string body = "K = [";
  for (int n = 0; n < 200000; ++n) body += " 1.0;";
  body += "]";
  EXPECT_NE(test::inputErrorOf([&] {
              readBouguetIntrinsics(write(dir, "long.txt", body), 640, 480);
            }).find("K has 200000 numbers, expected 9"),
            std::string::npos);
  // An unclosed bracket over a long file: refused, not a search that backtracks.
  EXPECT_NE(test::inputErrorOf([&] {
              readBouguetIntrinsics(write(dir, "open.txt", "K = [" + std::string(1000000, ' ')), 640, 480);
            }).find("no 'K = [ ... ]'"),
            std::string::npos);
  // Names are whole words: "myK = [...]" is not K, and "kc" is optional.
  const Camera c = readBouguetIntrinsics(
      write(dir, "w.txt", "myK = [1 2 3];\nK=[ 500 0 320; 0 500 240; 0 0 1 ]\nkcx = [9];"), 640, 480);
  EXPECT_DOUBLE_EQ(c.fx(), 500.0);
  EXPECT_DOUBLE_EQ(c.distortion().k1, 0.0);
}

TEST(LaserIo, PointFileNumbersAreWholeTokens) {
  // "3abc" was read as 3.
  const std::string dir = test::tempDir("laser_io_tokens");
  for (const char* bad : {"3abc 1 2\n", "1 2 3e\n", "1 0x 2\n", "nan 1 2\n", "1 2 1e999\n"}) {
    EXPECT_NE(test::inputErrorOf([&] { readPointFile(write(dir, "t.xyz", bad)); }).find("t.xyz:1"),
              std::string::npos)
        << bad;
  }
}

}  // namespace
}  // namespace vdbscan
