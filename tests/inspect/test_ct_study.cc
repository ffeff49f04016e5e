// One setting of the CT accuracy paper's parameter study, end to end: a phantom of its test
// part (synth/ct_phantom.h) scanned at its reference parameters with a realistic medical-CT
// point spread, meshed at the moment-preserving threshold, registered and measured. The full
// table (orientations, slice widths, thresholds) is printed by `bench_inspect --study`
// (docs/inspection.md).
#include <gtest/gtest.h>

#include <cstdio>

#include "support/ct_fixtures.h"
#include "support/inspect_fixtures.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/synth/ct_phantom.h"

namespace vdbscan {
namespace {

TEST(CtStudy, SharpFeaturesBeatThePapersEdgeAndCornerErosion) {
  const Mesh cad = test::cadPart();  // mm: the paper's 10 x 40 x 90 mm aluminium block
  // The paper's reference acquisition: 0.205 mm pixels, 1 mm slice step, 1.5 mm slice
  // thickness, part axis along the scan axis. Point spread: in-plane Gaussian sigma 0.3 mm
  // (FWHM 0.71 mm, a sharp medical kernel), the 1.5 mm box slice profile; noise 0.5 % of the
  // air-to-aluminium contrast.
  CtPhantomOptions po = test::paperScanner(test::CtUnits::Millimetres);
  po.noise_sigma = 5.0;
  po.subsamples = 4;
  po.slice_subsamples = 16;
  CtPhantomSummary ps;
  const auto phantom = makeCtPhantom(cad, po, &ps);
  const auto& density = *phantom;

  InspectionOptions io;
  io.icp.initial = Eigen::Affine3d(ps.scan_from_part.inverse());
  io.deviation.sample_spacing = 1.0;  // a uniform CAD triangulation, as the paper's
  io.ct.threshold.method = ThresholdMethod::MomentPreserving;
  auto run = [&](bool sharp) {
    io.ct.sharp_features = sharp;
    InspectionSummary s;
    inspectCtVolume(density, cad, io, &s);
    return s;
  };
  const InspectionSummary plain = run(false), sharp = run(true);
  auto median = [](const InspectionSummary& s, VertexClass c) {
    return s.deviation.per_class[static_cast<int>(c)].median;
  };
  SCOPED_TRACE("plain:\n" + plain.briefReport() + "\nsharp:\n" + sharp.briefReport());
  std::printf("sharp medians: edge %.4f corner %.4f planar %.4f; plain edge %.4f\n",
              median(sharp, VertexClass::Edge), median(sharp, VertexClass::Corner),
              median(sharp, VertexClass::Planar), median(plain, VertexClass::Edge));
  // The paper, reference parameters (its section 4.2): edges 0.34 mm, corners 0.74 mm,
  // planar 0.03 mm. The study table (docs/inspection.md, MPM, sharp, 0.5 mm CAD spacing) has
  // edges 0.203, corners 0.482, planar 0.002; the bounds are the paper's own numbers.
  EXPECT_LT(median(sharp, VertexClass::Edge), 0.34);
  EXPECT_LT(median(sharp, VertexClass::Corner), 0.74);
  EXPECT_LT(median(sharp, VertexClass::Planar), 0.03);
  // And near what this pipeline measures (edge 0.2033, corner 0.4818, planar 0.0024 mm; plain
  // edges 0.2768), each with a stated margin: 15 % on edges and corners, 0.002 mm on planar
  // (a fraction of a voxel either way), so that a regression well inside the paper's bounds
  // still fails.
  EXPECT_NEAR(median(sharp, VertexClass::Edge), 0.2033, 0.15 * 0.2033);
  EXPECT_NEAR(median(sharp, VertexClass::Corner), 0.4818, 0.15 * 0.4818);
  EXPECT_NEAR(median(sharp, VertexClass::Planar), 0.0024, 0.002);
  // Sharp-feature placement is what removes the erosion: plain meshing rounds the edges more.
  EXPECT_LT(median(sharp, VertexClass::Edge), median(plain, VertexClass::Edge));
  EXPECT_EQ(sharp.deviation.per_class[static_cast<int>(VertexClass::Corner)].count, 8u);
}

}  // namespace
}  // namespace vdbscan
