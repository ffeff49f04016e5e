// The mesh helpers against analytic answers: adjacency against a brute-force edge map,
// refinement of a box (area, volume, edge bound), normals at creases and on a sphere,
// dihedral-angle sums of a box, uniform samples of a surface.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>

#include "geometry/mesh_fixtures.h"
#include "support/inspect_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/mesh_topology.h"

namespace vdbscan {
namespace {

// A 10 x 40 x 90 box centred on the origin (the CT paper's part in mm), of 6 quads.
Mesh box() {
  Mesh m = test::cubeMesh(1.0);
  for (auto& v : m.vertices)
    v = (v - Eigen::Vector3d::Constant(0.5)).cwiseProduct(Eigen::Vector3d(10, 40, 90));
  return m;
}

TEST(TriangleList, TrianglesThenTwoPerQuadAsTriangulate) {
  Mesh m = box();
  m.triangles.emplace_back(0, 1, 2);
  const auto list = triangleList(m);
  Mesh t = m;
  t.triangulate();
  EXPECT_EQ(list, t.triangles);
  EXPECT_EQ(list.front(), Eigen::Vector3i(0, 1, 2));
}

TEST(MeshAdjacency, MatchesABruteForceEdgeMap) {
  Mesh m = test::icosphere(2);
  // A degenerate triangle on an edge of the sphere: it adds that edge twice and (p, p) never.
  const int p0 = m.triangles[0][0], p1 = m.triangles[0][1];
  m.triangles.emplace_back(p0, p0, p1);
  const MeshAdjacency a = meshAdjacency(m);
  std::map<std::pair<int, int>, std::vector<int>> truth;
  std::vector<std::set<int>> around(m.vertices.size());
  for (std::size_t f = 0; f < m.triangles.size(); ++f) {
    const auto& t = m.triangles[f];
    for (int k = 0; k < 3; ++k) {
      around[t[k]].insert(static_cast<int>(f));
      const int p = t[k], q = t[(k + 1) % 3];
      if (p != q) truth[std::minmax(p, q)].push_back(static_cast<int>(f));
    }
  }
  ASSERT_EQ(a.edgeCount(), truth.size());
  std::size_t e = 0;
  for (const auto& [key, faces] : truth) {  // std::map: sorted by (lo, hi), as the edges
    EXPECT_EQ(a.edges[e][0], key.first);
    EXPECT_EQ(a.edges[e][1], key.second);
    ASSERT_EQ(a.facesOnEdge(e), faces.size());
    for (std::size_t i = 0; i < faces.size(); ++i)
      EXPECT_EQ(a.edge_faces[a.edge_face_begin[e] + i], faces[i]);
    ++e;
  }
  for (std::size_t f = 0; f < m.triangles.size(); ++f) {
    const auto& t = m.triangles[f];
    for (int k = 0; k < 3; ++k) {
      const int edge = a.triangle_edges[f][k];
      if (t[k] == t[(k + 1) % 3]) {
        EXPECT_EQ(edge, -1);
        continue;
      }
      ASSERT_GE(edge, 0);
      EXPECT_EQ(a.edges[edge][0], std::min(t[k], t[(k + 1) % 3]));
      EXPECT_EQ(a.edges[edge][1], std::max(t[k], t[(k + 1) % 3]));
    }
  }
  for (std::size_t v = 0; v < m.vertices.size(); ++v) {
    ASSERT_EQ(a.facesAroundVertex(v), around[v].size());
    EXPECT_TRUE(
        std::equal(around[v].begin(), around[v].end(), a.vertex_faces.begin() + a.vertex_face_begin[v]));
  }
  // The closed icosphere: every edge has two faces, the degenerate triangle's two more.
  for (std::size_t i = 0; i < a.edgeCount(); ++i) {
    const bool extra = a.edges[i] == std::array<std::int32_t, 2>{std::min(p0, p1), std::max(p0, p1)};
    EXPECT_EQ(a.facesOnEdge(i), extra ? 4u : 2u);
  }
}

TEST(MeshAdjacency, QuadsAreSplitAndBadMeshesRejected) {
  const MeshAdjacency a = meshAdjacency(box());
  EXPECT_EQ(a.triangles.size(), 12u);
  EXPECT_EQ(a.edgeCount(), 18u);  // 12 box edges and 6 diagonals
  Mesh bad = box();
  bad.quads[0][1] = 99;
  test::inputErrorOf([&] { meshAdjacency(bad); });
}

TEST(RefineMesh, KeepsTheSurfaceAndBoundsTheEdges) {
  const Mesh fine = refineMesh(box(), 2.0);
  const MeshTopology topo = analyzeTopology(fine);
  EXPECT_TRUE(topo.closed && topo.manifold && topo.oriented);
  EXPECT_EQ(topo.genus, 0);
  // Area and volume of the box exactly (every new vertex is a midpoint on a face).
  EXPECT_NEAR(surfaceArea(fine), 2 * (10 * 40 + 40 * 90 + 10 * 90), 1e-8);
  EXPECT_NEAR(enclosedVolume(fine), 10 * 40 * 90, 1e-7);
  for (const auto& t : fine.triangles)
    for (int k = 0; k < 3; ++k)
      EXPECT_LE((fine.vertices[t[k]] - fine.vertices[t[(k + 1) % 3]]).norm(), 2.0 + 1e-12);
  EXPECT_NE(test::inputErrorOf([&] { refineMesh(box(), 0); }).find("max_edge"), std::string::npos);
}

TEST(AngleWeightedNormals, BisectCreasesAndCorners) {
  const Mesh fine = refineMesh(box(), 5.0);
  const auto n = angleWeightedNormals(fine);
  for (std::size_t i = 0; i < fine.vertices.size(); ++i) {
    const Eigen::Vector3d& v = fine.vertices[i];
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    const Eigen::Vector3d half(5, 20, 45);
    for (int k = 0; k < 3; ++k)
      if (std::abs(std::abs(v[k]) - half[k]) < 1e-9) expected[k] = v[k] > 0 ? 1 : -1;
    EXPECT_LT((n[i] - expected.normalized()).norm(), 1e-12);
  }
}

TEST(FaceAveragedNormals, PlanesAndSpheres) {
  // A flat grid: every normal is the plane's, whatever the quads' split.
  Mesh plane;
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) plane.vertices.emplace_back(x, 0.5 * y * y, 0);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x)
      plane.quads.emplace_back(4 * y + x, 4 * y + x + 1, 4 * y + x + 5, 4 * y + x + 4);
  for (const auto& nv : faceAveragedNormals(plane)) EXPECT_LT((nv - Eigen::Vector3f::UnitZ()).norm(), 1e-6f);
  // An icosphere (320 faces): within 3 degrees of the radial direction.
  const Mesh sphere = test::icosphere(2);
  const auto ns = faceAveragedNormals(sphere);
  for (std::size_t i = 0; i < ns.size(); ++i) {
    EXPECT_GT(ns[i].cast<double>().dot(sphere.vertices[i].normalized()), std::cos(3.0 * M_PI / 180));
  }
  // Unused vertices get zero.
  plane.vertices.emplace_back(9, 9, 9);
  EXPECT_EQ(faceAveragedNormals(plane).back(), Eigen::Vector3f::Zero());
}

TEST(DihedralAngleSums, ZeroOnFacesAndTheCreasesOfABox) {
  const Mesh fine = refineMesh(box(), 3.0);
  const auto sums = dihedralAngleSums(fine);
  for (std::size_t i = 0; i < fine.vertices.size(); ++i) {
    const int on = test::boxFacesAt(fine.vertices[i]);
    EXPECT_NEAR(sums[i], on == 1 ? 0.0 : on == 2 ? 180.0 : 270.0, 1e-9) << fine.vertices[i].transpose();
  }
  // An open mesh: the boundary edges count nothing, so a folded pair of triangles gives the
  // fold's angle to the two vertices of the shared edge only.
  Mesh fold;
  fold.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 1}};
  fold.triangles = {{0, 1, 2}, {1, 0, 3}};
  const auto s = dihedralAngleSums(fold);
  EXPECT_NEAR(s[0], 45.0, 1e-12);
  EXPECT_NEAR(s[1], 45.0, 1e-12);
  EXPECT_EQ(s[2], 0.0);
  EXPECT_EQ(s[3], 0.0);
}

TEST(SamplePointsOnSurface, OnTheFacesUniformlyAndRepeatably) {
  const Mesh m = box();
  std::vector<Eigen::Vector3d> pts, normals, again;
  samplePointsOnSurface(m, 60000, 7, &pts, &normals);
  samplePointsOnSurface(m, 60000, 7, &again);
  ASSERT_EQ(pts.size(), 60000u);
  EXPECT_EQ(pts, again);
  // Each point on a face, its normal that face's outward normal; the count per face in
  // proportion to its area (binomial, 5 standard deviations).
  const Eigen::Vector3d half(5, 20, 45);
  const double area = 2 * (10 * 40 + 40 * 90 + 10 * 90);
  int per_axis[3] = {0, 0, 0};
  for (std::size_t i = 0; i < pts.size(); ++i) {
    int axis = -1;
    for (int k = 0; k < 3; ++k)
      if (std::abs(std::abs(pts[i][k]) - half[k]) < 1e-9) axis = k;
    ASSERT_GE(axis, 0) << pts[i].transpose();
    EXPECT_LE((pts[i].cwiseAbs() - half).maxCoeff(), 1e-9);
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    expected[axis] = pts[i][axis] > 0 ? 1 : -1;
    EXPECT_LT((normals[i] - expected).norm(), 1e-12);
    ++per_axis[axis];
  }
  for (int k = 0; k < 3; ++k) {
    const double share = 2 * (4 * half[(k + 1) % 3] * half[(k + 2) % 3]) / area;
    const double sd = std::sqrt(pts.size() * share * (1 - share));
    EXPECT_NEAR(per_axis[k], share * pts.size(), 5 * sd) << "axis " << k;
  }
  Mesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.triangles = {{0, 1, 2}};
  EXPECT_NE(test::inputErrorOf([&] { samplePointsOnSurface(flat, 5, 1, &pts); }).find("no area"),
            std::string::npos);
}

}  // namespace
}  // namespace vdbscan
