// CT pipeline micro-benchmarks, 1 and 2 threads: the phantom of the paper's test part, and
// load (readVolume) + threshold (histogram, every method) + mesh (dual and classic marching
// cubes) on CThead and on a 512^3 phantom sphere. The end-to-end comparison with VTK flying
// edges and scikit-image, each reading the same raw file in its own process with its peak
// memory, is benchmarks/ct_peers.py. Results: docs/benchmarks.md.
//
// The 512^3 phantom (a sphere of radius 0.05 m, 0.2 mm voxels, air -1000, material 1000,
// 1-pixel blur, noise 20) is written once to $TMPDIR/vdbscan_bench_ct/sphere512.raw (float32
// little-endian, 512 MB) with its dims in sphere512.txt, for ct_peers.py to read too.
//
// Streaming (docs/scaling.md): the same int16 512^3 stream phantom (writeStreamPhantom, 256 MB,
// $TMPDIR/vdbscan_bench_ct/stream512.raw) meshed in memory (readVolume + extractCtSurface) and
// streamed in slabs of 64 slices (streamCtSurface, parts dropped as a PLY writer would), 1 and
// 2 threads; ct_peers.py runs both as `vdbscan ct` processes for the peak memory.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "../tests/support/ct_fixtures.h"
#include "support/data_dir.h"
#include "vdbscan/ct/ct_stream.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

namespace {

using namespace vdbscan;
namespace fs = std::filesystem;

std::string benchDir() {
  const char* t = std::getenv("TMPDIR");
  const fs::path d = fs::path(t ? t : "/tmp") / "vdbscan_bench_ct";
  fs::create_directories(d);
  return d.string();
}

/// The raw phantom and its read options (written on first use).
const VolumeReadOptions& sphere512() {
  static const VolumeReadOptions ro = [] {
    const std::string raw = benchDir() + "/sphere512.raw", txt = benchDir() + "/sphere512.txt";
    VolumeReadOptions o;
    o.raw.type = SampleType::Float32;
    const double h = 0.104 / 511.0;
    o.raw.spacing = openvdb::Vec3d(h);
    o.background = -500.0;  // air (-1000 + noise) is dropped: sparse
    if (!fs::exists(txt)) {
      CtPhantomOptions po;
      po.spacing = openvdb::Vec3d(h);
      po.slice_thickness = h;
      po.blur_sigma = h;
      po.background_value = -1000;
      po.material_value = 1000;
      po.noise_sigma = 20;
      po.grid_background = -1000 - 8 * 20.0;  // keep the air's noise in the file
      po.subsamples = 2;
      po.slice_subsamples = 2;
      CtPhantomSummary ps;
      const auto phantom = makeCtPhantom(makeScene("sphere", SceneOptions{1.0, 256, 3}), po, &ps);
      const auto& g = *phantom;
      std::vector<float> v(std::size_t(ps.dims.x()) * ps.dims.y() * ps.dims.z());
      auto acc = g.getConstAccessor();
      std::size_t n = 0;
      for (int k = 0; k < ps.dims.z(); ++k)
        for (int j = 0; j < ps.dims.y(); ++j)
          for (int i = 0; i < ps.dims.x(); ++i) v[n++] = acc.getValue(openvdb::Coord(i, j, k));
      writeRawVolume(raw, v.data(), ps.dims, SampleType::Float32, ByteOrder::Little);
      std::ofstream(txt) << ps.dims.x() << " " << ps.dims.y() << " " << ps.dims.z() << " " << h << "\n";
    }
    std::ifstream in(txt);
    int x, y, z;
    in >> x >> y >> z;
    o.raw.dims = openvdb::Coord(x, y, z);
    return o;
  }();
  return ro;
}

/// The int16 512^3 stream phantom and its read options (written on first use).
const VolumeReadOptions& stream512() {
  static const VolumeReadOptions ro = [] {
    const std::string raw = benchDir() + "/stream512.raw", txt = benchDir() + "/stream512.txt";
    StreamPhantomOptions p;
    p.dims = openvdb::Coord(512, 512, 512);
    if (!fs::exists(txt)) {
      writeStreamPhantom(raw, p);
      std::ofstream(txt) << "512 512 512\n";
    }
    VolumeReadOptions o;
    o.raw.dims = p.dims;
    o.raw.type = SampleType::Int16;
    o.background = 150;
    return o;
  }();
  return ro;
}

/// Counts the parts and drops them, as the PLY writer does once they are written.
class CountingSink : public MeshPartSink {
 public:
  void addPart(const Mesh& part) override { faces += part.faceCount(); }
  std::size_t faces = 0;
};

void BM_Stream512(benchmark::State& state, bool streamed) {
  const std::string path = benchDir() + "/stream512.raw";
  const VolumeReadOptions& ro = stream512();
  CtStreamOptions so;
  so.slab_slices = 64;
  so.surface.threshold.method = ThresholdMethod::Manual;
  so.surface.threshold.manual = 500;
  so.surface.detect_padding = false;
  so.surface.parallelism.threads = int(state.range(0));
  std::size_t faces = 0;
  CtStreamSummary ss;
  for (auto _ : state) {
    if (streamed) {
      CountingSink sink;
      streamCtSurface(path, ro, so, sink, &ss);
      faces = sink.faces;
    } else {
      const auto density = readVolume(path, ro);
      CtSurfaceSummary s;
      faces = extractCtSurface(*density, so.surface, &s).faceCount();
    }
  }
  state.counters["faces"] = double(faces);
  if (streamed) {
    state.counters["slabs"] = ss.slabs;
    state.counters["bytes_read"] = double(ss.bytes_read);
    state.counters["peak_slab_voxels"] = double(ss.peak_slab_voxels);
  }
}

std::string cthead() { return test::dataPath("ct/CThead"); }

VolumeReadOptions ctheadOptions() {
  VolumeReadOptions o;
  o.raw.dims = openvdb::Coord(256, 256, 113);
  o.raw.setType("int16be");
  o.raw.spacing = openvdb::Vec3d(1, 1, 2);
  o.background = 900;
  return o;
}

void BM_Phantom_TestPart(benchmark::State& state) {
  CtPhantomOptions o = test::paperScanner();
  o.noise_sigma = 10;
  o.parallelism.threads = int(state.range(0));
  const Mesh part = makeScene("test-part");
  CtPhantomSummary s;
  for (auto _ : state) benchmark::DoNotOptimize(makeCtPhantom(part, o, &s));
  state.counters["voxels"] = double(s.dims.x()) * s.dims.y() * s.dims.z();
}

void BM_LoadThresholdMesh(benchmark::State& state, const std::string& volume, bool mc) {
  const bool head = volume == "CThead";
  const std::string path = head ? cthead() : benchDir() + "/sphere512.raw";
  if (path.empty()) {
    state.SkipWithError("CThead not found (set VDBSCAN_DATA)");
    return;
  }
  const VolumeReadOptions ro = head ? ctheadOptions() : sphere512();
  CtSurfaceOptions so;
  so.threshold.method = ThresholdMethod::Otsu;
  so.mesher = mc ? CtMesher::MarchingCubes : CtMesher::DualMarchingCubes;
  so.triangles = true;
  so.normals = false;
  so.parallelism.threads = int(state.range(0));
  CtSurfaceSummary s;
  for (auto _ : state) {
    const auto density = readVolume(path, ro);
    benchmark::DoNotOptimize(extractCtSurface(*density, so, &s));
  }
  state.counters["threshold"] = s.thresholds.threshold;
  state.counters["triangles"] = double(mc ? s.marching_cubes.triangles : s.mesher.triangles);
  state.counters["closed"] = s.topology.closed;
  state.counters["manifold"] = s.topology.manifold;
}

}  // namespace

BENCHMARK(BM_Phantom_TestPart)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_LoadThresholdMesh, CThead_dmc, std::string("CThead"), false)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_LoadThresholdMesh, CThead_mc, std::string("CThead"), true)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_LoadThresholdMesh, sphere512_dmc, std::string("sphere512"), false)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);
BENCHMARK_CAPTURE(BM_LoadThresholdMesh, sphere512_mc, std::string("sphere512"), true)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);

BENCHMARK_CAPTURE(BM_Stream512, in_memory, false)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);
BENCHMARK_CAPTURE(BM_Stream512, streamed_slab64, true)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

BENCHMARK_MAIN();
