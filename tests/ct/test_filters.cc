// CT filters against analytic expectations: the median removes isolated outliers exactly,
// diffusion keeps the sum and a strong edge while smoothing flat areas like the heat kernel
// (variance 2 lambda n per axis, isotropic in the world on anisotropic voxels), the Gaussian's
// second moments, block means of a linear ramp, and the levels of the quantiser.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include "support/test_support.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/ct/filters.h"

namespace vdbscan {
namespace {

/// A dense grid over [0, n) with spacing `h`, values f(i, j, k) (all > background 0).
template <typename F>
openvdb::FloatGrid::Ptr denseGrid(const openvdb::Coord& n, const openvdb::Vec3d& h, F&& f) {
  initializeOpenVDB();
  auto g = openvdb::FloatGrid::create(0.0f);
  g->setTransform(Workspace::withSpacing(h).transformPtr());
  g->setName("density");
  auto acc = g->getAccessor();
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) acc.setValue(openvdb::Coord(i, j, k), float(f(i, j, k)));
  return g;
}

DownsampleOptions factorOf(int factor) {
  DownsampleOptions o;
  o.factor = factor;
  return o;
}

double sumOf(const openvdb::FloatGrid& g) {
  double s = 0;
  for (auto it = g.cbeginValueOn(); it; ++it) s += *it;
  return s;
}

TEST(CtFilters, MedianRemovesIsolatedOutliersExactly) {
  // Constant 100 with salt (4000) and pepper (1) every 3rd pixel of a sparse lattice: every
  // window (3 x 3 inside, 2 x 2 .. 2 x 3 at the edges) holds at most one outlier among >= 4.
  std::mt19937 rng(3);
  auto g = denseGrid(openvdb::Coord(31, 29, 3), openvdb::Vec3d(0.2, 0.2, 1.0), [&](int i, int j, int) {
    if (i % 3 == 1 && j % 3 == 1 && rng() % 2) return rng() % 2 ? 4000.0 : 1.0;
    return 100.0;
  });
  MedianFilterOptions o;
  auto m = medianFilterSlices(*g, o);
  std::size_t wrong = 0;
  for (auto it = m->cbeginValueOn(); it; ++it) wrong += *it != 100.0f;
  EXPECT_EQ(wrong, 0u);
  EXPECT_EQ(m->activeVoxelCount(), g->activeVoxelCount());
  // A straight edge passes a 3 x 3 median unchanged.
  auto edge = denseGrid(openvdb::Coord(12, 12, 2), openvdb::Vec3d(1),
                        [](int i, int, int) { return i < 5 ? 10.0 : 20.0; });
  auto me = medianFilterSlices(*edge, o);
  for (auto it = edge->cbeginValueOn(); it; ++it) EXPECT_EQ(me->tree().getValue(it.getCoord()), *it);
  o.radius = 0;
  EXPECT_NE(test::inputErrorOf([&] { medianFilterSlices(*g, o); }).find("radius"), std::string::npos);
}

TEST(CtFilters, DiffusionKeepsEdgesAndTheSumGaussianBlursThem) {
  // A step of 1000 across x = 16 with noise sigma 20: |jump| >> kappa 50 >> noise.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 20.0);
  const openvdb::Coord n(32, 24, 24);
  auto g = denseGrid(n, openvdb::Vec3d(1),
                     [&](int i, int, int) { return (i < 16 ? 100.0 : 1100.0) + noise(rng); });
  DiffusionOptions d;  // 10 iterations, kappa 50, lambda 0.15
  d.parallelism.threads = 1;
  auto pm = anisotropicDiffusion(*g, d);
  d.parallelism.threads = 2;
  auto pm2 = anisotropicDiffusion(*g, d);
  std::size_t differ = 0;
  for (auto it = pm->cbeginValueOn(); it; ++it) differ += pm2->tree().getValue(it.getCoord()) != *it;
  EXPECT_EQ(differ, 0u) << "serial and parallel differ";
  // No flux leaves the box: the sum is kept (float rounding of 18432 samples of ~600).
  EXPECT_NEAR(sumOf(*pm), sumOf(*g), 1e-6 * sumOf(*g));
  // In flat areas (g ~ 1 for noise << kappa) the scheme is the heat kernel of variance
  // 2 lambda n = 3 voxels^2 per axis: the Gaussian of sigma sqrt(3) is the same smoothing.
  GaussianFilterOptions go;
  go.sigma = std::sqrt(2 * 0.15 * 10);
  auto ga = gaussianFilter(*g, go);
  auto flatStd = [&](const openvdb::FloatGrid& f) {
    double s = 0, s2 = 0;
    int c = 0;
    for (int k = 6; k < 18; ++k)
      for (int j = 6; j < 18; ++j)
        for (int i = 3; i < 9; ++i) {
          const double v = f.tree().getValue(openvdb::Coord(i, j, k));
          s += v;
          s2 += v * v;
          ++c;
        }
    return std::sqrt(s2 / c - (s / c) * (s / c));
  };
  const double std_in = flatStd(*g), std_pm = flatStd(*pm), std_ga = flatStd(*ga);
  EXPECT_LT(std_pm, 0.5 * std_in);
  // Perona-Malik smooths a little less (g < 1 for the larger noise steps): within 40 %.
  EXPECT_NEAR(std_pm, std_ga, 0.4 * std_ga);
  // Next to the edge: the Gaussian moves the mean of the x = 15 column by
  // 1000 (1 - Phi(0.5 / sqrt 3)) = 386; diffusion (g = exp(-400) across the jump) by noise only.
  auto columnMean = [&](const openvdb::FloatGrid& f, int i) {
    double s = 0;
    int c = 0;
    for (int k = 4; k < 20; ++k)
      for (int j = 4; j < 20; ++j, ++c) s += f.tree().getValue(openvdb::Coord(i, j, k));
    return s / c;
  };
  EXPECT_NEAR(columnMean(*ga, 15) - 100.0, 386.0, 30.0);
  EXPECT_NEAR(columnMean(*pm, 15), 100.0, 10.0);
  EXPECT_NEAR(columnMean(*pm, 16), 1100.0, 10.0);
}

TEST(CtFilters, DiffusionAndGaussianAreIsotropicInTheWorld) {
  // A small bump (amplitude 1 << kappa: linear regime) on a base of 1 (stored: above the
  // background 0; small, so float keeps the tails), voxels 1 x 1 x 2.
  const openvdb::Coord n(41, 41, 21);
  const openvdb::Vec3d h(1, 1, 2);
  auto g =
      denseGrid(n, h, [](int i, int j, int k) { return 1.0 + (i == 20 && j == 20 && k == 10 ? 1.0 : 0.0); });
  auto moments = [&](const openvdb::FloatGrid& f, double* vx, double* vz) {
    double m = 0, mx = 0, mz = 0;
    for (auto it = f.cbeginValueOn(); it; ++it) {
      const double w = *it - 1.0;
      const openvdb::Coord c = it.getCoord();
      m += w;
      mx += w * std::pow((c.x() - 20) * h[0], 2);
      mz += w * std::pow((c.z() - 10) * h[2], 2);
    }
    *vx = mx / m;
    *vz = mz / m;
  };
  DiffusionOptions d;
  d.iterations = 20;
  auto pm = anisotropicDiffusion(*g, d);
  double vx, vz;
  moments(*pm, &vx, &vz);
  // Exactly 2 lambda n (h_min)^2 = 6 world units^2 on both axes (the explicit step is a
  // convolution whose variance adds up); float storage on the base of 1 (ulp 1.2e-7) over
  // 35 000 samples at up to 20 units limits the moments to about 1e-2.
  EXPECT_NEAR(vx, 6.0, 0.05);
  EXPECT_NEAR(vz, 6.0, 0.05);
  GaussianFilterOptions go;
  go.sigma = 3.0;  // 3 voxels in-plane, 1.5 slices
  auto ga = gaussianFilter(*g, go);
  moments(*ga, &vx, &vz);
  EXPECT_NEAR(vx, 9.0, 0.05);
  EXPECT_NEAR(vz, 9.0, 0.05);
}

TEST(CtFilters, DownsampleAveragesBlocksOfALinearRamp) {
  // The mean of a linear function over a block is its value at the block's centre.
  const openvdb::Vec3d h(0.5, 0.25, 2.0);
  auto ramp = [&](const openvdb::Vec3d& p) { return 500.0 + 3.0 * p.x() - 5.0 * p.y() + 7.0 * p.z(); };
  auto g = denseGrid(openvdb::Coord(16, 12, 5), h,
                     [&](int i, int j, int k) { return ramp(openvdb::Vec3d(i * h[0], j * h[1], k * h[2])); });
  for (int f : {2, 4}) {
    auto d = downsampleInPlane(*g, factorOf(f));
    EXPECT_EQ(d->activeVoxelCount(), std::int64_t(16 / f) * (12 / f) * 5);
    const openvdb::Vec3d vs = d->transform().voxelSize();
    EXPECT_NEAR(vs[0], f * h[0], 1e-12);
    EXPECT_NEAR(vs[1], f * h[1], 1e-12);
    EXPECT_NEAR(vs[2], h[2], 1e-12);
    double worst = 0;
    for (auto it = d->cbeginValueOn(); it; ++it) {
      worst = std::max(worst, std::abs(*it - ramp(d->transform().indexToWorld(it.getCoord()))));
    }
    EXPECT_LT(worst, 1e-3);  // float values ~500
  }
  EXPECT_NE(test::inputErrorOf([&] { downsampleInPlane(*g, factorOf(0)); }).find("factor"),
            std::string::npos);
}

TEST(CtFilters, QuantizeTo8BitsOf12) {
  auto g = denseGrid(openvdb::Coord(64, 64, 1), openvdb::Vec3d(1),
                     [](int i, int j, int) { return 1.0 + (i + 64 * j); });
  QuantizeOptions q;
  q.bits = 8;
  q.lo = 0;
  q.hi = 4095;
  auto out = quantizeIntensity(*g, q);
  std::set<float> levels;
  double worst = 0;
  for (auto it = g->cbeginValueOn(); it; ++it) {
    const float v = out->tree().getValue(it.getCoord());
    levels.insert(v);
    worst = std::max(worst, std::abs(double(v) - *it));
  }
  EXPECT_LE(levels.size(), 256u);
  EXPECT_GE(levels.size(), 255u);
  EXPECT_LE(worst, 0.5 * 4095.0 / 255.0 + 1e-3);  // half a level
}

TEST(CtFilters, GaussianKernelIsNormalisedAndTruncatedAtFourSigma) {
  EXPECT_EQ(gaussianKernel(0.0), std::vector<double>{1.0});
  EXPECT_EQ(gaussianKernel(-1.0), std::vector<double>{1.0});
  for (double sigma : {0.1, 0.8, 2.5}) {
    const std::vector<double> k = gaussianKernel(sigma);
    const int r = std::max(1, int(std::ceil(4.0 * sigma)));
    ASSERT_EQ(k.size(), std::size_t(2 * r + 1));
    double sum = 0, var = 0;
    for (int i = -r; i <= r; ++i) {
      sum += k[i + r];
      var += k[i + r] * i * i;
      EXPECT_EQ(k[i + r], k[r - i]);  // symmetric
    }
    EXPECT_NEAR(sum, 1.0, 1e-15);
    if (sigma > 0.5) {
      EXPECT_NEAR(var, sigma * sigma, 1e-3 * sigma * sigma);  // the truncation at 4 sigma
    }
  }
}

/// One axis of the filter: signal `s` convolved with `k` (radius k.size()/2), the edge sample
/// repeated, as gaussianFilter does.
std::vector<double> convolveClamped(const std::vector<double>& s, const std::vector<double>& k) {
  const int n = int(s.size()), r = int(k.size() / 2);
  std::vector<double> out(s.size());
  for (int i = 0; i < n; ++i) {
    double v = 0;
    for (int d = -r; d <= r; ++d) v += k[d + r] * s[std::clamp(i + d, 0, n - 1)];
    out[i] = v;
  }
  return out;
}

// Issue #23 row 3: sigma 1e6 on 32 samples made a kernel of 8e6 taps per sample (minutes).
TEST(CtFilters, KernelOnAnAxisIsBoundedByTheAxisAndExact) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1000);
  for (int n : {1, 2, 5, 32}) {
    std::vector<double> s(n);
    for (auto& v : s) v = u(rng);
    // Short kernels are the plain one; long ones are folded to 2n + 1 taps, with the same
    // result as the full kernel to 1e-12 (exact tails) and 1e-9 (integrated tails, sigma 1e6).
    for (double sigma : {0.3, 2.0, 7.9, 40.0, 1e6}) {
      const std::vector<double> full = gaussianKernel(sigma), axis = gaussianKernelOnAxis(sigma, n);
      EXPECT_LE(axis.size(), std::min(full.size(), std::size_t(2 * n + 1))) << n << " " << sigma;
      const auto a = convolveClamped(s, full), b = convolveClamped(s, axis);
      for (int i = 0; i < n; ++i)
        EXPECT_NEAR(a[i], b[i], (sigma > 1e5 ? 1e-9 : 1e-12) * 1000) << n << " " << sigma;
    }
  }
  // A sigma no int radius could hold still gives 2n + 1 finite weights summing to 1.
  const std::vector<double> k = gaussianKernelOnAxis(1e300, 4);
  ASSERT_EQ(k.size(), 9u);
  double sum = 0;
  for (double w : k) {
    EXPECT_TRUE(std::isfinite(w));
    sum += w;
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
}

TEST(CtFilters, ChainRunsTheStepsInOrderAndDefaultsAreValid) {
  EXPECT_NO_THROW(MedianFilterOptions{}.validate());
  EXPECT_NO_THROW(DiffusionOptions{}.validate());
  EXPECT_NO_THROW(GaussianFilterOptions{}.validate());
  EXPECT_NO_THROW(DownsampleOptions{}.validate());
  EXPECT_NO_THROW(QuantizeOptions{}.validate());
  EXPECT_NO_THROW(CtFilterOptions{}.validate());
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 20.0);
  auto g = denseGrid(openvdb::Coord(20, 18, 6), openvdb::Vec3d(0.5, 0.5, 1.0),
                     [&](int i, int, int) { return (i < 9 ? 200.0 : 1200.0) + noise(rng); });
  CtFilterOptions chain;
  EXPECT_TRUE(chain.empty());
  EXPECT_EQ(chain.toJson(), nlohmann::json::array());
  chain.downsample = factorOf(2);
  chain.quantize = QuantizeOptions{};
  chain.quantize->bits = 6;
  chain.median = MedianFilterOptions{};
  chain.diffusion = DiffusionOptions{};
  chain.diffusion->iterations = 3;
  chain.gaussian = GaussianFilterOptions{};
  chain.gaussian->sigma = 0.7;
  chain.parallelism.threads = 2;
  EXPECT_FALSE(chain.empty());
  EXPECT_EQ(chain.toJson().dump(),
            R"([{"downsample":2},{"bits":6},{"median":1},{"diffusion":3,"kappa":50.0},{"gaussian":0.7}])");
  const auto out = filterCtVolume(*g, chain);
  // The same steps one by one, serially: the same grid, bit for bit.
  auto step = downsampleInPlane(*g, *chain.downsample);
  step = quantizeIntensity(*step, *chain.quantize);
  step = medianFilterSlices(*step, *chain.median);
  step = anisotropicDiffusion(*step, *chain.diffusion);
  step = gaussianFilter(*step, *chain.gaussian);
  ASSERT_EQ(out->activeVoxelCount(), step->activeVoxelCount());
  std::size_t differ = 0;
  for (auto it = step->cbeginValueOn(); it; ++it) differ += out->tree().getValue(it.getCoord()) != *it;
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(out->transform(), step->transform());
  // No step: a copy. An invalid step is named.
  EXPECT_EQ(filterCtVolume(*g, CtFilterOptions{})->activeVoxelCount(), g->activeVoxelCount());
  chain.diffusion->kappa = -1;
  EXPECT_NE(test::inputErrorOf([&] { filterCtVolume(*g, chain); }).find("kappa"), std::string::npos);
}

// The filters' dense scratch (two float copies of the scanned box; one for the down-sampled
// output) is checked against the memory budget before it is allocated: a box that fits to the
// byte is filtered, one byte less is refused, and a sparse grid whose box would need 80 GB is
// refused with the size it would need instead of allocating.
TEST(CtFilters, DenseScratchIsCheckedAgainstTheMemoryBudget) {
  auto g =
      denseGrid(openvdb::Coord(16, 16, 16), openvdb::Vec3d(1, 1, 1), [](int i, int, int) { return 1 + i; });
  const std::uint64_t two_copies = 2ull * 16 * 16 * 16 * sizeof(float);
  MedianFilterOptions median;
  GaussianFilterOptions gauss;
  gauss.sigma = 1.0;
  DiffusionOptions diff;
  {
    ScopedMemoryBudget budget(two_copies);
    EXPECT_NO_THROW(medianFilterSlices(*g, median));
    EXPECT_NO_THROW(gaussianFilter(*g, gauss));
    EXPECT_NO_THROW(anisotropicDiffusion(*g, diff));
  }
  {
    ScopedMemoryBudget budget(two_copies - 1);
    for (const std::string& msg : {test::inputErrorOf([&] { medianFilterSlices(*g, median); }),
                                   test::inputErrorOf([&] { gaussianFilter(*g, gauss); }),
                                   test::inputErrorOf([&] { anisotropicDiffusion(*g, diff); })}) {
      EXPECT_NE(msg.find("2 dense copies of the 16x16x16 scanned box"), std::string::npos) << msg;
      EXPECT_NE(msg.find("--max-memory"), std::string::npos) << msg;
    }
  }
  // Two samples 100,000 voxels apart in x and y: 2 x 4 x 1e10 bytes of box.
  auto sparse = openvdb::FloatGrid::create(0.0f);
  sparse->setName("density");
  sparse->tree().setValue(openvdb::Coord(0, 0, 0), 1.0f);
  sparse->tree().setValue(openvdb::Coord(99999, 99999, 0), 1.0f);
  ScopedMemoryBudget budget(std::uint64_t(1) << 30);
  const std::string msg = test::inputErrorOf([&] { medianFilterSlices(*sparse, median); });
  EXPECT_NE(msg.find("median filter of grid 'density'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("74.5 GB"), std::string::npos) << msg;
  const std::string down = test::inputErrorOf([&] { downsampleInPlane(*sparse, factorOf(2)); });
  EXPECT_NE(down.find("1 dense copy of the 50000x50000x1"), std::string::npos) << down;
}

}  // namespace
}  // namespace vdbscan
