// The CT phantom against closed-form coverage: an axis-aligned block whose footprint
// fractions are known per axis (exact along x, midpoint-rule counts along y and across the
// slice profile), the volume kept by blur and tilt, noise statistics, serial = parallel.
#include <gtest/gtest.h>

#include <cmath>

#include "support/ct_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

/// Fraction of the midpoint sub-samples pos0 + (s + 0.5) * h, s < n, inside [a, b].
double sampledFraction(double centre, double width, int n, double a, double b) {
  int in = 0;
  const double h = width / n;
  for (int s = 0; s < n; ++s) {
    const double p = centre - 0.5 * width + 0.5 * h + s * h;
    if (p >= a && p <= b) ++in;
  }
  return double(in) / n;
}

double overlap(double lo, double hi, double a, double b) {
  return std::max(0.0, std::min(hi, b) - std::max(lo, a));
}

TEST(CtPhantom, BlockCoverageMatchesClosedForm) {
  const Eigen::Vector3d shift(0.123e-3, -0.0377e-3, 0.311e-3);
  const Mesh part = test::shiftedTestPart(shift);
  const Eigen::Vector3d lo = Eigen::Vector3d(-0.005, -0.02, -0.045) + shift;
  const Eigen::Vector3d hi = Eigen::Vector3d(0.005, 0.02, 0.045) + shift;
  for (double thickness : {0.0, 1.5e-3}) {
    CtPhantomOptions o;
    o.spacing = openvdb::Vec3d(0.41e-3, 0.41e-3, 1.0e-3);  // twice the paper's pixel: a quicker test
    o.slice_thickness = thickness;
    o.material_value = 1000.0;
    CtPhantomSummary s;
    const auto grid = makeCtPhantom(part, o, &s);
    EXPECT_EQ(grid->getName(), "density");
    EXPECT_EQ(grid->background(), 0.0f);
    EXPECT_EQ(grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
    // The lattice is fixed in the world: origin a multiple of the spacing, covering the part
    // and the 2 mm margin.
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(std::remainder(s.origin[a], o.spacing[a]), 0.0, 1e-12);
      EXPECT_LE(s.origin[a], lo[a] - o.margin);
      EXPECT_GE(s.origin[a] + (s.dims[a] - 1) * o.spacing[a], hi[a] + o.margin - o.spacing[a]);
    }
    const openvdb::Vec3d w0 = grid->transform().indexToWorld(openvdb::Vec3d(0, 0, 0));
    EXPECT_NEAR((w0 - s.origin).length(), 0.0, 1e-15);
    auto acc = grid->getConstAccessor();
    double worst = 0.0;
    std::size_t expected_active = 0;
    for (int k = 0; k < s.dims.z(); ++k) {
      const double z = s.origin[2] + k * o.spacing[2];
      const double fz = thickness > 0 ? sampledFraction(z, thickness, o.slice_subsamples, lo.z(), hi.z())
                                      : double(z >= lo.z() && z <= hi.z());
      for (int j = 0; j < s.dims.y(); ++j) {
        const double y = s.origin[1] + j * o.spacing[1];
        const double fy = sampledFraction(y, o.spacing[1], o.subsamples, lo.y(), hi.y());
        for (int i = 0; i < s.dims.x(); ++i) {
          const double x = s.origin[0] + i * o.spacing[0];
          const double fx =
              overlap(x - 0.5 * o.spacing[0], x + 0.5 * o.spacing[0], lo.x(), hi.x()) / o.spacing[0];
          const double want = 1000.0 * fx * fy * fz;
          if (float(want) > 0.0f) ++expected_active;
          worst = std::max(worst, std::abs(double(acc.getValue(openvdb::Coord(i, j, k))) - want));
        }
      }
    }
    // Float storage of values up to 1000 (ulp 6e-5) and the rounding of the x crossings.
    EXPECT_LT(worst, 2e-4) << "slice thickness " << thickness;
    EXPECT_EQ(s.active_voxels, expected_active);
    EXPECT_NEAR(s.part_volume, 0.01 * 0.04 * 0.09, 1e-18);
  }
}

TEST(CtPhantom, BlurAndTiltKeepTheVolume) {
  const Mesh part = test::shiftedTestPart(Eigen::Vector3d(0.05e-3, 0.07e-3, 0.0));
  for (double tilt : {0.0, 45.0}) {
    CtPhantomOptions o;
    o.spacing = openvdb::Vec3d(0.41e-3, 0.41e-3, 1.0e-3);
    o.blur_sigma = 0.41e-3;  // one pixel; the 2 mm margin holds the 4-sigma kernel
    o.tilt_deg = tilt;
    o.parallelism.threads = 2;
    CtPhantomSummary s;
    const auto grid = makeCtPhantom(part, o, &s);
    double sum = 0.0;
    for (auto it = grid->cbeginValueOn(); it; ++it) sum += *it;
    const double voxel = o.spacing[0] * o.spacing[1] * o.spacing[2];
    // The normalised kernel moves value but keeps the sum (float storage: 1e-6 relative).
    EXPECT_NEAR(sum / 1000.0 * voxel, s.coverage_volume, 1e-6 * s.coverage_volume);
    // Midpoint sampling places a face to within half a sub-sample: area x half-step bounds the
    // volume error (faces perpendicular to y: dy / 32; across the profile: 1.5 mm / 64). At 45
    // degrees the big faces are oblique and their errors partly cancel; the bound still holds.
    const double bound = 2 * (0.01 * 0.09) * o.spacing[1] / (2 * o.subsamples) +
                         2 * (0.01 * 0.04 + 0.01 * 0.09) * 1.5e-3 / (2 * o.slice_subsamples);
    EXPECT_NEAR(s.coverage_volume, s.part_volume, bound) << "tilt " << tilt;
    // The tilt is a rotation about x through the centroid.
    const Eigen::Vector3d c(0.05e-3, 0.07e-3, 0.0);
    EXPECT_NEAR((s.scan_from_part * c - c).norm(), 0.0, 1e-15);
    const Eigen::Vector3d y = s.scan_from_part.linear() * Eigen::Vector3d::UnitY();
    EXPECT_NEAR(y.y(), std::cos(tilt * M_PI / 180), 1e-15);
    EXPECT_NEAR(y.z(), std::sin(tilt * M_PI / 180), 1e-15);
    // The rotated block's extent along z: 4 cm sin + 9 cm cos, plus the margins.
    const double ext_z = 0.04 * std::sin(tilt * M_PI / 180) + 0.09 * std::cos(tilt * M_PI / 180);
    EXPECT_NEAR((s.dims.z() - 1) * o.spacing[2], ext_z + 2 * o.margin, 2 * o.spacing[2]);
  }
}

TEST(CtPhantom, NoiseStatisticsAndSerialEqualsParallel) {
  const Mesh part = makeScene("sphere", SceneOptions{0.2, 32, 3});  // radius 1 cm
  CtPhantomOptions o;
  o.spacing = openvdb::Vec3d(0.5e-3, 0.5e-3, 0.8e-3);
  o.blur_sigma = 0.3e-3;
  o.noise_sigma = 20.0;
  o.background_value = -1000.0;
  o.material_value = 1000.0;
  o.seed = 7;
  o.parallelism.threads = 1;
  CtPhantomSummary sa, sb;
  const auto a = makeCtPhantom(part, o, &sa);
  o.parallelism.threads = 2;
  const auto b = makeCtPhantom(part, o, &sb);
  ASSERT_EQ(a->activeVoxelCount(), b->activeVoxelCount());
  EXPECT_EQ(sa.coverage_volume, sb.coverage_volume);  // summed per slice, in slice order
  auto bacc = b->getConstAccessor();
  std::size_t differ = 0;
  for (auto it = a->cbeginValueOn(); it; ++it) {
    if (!bacc.isValueOn(it.getCoord()) || bacc.getValue(it.getCoord()) != *it) ++differ;
  }
  EXPECT_EQ(differ, 0u);
  // Voxels whose footprint and blur lie wholly inside (centre within 7 mm, far from the 1 cm
  // surface) are material + N(0, 20^2): mean and sigma within 5 standard errors.
  auto acc = a->getConstAccessor();
  double sum = 0, sum2 = 0;
  std::size_t n = 0;
  for (auto it = a->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d p = a->transform().indexToWorld(it.getCoord());
    if (p.length() > 7e-3) continue;
    sum += *it;
    sum2 += double(*it) * *it;
    ++n;
  }
  ASSERT_GT(n, 7000u);  // 4/3 pi (7 mm)^3 / 0.2 mm^3 = 7180
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 1000.0, 5 * 20.0 / std::sqrt(double(n)));
  EXPECT_NEAR(sd, 20.0, 5 * 20.0 / std::sqrt(2.0 * n));
  // Air stays sparse: about half its samples fall below the background and are not stored.
  const double total = double(a->evalActiveVoxelBoundingBox().volume());
  EXPECT_LT(double(a->activeVoxelCount()), 0.75 * total);
}

TEST(CtPhantom, SummaryAndOptionsAsJson) {
  EXPECT_NO_THROW(CtPhantomOptions{}.validate());
  CtPhantomOptions o = test::paperScanner(test::CtUnits::Millimetres);
  o.spacing = openvdb::Vec3d(0.8, 0.8, 1.0);
  o.subsamples = 2;
  o.slice_subsamples = 4;
  o.grid_name = "ct";
  CtPhantomSummary s;
  SceneOptions mm;
  mm.scale = 1000;
  const auto grid = makeCtPhantom(makeScene("test-part", mm), o, &s);
  EXPECT_EQ(grid->getName(), "ct");
  const nlohmann::json j = s.toJson();
  EXPECT_EQ(j["dims"][2].get<int>(), s.dims.z());
  EXPECT_EQ(j["part_volume"].get<double>(), s.part_volume);
  EXPECT_EQ(j["active_voxels"].get<std::size_t>(), s.active_voxels);
  EXPECT_EQ(j["scan_from_part"].size(), 4u);
  EXPECT_EQ(j["scan_from_part"][3][3].get<double>(), 1.0);
  const nlohmann::json p = o.toJson();
  EXPECT_EQ(p["slice_thickness"].get<double>(), 1.5);
  EXPECT_EQ(p["spacing"][0].get<double>(), 0.8);
  EXPECT_EQ(p["grid_name"], "ct");
  EXPECT_FALSE(p.contains("grid_background"));
}

TEST(CtPhantom, RejectsOpenMeshesAndBadOptions) {
  Mesh open = makeScene("box");
  open.triangles.pop_back();
  EXPECT_NE(test::inputErrorOf([&] { makeCtPhantom(open); }).find("not closed"), std::string::npos);
  const Mesh box = makeScene("box");
  CtPhantomOptions o;
  o.spacing = openvdb::Vec3d(1e-3, 0.0, 1e-3);
  EXPECT_NE(test::inputErrorOf([&] { makeCtPhantom(box, o); }).find("spacing"), std::string::npos);
  o = {};
  o.material_value = -5.0;
  EXPECT_NE(test::inputErrorOf([&] { makeCtPhantom(box, o); }).find("material_value"), std::string::npos);
  o = {};
  o.slice_thickness = -1.0;
  EXPECT_NE(test::inputErrorOf([&] { makeCtPhantom(box, o); }).find("slice_thickness"), std::string::npos);
  o = {};
  o.subsamples = 0;
  EXPECT_NE(test::inputErrorOf([&] { makeCtPhantom(box, o); }).find("subsamples"), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { makeCtPhantom(Mesh{}); }).find("no faces"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
