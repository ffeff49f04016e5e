// The CT entry point: a synthetic scan whose material touches the volume border, integer
// samples equal to the threshold, serial = parallel, and CThead end to end.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/io/volume_io.h"

namespace vdbscan {
namespace {

/// A 24^3 int16 raw volume: air 24, a ball of radius 8 voxels at 1000 (exact integer values)
/// cut by the x = 0 face of the volume, so material touches the border.
std::string writeBallVolume(const std::string& dir) {
  const int n = 24;
  std::vector<float> v(std::size_t(n) * n * n);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double r = std::sqrt(double(i * i) + (j - 12.0) * (j - 12.0) + (k - 12.0) * (k - 12.0));
        // Linear ramp over two voxels around r = 8, rounded to integers: many samples equal
        // any integer threshold in 24..1000.
        const double f = std::clamp(0.5 - (r - 8.0) / 2.0, 0.0, 1.0);
        v[std::size_t(i + n * (j + n * k))] = float(std::round(24.0 + f * 976.0));
      }
  const std::string path = dir + "/ball.raw";
  writeRawVolume(path, v.data(), openvdb::Coord(n), SampleType::Int16, ByteOrder::Big);
  return path;
}

TEST(CtSurface, BorderMaterialAndIntegerThresholdsGiveClosedSurfaces) {
  const std::string dir = test::tempDir("ct_surface");
  VolumeReadOptions ro;
  ro.raw.dims = openvdb::Coord(24);
  parseRawType("int16be", &ro.raw.type, &ro.raw.order);
  ro.raw.spacing = openvdb::Vec3d(0.5, 0.5, 1.0);
  ro.background = 24.0;  // air is dropped
  Workspace ws = readVolume(writeBallVolume(dir), ro);
  auto grid = ws.get<openvdb::FloatGrid>("density");
  for (const double t : {512.0, 300.0, 900.0}) {  // values that samples take exactly
    CtSurfaceOptions o;
    o.threshold.method = ThresholdMethod::Manual;
    o.threshold.manual = t;
    CtSurfaceSummary s;
    const Mesh mesh = extractCtSurface(*grid, o, &s);
    EXPECT_TRUE(s.topology.closed) << t;
    EXPECT_TRUE(s.topology.manifold) << t;
    EXPECT_EQ(s.topology.genus, 0) << t;
    EXPECT_EQ(s.topology.components, 1u) << t;
    // Half ball of radius r = 8 + 2 (0.5 - f) voxels, f = (t - 24) / 976, plus the slab the
    // mesher closes against the background beyond x = 0: the crossing between the air sample
    // at i = -1 and the cut face at i = 0 lies (1 - f) voxels out, a disc of radius ~ r. In
    // world units (voxels 0.5 x 0.5 x 1). Measured 3 % to 6 % below (edges of a ball 8 voxels
    // in radius cut its curvature); bounded at 7 %: the point here is the closed surface.
    const double f = (t - 24.0) / 976.0;
    const double r = 8.0 + 2.0 * (0.5 - f);
    const double expected = (2.0 / 3.0 * M_PI * r * r * r + M_PI * r * r * (1.0 - f)) * 0.25;
    EXPECT_NEAR(s.enclosed_volume, expected, 0.07 * expected) << t;
  }
  // Serial and parallel give the same mesh.
  CtSurfaceOptions o;
  o.parallelism.threads = 1;
  CtSurfaceSummary s1, s2;
  const Mesh a = extractCtSurface(*grid, o, &s1);
  o.parallelism.threads = 2;
  const Mesh b = extractCtSurface(*grid, o, &s2);
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.quads, b.quads);
  EXPECT_EQ(s1.thresholds.otsu, s2.thresholds.otsu);
  // A threshold at or below the background would put the dropped air inside.
  o.threshold.method = ThresholdMethod::Manual;
  o.threshold.manual = 20.0;
  EXPECT_THROW(extractCtSurface(*grid, o), InputError);
  o.threshold.manual = 5000.0;
  EXPECT_THROW(extractCtSurface(*grid, o), InputError);
}

TEST(CtSurfaceData, CTheadBoneIsClosedAndManifold) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/CThead");
  VolumeReadOptions ro;
  ro.raw.dims = openvdb::Coord(256, 256, 113);
  parseRawType("int16be", &ro.raw.type, &ro.raw.order);
  ro.raw.spacing = openvdb::Vec3d(1, 1, 2);
  // Air (about 24) and the low end of the scan dropped: the histogram then holds soft tissue
  // (about 1080) and bone, and ISO-50 falls half-way between their peaks.
  ro.background = 900.0;
  VolumeSummary vs;
  Workspace ws = readVolume(dir, ro, &vs);
  auto grid = ws.get<openvdb::FloatGrid>("density");
  CtSurfaceOptions o;
  o.threshold.method = ThresholdMethod::Iso50;
  CtSurfaceSummary s;
  const Mesh mesh = extractCtSurface(*grid, o, &s);
  std::cout << vs.briefReport() << "\n" << s.briefReport() << "\nhistogram " << s.seconds_histogram
            << " s, mesh " << s.seconds_mesh << " s\n";
  EXPECT_NEAR(s.thresholds.peaks.background, 1080.0, 60.0);
  EXPECT_GT(s.thresholds.peaks.material, 1800.0);  // bone
  EXPECT_GT(s.thresholds.threshold, 1300.0);
  EXPECT_LT(s.thresholds.threshold, 1800.0);
  EXPECT_TRUE(s.topology.closed);
  EXPECT_TRUE(s.topology.manifold);
  EXPECT_TRUE(s.topology.oriented);
  EXPECT_GT(s.enclosed_volume, 0.0);
}

}  // namespace
}  // namespace vdbscan
