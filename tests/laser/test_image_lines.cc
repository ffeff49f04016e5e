// Sub-pixel image lines (laser/image_lines.h) on rendered images of a known quadrilateral:
// exact area coverage per pixel (supersampled), Gaussian grey-level noise, with and without
// lens distortion. Ground truth: the quadrilateral's edges in normalised camera coordinates.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "support/test_support.h"
#include "vdbscan/laser/image_lines.h"

namespace vdbscan {
namespace {

Camera camera(double k1) {
  Eigen::Matrix3d K;
  K << 646, 0, 319.5, 0, 646, 239.5, 0, 0, 1;
  Distortion d;
  d.k1 = k1;
  return Camera(K, Eigen::Isometry3d::Identity(), 640, 480, d);
}

/// The quadrilateral, counter-clockwise, in normalised coordinates.
std::vector<Eigen::Vector2d> quad() { return {{-0.32, -0.20}, {0.30, -0.26}, {0.36, 0.24}, {-0.28, 0.21}}; }

bool inside(const std::vector<Eigen::Vector2d>& q, const Eigen::Vector2d& p) {
  for (std::size_t i = 0; i < q.size(); ++i) {
    const Eigen::Vector2d a = q[i], b = q[(i + 1) % q.size()];
    if ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x() < 0) return false;
  }
  return true;
}

/// Dark quadrilateral (50) on a bright ground (200), `sub` x `sub` samples per pixel, noise.
cv::Mat render(const Camera& cam, int sub, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, noise);
  const auto q = quad();
  cv::Mat img(cam.height(), cam.width(), CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      // Pixels whose centre is more than 2 px from every edge are wholly in or out.
      const Eigen::Vector3d c = cam.pixelToCameraDirection(Eigen::Vector2d(x, y));
      const Eigen::Vector2d cn(c.x() / c.z(), c.y() / c.z());
      double dmin = 1e9;
      for (std::size_t k = 0; k < q.size(); ++k) {
        const Eigen::Vector2d a = q[k], e = (q[(k + 1) % q.size()] - a).normalized();
        dmin = std::min(dmin, std::abs(e.x() * (cn - a).y() - e.y() * (cn - a).x()) * cam.fx());
      }
      int in = 0;
      if (dmin > 2.0) in = inside(q, cn) ? sub * sub : 0;
      for (int j = 0; j < sub && dmin <= 2.0; ++j)
        for (int i = 0; i < sub; ++i) {
          const Eigen::Vector2d px(x - 0.5 + (i + 0.5) / sub, y - 0.5 + (j + 0.5) / sub);
          const Eigen::Vector3d d = cam.pixelToCameraDirection(px);
          in += inside(q, Eigen::Vector2d(d.x() / d.z(), d.y() / d.z()));
        }
      const double v = 200.0 - 150.0 * in / (sub * sub) + g(rng);
      img.at<unsigned char>(y, x) = cv::saturate_cast<unsigned char>(std::lround(v));
    }
  return img;
}

/// Worst distance (pixels: normalised x f) between the detected line and truth edge `k` at
/// the edge's two ends; 1e9 when no detected line is within 1 degree of it.
double edgeError(const std::vector<ImageLine>& lines, int k, double f) {
  const auto q = quad();
  const Eigen::Vector2d a = q[k], b = q[(k + 1) % 4];
  const Eigen::Vector2d d = (b - a).normalized();
  double best = 1e9;
  for (const auto& l : lines) {
    const Eigen::Vector2d n = l.line_normalised.head<2>();
    if (std::abs(n.dot(d)) > std::sin(M_PI / 180.0)) continue;
    const double e =
        std::max(std::abs(n.dot(a) + l.line_normalised.z()), std::abs(n.dot(b) + l.line_normalised.z())) * f;
    best = std::min(best, e);
  }
  return best;
}

TEST(ImageLines, SubPixelOnAnAntiAliasedQuadrilateral) {
  const Camera cam = camera(0.0);
  // 2 grey levels of noise against a 150-level step: each edge point is good to about
  // 0.05 px and 300+ of them fit each line; the Sobel peak of an exactly area-sampled step
  // has no bias across the edge. 0.05 px at the segment ends bounds the result (measured
  // worst of the four: 0.012 px).
  const cv::Mat img = render(cam, 8, 2.0, 1);
  const auto lines = detectImageLines(img, cam);
  ASSERT_GE(lines.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    const double e = edgeError(lines, k, cam.fx());
    std::printf("edge %d: %.4f px\n", k, e);
    EXPECT_LT(e, 0.05) << "edge " << k;
  }
  // The four strongest lines are the edges, and their extents are the edges' (within 3 px:
  // the corners' blur cuts the runs short by a pixel or two).
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d a = cam.project(Eigen::Vector3d(quad()[k].x(), quad()[k].y(), 1.0));
    double best = 1e9;
    for (int i = 0; i < 4; ++i)
      best = std::min({best, (lines[i].start_px - a).norm(), (lines[i].end_px - a).norm()});
    EXPECT_LT(best, 3.0) << "corner " << k;
  }
}

TEST(ImageLines, DistortionIsRemoved) {
  // k1 = -0.25 bends the edges by up to 6 px in the image; the fitted lines are straight in
  // normalised coordinates and must match the truth there, to 0.1 px (4x4 supersampling,
  // so coverage is quantised to 1/16 and the edge points scatter more; measured worst
  // 0.035 px).
  const Camera cam = camera(-0.25);
  const cv::Mat img = render(cam, 4, 2.0, 2);
  const auto lines = detectImageLines(img, cam);
  ASSERT_GE(lines.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    const double e = edgeError(lines, k, cam.fx());
    std::printf("edge %d (distorted): %.4f px\n", k, e);
    EXPECT_LT(e, 0.1) << "edge " << k;
  }
  // Without the distortion model the same image gives visibly worse lines (> 0.5 px).
  const auto naive = detectImageLines(img, camera(0.0));
  double worst = 0;
  for (int k = 0; k < 4; ++k) worst = std::max(worst, std::min(edgeError(naive, k, cam.fx()), 50.0));
  EXPECT_GT(worst, 0.5);
}

TEST(ImageLines, PlaneThroughTheCentre) {
  // The plane of a line contains the rays of both its ends.
  const Camera cam = camera(0.0);
  const cv::Mat img = render(cam, 8, 0.0, 3);
  const auto lines = detectImageLines(img, cam);
  ASSERT_FALSE(lines.empty());
  const PlaneConstraint p = lines[0].plane();
  EXPECT_NEAR(
      p.normal_in_cam.dot(Eigen::Vector3d(lines[0].start_normalised.x(), lines[0].start_normalised.y(), 1)),
      0, 1e-9);
  EXPECT_NEAR(p.normal_in_cam.norm(), 1.0, 1e-12);
}

TEST(ImageLines, BadInput) {
  const Camera cam = camera(0.0);
  EXPECT_NE(test::inputErrorOf([&] {
              detectImageLines(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), cam);
            }).find("10x10"),
            std::string::npos);
  ImageLineOptions o;
  o.band_px = 0;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("band_px"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
