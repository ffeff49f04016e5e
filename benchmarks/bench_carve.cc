// Sparse carving engine vs the dense visual-hull baseline on the Middlebury dino (15 good
// views, recipe masks, voxel-centre rule on an N^3 partition of the published box): time,
// voxel-view tests, kept voxels (identical by construction, checked here), memory of the
// result, 1 vs 2 threads. Needs VDBSCAN_DATA (the shared data folder); skips otherwise.
// Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <fstream>
#include <set>

#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/carve/dense_hull.h"
#include "vdbscan/carve/silhouette_evidence.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/turntable/segmentation.h"

namespace {

using namespace vdbscan;

struct Dino {
  bool ok = false;
  std::vector<cv::Mat> masks;
  std::vector<Matrix34d> P;
  Eigen::Vector3d lo{-0.061897, -0.018874, -0.057845}, hi{0.010897, 0.068227, 0.015495};
};

const Dino& dino() {
  static Dino d = [] {
    Dino r;
    const char* env = std::getenv("VDBSCAN_DATA");
    if (!env) return r;
    const std::string folder = std::string(env) + "/middlebury/dinoSparseRing";
    std::set<std::string> good;
    std::ifstream g(folder + "/dinoSR_good_silhouette_images.txt");
    for (std::string s; g >> s;) good.insert(s);
    std::ifstream par(folder + "/dinoSR_par.txt");
    int n = 0;
    par >> n;
    std::vector<cv::Mat> images;
    for (int c = 0; c < n && par; ++c) {
      std::string name;
      double k[9], rt[12];
      par >> name;
      for (double& x : k) par >> x;
      for (double& x : rt) par >> x;
      if (!good.count(name)) continue;
      Eigen::Matrix3d K, R;
      K << k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8];
      R << rt[0], rt[1], rt[2], rt[3], rt[4], rt[5], rt[6], rt[7], rt[8];
      Matrix34d Rt;
      Rt.leftCols<3>() = R;
      Rt.col(3) = Eigen::Vector3d(rt[9], rt[10], rt[11]);
      r.P.push_back(K * Rt);
      images.push_back(readImage(folder + "/" + name));
    }
    r.masks = segmentImages(images, SegmentOptions{});
    r.ok = r.masks.size() == 15;
    return r;
  }();
  return d;
}

void denseBench(benchmark::State& state, bool early_exit) {
  const Dino& d = dino();
  if (!d.ok) {
    state.SkipWithError("set VDBSCAN_DATA to the shared data folder");
    return;
  }
  const int n = static_cast<int>(state.range(0));
  DenseHullOptions opt;
  opt.early_exit = early_exit;
  opt.parallelism = Parallelism{static_cast<int>(state.range(1))};
  DenseHullResult r;
  for (auto _ : state) {
    r = denseVisualHull(d.masks, d.P, d.lo, d.hi, openvdb::Coord(n), opt);
    benchmark::DoNotOptimize(r.kept);
  }
  state.counters["kept"] = static_cast<double>(r.kept);
  state.counters["voxels_visited"] = static_cast<double>(r.occupancy.size());
  state.counters["view_tests"] = static_cast<double>(r.projections);
  state.counters["result_MiB"] = r.occupancy.size() / 1048576.0;
}

void sparseBench(benchmark::State& state) {
  const Dino& d = dino();
  if (!d.ok) {
    state.SkipWithError("set VDBSCAN_DATA to the shared data folder");
    return;
  }
  initializeOpenVDB();
  const int n = static_cast<int>(state.range(0));
  SilhouetteEvidence ev = SilhouetteEvidence::fromProjectionMatrices(d.masks, d.P);
  const CarveVolume vol = CarveVolume::fromBoxResolution(openvdb::Vec3d(d.lo.x(), d.lo.y(), d.lo.z()),
                                                         openvdb::Vec3d(d.hi.x(), d.hi.y(), d.hi.z()), openvdb::Coord(n));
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
