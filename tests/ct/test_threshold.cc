// Thresholds against their analytic optimum on an exact Gaussian mixture, the volume-preserving
// threshold against the volume of a partial-volume box, and the error cases.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/ct/threshold.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {
namespace {

// The mixture: 70 % background N(100, 12^2), 30 % material N(220, 25^2).
constexpr double kPi[2] = {0.7, 0.3}, kMu[2] = {100.0, 220.0}, kSigma[2] = {12.0, 25.0};

double phi(double z) { return std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI); }
double Phi(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

/// Exact class weight and first partial moment of the mixture below t.
void below(double t, double* w, double* m) {
  *w = 0.0;
  *m = 0.0;
  for (int c = 0; c < 2; ++c) {
    const double z = (t - kMu[c]) / kSigma[c];
    *w += kPi[c] * Phi(z);
    *m += kPi[c] * (kMu[c] * Phi(z) - kSigma[c] * phi(z));  // integral of x p(x) up to t
  }
}

/// Otsu's optimum of the exact mixture: brute force over t in steps of 0.001.
double analyticOtsu() {
  const double mean = kPi[0] * kMu[0] + kPi[1] * kMu[1];
  double best = -1, best_t = 0;
  for (double t = 100.0; t <= 220.0; t += 0.001) {
    double w0, m0;
    below(t, &w0, &m0);
    const double w1 = 1.0 - w0, m1 = mean - m0;
    const double between = w0 * w1 * std::pow(m0 / w0 - m1 / w1, 2);
    if (between > best) {
      best = between;
      best_t = t;
    }
  }
  return best_t;
}

/// Tsai's threshold of the exact mixture: closed-form moments, then the p0-quantile by bisection.
double analyticMomentPreserving() {
  double m1 = 0, m2 = 0, m3 = 0;
  for (int c = 0; c < 2; ++c) {
    const double u = kMu[c], s2 = kSigma[c] * kSigma[c];
    m1 += kPi[c] * u;
    m2 += kPi[c] * (u * u + s2);
    m3 += kPi[c] * (u * u * u + 3 * u * s2);
  }
  const double cd = m2 - m1 * m1;
  const double c0 = (m1 * m3 - m2 * m2) / cd, c1 = (m1 * m2 - m3) / cd;
  const double z0 = 0.5 * (-c1 - std::sqrt(c1 * c1 - 4 * c0));
  const double z1 = 0.5 * (-c1 + std::sqrt(c1 * c1 - 4 * c0));
  const double p0 = (z1 - m1) / (z1 - z0);
  double lo = 0, hi = 400;
  for (int it = 0; it < 100; ++it) {
    const double mid = 0.5 * (lo + hi);
    double w, m;
    below(mid, &w, &m);
    (w < p0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// 64^3 voxels drawn from the mixture (mt19937 and Box-Muller: the same on every platform).
openvdb::FloatGrid::Ptr mixtureGrid() {
  auto grid = openvdb::FloatGrid::create(-1e6f);
  std::mt19937 rng(12345);
  auto uniform = [&] { return (double(rng()) + 0.5) / 4294967296.0; };
  auto acc = grid->getAccessor();
  for (int k = 0; k < 64; ++k)
    for (int j = 0; j < 64; ++j)
      for (int i = 0; i < 64; ++i) {
        const int c = uniform() < kPi[0] ? 0 : 1;
        const double g = std::sqrt(-2 * std::log(uniform())) * std::cos(2 * M_PI * uniform());
        acc.setValue(openvdb::Coord(i, j, k), float(kMu[c] + kSigma[c] * g));
      }
  return grid;
}

TEST(Threshold, OtsuAndMomentPreservingWithinOnePercentOfTheAnalyticOptimum) {
  auto grid = mixtureGrid();
  const Histogram h = computeHistogram(*grid);
  EXPECT_EQ(h.total, 64u * 64u * 64u);
  EXPECT_EQ(h.counts.size(), 1024u);  // non-integer values: 1024 bins
  const double otsu_star = analyticOtsu();
  const double mpm_star = analyticMomentPreserving();
  const double otsu = otsuThreshold(h), mpm = momentPreservingThreshold(h);
  RecordProperty("otsu_analytic", std::to_string(otsu_star));
  RecordProperty("otsu", std::to_string(otsu));
  RecordProperty("mpm_analytic", std::to_string(mpm_star));
  RecordProperty("mpm", std::to_string(mpm));
  EXPECT_NEAR(otsu, otsu_star, 0.01 * otsu_star);
  EXPECT_NEAR(mpm, mpm_star, 0.01 * mpm_star);
  // They are different thresholds: the test would not tell them apart otherwise.
  EXPECT_GT(std::abs(otsu_star - mpm_star), 3.0);
  std::cout << "otsu " << otsu << " (analytic " << otsu_star << "), mpm " << mpm << " (analytic " << mpm_star
            << ")\n";

  // ISO-50: the peaks sit at the component means (separation 10 sigma), so the threshold is
  // their midpoint 160, to within two bins of smoothing bias.
  const HistogramPeaks peaks = findPeaks(h);
  EXPECT_NEAR(peaks.background, 100.0, 1.5);
  EXPECT_NEAR(peaks.material, 220.0, 3.0);
  EXPECT_NEAR(iso50Threshold(h), 160.0, 1.6);

  // Serial and parallel histograms are identical.
  HistogramOptions serial;
  serial.parallelism.threads = 1;
  EXPECT_EQ(computeHistogram(*grid, serial).counts, h.counts);
}

TEST(Threshold, IntegerHistogramOneBinPerValue) {
  auto grid = openvdb::FloatGrid::create(0.0f);
  auto acc = grid->getAccessor();
  for (int i = 0; i < 40; ++i) acc.setValue(openvdb::Coord(i, 0, 0), i < 30 ? 10.0f : 50.0f);
  const Histogram h = computeHistogram(*grid);
  EXPECT_EQ(h.counts.size(), 41u);
  EXPECT_DOUBLE_EQ(h.lo, 9.5);
  // The between-class variance is flat from 10.5 to 49.5: Otsu takes the middle.
  EXPECT_DOUBLE_EQ(otsuThreshold(h), 30.0);
  EXPECT_DOUBLE_EQ(h.countAtOrAbove(30.0), 10.0);
  ThresholdOptions o;
  o.method = ThresholdMethod::Manual;
  o.manual = 12.0;
  const ThresholdReport r = selectThreshold(h, o);
  EXPECT_EQ(r.threshold, 12.0);
  EXPECT_DOUBLE_EQ(r.voxels_above, 10.0);
}

/// Exact coverage of voxel [c - s/2, c + s/2] by [lo, hi] along one axis, as a fraction.
double overlap(double c, double s, double lo, double hi) {
  return std::max(0.0, std::min(c + 0.5 * s, hi) - std::max(c - 0.5 * s, lo)) / s;
}

/// Relative error of the volume enclosed by the mesh at the volume-preserving threshold of an
/// axis-aligned block, sampled on anisotropic voxels 0.5 x 0.5 x 0.8 with density 1000 times
/// the exact fraction of the aperture [c - a s / 2, c + a s / 2] (per axis) inside the block:
/// aperture a = 1 is the voxel's own partial-volume coverage, a = 2 a scanner point-spread
/// twice the voxel (a linear ramp across two samples at each face).
double vpmBoxVolumeError(double aperture, MeshTopology* topo) {
  const openvdb::Vec3d spacing(0.5, 0.5, 0.8);
  const openvdb::Vec3d lo(1.13, 2.71, 1.37), hi(31.38, 22.05, 34.9);
  const double reference = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
  Workspace ws = Workspace::withSpacing(spacing);
  auto grid = ws.create<openvdb::FloatGrid>("density", 0.0f);
  auto acc = grid->getAccessor();
  for (int k = -2; k <= int(hi[2] / spacing[2]) + 2; ++k)
    for (int j = -2; j <= int(hi[1] / spacing[1]) + 2; ++j)
      for (int i = -2; i <= int(hi[0] / spacing[0]) + 2; ++i) {
        const double f = overlap(i * spacing[0], aperture * spacing[0], lo[0], hi[0]) *
                         overlap(j * spacing[1], aperture * spacing[1], lo[1], hi[1]) *
                         overlap(k * spacing[2], aperture * spacing[2], lo[2], hi[2]);
        if (f > 0) acc.setValue(openvdb::Coord(i, j, k), float(1000.0 * f));
      }
  const Histogram h = computeHistogram(*grid);
  const double t = volumePreservingThreshold(h, reference);
  EXPECT_NEAR(h.countAtOrAbove(t) * h.voxel_volume, reference, 1e-9 * reference);
  MesherOptions mo;
  mo.iso = t;
  mo.inside_above = true;
  const Mesh mesh = meshGrid(*grid, mo);
  *topo = analyzeTopology(mesh);
  const double volume = enclosedVolume(mesh);
  const double rel = (volume - reference) / reference;
  std::cout << "aperture " << aperture << " voxel: vpm threshold " << t << ", mesh volume " << volume
            << ", reference " << reference << ", relative error " << rel << "\n";
  return rel;
}

TEST(Threshold, VolumePreservingBoxMeshEnclosesTheReferenceVolume) {
  // With a two-voxel point spread the edge profile is linear between samples, which is what
  // the mesher's interpolation assumes: the acceptance bound of issue 6, 0.1 %.
  MeshTopology topo;
  const double blurred = vpmBoxVolumeError(2.0, &topo);
  EXPECT_TRUE(topo.closed && topo.manifold);
  EXPECT_LT(std::abs(blurred), 1e-3);
  RecordProperty("vpm_error_aperture2", std::to_string(blurred));
  // The voxel's own coverage only (a step sampled by box filtering): the samples 1, f, 0 across
  // a face are not linear in position, so the iso-surface sits up to a fifth of a voxel off the
  // face although the voxel count is right; measured -2.0 % on this block. Bounded here so that
  // a change is seen; docs/ct.md explains it.
  const double sharp = vpmBoxVolumeError(1.0, &topo);
  EXPECT_TRUE(topo.closed && topo.manifold);
  EXPECT_LT(std::abs(sharp), 0.025);
  RecordProperty("vpm_error_aperture1", std::to_string(sharp));
}

TEST(Threshold, Errors) {
  auto empty = openvdb::FloatGrid::create(0.0f);
  EXPECT_THROW(computeHistogram(*empty), InputError);
  HistogramOptions bad;
  bad.bins = -1;
  EXPECT_THROW(bad.validate(), InputError);
  auto one = openvdb::FloatGrid::create(0.0f);
  one->tree().setValue(openvdb::Coord(0), 5.0f);
  one->tree().setValue(openvdb::Coord(1), 5.0f);
  const Histogram h = computeHistogram(*one);
  EXPECT_THROW(otsuThreshold(h), InputError);
  EXPECT_THROW(momentPreservingThreshold(h), InputError);
  EXPECT_THROW(volumePreservingThreshold(h, 3.0), InputError);  // 2 voxels of volume 1
  EXPECT_THROW(volumePreservingThreshold(h, -1.0), InputError);
  ThresholdOptions o;
  o.method = ThresholdMethod::VolumePreserving;
  EXPECT_THROW(o.validate(), InputError);
}

TEST(Threshold, MethodNamesAndTheCommandLinesMethodOrValue) {
  EXPECT_NO_THROW(ThresholdOptions{}.validate());
  EXPECT_NO_THROW(HistogramOptions{}.validate());
  EXPECT_EQ(enumNameList<ThresholdMethod>(), "otsu, mpm, vpm, iso50, manual");
  EXPECT_EQ(parseEnum<ThresholdMethod>("iso50"), ThresholdMethod::Iso50);
  ThresholdOptions o;
  o.setMethodOrValue("mpm");
  EXPECT_EQ(o.method, ThresholdMethod::MomentPreserving);
  o.setMethodOrValue("-12.5");
  EXPECT_EQ(o.method, ThresholdMethod::Manual);
  EXPECT_EQ(o.manual, -12.5);
  o.setMethodOrValue("vpm");
  EXPECT_EQ(o.method, ThresholdMethod::VolumePreserving);
  EXPECT_EQ(o.manual, -12.5);  // the value is kept for a later manual choice
  for (const char* bad : {"", "manual", "Otsu", "12abc"}) {
    EXPECT_NE(
        test::inputErrorOf([&] { o.setMethodOrValue(bad); }).find("use otsu, mpm, vpm, iso50 or a number"),
        std::string::npos)
        << bad;
  }
  EXPECT_EQ(o.method, ThresholdMethod::VolumePreserving);  // unchanged by a bad text
}

}  // namespace
}  // namespace vdbscan
