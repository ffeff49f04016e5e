// Rays per second of the simulator's renderers: silhouette (any-hit) and depth (closest hit,
// refined in double) images of the Stanford bunny (when $VDBSCAN_DATA holds
// meshes/bunny-lowres.obj) or else the sphere scene, with 1 and 2 threads.
// items_per_second is rays per second.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <memory>

#include "support/data_dir.h"
#include "vdbscan/synth/render.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan {
namespace {

struct Fixture {
  std::string scene;
  Mesh mesh;
  std::unique_ptr<RayCaster> caster;
  Camera camera;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture fx;
    const std::string bunny = test::dataPath("meshes/bunny-lowres.obj");
    TurntableOptions ring;
    ring.views = 1;
    ring.width = 640;
    ring.height = 480;
    ring.elevation_deg = 20;
    if (!bunny.empty() && std::filesystem::exists(bunny)) {
      fx.scene = "bunny-lowres";
      fx.mesh = loadScene(bunny);
      ring.up = Eigen::Vector3d::UnitY();
    } else {
      fx.scene = "sphere";
      fx.mesh = makeScene("sphere");
    }
    fx.caster = std::make_unique<RayCaster>(fx.mesh);
    fx.camera = turntableCameras(ring, fx.mesh).front();
    return fx;
  }();
  return f;
}

void BM_Silhouette(benchmark::State& state) {
  const Fixture& f = fixture();
  SilhouetteOptions o;
  o.parallelism = Parallelism{static_cast<int>(state.range(0))};
  for (auto _ : state) benchmark::DoNotOptimize(renderSilhouette(*f.caster, f.camera, o).data);
  state.SetItemsProcessed(state.iterations() * f.camera.width() * f.camera.height());
  state.SetLabel(f.scene + " " + std::to_string(f.caster->triangleCount()) + " tris");
}

void BM_Depth(benchmark::State& state) {
  const Fixture& f = fixture();
  DepthOptions o;
  o.parallelism = Parallelism{static_cast<int>(state.range(0))};
  for (auto _ : state) benchmark::DoNotOptimize(renderDepth(*f.caster, f.camera, o).data);
  state.SetItemsProcessed(state.iterations() * f.camera.width() * f.camera.height());
  state.SetLabel(f.scene + " " + std::to_string(f.caster->triangleCount()) + " tris");
}

void BM_Color(benchmark::State& state) {
  const Fixture& f = fixture();
  ColorOptions o;
  o.parallelism = Parallelism{static_cast<int>(state.range(0))};
  for (auto _ : state) benchmark::DoNotOptimize(renderColor(*f.caster, f.camera, o).data);
  state.SetItemsProcessed(state.iterations() * f.camera.width() * f.camera.height());
  state.SetLabel(f.scene + " " + std::to_string(f.caster->triangleCount()) + " tris");
}

void BM_BuildRayCaster(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(RayCaster(f.mesh).triangleCount());
  state.SetItemsProcessed(state.iterations() * f.mesh.triangles.size());
  state.SetLabel(f.scene + ", items = triangles");
}

BENCHMARK(BM_Silhouette)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Depth)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Color)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BuildRayCaster)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace vdbscan

BENCHMARK_MAIN();
