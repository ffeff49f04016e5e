// View planning: the hierarchical ray march against the Amanatides–Woo voxel walk on the same
// rays and grid, and planViews end to end. Workspace: eight simulated 320 x 240 depth views of
// the `city` fused at 128 and 256 voxels along the working box (mostly free space, the unseen
// volume as tiles). Rays: from every 4th occlusion patch over 256 directions of a Fibonacci
// sphere, up to the box diagonal. Counters: rays_per_s, cells_per_ray; for planViews the
// plan time (one call ranks 5 views), rays marched and candidates x targets scored per second
// of the scoring stage. Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>

#include "vdbscan/fusion/fusion.h"
#include "vdbscan/geometry/ray_march.h"
#include "vdbscan/plan/plan.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"

namespace {

using namespace vdbscan;

// Resolution 128 or 256; a resolution + 1 (129, 257, 513, 1025) fuses with no return = free up to 1 m, so
// that the workspace is mostly carved, empty space (the acquisition loop's setting).
const FusionResult& workspace(int resolution) {
  static std::map<int, FusionResult> cache;
  auto it = cache.find(resolution);
  if (it != cache.end()) return it->second;
  RangeScanOptions o;
  o.ring.views = 8;
  FusionOptions fo;
  fo.resolution = resolution & ~1;
  if (resolution & 1) {
    fo.range.no_return = NoReturn::Free;
    fo.range.max_range = 1.0;
    const Eigen::AlignedBox3d b = makeScene("city").bounds();
    for (int a = 0; a < 3; ++a) {
      fo.box_min[a] = b.min()[a] - 0.02;
      fo.box_max[a] = b.max()[a] + 0.02;
    }
  }
  return cache[resolution] = fuseScans(simulateDepthScans(makeScene("city"), o), fo);
}

struct Rays {
  std::vector<openvdb::Vec3d> origins, directions;
  double length = 0;
};

const Rays& rays(int resolution) {
  static std::map<int, Rays> cache;
  auto it = cache.find(resolution);
  if (it != cache.end()) return it->second;
  const FusionResult& ws = workspace(resolution);
  const double voxel = ws.solid->transform().voxelSize()[0];
  const auto targets = occlusionTargets(ws.mesh, 4 * voxel);
  Rays r;
  const openvdb::CoordBBox b = ws.labels->evalActiveVoxelBoundingBox();
  r.length = voxel * (b.max() - b.min()).asVec3d().length();
  for (std::size_t t = 0; t < targets.size(); t += 4) {
    const Eigen::Vector3d s = targets[t].centroid + 0.75 * voxel * targets[t].normal;
    for (int k = 0; k < 256; ++k) {
      const double z = 1.0 - 2.0 * (k + 0.5) / 256, q = std::sqrt(1 - z * z), a = 2.399963229728653 * k;
      r.origins.emplace_back(s.x(), s.y(), s.z());
      r.directions.emplace_back(q * std::cos(a), q * std::sin(a), z);
    }
  }
  return cache[resolution] = r;
}

/// Marches `rays(resolution)` through the fused workspace at state.range(0) voxels, in the
/// mode state.range(1) picks (0 hierarchical, 1 voxel walk), and reports rays/s.
void marchRays(benchmark::State& state, const Rays& (*rays_for)(int)) {
  const int resolution = static_cast<int>(state.range(0));
  const MarchMode mode = state.range(1) ? MarchMode::VoxelWalk : MarchMode::Hierarchical;
  const FusionResult& ws = workspace(resolution);
  const Rays& r = rays_for(resolution);
  const RayMarcher marcher(ws.solid, ws.labels->evalActiveVoxelBoundingBox());
  std::int64_t cells = 0, hits = 0;
  for (auto _ : state) {
    for (std::size_t k = 0; k < r.origins.size(); ++k) {
      const MarchHit h = marcher.marchWorld(r.origins[k], r.directions[k], r.length, mode);
      cells += h.cells;
      hits += h.hit;
    }
  }
  const double n = static_cast<double>(state.iterations()) * r.origins.size();
  state.counters["rays_per_s"] = benchmark::Counter(n, benchmark::Counter::kIsRate);
  state.counters["cells_per_ray"] = cells / n;
  state.counters["hit_fraction"] = hits / n;
  state.SetLabel(mode == MarchMode::VoxelWalk ? "voxel walk" : "hierarchical");
}

void BM_RayMarch(benchmark::State& state) { marchRays(state, rays); }
BENCHMARK(BM_RayMarch)
    ->Args({128, 0})
    ->Args({128, 1})
    ->Args({256, 0})
    ->Args({256, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Rays across the working box: from 64 positions on the planner's sphere to 256 points of a
// Fibonacci lattice inside the box (sensor-to-scene rays through mostly free space).
const Rays& crossingRays(int resolution) {
  static std::map<int, Rays> cache;
  auto it = cache.find(resolution);
  if (it != cache.end()) return it->second;
  const FusionResult& ws = workspace(resolution);
  const openvdb::CoordBBox b = ws.labels->evalActiveVoxelBoundingBox();
  const openvdb::Vec3d lo = ws.solid->indexToWorld(b.min()), hi = ws.solid->indexToWorld(b.max());
  const openvdb::Vec3d c = 0.5 * (lo + hi);
  const double half = 0.5 * (hi - lo).length(), radius = placementRadius(half, 40);
  Rays r;
  r.length = 2 * radius;
  for (int p = 0; p < 64; ++p) {
    const double z = 1.0 - 2.0 * (p + 0.5) / 64, q = std::sqrt(1 - z * z), a = 2.399963229728653 * p;
    const openvdb::Vec3d o = c + radius * openvdb::Vec3d(q * std::cos(a), q * std::sin(a), z);
    for (int k = 0; k < 256; ++k) {
      const openvdb::Vec3d f((k * 0.618034) - std::floor(k * 0.618034),
                             (k * 0.754878) - std::floor(k * 0.754878),
                             (k * 0.569840) - std::floor(k * 0.569840));
      const openvdb::Vec3d target =
          lo + openvdb::Vec3d(f[0] * (hi - lo)[0], f[1] * (hi - lo)[1], f[2] * (hi - lo)[2]);
      r.origins.push_back(o);
      r.directions.push_back(target - o);
    }
  }
  return cache[resolution] = r;
}

void BM_RayMarchCrossing(benchmark::State& state) { marchRays(state, crossingRays); }
BENCHMARK(BM_RayMarchCrossing)
    ->Args({128, 0})
    ->Args({128, 1})
    ->Args({256, 0})
    ->Args({256, 1})
    ->Args({129, 0})
    ->Args({129, 1})
    ->Args({257, 0})
    ->Args({257, 1})
    ->Args({513, 0})
    ->Args({513, 1})
    ->Args({1025, 0})
    ->Args({1025, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_Plan(benchmark::State& state) {
  const FusionResult& ws = workspace(static_cast<int>(state.range(0)));
  PlanOptions o;
  o.parallelism.threads = static_cast<int>(state.range(1));
  PlanSummary s;
  double score_s = 0, march_s = 0;
  for (auto _ : state) {
    PlanResult r = planViews(ws, o, &s);
    benchmark::DoNotOptimize(r.views);
    score_s += s.score_seconds;
    march_s += s.march_seconds;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["targets"] = static_cast<double>(s.targets);
  state.counters["rays"] = static_cast<double>(s.rays);
  state.counters["rays_per_s"] = s.rays * n / march_s;
  state.counters["lookups_per_s"] = s.lookups * n / score_s;
}
BENCHMARK(BM_Plan)
    ->Args({128, 1})
    ->Args({128, 2})
    ->Args({256, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
