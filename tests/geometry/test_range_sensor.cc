// The depth camera's footprint encloses the pixels of every point of a box (with and without
// distortion) and shrinks with the box; so does the stripe scanner's, with the exact range
// interval of the box; fan readings unproject and project back; rigid poses are checked.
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

DepthImage testStripe() {
  DepthImage s;
  s.model = RangeModel::Stripe;
  s.fan.angle_step = 0.25 * M_PI / 180;
  s.fan.angle0 = -0.5 * 199 * s.fan.angle_step;  // 200 columns over 50 degrees
  s.fan.pitch = 0.002;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, -2, 1).normalized()).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(0.1, -0.2, 0.05);
  s.camera = Camera(Eigen::Matrix3d::Identity(), pose, 200, 150);
  s.depth.assign(200 * 150, 0.5f);
  s.name = "stripe";
  return s;
}

TEST(StripeFootprint, EnclosesEveryPointOfTheBoxWithItsExactRangeAndNests) {
  const DepthImage img = testStripe();
  img.validate();
  const RangeFootprint fp(img);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.25, 0.25), y(-0.05, 0.35), z(0.2, 0.8), s(0.005, 0.1), t(0, 1);
  int checked = 0;
  double worst_near = 0;
  for (int trial = 0; trial < 300; ++trial) {
    // A parallelepiped: an axis-aligned box turned in the sensor frame.
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(u(rng) * 4, Eigen::Vector3d(u(rng), u(rng), 1).normalized()).toRotationMatrix();
    const Eigen::Vector3d c0(u(rng), y(rng), z(rng));
    const Eigen::Vector3d e(s(rng), s(rng), s(rng));
    Eigen::Vector3d c[8], sub[8];
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d f(k & 1 ? 1 : 0, k & 2 ? 1 : 0, k & 4 ? 1 : 0);
      c[k] = c0 + R * f.cwiseProduct(e);
      sub[k] = c0 + R * (0.5 * f).cwiseProduct(e);
    }
    const RangeBox b = fp.box(c);
    if (b.place != RangeBox::Place::InView) continue;
    const RangeBox bs = fp.box(sub);
    if (!bs.rect.empty()) {  // a sub-box: a rectangle and a range interval inside the box's
      EXPECT_GE(bs.rect.i0, b.rect.i0);
      EXPECT_LE(bs.rect.i1, b.rect.i1);
      EXPECT_GE(bs.rect.j0, b.rect.j0);
      EXPECT_LE(bs.rect.j1, b.rect.j1);
      EXPECT_GE(bs.near, b.near - 1e-12);
      EXPECT_LE(bs.far, b.far + 1e-12);
    }
    double lo = 1e300;
    for (int p = 0; p < 300; ++p) {
      const Eigen::Vector3d x = c0 + R * Eigen::Vector3d(t(rng), t(rng), t(rng)).cwiseProduct(e);
      Eigen::Vector2d px;
      double range = 0;
      ASSERT_TRUE(img.project(img.camera.worldFromCam() * x, &px, &range));
      EXPECT_GE(range, b.near - 1e-12);
      EXPECT_LE(range, b.far + 1e-12);
      lo = std::min(lo, range);
      const int i = static_cast<int>(std::floor(px.x() + 0.5)),
                j = static_cast<int>(std::floor(px.y() + 0.5));
      if (i < 0 || j < 0 || i >= img.width() || j >= img.height()) {
        EXPECT_TRUE(b.rect.clipped);
        continue;
      }
      EXPECT_TRUE(i >= b.rect.i0 && i <= b.rect.i1 && j >= b.rect.j0 && j <= b.rect.j1) << "trial " << trial;
      ++checked;
    }
    // The nearest point lies on the surface: sample the six faces finely.
    for (int f = 0; f < 6; ++f) {
      for (int a = 0; a <= 30; ++a) {
        for (int q = 0; q <= 30; ++q) {
          Eigen::Vector3d w;
          w[f / 2] = f % 2;
          w[(f / 2 + 1) % 3] = a / 30.0;
          w[(f / 2 + 2) % 3] = q / 30.0;
          const Eigen::Vector3d x = c0 + R * w.cwiseProduct(e);
          lo = std::min(lo, std::hypot(x.x(), x.z()));
        }
      }
    }
    EXPECT_GE(lo, b.near - 1e-12);
    worst_near = std::max(worst_near, (lo - b.near) / e.maxCoeff());
  }
  EXPECT_GT(checked, 20000);
  // `near` is the box's distance from the y axis, not a loose bound: a 31 x 31 grid on each face
  // comes within 1/30 of the box's size of it.
  EXPECT_LT(worst_near, 1.0 / 30);
}

TEST(StripeFootprint, ReadingsUnprojectAndProjectBackAndLineScansSplitIntoProfiles) {
  DepthImage img = testStripe();
  for (int j : {0, 17, 149}) {
    for (int i : {0, 99, 199}) {
      const Eigen::Vector3d p = img.point(i, j, 0.43);
      Eigen::Vector2d px;
      double range = 0;
      ASSERT_TRUE(img.project(p, &px, &range));
      EXPECT_NEAR(px.x(), i, 1e-9);
      EXPECT_NEAR(px.y(), j, 1e-9);
      EXPECT_NEAR(range, 0.43, 1e-12);
      // The reading is the distance along the ray from the row's origin.
      EXPECT_NEAR((p - img.point(i, j, 0.0)).norm(), 0.43, 1e-12);
    }
  }
  // A line scan: each row its own pose; rangeViews gives one single-row stripe per profile.
  DepthImage line = img;
  line.model = RangeModel::Line;
  for (int j = 0; j < line.height(); ++j) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = Eigen::AngleAxisd(0.01 * j, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    line.fan.profiles.push_back(pose);
  }
  line.validate();
  const std::vector<DepthImage> rows = rangeViews(line);
  ASSERT_EQ(rows.size(), 150u);
  EXPECT_EQ(rows[17].height(), 1);
  EXPECT_LT((rows[17].point(12, 0, 0.3) - line.point(12, 17, 0.3)).norm(), 1e-12);
  line.fan.profiles.pop_back();
  EXPECT_NE(test::inputErrorOf([&] { line.validate(); }).find("149 profile poses for 150 profiles"),
            std::string::npos);
  img.fan.angle0 = -1.6;
  EXPECT_NE(test::inputErrorOf([&] { img.validate(); }).find("within 90 degrees"), std::string::npos);
  img = testStripe();
  img.fan.pitch = 0;
  EXPECT_NE(test::inputErrorOf([&] { img.validate(); }).find("pitch must be > 0"), std::string::npos);
}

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
