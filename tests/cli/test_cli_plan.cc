// `vdbscan plan` through the command line: simulate range -> fuse -> plan; the views file,
// the unreachable floor of the city from the upper hemisphere, and bad input (exit 2, the file
// or option named, nothing written).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/fusion/fusion.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

TEST(CliPlan, FuseThenPlanWritesRankedViewsAndUnreachableTargets) {
  const std::string dir = tempDir("cli_plan");
  ASSERT_EQ(runCli("simulate range --scene city --views 4 --width 160 --height 120 --focal 150 --out " +
                   shellQuote(dir + "/scans"))
                .status,
            0);
  ASSERT_EQ(
      runCli("fuse " + shellQuote(dir + "/scans") + " --resolution 48 --out " + shellQuote(dir + "/fused"))
          .status,
      0);
  const std::string views = dir + "/views.json";
  auto plan = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") + " --mesh " +
                     shellQuote(dir + "/fused/mesh.ply") + " --elevation 0,90 --views 3 --out " +
                     shellQuote(views) + " --json " + shellQuote(dir + "/report.json"));
  ASSERT_EQ(plan.status, 0) << plan.err;
  const auto j = readJson(views);
  ASSERT_EQ(j["views"].size(), 3u);
  double prev = 1e300;
  for (const auto& v : j["views"]) {
    EXPECT_GT(double(v["predicted_gain"]), 0.0);
    EXPECT_LE(double(v["predicted_gain"]), prev);
    EXPECT_GE(double(v["position"][2]), double(v["look_at"][2]) - 1e-9);  // upper hemisphere
    prev = v["predicted_gain"];
  }
  ASSERT_GT(j["unreachable"].size(), 0u);
  EXPECT_EQ(std::string(j["unreachable"][0]["name"]).rfind("target_", 0), 0u);
  EXPECT_GT(double(j["summary"]["unreachable_area"]), 0.0);
  EXPECT_EQ(readJson(dir + "/report.json")["command"], "plan");

  // The plan volume, written beside; then a mask placement from a bool grid of the same file
  // layout: a grid of the wrong type is refused naming it.
  const std::string pv = dir + "/plan.vdb";
  // With one target's own plan volume beside it, and views ranked by density.
  const std::string target = j["targets"][0]["name"];
  auto withVolume = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") + " --plan-volume " +
                           shellQuote(pv) + " --plan-volume-cells 8 --plan-volume-target " + target +
                           " --score density --out " + shellQuote(dir + "/v2.json"));
  ASSERT_EQ(withVolume.status, 0) << withVolume.err;
  const Workspace planned = Workspace::load(pv);
  ASSERT_TRUE(planned.has("plan_volume"));
  ASSERT_TRUE(planned.has("plan_volume_" + target));
  const auto grid = planned.get<openvdb::FloatGrid>("plan_volume");
  EXPECT_GT(grid->activeVoxelCount(), 0u);
  const auto one = planned.get<openvdb::FloatGrid>("plan_volume_" + target);
  EXPECT_LE(one->activeVoxelCount(), grid->activeVoxelCount());
  const auto v2 = readJson(dir + "/v2.json");
  EXPECT_EQ(v2["parameters"]["plan_volume_cells"], 8);
  EXPECT_EQ(v2["parameters"]["score"], "density");
  EXPECT_NE(double(v2["views"][0]["score"]), double(v2["views"][0]["predicted_gain"]));
  auto noTarget = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") + " --plan-volume " +
                         shellQuote(dir + "/p4.vdb") + " --plan-volume-target target_999999 --out " +
                         shellQuote(dir + "/v4.json"));
  EXPECT_EQ(noTarget.status, 2);
  EXPECT_NE(noTarget.err.find("target_999999"), std::string::npos) << noTarget.err;
  EXPECT_FALSE(fs::exists(dir + "/v4.json"));
  EXPECT_FALSE(fs::exists(dir + "/p4.vdb"));
  auto wrongType = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") + " --placement mask --mask " +
                          shellQuote(pv) + " --mask-grid plan_volume --out " + shellQuote(dir + "/v3.json"));
  EXPECT_EQ(wrongType.status, 2) << wrongType.err;
  EXPECT_NE(wrongType.err.find("plan_volume"), std::string::npos) << wrongType.err;
  auto noMask = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") + " --placement mask --out " +
                       shellQuote(dir + "/v3.json"));
  EXPECT_EQ(noMask.status, 2);
  EXPECT_NE(noMask.err.find("--mask"), std::string::npos) << noMask.err;
  EXPECT_FALSE(fs::exists(dir + "/v3.json"));

  // Bad input: exit 2, one line naming the file or option, no views file.
  const std::string bad = dir + "/bad.json";
  auto r = runCli("plan " + shellQuote(dir + "/fused/mesh.ply") + " --out " + shellQuote(bad));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("mesh.ply"), std::string::npos) << r.err;
  r = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") + " --placement poses --out " +
             shellQuote(bad));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("poses"), std::string::npos) << r.err;
  r = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") + " --views 0 --out " + shellQuote(bad));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--views"), std::string::npos) << r.err;
  r = runCli("plan " + shellQuote(dir + "/fused/workspace.vdb") +
             " --positions 1,2 --placement poses --out " + shellQuote(bad));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--positions"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(bad));
}

TEST(CliAcquire, TheLoopWritesCoverageForEveryRunAndRefusesBadInput) {
  const std::string dir = tempDir("cli_acquire");
  auto r = runCli(
      "acquire --scene city --views 4 --resolution 32 --width 96 --height 72 --focal 90 --compare --out " +
      shellQuote(dir + "/out"));
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* f : {"coverage.csv", "coverage.svg", "mesh.ply", "workspace.vdb", "report.json"})
    EXPECT_TRUE(fs::exists(dir + "/out/" + f)) << f;
  const auto report = readJson(dir + "/out/report.json");
  ASSERT_EQ(report["summary"]["runs"].size(), 3u);
  EXPECT_EQ(report["summary"]["runs"][0]["policy"], "planned");
  double previous = 0;
  for (const auto& st : report["summary"]["runs"][0]["steps"]) {
    EXPECT_GE(double(st["imaged_fraction"]), previous);  // views only add readings
    previous = st["imaged_fraction"];
  }
  const std::string csv = readTextFile(dir + "/out/coverage.csv");
  EXPECT_EQ(csv.rfind("policy,views,imaged_fraction", 0), 0u);
  EXPECT_NE(csv.find("\nring,4,"), std::string::npos) << csv;
  EXPECT_NE(readTextFile(dir + "/out/coverage.svg").find("<polyline"), std::string::npos);
  // view.html: the tagged surface of mesh.ply as an imaged and an occlusion layer, and the
  // planned run's scans (one per step) as frusta (8 segments and a centre each).
  Mesh fused = readMesh(dir + "/out/mesh.ply");
  fused.triangulate();  // quads split, labels following, as the viewer draws them
  const auto page = viewPageData(dir + "/out/view.html");
  ASSERT_EQ(page["layers"].size(), 2u);
  EXPECT_EQ(page["layers"][0]["name"], "imaged");
  EXPECT_EQ(page["layers"][1]["name"], "occlusion");
  ASSERT_EQ(fused.triangle_labels.size(), fused.triangles.size());
  std::size_t tagged[2] = {0, 0};
  for (std::size_t f = 0; f < fused.triangle_labels.size(); ++f)
    tagged[fused.triangle_labels[f] == static_cast<int>(SurfaceTag::Imaged) ? 0 : 1] += 1;
  EXPECT_EQ(page["layers"][0]["triangles"].get<std::size_t>(), tagged[0]);
  EXPECT_EQ(page["layers"][1]["triangles"].get<std::size_t>(), tagged[1]);
  ASSERT_EQ(page["lines"].size(), 1u);
  const std::size_t scans = report["summary"]["runs"][0]["steps"].size();
  EXPECT_GE(scans, 1u);
  EXPECT_EQ(page["lines"][0]["segment_count"], scans * 8u);
  EXPECT_EQ(page["lines"][0]["point_count"], scans);
  EXPECT_NE(std::find(report["outputs"].begin(), report["outputs"].end(), dir + "/out/view.html"),
            report["outputs"].end());

  auto bad = runCli("acquire --scene nosuch --views 3 --out " + shellQuote(dir + "/bad"));
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("nosuch"), std::string::npos) << bad.err;
  bad = runCli("acquire --scene city --baseline spiral --out " + shellQuote(dir + "/bad"));
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("--baseline"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir + "/bad"));
  r = runCli(
      "acquire --scene city --views 1 --resolution 16 --width 48 --height 36 --focal 45 --no-view --out " +
      shellQuote(dir + "/noview"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir + "/noview/mesh.ply"));
  EXPECT_FALSE(fs::exists(dir + "/noview/view.html"));
}

}  // namespace
}  // namespace vdbscan::test
