// Closest points on triangles and the AABB tree, against analytic distances (a plane, a box)
// and against brute force over every triangle (a sphere).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "support/inspect_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/inspect/closest_point.h"
#include "vdbscan/inspect/icp.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

// Exactness: the issue asks for 1e-6 relative; the double computation is good to ~1e-12
// relative for these magnitudes, so 1e-6 leaves room only for a wrong triangle or region.
constexpr double kRel = 1e-6;

double bruteForce(const Mesh& tri, const Eigen::Vector3d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& t : tri.triangles) {
    const Eigen::Vector3d q =
        closestPointOnTriangle(p, tri.vertices[t[0]], tri.vertices[t[1]], tri.vertices[t[2]]);
    best = std::min(best, (q - p).norm());
  }
  return best;
}

TEST(ClosestPointOnTriangle, EveryVoronoiRegion) {
  const Eigen::Vector3d a(0, 0, 0), b(4, 0, 0), c(0, 3, 0);
  Eigen::Vector3d w;
  // Face interior, straight above.
  EXPECT_TRUE(closestPointOnTriangle({1, 1, 2}, a, b, c, &w).isApprox(Eigen::Vector3d(1, 1, 0)));
  EXPECT_NEAR(w.sum(), 1.0, 1e-15);
  // Vertex regions.
  EXPECT_EQ(closestPointOnTriangle({-1, -1, 5}, a, b, c), a);
  EXPECT_EQ(closestPointOnTriangle({6, -1, 0}, a, b, c), b);
  EXPECT_EQ(closestPointOnTriangle({-1, 5, 1}, a, b, c), c);
  // Edge regions: below ab, left of ac, beyond the hypotenuse bc.
  EXPECT_TRUE(closestPointOnTriangle({2, -3, 1}, a, b, c).isApprox(Eigen::Vector3d(2, 0, 0)));
  EXPECT_TRUE(closestPointOnTriangle({-2, 1, -1}, a, b, c).isApprox(Eigen::Vector3d(0, 1, 0)));
  // bc: x/4 + y/3 = 1; from the midpoint (2, 1.5) along the outward normal (3, 4)/5.
  const Eigen::Vector3d m(2, 1.5, 0), n(0.6, 0.8, 0);
  EXPECT_LT((closestPointOnTriangle(m + 2.5 * n + Eigen::Vector3d(0, 0, 1), a, b, c) - m).norm(), 1e-14);
  // Degenerate (collinear) triangle: closest point of its segment.
  EXPECT_TRUE(
      closestPointOnTriangle({1, 1, 0}, a, b, Eigen::Vector3d(2, 0, 0)).isApprox(Eigen::Vector3d(1, 0, 0)));
}

TEST(TriangleTree, PointsAtKnownOffsetsFromAPlane) {
  // A 20 x 20 square in z = 0, refined to many triangles so that the tree has depth.
  Mesh plane;
  plane.vertices = {{-10, -10, 0}, {10, -10, 0}, {10, 10, 0}, {-10, 10, 0}};
  plane.quads = {Eigen::Vector4i(0, 1, 2, 3)};
  const Mesh fine = refineMesh(plane, 0.7);
  const TriangleTree tree(fine);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-9.5, 9.5), h(-3, 3);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(xy(rng), xy(rng), h(rng));
    const ClosestHit hit = tree.closest(p);
    ASSERT_TRUE(hit.found());
    EXPECT_NEAR(hit.distance, std::abs(p.z()), kRel * std::max(1e-3, std::abs(p.z())));
    EXPECT_LT((hit.point - Eigen::Vector3d(p.x(), p.y(), 0)).norm(), 1e-12);
  }
}

TEST(TriangleTree, BoxDistanceIsTheAnalyticOne) {
  const Mesh box = refineMesh(test::cadPart(), 3.0);  // the CT paper's part in mm: 10 x 40 x 90
  const Eigen::Vector3d half(5, 20, 45);
  const TriangleTree tree(box);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 3000; ++i) {
    const Eigen::Vector3d p =
        Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(half + Eigen::Vector3d::Constant(8));
    // Unsigned distance to a box's surface: outside, the norm of the excess; inside, the
    // smallest gap to a face.
    const Eigen::Vector3d q = p.cwiseAbs() - half;
    const double expected = q.maxCoeff() > 0 ? q.cwiseMax(0.0).norm() : -q.maxCoeff();
    const ClosestHit hit = tree.closest(p);
    ASSERT_TRUE(hit.found());
    EXPECT_NEAR(hit.distance, expected, kRel * std::max(1e-3, expected)) << p.transpose();
  }
  // max_distance: a point 8 mm off a face is not found within 5 mm, found within 10.
  EXPECT_FALSE(tree.closest({13, 0, 0}, 5.0).found());
  EXPECT_NEAR(tree.closest({13, 0, 0}, 10.0).distance, 8.0, 1e-12);
}

TEST(TriangleTree, SphereMatchesBruteForceAndParallelMatchesSerial) {
  SceneOptions so;
  so.resolution = 48;
  const Mesh sphere = makeScene("sphere", so);  // radius 0.05
  const TriangleTree tree(sphere);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.08, 0.08);
  std::vector<Eigen::Vector3d> pts(3000);
  for (auto& p : pts) p = Eigen::Vector3d(u(rng), u(rng), u(rng));
  ClosestPointOptions one, two;
  one.parallelism.threads = 1;
  two.parallelism.threads = 2;
  const auto serial = tree.closestAll(pts, one);
  const auto parallel = tree.closestAll(pts, two);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double expected = bruteForce(sphere, pts[i]);
    EXPECT_NEAR(serial[i].distance, expected, kRel * expected);
    EXPECT_EQ(serial[i].distance, parallel[i].distance);
    EXPECT_EQ(serial[i].triangle, parallel[i].triangle);
  }
}

// The build splits the halves of ranges above 16,384 triangles in parallel: with 1 and with 2
// threads it must make the same tree (node count) and answer every query identically, and the
// answers must be the brute-force distances (relative kRel).
TEST(TriangleTree, ParallelBuildIsTheSerialTree) {
  SceneOptions so;
  so.resolution = 320;
  const Mesh sphere = makeScene("sphere", so);
  ASSERT_GT(sphere.faceCount(), 4u * 16384u);  // several levels of parallel splits
  Parallelism one, two;
  one.threads = 1;
  two.threads = 2;
  const TriangleTree serial(sphere, one), parallel(sphere, two);
  EXPECT_EQ(serial.nodeCount(), parallel.nodeCount());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.08, 0.08);
  std::vector<Eigen::Vector3d> pts(2000);
  for (auto& p : pts) p = Eigen::Vector3d(u(rng), u(rng), u(rng));
  ClosestPointOptions q;
  q.parallelism = one;
  const auto a = serial.closestAll(pts, q), b = parallel.closestAll(pts, q);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    EXPECT_EQ(a[i].distance, b[i].distance);
    EXPECT_EQ(a[i].triangle, b[i].triangle);
    EXPECT_EQ(a[i].point, b[i].point);
    if (i % 20 == 0) {
      const double expected = bruteForce(sphere, pts[i]);
      EXPECT_NEAR(a[i].distance, expected, kRel * expected);
    }
  }
}

// The ICP's warm start (IcpTarget::nearest with the previous match as a hint, whose distance
// bounds the tree search) must return exactly what the cold query returns: same triangle, same
// point, same distance, also when several triangles are equally near (to rounding). A box of 12 triangles
// queried on a grid of symmetric positions has many exact ties (points above a face
// diagonal, beyond an edge or a corner); a refined sphere gives ordinary queries. Every query
// is repeated with the hint set to each triangle tied with the answer and to random triangles.
TEST(TriangleTree, WarmQueriesReturnTheColdAnswerTiesIncluded) {
  SceneOptions so;
  so.resolution = 24;
  for (const bool is_box : {true, false}) {
    const Mesh mesh = is_box ? makeScene("box") : makeScene("sphere", so);
    const IcpTarget target = IcpTarget::fromMesh(mesh);
    const TriangleTree tree(mesh);
    const auto& V = tree.vertices();
    const auto& F = tree.triangles();
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> any(0, static_cast<int>(F.size()) - 1);
    std::vector<Eigen::Vector3d> queries;
    const Eigen::AlignedBox3d box = target.bounds();
    const Eigen::Vector3d c = box.center(), h = box.sizes() / 2;
    for (int i = -3; i <= 3; ++i)
      for (int j = -3; j <= 3; ++j)
        for (int k = -3; k <= 3; ++k)
          queries.push_back(c + Eigen::Vector3d(i * h.x(), j * h.y(), k * h.z()) / 2);
    std::uniform_real_distribution<double> u(-2, 2);
    for (int n = 0; n < 300; ++n)
      queries.push_back(c + h.cwiseProduct(Eigen::Vector3d(u(rng), u(rng), u(rng))));
    int ties = 0;
    for (const auto& p : queries) {
      Eigen::Vector3d q0, n0;
      double d0 = 0;
      int t0 = -1;
      target.nearest(p, &q0, &n0, &d0, &t0);
      // The triangles as near as the nearest (brute force), to rounding: the tree's box test
      // and the triangles' closest points round differently, so of two triangles meeting at
      // the closest point either may come out an ulp nearer. The answer is the nearest to
      // rounding, and every one of them is used as a hint below.
      std::vector<double> d2(F.size());
      for (std::size_t t = 0; t < F.size(); ++t)
        d2[t] = (closestPointOnTriangle(p, V[F[t][0]], V[F[t][1]], V[F[t][2]]) - p).squaredNorm();
      const double least = *std::min_element(d2.begin(), d2.end());
      EXPECT_NEAR(d0, least, 1e-12 * least);
      std::vector<int> tied;
      for (std::size_t t = 0; t < F.size(); ++t)
        if (d2[t] <= least * (1 + 1e-12)) tied.push_back(static_cast<int>(t));
      if (tied.size() > 1) ++ties;
      std::vector<int> hints = tied;
      for (int r = 0; r < 4; ++r) hints.push_back(any(rng));
      for (int hint : hints) {
        Eigen::Vector3d q, n;
        double d = 0;
        int t = hint;
        target.nearest(p, &q, &n, &d, &t);
        EXPECT_EQ(t, t0) << "hint " << hint;
        EXPECT_EQ(q, q0);
        EXPECT_EQ(n, n0);
        EXPECT_EQ(d, d0);
      }
    }
    if (is_box) {
      EXPECT_GT(ties, 100);  // the box: ties are what is tested
    }
  }
}

// A bounded query (max_distance) is the unbounded one when the answer lies within reach and a
// miss (+inf, hint -1) when it does not, for a mesh target and for a cloud target, with and
// without a hint.
TEST(IcpTarget, BoundedQueriesMissBeyondReachOnly) {
  SceneOptions so;
  so.resolution = 32;
  const Mesh sphere = makeScene("sphere", so);  // radius 0.05
  std::vector<Eigen::Vector3d> cloud_normals;
  for (const auto& v : sphere.vertices) cloud_normals.push_back(v.normalized());
  const IcpTarget mesh = IcpTarget::fromMesh(sphere),
                  cloud = IcpTarget::fromPoints(sphere.vertices, cloud_normals);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.12, 0.12);
  for (const IcpTarget* target : {&mesh, &cloud}) {
    for (int k = 0; k < 300; ++k) {
      const Eigen::Vector3d p(u(rng), u(rng), u(rng));
      Eigen::Vector3d q0, n0, q, n;
      double d0 = 0, d = 0;
      int t0 = -1;
      target->nearest(p, &q0, &n0, &d0, &t0);
      for (const double reach : {0.5 * std::sqrt(d0), 2.0 * std::sqrt(d0)}) {
        for (const int start : {-1, k % 50}) {
          int t = start;
          target->nearest(p, &q, &n, &d, &t, reach);
          if (reach < std::sqrt(d0)) {
            EXPECT_EQ(d, std::numeric_limits<double>::infinity());
            EXPECT_EQ(t, -1);
          } else {
            EXPECT_EQ(d, d0);
            EXPECT_EQ(q, q0);
          }
        }
      }
    }
  }
}

// The coarse starts' sample of a mesh target: its points lie on the surface (to rounding) with
// their triangle's normal, and a cloud target's sample is a subset of its points.
TEST(IcpTarget, SamplesLieOnTheTargetSurface) {
  Mesh box = makeScene("box");
  const IcpTarget target = IcpTarget::fromMesh(box);
  const IcpTarget sample = target.sampled(5000);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  std::vector<Eigen::Vector3d> reached;
  for (int k = 0; k < 2000; ++k) {
    Eigen::Vector3d q, nrm, on, n_on;
    double d2 = 0, d_on = 0;
    sample.nearest(Eigen::Vector3d(u(rng), u(rng), u(rng)), &q, &nrm, &d2);
    target.nearest(q, &on, &n_on, &d_on);
    EXPECT_LT(std::sqrt(d_on), 1e-12);
    EXPECT_NEAR(std::abs(nrm.dot(n_on)), 1.0, 1e-12);
    reached.push_back(q);
  }
  const IcpTarget cloud = IcpTarget::fromPoints(reached);
  const IcpTarget part = cloud.sampled(100);
  for (int k = 0; k < 200; ++k) {
    Eigen::Vector3d q, nrm, on, n_on;
    double d2 = 0, d_on = 0;
    part.nearest(Eigen::Vector3d(u(rng), u(rng), u(rng)), &q, &nrm, &d2);
    cloud.nearest(q, &on, &n_on, &d_on);
    EXPECT_EQ(d_on, 0.0);  // one of the cloud's points
  }
}

TEST(TriangleTree, QuadsAreSplitAndBadMeshesRejected) {
  Mesh quad;
  quad.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  quad.quads = {Eigen::Vector4i(0, 1, 2, 3)};
  const TriangleTree tree(quad);
  EXPECT_EQ(tree.triangles().size(), 2u);
  EXPECT_NEAR(tree.closest({0.25, 0.75, -2}).distance, 2.0, 1e-15);
  Mesh empty;
  empty.vertices = {{0, 0, 0}};
  EXPECT_NE(test::inputErrorOf([&] { TriangleTree t(empty); }).find("no faces"), std::string::npos);
  Mesh bad = quad;
  bad.quads[0][2] = 9;
  test::inputErrorOf([&] { TriangleTree t(bad); });
}

}  // namespace
}  // namespace vdbscan
