#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <string>

#include "vdbscan/core/error.h"
#include "vdbscan/synth/render.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// A camera at `centre` looking at `target`, image up along world +z.
Camera lookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target, double f, int w, int h,
              const Distortion& d = {}) {
  Eigen::Matrix3d K;
  K << f, 0, 0.5 * (w - 1), 0, f, 0.5 * (h - 1), 0, 0, 1;
  return Camera::lookAt(centre, target, Eigen::Vector3d::UnitZ(), K, w, h, d);
}

/// Exact area, in pixels, of the image of a sphere (centre `c` in camera coordinates, radius
/// R) under a pinhole without distortion: the cone of rays tangent to the sphere meets the
/// plane z = 1 in an ellipse m^T Q m = 0, Q = c c^T - (|c|^2 - R^2) I, whose area follows from
/// the conic's matrices; pixels scale it by fx * fy.
double sphereImageArea(const Eigen::Vector3d& c, double R, double fx, double fy) {
  const Eigen::Matrix3d Q = c * c.transpose() - (c.squaredNorm() - R * R) * Eigen::Matrix3d::Identity();
  // Q is negative definite in the image plane directions for a sphere wholly in front;
  // normalise the sign so that the 2x2 block is positive definite.
  const Eigen::Matrix3d M = -Q;
  const Eigen::Matrix2d A = M.topLeftCorner<2, 2>();
  return kPi * std::abs(M.determinant()) / std::pow(A.determinant(), 1.5) * fx * fy;
}

std::string sci(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

bool sameBits(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && a.isContinuous() && b.isContinuous() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

TEST(Render, SphereSilhouetteOnTheAxisIsTheCircleOfTheTangentCone) {
  SceneOptions o;
  o.resolution = 256;
  const RayCaster caster(makeScene("sphere", o));
  const double R = 0.05, d = 0.25, f = 600;
  const Camera cam = lookAt(Eigen::Vector3d(d, 0, 0), Eigen::Vector3d::Zero(), f, 320, 320);
  const cv::Mat mask = renderSilhouette(caster, cam);
  ASSERT_EQ(mask.type(), CV_8UC1);
  const double r_img = f * R / std::sqrt(d * d - R * R);
  const double expected = kPi * r_img * r_img;
  const double area = cv::countNonZero(mask);
  RecordProperty("relative_area_error", sci(area / expected - 1));
  EXPECT_NEAR(area, expected, 0.01 * expected) << "r_img " << r_img;
  // Only 0 and 255.
  EXPECT_EQ(cv::countNonZero(mask == 0) + cv::countNonZero(mask == 255), mask.rows * mask.cols);
  // Watertight traversal: no ray slips between the 65,000 triangles, so the disc has no
  // pin-holes (filling its outer contour adds nothing).
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  ASSERT_EQ(contours.size(), 1u);
  cv::Mat filled = cv::Mat::zeros(mask.size(), CV_8UC1);
  cv::drawContours(filled, contours, 0, cv::Scalar(255), cv::FILLED);
  EXPECT_EQ(cv::countNonZero(filled != mask), 0);
}

TEST(Render, OffAxisSphereSilhouetteIsTheExactEllipse) {
  SceneOptions o;
  o.resolution = 256;
  const RayCaster caster(makeScene("sphere", o));
  // Aim 35 degrees away from the sphere so its image is a clear ellipse near the border.
  const Eigen::Vector3d centre(0.3, -0.1, 0.08);
  const Eigen::Vector3d target(0.0, 0.14, 0.0);
  const Camera cam = lookAt(centre, target, 400, 640, 480);
  const cv::Mat mask = renderSilhouette(caster, cam);
  const Eigen::Vector3d c = cam.camFromWorld() * Eigen::Vector3d::Zero();
  const double expected = sphereImageArea(c, 0.05, cam.fx(), cam.fy());
  const double area = cv::countNonZero(mask);
  RecordProperty("relative_area_error", sci(area / expected - 1));
  EXPECT_NEAR(area, expected, 0.01 * expected);
  // It is not a circle: the sphere is seen 20 degrees off the optical axis.
  EXPECT_GT((cam.project(Eigen::Vector3d::Zero()) - Eigen::Vector2d(cam.cx(), cam.cy())).norm(), 140);
  EXPECT_GT(area, 1000);
}

TEST(Render, DepthOfATiltedPlaneIsExactAtEveryPixel) {
  // A 10 m square in the plane x + 2y + 3z = 0.1 (tilted to the camera), far larger than the
  // field of view.
  const Eigen::Vector3d n = Eigen::Vector3d(1, 2, 3).normalized();
  const double offset = 0.1 / Eigen::Vector3d(1, 2, 3).norm();  // n.x = offset on the plane
  const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
  const Eigen::Vector3d p0 = offset * n;
  Mesh plane;
  plane.vertices = {p0 - 5 * a - 5 * b, p0 + 5 * a - 5 * b, p0 + 5 * a + 5 * b, p0 - 5 * a + 5 * b};
  plane.triangles = {Eigen::Vector3i(0, 1, 2), Eigen::Vector3i(0, 2, 3)};
  const RayCaster caster(plane);
  const Camera cam = lookAt(p0 + 0.8 * n + 0.3 * a, p0 - 0.1 * b, 500, 200, 150);
  const cv::Mat depth = renderDepth(caster, cam);
  ASSERT_EQ(depth.type(), CV_64FC1);
  // Independent of the renderer's rays: camera point z * K^-1 (u, v, 1) mapped to the world
  // must satisfy n.x = offset, which is linear in z.
  const Eigen::Matrix3d R = cam.camFromWorld().linear();
  const Eigen::Vector3d t = cam.camFromWorld().translation();
  const Eigen::Matrix3d K_inv = cam.K().inverse();
  double worst = 0;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const Eigen::Vector3d m = K_inv * Eigen::Vector3d(u, v, 1);
      // world = R^T (z m - t): n.(R^T (z m - t)) = offset
      const Eigen::Vector3d nc = R * n;
      const double z = (offset + nc.dot(t)) / nc.dot(m);
      ASSERT_GT(z, 0);
      worst = std::max(worst, std::abs(depth.at<double>(v, u) - z) / z);
    }
  }
  RecordProperty("worst_relative_depth_error", sci(worst));
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(worst, 1e-12) << "the double refinement should make planes exact";
}

TEST(Render, DepthWithDistortionUnprojectsOntoTheSurface) {
  const RayCaster caster(makeScene("box"));
  Distortion d;
  d.k1 = -0.2;
  d.k2 = 0.05;
  d.p1 = 0.001;
  const Camera cam = lookAt(Eigen::Vector3d(0.0, -0.2, 0.15), Eigen::Vector3d::Zero(), 300, 160, 120, d);
  DepthOptions opt;
  opt.background = std::numeric_limits<double>::quiet_NaN();
  const cv::Mat depth = renderDepth(caster, cam, opt);
  int hits = 0;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double z = depth.at<double>(v, u);
      if (std::isnan(z)) continue;
      ++hits;
      // The unprojected point lies on one of the box's faces (|x| = 0.04, |y| = 0.03 or
      // |z| = 0.02) and inside the box's bounds.
      const Eigen::Vector3d p = cam.unproject(Eigen::Vector2d(u, v), z);
      const Eigen::Vector3d excess = p.cwiseAbs() - Eigen::Vector3d(0.04, 0.03, 0.02);
      EXPECT_NEAR(excess.maxCoeff(), 0.0, 1e-9) << u << "," << v;
    }
  }
  EXPECT_GT(hits, 2000);
}

TEST(Render, LambertShadingOfAPlaneFacingTheLight) {
  Mesh plane;
  plane.vertices = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  plane.triangles = {Eigen::Vector3i(0, 1, 2), Eigen::Vector3i(0, 2, 3)};
  const RayCaster caster(plane);
  // Straight down onto the plane; the image's "up" is world +y.
  Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();
  world_from_cam.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  world_from_cam.translation() = Eigen::Vector3d(0, 0, 2);
  Eigen::Matrix3d K;
  K << 100, 0, 49.5, 0, 100, 49.5, 0, 0, 1;
  const Camera cam(K, world_from_cam.inverse(), 100, 100);
  ColorOptions opt;
  opt.texture = false;
  opt.albedo = {200, 100, 50};
  opt.background = {1, 2, 3};
  opt.light_direction = Eigen::Vector3d(0, 0, -1);  // towards the camera: n.l = 1
  cv::Mat img = renderColor(caster, cam, opt);
  ASSERT_EQ(img.type(), CV_8UC3);
  EXPECT_EQ(img.at<cv::Vec3b>(50, 50), cv::Vec3b(50, 100, 200));  // BGR
  // Light at 60 degrees from the normal: ambient + (1 - ambient) cos 60.
  opt.light_in_camera = false;
  opt.light_direction = Eigen::Vector3d(std::sin(kPi / 3), 0, std::cos(kPi / 3));
  img = renderColor(caster, cam, opt);
  const double shade = opt.ambient + (1 - opt.ambient) * 0.5;
  EXPECT_EQ(img.at<cv::Vec3b>(10, 80),
            cv::Vec3b(std::lround(50 * shade), std::lround(100 * shade), std::lround(200 * shade)));
  // A camera looking away sees only background.
  Eigen::Isometry3d away = Eigen::Isometry3d::Identity();
  away.translation() = Eigen::Vector3d(0, 0, 2);
  img = renderColor(caster, Camera(K, away.inverse(), 100, 100), opt);
  EXPECT_EQ(img.at<cv::Vec3b>(0, 0), cv::Vec3b(3, 2, 1));
  EXPECT_EQ(img.at<cv::Vec3b>(99, 99), cv::Vec3b(3, 2, 1));
}

TEST(Render, ShadowsDarkenWhatTheLightCannotSee) {
  // A tower in front of a hall (the city scene), lit from the side of the tower only.
  const RayCaster caster(makeScene("city"));
  const Camera cam = lookAt(Eigen::Vector3d(0.0, -0.35, 0.25), Eigen::Vector3d(0, 0, 0.03), 500, 200, 150);
  ColorOptions opt;
  opt.texture = false;
  opt.light_in_camera = false;
  opt.light_direction = Eigen::Vector3d(-1, 0.2, 0.6);
  const cv::Mat lit = renderColor(caster, cam, opt);
  opt.shadows = true;
  const cv::Mat shadowed = renderColor(caster, cam, opt);
  cv::Mat diff;
  cv::absdiff(lit, shadowed, diff);
  cv::Mat darker = (lit.reshape(1) >= shadowed.reshape(1));
  EXPECT_EQ(cv::countNonZero(darker), lit.rows * lit.cols * 3) << "shadows only darken";
  EXPECT_GT(cv::countNonZero(diff.reshape(1)), 100) << "something is in shadow";
}

TEST(Render, ImagesAreDeterministicAndIndependentOfThreads) {
  const RayCaster caster(makeScene("torus"));
  Distortion d;
  d.k1 = 0.1;
  const Camera cam = lookAt(Eigen::Vector3d(0.12, 0.1, 0.09), Eigen::Vector3d::Zero(), 250, 160, 120, d);
  ColorOptions co;
  co.supersampling = 2;
  co.shadows = true;
  ColorOptions co2 = co;
  co.parallelism = Parallelism{1};
  co2.parallelism = Parallelism{2};
  const cv::Mat c1 = renderColor(caster, cam, co);
  const cv::Mat c2 = renderColor(caster, cam, co2);
  const cv::Mat c3 = renderColor(caster, cam, co2);
  EXPECT_TRUE(sameBits(c1, c2));
  EXPECT_TRUE(sameBits(c2, c3));
  SilhouetteOptions so;
  so.supersampling = 2;
  SilhouetteOptions so2 = so;
  so.parallelism = Parallelism{1};
  so2.parallelism = Parallelism{2};
  const cv::Mat s1 = renderSilhouette(caster, cam, so);
  const cv::Mat s2 = renderSilhouette(caster, cam, so2);
  EXPECT_TRUE(sameBits(s1, s2));
  // The colour pass's own silhouette is the same image.
  cv::Mat s3;
  const cv::Mat c4 = renderColor(caster, cam, co2, &s3);
  EXPECT_TRUE(sameBits(c4, c1));
  EXPECT_TRUE(sameBits(s3, s1));
  EXPECT_GT(cv::countNonZero(s1), 1000);
  DepthOptions do1, do2;
  do1.parallelism = Parallelism{1};
  do2.parallelism = Parallelism{2};
  const cv::Mat d1 = renderDepth(caster, cam, do1);
  const cv::Mat d2 = renderDepth(caster, cam, do2);
  EXPECT_TRUE(sameBits(d1, d2));
  // The texture is a function of the 3-D point: the torus shows both checker colours.
  const TextureOptions t{0.01};
  EXPECT_EQ(textureColor(Eigen::Vector3d(0.001, 0.002, 0.003), t),
            textureColor(Eigen::Vector3d(0.009, 0.002, 0.003), t));
  EXPECT_NE(textureColor(Eigen::Vector3d(0.001, 0.002, 0.003), t),
            textureColor(Eigen::Vector3d(0.011, 0.002, 0.003), t));
}

struct CancelAfter : Progress {
  int calls = 0, limit;
  explicit CancelAfter(int n) : limit(n) {}
  bool update(double f) override {
    if (++calls >= limit) requestCancel();
    return Progress::update(f);
  }
};

TEST(Render, CancellationAndBadOptions) {
  const RayCaster caster(makeScene("box"));
  const Camera cam = lookAt(Eigen::Vector3d(0.3, 0, 0.1), Eigen::Vector3d::Zero(), 300, 200, 200);
  CancelAfter cancel(3);
  ColorOptions parallel;
  parallel.parallelism = Parallelism{2};
  EXPECT_THROW(renderColor(caster, cam, parallel, nullptr, &cancel), Cancelled);
  CancelAfter cancel1(3);
  SilhouetteOptions serial;
  serial.parallelism = Parallelism{1};
  EXPECT_THROW(renderSilhouette(caster, cam, serial, &cancel1), Cancelled);
  SilhouetteOptions so;
  so.supersampling = 0;
  EXPECT_THROW(renderSilhouette(caster, cam, so), InputError);
  ColorOptions co;
  co.ambient = 1.5;
  EXPECT_THROW(renderColor(caster, cam, co), InputError);
  co = {};
  co.light_direction.setZero();
  EXPECT_THROW(renderColor(caster, cam, co), InputError);
  EXPECT_THROW(renderDepth(caster, Camera{}), InputError);
}

}  // namespace
}  // namespace vdbscan
