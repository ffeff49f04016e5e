#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

Ray makeRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& towards) {
  return Ray{origin, (towards - origin).normalized()};
}

// Box 0.08 x 0.06 x 0.04 centred on the origin: every face is a plane, so distances must be
// exact to double precision even though Embree traverses in float.
TEST(RayCaster, HitsOnPlanesAreExactInDouble) {
  const RayCaster caster(makeScene("box"));
  EXPECT_EQ(caster.triangleCount(), 12u);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  int hits = 0;
  for (int i = 0; i < 2000; ++i) {
    // From far above (z = 0.5) towards a point on the top face (z = 0.02).
    const Eigen::Vector3d target(0.039 * uni(rng), 0.029 * uni(rng), 0.02);
    const Eigen::Vector3d origin(0.3 * uni(rng), 0.3 * uni(rng), 0.5);
    const Ray ray = makeRay(origin, target);
    RayHit hit;
    ASSERT_TRUE(caster.intersect(ray, &hit));
    ++hits;
    const double exact_t = (origin.z() - 0.02) / -ray.direction.z();
    EXPECT_NEAR(hit.t, exact_t, 1e-14 * exact_t);
    EXPECT_NEAR((hit.point - target).norm(), 0.0, 1e-15);
    EXPECT_NEAR((hit.normal - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-15);
    EXPECT_TRUE(hit.frontFacing(ray.direction));
    // Barycentrics rebuild the point on the hit triangle.
    const auto& tri = caster.mesh().triangles[hit.triangle];
    const auto& v = caster.mesh().vertices;
    const Eigen::Vector3d p = (1 - hit.u - hit.v) * v[tri[0]] + hit.u * v[tri[1]] + hit.v * v[tri[2]];
    EXPECT_NEAR((p - hit.point).norm(), 0.0, 1e-15);
    EXPECT_GE(hit.u, -1e-12);
    EXPECT_GE(hit.v, -1e-12);
    EXPECT_LE(hit.u + hit.v, 1 + 1e-12);
  }
  EXPECT_EQ(hits, 2000);
}

TEST(RayCaster, FarFromTheOriginStaysExact) {
  // Float vertices would lose millimetres 10 km from the origin; the caster stores them
  // relative to the mesh's centre and refines in double.
  Mesh box = makeScene("box");
  const Eigen::Vector3d far(1e4, -2e4, 5e3);
  for (auto& v : box.vertices) v += far;
  const RayCaster caster(box);
  const Eigen::Vector3d origin = far + Eigen::Vector3d(-1.0, 0.01, 0.005);
  RayHit hit;
  ASSERT_TRUE(caster.intersect(Ray{origin, Eigen::Vector3d::UnitX()}, &hit));
  EXPECT_NEAR(hit.t, 1.0 - 0.04, 1e-10);
  EXPECT_NEAR((hit.normal + Eigen::Vector3d::UnitX()).norm(), 0.0, 1e-12);
}

TEST(RayCaster, IntervalAndInsideQueries) {
  const RayCaster caster(makeScene("box"));
  const Ray along_x{Eigen::Vector3d(-1, 0.001, 0.002), Eigen::Vector3d::UnitX()};
  RayHit hit;
  ASSERT_TRUE(caster.intersect(along_x, &hit));
  EXPECT_NEAR(hit.t, 0.96, 1e-15);
  // Skipping the entry face finds the exit face, seen from behind.
  ASSERT_TRUE(caster.intersect(along_x, &hit, 0.97));
  EXPECT_NEAR(hit.t, 1.04, 1e-15);
  EXPECT_FALSE(hit.frontFacing(along_x.direction));
  EXPECT_FALSE(caster.intersect(along_x, &hit, 0.0, 0.95));
  EXPECT_FALSE(caster.intersect(along_x, &hit, 1.05));
  EXPECT_TRUE(caster.occluded(along_x));
  EXPECT_FALSE(caster.occluded(along_x, 0.0, 0.95));
  EXPECT_FALSE(caster.occluded(along_x, 1.05));
  // A t_min just past the entry face (a shadow ray leaving the surface) still finds the exit.
  const Ray from_surface{Eigen::Vector3d(-0.04, 0.001, 0.002), Eigen::Vector3d::UnitX()};
  ASSERT_TRUE(caster.intersect(from_surface, &hit, 1e-9));
  EXPECT_NEAR(hit.t, 0.08, 1e-15);

  EXPECT_TRUE(caster.contains(Eigen::Vector3d(0.01, -0.02, 0.015)));
  EXPECT_FALSE(caster.contains(Eigen::Vector3d(0.05, 0, 0)));
  const RayCaster torus(makeScene("torus"));
  EXPECT_FALSE(torus.contains(Eigen::Vector3d::Zero()));     // the hole
  EXPECT_TRUE(torus.contains(Eigen::Vector3d(0.04, 0, 0)));  // inside the tube
  EXPECT_NEAR(torus.bounds().max().x(), 0.055, 1e-12);
}

TEST(RayCaster, OcclusionAgreesWithClosestHitAndSphereDistancesAreClose) {
  SceneOptions o;
  o.resolution = 256;
  const RayCaster caster(makeScene("sphere", o));
  std::mt19937 rng(11);
  std::normal_distribution<double> gauss;
  int hits = 0;
  for (int i = 0; i < 4000; ++i) {
    const Eigen::Vector3d origin = 0.2 * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    const Eigen::Vector3d target = 0.07 * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    const Ray ray = makeRay(origin, target);
    RayHit hit;
    const bool any = caster.occluded(ray);
    ASSERT_EQ(any, caster.intersect(ray, &hit));
    if (!any) continue;
    ++hits;
    // The hit lies on the inscribed polyhedron: within its sagitta of the true sphere
    // (0.05 * (1 - cos(pi / 128)) = 15 micrometres) and never outside it.
    EXPECT_LE(hit.point.norm(), 0.05 + 1e-12);
    EXPECT_GE(hit.point.norm(), 0.05 * std::cos(3.14159265358979 / 128) - 1e-12);
    EXPECT_GT(hit.normal.dot(hit.point.normalized()), 0.999);
  }
  EXPECT_GT(hits, 1000);
}

TEST(RayCaster, QuadsAreTriangulatedAndBadMeshesRejected) {
  Mesh quad;
  quad.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  quad.quads = {Eigen::Vector4i(0, 1, 2, 3)};
  const RayCaster caster(quad);
  EXPECT_EQ(caster.triangleCount(), 2u);
  RayHit hit;
  ASSERT_TRUE(caster.intersect(Ray{Eigen::Vector3d(0.9, 0.2, 2), -Eigen::Vector3d::UnitZ()}, &hit));
  EXPECT_NEAR(hit.t, 2.0, 1e-15);
  EXPECT_FALSE(hit.frontFacing(Eigen::Vector3d::UnitZ()));

  EXPECT_THROW(RayCaster(Mesh{}), InputError);
  Mesh broken = quad;
  broken.quads.clear();
  broken.triangles = {Eigen::Vector3i(0, 1, 7)};
  EXPECT_THROW(RayCaster{broken}, InputError);
}

}  // namespace
}  // namespace vdbscan
