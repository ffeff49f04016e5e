// End-to-end checks of the command-line contract (../shared/CLI.md, docs/cli.md).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/core/workspace.h"

namespace vdbscan::test {
namespace {

TEST(Cli, VersionAndHelp) {
  auto v = runCli("--version");
  EXPECT_EQ(v.status, 0);
  EXPECT_EQ(v.out, std::string("vdbscan ") + VDBSCAN_VERSION + "\n");
  auto h = runCli("--help");
  EXPECT_EQ(h.status, 0);
  EXPECT_NE(h.out.find("info"), std::string::npos) << h.out;
  auto hi = runCli("info --help");
  EXPECT_EQ(hi.status, 0);
  EXPECT_NE(hi.out.find("--json"), std::string::npos);
}

TEST(Cli, BadUsageExitsWithTwo) {
  EXPECT_EQ(runCli("").status, 2);
  EXPECT_EQ(runCli("no-such-command").status, 2);
  EXPECT_EQ(runCli("info --no-such-flag x").status, 2);
}

TEST(Cli, MissingInputNamesTheFile) {
  auto r = runCli("info /nonexistent/thing.vdb");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("/nonexistent/thing.vdb"), std::string::npos) << r.err;
  const std::string dir = tempDir("cli");
  std::ofstream(dir + "/bad.vdb") << "garbage";
  auto b = runCli("info " + shellQuote(dir + "/bad.vdb"));
  EXPECT_EQ(b.status, 2);
  EXPECT_NE(b.err.find("bad.vdb"), std::string::npos) << b.err;
}

TEST(Cli, InfoDescribesAWorkspaceAndWritesJson) {
  const std::string dir = tempDir("cli");
  Workspace ws = Workspace::withSpacing(openvdb::Vec3d(0.5, 0.5, 2.0));
  auto solid = ws.create<openvdb::BoolGrid>("solid");
  solid->tree().setValue(openvdb::Coord(1, 2, 3), true);
  solid->tree().setValue(openvdb::Coord(4, 5, 6), true);
  ws.setMeta("units", "mm");
  ws.save(dir + "/w.vdb");
  auto r = runCli("info " + shellQuote(dir + "/w.vdb") + " --json " + shellQuote(dir + "/r/report.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("solid"), std::string::npos) << r.out;
  std::ifstream in(dir + "/r/report.json");
  ASSERT_TRUE(in.good());
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["command"], "info");
  EXPECT_EQ(j["version"], VDBSCAN_VERSION);
  for (const char* key : {"inputs", "outputs", "parameters", "timings_s", "summary"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["summary"]["grids"][0]["name"], "solid");
  EXPECT_EQ(j["summary"]["grids"][0]["active_voxels"], 2);
  EXPECT_DOUBLE_EQ(j["summary"]["voxel_size"][2].get<double>(), 2.0);
  EXPECT_EQ(j["summary"]["metadata"]["units"], "mm");
}

}  // namespace
}  // namespace vdbscan::test

namespace vdbscan::test {
namespace {

TEST(Cli, InfoOnTheRealBunnyAndDino) {
  VDBSCAN_REQUIRE_DATA(bunny, "meshes/bunny-lowres.obj");
  VDBSCAN_REQUIRE_DATA(dino, "middlebury/dinoSparseRing");
  const std::string dir = tempDir("cli");
  auto m = runCli("info " + shellQuote(bunny) + " --json " + shellQuote(dir + "/m.json"));
  ASSERT_EQ(m.status, 0) << m.err;
  std::ifstream min(dir + "/m.json");
  const auto jm = nlohmann::json::parse(min);
  // Published facts of this file (../shared/data/README.md).
  EXPECT_EQ(jm["summary"]["vertices"], 1839);
  EXPECT_EQ(jm["summary"]["triangles"], 3674);
  EXPECT_EQ(jm["summary"]["closed"], true);
  EXPECT_EQ(jm["summary"]["manifold"], true);
  EXPECT_EQ(jm["summary"]["genus"], 0);
  EXPECT_GT(jm["summary"]["volume"].get<double>(), 0.0);

  auto d = runCli("info " + shellQuote(dino) + " --json " + shellQuote(dir + "/d.json"));
  ASSERT_EQ(d.status, 0) << d.err;
  std::ifstream din(dir + "/d.json");
  const auto jd = nlohmann::json::parse(din);
  EXPECT_EQ(jd["summary"]["images"], 16);
  EXPECT_EQ(jd["summary"]["good_views"], 15);
  EXPECT_EQ(jd["summary"]["image_size"][0], 640);
}

}  // namespace
}  // namespace vdbscan::test
