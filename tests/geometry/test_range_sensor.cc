// The depth camera's footprint encloses the pixels of every point of a box (with and without
// distortion) and shrinks with the box; rigid poses are checked.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "support/test_support.h"
#include "vdbscan/geometry/range_sensor.h"

namespace vdbscan {
namespace {

Camera testCamera(const Distortion& d) {
  Eigen::Matrix3d K;
  K << 300, 0.5, 160, 0, 310, 120, 0, 0, 1;
  return Camera(K, Eigen::Isometry3d::Identity(), 320, 240, d);
}

class Footprint : public ::testing::TestWithParam<bool> {};

TEST_P(Footprint, EnclosesEveryPointOfTheBoxAndNestsForSubBoxes) {
  const Camera cam = testCamera(GetParam() ? Distortion{-0.2, 0.05, 0.001, -0.002, 0.0} : Distortion{});
  const DepthFootprint fp(cam);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.4, 0.4), z(0.8, 1.5), s(0.01, 0.2);
  int checked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d lo(u(rng), u(rng), z(rng));
    const Eigen::Vector3d hi = lo + Eigen::Vector3d(s(rng), s(rng), s(rng));
    Eigen::Vector3d c[8];
    for (int k = 0; k < 8; ++k)
      c[k] = Eigen::Vector3d(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z());
    const PixelRect r = fp.rect(c, 8);
    // A sub-box gets a rectangle inside the box's.
    Eigen::Vector3d sub[8];
    const Eigen::Vector3d mid = 0.5 * (lo + hi);
    for (int k = 0; k < 8; ++k)
      sub[k] = Eigen::Vector3d(k & 1 ? mid.x() : lo.x(), k & 2 ? mid.y() : lo.y(), k & 4 ? mid.z() : lo.z());
    const PixelRect rs = fp.rect(sub, 8);
    if (!rs.empty()) {
      EXPECT_GE(rs.i0, r.i0);
      EXPECT_LE(rs.i1, r.i1);
      EXPECT_GE(rs.j0, r.j0);
      EXPECT_LE(rs.j1, r.j1);
    }
    std::uniform_real_distribution<double> t(0, 1);
    for (int p = 0; p < 200; ++p) {
      const Eigen::Vector3d x = lo + Eigen::Vector3d(t(rng), t(rng), t(rng)).cwiseProduct(hi - lo);
      const Eigen::Vector2d px = cam.project(x);  // camera frame = world frame here
      if (!cam.inImage(px)) {
        EXPECT_TRUE(r.clipped);
        continue;
      }
      const int i = static_cast<int>(std::floor(px.x() + 0.5)),
                j = static_cast<int>(std::floor(px.y() + 0.5));
      EXPECT_TRUE(i >= r.i0 && i <= r.i1 && j >= r.j0 && j <= r.j1) << "trial " << trial;
      ++checked;
    }
  }
  EXPECT_GT(checked, 10000);
}

INSTANTIATE_TEST_SUITE_P(Lens, Footprint, ::testing::Values(false, true));

TEST(RangeSensor, RigidPosesAndDepthImagesAreChecked) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  m.block<3, 1>(0, 3) = Eigen::Vector3d(1, 2, 3);
  EXPECT_TRUE(rigidFromMatrix(m, "p").matrix().isApprox(m, 1e-12));
  Eigen::Matrix4d scaled = m;
  scaled.topLeftCorner<3, 3>() *= 1.01;
  EXPECT_NE(test::inputErrorOf([&] {
              rigidFromMatrix(scaled, "pose.txt");
            }).find("pose.txt: the pose's 3x3 block is not a rotation"),
            std::string::npos);
  Eigen::Matrix4d mirror = m;
  mirror.col(0) *= -1;
  EXPECT_NE(test::inputErrorOf([&] { rigidFromMatrix(mirror, "pose.txt"); }).find("not a rotation"),
            std::string::npos);
  Eigen::Matrix4d row = m;
  row(3, 0) = 0.5;
  EXPECT_NE(test::inputErrorOf([&] { rigidFromMatrix(row, "pose.txt"); }).find("bottom row"),
            std::string::npos);

  DepthImage img;
  img.camera = testCamera({});
  img.name = "scan.png";
  img.depth.assign(320 * 240, 1.0f);
  EXPECT_NO_THROW(img.validate());
  EXPECT_EQ(img.returns(), 320u * 240u);
  img.depth[320 * 2 + 7] = std::nanf("");
  EXPECT_NE(test::inputErrorOf([&] { img.validate(); }).find("scan.png: pixel (7, 2)"), std::string::npos);
  img.depth.resize(10);
  EXPECT_NE(test::inputErrorOf([&] { img.validate(); }).find("10 depth values"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
