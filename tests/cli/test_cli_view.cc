// End-to-end checks of `vdbscan view` (docs/viewer.md): a result folder's cameras.json and
// VIEWS.json drawn as layers, the same from flags, a grid's active voxels as points, bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

CameraSet threeCameras() {
  Eigen::Matrix3d K;
  K << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  CameraSet cameras;
  for (int i = 0; i < 3; ++i) {
    const double a = 2 * M_PI * i / 3;
    cameras.push_back(
        Camera::lookAt({0.2 * std::cos(a), 0.2 * std::sin(a), 0.05}, {0, 0, 0}, {0, 0, 1}, K, 640, 480));
  }
  return cameras;
}

const char* kViews = R"({"views": [
  {"rank": 1, "position": [0.1, -0.1, 0.1], "look_at": [0, 0, 0], "predicted_gain": 0.004},
  {"rank": 2, "position": [-0.1, 0.1, 0.1], "look_at": [0, 0, 0], "predicted_gain": 0.001}]})";

TEST(CliView, FolderCamerasAndPlannedViewsAreLayers) {
  const std::string dir = tempDir("cli_view");
  writeMesh(dir + "/res/mesh.ply", makeScene("sphere"));
  writeCamerasJson(dir + "/res/cameras.json", threeCameras());
  writeTextAtomically(dir + "/res/VIEWS.json", kViews);
  auto r = runCli("view " + shellQuote(dir + "/res") + " --out " + shellQuote(dir + "/a.html") + " --json " +
                  shellQuote(dir + "/a.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  auto page = viewPageData(dir + "/a.html");
  ASSERT_EQ(page["lines"].size(), 2u);
  EXPECT_EQ(page["lines"][0]["name"], "cameras");
  EXPECT_EQ(page["lines"][0]["segment_count"], 3u * 8u);
  EXPECT_EQ(page["lines"][1]["name"], "planned views");
  EXPECT_EQ(page["lines"][1]["segment_count"], 2u);
  EXPECT_EQ(page["lines"][1]["point_count"], 2u);
  const auto report = readJson(dir + "/a.json");
  EXPECT_EQ(report["summary"]["segments"], 26u);
  EXPECT_EQ(report["inputs"].size(), 3u);  // the folder, cameras.json, VIEWS.json

  // The same from flags beside a mesh file, with a stated frustum depth.
  r = runCli("view " + shellQuote(dir + "/res/mesh.ply") + " --cameras " +
             shellQuote(dir + "/res/cameras.json") + " --frustum-depth 0.02 --out " +
             shellQuote(dir + "/b.html"));
  ASSERT_EQ(r.status, 0) << r.err;
  page = viewPageData(dir + "/b.html");
  ASSERT_EQ(page["lines"].size(), 1u);
  EXPECT_EQ(page["lines"][0]["segment_count"], 24u);
  EXPECT_NE(readTextFile(dir + "/b.html").find("(depth 0.02)"), std::string::npos);

  // Bad input: exit 2 naming the option or file, no page.
  r = runCli("view " + shellQuote(dir + "/res") + " --cameras " + shellQuote(dir + "/none.json") + " --out " +
             shellQuote(dir + "/c.html"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--cameras"), std::string::npos) << r.err;
  writeTextAtomically(dir + "/bad.json", R"({"views": [{"rank": 1}]})");
  r = runCli("view " + shellQuote(dir + "/res") + " --views " + shellQuote(dir + "/bad.json") + " --out " +
             shellQuote(dir + "/c.html"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.json: views[0]"), std::string::npos) << r.err;
  r = runCli("view " + shellQuote(dir + "/res") + " --frustum-depth -1 --out " + shellQuote(dir + "/c.html"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--frustum-depth"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/c.html"));
}

TEST(CliView, ADataSetFolderGivesItsCameras) {
  // Middlebury's *_par.txt does not store the image size; the folder's images give it.
  VDBSCAN_REQUIRE_DATA(dino, "middlebury/dinoSparseRing");
  const std::string dir = tempDir("cli_view_dino");
  writeMesh(dir + "/sphere.ply", makeScene("sphere"));
  auto r = runCli("view " + shellQuote(dir + "/sphere.ply") + " --cameras " + shellQuote(dino) + " --out " +
                  shellQuote(dir + "/d.html"));
  ASSERT_EQ(r.status, 0) << r.err;
  const auto page = viewPageData(dir + "/d.html");
  ASSERT_EQ(page["lines"].size(), 1u);
  EXPECT_EQ(page["lines"][0]["segment_count"], 16u * 8u);  // the 16 views of dinoSparseRing
  EXPECT_EQ(page["lines"][0]["point_count"], 16u);
}

TEST(CliView, ARangeScanFolderGivesItsScansCameras) {
  const std::string dir = tempDir("cli_view_scans");
  ASSERT_EQ(runCli("simulate range --scene city --views 3 --width 64 --height 48 --focal 60 --out " +
                   shellQuote(dir + "/scans"))
                .status,
            0);
  auto r = runCli("view " + shellQuote(dir + "/scans/ground_truth.ply") + " --cameras " +
                  shellQuote(dir + "/scans") + " --out " + shellQuote(dir + "/s.html"));
  ASSERT_EQ(r.status, 0) << r.err;
  const auto page = viewPageData(dir + "/s.html");
  ASSERT_EQ(page["lines"].size(), 1u);
  EXPECT_EQ(page["lines"][0]["segment_count"], 3u * 8u);
  // A folder that is neither a data set nor range scans is refused naming it.
  fs::create_directories(dir + "/empty");
  r = runCli("view " + shellQuote(dir + "/scans/ground_truth.ply") + " --cameras " +
             shellQuote(dir + "/empty") + " --out " + shellQuote(dir + "/e.html"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("empty: neither a data-set folder"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/e.html"));
}

TEST(CliView, PointsShowAGridsActiveVoxels) {
  const std::string dir = tempDir("cli_view_points");
  Workspace ws(0.01);
  auto grid = ws.create<openvdb::BoolGrid>("solid");
  auto acc = grid->getAccessor();
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 5; ++j) acc.setValueOn(openvdb::Coord(i, j, i - j), true);
  ws.save(dir + "/ws.vdb");
  auto r =
      runCli("view " + shellQuote(dir + "/ws.vdb") + " --points solid --out " + shellQuote(dir + "/p.html"));
  ASSERT_EQ(r.status, 0) << r.err;
  auto page = viewPageData(dir + "/p.html");
  ASSERT_EQ(page["lines"].size(), 1u);
  EXPECT_EQ(page["lines"][0]["point_count"], 50u);
  EXPECT_NE(readTextFile(dir + "/p.html").find("all 50 active voxels"), std::string::npos);
  r = runCli("view " + shellQuote(dir + "/ws.vdb") + " --points solid --max-points 20 --out " +
             shellQuote(dir + "/q.html"));
  ASSERT_EQ(r.status, 0) << r.err;
  page = viewPageData(dir + "/q.html");
  EXPECT_EQ(page["lines"][0]["point_count"], 17u);  // every ceil(50 / 20) = 3rd
  EXPECT_NE(readTextFile(dir + "/q.html").find("decimated for display: 17 of 50"), std::string::npos);
  r = runCli("view " + shellQuote(dir + "/ws.vdb") + " --points labels --out " + shellQuote(dir + "/x.html"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("no grid 'labels'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/x.html"));
}

}  // namespace
}  // namespace vdbscan::test
