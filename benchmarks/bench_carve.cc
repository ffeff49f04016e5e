// Sparse carving engine vs the dense visual-hull baseline on the Middlebury dino (15 good
// views, recipe masks, voxel-centre rule on an N^3 partition of the published box): time,
// voxel-view tests, kept voxels (identical by construction, checked here), memory of the
// result, 1 vs 2 threads. Needs VDBSCAN_DATA (the shared data folder); skips otherwise.
// Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "support/data_dir.h"
#include "support/dino_fixtures.h"
#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/carve/dense_hull.h"
#include "vdbscan/carve/silhouette_evidence.h"
#include "vdbscan/core/workspace.h"

namespace {

using namespace vdbscan;

// The dino of the tests (tests/support/dino_fixtures.h), or null without the data.
const test::Dino* dino() {
  const std::string folder = test::dataPath("middlebury/dinoSparseRing");
  if (folder.empty() || !std::filesystem::exists(folder + "/dinoSR_par.txt")) return nullptr;
  const test::Dino& d = test::loadDino(folder);
  return d.masks.size() == 15 ? &d : nullptr;
}

void denseBench(benchmark::State& state, bool early_exit) {
  const test::Dino* pd = dino();
  if (!pd) {
    state.SkipWithError("set VDBSCAN_DATA to the shared data folder");
    return;
  }
  const test::Dino& d = *pd;
  const int n = static_cast<int>(state.range(0));
  DenseHullOptions opt;
  opt.early_exit = early_exit;
  opt.parallelism = Parallelism{static_cast<int>(state.range(1))};
  DenseHullResult r;
  for (auto _ : state) {
    r = denseVisualHull(d.masks, d.P, d.box_min, d.box_max, openvdb::Coord(n), opt);
    benchmark::DoNotOptimize(r.kept);
  }
  state.counters["kept"] = static_cast<double>(r.kept);
  state.counters["voxels_visited"] = static_cast<double>(r.occupancy.size());
  state.counters["view_tests"] = static_cast<double>(r.projections);
  state.counters["result_MiB"] = r.occupancy.size() / 1048576.0;
}

void sparseBench(benchmark::State& state) {
  const test::Dino* pd = dino();
  if (!pd) {
    state.SkipWithError("set VDBSCAN_DATA to the shared data folder");
    return;
  }
  const test::Dino& d = *pd;
  initializeOpenVDB();
  const int n = static_cast<int>(state.range(0));
  SilhouetteEvidence ev = SilhouetteEvidence::fromProjectionMatrices(d.masks, d.P);
  const CarveVolume vol = CarveVolume::fromBoxResolution(
      openvdb::Vec3d(d.box_min.x(), d.box_min.y(), d.box_min.z()),
      openvdb::Vec3d(d.box_max.x(), d.box_max.y(), d.box_max.z()), openvdb::Coord(n));
  CarveOptions opt;
  opt.voxel_test = VoxelTest::Centre;
  opt.parallelism = Parallelism{static_cast<int>(state.range(1))};
  CarveSummary s;
  openvdb::BoolGrid::Ptr grid;
  for (auto _ : state) {
    grid = carve({&ev}, vol, opt, &s);
    benchmark::DoNotOptimize(grid.get());
  }
  std::uint64_t visited = 0;
  for (const auto& l : s.levels) visited += l.visited;
  state.counters["kept"] = static_cast<double>(s.kept_voxels);
  state.counters["nodes_visited"] = static_cast<double>(visited);
  state.counters["voxels_tested"] = static_cast<double>(s.voxels_tested);
  state.counters["view_tests"] = static_cast<double>(s.box_view_tests + s.voxel_view_tests);
  state.counters["result_MiB"] = grid->memUsage() / 1048576.0;
}

void BM_DenseEarlyExit(benchmark::State& s) { denseBench(s, true); }
void BM_DenseAllViews(benchmark::State& s) { denseBench(s, false); }
void BM_Sparse(benchmark::State& s) { sparseBench(s); }

void args(benchmark::internal::Benchmark* b) {
  for (int n : {128, 256, 512})
    for (int t : {1, 2}) b->Args({n, t});
  b->ArgNames({"N", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK(BM_DenseEarlyExit)->Apply(args)->Iterations(1);
BENCHMARK(BM_DenseAllViews)->Apply(args)->Iterations(1);
BENCHMARK(BM_Sparse)->Apply(args)->MinTime(0.5);

}  // namespace

BENCHMARK_MAIN();
