// Range-scan fusion vs OctoMap on the same rays: eight simulated 320 x 240 depth views of the
// `city` scene, the same end points and sensor origins, the same voxel size (1 mm, 128 voxels
// along the working box). vdbscan: fuseScans with labels (mesh off), 1 and 2 threads. OctoMap:
// OcTree::insertPointCloud per scan (Debian's liboctomap), serial as the library is.
// Counters: rays per second (returns inserted) and scans per second. Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>
#include <octomap/octomap.h>

#include "vdbscan/fusion/fusion.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"

namespace {

using namespace vdbscan;

const std::vector<DepthImage>& cityScans() {
  static const std::vector<DepthImage> scans = [] {
    RangeScanOptions o;
    o.ring.views = 8;
    return simulateDepthScans(makeScene("city"), o);
  }();
  return scans;
}

std::size_t totalReturns() {
  std::size_t n = 0;
  for (const auto& s : cityScans()) n += s.returns();
  return n;
}

constexpr double kVoxel = 0.001;

void BM_FuseLabels(benchmark::State& state) {
  FusionOptions o;
  o.voxel_size = kVoxel;
  o.mesh = false;
  o.parallelism.threads = static_cast<int>(state.range(0));
  FusionSummary s;
  for (auto _ : state) {
    FusionResult r = fuseScans(cityScans(), o, &s);
    benchmark::DoNotOptimize(r.labels);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["rays_per_s"] = benchmark::Counter(n * totalReturns(), benchmark::Counter::kIsRate);
  state.counters["scans_per_s"] = benchmark::Counter(n * cityScans().size(), benchmark::Counter::kIsRate);
  state.counters["volume_voxels"] = static_cast<double>(s.volume_voxels);
}
BENCHMARK(BM_FuseLabels)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_OctoMapInsertPointCloud(benchmark::State& state) {
  std::vector<octomap::Pointcloud> clouds;
  std::vector<octomap::point3d> origins;
  for (const auto& s : cityScans()) {
    octomap::Pointcloud pc;
    for (int j = 0; j < s.height(); ++j) {
      for (int i = 0; i < s.width(); ++i) {
        const float d = s.at(i, j);
        if (d <= 0) continue;
        const Eigen::Vector3d p = s.camera.unproject(Eigen::Vector2d(i, j), d);
        pc.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      }
    }
    clouds.push_back(std::move(pc));
    const Eigen::Vector3d c = s.camera.center();
    origins.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(c.z()));
  }
  std::size_t nodes = 0;
  for (auto _ : state) {
    octomap::OcTree tree(kVoxel);
    for (std::size_t k = 0; k < clouds.size(); ++k) tree.insertPointCloud(clouds[k], origins[k]);
    nodes = tree.size();
    benchmark::DoNotOptimize(nodes);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["rays_per_s"] = benchmark::Counter(n * totalReturns(), benchmark::Counter::kIsRate);
  state.counters["scans_per_s"] = benchmark::Counter(n * cityScans().size(), benchmark::Counter::kIsRate);
  state.counters["nodes"] = static_cast<double>(nodes);
}
BENCHMARK(BM_OctoMapInsertPointCloud)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
