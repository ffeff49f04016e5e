// Pair selection against a simulated four-view rig (the peg-in-hole paper's set-up): a hole
// edge (circle of radius 10 mm) partly hidden in every view by a misaligned peg standing in it.
// Ground truth: the circle, and each view's visible azimuths computed exactly from the
// geometry (segment from the camera to the edge point against the peg's cylinder).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/multiview/view_pairs.h"

namespace vdbscan {
namespace {

constexpr double kHoleRadius = 10;  // mm
// The peg: a cylinder standing in the hole, misaligned and inclined (the paper's deformable
// peg), so that it hides a different part of the hole's edge in every view.
const Eigen::Vector3d kPegBase(1.2, -0.4, 0);  // mm
const Eigen::Vector3d kPegAxis = Eigen::Vector3d(0.6, -0.4, 1).normalized();
constexpr double kPegRadius = 8.0, kPegLength = 40.0;  // mm
constexpr int kEdgeSamples = 360;  // 1 deg: about 0.65 px apart in the images, as edge pixels

/// Four views as through a four-faced mirror pyramid, not quite symmetric (a real rig never is).
CameraSet rig() {
  Eigen::Matrix3d K;
  K << 1500, 0, 511.5, 0, 1500, 511.5, 0, 0, 1;
  Distortion d;
  d.k1 = -0.08;
  const double az_deg[4] = {0, 88, 182, 271}, el_deg[4] = {36, 38, 34, 37};
  CameraSet cams;
  for (int k = 0; k < 4; ++k) {
    const double az = az_deg[k] * M_PI / 180, el = el_deg[k] * M_PI / 180;
    const Eigen::Vector3d c =
        400 * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    cams.push_back(Camera::lookAt(c, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), K, 1024, 1024, d));
  }
  return cams;
}

bool hiddenByPeg(const Eigen::Vector3d& c, const Eigen::Vector3d& x) {
  // Points of the segment c -> x at distance kPegRadius from the axis: a quadratic in s.
  const Eigen::Vector3d d = x - c, o = c - kPegBase;
  const Eigen::Vector3d dp = d - d.dot(kPegAxis) * kPegAxis, op = o - o.dot(kPegAxis) * kPegAxis;
  const double A = dp.squaredNorm(), B = 2 * op.dot(dp), C = op.squaredNorm() - kPegRadius * kPegRadius;
  const double disc = B * B - 4 * A * C;
  if (disc < 0) return false;
  for (double s : {(-B - std::sqrt(disc)) / (2 * A), (-B + std::sqrt(disc)) / (2 * A)}) {
    const double h = (o + s * d).dot(kPegAxis);
    if (s > 0 && s < 1 && h >= 0 && h <= kPegLength) return true;
  }
  return false;
}

Eigen::Vector3d edgePoint(int k) {
  const double a = 2 * M_PI * k / kEdgeSamples;
  return kHoleRadius * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
}

std::vector<std::vector<bool>> visibility(const CameraSet& cams) {
  std::vector<std::vector<bool>> vis(cams.size(), std::vector<bool>(kEdgeSamples));
  for (size_t v = 0; v < cams.size(); ++v)
    for (int k = 0; k < kEdgeSamples; ++k) vis[v][k] = !hiddenByPeg(cams[v].center(), edgePoint(k));
  return vis;
}

std::vector<std::vector<Eigen::Vector2d>> edgeImages(const CameraSet& cams,
                                                     const std::vector<std::vector<bool>>& vis,
                                                     double sigma_px, std::mt19937& rng) {
  std::normal_distribution<double> noise(0, sigma_px);
  std::vector<std::vector<Eigen::Vector2d>> out(cams.size());
  for (size_t v = 0; v < cams.size(); ++v)
    for (int k = 0; k < kEdgeSamples; ++k)
      if (vis[v][k])
        out[v].push_back(cams[v].project(edgePoint(k)) + Eigen::Vector2d(noise(rng), noise(rng)));
  return out;
}

TEST(ViewPairs, ArcArithmetic) {
  // Exact by construction: intervals on the circle, wrap-around included.
  const double d = M_PI / 180;
  EXPECT_NEAR(commonArcLength({-10 * d, 100 * d}, {50 * d, 100 * d}), 40 * d, 1e-12);
  EXPECT_NEAR(commonArcLength({170 * d - 2 * M_PI, 40 * d}, {-175 * d, 20 * d}), 20 * d,
              1e-12);  // across +-180
  EXPECT_NEAR(commonArcLength({0, 300 * d}, {250 * d - 2 * M_PI, 300 * d}), 240 * d,
              1e-12);  // 250..300 and 0..190
  EXPECT_NEAR(commonArcLength({0, 2 * M_PI}, {1, 1}), 1, 1e-12);
  EXPECT_NEAR(commonArcLength({0, 10 * d}, {20 * d, 10 * d}), 0, 1e-12);
  std::vector<double> az;
  for (int k = 0; k <= 100; ++k) az.push_back((150 + 2 * k) * d);  // 150 .. 350 deg
  const AzimuthArc arc = arcOfAzimuths(az);
  EXPECT_NEAR(arc.length, 200 * d, 1e-9);
  EXPECT_NEAR(arc.start, 150 * d, 1e-9);
}

TEST(ViewPairs, CircleFitOnAnArc) {
  // Noise-free points on a 60-degree arc: the geometric refinement makes the fit exact.
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (int k = 0; k < 30; ++k) {
    const double a = (k * 2.0) * M_PI / 180;
    pts.push_back(R * Eigen::Vector3d(7 * std::cos(a), 7 * std::sin(a), 0) + Eigen::Vector3d(1, -2, 3));
  }
  const Circle3d c = fitCircle3d(pts);
  ASSERT_TRUE(c.ok);
  EXPECT_LT((c.center_in_world - Eigen::Vector3d(1, -2, 3)).norm(), 1e-9);
  EXPECT_NEAR(c.radius, 7, 1e-9);
  // The fitted normal is the arc plane's, up to sign (abs(dot) - 1 < tol held for any unit vector).
  EXPECT_NEAR(std::abs(c.normal_in_world.dot(R.col(2))), 1.0, 1e-12);
}

TEST(ViewPairs, NoiseFreeRigGivesExactCircles) {
  const CameraSet cams = rig();
  const auto vis = visibility(cams);
  std::mt19937 rng(1);
  const auto edges = edgeImages(cams, vis, 0.0, rng);
  const CurveFeatureResult r = measureCircularEdge(cams, edges);
  ASSERT_TRUE(r.all_views.ok);
  // Without noise the refinement on the image distances is exact up to the solver's
  // tolerance (0.1 micron asked for a 10 mm circle seen at 400 mm).
  EXPECT_LT(r.all_views.center_in_world.norm(), 1e-4);
  EXPECT_NEAR(r.all_views.radius, kHoleRadius, 1e-4);
  for (const CurvePair& p : r.pairs) {
    int both = 0;
    for (int k = 0; k < kEdgeSamples; ++k) both += vis[p.a][k] && vis[p.b][k];
    // Pair 0+3 shares only 27 deg of edge, most of it where its epipolar lines graze the
    // edge: too little to triangulate a circle from, and reported as such.
    if (both * 360.0 / kEdgeSamples < 45) {
      EXPECT_FALSE(p.circle.ok) << p.a << "+" << p.b;
      continue;
    }
    ASSERT_TRUE(p.circle.ok) << p.a << "+" << p.b;
    EXPECT_LT(p.circle.center_in_world.norm(), 1e-4) << p.a << "+" << p.b;
    // The visible arcs computed on the fitted circle agree with the exact ones (2 deg: the
    // sampling is 1 deg, and an arc of n samples spans n - 1 steps).
    EXPECT_NEAR(p.common_arc_rad * 180 / M_PI, both * 360.0 / kEdgeSamples, 2.0) << p.a << "+" << p.b;
  }
}

TEST(ViewPairs, SelectedPairHasTheLargestCommonArcAndIsMostAccurate) {
  const CameraSet cams = rig();
  const auto vis = visibility(cams);
  // Ground truth common arc per pair.
  std::vector<int> both(6, 0);
  int p = 0, best_true = -1;
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b, ++p) {
      for (int k = 0; k < kEdgeSamples; ++k) both[p] += vis[a][k] && vis[b][k];
      if (best_true < 0 || both[p] > both[best_true]) best_true = p;
    }
  // 200 trials at 0.3 px edge noise (a good sub-pixel edge detector's), seed fixed.
  constexpr int kTrials = 200;
  std::mt19937 rng(20261214);
  std::vector<double> sum(6, 0), sum2(6, 0);
  double sum_all = 0;
  int selected_true = 0;
  for (int t = 0; t < kTrials; ++t) {
    const CurveFeatureResult r = measureCircularEdge(cams, edgeImages(cams, vis, 0.3, rng));
    selected_true += r.selected == best_true;
    sum_all += r.all_views.center_in_world.norm();
    for (size_t i = 0; i < 6; ++i) {
      const double e = r.pairs[i].circle.ok ? r.pairs[i].circle.center_in_world.norm() : 1e3;
      sum[i] += e;
      sum2[i] += e * e;
    }
  }
  std::printf("pair  common_arc_deg  mean_centre_error_mm  (se)\n");
  p = 0;
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b, ++p) {
      const double m = sum[p] / kTrials, se = std::sqrt((sum2[p] / kTrials - m * m) / kTrials);
      std::printf("%d+%d   %6.1f          %.4f  (%.4f)\n", a, b, both[p] * 360.0 / kEdgeSamples, m, se);
    }
  std::printf("all views             %.4f\n", sum_all / kTrials);
  // The selection uses the arcs measured from noisy data; it must agree with the exact arcs
  // in every trial (the margin between the best and second arc is far above the noise).
  EXPECT_EQ(selected_true, kTrials);
  const double m_best = sum[best_true] / kTrials;
  const double se_best = std::sqrt((sum2[best_true] / kTrials - m_best * m_best) / kTrials);
  for (int i = 0; i < 6; ++i) {
    if (i == best_true) continue;
    const double m = sum[i] / kTrials, se = std::sqrt((sum2[i] / kTrials - m * m) / kTrials);
    // Mean error of the selected pair below every other pair's by more than 3 combined
    // standard errors of the two means: the ranking is not a fluke of the seed.
    EXPECT_LT(m_best + 3 * std::hypot(se_best, se), m) << "pair " << i;
  }
  // The all-view circle uses every visible edge point of the four views: better again.
  EXPECT_LT(sum_all / kTrials, m_best);
}

TEST(ViewPairs, ErrorGrowsSmoothlyWithNoise) {
  // The selected pair's centre error at 0.1, 0.2, 0.4 and 0.8 px of edge noise, 80 trials per
  // level (fixed seed). To first order the error is proportional to the noise, so each
  // doubling should double the mean error; 80 trials give a standard error of the mean of
  // about 6 % per level (the errors' spread is about half their mean), so the ratio of two
  // levels is within 2 +- 0.35 at 3 sigma.
  const CameraSet cams = rig();
  const auto vis = visibility(cams);
  std::mt19937 rng(7);
  const double sigmas[4] = {0.1, 0.2, 0.4, 0.8};
  double mean[4];
  for (int l = 0; l < 4; ++l) {
    double sum = 0;
    constexpr int kTrials = 80;
    for (int t = 0; t < kTrials; ++t) {
      const CurveFeatureResult r = measureCircularEdge(cams, edgeImages(cams, vis, sigmas[l], rng));
      ASSERT_GE(r.selected, 0);
      sum += r.pairs[static_cast<size_t>(r.selected)].circle.center_in_world.norm();
    }
    mean[l] = sum / kTrials;
    std::printf("edge noise %.1f px: mean centre error %.4f mm\n", sigmas[l], mean[l]);
  }
  for (int l = 1; l < 4; ++l) {
    EXPECT_GT(mean[l] / mean[l - 1], 1.65) << sigmas[l];
    EXPECT_LT(mean[l] / mean[l - 1], 2.35) << sigmas[l];
  }
}

TEST(ViewPairs, BadInput) {
  const CameraSet cams = rig();
  EXPECT_NE(test::inputErrorOf([&] {
              measureCircularEdge(cams, {{}, {}});
            }).find("edge point lists"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              measureCircularEdge(cams, {{}, {}, {}, {}});
            }).find("fewer than 2 views"),
            std::string::npos);
  CurvePairOptions o;
  o.min_crossing_deg = 95;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("min_crossing_deg"), std::string::npos);
}

TEST(ViewPairs, PointPairPrefersSharedPointsWithWideAngles) {
  // Three cameras: 0 and 1 nearly on one ray (1 deg apart), 2 at 40 deg; 0 and 1 share all 10
  // points, 0 and 2 only 6. sin(1 deg) * 10 = 0.17 < sin(40 deg) * 6 = 3.9: pair 0+2 wins.
  Eigen::Matrix3d K;
  K << 800, 0, 320, 0, 800, 240, 0, 0, 1;
  CameraSet cams;
  for (double a : {0.0, 1.0, 40.0}) {
    const double r = a * M_PI / 180;
    cams.push_back(Camera::lookAt(Eigen::Vector3d(500 * std::sin(r), 0, -500 * std::cos(r)),
                                  Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitY(), K, 640, 480));
  }
  std::vector<std::vector<int>> views;
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k < 10; ++k) {
    pts.emplace_back(k - 5.0, 0.5 * k, 0);
    views.push_back(k < 6 ? std::vector<int>{0, 1, 2} : std::vector<int>{0, 1});
  }
  const PointPairChoice c = choosePointPair(cams, views, pts);
  ASSERT_NE(c.best(), nullptr);
  EXPECT_EQ(c.best()->a, 0);
  EXPECT_EQ(c.best()->b, 2);
  EXPECT_EQ(c.best()->common, 6);
  EXPECT_NEAR(c.best()->mean_angle_deg, 40, 0.5);  // points within 10 units of the target at 500
  EXPECT_NE(c.reason.find("views 0+2"), std::string::npos) << c.reason;
}

}  // namespace
}  // namespace vdbscan
