// Streamed CT meshing (ct/ct_stream.h) against the in-memory pipeline (readVolume +
// extractCtSurface) on the same files: same histogram, same thresholds, same mesh up to order.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "mesh/mesh_checks.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/ct/ct_stream.h"
#include "vdbscan/ct/ct_surface.h"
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

}  // namespace
}  // namespace vdbscan
