// Vertex classes from dihedral-angle sums and signed deviations against analytic answers (a
// box offset by a known amount, a sphere); the mesh helpers themselves are tested in
// tests/geometry/test_mesh_ops.cc.
#include <gtest/gtest.h>

#include "support/inspect_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/inspect/deviation.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

TEST(VertexClasses, BoxHasEightCornersAndItsEdges) {
  const Mesh box = refineMesh(test::cadPart(), 2.0);
  std::vector<double> sums;
  const auto cls = classifyVertices(box, {}, &sums);
  int counts[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < box.vertices.size(); ++i) {
    const int on = test::boxFacesAt(box.vertices[i]);
    // Exact sums: 0 on a face, two 90° crease edges on an edge, three at a corner.
    const double expected = on == 1 ? 0.0 : on == 2 ? 180.0 : 270.0;
    EXPECT_NEAR(sums[i], expected, 1e-9);
    const VertexClass want = on == 1   ? VertexClass::Planar
                             : on == 2 ? VertexClass::Edge
                                       : VertexClass::Corner;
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

TEST(VertexClasses, NamesRoundTrip) {
  for (int c = 0; c < kVertexClassCount; ++c) {
    const auto vc = static_cast<VertexClass>(c);
    EXPECT_EQ(parseEnum<VertexClass>(toString(vc)), vc);
  }
  EXPECT_EQ(toString(VertexClass::Corner), "corner");
  EXPECT_NE(test::inputErrorOf([] { parseEnum<VertexClass>("crease"); }).find("planar, curved, edge, corner"),
            std::string::npos);
}

TEST(Deviation, OffsetBoxesGiveTheOffsetAndTheErosion) {
  // Reconstruction: the box grown (then shrunk) by 0.3 mm on every side. Grown, every CAD
  // vertex is exactly 0.3 mm inside it (positive: the reconstruction is outside the CAD); at an
  // edge or corner the nearest point of the bigger box is still 0.3 mm away. Shrunk, a face
  // vertex is 0.3 mm outside (more within 0.3 mm of an edge), an edge vertex 0.3 sqrt(2) from
  // the smaller box's edge and a corner 0.3 sqrt(3) from its corner: the erosion pattern of
  // the CT paper, exactly.
  const Mesh cad = test::cadPart();
  for (double delta : {0.3, -0.3}) {
    const Mesh recon = test::offsetPart(1.7, delta);
    DeviationOptions o;
    o.sample_spacing = 2.0;
    DeviationSummary s;
    const DeviationResult r = measureDeviation(recon, cad, o, &s);
    SCOPED_TRACE(s.briefReport());
    for (std::size_t i = 0; i < r.cad.vertices.size(); ++i) {
      // The analytic distance to the offset box (half sizes h + delta): inside it the gap to
      // the nearest face, outside the norm of the excess.
      const Eigen::Vector3d q =
          r.cad.vertices[i].cwiseAbs() - (Eigen::Vector3d(5, 20, 45).array() + delta).matrix();
      const double expected = delta > 0 ? -q.maxCoeff() : -q.cwiseMax(0.0).norm();
      EXPECT_NEAR(r.signed_distance[i], expected, 1e-12);
    }
    auto cls = [&](VertexClass c) { return s.per_class[static_cast<int>(c)]; };
    const double scale_edge = delta > 0 ? 1 : std::sqrt(2.0), scale_corner = delta > 0 ? 1 : std::sqrt(3.0);
    EXPECT_NEAR(cls(VertexClass::Planar).median, 0.3, 1e-12);
    EXPECT_NEAR(cls(VertexClass::Edge).median, 0.3 * scale_edge, 1e-12);
    EXPECT_NEAR(cls(VertexClass::Corner).median, 0.3 * scale_corner, 1e-12);
    EXPECT_NEAR(s.overall.median, 0.3, 1e-12);  // most vertices are planar
    EXPECT_NEAR(delta > 0 ? s.overall.max_positive : s.overall.max_negative, delta * scale_corner, 1e-12);
    EXPECT_EQ(delta > 0 ? s.overall.max_negative : s.overall.max_positive, 0.0);
    EXPECT_EQ(cls(VertexClass::Corner).count, 8u);
    EXPECT_EQ(cls(VertexClass::Edge).count, 4u * (7 + 31 + 63));
    EXPECT_EQ(s.overall.count, r.cad.vertices.size());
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
  DeviationSummary s;
  const DeviationResult r = measureDeviation(recon, cad, {}, &s);
  for (double d : r.signed_distance) EXPECT_NEAR(d, 1.0, 0.01);
  EXPECT_EQ(s.per_class[static_cast<int>(VertexClass::Curved)].count, cad.vertices.size());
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
