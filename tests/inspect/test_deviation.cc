// Vertex classes from dihedral-angle sums, angle-weighted normals, refinement, and signed
// deviations against analytic answers (a box offset by a known amount, a sphere).
#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/inspect/deviation.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

Mesh testPart(double edge) {
  SceneOptions so;
  so.scale = 1000;  // mm: 10 x 40 x 90
  return refineMesh(makeScene("test-part", so), edge);
}

// How many of the box's faces a vertex lies on: 1 face, 2 an edge, 3 a corner.
int facesOn(const Eigen::Vector3d& v) {
  const Eigen::Vector3d half(5, 20, 45);
  int n = 0;
  for (int k = 0; k < 3; ++k) n += std::abs(std::abs(v[k]) - half[k]) < 1e-9;
  return n;
}

TEST(RefineMesh, KeepsTheSurfaceAndBoundsTheEdges) {
  SceneOptions so;
  so.scale = 1000;
  const Mesh box = makeScene("test-part", so);
  const Mesh fine = refineMesh(box, 2.0);
  const MeshTopology topo = analyzeTopology(fine);
  EXPECT_TRUE(topo.closed && topo.manifold && topo.oriented);
  EXPECT_EQ(topo.genus, 0);
  // Area and volume of the box exactly (every new vertex is a midpoint on a face).
  EXPECT_NEAR(surfaceArea(fine), 2 * (10 * 40 + 40 * 90 + 10 * 90), 1e-8);
  EXPECT_NEAR(enclosedVolume(fine), 10 * 40 * 90, 1e-7);
  for (const auto& t : fine.triangles)
    for (int k = 0; k < 3; ++k) EXPECT_LE((fine.vertices[t[k]] - fine.vertices[t[(k + 1) % 3]]).norm(), 2.0 + 1e-12);
  EXPECT_NE(test::inputErrorOf([&] { refineMesh(box, 0); }).find("max_edge"), std::string::npos);
}

TEST(VertexClasses, BoxHasEightCornersAndItsEdges) {
  const Mesh box = testPart(2.0);
  std::vector<double> sums;
  const auto cls = classifyVertices(box, {}, &sums);
  int counts[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < box.vertices.size(); ++i) {
    const int on = facesOn(box.vertices[i]);
    // Exact sums: 0 on a face, two 90° crease edges on an edge, three at a corner.
    const double expected = on == 1 ? 0.0 : on == 2 ? 180.0 : 270.0;
    EXPECT_NEAR(sums[i], expected, 1e-9);
    const VertexClass want = on == 1 ? VertexClass::Planar : on == 2 ? VertexClass::Edge : VertexClass::Corner;
    EXPECT_EQ(cls[i], want) << box.vertices[i].transpose();
    ++counts[static_cast<int>(cls[i])];
  }
  EXPECT_EQ(counts[static_cast<int>(VertexClass::Corner)], 8);
  EXPECT_EQ(counts[static_cast<int>(VertexClass::Curved)], 0);
  // Edge vertices: the 4 edges of each length L are cut into 2^k segments of at most 2 mm
  // (10 -> 8, 40 -> 32, 90 -> 64), each with 2^k - 1 inner vertices.
  EXPECT_EQ(counts[static_cast<int>(VertexClass::Edge)], 4 * (7 + 31 + 63));
}

TEST(VertexClasses, SphereIsCurvedEverywhere) {
  const Mesh sphere = makeScene("sphere");  // resolution 64: about 5.6° between facets
  std::vector<double> sums;
  const auto cls = classifyVertices(sphere, {}, &sums);
  for (std::size_t i = 0; i < cls.size(); ++i) {
    EXPECT_EQ(cls[i], VertexClass::Curved) << "vertex " << i << " sum " << sums[i];
  }
  VertexClassOptions bad;
  bad.edge_min_deg = 1.0;
  EXPECT_NE(test::inputErrorOf([&] { bad.validate(); }).find("edge_min_deg"), std::string::npos);
}

TEST(AngleWeightedNormals, BisectCreasesAndCorners) {
  const Mesh box = testPart(5.0);
  const auto n = angleWeightedNormals(box);
  for (std::size_t i = 0; i < box.vertices.size(); ++i) {
    const Eigen::Vector3d& v = box.vertices[i];
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    const Eigen::Vector3d half(5, 20, 45);
    for (int k = 0; k < 3; ++k)
      if (std::abs(std::abs(v[k]) - half[k]) < 1e-9) expected[k] = v[k] > 0 ? 1 : -1;
    EXPECT_LT((n[i] - expected.normalized()).norm(), 1e-12);
  }
}

TEST(Deviation, OffsetBoxesGiveTheOffsetAndTheErosion) {
  // Reconstruction: the box grown (then shrunk) by 0.3 mm on every side. Grown, every CAD
  // vertex is exactly 0.3 mm inside it (positive: the reconstruction is outside the CAD); at an
  // edge or corner the nearest point of the bigger box is still 0.3 mm away. Shrunk, a face
  // vertex is 0.3 mm outside (more within 0.3 mm of an edge), an edge vertex 0.3 sqrt(2) from
  // the smaller box's edge and a corner 0.3 sqrt(3) from its corner: the erosion pattern of
  // the CT paper, exactly.
  const Mesh cad = makeScene("test-part", [] {
    SceneOptions so;
    so.scale = 1000;
    return so;
  }());
  for (double delta : {0.3, -0.3}) {
    Mesh recon = refineMesh(cad, 1.7);
    for (auto& v : recon.vertices) v += delta * v.cwiseSign();
    DeviationOptions o;
    o.sample_spacing = 2.0;
    const DeviationResult r = measureDeviation(recon, cad, o);
    SCOPED_TRACE(r.briefReport());
    for (std::size_t i = 0; i < r.cad.vertices.size(); ++i) {
      // The analytic distance to the offset box (half sizes h + delta): inside it the gap to
      // the nearest face, outside the norm of the excess.
      const Eigen::Vector3d q = r.cad.vertices[i].cwiseAbs() - (Eigen::Vector3d(5, 20, 45).array() + delta).matrix();
      const double expected = delta > 0 ? -q.maxCoeff() : -q.cwiseMax(0.0).norm();
      EXPECT_NEAR(r.signed_distance[i], expected, 1e-12);
    }
    auto cls = [&](VertexClass c) { return r.per_class[static_cast<int>(c)]; };
    const double scale_edge = delta > 0 ? 1 : std::sqrt(2.0), scale_corner = delta > 0 ? 1 : std::sqrt(3.0);
    EXPECT_NEAR(cls(VertexClass::Planar).median, 0.3, 1e-12);
    EXPECT_NEAR(cls(VertexClass::Edge).median, 0.3 * scale_edge, 1e-12);
    EXPECT_NEAR(cls(VertexClass::Corner).median, 0.3 * scale_corner, 1e-12);
    EXPECT_NEAR(r.overall.median, 0.3, 1e-12);  // most vertices are planar
    EXPECT_NEAR(delta > 0 ? r.overall.max_positive : r.overall.max_negative, delta * scale_corner, 1e-12);
    EXPECT_EQ(delta > 0 ? r.overall.max_negative : r.overall.max_positive, 0.0);
    EXPECT_EQ(cls(VertexClass::Corner).count, 8u);
    EXPECT_EQ(cls(VertexClass::Edge).count, 4u * (7 + 31 + 63));
    EXPECT_EQ(r.overall.count, r.cad.vertices.size());
  }
}

TEST(Deviation, SphereOfKnownRadiusAgainstAConcentricOne) {
  // CAD: a fine sphere of radius 50 mm; reconstruction: the analytic sphere of radius 51 mm
  // meshed very finely. A CAD vertex (on the 50 mm sphere) is 1 mm inside the bigger sphere
  // up to the facet sagitta of the fine mesh, r (1 - cos(pi / resolution)) = 0.0077 mm at
  // 512 segments, so 0.01 mm is the tolerance.
  SceneOptions cad_o, rec_o;
  cad_o.scale = rec_o.scale = 1000;
  cad_o.resolution = 48;
  rec_o.resolution = 512;
  const Mesh cad = makeScene("sphere", cad_o);
  Mesh recon = makeScene("sphere", rec_o);
  for (auto& v : recon.vertices) v *= 51.0 / 50.0;
  const DeviationResult r = measureDeviation(recon, cad);
  for (double d : r.signed_distance) EXPECT_NEAR(d, 1.0, 0.01);
  EXPECT_EQ(r.per_class[static_cast<int>(VertexClass::Curved)].count, cad.vertices.size());
}

TEST(DeviationStats, QuantilesAndExtremesByNearestRank) {
  const std::vector<double> d = {-0.5, 0.1, 0.2, -0.3, 0.4, std::nan(""), 0.05, -0.15, 0.25, 0.35, -0.45};
  const DeviationStats s = deviationStats(d);
  EXPECT_EQ(s.count, 10u);
  // |d| sorted: .05 .1 .15 .2 .25 .3 .35 .4 .45 .5: 50 % -> 5th, 80 % -> 8th.
  EXPECT_DOUBLE_EQ(s.median, 0.25);
  EXPECT_DOUBLE_EQ(s.p80, 0.4);
  EXPECT_DOUBLE_EQ(s.max_positive, 0.4);
  EXPECT_DOUBLE_EQ(s.max_negative, -0.5);
  EXPECT_DOUBLE_EQ(s.max_abs, 0.5);
}

TEST(DeviationColor, DivergingAndClamped) {
  EXPECT_EQ(deviationColor(0, 1), (Color{0, 200, 0}));
  EXPECT_EQ(deviationColor(1, 1), (Color{255, 0, 0}));
  EXPECT_EQ(deviationColor(-5, 1), (Color{0, 0, 255}));
  EXPECT_EQ(deviationColor(std::nan(""), 1), (Color{128, 128, 128}));
}

}  // namespace
}  // namespace vdbscan
