#include <gtest/gtest.h>

#include <cmath>

#include "geometry/mesh_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {
namespace {

const double kPi = std::acos(-1.0);

void expectClosedManifoldOriented(const MeshTopology& t) {
  EXPECT_TRUE(t.closed);
  EXPECT_TRUE(t.manifold);
  EXPECT_TRUE(t.oriented);
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_EQ(t.nonmanifold_edges, 0u);
  EXPECT_EQ(t.nonmanifold_vertices, 0u);
  EXPECT_EQ(t.misoriented_edges, 0u);
}

TEST(MeshTopology, CubeOfQuadsIsASphere) {
  const MeshTopology t = analyzeTopology(test::cubeMesh());
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.vertex_count, 8u);
  EXPECT_EQ(t.edge_count, 12u);
  EXPECT_EQ(t.face_count, 6u);
  EXPECT_EQ(t.components, 1u);
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_EQ(t.genus, 0);
}

TEST(MeshTopology, IcosphereHasGenusZero) {
  const MeshTopology t = analyzeTopology(test::icosphere(3));
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.face_count, 20u * 64u);
  EXPECT_EQ(t.edge_count, 30u * 64u);
  EXPECT_EQ(t.vertex_count, 10u * 64u + 2u);
  EXPECT_EQ(t.genus, 0);
}

TEST(MeshTopology, TorusOfQuadsHasGenusOne) {
  const MeshTopology t = analyzeTopology(test::torusMesh(24, 12));
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.vertex_count, 288u);
  EXPECT_EQ(t.edge_count, 576u);
  EXPECT_EQ(t.face_count, 288u);
  EXPECT_EQ(t.euler_characteristic, 0);
  EXPECT_EQ(t.genus, 1);
}

TEST(MeshTopology, DoubleTorusHasGenusTwo) {
  const MeshTopology t = analyzeTopology(test::doubleTorus());
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.components, 1u);
  EXPECT_EQ(t.euler_characteristic, -2);
  EXPECT_EQ(t.genus, 2);
}

TEST(MeshTopology, GenusAddsUpOverComponents) {
  Mesh m = test::icosphere(1);
  Mesh torus = test::torusMesh(16, 8);
  torus.transform(Eigen::Affine3d(Eigen::Translation3d(10, 0, 0)));
  m.append(torus);
  const MeshTopology t = analyzeTopology(m);
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.components, 2u);
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_EQ(t.genus, 1);
}

TEST(MeshTopology, HoleGivesBoundaryEdges) {
  Mesh m = test::icosphere(2);
  m.triangles.erase(m.triangles.begin() + 5);
  m.normals.clear();
  const MeshTopology t = analyzeTopology(m);
  EXPECT_FALSE(t.closed);
  EXPECT_TRUE(t.manifold);  // a rim vertex is a half-disc, still manifold
  EXPECT_TRUE(t.oriented);
  EXPECT_EQ(t.boundary_edges, 3u);
  EXPECT_EQ(t.euler_characteristic, 1);  // a disc
  EXPECT_EQ(t.genus, -1);

  Mesh cube = test::cubeMesh();
  cube.quads.pop_back();
  const MeshTopology c = analyzeTopology(cube);
  EXPECT_FALSE(c.closed);
  EXPECT_EQ(c.boundary_edges, 4u);
  EXPECT_EQ(c.nonmanifold_vertices, 0u);
}

TEST(MeshTopology, ThreeFacesOnOneEdgeAreNonManifold) {
  Mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}, {0.5, 0, 1}};
  m.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const MeshTopology t = analyzeTopology(m);
  EXPECT_EQ(t.nonmanifold_edges, 1u);
  EXPECT_EQ(t.nonmanifold_vertices, 2u);  // the edge's two end points
  EXPECT_EQ(t.boundary_edges, 6u);
  EXPECT_EQ(t.edge_count, 7u);
  EXPECT_FALSE(t.manifold);
  EXPECT_FALSE(t.closed);
  EXPECT_EQ(t.genus, -1);
}

TEST(MeshTopology, BowTieVertexIsNonManifold) {
  const MeshTopology t = analyzeTopology(test::bowTie(8));
  EXPECT_TRUE(t.closed);
  EXPECT_EQ(t.nonmanifold_edges, 0u);
  EXPECT_EQ(t.nonmanifold_vertices, 1u);
  EXPECT_FALSE(t.manifold);
  EXPECT_TRUE(t.oriented);
  EXPECT_EQ(t.components, 1u);
  EXPECT_EQ(t.genus, -1);
  // Two cones that share the apex: V = 1 + 2*9, E = 2*24, F = 2*16.
  EXPECT_EQ(t.euler_characteristic, 19 - 48 + 32);
}

TEST(MeshTopology, FlippedFaceIsNotOriented) {
  Mesh m = test::icosphere(1);
  std::swap(m.triangles[7][0], m.triangles[7][1]);
  const MeshTopology t = analyzeTopology(m);
  EXPECT_TRUE(t.closed);
  EXPECT_TRUE(t.manifold);
  EXPECT_FALSE(t.oriented);
  EXPECT_EQ(t.misoriented_edges, 3u);
  EXPECT_EQ(t.genus, -1);
}

TEST(MeshTopology, UnusedVerticesAndDegenerateFacesAreLeftOut) {
  Mesh m = test::cubeMesh();
  m.vertices.emplace_back(9, 9, 9);
  m.triangles.emplace_back(0, 0, 1);
  const MeshTopology t = analyzeTopology(m);
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.vertex_count, 8u);
  EXPECT_EQ(t.face_count, 6u);
  EXPECT_EQ(t.degenerate_faces, 1u);
  EXPECT_EQ(t.genus, 0);

  const MeshTopology none = analyzeTopology(Mesh());
  EXPECT_EQ(none.vertex_count, 0u);
  EXPECT_FALSE(none.closed);
  EXPECT_EQ(none.genus, -1);

  Mesh bad = test::cubeMesh();
  bad.quads[0][0] = 99;
  EXPECT_THROW(analyzeTopology(bad), InputError);
}

TEST(MeshTopology, LargeQuadTorus) {
  // 480,000 quads: the size of a mesher's output at moderate resolution. Its speed is
  // benchmarks/bench_mesher.cc's BM_AnalyzeTopology.
  const Mesh m = test::torusMesh(800, 600);
  const MeshTopology t = analyzeTopology(m);
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.genus, 1);
  EXPECT_EQ(t.face_count, 480000u);
}

TEST(MeshTopology, BriefReportAndFacts) {
  const MeshTopology t = analyzeTopology(test::torusMesh(8, 6));
  EXPECT_EQ(t.briefReport(), "closed, manifold, oriented, 1 component(s), Euler characteristic 0, genus 1");
  const nlohmann::json j = meshFactsJson(test::torusMesh(8, 6), t);
  EXPECT_EQ(j["quads"], 48);
  EXPECT_EQ(j["genus"], 1);
  EXPECT_EQ(j["closed"], true);
  Mesh open = test::torusMesh(8, 6);
  open.quads.pop_back();
  EXPECT_EQ(analyzeTopology(open).briefReport().rfind("OPEN (4 boundary edges), ", 0), 0u);
}

TEST(MeshArea, CubeIsExact) {
  const Mesh c = test::cubeMesh(3.0);
  EXPECT_NEAR(surfaceArea(c), 54.0, 1e-12);
  EXPECT_NEAR(enclosedVolume(c), 27.0, 1e-12);

  // Far from the origin the volume must not lose its digits.
  Mesh far = c;
  far.transform(Eigen::Affine3d(Eigen::Translation3d(1e7, -2e7, 3e7)));
  EXPECT_NEAR(enclosedVolume(far), 27.0, 1e-6);

  // Reversing every face flips the sign.
  Mesh inside = c;
  for (auto& q : inside.quads) std::swap(q[1], q[3]);
  EXPECT_NEAR(enclosedVolume(inside), -27.0, 1e-12);
}

TEST(MeshArea, FineSphereWithinDiscretisationBound) {
  const double r = 2.0;
  const Mesh s = test::icosphere(5, r, Eigen::Vector3d(1, -1, 0.5));
  // The polyhedron is convex, holds the ball of radius h (its smallest face-plane distance from
  // the centre) and is held by the ball of radius r; area and volume are monotone under
  // inclusion of convex bodies, so both lie between the two balls' values.
  double h = r;
  for (const auto& t : s.triangles) {
    const Eigen::Vector3d a = s.vertices[t[0]] - Eigen::Vector3d(1, -1, 0.5);
    const Eigen::Vector3d n =
        (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).normalized();
    h = std::min(h, std::abs(n.dot(a)));
  }
  ASSERT_GT(h, 0.999 * r);  // level 5 is fine enough for the bound to be tight
  const double area = surfaceArea(s), volume = enclosedVolume(s);
  EXPECT_GE(area, 4 * kPi * h * h);
  EXPECT_LE(area, 4 * kPi * r * r);
  EXPECT_GE(volume, 4.0 / 3.0 * kPi * h * h * h);
  EXPECT_LE(volume, 4.0 / 3.0 * kPi * r * r * r);
}

TEST(MeshArea, TorusVolumeAndAreaApproachPappus) {
  const double R = 2.0, r = 0.5;
  const Mesh t = test::torusMesh(400, 200, R, r);
  // Pappus: V = 2 pi^2 R r^2, A = 4 pi^2 R r; the inscribed grid is short by O(h^2).
  EXPECT_NEAR(enclosedVolume(t) / (2 * kPi * kPi * R * r * r), 1.0, 1e-3);
  EXPECT_NEAR(surfaceArea(t) / (4 * kPi * kPi * R * r), 1.0, 1e-3);
}

TEST(MeshWeld, ExactWeldJoinsSeparatedFaces) {
  // A cube as a "triangle soup" of 6 quads with 4 private vertices each (as STL stores it).
  const Mesh c = test::cubeMesh(1.0);
  Mesh soup;
  for (std::size_t i = 0; i < c.quads.size(); ++i) {
    const int base = static_cast<int>(soup.vertices.size());
    for (int k = 0; k < 4; ++k) soup.vertices.push_back(c.vertices[c.quads[i][k]]);
    soup.quads.emplace_back(base, base + 1, base + 2, base + 3);
    soup.quad_labels.push_back(static_cast<int>(i));
  }
  const MeshTopology before = analyzeTopology(soup);
  EXPECT_EQ(before.components, 6u);
  EXPECT_EQ(before.boundary_edges, 24u);

  const Mesh welded = weldVertices(soup, 0.0);
  EXPECT_EQ(welded.vertices.size(), 8u);
  EXPECT_EQ(welded.quads.size(), 6u);
  EXPECT_EQ(welded.quad_labels, (std::vector<std::int32_t>{0, 1, 2, 3, 4, 5}));
  const MeshTopology after = analyzeTopology(welded);
  expectClosedManifoldOriented(after);
  EXPECT_EQ(after.genus, 0);
  EXPECT_NEAR(enclosedVolume(welded), 1.0, 1e-12);

  // -0 and +0 are one position.
  Mesh z;
  z.vertices = {{0.0, 1, 1}, {-0.0, 1, 1}};
  EXPECT_EQ(weldVertices(z, 0.0).vertices.size(), 1u);
}

TEST(MeshWeld, ToleranceMergesNearVerticesAndCollapsesFaces) {
  Mesh c = test::cubeMesh(1.0);
  Mesh soup;
  for (const auto& q : c.quads) {
    const int base = static_cast<int>(soup.vertices.size());
    for (int k = 0; k < 4; ++k) {
      const double d = 1e-9 * static_cast<double>(soup.vertices.size() + 1);  // all distinct
      soup.vertices.push_back(c.vertices[q[k]] + Eigen::Vector3d(d, -d, 0));
    }
    soup.quads.emplace_back(base, base + 1, base + 2, base + 3);
  }
  EXPECT_EQ(weldVertices(soup, 0.0).vertices.size(), 24u);
  const Mesh welded = weldVertices(soup, 1e-6);
  EXPECT_EQ(welded.vertices.size(), 8u);
  EXPECT_TRUE(analyzeTopology(welded).closed);
  // The first vertex at each place is kept, with its own position.
  EXPECT_EQ(welded.vertices[0], soup.vertices[0]);

  // A quad with one short side becomes a triangle; a triangle with a short side disappears.
  Mesh q;
  q.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1e-4, 0}, {0, 1, 0}, {5, 5, 5}};
  q.quads = {{0, 1, 2, 3}};
  q.quad_labels = {4};
  q.triangles = {{1, 2, 4}};
  q.triangle_labels = {9};
  const Mesh w = weldVertices(q, 1e-3);
  EXPECT_EQ(w.vertices.size(), 4u);
  ASSERT_EQ(w.triangles.size(), 1u);
  EXPECT_TRUE(w.quads.empty());
  EXPECT_EQ(w.triangles[0], Eigen::Vector3i(1, 2, 0));
  EXPECT_EQ(w.triangle_labels, std::vector<std::int32_t>{4});
  EXPECT_TRUE(w.quad_labels.empty());

  EXPECT_THROW(weldVertices(q, -1.0), InputError);
  EXPECT_THROW(weldVertices(q, std::nan("")), InputError);
}

TEST(MeshTopology, RealBunnyIsClosedGenusZero) {
  VDBSCAN_REQUIRE_DATA(path, "meshes/bunny-lowres.obj");
  const Mesh bunny = readMesh(path);
  EXPECT_EQ(bunny.vertices.size(), 1839u);
  EXPECT_EQ(bunny.triangles.size(), 3674u);
  const MeshTopology t = analyzeTopology(bunny);
  expectClosedManifoldOriented(t);
  EXPECT_EQ(t.components, 1u);
  EXPECT_EQ(t.genus, 0);
  EXPECT_GT(enclosedVolume(bunny), 0);
}

}  // namespace
}  // namespace vdbscan
