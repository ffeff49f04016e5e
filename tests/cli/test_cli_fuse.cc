// The range pipeline through the command line: simulate range (3DMatch layout, stripe and
// line scans) -> fuse, the outputs and their tags; appending to a workspace; malformed scans
// exit 2 naming the file.
#include <gtest/gtest.h>
#include <openvdb/tools/Statistics.h>

#include <filesystem>
#include <fstream>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/range_io.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

TEST(CliFuse, SimulateRangeThenFuseWritesTaggedOutputs) {
  const std::string dir = tempDir("cli_fuse");
  auto sim = runCli("simulate range --scene city --views 6 --out " + shellQuote(dir + "/scans"));
  ASSERT_EQ(sim.status, 0) << sim.err;
  EXPECT_TRUE(fs::exists(dir + "/scans/camera-intrinsics.txt"));
  EXPECT_TRUE(fs::exists(dir + "/scans/seq-01/frame-000005.depth.png"));
  EXPECT_TRUE(fs::exists(dir + "/scans/seq-01/frame-000005.pose.txt"));
  EXPECT_TRUE(fs::exists(dir + "/scans/ground_truth.ply"));
  auto fuse =
      runCli("fuse " + shellQuote(dir + "/scans") + " --resolution 64 --out " + shellQuote(dir + "/out"));
  ASSERT_EQ(fuse.status, 0) << fuse.err;
  for (const char* f : {"mesh.ply", "workspace.vdb", "preview.png", "report.json"})
    EXPECT_TRUE(fs::exists(dir + "/out/" + f)) << f;
  const auto report = readJson(dir + "/out/report.json");
  EXPECT_EQ(report["command"], "fuse");
  // view.html: the tagged surface and the 6 scans' frusta (docs/viewer.md).
  EXPECT_TRUE(fs::exists(dir + "/out/view.html"));
  EXPECT_EQ(report["summary"]["view"]["input_kind"], "fuse");
  EXPECT_GT(int(report["summary"]["view"]["triangles"]), 0);
  ASSERT_EQ(report["summary"]["scans"].size(), 6u);
  double previous = 0;
  for (const auto& s : report["summary"]["scans"]) {
    EXPECT_GE(double(s["imaged_area"]), previous);  // grows as scans are added
    EXPECT_GT(double(s["occlusion_area"]), 0.0);
    previous = s["imaged_area"];
  }
  EXPECT_GT(int(report["summary"]["scans"][0]["voxels_carved"]), 0);
  // The face property carries the tags.
  std::ifstream ply(dir + "/out/mesh.ply", std::ios::binary);
  std::string header;
  for (std::string line; std::getline(ply, line) && line != "end_header";) header += line + "\n";
  EXPECT_NE(header.find("property int label"), std::string::npos) << header;
  const Workspace ws = Workspace::load(dir + "/out/workspace.vdb");
  EXPECT_TRUE(ws.has("solid"));
  EXPECT_TRUE(ws.has("labels"));

  // The same scans added to that workspace carve nothing more.
  auto again = runCli("fuse " + shellQuote(dir + "/scans") + " --workspace " +
                      shellQuote(dir + "/out/workspace.vdb") + " --out " + shellQuote(dir + "/again"));
  ASSERT_EQ(again.status, 0) << again.err;
  for (const auto& s : readJson(dir + "/again/report.json")["summary"]["scans"])
    EXPECT_EQ(int(s["voxels_carved"]), 0);
}

TEST(CliFuse, TsdfGridsAreWrittenAndCarriedOnWhenAppending) {
  const std::string dir = tempDir("cli_fuse_tsdf");
  ASSERT_EQ(runCli("simulate range --scene sphere --views 3 --out " + shellQuote(dir + "/scans")).status, 0);
  auto fuse = runCli("fuse " + shellQuote(dir + "/scans") + " --resolution 48 --tsdf --out " +
                     shellQuote(dir + "/out"));
  ASSERT_EQ(fuse.status, 0) << fuse.err;
  EXPECT_EQ(readJson(dir + "/out/report.json")["parameters"]["tsdf"], true);
  const Workspace ws = Workspace::load(dir + "/out/workspace.vdb");
  ASSERT_TRUE(ws.has("tsdf") && ws.has("tsdf_weight"));
  const float w1 = openvdb::tools::minMax(ws.get<openvdb::FloatGrid>("tsdf_weight")->tree()).max();
  EXPECT_GE(w1, 1.0f);
  // Appending integrates into the saved TSDF: the same three scans again double the weights.
  auto again = runCli("fuse " + shellQuote(dir + "/scans") + " --tsdf --workspace " +
                      shellQuote(dir + "/out/workspace.vdb") + " --out " + shellQuote(dir + "/again"));
  ASSERT_EQ(again.status, 0) << again.err;
  const Workspace ws2 = Workspace::load(dir + "/again/workspace.vdb");
  ASSERT_TRUE(ws2.has("tsdf_weight"));
  EXPECT_EQ(openvdb::tools::minMax(ws2.get<openvdb::FloatGrid>("tsdf_weight")->tree()).max(), 2 * w1);
  auto bad = runCli("fuse " + shellQuote(dir + "/scans") + " --tsdf --tsdf-truncation 0.5 --out " +
                    shellQuote(dir + "/bad"));
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("tsdf_truncation"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir + "/bad"));
}

TEST(CliFuse, MalformedScansExitTwoNamingTheFileAndWriteNothing) {
  const std::string dir = tempDir("cli_fuse_bad");
  ASSERT_EQ(runCli("simulate range --scene sphere --views 2 --width 64 --height 48 --focal 60 --out " +
                   shellQuote(dir + "/scans"))
                .status,
            0);
  const std::string pose = dir + "/scans/seq-01/frame-000001.pose.txt";
  writeTextAtomically(pose, "1 0 0 0\n0 1 0 0\n0 0 -1 0\n0 0 0 1\n");  // a mirror, not a rotation
  auto r = runCli("fuse " + shellQuote(dir + "/scans") + " --out " + shellQuote(dir + "/out"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("frame-000001.pose.txt"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/out"));
  fs::remove(pose);
  r = runCli("fuse " + shellQuote(dir + "/scans") + " --out " + shellQuote(dir + "/out"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("frame-000001.pose.txt: missing pose file"), std::string::npos) << r.err;
  EXPECT_EQ(runCli("fuse " + shellQuote(dir) + " --out " + shellQuote(dir + "/out")).status, 2);
  EXPECT_EQ(
      runCli("fuse " + shellQuote(dir + "/scans") + " --no-return free --out " + shellQuote(dir + "/out"))
          .status,
      2);  // free needs --max-range
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

TEST(CliFuse, PlyCloudsWithPosesFuseAndMalformedCloudsExitTwoNamingTheFile) {
  const std::string dir = tempDir("cli_fuse_ply");
  auto sim =
      runCli("simulate range --scene sphere --views 3 --width 64 --height 48 --focal 60 --format ply --out " +
             shellQuote(dir + "/scans"));
  ASSERT_EQ(sim.status, 0) << sim.err;
  EXPECT_TRUE(fs::exists(dir + "/scans/cloud-000002.ply"));
  EXPECT_TRUE(fs::exists(dir + "/scans/cloud-000002.pose.txt"));
  EXPECT_TRUE(fs::exists(dir + "/scans/ground_truth.ply"));
  auto fuse =
      runCli("fuse " + shellQuote(dir + "/scans") + " --resolution 32 --out " + shellQuote(dir + "/out"));
  ASSERT_EQ(fuse.status, 0) << fuse.err;
  const auto report = readJson(dir + "/out/report.json");
  EXPECT_EQ(report["parameters"]["layout"], "ply");
  ASSERT_EQ(report["summary"]["scans"].size(), 3u);
  EXPECT_GT(double(report["summary"]["imaged_area"]), 0.0);
  // Point clouds have no "no return": --no-return free is refused.
  auto r = runCli("fuse " + shellQuote(dir + "/scans") + " --no-return free --max-range 10 --out " +
                  shellQuote(dir + "/free"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--no-return free"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/free"));
  // A NaN coordinate, then a missing pose.
  writeTextAtomically(dir + "/scans/cloud-000001.ply",
                      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                      "property float z\nend_header\nnan 0 1\n");
  r = runCli("fuse " + shellQuote(dir + "/scans") + " --out " + shellQuote(dir + "/bad"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("cloud-000001.ply"), std::string::npos) << r.err;
  fs::remove(dir + "/scans/cloud-000000.pose.txt");
  r = runCli("fuse " + shellQuote(dir + "/scans") + " --out " + shellQuote(dir + "/bad"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("cloud-000000.pose.txt: missing pose file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/bad"));
}

/// Stripe and line scans: simulate writes their layout, fuse reads it; a malformed scan (wrong
/// size, NaN or negative range, a pose that is not a rotation, a missing pose) exits 2 naming
/// the file and writes nothing.
class CliFuseFan : public ::testing::TestWithParam<std::string> {};

TEST_P(CliFuseFan, SimulateFuseAndMalformedScansExitTwoNamingTheFile) {
  const std::string sensor = GetParam();
  const std::string dir = tempDir("cli_fuse_" + sensor);
  const std::string scans = dir + "/scans";
  auto sim = runCli("simulate range --scene sphere --sensor " + sensor +
                    " --views 3 --width 64 --height 48 --focal 60 --profiles 180 --out " + shellQuote(scans));
  ASSERT_EQ(sim.status, 0) << sim.err;
  EXPECT_NE(sim.out.find("in the " + sensor + " layout"), std::string::npos) << sim.out;
  const std::string scanner = scans + "/" + sensor + "-scanner.txt";
  const std::string range = scans + "/" + sensor + "-000001.range.pfm";
  const std::string pose =
      scans + "/" + sensor + (sensor == "stripe" ? "-000001.pose.txt" : "-000001.poses.txt");
  for (const std::string& f : {scanner, range, pose, scans + "/ground_truth.ply"})
    EXPECT_TRUE(fs::exists(f)) << f;
  EXPECT_FALSE(fs::exists(scans + "/camera-intrinsics.txt"));
  auto fuse = runCli("fuse " + shellQuote(scans) + " --resolution 32 --no-return free --max-range 10 --out " +
                     shellQuote(dir + "/out"));
  ASSERT_EQ(fuse.status, 0) << fuse.err;
  const auto report = readJson(dir + "/out/report.json");
  EXPECT_EQ(report["parameters"]["layout"], sensor);
  ASSERT_EQ(report["summary"]["scans"].size(), 3u);
  EXPECT_GT(int(report["summary"]["scans"][0]["voxels_carved"]), 0);
  EXPECT_GT(double(report["summary"]["imaged_area"]), 0.0);
  for (const char* f : {"mesh.ply", "workspace.vdb", "preview.png"})
    EXPECT_TRUE(fs::exists(dir + "/out/" + f)) << f;
  auto expectBad = [&](const std::string& file, const std::string& what) {
    const auto r = runCli("fuse " + shellQuote(scans) + " --out " + shellQuote(dir + "/bad"));
    EXPECT_EQ(r.status, 2) << what;
    EXPECT_NE(r.err.find(file), std::string::npos) << what << ": " << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/bad"));
  };
  // Bad size: a range image with other columns than the scanner file says.
  int w = 0, h = 0;
  const std::vector<float> good = readPfmDepth(range, &w, &h);
  writePfmDepth(range, std::vector<float>(static_cast<std::size_t>(w - 1) * h, 0.5f), w - 1, h);
  expectBad(range, "columns");
  // NaN and negative ranges.
  std::vector<float> bad = good;
  bad[5] = std::nanf("");
  writePfmDepth(range, bad, w, h);
  expectBad(range, "pixel (5, ");
  bad[5] = -0.25f;
  writePfmDepth(range, bad, w, h);
  expectBad(range, "pixel (5, ");
  writePfmDepth(range, good, w, h);
  // A pose that is not a rotation (a mirror), then a missing pose.
  const std::string saved = readTextFile(pose);
  if (sensor == "stripe") {
    writeTextAtomically(pose, "1 0 0 0\n0 1 0 0\n0 0 -1 0\n0 0 0 1\n");
  } else {
    // Line 1 is the comment; line 2, the first profile, becomes a mirror.
    const std::size_t comment = saved.find('\n'), first = saved.find('\n', comment + 1);
    writeTextAtomically(
        pose, saved.substr(0, comment + 1) + "1 0 0 0 0 1 0 0 0 0 -1 0\n" + saved.substr(first + 1));
  }
  expectBad(pose, "not a rotation");
  if (sensor == "line") {  // one profile pose short
    std::string text = saved;
    text = text.substr(0, text.rfind('\n', text.size() - 2) + 1);
    writeTextAtomically(pose, text);
    expectBad(pose, "profile poses for the");
  }
  fs::remove(pose);
  expectBad(pose, "missing");
}

INSTANTIATE_TEST_SUITE_P(Sensors, CliFuseFan, ::testing::Values("stripe", "line"));

}  // namespace
}  // namespace vdbscan::test
