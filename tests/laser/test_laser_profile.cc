// Break points and segments of a 2-D laser profile (laser/laser_profile.h) on a simulated
// scan of a known polygon scene: a room corner behind a box, UTM-30LX sampling (0 to 180
// degrees in 0.25 degree steps) with Gaussian range noise.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <random>

#include "support/test_support.h"
#include "vdbscan/laser/laser_profile.h"

namespace vdbscan {
namespace {

struct Edge {
  Eigen::Vector2d a, b;
};

/// The scene: walls y = 2500 (x <= 1500) and x = 1500 (y <= 2500) meeting in a concave
/// corner at (1500, 2500); a 600 x 400 box turned by 45 degrees whose near corner is at
/// (0, 1000), both near faces seen at 45 degrees.
struct Scene {
  std::vector<Edge> edges;
  Eigen::Vector2d wall_corner{1500, 2500};
  Eigen::Vector2d box_corner{0, 1000};
  std::vector<Eigen::Vector2d> box;  // vertices, counter-clockwise from the near corner
  Scene() {
    edges.push_back({{-6000, 2500}, {1500, 2500}});
    edges.push_back({{1500, 2500}, {1500, -2000}});
    const double c = std::cos(M_PI / 4), s = std::sin(M_PI / 4);
    const Eigen::Vector2d u(c, s), v(-s, c);
    box = {box_corner, box_corner + 600 * u, box_corner + 600 * u + 400 * v, box_corner + 400 * v};
    for (int i = 0; i < 4; ++i) edges.push_back({box[i], box[(i + 1) % 4]});
  }
};

RangeProfile scan(const Scene& scene, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, noise);
  RangeProfile p;
  p.name = "simulated";
  for (int i = 0; i <= 720; ++i) {
    const double a = i * 0.25 * M_PI / 180.0;
    const Eigen::Vector2d d(std::cos(a), std::sin(a));
    double best = 0;
    for (const Edge& e : scene.edges) {
      // Solve t d = e.a + s (e.b - e.a).
      Eigen::Matrix2d M;
      M << d, e.a - e.b;
      if (std::abs(M.determinant()) < 1e-12) continue;
      const Eigen::Vector2d ts = M.inverse() * e.a;
      if (ts[0] > 0 && ts[1] >= 0 && ts[1] <= 1 && (best == 0 || ts[0] < best)) best = ts[0];
    }
    p.angles.push_back(a);
    p.ranges.push_back(best > 0 ? best + g(rng) : 0.0);
  }
  return p;
}

double distanceToLine(const Eigen::Vector3d& q, const Edge& e) {
  const Eigen::Vector2d d = (e.b - e.a).normalized(), w = q.head<2>() - e.a;
  return std::abs(w.x() * d.y() - w.y() * d.x());
}

TEST(LaserProfile, CornersAndJumpsOfAKnownPolygon) {
  const Scene scene;
  // 10 mm is the UTM-30LX's typical noise at these ranges (its specification: +-30 mm).
  for (double noise : {0.0, 10.0}) {
    const RangeProfile p = scan(scene, noise, 3);
    const ProfileAnalysis a = analyseProfile(p);
    // The two true corners: each found by curvature and placed, from the lines either side,
    // within 10 mm (the worst of 20 noisy scans was 7.3 mm; exact data: 1 mm, the lines' ends
    // near the corner bias them slightly).
    for (const Eigen::Vector2d& truth : {scene.box_corner, scene.wall_corner}) {
      double best = 1e9;
      for (const BreakPoint& b : a.breaks)
        if (!b.jump) best = std::min(best, (b.point_in_laser.head<2>() - truth).norm());
      EXPECT_LT(best, noise == 0 ? 1.0 : 10.0) << "corner " << truth.transpose() << " noise " << noise;
    }
    // No other corner: every corner break is one of the two.
    int corners = 0;
    for (const BreakPoint& b : a.breaks) {
      if (b.jump) continue;
      ++corners;
      const double d = std::min((b.point_in_laser.head<2>() - scene.box_corner).norm(),
                                (b.point_in_laser.head<2>() - scene.wall_corner).norm());
      EXPECT_LT(d, 30.0) << "spurious corner at " << b.point_in_laser.transpose() << " noise " << noise;
    }
    EXPECT_EQ(corners, 2) << "noise " << noise;
    // Jumps: the box's two silhouette vertices (box[1] on the right, box[3] on the left), each
    // within a beam step (7 mm at 1.3 m) plus noise.
    std::vector<Eigen::Vector3d> jumps;
    for (const BreakPoint& b : a.breaks)
      if (b.jump) jumps.push_back(b.point_in_laser);
    ASSERT_EQ(jumps.size(), 2u) << "noise " << noise;
    for (const Eigen::Vector2d& v : {scene.box[1], scene.box[3]}) {
      double best = 1e9;
      for (const auto& j : jumps) best = std::min(best, (j.head<2>() - v).norm());
      EXPECT_LT(best, 15.0 + 3 * noise) << "silhouette vertex " << v.transpose();
    }
  }
}

TEST(LaserProfile, SegmentsLieOnTheTrueLines) {
  const Scene scene;
  const RangeProfile p = scan(scene, 10.0, 4);
  const ProfileAnalysis a = analyseProfile(p);
  // Four visible straight pieces: wall x = 1500, wall y = 2500 (cut in two by the box's
  // shadow, so two segments), the box's two near faces: 5 segments.
  ASSERT_EQ(a.segments.size(), 5u);
  for (const ProfileSegment& s : a.segments) {
    // Each segment's ends lie on one scene edge's line: within 3 sigma / sqrt(n/2) plus a few
    // mm of end effect; 10 mm bounds it. Its RMS is the range noise seen across the line,
    // 10 mm x RMS cos(incidence) over its beams, to 25 % (a sample of 50 to 300 distances
    // spreads by 4 to 10 %).
    double best = 1e9;
    for (const Edge& e : scene.edges)
      best = std::min(best, std::max(distanceToLine(s.start_point, e), distanceToLine(s.end_point, e)));
    EXPECT_LT(best, 10.0) << "segment " << s.first << ".." << s.last;
    double cos2 = 0;
    const Eigen::Vector3d normal(-s.direction.y(), s.direction.x(), 0);
    for (int i : s.beams) cos2 += std::pow(normal.dot(p.point(i).normalized()), 2) / s.beams.size();
    EXPECT_NEAR(s.rms, 10.0 * std::sqrt(cos2), 2.5 * std::sqrt(cos2))
        << "segment " << s.first << ".." << s.last;
    EXPECT_GT(s.inliers, 0.9 * (s.last - s.first + 1));
  }
  // Both corners are refined to the meeting point of their neighbouring segments.
  for (const BreakPoint& b : a.breaks) {
    if (!b.jump) {
      EXPECT_TRUE(b.from_lines) << "corner at beam " << b.index;
    }
  }
}

TEST(LaserProfile, BadInput) {
  RangeProfile p;
  p.name = "scan.log";
  p.angles = {0, 0.1, 0.1};
  p.ranges = {1, 2, 3};
  EXPECT_NE(test::inputErrorOf([&] { analyseProfile(p); }).find("scan.log: beam angles do not increase"),
            std::string::npos);
  p.angles.pop_back();
  EXPECT_NE(test::inputErrorOf([&] { analyseProfile(p); }).find("2 angles but 3 ranges"), std::string::npos);
  ProfileOptions o;
  o.half_window = 1;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("half_window"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
