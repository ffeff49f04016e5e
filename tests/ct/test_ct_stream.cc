// Streamed CT meshing (ct/ct_stream.h) against the in-memory pipeline (readVolume +
// extractCtSurface) on the same files: same histogram, same thresholds, same mesh up to order.
#include <gtest/gtest.h>

#include <condition_variable>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "mesh/mesh_checks.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/ct/ct_stream.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/ct/padding.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/ply_stream.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/synth/ct_phantom.h"

namespace vdbscan {
namespace {

namespace fs = std::filesystem;

struct InMemory {
  Mesh mesh;
  CtSurfaceSummary summary;
  VolumeSummary volume;
};

InMemory inMemory(const std::string& path, const VolumeReadOptions& ro, const CtSurfaceOptions& so) {
  InMemory r;
  const auto grid = readVolume(path, ro, &r.volume);
  CtSurfaceOptions o = so;
  o.detect_padding = false;  // what vdbscan ct does when --background is given
  r.mesh = extractCtSurface(*grid, o, &r.summary);
  return r;
}

StreamPhantomOptions phantom(openvdb::Coord dims) {
  StreamPhantomOptions p;
  p.dims = dims;
  p.spacing = openvdb::Vec3d(0.5, 0.5, 0.8);
  p.air = 0;
  p.material = 1000;
  p.noise = 40;
  return p;
}

void expectSameHistogram(const Histogram& a, const Histogram& b) {
  EXPECT_EQ(a.counts, b.counts);
  EXPECT_EQ(a.total, b.total);
  EXPECT_EQ(a.lo, b.lo);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.min_value, b.min_value);
  EXPECT_EQ(a.max_value, b.max_value);
  EXPECT_DOUBLE_EQ(a.voxel_volume, b.voxel_volume);
}

TEST(CtStream, RawAndGzipNrrdStreamedMeshesEqualTheInMemoryMesh) {
  openvdb::initialize();
  const std::string dir = test::tempDir("ct_stream");
  const openvdb::Coord dims(70, 61, 83);  // 83 slices: the last slab is partial
  StreamPhantomOptions p = phantom(dims);
  writeStreamPhantom(dir + "/p.raw", p);
  p.gzip = true;
  writeStreamPhantom(dir + "/p.nrrd", p);

  VolumeReadOptions raw;
  raw.raw.dims = dims;
  raw.raw.setType("int16le");
  raw.raw.spacing = p.spacing;
  raw.background = 150;  // air (0 +- 40) is dropped
  VolumeReadOptions nrrd;
  nrrd.background = 150;
  struct Case {
    std::string file;
    VolumeReadOptions ro;
    ThresholdMethod method;
    bool sharp, triangles;
    int slab;
  };
  const std::vector<Case> cases = {
      {"p.raw", raw, ThresholdMethod::Otsu, false, false, 16},
      {"p.raw", raw, ThresholdMethod::Iso50, true, false, 24},
      {"p.nrrd", nrrd, ThresholdMethod::MomentPreserving, false, true, 32},
      {"p.nrrd", nrrd, ThresholdMethod::Otsu, false, false, 8},
  };
  for (const Case& c : cases) {
    const std::string what = c.file + " " + toString(c.method) + " slabs of " + std::to_string(c.slab);
    CtStreamOptions so;
    so.slab_slices = c.slab;
    so.surface.threshold.method = c.method;
    so.surface.sharp_features = c.sharp;
    so.surface.triangles = c.triangles;
    const InMemory ref = inMemory(dir + "/" + c.file, c.ro, so.surface);
    ASSERT_GT(ref.mesh.faceCount(), 5000u) << what;
    MeshCollector collect;
    CtStreamSummary ss;
    streamCtSurface(dir + "/" + c.file, c.ro, so, collect, &ss);
    expectSameHistogram(ss.histogram, ref.summary.histogram);
    EXPECT_EQ(ss.thresholds.threshold, ref.summary.thresholds.threshold) << what;
    EXPECT_EQ(ss.thresholds.otsu, ref.summary.thresholds.otsu) << what;
    EXPECT_EQ(ss.thresholds.iso50, ref.summary.thresholds.iso50) << what;
    EXPECT_EQ(ss.volume.active_voxels, ref.volume.active_voxels) << what;
    EXPECT_EQ(ss.volume.min_value, ref.volume.min_value) << what;
    EXPECT_EQ(ss.volume.max_value, ref.volume.max_value) << what;
    EXPECT_EQ(ss.slabs, (dims.z() + c.slab - 1) / c.slab) << what;
    EXPECT_EQ(ss.passes, 2) << what;  // integer samples: one histogram pass
    EXPECT_EQ(ss.vertices, ref.mesh.vertices.size()) << what;
    EXPECT_EQ(ss.quads, ref.mesh.quads.size()) << what;
    EXPECT_EQ(ss.triangles, ref.mesh.triangles.size()) << what;
    // Bit-identical vertices and normals, the same face cycles: the same mesh up to order.
    EXPECT_EQ(test::compareUpToOrder(collect.mesh, ref.mesh), "") << what;
    const auto topo = test::checkTopology(collect.mesh);
    EXPECT_TRUE(topo.ok()) << what << ": " << topo.problem;
    EXPECT_EQ(topo.genus, ref.summary.topology.genus) << what;
  }
}

TEST(CtStream, FloatSamplesTakeASecondHistogramPassAndGiveTheSameMesh) {
  const std::string dir = test::tempDir("ct_stream_float");
  StreamPhantomOptions p = phantom(openvdb::Coord(40, 44, 50));
  p.type = SampleType::Float32;
  writeStreamPhantom(dir + "/f.nrrd", p);
  VolumeReadOptions ro;
  ro.background = 150;
  CtStreamOptions so;
  so.slab_slices = 16;
  const InMemory ref = inMemory(dir + "/f.nrrd", ro, so.surface);
  ASSERT_GT(ref.mesh.faceCount(), 2000u);
  MeshCollector collect;
  CtStreamSummary ss;
  streamCtSurface(dir + "/f.nrrd", ro, so, collect, &ss);
  EXPECT_EQ(ss.passes, 3);
  EXPECT_EQ(ss.histogram.counts.size(), 1024u);
  expectSameHistogram(ss.histogram, ref.summary.histogram);
  EXPECT_EQ(ss.thresholds.threshold, ref.summary.thresholds.threshold);
  EXPECT_EQ(test::compareUpToOrder(collect.mesh, ref.mesh), "");
  // Three passes over 40 x 44 x 50 float samples, plus the overlap slices read once.
  EXPECT_EQ(ss.bytes_read, 3ull * 40 * 44 * 50 * 4);
}

TEST(CtStream, IncrementalPlyReadsBackAsTheInMemoryMesh) {
  const std::string dir = test::tempDir("ct_stream_ply");
  const openvdb::Coord dims(48, 40, 60);
  const StreamPhantomOptions p = phantom(dims);
  writeStreamPhantom(dir + "/p.raw", p);
  VolumeReadOptions ro;
  ro.raw.dims = dims;
  ro.raw.spacing = p.spacing;
  ro.background = 150;
  CtStreamOptions so;
  so.slab_slices = 16;
  const InMemory ref = inMemory(dir + "/p.raw", ro, so.surface);
  writeMesh(dir + "/ref.ply", ref.mesh);
  CtStreamSummary ss;
  writeFileAtomically(dir + "/streamed.ply", [&](const std::string& tmp) {
    PlyStreamWriter writer(tmp);
    PlyPartSink sink(writer);
    streamCtSurface(dir + "/p.raw", ro, so, sink, &ss);
    writer.finish();
  });
  EXPECT_FALSE(std::filesystem::exists(dir + "/streamed.ply.faces"));
  const Mesh a = readMesh(dir + "/streamed.ply"), b = readMesh(dir + "/ref.ply");
  EXPECT_EQ(a.vertices.size(), ss.vertices);
  EXPECT_EQ(a.quads.size(), ss.quads);
  // Both written as float: the same floats and faces.
  EXPECT_EQ(test::compareUpToOrder(a, b), "");
  // The same bytes as the in-memory writer's file but the header: the streamed one is padded
  // (a comment line) to the room reserved for 19-digit counts.
  const std::size_t digits = std::to_string(a.vertices.size()).size() + std::to_string(a.faceCount()).size();
  EXPECT_EQ(std::filesystem::file_size(dir + "/streamed.ply") - std::filesystem::file_size(dir + "/ref.ply"),
            std::uintmax_t(2 * 19 - digits + 9));
}

TEST(CtStream, UnsupportedOptionsAndBadSlabsAreRefused) {
  CtStreamOptions so;
  so.slab_slices = 12;
  EXPECT_NE(test::inputErrorOf([&] { so.validate(); }).find("multiple of 8"), std::string::npos);
  so.slab_slices = 16;
  so.surface.threshold.method = ThresholdMethod::VolumePreserving;
  so.surface.threshold.reference_volume = 1000.0;
  EXPECT_NE(test::inputErrorOf([&] { so.validate(); }).find("volume-preserving"), std::string::npos);
  so.surface.refine_vpm = false;
  EXPECT_NO_THROW(so.validate());
  so.surface.mesher = CtMesher::MarchingCubes;
  EXPECT_THROW(so.validate(), InputError);

  // A threshold at the background is refused with the file's name, before any meshing.
  const std::string dir = test::tempDir("ct_stream_bad");
  writeStreamPhantom(dir + "/p.raw", phantom(openvdb::Coord(16, 16, 16)));
  VolumeReadOptions ro;
  ro.raw.dims = openvdb::Coord(16, 16, 16);
  ro.background = 150;
  CtStreamOptions manual;
  manual.surface.threshold.method = ThresholdMethod::Manual;
  manual.surface.threshold.manual = 100;
  MeshCollector sink;
  const std::string msg = test::inputErrorOf([&] { streamCtSurface(dir + "/p.raw", ro, manual, sink); });
  EXPECT_NE(msg.find("p.raw"), std::string::npos) << msg;
  EXPECT_NE(msg.find("background"), std::string::npos) << msg;
  EXPECT_TRUE(sink.mesh.empty());
  // A truncated raw file is refused when it is opened, as readVolume refuses it.
  ro.raw.dims = openvdb::Coord(16, 16, 17);
  EXPECT_NE(test::inputErrorOf([&] { streamCtSurface(dir + "/p.raw", ro, manual, sink); }).find("truncated"),
            std::string::npos);
}

TEST(CtStream, AutomaticSlabsFollowTheMemoryBudget) {
  const std::string dir = test::tempDir("ct_stream_budget");
  const openvdb::Coord dims(64, 64, 96);
  writeStreamPhantom(dir + "/p.raw", phantom(dims));
  VolumeReadOptions ro;
  ro.raw.dims = dims;
  ro.background = 150;
  CtStreamOptions so;  // slab_slices 0: from the budget
  const std::uint64_t slice = 64 * 64 * 4;
  CtStreamSummary ss;
  {
    ScopedMemoryBudget budget(3 * (26 * slice + 20 * (slice + slice / 4)));  // room for 16 slices
    MeshCollector sink;
    streamCtSurface(dir + "/p.raw", ro, so, sink, &ss);
  }
  EXPECT_EQ(ss.slab_slices, 16);
  EXPECT_EQ(ss.slabs, 6);
  {
    ScopedMemoryBudget budget(3 * 26 * slice);  // not even 8 slices and the overlap
    MeshCollector sink;
    EXPECT_NE(test::inputErrorOf([&] { streamCtSurface(dir + "/p.raw", ro, so, sink); }).find("--max-memory"),
              std::string::npos);
  }
}

TEST(CtStream, PngStackStreamedEqualsInMemory) {
  // 16-bit PNG slices of the phantom (air 100, material 1100), one file per slice.
  const std::string dir = test::tempDir("ct_stream_png");
  const openvdb::Coord dims(40, 36, 42);
  StreamPhantomOptions p = phantom(dims);
  p.type = SampleType::UInt16;
  p.air = 100;
  p.material = 1100;
  writeStreamPhantom(dir + "/p.raw", p);
  std::ifstream in(dir + "/p.raw", std::ios::binary);
  fs::create_directories(dir + "/png");
  for (int k = 0; k < dims.z(); ++k) {
    cv::Mat slice(dims.y(), dims.x(), CV_16U);
    in.read(reinterpret_cast<char*>(slice.data), std::streamsize(dims.x()) * dims.y() * 2);
    ASSERT_TRUE(cv::imwrite(dir + "/png/s" + std::to_string(k) + ".png", slice));
  }
  VolumeReadOptions ro;
  ro.background = 250;
  ro.raw.spacing = p.spacing;
  CtStreamOptions so;
  so.slab_slices = 16;
  const InMemory ref = inMemory(dir + "/png", ro, so.surface);
  ASSERT_GT(ref.mesh.faceCount(), 1000u);
  MeshCollector collect;
  CtStreamSummary ss;
  streamCtSurface(dir + "/png", ro, so, collect, &ss);
  EXPECT_EQ(ss.volume.format, "image stack");
  EXPECT_EQ(ss.volume.files, std::size_t(dims.z()));
  expectSameHistogram(ss.histogram, ref.summary.histogram);
  EXPECT_EQ(test::compareUpToOrder(collect.mesh, ref.mesh), "");
}

TEST(CtStream, DicomSeriesStreamedEqualsInMemory) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/egsnrc-dicom-phantom");
  // 10 slices of 512 x 512 in two slabs of 8; bone at 200 HU (docs/ct.md).
  VolumeReadOptions ro;
  ro.background = -1400;
  CtStreamOptions so;
  so.slab_slices = 8;
  so.surface.threshold.method = ThresholdMethod::Manual;
  so.surface.threshold.manual = 200;
  const InMemory ref = inMemory(dir, ro, so.surface);
  ASSERT_GT(ref.mesh.faceCount(), 1000u);
  MeshCollector collect;
  CtStreamSummary ss;
  streamCtSurface(dir, ro, so, collect, &ss);
  EXPECT_EQ(ss.slabs, 2);
  EXPECT_EQ(ss.volume.format, "dicom");
  EXPECT_EQ(ss.volume.sample_type, ref.volume.sample_type);
  EXPECT_EQ(ss.volume.spacing, ref.volume.spacing);
  expectSameHistogram(ss.histogram, ref.summary.histogram);
  EXPECT_EQ(test::compareUpToOrder(collect.mesh, ref.mesh), "");
}

// ---------------------------------------------------------------------------------------
// Distributed streaming (streamCtSurfaceDistributed) with the ranks as threads of this process;
// the same over MPI processes is tests/cli/test_cli_ct.cc's CliCtMpi.

/// The meeting point of N ranks run as threads: a collective waits for every rank's input and
/// hands each the combination; messages queue per (from, to).
class ThreadHub {
 public:
  explicit ThreadHub(int n) : n_(n), inputs_(std::size_t(n)) {}
  using Combine = std::function<std::vector<std::uint8_t>(const std::vector<std::vector<std::uint8_t>>&)>;
  std::vector<std::uint8_t> collective(int rank, std::vector<std::uint8_t> input, const Combine& combine) {
    std::unique_lock<std::mutex> lock(mutex_);
    inputs_[std::size_t(rank)] = std::move(input);
    const std::uint64_t generation = generation_;
    if (++arrived_ == n_) {
      result_ = combine(inputs_);
      arrived_ = 0;
      ++generation_;
      cv_.notify_all();
    } else {
      cv_.wait(lock, [&] { return generation_ != generation; });
    }
    // The next collective cannot complete before this rank joins it: result_ is still this one.
    return result_;
  }
  void send(int from, int to, std::vector<std::uint8_t> bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    queues_[{from, to}].push_back(std::move(bytes));
    cv_.notify_all();
  }
  std::vector<std::uint8_t> receive(int from, int to) {
    std::unique_lock<std::mutex> lock(mutex_);
    auto& q = queues_[{from, to}];
    cv_.wait(lock, [&] { return !q.empty(); });
    std::vector<std::uint8_t> bytes = std::move(q.front());
    q.pop_front();
    return bytes;
  }
  int size() const { return n_; }

 private:
  int n_;
  std::mutex mutex_;
  std::condition_variable cv_;
  int arrived_ = 0;
  std::uint64_t generation_ = 0;
  std::vector<std::vector<std::uint8_t>> inputs_;
  std::vector<std::uint8_t> result_;
  std::map<std::pair<int, int>, std::deque<std::vector<std::uint8_t>>> queues_;
};

class ThreadCommunicator : public SlabCommunicator {
 public:
  ThreadCommunicator(ThreadHub& hub, int rank) : hub_(hub), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return hub_.size(); }
  void sum(std::vector<std::uint64_t>& v) override {
    reduce(v, [](std::uint64_t a, std::uint64_t b) { return a + b; });
  }
  void min(std::vector<double>& v) override {
    reduce(v, [](double a, double b) { return std::min(a, b); });
  }
  void max(std::vector<double>& v) override {
    reduce(v, [](double a, double b) { return std::max(a, b); });
  }
  void broadcast(std::vector<std::uint8_t>& bytes, int root) override {
    bytes = hub_.collective(rank_, bytes, [root](const auto& all) { return all[std::size_t(root)]; });
  }
  void send(int to, const std::vector<std::uint8_t>& bytes) override { hub_.send(rank_, to, bytes); }
  std::vector<std::uint8_t> receive(int from) override { return hub_.receive(from, rank_); }

 private:
  template <typename T, typename Op>
  void reduce(std::vector<T>& v, Op op) {
    std::vector<std::uint8_t> in(v.size() * sizeof(T));
    std::memcpy(in.data(), v.data(), in.size());
    const auto out = hub_.collective(rank_, in, [op](const std::vector<std::vector<std::uint8_t>>& all) {
      const std::size_t n = all[0].size() / sizeof(T);
      std::vector<T> acc(n), x(n);
      std::memcpy(acc.data(), all[0].data(), all[0].size());
      for (std::size_t r = 1; r < all.size(); ++r) {
        if (all[r].size() != all[0].size()) throw std::logic_error("ranks reduce vectors of different sizes");
        std::memcpy(x.data(), all[r].data(), all[r].size());
        for (std::size_t i = 0; i < n; ++i) acc[i] = op(acc[i], x[i]);
      }
      std::vector<std::uint8_t> bytes(n * sizeof(T));
      std::memcpy(bytes.data(), acc.data(), bytes.size());
      return bytes;
    });
    std::memcpy(v.data(), out.data(), out.size());
  }
  ThreadHub& hub_;
  int rank_;
};

/// What one rank of a threaded run saw.
struct RankResult {
  CtStreamSummary summary;
  std::string error;       ///< what() of the exception it threw, "" if none
  std::string error_type;  ///< "input", "write", "cancelled", "other"
};

/// Runs streamCtSurfaceDistributed on `ranks` threads; rank 0's sink is `sink`; `progress[r]`
/// (when given) is rank r's.
std::vector<RankResult> runRanks(int ranks, const std::string& path, const VolumeReadOptions& ro,
                                 const CtStreamOptions& so, MeshPartSink& sink,
                                 const std::vector<Progress*>& progress = {}) {
  ThreadHub hub(ranks);
  std::vector<RankResult> results(static_cast<std::size_t>(ranks));
  std::vector<std::thread> threads;
  for (int r = 0; r < ranks; ++r) {
    threads.emplace_back([&, r] {
      ThreadCommunicator comm(hub, r);
      RankResult& res = results[std::size_t(r)];
      try {
        streamCtSurfaceDistributed(path, ro, so, comm, r == 0 ? &sink : nullptr, &res.summary,
                                   progress.empty() ? nullptr : progress[std::size_t(r)]);
      } catch (const Cancelled& e) {
        res.error = e.what(), res.error_type = "cancelled";
      } catch (const WriteError& e) {
        res.error = e.what(), res.error_type = "write";
      } catch (const InputError& e) {
        res.error = e.what(), res.error_type = "input";
      } catch (const std::exception& e) {
        res.error = e.what(), res.error_type = "other";
      }
    });
  }
  for (auto& t : threads) t.join();
  return results;
}

bool sameMeshInOrder(const Mesh& a, const Mesh& b) {
  return a.vertices == b.vertices && a.normals == b.normals && a.quads == b.quads &&
         a.triangles == b.triangles;
}

TEST(CtStreamDistributed, AnyRankCountGivesTheSingleProcessMesh) {
  const std::string dir = test::tempDir("ct_stream_ranks");
  const openvdb::Coord dims(70, 61, 83);  // 6 slabs of 16, the last partial
  StreamPhantomOptions p = phantom(dims);
  writeStreamPhantom(dir + "/p.raw", p);
  p.type = SampleType::Float32;
  p.gzip = true;
  writeStreamPhantom(dir + "/f.nrrd", p);
  VolumeReadOptions raw;
  raw.raw.dims = dims;
  raw.raw.spacing = p.spacing;
  raw.background = 150;
  VolumeReadOptions nrrd;
  nrrd.background = 150;
  struct Case {
    std::string file;
    VolumeReadOptions ro;
    ThresholdMethod method;
    bool sharp, triangles;
    int slab;
  };
  for (const Case& c : {Case{"p.raw", raw, ThresholdMethod::Otsu, false, false, 16},
                        Case{"p.raw", raw, ThresholdMethod::Iso50, true, true, 8},
                        Case{"f.nrrd", nrrd, ThresholdMethod::MomentPreserving, false, false, 16}}) {
    CtStreamOptions so;
    so.slab_slices = c.slab;
    so.surface.threshold.method = c.method;
    so.surface.sharp_features = c.sharp;
    so.surface.triangles = c.triangles;
    const std::string path = dir + "/" + c.file;
    const InMemory ref = inMemory(path, c.ro, so.surface);
    ASSERT_GT(ref.mesh.faceCount(), 5000u);
    MeshCollector serial;
    CtStreamSummary ss;
    streamCtSurface(path, c.ro, so, serial, &ss);
    // 7 ranks and 6 slabs of 16: one rank gets none.
    for (int ranks : {1, 2, 3, 4, 7}) {
      const std::string what =
          c.file + " slabs of " + std::to_string(c.slab) + ", " + std::to_string(ranks) + " ranks";
      MeshCollector collect;
      const std::vector<RankResult> res = runRanks(ranks, path, c.ro, so, collect);
      for (const RankResult& r : res) ASSERT_EQ(r.error, "") << what;
      const CtStreamSummary& d = res[0].summary;
      expectSameHistogram(d.histogram, ref.summary.histogram);
      EXPECT_EQ(d.thresholds.threshold, ref.summary.thresholds.threshold) << what;
      EXPECT_EQ(d.volume.active_voxels, ref.volume.active_voxels) << what;
      EXPECT_EQ(d.volume.min_value, ref.volume.min_value) << what;
      EXPECT_EQ(d.volume.max_value, ref.volume.max_value) << what;
      EXPECT_EQ(d.passes, ss.passes) << what;
      EXPECT_EQ(d.vertices, ss.vertices) << what;
      EXPECT_EQ(d.quads, ss.quads) << what;
      EXPECT_EQ(d.triangles, ss.triangles) << what;
      EXPECT_EQ(d.ranks, ranks) << what;
      // Every rank knows the totals.
      for (const RankResult& r : res) EXPECT_EQ(r.summary.vertices, d.vertices) << what;
      // The same slabs in the same order: the serial stream's mesh exactly, vertex numbers
      // included; so the in-memory mesh up to order, closed and manifold.
      EXPECT_TRUE(sameMeshInOrder(collect.mesh, serial.mesh)) << what;
      EXPECT_EQ(test::compareUpToOrder(collect.mesh, ref.mesh), "") << what;
      const auto topo = test::checkTopology(collect.mesh);
      EXPECT_TRUE(topo.ok()) << what << ": " << topo.problem;
      EXPECT_EQ(topo.genus, ref.summary.topology.genus) << what;
      // Slabs split as evenly as they go, each rank reading its own slices.
      int slabs = 0;
      std::uint64_t bytes = 0;
      for (int r = 0; r < ranks; ++r) {
        slabs += d.rank_slabs[std::size_t(r)];
        bytes += d.rank_bytes_read[std::size_t(r)];
        EXPECT_LE(d.rank_slabs[std::size_t(r)], (d.slabs + ranks - 1) / ranks) << what;
      }
      EXPECT_EQ(slabs, d.slabs) << what;
      EXPECT_EQ(bytes, d.bytes_read) << what;
    }
  }
}

TEST(CtStreamDistributed, RanksReadTheirOwnSlicesAndTheOverlap) {
  // 2 ranks, 6 slabs of 16 over 96 slices of int16: rank 0 owns slices 0..47, rank 1 48..95.
  // Histogram pass: the owned slices. Mesh pass: rank 0 its slices and 3 above (48..50); rank 1
  // from 18 below its first slab (the recomputed block layer 40..47 and its 10 slices below).
  const std::string dir = test::tempDir("ct_stream_rank_bytes");
  const openvdb::Coord dims(40, 36, 96);
  writeStreamPhantom(dir + "/p.raw", phantom(dims));
  VolumeReadOptions ro;
  ro.raw.dims = dims;
  ro.background = 150;
  CtStreamOptions so;
  so.slab_slices = 16;
  MeshCollector collect;
  const auto res = runRanks(2, dir + "/p.raw", ro, so, collect);
  ASSERT_EQ(res[0].error, "");
  const std::uint64_t slice = 40 * 36 * 2;
  EXPECT_EQ(res[0].summary.rank_slabs, (std::vector<int>{3, 3}));
  EXPECT_EQ(res[0].summary.rank_bytes_read[0], (48 + 51) * slice);
  EXPECT_EQ(res[0].summary.rank_bytes_read[1], (48 + 48 + 18) * slice);
}

/// Throws a WriteError from the second part on.
class FailingSink : public MeshPartSink {
 public:
  void addPart(const Mesh&) override {
    if (++parts_ > 1) throw WriteError("disk full (test)");
  }

 private:
  int parts_ = 0;
};

TEST(CtStreamDistributed, AnErrorOnOneRankStopsEveryRank) {
  const std::string dir = test::tempDir("ct_stream_rank_errors");
  const openvdb::Coord dims(40, 36, 96);
  writeStreamPhantom(dir + "/p.raw", phantom(dims));
  VolumeReadOptions ro;
  ro.raw.dims = dims;
  ro.background = 150;
  CtStreamOptions so;
  so.slab_slices = 16;
  // Bad input on every rank: each throws it (rank 0's message unprefixed).
  VolumeReadOptions truncated = ro;
  truncated.raw.dims = openvdb::Coord(40, 36, 97);
  MeshCollector none;
  for (const RankResult& r : runRanks(3, dir + "/p.raw", truncated, so, none)) {
    EXPECT_EQ(r.error_type, "input");
    EXPECT_NE(r.error.find("truncated"), std::string::npos) << r.error;
  }
  // The sink of rank 0 fails while it writes rank 1's parts: every rank throws the write error.
  FailingSink failing;
  for (const RankResult& r : runRanks(2, dir + "/p.raw", ro, so, failing)) {
    EXPECT_EQ(r.error_type, "write");
    EXPECT_NE(r.error.find("disk full (test)"), std::string::npos) << r.error;
  }
  // Rank 2 of 3 cancelled (its Ctrl-C): every rank stops with Cancelled, none hangs.
  Progress quiet, cancelled;
  cancelled.requestCancel();
  MeshCollector sink;
  for (const RankResult& r : runRanks(3, dir + "/p.raw", ro, so, sink, {&quiet, &quiet, &cancelled}))
    EXPECT_EQ(r.error_type, "cancelled") << r.error;
  // An error on rank 1 only (its reader failing while it meshes) reaches the others with its
  // type and message, named with its rank.
  class Failing : public Progress {
   public:
    bool update(double) override { throw InputError("p.raw: slice unreadable (test)"); }
  } failing_reads;
  MeshCollector sink2;
  const auto res = runRanks(3, dir + "/p.raw", ro, so, sink2, {&quiet, &failing_reads, &quiet});
  EXPECT_EQ(res[0].error, "rank 1: p.raw: slice unreadable (test)");
  EXPECT_EQ(res[1].error, "p.raw: slice unreadable (test)");
  EXPECT_EQ(res[2].error, "rank 1: p.raw: slice unreadable (test)");
  for (const RankResult& r : res) EXPECT_EQ(r.error_type, "input");
}

/// The phantom as int16 with a scanner's padding (-2000) outside the circle inscribed in each
/// slice, as test_padding.cc's simulated scan has it.
void writePaddedPhantom(const std::string& path, const openvdb::Coord& dims) {
  writeStreamPhantom(path, phantom(dims));
  std::vector<std::int16_t> v(std::size_t(dims.x()) * dims.y() * dims.z());
  {
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(v.data()), std::streamsize(v.size() * 2));
  }
  const double cx = 0.5 * (dims.x() - 1), cy = 0.5 * (dims.y() - 1), r = 0.5 * std::min(dims.x(), dims.y());
  std::size_t n = 0;
  for (int k = 0; k < dims.z(); ++k)
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i, ++n)
        if (std::hypot(i - cx, j - cy) > r) v[n] = -2000;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * 2));
}

TEST(CtStream, PaddingIsFoundWhileStreamingAsInMemory) {
  const std::string dir = test::tempDir("ct_stream_padding");
  const openvdb::Coord dims(64, 60, 70);
  writePaddedPhantom(dir + "/pad.raw", dims);
  writeStreamPhantom(dir + "/plain.raw", phantom(dims));
  VolumeReadOptions ro;  // no background: the reader keeps every sample above -32768
  ro.raw.dims = dims;
  ro.raw.spacing = openvdb::Vec3d(0.5, 0.5, 0.8);
  for (const std::string file : {"pad.raw", "plain.raw"}) {
    // In memory, as vdbscan ct does it: detect, make the padding sparse, then mesh.
    const std::string path = dir + "/" + file;
    VolumeSummary vs;
    const auto grid = readVolume(path, ro, &vs);
    CtStreamOptions so;
    so.slab_slices = 16;
    so.surface.threshold.method = ThresholdMethod::Iso50;
    const PaddingReport pad = detectPadding(*grid, computeHistogram(*grid), so.surface.padding);
    if (pad.found) sparsifyPadding(*grid, pad.value);
    CtSurfaceOptions mem = so.surface;
    mem.detect_padding = false;
    CtSurfaceSummary ms;
    const Mesh ref = extractCtSurface(*grid, mem, &ms);
    ASSERT_GT(ref.faceCount(), 3000u) << file;
    EXPECT_EQ(pad.found, file == "pad.raw") << pad.message;
    for (int ranks : {1, 3}) {
      const std::string what = file + ", " + std::to_string(ranks) + " rank(s)";
      MeshCollector collect;
      const auto res = runRanks(ranks, path, ro, so, collect);
      ASSERT_EQ(res[0].error, "") << what;
      const CtStreamSummary& ss = res[0].summary;
      EXPECT_EQ(ss.padding.found, pad.found) << what << ": " << ss.padding.message;
      EXPECT_EQ(ss.padding.value, pad.value) << what;
      EXPECT_EQ(ss.padding.samples, pad.samples) << what;
      EXPECT_DOUBLE_EQ(ss.padding.fraction, pad.fraction) << what;
      EXPECT_EQ(ss.padding.next_value, pad.next_value) << what;
      EXPECT_DOUBLE_EQ(ss.padding.outside_fov, pad.outside_fov) << what;
      expectSameHistogram(ss.histogram, ms.histogram);
      EXPECT_EQ(ss.thresholds.threshold, ms.thresholds.threshold) << what;
      EXPECT_EQ(ss.volume.active_voxels, vs.active_voxels - pad.samples) << what;
      EXPECT_EQ(test::compareUpToOrder(collect.mesh, ref), "") << what;
    }
    if (pad.found) {
      // All of the padding lies outside the circle; ISO-50 between air (0) and material (1000).
      EXPECT_EQ(pad.value, -2000);
      EXPECT_DOUBLE_EQ(pad.outside_fov, 1.0);
      EXPECT_NEAR(ms.thresholds.threshold, 500, 60);
    }
  }
  // Samples that are not integers need the background given.
  StreamPhantomOptions p = phantom(dims);
  p.type = SampleType::Float32;
  writeStreamPhantom(dir + "/f.raw", p);
  VolumeReadOptions fo = ro;
  fo.raw.setType("float32le");
  CtStreamOptions so;
  so.slab_slices = 16;
  MeshCollector none;
  const std::string msg = test::inputErrorOf([&] { streamCtSurface(dir + "/f.raw", fo, so, none); });
  EXPECT_NE(msg.find("--background"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not integers"), std::string::npos) << msg;
}

}  // namespace
}  // namespace vdbscan

namespace vdbscan {
namespace {

TEST(CtStreamDistributed, DicomPaddingFoundOverRanksAsInMemory) {
  VDBSCAN_REQUIRE_DATA(dir, "ct/egsnrc-dicom-phantom");
  // No background: the phantom's -1500 outside the field of view is padding (docs/ct.md).
  VolumeReadOptions ro;
  const auto grid = readVolume(dir, ro);
  CtStreamOptions so;
  so.slab_slices = 8;
  so.surface.threshold.method = ThresholdMethod::Iso50;
  const PaddingReport pad = detectPadding(*grid, computeHistogram(*grid), so.surface.padding);
  ASSERT_TRUE(pad.found) << pad.message;
  EXPECT_EQ(pad.value, -1500);
  sparsifyPadding(*grid, pad.value);
  CtSurfaceOptions mem = so.surface;
  mem.detect_padding = false;
  CtSurfaceSummary ms;
  const Mesh ref = extractCtSurface(*grid, mem, &ms);
  MeshCollector collect;
  const auto res = runRanks(2, dir, ro, so, collect);
  ASSERT_EQ(res[0].error, "");
  const CtStreamSummary& ss = res[0].summary;
  EXPECT_EQ(ss.padding.value, pad.value);
  EXPECT_EQ(ss.padding.samples, pad.samples);
  EXPECT_DOUBLE_EQ(ss.padding.outside_fov, pad.outside_fov);
  expectSameHistogram(ss.histogram, ms.histogram);
  EXPECT_EQ(ss.thresholds.threshold, ms.thresholds.threshold);
  EXPECT_EQ(test::compareUpToOrder(collect.mesh, ref), "");
}

}  // namespace
}  // namespace vdbscan
