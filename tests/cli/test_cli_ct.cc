// The CT pipeline through the command line: simulate ct -> ct (both meshers, filters, the
// histogram plot), checked against the phantom's known volume; and the errors met first.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "cli/cli_runner.h"
#include "mesh/mesh_checks.h"
#include "support/test_support.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/ct_phantom.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

TEST(CliCt, SimulateThenMeshWithBothMeshers) {
  const std::string dir = tempDir("cli_ct");
  const std::string vol = dir + "/part.nrrd";
  // The test part in millimetres on 0.41 mm pixels (twice the paper's, for speed), 1.5 mm
  // slices every 1 mm, 0.3 mm blur, int16 samples.
  auto sim = runCli(
      "simulate ct --scene test-part --scale 1000 --spacing 0.41,0.41,1 --blur 0.3 --noise 5 "
      "--air -1000 --material 2000 --type int16 --out " +
      shellQuote(vol) + " --json " + shellQuote(dir + "/sim.json"));
  ASSERT_EQ(sim.status, 0) << sim.err;
  const auto sj = readJson(dir + "/sim.json");
  const double reference = sj["summary"]["part_volume"];
  EXPECT_NEAR(reference, 10.0 * 40.0 * 90.0, 1e-6);  // mm^3
  EXPECT_NEAR(double(sj["summary"]["coverage_volume"]) / reference, 1.0, 1e-3);
  for (const std::string mesher : {"dmc", "mc"}) {
    const std::string json = dir + "/ct_" + mesher + ".json", svg = dir + "/hist_" + mesher + ".svg";
    auto ct = runCli("ct " + shellQuote(vol) +
                     " --background -1030 --threshold vpm --reference-volume 36000 "
                     "--median 1 --mesher " +
                     mesher + " --out " + shellQuote(dir + "/part_" + mesher + ".ply") + " --histogram " +
                     shellQuote(svg) + " --json " + shellQuote(json));
    ASSERT_EQ(ct.status, 0) << ct.err;
    const auto r = readJson(json);
    EXPECT_EQ(r["parameters"]["mesher"], mesher);
    EXPECT_EQ(r["summary"]["mesh"]["closed"], true);
    EXPECT_EQ(r["summary"]["mesh"]["manifold"], true);
    EXPECT_EQ(r["summary"]["mesh"]["genus"], 0);
    // The refined vpm: the mesh encloses the reference volume (tolerance 1e-5).
    EXPECT_NEAR(double(r["summary"]["mesh"]["enclosed_volume"]) / 36000.0, 1.0, 1e-4);
    // The spacing came through the NRRD header.
    EXPECT_NEAR(double(r["summary"]["volume"]["spacing"][0]), 0.41, 1e-12);
    std::ifstream in(svg);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(text.find("<svg"), std::string::npos);
    EXPECT_NE(text.find("vpm"), std::string::npos);
  }
}

TEST(CliCt, BadInputIsExitTwo) {
  const std::string dir = tempDir("cli_ct_bad");
  EXPECT_EQ(runCli("simulate ct --scene test-part").status, 2);
  EXPECT_EQ(runCli("simulate ct --scene test-part --blur -1 --out " + shellQuote(dir + "/x.nrrd")).status, 2);
  EXPECT_FALSE(fs::exists(dir + "/x.nrrd"));
  auto r = runCli("ct " + shellQuote(dir + "/missing.nrrd") + " --out " + shellQuote(dir + "/m.ply"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("missing.nrrd"), std::string::npos);
  // Each invalid flag on its own, against a volume that reads: exit 2 naming the option, no mesh.
  const std::string vol = dir + "/ok.nrrd";
  ASSERT_EQ(runCli("simulate ct --scene sphere --spacing 0.01,0.01,0.01 --out " + shellQuote(vol)).status, 0);
  ASSERT_EQ(runCli("ct " + shellQuote(vol) + " --out " + shellQuote(dir + "/ok.ply")).status, 0);
  for (const auto& [flags, named] :
       std::vector<std::pair<std::string, std::string>>{{"--median 17", "median"},
                                                        {"--diffusion 1 --kappa -1", "kappa"},
                                                        {"--gaussian -2", "gaussian"},
                                                        {"--threshold nonsense", "threshold"},
                                                        {"--mesher nonsense", "mesher"}}) {
    r = runCli("ct " + shellQuote(vol) + " " + flags + " --out " + shellQuote(dir + "/m.ply"));
    EXPECT_EQ(r.status, 2) << flags << ": " << r.err;
    EXPECT_NE(r.err.find(named), std::string::npos) << flags << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir + "/m.ply")) << flags;
  }
}

// docs/mesher.md's worked example on CThead: `ct --workspace` stacks the slices into a density
// workspace (spacing 1:1:2), then `mesh --iso 1590 --sharp` gives the counts the page prints.
// They are exact integers of a deterministic mesher, so they are compared exactly.
TEST(CliCt, MesherDocExampleOnCThead) {
  VDBSCAN_REQUIRE_DATA(cthead, "ct/CThead");
  const std::string dir = tempDir("cli_ct_mesher_doc");
  auto ct =
      runCli("ct " + shellQuote(cthead) +
             " --raw-dims 256,256,113 --raw-type int16be --spacing 1,1,2 --threshold 1590 --out " +
             shellQuote(dir + "/ct.ply") + " --workspace " + shellQuote(dir + "/cthead.vdb") + " --quiet");
  ASSERT_EQ(ct.status, 0) << ct.err;
  auto mesh =
      runCli("mesh " + shellQuote(dir + "/cthead.vdb") + " --iso 1590 --sharp --out " +
             shellQuote(dir + "/bone.ply") + " --json " + shellQuote(dir + "/mesh.json") + " --quiet");
  ASSERT_EQ(mesh.status, 0) << mesh.err;
  const auto s = readJson(dir + "/mesh.json")["summary"];
  EXPECT_EQ(s["vertices"], 259967);
  EXPECT_EQ(s["quads"], 260074);
  EXPECT_EQ(s["triangles"], 490);
  EXPECT_EQ(s["genus"], 554);
  EXPECT_EQ(s["components"], 378);
  EXPECT_EQ(s["euler_characteristic"], -352);
  EXPECT_TRUE(s["closed"].get<bool>());
  EXPECT_TRUE(s["manifold"].get<bool>());
  EXPECT_EQ(readJson(dir + "/mesh.json")["parameters"]["inside"], "above");  // --inside auto
}

}  // namespace
}  // namespace vdbscan::test

// ---------------------------------------------------------------------------------------
// Streaming (docs/scaling.md): `vdbscan ct --slab N` writes the mesh slab by slab.

namespace vdbscan::test {
namespace {

std::string phantomFlags(const openvdb::Coord& d) {
  return " --raw-dims " + std::to_string(d.x()) + "," + std::to_string(d.y()) + "," + std::to_string(d.z()) +
         " --raw-type int16le --spacing 0.5,0.5,0.8 --background 150";
}

TEST(CliCtStream, SlabMeshEqualsTheInMemoryMesh) {
  const std::string dir = tempDir("cli_ct_stream");
  StreamPhantomOptions p;
  p.dims = openvdb::Coord(64, 56, 150);
  p.noise = 40;
  writeStreamPhantom(dir + "/p.raw", p);
  const std::string vol = shellQuote(dir + "/p.raw") + phantomFlags(p.dims) + " --threshold iso50";
  auto mem = runCli("ct " + vol + " --out " + shellQuote(dir + "/mem.ply") + " --json " +
                    shellQuote(dir + "/mem.json"));
  ASSERT_EQ(mem.status, 0) << mem.err;
  auto str = runCli("ct " + vol + " --slab 16 --out " + shellQuote(dir + "/str.ply") + " --histogram " +
                    shellQuote(dir + "/h.csv") + " --json " + shellQuote(dir + "/str.json"));
  ASSERT_EQ(str.status, 0) << str.err;
  const auto m = readJson(dir + "/mem.json"), s = readJson(dir + "/str.json");
  EXPECT_EQ(s["summary"]["stream"]["slabs"], 10);
  EXPECT_EQ(s["parameters"]["slab"], 16);
  EXPECT_EQ(s["summary"]["threshold"], m["summary"]["threshold"]);
  EXPECT_EQ(s["summary"]["histogram"]["samples"], m["summary"]["histogram"]["samples"]);
  EXPECT_EQ(s["summary"]["volume"]["active_voxels"], m["summary"]["volume"]["active_voxels"]);
  EXPECT_EQ(s["summary"]["mesh"]["quads"], m["summary"]["mesh"]["quads"]);
  EXPECT_TRUE(fs::exists(dir + "/h.csv"));
  const Mesh a = readMesh(dir + "/str.ply"), b = readMesh(dir + "/mem.ply");
  ASSERT_GT(b.faceCount(), 5000u);
  EXPECT_EQ(compareUpToOrder(a, b), "");
  EXPECT_TRUE(checkTopology(a).ok());
  EXPECT_TRUE(temporariesIn(dir).empty());
  // A budget below the volume's float size (2.1 MB) streams on its own, slabs sized from it:
  // a third of 2 MB less the overlap window (2 x 13 slices of 14 KB) is 23 slices of 17.5 KB
  // (a slice and a quarter), 16 as a multiple of 8.
  auto small = runCli("ct " + vol + " --max-memory 2M --out " + shellQuote(dir + "/auto.ply") + " --json " +
                      shellQuote(dir + "/auto.json"));
  ASSERT_EQ(small.status, 0) << small.err;
  const auto j = readJson(dir + "/auto.json");
  EXPECT_EQ(j["summary"]["stream"]["slab_slices"], 16);
  EXPECT_EQ(compareUpToOrder(readMesh(dir + "/auto.ply"), b), "");
}

TEST(CliCtStream, UnsupportedCombinationsAreExitTwo) {
  const std::string dir = tempDir("cli_ct_stream_bad");
  StreamPhantomOptions p;
  p.dims = openvdb::Coord(16, 16, 16);
  writeStreamPhantom(dir + "/p.raw", p);
  const std::string vol = shellQuote(dir + "/p.raw") + phantomFlags(p.dims) + " --out ";
  struct Case {
    std::string flags, message;
  };
  // Padding detection while streaming needs integer samples: float ones need --background.
  StreamPhantomOptions f = p;
  f.type = SampleType::Float32;
  writeStreamPhantom(dir + "/f.raw", f);
  const std::string raw_no_bg = shellQuote(dir + "/f.raw") +
                                " --raw-dims 16,16,16 --raw-type float32le --slab 8 --out " +
                                shellQuote(dir + "/x.ply");
  EXPECT_NE(runCli("ct " + raw_no_bg).err.find("--background"), std::string::npos);
  const std::string ply = shellQuote(dir + "/x.ply");
  for (const Case& c :
       {Case{shellQuote(dir + "/x.obj") + " --slab 8", ".ply"}, Case{ply + " --slab 8 --median 1", "filters"},
        Case{ply + " --stream --mesher mc", "dual marching cubes"},
        Case{ply + " --slab 8 --workspace " + shellQuote(dir + "/w.vdb"), "--workspace"},
        Case{ply + " --slab 8 --threshold vpm --reference-volume 10", "volume-preserving"},
        Case{ply + " --slab 12", "multiple of 8"}}) {
    auto r = runCli("ct " + vol + c.flags);
    EXPECT_EQ(r.status, 2) << c.flags;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.flags << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(dir + "/x.ply"));
  EXPECT_FALSE(fs::exists(dir + "/x.obj"));
}

// ---------------------------------------------------------------------------------------
// Over MPI (docs/scaling.md, "Many machines"): `mpirun -np N vdbscan ct` when the command is
// built with MPI (VDBSCAN_MPI); skipped with a message otherwise or where mpirun cannot start.

/// Runs `mpirun -np N vdbscan ARGS` (as root too, more ranks than cores allowed).
CliResult runMpi(int ranks, const std::string& args) {
#ifdef VDBSCAN_MPIEXEC
  const std::string dir = tempDir("cli_mpi_run");
  const std::string out = dir + "/stdout", err = dir + "/stderr";
  const std::string cmd = shellQuote(VDBSCAN_MPIEXEC) + " --allow-run-as-root --oversubscribe -np " +
                          std::to_string(ranks) + " " + shellQuote(VDBSCAN_CLI_PATH) + " " + args +
                          " </dev/null >" + shellQuote(out) + " 2>" + shellQuote(err);
  const int raw = std::system(cmd.c_str());
  CliResult r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = fileBytes(out);
  r.err = fileBytes(err);
  return r;
#else
  (void)ranks, (void)args;
  return {};
#endif
}

/// Why the MPI tests cannot run here, "" when they can.
std::string mpiUnavailable() {
#ifdef VDBSCAN_MPIEXEC
  static const std::string why = [] {
    const std::string dir = tempDir("cli_mpi_probe");
    const std::string cmd = shellQuote(VDBSCAN_MPIEXEC) +
                            " --allow-run-as-root --oversubscribe -np 2 true >" + shellQuote(dir + "/log") +
                            " 2>&1";
    const int raw = std::system(cmd.c_str());
    if (WIFEXITED(raw) && WEXITSTATUS(raw) == 0) return std::string();
    return std::string(VDBSCAN_MPIEXEC) + " cannot start 2 ranks here: " + fileBytes(dir + "/log");
  }();
  return why;
#else
  return "vdbscan was built without MPI (VDBSCAN_MPI off: Debian's libopenmpi-dev and openmpi-bin not found)";
#endif
}

std::size_t occurrences(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(CliCtMpi, OneTwoAndThreeRanksGiveTheSingleProcessMesh) {
  if (const std::string why = mpiUnavailable(); !why.empty()) GTEST_SKIP() << why;
  const std::string dir = tempDir("cli_ct_mpi");
  StreamPhantomOptions p;
  p.dims = openvdb::Coord(64, 56, 150);
  p.noise = 40;
  writeStreamPhantom(dir + "/p.raw", p);
  const std::string vol = shellQuote(dir + "/p.raw") + phantomFlags(p.dims) + " --threshold iso50";
  auto mem = runCli("ct " + vol + " --out " + shellQuote(dir + "/mem.ply") + " --json " +
                    shellQuote(dir + "/mem.json"));
  ASSERT_EQ(mem.status, 0) << mem.err;
  const Mesh ref = readMesh(dir + "/mem.ply");
  ASSERT_GT(ref.faceCount(), 5000u);
  const auto m = readJson(dir + "/mem.json");
  for (int ranks : {1, 2, 3}) {
    const std::string tag = "np" + std::to_string(ranks);
    auto r = runMpi(ranks, "ct " + vol + " --out " + shellQuote(dir + "/" + tag + ".ply") + " --json " +
                               shellQuote(dir + "/" + tag + ".json"));
    ASSERT_EQ(r.status, 0) << tag << ": " << r.err;
    // One summary, from rank 0.
    EXPECT_EQ(
        occurrences(r.out, "vertices (written slab by slab, " + std::to_string(ranks) + " MPI rank(s))"), 1u)
        << r.out;
    const Mesh a = readMesh(dir + "/" + tag + ".ply");
    EXPECT_EQ(compareUpToOrder(a, ref), "") << tag;  // bit-identical vertices, the same faces
    const auto topo = checkTopology(a);
    EXPECT_TRUE(topo.ok()) << tag << ": " << topo.problem;
    const auto j = readJson(dir + "/" + tag + ".json");
    EXPECT_EQ(j["summary"]["threshold"], m["summary"]["threshold"]) << tag;
    EXPECT_EQ(j["summary"]["histogram"]["samples"], m["summary"]["histogram"]["samples"]) << tag;
    EXPECT_EQ(j["parameters"]["ranks"], ranks) << tag;
    // Slabs sized so that every rank gets one: 150 slices over 2 ranks are 2 slabs of 80.
    if (ranks == 2) {
      EXPECT_EQ(j["summary"]["stream"]["slab_slices"], 80);
    }
  }
  // With the same slabs the file is the single-process streamed file, byte for byte.
  auto one = runCli("ct " + vol + " --slab 16 --out " + shellQuote(dir + "/s16.ply"));
  ASSERT_EQ(one.status, 0) << one.err;
  auto two = runMpi(2, "ct " + vol + " --slab 16 --out " + shellQuote(dir + "/m16.ply"));
  ASSERT_EQ(two.status, 0) << two.err;
  EXPECT_TRUE(fileBytes(dir + "/s16.ply") == fileBytes(dir + "/m16.ply"));
  EXPECT_TRUE(temporariesIn(dir).empty());
}

TEST(CliCtMpi, BadInputIsExitTwoWithOneMessageAndNoOutput) {
  if (const std::string why = mpiUnavailable(); !why.empty()) GTEST_SKIP() << why;
  const std::string dir = tempDir("cli_ct_mpi_bad");
  StreamPhantomOptions p;
  p.dims = openvdb::Coord(32, 32, 40);
  writeStreamPhantom(dir + "/p.raw", p);
  const std::string out = " --out " + shellQuote(dir + "/x.ply") + " --json " + shellQuote(dir + "/x.json");
  // A truncated file (found by every rank), a threshold below the background (from the summed
  // histogram), float samples without --background (no padding detection for them).
  struct Case {
    std::string flags, message;
  };
  StreamPhantomOptions f = p;
  f.type = SampleType::Float32;
  writeStreamPhantom(dir + "/f.raw", f);
  for (const Case& c : {Case{"p.raw --raw-dims 32,32,41 --raw-type int16le --background 150", "truncated"},
                        Case{"p.raw --raw-dims 32,32,40 --raw-type int16le --background 150 --threshold 100",
                             "at or below the background"},
                        Case{"f.raw --raw-dims 32,32,40 --raw-type float32le", "give --background"}}) {
    auto r = runMpi(2, "ct " + shellQuote(dir + "/") + c.flags + out);
    EXPECT_EQ(r.status, 2) << c.flags << ": " << r.err;
    EXPECT_EQ(occurrences(r.err, "vdbscan ct: error: "), 1u) << c.flags << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.flags << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir + "/x.ply")) << c.flags;
    // The --json report of the failed run is rank 0's and says why.
    if (fs::exists(dir + "/x.json")) {
      EXPECT_EQ(readJson(dir + "/x.json")["exit_status"], 2) << c.flags;
    }
  }
  EXPECT_TRUE(temporariesIn(dir).empty());
}

// The acceptance runs of issue #22 (minutes, tens of GB of disk): only with
// VDBSCAN_BIG_TESTS=1. Their measured numbers are in docs/scaling.md.
bool bigTests() {
  const char* e = std::getenv("VDBSCAN_BIG_TESTS");
  return e && std::string(e) == "1";
}

std::string bigDir(const std::string& tag) {
  const char* t = std::getenv("VDBSCAN_BIG_DIR");
  return t ? std::string(t) + "/" + tag : tempDir(tag);
}

TEST(CliCtStreamBig, Phantom768StreamedEqualsInMemory) {
  if (!bigTests()) GTEST_SKIP() << "set VDBSCAN_BIG_TESTS=1 for the 768^3 acceptance run (docs/scaling.md)";
  const std::string dir = bigDir("ct768");
  fs::create_directories(dir);
  StreamPhantomOptions p;
  p.dims = openvdb::Coord(768, 768, 768);
  writeStreamPhantom(dir + "/p.raw", p);
  const std::string vol = shellQuote(dir + "/p.raw") + phantomFlags(p.dims) + " --threshold 500";
  CliProcess mem("ct " + vol + " --out " + shellQuote(dir + "/mem.ply") + " --json " +
                 shellQuote(dir + "/mem.json"));
  const CliResult rm = mem.wait(3600);
  ASSERT_EQ(rm.status, 0) << rm.err;
  CliProcess str("ct " + vol + " --slab 64 --out " + shellQuote(dir + "/str.ply") + " --json " +
                 shellQuote(dir + "/str.json"));
  const CliResult rs = str.wait(3600);
  ASSERT_EQ(rs.status, 0) << rs.err;
  const auto m = readJson(dir + "/mem.json"), s = readJson(dir + "/str.json");
  std::cout << "768^3 in memory: " << double(m["timings_s"]["total"]) << " s, peak " << mem.peak_rss_kb / 1024
            << " MB; streamed (64 slices): " << double(s["timings_s"]["total"]) << " s, peak "
            << str.peak_rss_kb / 1024 << " MB" << std::endl;
  const Mesh a = readMesh(dir + "/str.ply"), b = readMesh(dir + "/mem.ply");
  EXPECT_EQ(compareUpToOrder(a, b), "");
  EXPECT_LT(str.peak_rss_kb, mem.peak_rss_kb);
  fs::remove_all(dir);
}

TEST(CliCtStreamBig, Phantom1536StreamsWithin2GB) {
  if (!bigTests()) GTEST_SKIP() << "set VDBSCAN_BIG_TESTS=1 for the 1536^3 acceptance run (docs/scaling.md)";
  const std::string dir = bigDir("ct1536");
  fs::create_directories(dir);
  StreamPhantomOptions p;
  p.dims = openvdb::Coord(1536, 1536, 1536);
  writeStreamPhantom(dir + "/p.raw", p);  // 7.2 GB
  CliProcess str("ct " + shellQuote(dir + "/p.raw") + phantomFlags(p.dims) +
                 " --threshold 500 --max-memory 2G --stream --out " + shellQuote(dir + "/str.ply") +
                 " --json " + shellQuote(dir + "/str.json"));
  const CliResult rs = str.wait(7200);
  ASSERT_EQ(rs.status, 0) << rs.err;
  const auto s = readJson(dir + "/str.json");
  std::cout << "1536^3 streamed with --max-memory 2G: " << double(s["timings_s"]["total"]) << " s, peak "
            << str.peak_rss_kb / 1024 << " MB, " << s["summary"]["stream"].dump() << ", "
            << s["summary"]["mesh"].dump() << std::endl;
  EXPECT_LT(str.peak_rss_kb * 1024.0, 2.0 * 1024 * 1024 * 1024);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vdbscan::test
