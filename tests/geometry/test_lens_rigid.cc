// The shared lens model (geometry/lens.h) against OpenCV's projectPoints, and the rotation
// angle (geometry/rigid.h) against angle-axis constructions.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <random>

#include "support/test_support.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/geometry/lens.h"
#include "vdbscan/geometry/rigid.h"

namespace vdbscan {
namespace {

TEST(Lens, DistortAndPixelAgreeWithOpenCVIncludingSkew) {
  const double dist[5] = {-0.21, 0.09, 0.0012, -0.0007, 0.013};  // k1 k2 p1 p2 k3
  const double k[5] = {812.5, 790.25, 311.0, -40.5, 3.75};       // fx fy cx cy skew
  // cv::projectPoints ignores K(0,1): the distortion is compared with OpenCV without skew, the
  // pixel map with the full K (skew included) applied to the distorted point.
  cv::Mat K = (cv::Mat_<double>(3, 3) << k[0], 0, k[2], 0, k[1], k[3], 0, 0, 1);
  Eigen::Matrix3d Kfull;
  Kfull << k[0], k[4], k[2], 0, k[1], k[3], 0, 0, 1;
  cv::Mat D = (cv::Mat_<double>(5, 1) << dist[0], dist[1], dist[2], dist[3], dist[4]);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < 200; ++i) points.emplace_back(u(rng), u(rng), 1.0);
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, expected);
  for (std::size_t i = 0; i < points.size(); ++i) {
    double xd, yd, px, py;
    distortNormalized(dist, points[i].x, points[i].y, &xd, &yd);
    EXPECT_NEAR(k[0] * xd + k[2], expected[i].x, 1e-9);
    EXPECT_NEAR(k[1] * yd + k[3], expected[i].y, 1e-9);
    normalizedToPixel(k, xd, yd, &px, &py);
    const Eigen::Vector3d h = Kfull * Eigen::Vector3d(xd, yd, 1.0);
    EXPECT_NEAR(px, h.x(), 1e-9);
    EXPECT_NEAR(py, h.y(), 1e-9);
  }
}

TEST(Rigid, RotationAngleIsExactForSmallAndLargeAnglesAndIgnoresScale) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
  for (double deg : {1e-7, 0.01, 1.0, 45.0, 120.0, 179.9}) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix();
    EXPECT_NEAR(rotationAngleDeg(R), deg, 1e-9 * std::max(1.0, deg));
    EXPECT_NEAR(rotationAngleDeg(2.5 * R), deg, 1e-9 * std::max(1.0, deg));
    const Eigen::Matrix3d A = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    EXPECT_NEAR(rotationErrorDeg(A, A * R), deg, 1e-9 * std::max(1.0, deg));
  }
  EXPECT_EQ(rotationAngleDeg(Eigen::Matrix3d::Identity()), 0.0);
}

TEST(EigenJson, MatricesAreRowsAndReadBackWithErrorsNamingTheEntry) {
  Eigen::Matrix<double, 2, 3> m;
  m << 1, 2, 3, 4, 5, 6;
  const nlohmann::json j = matrixJson(m);
  EXPECT_EQ(j.dump(), "[[1.0,2.0,3.0],[4.0,5.0,6.0]]");
  EXPECT_EQ(matrixFromJson(j, 2, 3, "m"), Eigen::MatrixXd(m));
  EXPECT_EQ(vectorJson(Eigen::Vector3d(1, 2, 3)).dump(), "[1.0,2.0,3.0]");
  EXPECT_EQ(matrixJson(Eigen::Isometry3d::Identity()).size(), 4u);
  nlohmann::json bad = j;
  bad[1][2] = "x";
  EXPECT_NE(test::inputErrorOf([&] { matrixFromJson(bad, 2, 3, "cameras.json: R"); }).find("entry (1, 2)"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { matrixFromJson(j, 3, 3, "R"); }).find("3x3"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
