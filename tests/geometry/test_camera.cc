#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {
namespace {

// A random but plausible camera: focal lengths 400..1200 px, small skew, principal point near
// the image centre, any orientation, looking at the origin from 2..6 units.
Camera randomCamera(std::mt19937& rng, int width = 640, int height = 480, const Distortion& d = {}) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = 800 + 400 * u(rng);
  K(1, 1) = K(0, 0) * (1.0 + 0.05 * u(rng));
  K(0, 1) = 2.0 * u(rng);
  K(0, 2) = width / 2.0 + 20 * u(rng);
  K(1, 2) = height / 2.0 + 20 * u(rng);
  const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() = Eigen::AngleAxisd(M_PI * u(rng), axis).toRotationMatrix();
  cam_from_world.translation() = Eigen::Vector3d(0.3 * u(rng), 0.3 * u(rng), 4.0 + 2.0 * u(rng));
  return Camera(K, cam_from_world, width, height, d);
}

const Distortion kBarrel{-0.28, 0.09, 0.0012, -0.0008, -0.01};
const Distortion kPincushion{0.15, 0.02, -0.001, 0.0015, 0.0};

TEST(Distortion, UndistortInvertsDistort) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const Distortion& d : {kBarrel, kPincushion, Distortion{0, 0, 0.01, -0.02, 0}}) {
    double worst = 0;
    // |x|, |y| <= 0.45: a 640x480 image with f = 800 px reaches 0.4 x 0.3 (corner 0.5), and the
    // barrel model stays monotonic well beyond.
    for (int i = 0; i < 2000; ++i) {
      const Eigen::Vector2d p(0.45 * u(rng), 0.45 * u(rng));
      worst = std::max(worst, (d.undistort(d.distort(p)) - p).norm());
    }
    EXPECT_LT(worst, 1e-10);
  }
  Distortion none;
  const Eigen::Vector2d p(0.3, -0.2);
  EXPECT_EQ(none.distort(p), p);
  EXPECT_EQ(none.undistort(p), p);
}

TEST(Distortion, KnownValue) {
  // r^2 = 0.25 for (0.3, 0.4); radial = 1 + k1 r^2 = 0.975 with k1 = -0.1.
  Distortion d;
  d.k1 = -0.1;
  const Eigen::Vector2d out = d.distort(Eigen::Vector2d(0.3, 0.4));
  EXPECT_NEAR(out.x(), 0.3 * 0.975, 1e-15);
  EXPECT_NEAR(out.y(), 0.4 * 0.975, 1e-15);
}

TEST(Camera, ProjectUnprojectRoundTrip) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const Distortion& d : {Distortion{}, kBarrel, kPincushion}) {
    double worst_px = 0, worst_pt = 0;
    for (int c = 0; c < 20; ++c) {
      const Camera cam = randomCamera(rng, 640, 480, d);
      for (int i = 0; i < 200; ++i) {
        const Eigen::Vector2d pixel(-0.5 + 640 * (0.5 + 0.5 * u(rng)), -0.5 + 480 * (0.5 + 0.5 * u(rng)));
        const double depth = 1.0 + 9.0 * (0.5 + 0.5 * u(rng));
        const Eigen::Vector3d x = cam.unproject(pixel, depth);
        Eigen::Vector2d back;
        ASSERT_TRUE(cam.project(x, &back));
        worst_px = std::max(worst_px, (back - pixel).norm());
        EXPECT_NEAR((cam.camFromWorld() * x).z(), depth, 1e-9 * depth);
        const Eigen::Vector3d again = cam.unproject(cam.project(x), depth);
        worst_pt = std::max(worst_pt, (again - x).norm() / depth);
      }
    }
    EXPECT_LT(worst_px, 1e-9) << "pixels";
    EXPECT_LT(worst_pt, 1e-9) << "points (relative to depth)";
  }
}

// OpenCV's own implementation of the same model is the independent reference (it has no skew).
TEST(Camera, ProjectMatchesOpenCV) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0;
  for (const Distortion& d : {kBarrel, kPincushion}) {
    for (int c = 0; c < 10; ++c) {
      Camera cam = randomCamera(rng, 640, 480, d);
      Eigen::Matrix3d K = cam.K();
      K(0, 1) = 0;
      cam = Camera(K, cam.camFromWorld(), 640, 480, d);
      std::vector<cv::Point3d> points;
      for (int i = 0; i < 100; ++i) {
        points.emplace_back(cv::Point3d(0.8 * u(rng), 0.6 * u(rng), 0.8 * u(rng)));
      }
      cv::Mat R(3, 3, CV_64F), rvec, tvec(3, 1, CV_64F), Kcv(3, 3, CV_64F);
      for (int r = 0; r < 3; ++r) {
        tvec.at<double>(r) = cam.camFromWorld().translation()(r);
        for (int k = 0; k < 3; ++k) {
          R.at<double>(r, k) = cam.camFromWorld().linear()(r, k);
          Kcv.at<double>(r, k) = K(r, k);
        }
      }
      cv::Rodrigues(R, rvec);
      const std::vector<double> dist = {d.k1, d.k2, d.p1, d.p2, d.k3};
      std::vector<cv::Point2d> pixels;
      cv::projectPoints(points, rvec, tvec, Kcv, dist, pixels);
      for (size_t i = 0; i < points.size(); ++i) {
        const Eigen::Vector2d ours = cam.project(Eigen::Vector3d(points[i].x, points[i].y, points[i].z));
        worst = std::max(worst, (ours - Eigen::Vector2d(pixels[i].x, pixels[i].y)).norm());
      }
    }
  }
  // Measured 6e-13 px; the Rodrigues round trip of R is the main difference.
  EXPECT_LT(worst, 1e-9);
}

TEST(Camera, ProjectionMatrixAgreesWithProject) {
  std::mt19937 rng(3);
  const Camera cam = randomCamera(rng);
  const Matrix34d P = cam.projectionMatrix();
  const Eigen::Vector3d x(0.1, -0.2, 0.3);
  const Eigen::Vector3d h = P * x.homogeneous();
  EXPECT_LT((h.hnormalized() - cam.project(x)).norm(), 1e-9);
  // The optical axis projects onto the principal point.
  EXPECT_LT(
      (cam.project(cam.center() + 2.5 * cam.viewDirection()) - Eigen::Vector2d(cam.cx(), cam.cy())).norm(),
      1e-9);
  EXPECT_LT((cam.camFromWorld() * cam.center()).norm(), 1e-12);
}

TEST(Camera, RayThroughPixel) {
  std::mt19937 rng(5);
  const Camera cam = randomCamera(rng, 640, 480, kBarrel);
  const Eigen::Vector2d pixel(12.25, 400.5);
  const Ray r = cam.ray(pixel);
  EXPECT_NEAR(r.direction.norm(), 1.0, 1e-15);
  EXPECT_LT((r.origin - cam.center()).norm(), 1e-15);
  for (double t : {0.5, 3.0, 40.0}) EXPECT_LT((cam.project(r.at(t)) - pixel).norm(), 1e-9);
}

TEST(Camera, PointBehindIsRejected) {
  std::mt19937 rng(9);
  const Camera cam = randomCamera(rng);
  Eigen::Vector2d pixel(-7, -7);
  EXPECT_FALSE(cam.project(cam.center() - 2.0 * cam.viewDirection(), &pixel));
  EXPECT_EQ(pixel, Eigen::Vector2d(-7, -7)) << "pixel must be left unset";
  EXPECT_FALSE(cam.project(cam.center(), &pixel)) << "z = 0 is not in front";
  EXPECT_TRUE(cam.project(cam.center() + 2.0 * cam.viewDirection(), &pixel));
}

TEST(Camera, InImageUsesPixelCentres) {
  Camera cam(Eigen::Matrix3d::Identity(), Eigen::Isometry3d::Identity(), 4, 3);
  EXPECT_TRUE(cam.inImage({-0.5, -0.5}));
  EXPECT_TRUE(cam.inImage({3.49, 2.49}));
  EXPECT_FALSE(cam.inImage({3.5, 0}));
  EXPECT_FALSE(cam.inImage({0, 2.5}));
  EXPECT_FALSE(cam.inImage({-0.51, 0}));
}

TEST(Camera, ConstructorRejectsBadInput) {
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  EXPECT_THROW(Camera(K, I, 0, 10), InputError);
  EXPECT_THROW(Camera(K, I, 10, -1), InputError);
  K(1, 1) = -1;
  EXPECT_THROW(Camera(K, I, 10, 10), InputError);
  K(1, 1) = 1;
  K(2, 2) = 2;
  EXPECT_THROW(Camera(K, I, 10, 10), InputError);
}

TEST(Camera, FromProjectionMatrixRecoversKRt) {
  std::mt19937 rng(13);
  double worst_K = 0, worst_R = 0, worst_t = 0;
  for (int c = 0; c < 200; ++c) {
    const Camera truth = randomCamera(rng);
    for (double s : {1.0, 1e-4, 3e5, -1.0, -0.02, -750.0}) {
      const Camera got = Camera::fromProjectionMatrix(s * truth.projectionMatrix(), 640, 480);
      worst_K = std::max(worst_K, (got.K() - truth.K()).norm() / truth.K().norm());
      worst_R = std::max(worst_R, (got.camFromWorld().linear() - truth.camFromWorld().linear()).norm());
      worst_t =
          std::max(worst_t, (got.camFromWorld().translation() - truth.camFromWorld().translation()).norm() /
                                truth.camFromWorld().translation().norm());
      EXPECT_GT(got.fx(), 0);
      EXPECT_GT(got.fy(), 0);
      EXPECT_EQ(got.K()(2, 2), 1.0);
      EXPECT_NEAR(got.camFromWorld().linear().determinant(), 1.0, 1e-12);
      EXPECT_EQ(got.width(), 640);
      EXPECT_EQ(got.height(), 480);
    }
  }
  EXPECT_LT(worst_K, 1e-9);
  EXPECT_LT(worst_R, 1e-9);
  EXPECT_LT(worst_t, 1e-9);
}

TEST(Camera, FromProjectionMatrixRejectsSingular) {
  Matrix34d P = Matrix34d::Zero();
  EXPECT_THROW(Camera::fromProjectionMatrix(P, 10, 10), InputError);
  P << 1, 2, 3, 4,  //
      2, 4, 6, 1,   // row 2 = 2 x row 1 in the left block: rank 2
      0, 0, 1, 1;
  EXPECT_THROW(Camera::fromProjectionMatrix(P, 10, 10), InputError);
  P(0, 0) = std::nan("");
  EXPECT_THROW(Camera::fromProjectionMatrix(P, 10, 10), InputError);
}

// Every pixel's ray, at near and far depths, lies inside all four side planes; corner rays lie
// on two of them (the planes are tight, not merely conservative).
TEST(Camera, FrustumPlanesContainEveryPixelRay) {
  std::mt19937 rng(17);
  for (const Distortion& d : {Distortion{}, kBarrel, kPincushion}) {
    const Camera cam = randomCamera(rng, 160, 120, d);
    const auto planes = cam.frustumPlanes();
    for (const Plane& p : planes) EXPECT_NEAR(p.normal.norm(), 1.0, 1e-12);
    double worst = 0;
    for (int y = 0; y < 120; ++y) {
      for (int x = 0; x < 160; ++x) {
        for (double depth : {0.05, 1.0, 30.0}) {
          const Eigen::Vector3d point = cam.unproject(Eigen::Vector2d(x, y), depth);
          for (const Plane& p : planes) worst = std::min(worst, p.signedDistance(point) / depth);
        }
      }
    }
    EXPECT_GE(worst, -1e-12);
    const Eigen::Vector3d corner = cam.unproject(Eigen::Vector2d(-0.5, -0.5), 1.0);
    int on = 0;
    for (const Plane& p : planes) on += std::abs(p.signedDistance(corner)) < 1e-9;
    if (d.isZero()) {
      EXPECT_EQ(on, 2);
    }
    // A point far outside the image is outside some plane.
    const Eigen::Vector3d outside = cam.unproject(Eigen::Vector2d(-60.0, 60.0), 1.0);
    double lowest = 1;
    for (const Plane& p : planes) lowest = std::min(lowest, p.signedDistance(outside));
    EXPECT_LT(lowest, 0);
  }
}

TEST(Camera, FrustumPlanesAreTightWithoutDistortion) {
  std::mt19937 rng(19);
  const Camera cam = randomCamera(rng, 64, 48);
  const auto planes = cam.frustumPlanes();
  // Half a pixel beyond each border, the ray leaves exactly one plane.
  for (const Eigen::Vector2d& px : {Eigen::Vector2d(-1.0, 20), Eigen::Vector2d(64.0, 20),
                                    Eigen::Vector2d(30, -1.0), Eigen::Vector2d(30, 48.0)}) {
    int outside = 0;
    for (const Plane& p : planes) outside += p.signedDistance(cam.unproject(px, 2.0)) < 0;
    EXPECT_EQ(outside, 1) << px.transpose();
  }
}

}  // namespace
}  // namespace vdbscan

namespace vdbscan {
namespace {

TEST(Camera, LookAtPointsTheAxisAtTheTargetWithUpUp) {
  Eigen::Matrix3d K;
  K << 500, 0, 319.5, 0, 500, 239.5, 0, 0, 1;
  const Eigen::Vector3d centre(1, -2, 0.5), target(0.1, 0.2, -0.3), up(0, 0, 1);
  const Camera cam = Camera::lookAt(centre, target, up, K, 640, 480);
  EXPECT_LT((cam.center() - centre).norm(), 1e-12);
  EXPECT_LT((cam.viewDirection() - (target - centre).normalized()).norm(), 1e-12);
  EXPECT_LT((cam.project(target) - Eigen::Vector2d(319.5, 239.5)).norm(),
            1e-9);  // target at the principal point
  // A point above the target images above it (smaller v), one to the camera's right to the right.
  EXPECT_LT(cam.project(target + 0.1 * up).y(), 239.5);
  const Eigen::Vector3d right = (target - centre).cross(up).normalized();
  EXPECT_GT(cam.project(target + 0.1 * right).x(), 319.5);
  EXPECT_NEAR(cam.camFromWorld().linear().determinant(), 1.0, 1e-12);
  EXPECT_THROW(Camera::lookAt(centre, centre, up, K, 640, 480), InputError);
  EXPECT_THROW(Camera::lookAt(Eigen::Vector3d(0, 0, 2), Eigen::Vector3d::Zero(), up, K, 640, 480),
               InputError);
}

}  // namespace
}  // namespace vdbscan
