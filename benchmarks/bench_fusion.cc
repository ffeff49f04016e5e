// Range-scan fusion vs OctoMap on the same rays: eight simulated 320 x 240 depth views of the
// `city` scene, the same end points and sensor origins, the same voxel size (1 mm, 128 voxels
// along the working box). vdbscan: fuseScans with labels (mesh off), 1 and 2 threads. OctoMap:
// OcTree::insertPointCloud per scan (Debian's liboctomap), serial as the library is.
// Counters: rays per second (returns inserted) and scans per second. Results: docs/benchmarks.md.
// TSDF: integrateTsdf of the same eight views, read back from the 3DMatch folder this benchmark
// writes to /tmp/vdbscan_bench_fusion_city (16-bit mm PNG), at 1 mm voxels and a 3 mm
// truncation, 1 and 2 threads; its peer is Open3D's ScalableTSDFVolume on the same folder
// (benchmarks/fusion_peers.py). Counters: rays, scans and voxel updates per second, bytes per
// active voxel (tsdf + weight grids).
#include <benchmark/benchmark.h>
#include <octomap/octomap.h>

#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/fusion/fusion.h"
#include "vdbscan/io/range_io.h"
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

/// The city scans as Open3D reads them: written in the 3DMatch layout and read back.
const std::vector<DepthImage>& folderScans() {
  static const std::vector<DepthImage> scans = [] {
    const std::string dir = "/tmp/vdbscan_bench_fusion_city";
    write3DMatchScene(dir, cityScans());
    return readRangeScans(dir).scans;
  }();
  return scans;
}

void BM_IntegrateTsdf(benchmark::State& state) {
  const auto& scans = folderScans();
  Parallelism par;
  par.threads = static_cast<int>(state.range(0));
  // The working box of BM_FuseLabels: the bounds of the returns, 2 voxels of padding.
  FusionOptions fo;
  fo.voxel_size = kVoxel;
  fo.mesh = false;
  FusionSummary fs;
  fuseScans(scans, fo, &fs);
  const CarveVolume v = CarveVolume::fromBoxVoxelSize(fs.box_min, fs.box_max, kVoxel);
  std::size_t returns = 0;
  for (const auto& s : scans) returns += s.returns();
  double updates = 0, bytes_per_voxel = 0;
  for (auto _ : state) {
    openvdb::FloatTree tsdf(1.0f), weight(0.0f);
    for (const auto& s : scans)
      integrateTsdf(s, {}, 3 * kVoxel, *v.transform, v.index_box, tsdf, weight, par);
    state.PauseTiming();
    updates = 0;
    for (auto it = weight.cbeginValueOn(); it; ++it) updates += *it;
    bytes_per_voxel = double(tsdf.memUsage() + weight.memUsage()) / double(weight.activeVoxelCount());
    state.ResumeTiming();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["rays_per_s"] = benchmark::Counter(n * returns, benchmark::Counter::kIsRate);
  state.counters["scans_per_s"] = benchmark::Counter(n * scans.size(), benchmark::Counter::kIsRate);
  state.counters["updates_per_s"] = benchmark::Counter(n * updates, benchmark::Counter::kIsRate);
  state.counters["bytes_per_voxel"] = bytes_per_voxel;
}
BENCHMARK(BM_IntegrateTsdf)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
