// `vdbscan triangulate` end to end: the simulated mirror rig (one image, four views), its
// ground truth, the PLY and JSON outputs, and bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

TEST(CliTriangulate, MirrorRigAgainstTruth) {
  const std::string dir = tempDir("cli_tri");
  const std::string rig = dir + "/rig", out = dir + "/out";
  auto sim = runCli("triangulate --simulate-mirror-rig " + shellQuote(rig));
  ASSERT_EQ(sim.status, 0) << sim.err;
  for (const char* f : {"rig.png", "cameras.json", "truth.json"}) EXPECT_TRUE(fs::exists(rig + "/" + f)) << f;
  auto r =
      runCli("triangulate " + shellQuote(rig) + " --out " + shellQuote(out + "/marks.ply") + " --pair-out " +
             shellQuote(out + "/pair.ply") + " --json " + shellQuote(out + "/report.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  const auto rep = readJson(out + "/report.json");
  EXPECT_EQ(rep["command"], "triangulate");
  const auto& s = rep["summary"];
  EXPECT_EQ(s["point_count"], 20);
  for (const auto& v : s["views"]) EXPECT_EQ(v["marks"], 20);
  // Ground truth: the simulated target. Mark centres are good to ~0.02 px, 1 px is 0.32 mm
  // at this range, so 0.02 mm (all views) and 0.03 mm (one pair) are generous but far below
  // the 0.3 mm a one-pixel mistake would cost.
  EXPECT_LT(s["truth"]["all_views_max_error"].get<double>(), 0.02);
  EXPECT_LT(s["truth"]["best_pair_max_error"].get<double>(), 0.03);
  const auto sel = s["pair_choice"]["selected"];
  EXPECT_TRUE(sel == nlohmann::json({0, 2}) || sel == nlohmann::json({1, 3})) << sel;
  EXPECT_NE(s["pair_choice"]["reason"].get<std::string>().find("common points"), std::string::npos);
  // docs/triangulation.md's worked example prints these; the simulation and the measurement are
  // deterministic, so the counts are exact and the errors are pinned to the printed digits.
  EXPECT_EQ(s["matching"]["pair_matches"], 120);
  EXPECT_EQ(s["matching"]["resolved_by_third_view"], 30);
  EXPECT_EQ(s["matching"]["ambiguous"], 0);
  EXPECT_NEAR(s["truth"]["all_views_mean_error"].get<double>(), 0.00591, 5e-6);
  EXPECT_NEAR(s["truth"]["all_views_max_error"].get<double>(), 0.0117, 5e-5);
  EXPECT_NEAR(s["truth"]["best_pair_mean_error"].get<double>(), 0.00695, 5e-6);
  EXPECT_NEAR(s["mean_sigma"].get<double>(), 0.0355, 5e-5);
  EXPECT_NEAR(s["pair_choice"]["pairs"][0]["score"].get<double>(), 19.71, 0.005);
  for (const char* stage : {"read", "measure", "write"})
    EXPECT_TRUE(rep["timings_s"].contains(stage)) << stage;
  // The PLY holds the same points as the report.
  const Mesh ply = readMesh(out + "/marks.ply");
  ASSERT_EQ(ply.vertices.size(), 20u);
  const auto& p0 = s["points"][0]["all_views"]["point_in_world"];
  // PLY vertices are float: 1e-4 mm at a 30 mm range.
  EXPECT_NEAR(ply.vertices[0].x(), p0[0].get<double>(), 1e-4);
  EXPECT_EQ(readMesh(out + "/pair.ply").vertices.size(), 20u);
}

TEST(CliTriangulate, BadInput) {
  const std::string dir = tempDir("cli_tri_bad");
  auto r = runCli("triangulate " + shellQuote(dir) + " --out " + shellQuote(dir + "/x.ply"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("no image"), std::string::npos) << r.err;
  // A region outside the image: the error names the camera file and the camera.
  auto sim = runCli("triangulate --simulate-mirror-rig " + shellQuote(dir + "/rig"));
  ASSERT_EQ(sim.status, 0) << sim.err;
  auto j = readJson(dir + "/rig/cameras.json");
  j["cameras"][2]["region"]["x"] = 1000;
  std::ofstream(dir + "/rig/cameras.json") << j.dump(2);
  r = runCli("triangulate " + shellQuote(dir + "/rig") + " --out " + shellQuote(dir + "/out/x.ply"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("cameras.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("cameras[2]"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/out/x.ply"));
  r = runCli("triangulate " + shellQuote(dir + "/rig"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--out"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace vdbscan::test
