// The command-line contract under a bad-input sweep (issue #23): one test per row of the
// issue's table, each made to fail before its fix. Exit codes and the rest of the contract are
// in docs/cli.md. Peak memory is measured with wait4 (the child's own ru_maxrss), a hang by a
// generous timeout; neither is a speed test.
#include <gtest/gtest.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <signal.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/workspace.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

constexpr long kMaxRssKb = 1024 * 1024;  // the sweep's bound: 1 GB per case

/// The fixtures, made once per test program: in/ds_ok (a simulated turntable of the
/// sphere), o/ok_recon (reconstructed at resolution 64), in/ok_hull.ply (its mesh), and
/// in/ct/ok32.raw (a 32^3 uint8 sphere of radius 10 voxels).
struct Fixtures {
  std::string root, dataset, recon, workspace, hull_mesh, raw32;
};

const Fixtures& fixtures() {
  static const Fixtures f = [] {
    Fixtures x;
    x.root = tempDir("contract_fixtures");
    x.dataset = x.root + "/in/ds_ok";
    x.recon = x.root + "/o/ok_recon";
    x.workspace = x.recon + "/workspace.vdb";
    x.hull_mesh = x.root + "/in/ok_hull.ply";
    x.raw32 = x.root + "/in/ct/ok32.raw";
    auto sim =
        runCli("simulate turntable --scene sphere --views 8 --width 160 --height 120 --focal 200 --out " +
               shellQuote(x.dataset) + " --quiet");
    EXPECT_EQ(sim.status, 0) << sim.err;
    auto rec = runCli("reconstruct " + shellQuote(x.dataset) + " --resolution 64 --out " +
                      shellQuote(x.recon) + " --quiet");
    EXPECT_EQ(rec.status, 0) << rec.err;
    auto mesh = runCli("mesh " + shellQuote(x.workspace) + " --grid solid --out " + shellQuote(x.hull_mesh) +
                       " --quiet");
    EXPECT_EQ(mesh.status, 0) << mesh.err;
    fs::create_directories(x.root + "/in/ct");
    std::string raw(32 * 32 * 32, '\0');
    for (int k = 0; k < 32; ++k)
      for (int j = 0; j < 32; ++j)
        for (int i = 0; i < 32; ++i) {
          const double r =
              std::sqrt((i - 15.5) * (i - 15.5) + (j - 15.5) * (j - 15.5) + (k - 15.5) * (k - 15.5));
          raw[(k * 32 + j) * 32 + i] = char(r <= 10 ? 200 : 10);
        }
    std::ofstream(x.raw32, std::ios::binary) << raw;
    return x;
  }();
  return f;
}

/// Runs `args` in the background with a timeout and returns the result with its peak memory.
CliResult runMeasured(const std::string& args, long* peak_kb, double timeout_s = 120) {
  CliProcess p(args);
  CliResult r = p.wait(timeout_s);
  if (peak_kb) *peak_kb = p.peak_rss_kb;
  return r;
}

int lineCount(const std::string& s) { return int(std::count(s.begin(), s.end(), '\n')); }

// Row 1: a truncated .vdb was handed to OpenVDB unchecked (a string length read past the end
// allocated gigabytes of spaces and printed them).
TEST(CliContract, Row01TruncatedWorkspaceIsRefusedQuickly) {
  const Fixtures& f = fixtures();
  const std::string whole = fileBytes(f.workspace);
  ASSERT_GT(whole.size(), 1000u);
  const std::string dir = tempDir("row01");
  for (double fraction : {0.01, 0.2, 0.5, 0.9, 0.999}) {
    const std::size_t n = std::size_t(fraction * double(whole.size()));
    const std::string t = dir + "/t" + std::to_string(n) + ".vdb";
    std::ofstream(t, std::ios::binary) << whole.substr(0, n);
    for (const std::string& cmd :
         {"info " + shellQuote(t), "mesh " + shellQuote(t) + " --out " + shellQuote(dir + "/m.ply")}) {
      long kb = 0;
      const CliResult r = runMeasured(cmd, &kb);
      EXPECT_EQ(r.status, 2) << cmd << ": " << r.err;
      EXPECT_NE(r.err.find(t), std::string::npos) << r.err;
      EXPECT_EQ(lineCount(r.err), 1) << r.err.substr(0, 500);
      EXPECT_LT(kb, kMaxRssKb) << cmd;
    }
    EXPECT_FALSE(fs::exists(dir + "/m.ply"));
  }
}

// Row 2: bytes flipped inside a .vdb (every 97th from byte 200, and other strides) reached
// OpenVDB's unchecked counts: 4-19 GB.
TEST(CliContract, Row02CorruptedWorkspaceIsRefusedWithBoundedMemory) {
  const Fixtures& f = fixtures();
  const std::string whole = fileBytes(f.workspace);
  const std::string dir = tempDir("row02");
  for (int stride : {97, 131, 1009}) {
    std::string bad = whole;
    for (std::size_t i = 200; i < bad.size(); i += std::size_t(stride)) bad[i] = char(bad[i] ^ 0xff);
    const std::string t = dir + "/flipped" + std::to_string(stride) + ".vdb";
    std::ofstream(t, std::ios::binary) << bad;
    long kb = 0;
    const CliResult r = runMeasured("info " + shellQuote(t), &kb);
    // A flip may land where nothing is checked (a value, not a length): then the file reads,
    // and exit 0 is right. Either way: no crash, one line, bounded memory.
    EXPECT_TRUE(r.status == 2 || r.status == 0) << stride << ": " << r.status << " " << r.err;
    if (r.status == 2) {
      EXPECT_NE(r.err.find(t), std::string::npos) << r.err;
      EXPECT_EQ(lineCount(r.err), 1) << r.err.substr(0, 500);
    }
    EXPECT_LT(kb, kMaxRssKb) << stride;
  }
}

// Row 3: the Gaussian kernel grew with sigma (1e6: minutes on 32^3 samples) and Ctrl-C
// waited for a whole slice.
TEST(CliContract, Row03HugeGaussianSigmaEndsAndIsExact) {
  const Fixtures& f = fixtures();
  const std::string dir = tempDir("row03");
  long kb = 0;
  const CliResult r = runMeasured("ct " + shellQuote(f.raw32) +
                                      " --raw-dims 32,32,32 --raw-type uint8 --spacing 1,1,1 --background 5 "
                                      "--gaussian 1e6 --threshold 100 --out " +
                                      shellQuote(dir + "/o.ply"),
                                  &kb, 60);
  // Blurred that much, the volume is flat: no sample reaches 100 and there is no surface.
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.status, -2) << "timed out";
  EXPECT_LT(kb, kMaxRssKb);
  EXPECT_FALSE(fs::exists(dir + "/o.ply"));
}

// Row 4: inspect --samples 1e-9 refined the CAD for a minute and 3 GB before refusing.
TEST(CliContract, Row04SampleSpacingIsCheckedBeforeTheWork) {
  const Fixtures& f = fixtures();
  const std::string dir = tempDir("row04");
  long kb = 0;
  const CliResult r = runMeasured(
      "inspect " + shellQuote(f.hull_mesh) + " sphere --samples 1e-9 --out " + shellQuote(dir + "/o"), &kb,
      60);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("triangles"), std::string::npos) << r.err;
  EXPECT_LT(kb, 300 * 1024) << "the refusal must come before the refinement";
  EXPECT_FALSE(fs::exists(dir + "/o/report.json"));
}

// Row 5: simulate ct at a tiny spacing allocated 7.6 GB, then std::bad_alloc (exit 1).
TEST(CliContract, Row05PhantomVolumeIsCheckedAgainstTheMemoryBudget) {
  const std::string dir = tempDir("row05");
  long kb = 0;
  const CliResult r = runMeasured(
      "simulate ct --scene sphere --spacing 2e-5,2e-5,2e-5 --out " + shellQuote(dir + "/y.nrrd"), &kb);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("would need"), std::string::npos) << r.err;
  EXPECT_LT(kb, 300 * 1024);
  EXPECT_FALSE(fs::exists(dir + "/y.nrrd"));
}

// Row 6: Ctrl-C during a second simulate into the same folder destroyed the previous set.
TEST(CliContract, Row06InterruptKeepsThePreviousOutputSet) {
  const std::string dir = tempDir("row06");
  const std::string out = dir + "/sim2";
  const std::string common = "simulate turntable --scene sphere --width 160 --height 120 --focal 200 --out " +
                             shellQuote(out) + " --quiet";
  ASSERT_EQ(runCli(common + " --views 8").status, 0);
  std::map<std::string, std::string> before;
  for (const auto& e : fs::recursive_directory_iterator(out))
    if (e.is_regular_file()) before[e.path().string()] = fileBytes(e.path().string());
  ASSERT_EQ(before.size(), 19u);  // 8 views, 8 masks, cameras.json, ground_truth.ply, manifest
  CliProcess p(common + " --views 400");
  // Interrupt once the new set is being written (its first view exists as a temporary).
  ASSERT_TRUE(waitUntil(p, [&] { return !temporariesIn(out).empty(); }));
  p.signal(SIGINT);
  const CliResult r = p.wait();
  EXPECT_EQ(r.status, 130) << r.err;
  std::map<std::string, std::string> after;
  for (const auto& e : fs::recursive_directory_iterator(out))
    if (e.is_regular_file()) after[e.path().string()] = fileBytes(e.path().string());
  EXPECT_EQ(after.size(), before.size());
  EXPECT_TRUE(after == before) << "the previous data set changed";
  EXPECT_TRUE(temporariesIn(out).empty());
}

// Row 7: a failed output left the others written ("cannot write: Success", yet the mesh was
// written); every output path is checked before the work, and outputs are committed together.
TEST(CliContract, Row07OutputsAreCheckedFirstAndCommittedTogether) {
  const Fixtures& f = fixtures();
  const std::string dir = tempDir("row07");
  fs::create_directories(dir + "/isdir.ply");
  const std::string ct =
      "ct " + shellQuote(f.raw32) +
      " --raw-dims 32,32,32 --raw-type uint8 --spacing 1,1,1 --background 5 --threshold 100 ";
  CliResult r =
      runCli(ct + "--histogram " + shellQuote(dir + "/isdir.ply") + " --out " + shellQuote(dir + "/z05.ply"));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("isdir.ply"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("Success"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/z05.ply"));
  // A parent that is a file.
  std::ofstream(dir + "/file") << "x";
  r = runCli(ct + "--workspace " + shellQuote(dir + "/file/w.vdb") + " --out " +
             shellQuote(dir + "/z06.ply"));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/z06.ply"));
  // --json naming a folder: refused before the work, nothing written.
  r = runCli(ct + "--json " + shellQuote(dir + "/isdir.ply") + " --out " + shellQuote(dir + "/z07.ply"));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/z07.ply"));
  // A failure after some outputs are complete leaves none of them: reconstruct into a folder
  // whose report.json is a folder (found when committing).
  const std::string rec = dir + "/rec";
  fs::create_directories(rec + "/report.json");
  r = runCli("reconstruct " + shellQuote(f.dataset) + " --resolution 32 --out " + shellQuote(rec));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_FALSE(fs::exists(rec + "/mesh.ply"));
  EXPECT_FALSE(fs::exists(rec + "/workspace.vdb"));
  EXPECT_TRUE(temporariesIn(dir).empty());
}

/// A workspace `dir`/big.vdb with a level-set sphere `sdf` of `radius` voxels: meshed to an OBJ it
/// is a write long enough (radius 250: ~80 MB) for a signal to land while it runs.
std::string bigSphereWorkspace(const std::string& dir, float radius) {
  const std::string ws = dir + "/big.vdb";
  Workspace w(1.0);
  w.insert("sdf", openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(radius, openvdb::Vec3f(0.f), 1.f));
  w.save(ws);
  return ws;
}

// Row 8: SIGINT while the output was being written was ignored and the run exited 0.
TEST(CliContract, Row08InterruptDuringTheWriteAbortsIt) {
  const std::string dir = tempDir("row08");
  const std::string ws = bigSphereWorkspace(dir, 250.f);
  const std::string target = dir + "/o/t.obj";
  fs::create_directories(dir + "/o");
  std::ofstream(target) << "previous\n";
  CliProcess p("mesh " + shellQuote(ws) + " --grid sdf --out " + shellQuote(target));
  ASSERT_TRUE(waitUntil(p, [&] { return !temporariesIn(dir + "/o").empty(); }));
  // Stop it while it writes, so that the signal lands before the write can finish.
  p.signal(SIGSTOP);
  p.signal(SIGINT);
  p.signal(SIGCONT);
  const CliResult r = p.wait();
  EXPECT_EQ(r.status, 130) << r.err;
  EXPECT_EQ(fileBytes(target), "previous\n");
  EXPECT_TRUE(temporariesIn(dir + "/o").empty());
}

// Row 9: SIGTERM left the temporary file behind; SIGKILL's are cleaned at the next write.
TEST(CliContract, Row09TemporariesAreRemovedOnSigtermAndCleanedAfterSigkill) {
  // A write long enough to be caught while its temporary exists (the 64^3 hull's mesh was
  // written in milliseconds, and a run on a quiet machine could finish between two polls).
  const std::string dir = tempDir("row09");
  const std::string ws = bigSphereWorkspace(dir, 250.f);
  const std::string target = dir + "/o/t.obj";
  fs::create_directories(dir + "/o");
  const std::string cmd = "mesh " + shellQuote(ws) + " --grid sdf --out " + shellQuote(target);
  {
    CliProcess p(cmd);
    ASSERT_TRUE(waitUntil(p, [&] { return !temporariesIn(dir + "/o").empty(); }));
    p.signal(SIGSTOP);
    p.signal(SIGTERM);
    p.signal(SIGCONT);
    EXPECT_EQ(p.wait().status, 130);
    EXPECT_TRUE(temporariesIn(dir + "/o").empty());
    EXPECT_FALSE(fs::exists(target));
  }
  {
    CliProcess p(cmd);
    ASSERT_TRUE(waitUntil(p, [&] { return !temporariesIn(dir + "/o").empty(); }));
    p.signal(SIGKILL);
    p.wait();
    EXPECT_EQ(temporariesIn(dir + "/o").size(), 1u);  // a killed process cannot clean up
  }
  const CliResult r = runCli(cmd);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(temporariesIn(dir + "/o").empty()) << "the dead process's temporary stays";
}

// Row 10 (a box of 0.1 at 8192 voxels: edges of 1.2e-5): voxel edges below OpenVDB's minimum ended in
// "ArithmeticError: Non-zero scale values required", exit 1.
TEST(CliContract, Row10TooSmallVoxelsAreRefusedWithTheReason) {
  const Fixtures& f = fixtures();
  const std::string dir = tempDir("row10");
  for (const std::string& cmd :
       {"hull " + shellQuote(f.dataset) + " --resolution 8192 --box -0.05,-0.05,-0.05,0.05,0.05,0.05 --out " +
            shellQuote(dir + "/h.vdb"),
        "reconstruct " + shellQuote(f.dataset) + " --voxel-size 1e-6 --out " + shellQuote(dir + "/r")}) {
    const CliResult r = runCli(cmd);
    EXPECT_EQ(r.status, 2) << cmd << ": " << r.err;
    EXPECT_EQ(r.err.find("ArithmeticError"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("voxel"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(dir + "/h.vdb"));
  EXPECT_NE(runCli("hull --help").out.find("1.44e-5"), std::string::npos) << "--help states the range";
}

// Row 11: a library's exception reached the user unwrapped, exit 1, no file named.
TEST(CliContract, Row11DependencyExceptionsAreWrappedAndNameTheFile) {
  const Fixtures& f = fixtures();
  const std::string dir = tempDir("row11");
  const std::string ds = dir + "/ds";
  fs::copy(f.dataset, ds, fs::copy_options::recursive);
  std::string cams = fileBytes(ds + "/cameras.json");
  const auto at = cams.find("\"fx\"");
  ASSERT_NE(at, std::string::npos);
  const auto colon = cams.find(':', at), end = cams.find_first_of(",}", colon);
  cams.replace(colon + 1, end - colon - 1, " 1e999");
  std::ofstream(ds + "/cameras.json") << cams;
  const CliResult r =
      runCli("hull " + shellQuote(ds) + " --resolution 32 --out " + shellQuote(dir + "/h.vdb"));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("cameras.json"), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
}

// Row 12: a filter that is not a regular expression ran nothing and exited 0.
TEST(CliContract, Row12BadBenchFilterIsBadUsage) {
  const std::string dir = tempDir("row12");
  const CliResult r = runCli("bench --filter '(' --no-peers --out " + shellQuote(dir + "/x04"));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("--filter"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/x04"));
}

// Row 13: `info` on a FIFO blocked forever.
TEST(CliContract, Row13FifosAreRefusedEverywhere) {
  const Fixtures& f = fixtures();
  const std::string dir = tempDir("row13");
  const std::string fifo = dir + "/f.ply";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& cmd :
       {"info " + fifo, "mesh " + fifo + " --out " + dir + "/m.ply",
        "inspect " + fifo + " sphere --out " + dir + "/i",
        "ct " + fifo + " --raw-dims 4,4,4 --raw-type uint8 --spacing 1,1,1 --out " + dir + "/c.ply",
        "hull " + shellQuote(f.dataset) + " --cameras " + fifo + " --out " + dir + "/h.vdb",
        "mesh " + shellQuote(f.workspace) + " --grid solid --out " + fifo}) {
    const CliResult r = runMeasured(cmd, nullptr, 30);
    EXPECT_EQ(r.status, 2) << cmd << ": " << r.err;
    EXPECT_NE(r.err.find("FIFO"), std::string::npos) << cmd << ": " << r.err;
  }
}

// Row 14: lenient inputs gave empty meshes and absurd hulls without a word.
TEST(CliContract, Row14LenientInputsAreRefused) {
  const Fixtures& f = fixtures();
  const std::string dir = tempDir("row14");
  std::ofstream(dir + "/text.obj") << "this is a text file, not a mesh\nsecond line\n";
  CliResult r = runCli("info " + shellQuote(dir + "/text.obj"));
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.err.find("text.obj:1"), std::string::npos) << r.err;
  r = runCli("hull " + shellQuote(f.dataset) + " --resolution 32 --min-views 100000 --out " +
             shellQuote(dir + "/h.vdb"));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("--min-views"), std::string::npos) << r.err;
  r = runCli("hull " + shellQuote(f.dataset) +
             " --resolution 32 --box -1e30,-1e30,-1e30,1e30,1e30,1e30 --out " + shellQuote(dir + "/h.vdb"));
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("--box"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/h.vdb"));
}

// The smaller items: an unknown command names the commands that exist.
TEST(CliContract, UnknownCommandListsTheCommands) {
  const CliResult r = runCli("no-such-command");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("unknown command 'no-such-command'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("reconstruct"), std::string::npos) << r.err;
  const CliResult none = runCli("");
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.err.find("reconstruct"), std::string::npos) << none.err;
  // Number checks say what they want, not DBL_MAX in 309 digits.
  const CliResult threads = runCli("info x.ply --threads -1");
  EXPECT_EQ(threads.status, 2);
  EXPECT_LT(threads.err.size(), 200u) << threads.err;
  EXPECT_NE(threads.err.find(">= 0"), std::string::npos) << threads.err;
}

}  // namespace
}  // namespace vdbscan::test
