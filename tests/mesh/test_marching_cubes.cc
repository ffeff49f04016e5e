// Classic marching cubes with face-mean disambiguation: closed, oriented and manifold on
// random fields full of ambiguous faces (checked by the independent face-list checker), the
// same mesh for any thread count, and a sphere's area and volume against the analytic ones.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mesh/mesh_checks.h"
#include "support/test_support.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/mesh/marching_cubes.h"

namespace vdbscan {
namespace {

openvdb::FloatGrid::Ptr randomField(int n, unsigned seed, float background) {
  initializeOpenVDB();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  auto g = openvdb::FloatGrid::create(background);
  auto acc = g->getAccessor();
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) acc.setValue(openvdb::Coord(i, j, k), u(rng));
  return g;
}

TEST(MarchingCubes, RandomFieldsGiveClosedManifoldSurfaces) {
  for (unsigned seed : {1u, 2u, 3u}) {
    // White noise in [0, 1) at iso 0.5: about a third of the faces with crossings are
    // ambiguous; material touches every side of the box, closed against the background 0.
    auto g = randomField(14, seed, 0.0f);
    MarchingCubesOptions o;
    o.iso = 0.5;
    o.parallelism.threads = 1;
    MarchingCubesSummary s;
    const Mesh m = marchingCubes(*g, o, &s);
    EXPECT_GT(s.ambiguous_faces, 500u);
    const test::TopologyReport t = test::checkTopology(m);
    EXPECT_TRUE(t.closed) << t.problem << " boundary " << t.boundary_edges << " nonmanifold "
                          << t.nonmanifold_edges;
    EXPECT_TRUE(t.oriented) << t.problem;
    EXPECT_TRUE(t.vertex_manifold) << t.problem;
    // Outward faces enclose a positive volume: half the samples are inside.
    EXPECT_GT(enclosedVolume(m), 0.0);
    o.parallelism.threads = 2;
    const Mesh m2 = marchingCubes(*g, o);
    ASSERT_EQ(m2.vertices.size(), m.vertices.size());
    ASSERT_EQ(m2.triangles.size(), m.triangles.size());
    EXPECT_TRUE(m2.vertices == m.vertices);
    EXPECT_TRUE(m2.triangles == m.triangles);
  }
  // Inside below (a distance field): the complement, also closed, with background 2 outside.
  auto g = randomField(10, 9, 2.0f);
  MarchingCubesOptions o;
  o.iso = 0.5;
  o.inside_above = false;
  const test::TopologyReport t = test::checkTopology(marchingCubes(*g, o));
  EXPECT_TRUE(t.ok()) << t.problem;
}

TEST(MarchingCubes, SphereAreaAndVolume) {
  // Density 1 - r / R sampled on 0.5 x 0.5 x 0.75 voxels (anisotropic), iso 0: the sphere of
  // radius R = 10. Linear interpolation of a distance-like field puts vertices within O(h^2 / R)
  // of the sphere; the inscribed triangles lose O(h^2 / R^2) of the area and volume (the run:
  // 0.11 % and 0.21 %); bounds 0.4 % and 0.6 %, about 3 times that.
  initializeOpenVDB();
  const openvdb::Vec3d h(0.5, 0.5, 0.75);
  Workspace ws = Workspace::withSpacing(h);
  auto g = ws.create<openvdb::FloatGrid>("density", -1.0f);
  auto acc = g->getAccessor();
  const double R = 10.0;
  for (int k = -16; k <= 16; ++k)
    for (int j = -24; j <= 24; ++j)
      for (int i = -24; i <= 24; ++i) {
        const openvdb::Vec3d p = g->transform().indexToWorld(openvdb::Coord(i, j, k));
        const double v = 1.0 - p.length() / R;
        if (v > -0.5) acc.setValue(openvdb::Coord(i, j, k), float(v));
      }
  MarchingCubesOptions o;
  o.iso = 0.0;
  MarchingCubesSummary s;
  const Mesh m = marchingCubes(*g, o, &s);
  const test::TopologyReport t = test::checkTopology(m);
  EXPECT_TRUE(t.ok()) << t.problem;
  EXPECT_EQ(t.genus, 0);
  EXPECT_EQ(t.components, 1);
  const double area = surfaceArea(m), volume = enclosedVolume(m);
  EXPECT_NEAR(area / (4 * M_PI * R * R), 1.0, 0.004);
  EXPECT_NEAR(volume / (4.0 / 3.0 * M_PI * R * R * R), 1.0, 0.006);
  double worst = 0;
  for (const auto& v : m.vertices) worst = std::max(worst, std::abs(v.norm() - R));
  EXPECT_LT(worst, 0.028);  // h^2 / (2 R) for the 0.75 slices (the run: 0.007)
  std::printf("sphere: area %.5f, volume %.5f of analytic; worst radial error %.4f\n",
              area / (4 * M_PI * R * R), volume / (4.0 / 3.0 * M_PI * R * R * R), worst);
}

TEST(MarchingCubes, BackgroundInsideIsRejected) {
  auto g = randomField(4, 1, 1.0f);
  MarchingCubesOptions o;
  o.iso = 0.5;
  EXPECT_NE(test::inputErrorOf([&] { marchingCubes(*g, o); }).find("background"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
