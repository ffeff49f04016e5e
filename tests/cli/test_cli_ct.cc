// The CT pipeline through the command line: simulate ct -> ct (both meshers, filters, the
// histogram plot), checked against the phantom's known volume; and the errors met first.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "cli/cli_runner.h"
#include "support/test_support.h"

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
