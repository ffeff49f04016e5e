// End-to-end checks of `vdbscan inspect` (docs/inspection.md): mesh files in several formats,
// a built-in scene as CAD, a user start transform, a CT phantom through --ct, bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/ct_fixtures.h"
#include "support/inspect_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/ct_phantom.h"

namespace vdbscan::test {
namespace {

// The CAD eroded by 0.2 mm per side and moved by 1.5° and (0.5, -0.3, 0.8) mm.
Mesh erodedMoved() {
  Mesh m = offsetPart(1.5, -0.2);
  m.transform(rigidMotion(1.5, Eigen::Vector3d(1, 0.5, -0.2), Eigen::Vector3d(0.5, -0.3, 0.8)));
  return m;
}

TEST(CliInspect, MeshFilesReportTheErosion) {
  const std::string dir = tempDir("cli_inspect");
  writeMesh(dir + "/cad.stl", cadPart());
  writeMesh(dir + "/recon.obj", erodedMoved());
  const auto r =
      runCli("inspect " + shellQuote(dir + "/recon.obj") + " " + shellQuote(dir + "/cad.stl") +
             " --samples 2 --units mm --image-size 96 --out " + shellQuote(dir + "/out") + " --json " +
             shellQuote(dir + "/run.json") + " --registered " + shellQuote(dir + "/moved.ply"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("corner"), std::string::npos) << r.out;
  for (const char* f : {"report.json", "report.html", "deviation.ply"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/out/" + f)) << f;
  }
  const auto j = readJson(dir + "/out/report.json");
  // Registration undoes the motion up to the shallow minima of an eroded box (see
  // test_inspection.cc): class medians within 0.003 mm of 0.2, 0.2 sqrt 2, 0.2 sqrt 3.
  EXPECT_NEAR(j["classes"]["planar"]["median"].get<double>(), 0.2, 0.003);
  EXPECT_NEAR(j["classes"]["edge"]["median"].get<double>(), 0.2 * std::sqrt(2.0), 0.003);
  EXPECT_NEAR(j["classes"]["corner"]["median"].get<double>(), 0.2 * std::sqrt(3.0), 0.003);
  EXPECT_EQ(j["classes"]["corner"]["count"].get<int>(), 8);
  const auto run = readJson(dir + "/run.json");
  EXPECT_EQ(run["command"], "inspect");
  EXPECT_EQ(run["summary"]["inspection"]["overall"]["count"], j["overall"]["count"]);
  EXPECT_EQ(run["outputs"].size(), 5u);  // report.json, report.html, deviation.ply, view.html, moved.ply
  // view.html: the CAD of deviation.ply with its colours, and the colour bar of color_range.
  const Mesh deviation = readMesh(dir + "/out/deviation.ply");
  const auto page = viewPageData(dir + "/out/view.html");
  ASSERT_EQ(page["layers"].size(), 1u);
  EXPECT_EQ(page["layers"][0]["triangles"].get<std::size_t>(), deviation.triangles.size());
  EXPECT_EQ(page["layers"][0]["colors"].get<std::string>().size(),
            (3 * deviation.vertices.size() + 2) / 3 * 4);  // base64 of 3 bytes a vertex
  const std::string html = readTextFile(dir + "/out/view.html");
  EXPECT_NE(html.find("signed deviation (mm)"), std::string::npos);
  EXPECT_NE(html.find("id=\"colorbar\""), std::string::npos);
  EXPECT_EQ(run["summary"]["view"]["triangles"], deviation.triangles.size());
  // The registered copy sits on the eroded box around the CAD: its bounds are the CAD's
  // shrunk by 0.2 mm, to the registration tolerance.
  const Eigen::AlignedBox3d b = readMesh(dir + "/moved.ply").bounds();
  EXPECT_LT((b.max() - Eigen::Vector3d(4.8, 19.8, 44.8)).cwiseAbs().maxCoeff(), 0.05);
}

TEST(CliInspect, SceneCadNoRegistrationAndInitialTransform) {
  const std::string dir = tempDir("cli_inspect_scene");
  writeMesh(dir + "/grown.ply", offsetPart(2.0, 0.1));
  // Already in the CAD frame: measured as is, +0.1 mm everywhere (to the PLY's float storage:
  // 45 mm x 2^-24 = 3e-6 mm, so 1e-5).
  auto r = runCli("inspect " + shellQuote(dir + "/grown.ply") +
                  " test-part --cad-scale 1000 --no-register --samples 3 --out " + shellQuote(dir + "/a"));
  ASSERT_EQ(r.status, 0) << r.err;
  auto j = readJson(dir + "/a/report.json");
  EXPECT_NEAR(j["overall"]["median"].get<double>(), 0.1, 1e-5);
  EXPECT_NEAR(j["overall"]["max_positive"].get<double>(), 0.1, 1e-5);
  EXPECT_FALSE(j["registered"].get<bool>());
  // A start transform file (3x4, row-major): the identity, with commas and brackets allowed.
  writeTextAtomically(dir + "/start.txt", "[1, 0, 0, 0,\n 0, 1, 0, 0,\n 0, 0, 1, 0]\n");
  // ICP slides along the offset part's symmetric fit and stops at its iteration cap: that is
  // reported as a failed registration (exit 1) unless --accept-unconverged.
  r = runCli("inspect " + shellQuote(dir + "/grown.ply") + " test-part --cad-scale 1000 --initial " +
             shellQuote(dir + "/start.txt") + " --samples 3 --out " + shellQuote(dir + "/b"));
  EXPECT_EQ(r.status, 1) << r.err;
  r = runCli("inspect " + shellQuote(dir + "/grown.ply") + " test-part --cad-scale 1000 --initial " +
             shellQuote(dir + "/start.txt") + " --samples 3 --accept-unconverged --out " +
             shellQuote(dir + "/b"));
  ASSERT_EQ(r.status, 0) << r.err;
  j = readJson(dir + "/b/report.json");
  EXPECT_TRUE(j["registration"]["failed"].get<bool>());
  // The symmetric fit is the start; ICP may settle in a shallow minimum nearby (see
  // test_inspection.cc): 0.003 mm.
  EXPECT_NEAR(j["overall"]["median"].get<double>(), 0.1, 0.003);
}

TEST(CliInspect, CtPhantomWorkspace) {
  const std::string dir = tempDir("cli_inspect_ct");
  const Mesh cad = cadPart();
  writeMesh(dir + "/cad.ply", cad);
  CtPhantomOptions po =
      paperScanner(CtUnits::Millimetres);  // the paper's reference scan (docs/inspection.md)
  po.subsamples = 2;
  po.slice_subsamples = 8;
  const auto density = makeCtPhantom(cad, po);
  Workspace phantom(density->transformPtr());
  phantom.insert("density", density);
  phantom.save(dir + "/phantom.vdb");
  const auto r =
      runCli("inspect --ct " + shellQuote(dir + "/phantom.vdb") + " " + shellQuote(dir + "/cad.ply") +
             " --threshold vpm --sharp --samples 1 --image-size 96 --out " + shellQuote(dir + "/out") +
             " --json " + shellQuote(dir + "/run.json"));
  ASSERT_EQ(r.status, 0) << r.err << r.out;
  const auto j = readJson(dir + "/out/report.json");
  // The paper's reference erosion is 0.34 mm at edges and 0.74 mm at corners; sharp-feature
  // meshing of the phantom stays well below (test_ct_study.cc has the full argument).
  EXPECT_LT(j["classes"]["edge"]["median"].get<double>(), 0.34);
  EXPECT_LT(j["classes"]["corner"]["median"].get<double>(), 0.74);
  const auto run = readJson(dir + "/run.json");
  EXPECT_EQ(run["summary"]["ct"]["threshold_method"], "vpm");
  // vpm took the CAD's volume as its reference: the threshold is near the half-way value.
  EXPECT_NEAR(run["summary"]["ct"]["threshold"].get<double>(), 500.0, 50.0);
}

// A registration that cannot succeed (a sphere against a box, test_inspection.cc) writes its
// report with the failure at the top and exits 1; --accept-unconverged exits 0, still saying so.
TEST(CliInspect, FailedRegistrationExitsWithOne) {
  const std::string dir = tempDir("cli_inspect_failed");
  SceneOptions mm;
  mm.scale = 1000;
  writeMesh(dir + "/sphere.ply", makeScene("sphere", mm));
  const std::string base = "inspect " + shellQuote(dir + "/sphere.ply") +
                           " box --cad-scale 1000 --coarse global --image-size 64 --out ";
  auto r = runCli(base + shellQuote(dir + "/a") + " --json " + shellQuote(dir + "/run.json"));
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.out.find("REGISTRATION FAILED"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("registration failed"), std::string::npos) << r.err;
  auto j = readJson(dir + "/a/report.json");
  EXPECT_TRUE(j["registration"]["failed"].get<bool>());
  EXPECT_NE(readTextFile(dir + "/a/report.html").find("id='registration-failed'"), std::string::npos);
  EXPECT_TRUE(readJson(dir + "/run.json")["summary"]["inspection"]["registration"]["failed"].get<bool>());
  r = runCli(base + shellQuote(dir + "/b") + " --accept-unconverged --quiet");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("accepted"), std::string::npos) << r.err;
  EXPECT_TRUE(readJson(dir + "/b/report.json")["registration"]["failed"].get<bool>());
  // The failed registration's outputs are committed together, view.html with them.
  EXPECT_TRUE(std::filesystem::exists(dir + "/a/view.html"));
  // --no-view: no view.html, the rest as ever.
  r = runCli(base + shellQuote(dir + "/c") + " --accept-unconverged --quiet --no-view");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir + "/c/report.html"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/c/view.html"));
}

// From any pose with noise specks: --coarse global and --largest register the eroded part as
// from the scanner frame (class medians within 0.003 mm, test_inspection.cc).
TEST(CliInspect, GlobalStartAndLargestComponent) {
  const std::string dir = tempDir("cli_inspect_global");
  Mesh recon = offsetPart(1.5, -0.2);
  Mesh speck = makeScene("box");
  for (auto& v : speck.vertices) v = 10.0 * v + Eigen::Vector3d(0, 0, 60);
  recon.append(speck);
  recon.transform(rigidMotion(137.0, Eigen::Vector3d(0.3, -0.8, 0.5), Eigen::Vector3d(40, -25, 90)));
  writeMesh(dir + "/recon.ply", recon);
  const auto r =
      runCli("inspect " + shellQuote(dir + "/recon.ply") +
             " test-part --cad-scale 1000 --coarse global --largest --samples 2 --image-size 64 --out " +
             shellQuote(dir + "/out"));
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const auto j = readJson(dir + "/out/report.json");
  EXPECT_EQ(j["components"]["dropped"].get<int>(), 1);
  EXPECT_FALSE(j["registration"]["failed"].get<bool>());
  EXPECT_NEAR(j["classes"]["planar"]["median"].get<double>(), 0.2, 0.003);
  // Corners: 0.006 mm, as the library's any-pose test (test_inspection.cc, measured up to 0.0044).
  EXPECT_NEAR(j["classes"]["corner"]["median"].get<double>(), 0.2 * std::sqrt(3.0), 0.006);
}

TEST(CliInspect, BadInputExitsWithTwoAndNamesTheProblem) {
  const std::string dir = tempDir("cli_inspect_bad");
  writeMesh(dir + "/cad.ply", cadPart());
  auto r = runCli("inspect /nonexistent/recon.ply " + shellQuote(dir + "/cad.ply") + " --out " +
                  shellQuote(dir + "/o"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("/nonexistent/recon.ply"), std::string::npos) << r.err;
  r = runCli("inspect " + shellQuote(dir + "/cad.ply") + " " + shellQuote(dir + "/cad.ply") +
             " --sharp --out " + shellQuote(dir + "/o"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--ct"), std::string::npos) << r.err;
  writeTextAtomically(dir + "/bad.txt", "1 0 0 x");
  r = runCli("inspect " + shellQuote(dir + "/cad.ply") + " " + shellQuote(dir + "/cad.ply") + " --initial " +
             shellQuote(dir + "/bad.txt") + " --out " + shellQuote(dir + "/o"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.txt"), std::string::npos) << r.err;
  r = runCli("inspect " + shellQuote(dir + "/cad.ply") + " " + shellQuote(dir + "/cad.ply") +
             " --trim 1.5 --rejection trimmed --out " + shellQuote(dir + "/o"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("trim_fraction"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/o/report.html"));  // nothing half-written
  EXPECT_FALSE(std::filesystem::exists(dir + "/o/view.html"));
}

}  // namespace
}  // namespace vdbscan::test
