// Dual marching cubes against OpenVDB's volumeToMesh on the same in-memory volumes, 1 and 2
// threads; the classic marching cubes and the topology check of the output beside them.
// Peers outside C++ (VTK flying edges, scikit-image) run in benchmarks/mesher_peers.py
// on the same volumes. Results: docs/benchmarks.md.
//
// Volumes:
// - "synthetic": 256^3 float density, a torus and two balls of density 1000 blurred over about
//   two voxels in air of 0, iso 500 (the same formula as mesher_peers.py).
// - "CThead": $VDBSCAN_DATA/ct/CThead (113 slices of 256 x 256 int16 big-endian, spacing 1:1:2),
//   iso 1590 (bone), inside above. Skipped when the data is absent.
//
// "end to end" times start from the dense float array: ours includes building the sparse grid
// (denseToSparseForMeshing); OpenVDB's includes tools::copyFromDense.
#include <benchmark/benchmark.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "support/data_dir.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/mesh/dual_marching_cubes.h"
#include "vdbscan/mesh/marching_cubes.h"

namespace {

using namespace vdbscan;

struct Volume {
  openvdb::Coord dims;
  std::vector<float> data;  // x fastest
  openvdb::Vec3d spacing{1, 1, 1};
  double iso = 0;
  bool ok = false;
};

Volume makeSynthetic() {
  Volume v;
  v.dims = openvdb::Coord(256, 256, 256);
  v.iso = 500;
  v.data.resize(256u * 256u * 256u);
  for (int z = 0; z < 256; ++z)
    for (int y = 0; y < 256; ++y)
      for (int x = 0; x < 256; ++x) {
        const double px = x - 127.5, py = y - 127.5, pz = z - 127.5;
        const double torus = std::hypot(std::hypot(px, py) - 70.0, pz) - 25.0;
        const double ball1 =
            std::sqrt((px - 40) * (px - 40) + (py + 30) * (py + 30) + (pz - 60) * (pz - 60)) - 35.0;
        const double ball2 =
            std::sqrt((px + 50) * (px + 50) + (py - 45) * (py - 45) + (pz + 55) * (pz + 55)) - 28.0;
        const double d = std::min(torus, std::min(ball1, ball2));
        v.data[std::size_t(x) + 256u * (std::size_t(y) + 256u * z)] =
            float(1000.0 / (1.0 + std::exp(d / 1.0)));
      }
  v.ok = true;
  return v;
}

Volume loadCThead() {
  Volume v;
  const std::string root = test::dataPath("ct/CThead");
  if (root.empty()) return v;
  v.dims = openvdb::Coord(256, 256, 113);
  v.spacing = openvdb::Vec3d(1, 1, 2);
  v.iso = 1590;
  v.data.resize(256u * 256u * 113u);
  for (int k = 0; k < 113; ++k) {
    std::ifstream in(root + "/CThead." + std::to_string(k + 1), std::ios::binary);
    std::vector<unsigned char> bytes(256 * 256 * 2);
    if (!in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(bytes.size()))) return Volume{};
    for (int i = 0; i < 256 * 256; ++i) {
      const auto s = static_cast<std::int16_t>((bytes[2 * i] << 8) | bytes[2 * i + 1]);
      v.data[std::size_t(k) * 65536u + std::size_t(i)] = float(s);
    }
  }
  v.ok = true;
  return v;
}

const Volume& volume(const std::string& name) {
  static std::map<std::string, Volume> cache;
  auto it = cache.find(name);
  if (it == cache.end()) it = cache.emplace(name, name == "CThead" ? loadCThead() : makeSynthetic()).first;
  return it->second;
}

openvdb::math::Transform::Ptr transformOf(const Volume& v) {
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  m.setToScale(v.spacing);
  return openvdb::math::Transform::createLinearTransform(m);
}

void setTopologyCounters(benchmark::State& state, const Mesh& mesh) {
  const MeshTopology t = analyzeTopology(mesh);
  state.counters["quads"] = double(mesh.quads.size());
  state.counters["triangles"] = double(mesh.triangles.size());
  state.counters["closed"] = t.closed;
  state.counters["manifold"] = t.manifold;
  state.counters["boundary_edges"] = double(t.boundary_edges);
  state.counters["nonmanifold_edges"] = double(t.nonmanifold_edges);
}

// The named volume, or null after marking the benchmark skipped.
const Volume* requireVolume(benchmark::State& state, const std::string& name) {
  openvdb::initialize();
  const Volume& v = volume(name);
  if (v.ok) return &v;
  state.SkipWithError("volume not available (set VDBSCAN_DATA)");
  return nullptr;
}

// The mesher's options for `v`: its iso value, inside above.
MesherOptions optionsFor(const Volume& v) {
  MesherOptions o;
  o.iso = v.iso;
  o.inside_above = true;
  return o;
}

// The sparse grid of `v` (denseToSparseForMeshing for `o`) with v's spacing.
openvdb::FloatGrid::Ptr sparseGridOf(const Volume& v, const MesherOptions& o) {
  auto grid = denseToSparseForMeshing(v.data.data(), v.dims, 0.0f, o);
  grid->setTransform(transformOf(v));
  return grid;
}

// Ours: end to end from the dense array (dense-to-sparse + mesh), or meshing only an already
// sparse grid; --sharp (QEF vertex placement) when `sharp`.
void runDmc(benchmark::State& state, const std::string& name, bool end_to_end, bool sharp) {
  const Volume* v = requireVolume(state, name);
  if (!v) return;
  MesherOptions o = optionsFor(*v);
  o.sharp_features = sharp;
  o.parallelism.threads = int(state.range(0));
  openvdb::FloatGrid::Ptr grid = end_to_end ? nullptr : sparseGridOf(*v, o);
  Mesh mesh;
  for (auto _ : state) {
    mesh = meshGrid(end_to_end ? *sparseGridOf(*v, o) : *grid, o);
    benchmark::DoNotOptimize(mesh.vertices.data());
  }
  setTopologyCounters(state, mesh);
}

// The classic marching cubes (mesh/marching_cubes.h, the CT paper's reconstruction) on the same
// sparse grid, meshing only.
void BM_MC_MeshOnly(benchmark::State& state, const std::string& name) {
  const Volume* v = requireVolume(state, name);
  if (!v) return;
  const auto grid = sparseGridOf(*v, optionsFor(*v));
  MarchingCubesOptions o;
  o.iso = v->iso;
  o.inside_above = true;
  o.parallelism.threads = int(state.range(0));
  Mesh mesh;
  for (auto _ : state) {
    mesh = marchingCubes(*grid, o);
    benchmark::DoNotOptimize(mesh.vertices.data());
  }
  setTopologyCounters(state, mesh);
}

// The topology check of a mesher's output (geometry/mesh_topology.h): closed, manifold,
// oriented, genus of the dual marching cubes mesh of the volume (serial; items = faces).
void BM_AnalyzeTopology(benchmark::State& state, const std::string& name) {
  const Volume* v = requireVolume(state, name);
  if (!v) return;
  const MesherOptions o = optionsFor(*v);
  const Mesh mesh = meshGrid(*sparseGridOf(*v, o), o);
  MeshTopology t;
  for (auto _ : state) {
    t = analyzeTopology(mesh);
    benchmark::DoNotOptimize(t.genus);
  }
  state.SetItemsProcessed(state.iterations() * std::int64_t(mesh.faceCount()));
  state.counters["faces"] = double(mesh.faceCount());
  state.counters["genus"] = t.genus;
}

void BM_DMC_EndToEnd(benchmark::State& state, const std::string& name) { runDmc(state, name, true, false); }
void BM_DMC_MeshOnly(benchmark::State& state, const std::string& name) { runDmc(state, name, false, false); }
void BM_DMC_Sharp_MeshOnly(benchmark::State& state, const std::string& name) {
  runDmc(state, name, false, true);
}

// OpenVDB: dense copy into a grid, then volumeToMesh (adaptivity 0).
void BM_VolumeToMesh_EndToEnd(benchmark::State& state, const std::string& name) {
  const Volume* pv = requireVolume(state, name);
  if (!pv) return;
  const Volume& v = *pv;
  tbb::task_arena arena(int(state.range(0)));
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec4I> quads;
  for (auto _ : state) {
    arena.execute([&] {
      openvdb::tools::Dense<const float, openvdb::tools::LayoutXYZ> dense(
          openvdb::CoordBBox(openvdb::Coord(0), v.dims.offsetBy(-1)), v.data.data());
      auto grid = openvdb::FloatGrid::create(0.0f);
      grid->setTransform(transformOf(v));
      openvdb::tools::copyFromDense(dense, *grid, 1e-3f);
      points.clear();
      quads.clear();
      openvdb::tools::volumeToMesh(*grid, points, quads, v.iso);
    });
    benchmark::DoNotOptimize(points.data());
  }
  Mesh mesh;
  for (const auto& p : points) mesh.vertices.emplace_back(p[0], p[1], p[2]);
  for (const auto& q : quads) mesh.quads.emplace_back(int(q[0]), int(q[1]), int(q[2]), int(q[3]));
  setTopologyCounters(state, mesh);
}

}  // namespace

// tools::Dense LayoutXYZ is x fastest, like our arrays (LayoutZYX, the default, is z fastest).
BENCHMARK_CAPTURE(BM_DMC_EndToEnd, synthetic, std::string("synthetic"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_DMC_MeshOnly, synthetic, std::string("synthetic"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_VolumeToMesh_EndToEnd, synthetic, std::string("synthetic"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_MC_MeshOnly, synthetic, std::string("synthetic"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_AnalyzeTopology, synthetic, std::string("synthetic"))
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_DMC_EndToEnd, CThead, std::string("CThead"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_DMC_MeshOnly, CThead, std::string("CThead"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_DMC_Sharp_MeshOnly, CThead, std::string("CThead"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_VolumeToMesh_EndToEnd, CThead, std::string("CThead"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

BENCHMARK_MAIN();
