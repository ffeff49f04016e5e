// The closed acquisition loop on simulated scenes (the range simulator as the sensor): the
// planned view's measured gain against its prediction, and the views needed to image 95 % of
// the true surface against the random and ring baselines.
#include <gtest/gtest.h>

#include <cstdio>
#include <numeric>

#include "support/test_support.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/plan/acquire.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

struct LoopSetup {
  Mesh scene;
  AcquireOptions options;
};

LoopSetup setup(const std::string& name, int views) {
  LoopSetup s;
  s.scene = makeScene(name);
  const Eigen::AlignedBox3d b = s.scene.bounds();
  const Eigen::Vector3d pad = 0.1 * b.sizes().maxCoeff() * Eigen::Vector3d::Ones();
  AcquireOptions& o = s.options;
  o.views = views;
  o.width = 120;
  o.height = 90;
  o.focal_px = 112.5;
  o.fusion.resolution = 40;
  // The sensor reports "nothing within range": no-return pixels prove space free up to it.
  o.fusion.range.no_return = NoReturn::Free;
  o.fusion.range.max_range = 1.0;
  for (int a = 0; a < 3; ++a) {
    o.fusion.box_min[a] = b.min()[a] - pad[a];
    o.fusion.box_max[a] = b.max()[a] + pad[a];
  }
  o.plan.candidates = 128;
  o.plan.direction_bins = 24;
  samplePointsOnSurface(s.scene, 3000, 7, &o.truth_points);
  return s;
}

// Views until the imaged fraction reaches `goal` (budget + 1 when it never does).
int viewsTo(const AcquireSummary& s, double goal, int budget) {
  for (const auto& st : s.steps) {
    if (st.imaged_fraction >= goal) return st.view + 1;
  }
  return budget + 1;
}

AcquireSummary run(const LoopSetup& s, ViewPolicy policy, std::uint32_t seed = 1) {
  const RayCaster caster(s.scene);
  AcquireOptions o = s.options;
  o.policy = policy;
  o.seed = seed;
  AcquireSummary sum;
  acquire([&](const Camera& c) { return simulateDepthImage(caster, c, RangeScanOptions{}); }, o, &sum);
  return sum;
}

class AcquireScene : public ::testing::TestWithParam<const char*> {};

TEST_P(AcquireScene, PlannedViewsReachNinetyFivePercentBeforeTheBaselines) {
  const int budget = 10;
  const LoopSetup s = setup(GetParam(), budget);
  const AcquireSummary planned = run(s, ViewPolicy::Planned);
  ASSERT_GE(planned.steps.size(), 2u);
  std::printf("%s planned: %zu view(s), stopped by %s\n", GetParam(), planned.steps.size(),
              planned.stopped.c_str());
  for (const auto& st : planned.steps) {
    std::printf("%s planned view %d: imaged %.4f occlusion %.6f predicted %.6f measured %.6f\n", GetParam(),
                st.view + 1, st.imaged_fraction, st.occlusion_area, st.predicted_gain, st.measured_gain);
  }
  // Measured against predicted gain, for the views that still gain at least 5 % of the first
  // view's occlusion area (later gains are a few faces, where one patch is a large fraction).
  const double first = planned.steps[0].occlusion_area;
  for (const auto& st : planned.steps) {
    if (st.view == 0 || st.predicted_gain < 0.05 * first) continue;
    EXPECT_NEAR(st.measured_gain, st.predicted_gain, 0.10 * st.predicted_gain) << "view " << st.view + 1;
  }
  const AcquireSummary ring = run(s, ViewPolicy::Ring);
  double random = 0;
  for (std::uint32_t seed = 1; seed <= 10; ++seed)
    random += viewsTo(run(s, ViewPolicy::Random, seed), 0.95, budget);
  random /= 10;
  const int np = viewsTo(planned, 0.95, budget), nr = viewsTo(ring, 0.95, budget);
  std::printf("%s: views to 95%% imaged: planned %d, ring %d, random (10 seeds) %.2f (%d = never in %d)\n",
              GetParam(), np, nr, random, budget + 1, budget);
  EXPECT_LE(np, budget);
  EXPECT_LT(np, nr);
  EXPECT_LT(np, random);
}

INSTANTIATE_TEST_SUITE_P(Scenes, AcquireScene, ::testing::Values("city", "bowl"));

TEST(Acquire, StopsAtTheOcclusionThresholdAndWritesTheCoverageTable) {
  LoopSetup s = setup("city", 6);
  s.options.stop_occlusion_area = 1.0;  // above the first view's: stop after it
  const AcquireSummary one = run(s, ViewPolicy::Planned);
  EXPECT_EQ(one.steps.size(), 1u);
  EXPECT_EQ(one.stopped, "occlusion-threshold");
  const std::string csv = one.coverageCsv();
  EXPECT_EQ(csv.rfind("views,imaged_fraction,occlusion_area,imaged_area,predicted_gain,measured_gain\n1,", 0),
            0u)
      << csv;
  AcquireOptions bad = s.options;
  bad.fusion.box_min = openvdb::Vec3d(1.0);
  bad.fusion.box_max = openvdb::Vec3d(-1.0);
  EXPECT_NE(test::inputErrorOf([&] { bad.validate(); }).find("working box"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
