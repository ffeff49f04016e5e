// Photo-consistency on the Middlebury temple (templeSparseRing, its 16 views, masks by the
// recipe with threshold 0.3 as in docs/turntable.md), side by side in one run: the visual hull
// it starts from, generalized voxel colouring and space carving, at 128^3 and 256^3, 1 and 2
// threads (256^3: 2 threads only); GVC with its incremental item buffers and with the
// from-scratch rebuild every pass.
// Counters: passes (GVC) or sweeps (space carving), carved and kept voxels, seconds in
// visibility (item buffers), statistics and the engine, surface voxels tested per second of
// the whole method. Needs VDBSCAN_DATA; skips otherwise. Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <chrono>
#include <string>

#include "support/data_dir.h"
#include "vdbscan/carve/photo_consistency.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/turntable/silhouettes.h"

namespace {

using namespace vdbscan;

const SilhouetteInputs* temple() {
  static SilhouetteInputs in;
  static bool loaded = false;
  if (!loaded) {
    loaded = true;
    const std::string folder = test::dataPath("middlebury/templeSparseRing");
    if (folder.empty()) return nullptr;
    initializeOpenVDB();
    SilhouetteInputOptions so;
    so.segmentation.threshold = 0.3;
    so.keep_images = true;
    in = loadSilhouettes(openDataset(folder), so);
  }
  return in.cameras.empty() ? nullptr : &in;
}

/// The hull at N (cached per N: it is the seed of every photo-consistency run).
openvdb::BoolGrid::Ptr hullAt(const SilhouetteInputs& in, int n, int threads, double* seconds = nullptr) {
  VisualHullOptions ho;
  ho.resolution = n;
  ho.parallelism = Parallelism{threads};
  const auto t0 = std::chrono::steady_clock::now();
  openvdb::BoolGrid::Ptr hull = visualHull(in.masks, in.cameras, ho);
  if (seconds) *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return hull;
}

void BM_Hull(benchmark::State& state) {
  const SilhouetteInputs* in = temple();
  if (!in) {
    state.SkipWithError("set VDBSCAN_DATA to the shared data folder");
    return;
  }
  openvdb::BoolGrid::Ptr hull;
  for (auto _ : state) {
    hull = hullAt(*in, static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    benchmark::DoNotOptimize(hull.get());
  }
  state.counters["kept"] = static_cast<double>(hull->activeVoxelCount());
}

enum Method { kGvc = 0, kGvcRebuild = 1, kSpaceCarving = 2 };

void photoBench(benchmark::State& state, Method method) {
  const SilhouetteInputs* in = temple();
  if (!in) {
    state.SkipWithError("set VDBSCAN_DATA to the shared data folder");
    return;
  }
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  double hull_s = 0;
  const openvdb::BoolGrid::Ptr hull = hullAt(*in, n, threads, &hull_s);
  PhotoConsistencyOptions po;
  po.parallelism = Parallelism{threads};
  po.incremental = method != kGvcRebuild;
  PhotoConsistencySummary s;
  for (auto _ : state) {
    PhotoCarving r = method == kSpaceCarving
                         ? spaceCarving(*hull, in->images, in->masks, in->cameras, po, &s)
                         : generalizedVoxelColoring(*hull, in->images, in->masks, in->cameras, po, &s);
    benchmark::DoNotOptimize(r.solid.get());
  }
  state.counters["hull_s"] = hull_s;
  state.counters["total_s"] = hull_s + s.seconds;
  state.counters["passes"] = static_cast<double>(s.passes.size());
  state.counters["carved"] = static_cast<double>(s.carved_voxels);
  state.counters["kept"] = static_cast<double>(s.kept_voxels);
  state.counters["visibility_s"] = s.visibility_s;
  state.counters["stats_s"] = s.stats_s;
  state.counters["engine_s"] = s.carve_s;
  std::uint64_t tested = 0;
  for (const auto& p : s.passes) tested += p.tested;
  state.counters["tested"] = static_cast<double>(tested);
  state.counters["tested_per_s"] = s.seconds > 0 ? tested / s.seconds : 0.0;
}

void BM_Gvc(benchmark::State& s) { photoBench(s, kGvc); }
void BM_GvcRebuild(benchmark::State& s) { photoBench(s, kGvcRebuild); }
void BM_SpaceCarving(benchmark::State& s) { photoBench(s, kSpaceCarving); }

void args(benchmark::internal::Benchmark* b) {
  b->Args({128, 1})->Args({128, 2})->Args({256, 2});
  b->ArgNames({"N", "threads"})->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
}
void rebuildArgs(benchmark::internal::Benchmark* b) {
  for (int n : {128, 256}) b->Args({n, 2});
  b->ArgNames({"N", "threads"})->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
}

BENCHMARK(BM_Hull)->Apply(args);
BENCHMARK(BM_Gvc)->Apply(args);
BENCHMARK(BM_GvcRebuild)->Apply(rebuildArgs);
BENCHMARK(BM_SpaceCarving)->Apply(args);

}  // namespace

BENCHMARK_MAIN();
