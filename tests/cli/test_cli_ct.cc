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

}  // namespace
}  // namespace vdbscan::test
