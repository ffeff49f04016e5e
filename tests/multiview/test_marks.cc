// Marks: ellipse fit, detection with sub-pixel centres on rendered images (ground truth: the
// exact image ellipse of each disc), epipolar matching with ambiguities.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/multiview/marks.h"
#include "vdbscan/synth/mark_rig.h"

namespace vdbscan {
namespace {

std::vector<Eigen::Vector2d> ellipsePoints(const Eigen::Vector2d& c, double a, double b, double angle,
                                           double from, double to, int n) {
  std::vector<Eigen::Vector2d> pts;
  for (int k = 0; k < n; ++k) {
    const double t = from + (to - from) * k / (n - 1);
    const Eigen::Vector2d local(a * std::cos(t), b * std::sin(t));
    pts.push_back(c + Eigen::Rotation2Dd(angle).toRotationMatrix() * local);
  }
  return pts;
}

TEST(Marks, EllipseFitIsExactOnEllipsePoints) {
  // Noise-free points: the direct fit reproduces the ellipse to rounding (1e-8 px), on the
  // whole ellipse and on a 120-degree arc.
  for (double span : {2 * M_PI, 2 * M_PI / 3}) {
    const Ellipse e = fitEllipse(ellipsePoints({412.3, 233.7}, 14.2, 8.9, 0.61, 0.3, 0.3 + span, 60));
    ASSERT_TRUE(e.ok);
    EXPECT_NEAR(e.center.x(), 412.3, 1e-8);
    EXPECT_NEAR(e.center.y(), 233.7, 1e-8);
    EXPECT_NEAR(e.semi_major, 14.2, 1e-8);
    EXPECT_NEAR(e.semi_minor, 8.9, 1e-8);
    EXPECT_NEAR(std::remainder(e.angle_rad - 0.61, M_PI), 0, 1e-9);
    EXPECT_LT(e.rms_px, 1e-9);
  }
  EXPECT_FALSE(fitEllipse(ellipsePoints({0, 0}, 1, 1, 0, 0, 1, 4)).ok);  // 4 points
}

TEST(Marks, ProjectedCircleMatchesProjectedPoints) {
  // Every projected point of the circle lies on the exact image conic (1e-9 px).
  Eigen::Matrix3d K;
  K << 1200, 0, 640, 0, 1200, 480, 0, 0, 1;
  const Camera cam = Camera::lookAt({150, -80, 300}, {0, 0, 0}, {0, 0, 1}, K, 1280, 960);
  const Eigen::Vector3d c(12, -5, 3), n = Eigen::Vector3d(0.2, 0.1, 1).normalized();
  const Ellipse e = projectedCircle(cam, c, n, 4);
  ASSERT_TRUE(e.ok);
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  for (int k = 0; k < 36; ++k) {
    const double t = k * M_PI / 18;
    EXPECT_LT(conicDistance(e.conic, cam.project(c + 4 * (std::cos(t) * u + std::sin(t) * v))), 1e-9);
  }
  // The perspective offset of the ellipse centre from the projected centre is real (> 0.01 px
  // here) but small (< 0.2 px) for a 4 mm mark at 350 mm.
  const double offset = (e.center - cam.project(c)).norm();
  EXPECT_GT(offset, 0.01);
  EXPECT_LT(offset, 0.2);
}

TEST(Marks, DetectedCentresMatchTheExactImageEllipses) {
  // The mirror rig's four views of a 5x4 grid of 3 mm marks, rows at 0 and 5 mm height. Ground
  // truth: the exact image ellipse of every disc (distortion k1 = -0.05 bends a 10 px mark's
  // image by < 0.005 px, so the undistorted conic is the reference; we compare against the
  // distorted projection of the exact ellipse centre).
  const std::vector<View> views = mirrorRigViews();
  const MarkTarget target = gridMarkTarget(5, 4, 15, 1.5, {0, 5});
  for (double noise : {0.0, 4.0}) {
    MarkRenderOptions ro;
    ro.noise_sigma = noise;
    const cv::Mat img = renderMarkImage(views, target, ro);
    double worst = 0, sum = 0;
    int n = 0;
    for (const View& v : views) {
      const std::vector<Mark> marks = detectMarks(img, v.region);
      ASSERT_EQ(marks.size(), target.centers_in_world.size()) << v.name << " noise " << noise;
      Camera ideal = v.camera;
      ideal.setDistortion({});
      for (const Eigen::Vector3d& c : target.centers_in_world) {
        const Ellipse truth = projectedCircle(ideal, c, Eigen::Vector3d::UnitZ(), target.radius);
        // Exact ellipse centre, then distortion applied to it.
        const Eigen::Vector2d expected =
            v.camera.project(ideal.unproject(truth.center, (v.camera.camFromWorld() * c).z()));
        double best = 1e9;
        for (const Mark& m : marks) best = std::min(best, (m.ellipse.center - expected).norm());
        worst = std::max(worst, best);
        sum += best;
        ++n;
      }
    }
    std::printf("noise %.0f grey levels: mean centre error %.4f px, max %.4f px\n", noise, sum / n, worst);
    // Sub-pixel: marks of about 4.5 px radius rendered with 4x4 supersampling and blur.
    // Noise-free, what is left is the edge search's interpolation error (bilinear samples,
    // linear crossing), 0.014 px mean and 0.036 px worst when written; with 4 grey levels of
    // noise (contrast 170) 0.019 and 0.052 px. Limits: those with a margin of about 1.5.
    EXPECT_LT(worst, noise == 0 ? 0.05 : 0.08);
    EXPECT_LT(sum / n, noise == 0 ? 0.02 : 0.03);
  }
}

TEST(Marks, EpipolarMatchingWithAmbiguities) {
  // Four views of 25 random points in a 50 x 50 x 15 mm box, plus 3 points each on the ray of
  // camera 1 through one of the first 3: in view 1 such a pair falls on one pixel, so no
  // view can tell which of the two view-1 marks is which. Expected: no wrong match ever; the 22
  // unambiguous points in 4-view tracks; the 6 others in 3-view tracks without view 1;
  // with views 0 and 1 alone those 6 are dropped as ambiguous.
  const std::vector<View> views = mirrorRigViews();
  CameraSet cams;
  for (const View& v : views) cams.push_back(v.camera);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-25, 25);
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k < 25; ++k) pts.emplace_back(u(rng), u(rng), u(rng) * 0.3);
  const Eigen::Vector3d c0 = cams[0].center(), c1 = cams[1].center();
  for (int k = 0; k < 3; ++k) {
    // Along the ray of camera 1 through pts[k]: same point in view 1, on the same epipolar line in view 0.
    pts.push_back(pts[static_cast<size_t>(k)] + 0.08 * (pts[static_cast<size_t>(k)] - c1) * (k + 1) / 3.0);
  }
  (void)c0;
  std::normal_distribution<double> noise(0, 0.05);
  std::vector<std::vector<Eigen::Vector2d>> obs(4);
  std::vector<std::vector<int>> truth(4);  // truth[v][mark] = point index
  for (size_t v = 0; v < 4; ++v) {
    std::vector<int> order(pts.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    for (int p : order) {
      obs[v].push_back(cams[v].project(pts[static_cast<size_t>(p)]) +
                       Eigen::Vector2d(noise(rng), noise(rng)));
      truth[v].push_back(p);
    }
  }
  MatchSummary sum;
  const auto tracks = matchAcrossViews(cams, obs, {}, &sum);
  int full = 0, without_1 = 0;
  for (const MarkTrack& t : tracks) {
    without_1 += t.views == std::vector<int>{0, 2, 3};
    const int p = truth[static_cast<size_t>(t.views[0])][static_cast<size_t>(t.marks[0])];
    for (size_t k = 1; k < t.views.size(); ++k)
      EXPECT_EQ(truth[static_cast<size_t>(t.views[k])][static_cast<size_t>(t.marks[k])], p) << "wrong match";
    full += t.views.size() == 4;
  }
  EXPECT_EQ(full, 22) << sum.briefReport();
  EXPECT_EQ(without_1, 6) << sum.briefReport();
  EXPECT_GT(sum.resolved_by_third + sum.ambiguous, 0) << "the test should contain ambiguities";
  // Two views only: nothing wrong, and the points along one ray of camera 1 are not matched.
  const CameraSet two{cams[0], cams[1]};
  MatchSummary sum2;
  const auto tracks2 = matchAcrossViews(two, {obs[0], obs[1]}, {}, &sum2);
  for (const MarkTrack& t : tracks2)
    EXPECT_EQ(truth[0][static_cast<size_t>(t.marks[0])], truth[1][static_cast<size_t>(t.marks[1])])
        << "wrong match";
  EXPECT_LE(static_cast<int>(tracks2.size()), 28 - 6);
  EXPECT_GE(sum2.ambiguous, 3) << sum2.briefReport();
}

}  // namespace
}  // namespace vdbscan
