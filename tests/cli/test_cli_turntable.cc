// The turntable pipeline through the command line: simulate -> reconstruct -> info, and the
// errors a user meets first.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

TEST(CliTurntable, SimulateReconstructInfo) {
  const std::string dir = tempDir("cli_tt");
  const std::string data = dir + "/torus", out = dir + "/recon";
  auto sim = runCli(
      "simulate turntable --scene torus --views 12 --width 200 --height 150 --focal 250 "
      "--elevation 45 --out " +
      shellQuote(data));
  ASSERT_EQ(sim.status, 0) << sim.err;
  auto rec = runCli("reconstruct " + shellQuote(data) + " --resolution 64 --out " + shellQuote(out) +
                    " --json " + shellQuote(dir + "/r.json"));
  ASSERT_EQ(rec.status, 0) << rec.err;
  for (const char* f : {"mesh.ply", "workspace.vdb", "preview.png", "report.json"}) {
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  }
  const auto report = readJson(out + "/report.json");
  EXPECT_EQ(report, readJson(dir + "/r.json"));
  EXPECT_EQ(report["command"], "reconstruct");
  // view.html: the coloured mesh and the 12 cameras (docs/viewer.md); --no-view skips it.
  EXPECT_TRUE(fs::exists(out + "/view.html"));
  EXPECT_EQ(report["summary"]["view"]["input_kind"], "reconstruct");
  EXPECT_GT(int(report["summary"]["view"]["triangles"]), 0);
  EXPECT_EQ(report["summary"]["views_used"], 12);
  EXPECT_EQ(report["summary"]["mesh"]["closed"], true);
  EXPECT_EQ(report["summary"]["mesh"]["manifold"], true);
  EXPECT_GT(report["summary"]["kept_voxels"].get<long>(), 0);
  for (const char* stage : {"masks", "carve", "mesh", "color", "total"}) {
    EXPECT_TRUE(report["timings_s"].contains(stage)) << stage;
  }
  // The mesh written reads back with the same counts and checks.
  auto info = runCli("info " + shellQuote(out + "/mesh.ply") + " --json " + shellQuote(dir + "/i.json"));
  ASSERT_EQ(info.status, 0) << info.err;
  const auto i = readJson(dir + "/i.json");
  EXPECT_EQ(i["summary"]["vertices"], report["summary"]["mesh"]["vertices"]);
  EXPECT_EQ(i["summary"]["genus"], report["summary"]["mesh"]["genus"]);
  EXPECT_EQ(i["summary"]["closed"], true);
  EXPECT_EQ(i["summary"]["attributes"]["colors"], true);
  // The workspace holds the solid grid with the same voxel count.
  auto ws = runCli("info " + shellQuote(out + "/workspace.vdb") + " --json " + shellQuote(dir + "/w.json"));
  ASSERT_EQ(ws.status, 0) << ws.err;
  EXPECT_EQ(readJson(dir + "/w.json")["summary"]["grids"][0]["active_voxels"],
            report["summary"]["kept_voxels"]);
  // `hull` with the same flags carves the same solid as `reconstruct`.
  auto hull = runCli("hull " + shellQuote(data) + " --resolution 64 --out " + shellQuote(dir + "/h.vdb") +
                     " --json " + shellQuote(dir + "/h.json"));
  ASSERT_EQ(hull.status, 0) << hull.err;
  EXPECT_EQ(readJson(dir + "/h.json")["summary"]["kept_voxels"], report["summary"]["kept_voxels"]);
  // --no-view: the same outputs without the page (and a previous page is removed at commit).
  auto nv = runCli("reconstruct " + shellQuote(data) + " --resolution 64 --no-view --quiet --out " +
                   shellQuote(out));
  ASSERT_EQ(nv.status, 0) << nv.err;
  EXPECT_TRUE(fs::exists(out + "/mesh.ply"));
  EXPECT_FALSE(fs::exists(out + "/view.html"));
  EXPECT_FALSE(readJson(out + "/report.json")["summary"].contains("view"));
}

TEST(CliTurntable, BadDataSetsExitWithTwoAndNameTheProblem) {
  const std::string dir = tempDir("cli_tt");
  fs::create_directories(dir + "/empty");
  auto r = runCli("reconstruct " + shellQuote(dir + "/empty") + " --out " + shellQuote(dir + "/o"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("empty"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/o/mesh.ply"));

  // A camera file with a malformed line: the message names the file and the line.
  const std::string data = dir + "/bad";
  ASSERT_EQ(runCli("simulate turntable --scene sphere --views 3 --width 64 --height 48 --focal 80 --out " +
                   shellQuote(data))
                .status,
            0);
  fs::remove(data + "/cameras.json");
  std::ofstream(data + "/P.txt")
      << "# three cameras\n1 0 0 0 0 1 0 0 0 0 1 5\n1 0 0 0 0 1 0 0 0 0 1 5\n1 0 0 zero 0 1 0 0 0 0 1 5\n";
  auto m = runCli("reconstruct " + shellQuote(data) + " --out " + shellQuote(dir + "/o2"));
  EXPECT_EQ(m.status, 2);
  EXPECT_NE(m.err.find("P.txt:4"), std::string::npos) << m.err;

  auto u =
      runCli("reconstruct " + shellQuote(data) + " --method voxel-coloring --out " + shellQuote(dir + "/o3"));
  EXPECT_EQ(u.status, 2);
  EXPECT_NE(u.err.find("voxel-coloring"), std::string::npos) << u.err;
}

// --method space-carving end to end: exit 0, the per-sweep table printed and in report.json
// (one row per sweep with its direction), fewer voxels than the hull, colours from the grid.
TEST(CliTurntable, SpaceCarvingReportsItsSweeps) {
  const std::string dir = tempDir("cli_sc");
  const std::string data = dir + "/torus";
  ASSERT_EQ(runCli("simulate turntable --scene torus --views 12 --width 200 --height 150 --focal 250 --out " +
                   shellQuote(data))
                .status,
            0);
  auto r = runCli("reconstruct " + shellQuote(data) +
                  " --method space-carving --resolution 40 --no-view --out " + shellQuote(dir + "/o"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("space-carving:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" sweep planes "), std::string::npos) << r.out;
  const auto report = readJson(dir + "/o/report.json");
  const auto& photo = report["summary"]["photo"];
  EXPECT_EQ(photo["method"], "space-carving");
  ASSERT_GE(photo["passes"].size(), 6u);
  EXPECT_EQ(photo["passes"][0]["sweep"], "+x");
  EXPECT_EQ(photo["passes"][5]["sweep"], "-z");
  EXPECT_LT(report["summary"]["kept_voxels"].get<double>(), report["summary"]["hull_voxels"].get<double>());
  EXPECT_EQ(report["summary"]["color_source"], "grid");
  EXPECT_EQ(report["parameters"]["method"], "space-carving");
}

TEST(CliTurntable, GvcBadInputExitsWithTwoNamingTheFileOrOption) {
  const std::string dir = tempDir("cli_gvc");
  const std::string data = dir + "/sphere";
  ASSERT_EQ(runCli("simulate turntable --scene sphere --views 6 --width 80 --height 60 --focal 100 --out " +
                   shellQuote(data))
                .status,
            0);
  auto t = runCli("reconstruct " + shellQuote(data) + " --method gvc --photo-threshold 300 --out " +
                  shellQuote(dir + "/o1"));
  EXPECT_EQ(t.status, 2);
  EXPECT_NE(t.err.find("threshold"), std::string::npos) << t.err;
  EXPECT_FALSE(fs::exists(dir + "/o1/mesh.ply"));
  auto p =
      runCli("reconstruct " + shellQuote(data) + " --support-plane 0,0,0,1 --out " + shellQuote(dir + "/o2"));
  EXPECT_EQ(p.status, 2);
  EXPECT_NE(p.err.find("--support-plane"), std::string::npos) << p.err;
  // Grey photographs (here: the masks copied over the images) hold no colour evidence.
  fs::copy_file(data + "/masks/view_003.png", data + "/view_003.png", fs::copy_options::overwrite_existing);
  auto g = runCli("reconstruct " + shellQuote(data) + " --method gvc --out " + shellQuote(dir + "/o3"));
  EXPECT_EQ(g.status, 2);
  EXPECT_NE(g.err.find("view_003.png"), std::string::npos) << g.err;
  EXPECT_FALSE(fs::exists(dir + "/o3/mesh.ply"));
}

// A capture from another rig (issue 17): cropped-sensor intrinsics, a blue backdrop, no masks
// and no key. `reconstruct --segment colorkey` estimates the key, writes the masks it carved
// with and a report that says the result can be trusted; the dark-backdrop recipe on the same
// photographs is refused with the views named, and nothing is written.
TEST(CliTurntable, BlueBackdropCropSensorWithoutKey) {
  const std::string dir = tempDir("cli_tt");
  const std::string data = dir + "/blue", out = dir + "/recon";
  auto sim = runCli(
      "simulate turntable --scene box --views 12 --width 200 --height 160 --focal 250 --aspect 0.71 "
      "--skew 0.024 --principal-offset 0,-400 --background 0,0,255 --out " +
      shellQuote(data));
  ASSERT_EQ(sim.status, 0) << sim.err;
  fs::remove_all(data + "/masks");
  auto rec = runCli("reconstruct " + shellQuote(data) +
                    " --segment colorkey --resolution 64 --no-color --out " + shellQuote(out));
  ASSERT_EQ(rec.status, 0) << rec.err;
  const auto report = readJson(out + "/report.json");
  const auto& s = report["summary"];
  EXPECT_EQ(s["status"], "ok") << rec.out;
  EXPECT_EQ(s["masks"], "colorkey");
  EXPECT_EQ(s["segmentation"]["key_estimated"], true);
  EXPECT_EQ(s["segmentation"]["border_rgb"][0], nlohmann::json({0, 0, 255}));
  EXPECT_EQ(s["touches_box"], false);
  EXPECT_EQ(s["components"], 1);
  ASSERT_EQ(s["view_iou"].size(), 12u);
  EXPECT_GE(s["min_iou"].get<double>(), 0.9);
  EXPECT_EQ(report["parameters"]["key_rgb"], "estimated");
  for (int v = 0; v < 12; ++v) {
    const std::string name = "view_" + std::string(v < 10 ? "00" : "0") + std::to_string(v) + ".png";
    EXPECT_TRUE(fs::exists(out + "/masks/" + name)) << name;
  }
  auto seg = runCli("segment " + shellQuote(data) + " --out " + shellQuote(dir + "/m"));
  EXPECT_EQ(seg.status, 2);
  EXPECT_NE(seg.err.find("implausible foreground in 12 of 12"), std::string::npos) << seg.err;
  EXPECT_NE(seg.err.find("view_000"), std::string::npos) << seg.err;
  EXPECT_NE(seg.err.find("not dark"), std::string::npos) << seg.err;
  EXPECT_FALSE(fs::exists(dir + "/m/view_000.png"));
}

}  // namespace
}  // namespace vdbscan::test

namespace vdbscan::test {
namespace {

// A result whose trust checks fail (status "check") says so on stderr, also under --quiet, and
// exits 0; with --strict it exits 1 and still writes its outputs (they are what the user must
// look at), the report saying why. Here a --box that cuts the sphere (radius 0.05) in half makes
// the hull touch the box on every side; one black photograph gives an implausible mask. On
// the same 8-view capture: stray pieces dropped (--stray-view-fraction), and cameras written as
// projection matrices replacing an earlier cameras.json.
TEST(CliTurntable, StrictTurnsAResultToCheckIntoExitOne) {
  const std::string dir = tempDir("cli_tt");
  const std::string data = dir + "/sphere";
  auto sim = runCli(
      "simulate turntable --scene sphere --views 8 --width 160 --height 120 --focal 200 --elevation 0 "
      "--no-texture --out " +
      shellQuote(data));
  ASSERT_EQ(sim.status, 0) << sim.err;
  const std::string box = " --box -0.025,-0.025,-0.025,0.025,0.025,0.025 --resolution 32";

  auto hull = runCli("hull " + shellQuote(data) + box + " --quiet --out " + shellQuote(dir + "/h.vdb") +
                     " --json " + shellQuote(dir + "/h.json"));
  ASSERT_EQ(hull.status, 0) << hull.err;
  EXPECT_TRUE(hull.out.empty()) << hull.out;
  EXPECT_NE(hull.err.find("vdbscan hull: warning: the hull touches the given working box"), std::string::npos)
      << hull.err;
  EXPECT_NE(hull.err.find("vdbscan hull: status check: 1 warning(s)"), std::string::npos) << hull.err;
  EXPECT_EQ(readJson(dir + "/h.json")["summary"]["status"], "check");

  auto strict = runCli("hull " + shellQuote(data) + box + " --strict --out " + shellQuote(dir + "/s.vdb") +
                       " --json " + shellQuote(dir + "/s.json"));
  EXPECT_EQ(strict.status, 1) << strict.err;
  EXPECT_NE(strict.err.find("--strict: exit 1"), std::string::npos) << strict.err;
  EXPECT_NE(strict.out.find("warning: the hull touches"), std::string::npos) << strict.out;
  EXPECT_TRUE(fs::exists(dir + "/s.vdb"));
  const auto sj = readJson(dir + "/s.json");
  EXPECT_EQ(sj["summary"]["status"], "check");
  EXPECT_EQ(sj["exit_status"], 1);
  EXPECT_EQ(sj["parameters"]["strict"], true);

  const std::string out = dir + "/recon";
  auto rec = runCli("reconstruct " + shellQuote(data) + box + " --strict --no-color --no-view --out " +
                    shellQuote(out));
  EXPECT_EQ(rec.status, 1) << rec.err;
  for (const char* f : {"mesh.ply", "workspace.vdb", "preview.png", "report.json", "masks/view_000.png"})
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  const auto rj = readJson(out + "/report.json");
  EXPECT_EQ(rj["summary"]["status"], "check");
  EXPECT_EQ(rj["summary"]["touches_box"], true);
  EXPECT_EQ(rj["exit_status"], 1);
  // Without the box the same data set is fine, --strict or not.
  auto ok = runCli("reconstruct " + shellQuote(data) +
                   " --resolution 32 --strict --no-color --no-view --out " + shellQuote(dir + "/ok"));
  EXPECT_EQ(ok.status, 0) << ok.err << ok.out;
  EXPECT_EQ(ok.err.find("status check"), std::string::npos) << ok.err;
  EXPECT_EQ(readJson(dir + "/ok/report.json")["summary"]["status"], "ok");

  // The 8 views leave pieces beyond the ring that only 4 of them see: dropped by default, kept
  // with --stray-view-fraction 0.
  auto strays = runCli("hull " + shellQuote(data) + " --resolution 48 --out " + shellQuote(dir + "/st.vdb") +
                       " --json " + shellQuote(dir + "/st.json"));
  ASSERT_EQ(strays.status, 0) << strays.err;
  EXPECT_NE(strays.out.find("stray piece(s)"), std::string::npos) << strays.out;
  const auto stj = readJson(dir + "/st.json");
  EXPECT_EQ(stj["summary"]["pieces"], 1);
  EXPECT_GE(stj["summary"]["stray_pieces"].get<int>(), 4);
  EXPECT_EQ(stj["summary"]["stray_most_views"], 4);
  EXPECT_EQ(stj["parameters"]["stray_view_fraction"], 0.75);
  auto all = runCli("hull " + shellQuote(data) + " --resolution 48 --stray-view-fraction 0 --out " +
                    shellQuote(dir + "/all.vdb") + " --json " + shellQuote(dir + "/all.json"));
  ASSERT_EQ(all.status, 0) << all.err;
  EXPECT_GE(readJson(dir + "/all.json")["summary"]["pieces"].get<int>(), 9);
  EXPECT_EQ(readJson(dir + "/all.json")["summary"]["stray_pieces"], 0);

  // One photograph black: its mask is empty (implausible, one of eight views: a warning).
  fs::remove_all(data + "/masks");
  writeImage(data + "/view_003.png", cv::Mat(120, 160, CV_8UC3, cv::Scalar(0, 0, 0)));
  auto seg = runCli("segment " + shellQuote(data) + " --out " + shellQuote(dir + "/m"));
  EXPECT_EQ(seg.status, 0) << seg.err;
  EXPECT_NE(seg.err.find("vdbscan segment: status check"), std::string::npos) << seg.err;
  auto seg_strict = runCli("segment " + shellQuote(data) + " --strict --out " + shellQuote(dir + "/ms") +
                           " --json " + shellQuote(dir + "/ms.json"));
  EXPECT_EQ(seg_strict.status, 1) << seg_strict.err;
  EXPECT_TRUE(fs::exists(dir + "/ms/view_003.png"));
  const auto mj = readJson(dir + "/ms.json");
  EXPECT_EQ(mj["summary"]["status"], "check");
  ASSERT_EQ(mj["summary"]["warnings"].size(), 1u);
  EXPECT_NE(mj["summary"]["warnings"][0].get<std::string>().find("view_003"), std::string::npos);

  // The same folder simulated again with the cameras as projection matrices: the old
  // cameras.json goes (it would take precedence), and the data set reads the matrices.
  auto pm = runCli(
      "simulate turntable --scene sphere --views 8 --width 160 --height 120 --focal 200 --elevation 0 "
      "--aspect 0.71 --skew 0.024 --principal-offset 0,-200 --projection-matrices --out " +
      shellQuote(data));
  ASSERT_EQ(pm.status, 0) << pm.err;
  EXPECT_FALSE(fs::exists(data + "/cameras.json"));
  EXPECT_TRUE(fs::exists(data + "/projections.txt"));
  auto pmh = runCli("hull " + shellQuote(data) + " --resolution 48 --out " + shellQuote(dir + "/pm.vdb") +
                    " --json " + shellQuote(dir + "/pm.json"));
  ASSERT_EQ(pmh.status, 0) << pmh.err;
  const auto pj = readJson(dir + "/pm.json");
  EXPECT_EQ(pj["summary"]["status"], "ok");
  EXPECT_EQ(pj["summary"]["pieces"], 1);
  EXPECT_NE(pj["inputs"][1].get<std::string>().find("projections.txt"), std::string::npos) << pj["inputs"];
}

}  // namespace
}  // namespace vdbscan::test

namespace vdbscan::test {
namespace {

// docs/turntable.md's worked example, `reconstruct dinoSparseRing --resolution 256`: the counts
// the page prints are exact integers of a deterministic pipeline (the hull and the mesher give
// the same grid and mesh on any number of threads), so they are compared exactly; the IoU and
// the unseen fraction to the digits the page gives.
TEST(CliTurntable, ReconstructDocExampleOnTheDino) {
  VDBSCAN_REQUIRE_DATA(dino, "middlebury/dinoSparseRing");
  const std::string dir = tempDir("cli_turntable_dino_doc");
  const auto r = runCli("reconstruct " + shellQuote(dino) + " --resolution 256 --no-view --quiet --out " +
                        shellQuote(dir + "/out"));
  ASSERT_EQ(r.status, 0) << r.err;
  const auto s = readJson(dir + "/out/report.json")["summary"];
  EXPECT_EQ(s["views_used"], 15);
  EXPECT_EQ(s["kept_voxels"], 2258778);
  EXPECT_EQ(s["resolution"], nlohmann::json::array({201, 256, 202}));
  EXPECT_EQ(s["stray_pieces"], 4);
  EXPECT_EQ(s["stray_most_views"], 8);
  EXPECT_EQ(s["mesh"]["vertices"], 258292);
  EXPECT_EQ(s["mesh"]["triangles"], 516620);
  EXPECT_EQ(s["mesh"]["components"], 9);
  EXPECT_EQ(s["mesh"]["genus"], 18);
  EXPECT_TRUE(s["mesh"]["closed"].get<bool>());
  EXPECT_TRUE(s["mesh"]["manifold"].get<bool>());
  EXPECT_NEAR(s["min_iou"].get<double>(), 0.978, 0.0005);
  EXPECT_NEAR(s["mean_iou"].get<double>(), 0.984, 0.0005);
  double max_iou = 0;
  for (const auto& [view, iou] : s["view_iou"].items()) max_iou = std::max(max_iou, iou.get<double>());
  EXPECT_NEAR(max_iou, 0.989, 0.0005);
  EXPECT_NEAR(s["unseen_surface_fraction"].get<double>(), 0.277, 0.0005);
  EXPECT_FALSE(s["touches_box"].get<bool>());
  // The page's working box, to its 4 decimals.
  const double box[2][3] = {{-0.0628, -0.0273, -0.0596}, {0.0130, 0.0696, 0.0168}};
  for (int c = 0; c < 2; ++c)
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(s["working_box"][c][a].get<double>(), box[c][a], 0.00005);
  EXPECT_EQ(s["status"], "check");  // the 9 components are warned about
}

}  // namespace
}  // namespace vdbscan::test
