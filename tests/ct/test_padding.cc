// Padding detection (ct/padding.h) on the case: a simulated scan of the CT paper's test
// part whose circular field of view is padded with -2000 (air 24, material 2330, the values of
// the 512 x 512 x 361 int16 scan of issue #18), read as a raw reader with no background would
// keep it. Ground truth: the padded share of the slices (circle inscribed in the slice, known
// geometry), the half-way threshold (24 + 2330) / 2, the part's volume.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_support.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/ct/padding.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

constexpr double kAir = 24, kMaterial = 2330, kPadding = -2000;

// The test part in mm (10 x 40 x 90, axis along z), 0.5 mm pixels, 1 mm slices, noise 20.
// 20 mm of margin put the part (half-diagonal 20.6 mm in the slice) inside the field of view,
// the circle of diameter 50 mm inscribed in the 50 x 80 mm slice.
CtPhantomOptions paddedScanner() {
  CtPhantomOptions o;
  o.spacing = openvdb::Vec3d(0.5, 0.5, 1.0);
  o.slice_thickness = 1.0;
  o.blur_sigma = 0.3;
  o.margin = 20.0;
  o.background_value = kAir;
  o.material_value = kMaterial;
  o.noise_sigma = 20.0;
  o.subsamples = 4;
  o.slice_subsamples = 4;
  o.fov_padding = kPadding;
  return o;
}

Mesh partMm() {
  SceneOptions so;
  so.scale = 1000;
  return makeScene("test-part", so);
}

TEST(Padding, FoundOnAPaddedCircularFieldOfView) {
  CtPhantomSummary ps;
  const auto grid = makeCtPhantom(partMm(), paddedScanner(), &ps);
  const Histogram h = computeHistogram(*grid);
  const PaddingReport p = detectPadding(*grid, h);
  SCOPED_TRACE(p.message);
  ASSERT_TRUE(p.found);
  EXPECT_EQ(p.value, kPadding);
  // The share outside the inscribed circle: 1 - pi r^2 / (W H) with the slice W x H; the
  // lattice counts it to about a pixel row along the circle (0.5 mm of 157 mm): 0.01.
  const double W = ps.dims.x() * 0.5, H = ps.dims.y() * 0.5, r = 0.5 * std::min(W, H);
  EXPECT_NEAR(p.fraction, 1 - M_PI * r * r / (W * H), 0.01);
  EXPECT_EQ(p.outside_fov, 1.0);             // the detector's circle is the scanner's
  EXPECT_GT(p.next_value, kAir - 8 * 20.0);  // the next value is the air's noise floor
  EXPECT_NE(p.briefReport().find("padding -2000"), std::string::npos) << p.briefReport();
  const Histogram without = histogramWithoutPadding(h, p);
  EXPECT_EQ(without.total, h.total - p.samples);
  EXPECT_EQ(without.min_value, p.next_value);
}

TEST(Padding, ThresholdsSeeAirAndMaterial) {
  const auto grid = makeCtPhantom(partMm(), paddedScanner());
  CtSurfaceOptions o;
  o.threshold.method = ThresholdMethod::Iso50;
  CtSurfaceSummary s;
  const Mesh mesh = extractCtSurface(*grid, o, &s);
  SCOPED_TRACE(s.briefReport());
  EXPECT_TRUE(s.padding.found);
  // The peaks are air and material (to the noise and the histogram smoothing: 1.5 noise sigma),
  // so ISO-50 is half-way between them, and the surface is the part: its volume within 1 % of
  // 10 x 40 x 90 mm^3 (a field-of-view cylinder would enclose 255,000).
  EXPECT_NEAR(s.thresholds.peaks.background, kAir, 30);
  EXPECT_NEAR(s.thresholds.peaks.material, kMaterial, 30);
  EXPECT_NEAR(s.thresholds.iso50, 0.5 * (kAir + kMaterial), 30);
  EXPECT_GT(s.thresholds.otsu, kAir + 200);
  EXPECT_LT(s.thresholds.otsu, kMaterial - 200);
  EXPECT_NEAR(s.enclosed_volume, 36000.0, 360.0);
  EXPECT_EQ(s.topology.components, 1u);
  EXPECT_FALSE(mesh.empty());
  EXPECT_TRUE(s.toJson()["padding"]["found"].get<bool>());

  // Without the detection (what a user's --background replaces): the padding is the lower
  // peak and ISO-50 falls between padding and air, the failure of issue #18.
  o.detect_padding = false;
  CtSurfaceSummary blind;
  extractCtSurface(*grid, o, &blind);
  EXPECT_LT(blind.thresholds.iso50, 0.0) << blind.briefReport();
}

TEST(Padding, SparsifiedGridGivesTheSameThresholds) {
  auto grid = makeCtPhantom(partMm(), paddedScanner());
  const Histogram h = computeHistogram(*grid);
  const PaddingReport p = detectPadding(*grid, h);
  ASSERT_TRUE(p.found);
  const auto active = grid->activeVoxelCount();
  EXPECT_EQ(sparsifyPadding(*grid, p.value), p.samples);
  EXPECT_EQ(grid->activeVoxelCount(), active - p.samples);
  EXPECT_EQ(grid->background(), float(kPadding));
  EXPECT_EQ(grid->tree().getValue(openvdb::Coord(0, 0, 0)), float(kPadding));  // a corner: padding
  // Sparse, the padding is no longer among the samples, and the thresholds are the same.
  EXPECT_FALSE(detectPadding(*grid, computeHistogram(*grid)).found);
  CtSurfaceOptions o;
  o.threshold.method = ThresholdMethod::Iso50;
  CtSurfaceSummary sparse, dense;
  extractCtSurface(*grid, o, &sparse);
  extractCtSurface(*makeCtPhantom(partMm(), paddedScanner()), o, &dense);
  // The two histograms have the same 1024 bins over different ranges (the dense one from the
  // padding up): the thresholds agree to two of the coarser bins.
  const double bin = dense.histogram.width;
  EXPECT_NEAR(sparse.thresholds.otsu, dense.thresholds.otsu, 2 * bin);
  EXPECT_NEAR(sparse.thresholds.iso50, dense.thresholds.iso50, 2 * bin);
}

TEST(Padding, NotFoundWhereThereIsNone) {
  // The same scan without padding, the air's noise kept: the lowest values are a noise tail.
  CtPhantomOptions o = paddedScanner();
  o.fov_padding.reset();
  o.grid_background = kPadding;
  const auto plain = makeCtPhantom(partMm(), o);
  const PaddingReport none = detectPadding(*plain, computeHistogram(*plain));
  EXPECT_FALSE(none.found) << none.message;
  // A mask volume (0 and 1): the lowest value is most of it and far from the next, but the
  // rest is one value, so it is a label volume, not a padded CT.
  auto mask = openvdb::FloatGrid::create(-1.0f);
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j)
      for (int k = 0; k < 20; ++k) mask->tree().setValue(openvdb::Coord(i, j, k), i < 5 ? 1.0f : 0.0f);
  const PaddingReport m = detectPadding(*mask, computeHistogram(*mask));
  EXPECT_FALSE(m.found);
  EXPECT_NE(m.message.find("label or mask"), std::string::npos) << m.message;
}

TEST(Padding, OptionsAreValidated) {
  PaddingOptions{}.validate();
  PaddingOptions o;
  o.min_fraction = 0;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("min_fraction"), std::string::npos);
  o = {};
  o.min_gap = 2;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("min_gap"), std::string::npos);
  o = {};
  o.min_other_bins = 1;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("min_other_bins"), std::string::npos);
  CtPhantomOptions po;
  po.fov_padding = 5000.0;  // above the air
  EXPECT_NE(test::inputErrorOf([&] { po.validate(); }).find("fov_padding"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
