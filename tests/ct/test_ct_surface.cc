// The CT entry point: a synthetic scan whose material touches the volume border, integer
// samples equal to the threshold, serial = parallel, CThead end to end, and the CT paper's
// acceptance on a simulated scan of its test part (the refined volume-preserving threshold).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "support/ct_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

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
  ro.raw.setType("int16be");
  ro.raw.spacing = openvdb::Vec3d(0.5, 0.5, 1.0);
  ro.background = 24.0;  // air is dropped
  const auto grid = readVolume(writeBallVolume(dir), ro);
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

TEST(CtSurface, MesherNamesSummaryJsonAndValidDefaults) {
  EXPECT_NO_THROW(CtSurfaceOptions{}.validate());
  EXPECT_EQ(toString(CtMesher::DualMarchingCubes), "dmc");
  EXPECT_EQ(parseEnum<CtMesher>("mc"), CtMesher::MarchingCubes);
  EXPECT_NE(test::inputErrorOf([] { parseEnum<CtMesher>("flying-edges"); }).find("dmc, mc"),
            std::string::npos);
  const std::string dir = test::tempDir("ct_surface_json");
  VolumeReadOptions ro;
  ro.raw.dims = openvdb::Coord(24);
  ro.raw.setType("int16be");
  ro.background = 24.0;
  const auto grid = readVolume(writeBallVolume(dir), ro);
  for (CtMesher mesher : {CtMesher::DualMarchingCubes, CtMesher::MarchingCubes}) {
    CtSurfaceOptions o;
    o.mesher = mesher;
    o.threshold.method = ThresholdMethod::Iso50;
    CtSurfaceSummary s;
    const Mesh mesh = extractCtSurface(*grid, o, &s);
    const nlohmann::json j = s.toJson();
    EXPECT_EQ(j["threshold_method"], "iso50");
    EXPECT_EQ(j["threshold"].get<double>(), s.thresholds.threshold);
    EXPECT_EQ(j["thresholds"]["otsu"].get<double>(), s.thresholds.otsu);
    EXPECT_FALSE(j["thresholds"].contains("vpm"));
    EXPECT_FALSE(j.contains("vpm_meshings"));
    EXPECT_EQ(j["histogram"]["bins"].get<std::size_t>(), s.histogram.counts.size());
    EXPECT_EQ(j["histogram"]["samples"].get<std::uint64_t>(), s.histogram.total);
    EXPECT_EQ(j["mesh"]["mesher"], toString(mesher));
    EXPECT_EQ(j["mesh"]["triangles"].get<std::size_t>(), mesh.triangles.size());
    EXPECT_EQ(j["mesh"]["quads"].get<std::size_t>(), mesh.quads.size());
    EXPECT_EQ(j["mesh"]["closed"], true);
    EXPECT_EQ(j["mesh"]["enclosed_volume"].get<double>(), s.enclosed_volume);
  }
  // A refined vpm reports how it stopped; one meshing allowed is not enough here.
  CtSurfaceOptions o;
  o.threshold.method = ThresholdMethod::VolumePreserving;
  o.threshold.reference_volume = 1000.0;
  CtSurfaceSummary s;
  extractCtSurface(*grid, o, &s);
  EXPECT_EQ(s.termination, Termination::Converged) << s.message;
  EXPECT_EQ(s.toJson()["termination"], "converged");
  EXPECT_EQ(s.toJson()["vpm_meshings"].get<int>(), s.vpm_steps);
  o.vpm_max_steps = 1;
  extractCtSurface(*grid, o, &s);
  EXPECT_EQ(s.vpm_steps, 1);
  EXPECT_EQ(s.termination, Termination::IterationLimit) << s.message;
  EXPECT_NE(s.message.find("limit"), std::string::npos) << s.message;
}

TEST(CtSurfaceData, CTheadBoneIsClosedAndManifold) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/CThead");
  VolumeReadOptions ro;
  ro.raw.dims = openvdb::Coord(256, 256, 113);
  ro.raw.setType("int16be");
  ro.raw.spacing = openvdb::Vec3d(1, 1, 2);
  // Air (about 24) and the low end of the scan dropped: the histogram then holds soft tissue
  // (about 1080) and bone, and ISO-50 falls half-way between their peaks.
  ro.background = 900.0;
  VolumeSummary vs;
  const auto grid = readVolume(dir, ro, &vs);
  CtSurfaceOptions o;
  o.threshold.method = ThresholdMethod::Iso50;
  CtSurfaceSummary s;
  const Mesh mesh = extractCtSurface(*grid, o, &s);
  std::cout << s.briefReport() << "\n";
  EXPECT_NEAR(s.thresholds.peaks.background, 1080.0, 60.0);
  EXPECT_GT(s.thresholds.peaks.material, 1800.0);  // bone
  EXPECT_GT(s.thresholds.threshold, 1300.0);
  EXPECT_LT(s.thresholds.threshold, 1800.0);
  EXPECT_TRUE(s.topology.closed);
  EXPECT_TRUE(s.topology.manifold);
  EXPECT_TRUE(s.topology.oriented);
  EXPECT_GT(s.enclosed_volume, 0.0);
}

// The CT paper's acceptance on a simulated scan: its test part (aluminium block 1 x 4 x 9 cm)
// scanned like the paper (0.205 mm pixels, 1.5 mm slices every 1 mm), thresholded with the
// volume-preserving method and meshed: the mesh must enclose the part's volume within 0.1 %.

/// The paper's scanner (support/ct_fixtures.h) on its test part at `tilt_deg`: aluminium
/// 2.7 g/cm^3 at about 2000 HU against air at -1000; 12-bit-like noise of 10 HU.
CtPhantomOptions paperScan(double tilt_deg) {
  CtPhantomOptions o = test::paperScanner();
  o.tilt_deg = tilt_deg;
  o.background_value = -1000.0;
  o.material_value = 2000.0;
  o.noise_sigma = 10.0;
  o.parallelism.threads = 2;
  return o;
}

/// Distance of `p` (part frame) to the surface of the axis-aligned box of half-extents `h`
/// centred at `c`, and the distance to its nearest edge.
void boxDistances(const Eigen::Vector3d& p, const Eigen::Vector3d& c, const Eigen::Vector3d& h,
                  double* surface, double* edge) {
  const Eigen::Vector3d q = (p - c).cwiseAbs() - h;  // per axis: < 0 inside that slab
  const double outside = q.cwiseMax(0.0).norm();
  *surface = outside > 0 ? outside : -q.maxCoeff();
  // The two axes whose faces are nearest to p make the nearest edge.
  Eigen::Vector3d a = q.cwiseAbs();
  std::sort(a.data(), a.data() + 3);
  *edge = std::hypot(a[0], a[1]);
}

struct ScanResult {
  double count_error = 0, refined_error = 0;
  double median_all = 0, median_flat = 0;
  CtSurfaceSummary s;
};

ScanResult scanAndMesh(double tilt_deg) {
  // Off the lattice by a fraction of a voxel, as a real part would be.
  const Eigen::Vector3d shift(0.071e-3, -0.043e-3, 0.29e-3);
  const Mesh part = test::shiftedTestPart(shift);
  const double reference = sceneInfo("test-part").volume;
  CtPhantomSummary ps;
  const auto phantom = makeCtPhantom(part, paperScan(tilt_deg), &ps);
  const auto& density = *phantom;
  CtSurfaceOptions o;
  o.threshold.method = ThresholdMethod::VolumePreserving;
  o.threshold.reference_volume = reference;
  o.histogram.bins = 3000;  // 1 HU bins over the noisy -1000 .. 2000 range
  o.triangles = true;
  o.normals = false;
  o.parallelism.threads = 2;
  ScanResult r;
  o.refine_vpm = false;
  CtSurfaceSummary count;
  extractCtSurface(density, o, &count);
  r.count_error = count.enclosed_volume / reference - 1.0;
  o.refine_vpm = true;
  const Mesh mesh = extractCtSurface(density, o, &r.s);
  r.refined_error = r.s.enclosed_volume / reference - 1.0;
  // The paper's accuracy measures: distances of the reconstruction to the CAD surface, all
  // vertices and those on flat areas (here: farther than 2 mm from every edge).
  std::vector<double> all, flat;
  const Eigen::Isometry3d part_from_scan = ps.scan_from_part.inverse();
  for (const auto& v : mesh.vertices) {
    double d, e;
    boxDistances(part_from_scan * v, shift, Eigen::Vector3d(0.005, 0.02, 0.045), &d, &e);
    all.push_back(std::abs(d));
    if (e > 2e-3) flat.push_back(std::abs(d));
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  r.median_all = median(all);
  r.median_flat = median(flat);
  return r;
}

TEST(CtSurfacePaper, VolumePreservingMeshEnclosesTheReferenceVolume) {
  for (double tilt : {0.0, 45.0}) {
    const ScanResult r = scanAndMesh(tilt);
    std::printf(
        "tilt %g: count vpm %.2f -> mesh volume error %+.4f %%; refined vpm %.2f (%d meshings) -> %+.5f %%; "
        "median distance all %.4f mm, flat %.4f mm; otsu %.1f, mpm %.1f\n",
        tilt, r.s.vpm_count_threshold, 100 * r.count_error, r.s.thresholds.threshold, r.s.vpm_steps,
        100 * r.refined_error, 1e3 * r.median_all, 1e3 * r.median_flat, r.s.thresholds.otsu,
        r.s.thresholds.moment_preserving);
    // The acceptance bound of the issue: 0.1 %. The paper defines vpm by the reconstructed
    // model's volume, which the refinement matches (tolerance 1e-5); the voxel-count first
    // guess is 0.4 % off here.
    // That bound is the refinement's own stopping rule; what checks the estimator
    // independently is the flat-face distance below (the CAD model's faces) and the voxel-count
    // first guess against the analytic volume: -0.40 % (0 deg) and -0.45 % (45 deg) measured,
    // as docs/ct.md says, each to 0.05 %.
    EXPECT_LT(std::abs(r.refined_error), 1e-3) << "tilt " << tilt;
    EXPECT_NEAR(r.count_error, tilt == 0.0 ? -0.0040 : -0.0045, 0.0005) << "tilt " << tilt;
    EXPECT_LE(r.s.vpm_steps, 8);
    EXPECT_EQ(r.s.termination, Termination::Converged) << r.s.message;
    EXPECT_TRUE(r.s.topology.closed);
    EXPECT_TRUE(r.s.topology.manifold);
    EXPECT_EQ(r.s.topology.components, 1u);
    EXPECT_EQ(r.s.topology.genus, 0);
    // Independent of the volume: the flat faces come out where the CAD model has them. The
    // paper measures 0.03 mm median on flat areas of the real part; the simulated scan has no
    // beam hardening or scatter, so a tenth of a pixel (0.02 mm) bounds it, and the edges
    // (rounded by the 0.3 mm blur) keep the overall median under half a pixel.
    EXPECT_LT(r.median_flat, 0.02e-3) << "tilt " << tilt;
    EXPECT_LT(r.median_all, 0.1e-3) << "tilt " << tilt;
    // Near what is measured (flat 0.0081 / 0.0086 mm, all 0.0086 / 0.0095 mm), 40 % margin.
    EXPECT_LT(r.median_flat, 0.012e-3) << "tilt " << tilt;
    EXPECT_LT(r.median_all, 0.013e-3) << "tilt " << tilt;
    // The threshold lies between the two levels.
    EXPECT_GT(r.s.thresholds.threshold, 0.0);
    EXPECT_LT(r.s.thresholds.threshold, 1000.0);
  }
}

}  // namespace
}  // namespace vdbscan
