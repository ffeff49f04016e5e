// The browser viewer: the page's embedded geometry decodes to the mesh, decimation keeps the
// budget and the shape, and a real browser (headless Chromium, software WebGL) draws the
// object where it should be, with the colour bar of an inspection and no script error.
#include "vdbscan/view/viewer.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/inspect/deviation.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

namespace fs = std::filesystem;

Mesh sphere(int resolution = 64) {
  SceneOptions o;
  o.resolution = resolution;
  Mesh m = makeScene("sphere", o);  // radius 0.05 m at the origin
  m.triangulate();
  return m;
}

std::string base64Decode(const std::string& in) {
  static const std::string chars = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  int value = 0, bits = -8;
  for (char c : in) {
    if (c == '=') break;
    value = (value << 6) + static_cast<int>(chars.find(c));
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((value >> bits) & 0xFF));
      bits -= 8;
    }
  }
  return out;
}

/// The DATA object embedded in a page.
nlohmann::json pageData(const std::string& html) {
  const std::string key = "var DATA = ";
  const auto at = html.find(key);
  EXPECT_NE(at, std::string::npos);
  const auto end = html.find(";\n", at);
  return nlohmann::json::parse(html.substr(at + key.size(), end - at - key.size()));
}

TEST(Viewer, EmbeddedGeometryDecodesToTheMesh) {
  const Mesh m = sphere(24);
  ViewerScene scene;
  scene.title = "sphere <test>";
  scene.layers.push_back({"mesh", m, {200, 190, 170}});
  ViewerSummary s;
  const std::string html = viewerHtml(scene, {}, &s);
  // Self-contained: no external script, style or image.
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_NE(html.find("sphere &lt;test&gt;"), std::string::npos);
  const nlohmann::json data = pageData(html);
  ASSERT_EQ(data["layers"].size(), 1u);
  const auto& layer = data["layers"][0];
  const std::string pos = base64Decode(layer["positions"].get<std::string>());
  const std::string idx = base64Decode(layer["indices"].get<std::string>());
  ASSERT_EQ(pos.size(), m.vertices.size() * 3 * sizeof(float));
  ASSERT_EQ(idx.size(), m.triangles.size() * 3 * sizeof(std::uint32_t));
  const Eigen::Vector3d centre = m.bounds().center();
  const float* p = reinterpret_cast<const float*>(pos.data());
  for (std::size_t v = 0; v < m.vertices.size(); ++v)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(p[3 * v + c], static_cast<float>(m.vertices[v][c] - centre[c]));
  const std::uint32_t* t = reinterpret_cast<const std::uint32_t*>(idx.data());
  for (std::size_t f = 0; f < m.triangles.size(); ++f)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(t[3 * f + c], static_cast<std::uint32_t>(m.triangles[f][c]));
  EXPECT_FALSE(s.decimated);
  EXPECT_EQ(s.triangles, m.triangles.size());
  EXPECT_EQ(s.bytes, html.size());
}

TEST(Viewer, DecimationKeepsTheBudgetAndTheShape) {
  const Mesh m = sphere(256);  // ~65 k triangles
  ASSERT_GT(m.triangles.size(), 50000u);
  const std::size_t budget = 5000;
  const Mesh d = decimateForDisplay(m, budget);
  EXPECT_LE(d.triangles.size(), budget);
  // The search stops within 95 % of the budget (or at the finest grid that fits when the
  // bracket closes first); 85 % is the bound stated here.
  EXPECT_GE(d.triangles.size(), budget * 85 / 100);
  // Cluster means of points on the sphere lie within a cell diagonal of it; the grid has at
  // least 30 cells across 0.1 m here, so within 0.1 * sqrt(3) / 30 = 5.8 mm; stated: 6 mm.
  for (const auto& v : d.vertices) EXPECT_NEAR(v.norm(), 0.05, 0.006);
  ViewerScene scene;
  scene.layers.push_back({"mesh", m, {200, 190, 170}});
  ViewerOptions o;
  o.max_triangles = budget;
  ViewerSummary s;
  const std::string html = viewerHtml(scene, o, &s);
  EXPECT_TRUE(s.decimated);
  EXPECT_LE(s.triangles, budget);
  EXPECT_NE(html.find("id=\"decimation\""), std::string::npos);
}

TEST(Viewer, BadInputsAreRefusedNamingThePath) {
  EXPECT_NE(test::inputErrorOf([] {
              ViewerOptions o;
              o.max_triangles = 10;
              o.validate();
            }).find("max_triangles"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([] { viewerHtml(ViewerScene{}); }).find("nothing to show"), std::string::npos);
  const std::string dir = test::tempDir("viewer_empty");
  EXPECT_NE(test::inputErrorOf([&] { loadViewerScene(dir); }).find(dir), std::string::npos);
  EXPECT_THROW(loadViewerScene(dir + "/missing.ply"), IoError);
  ViewerScene scene;
  scene.layers.push_back({"mesh", sphere(16), {1, 2, 3}});
  ViewerOptions o;
  o.three_js = dir + "/three.min.js";
  EXPECT_THROW(viewerHtml(scene, o), IoError);
}

TEST(Viewer, FuseFolderGivesOneLayerPerTag) {
  const std::string dir = test::tempDir("viewer_fuse");
  Mesh m = sphere(16);
  for (std::size_t f = 0; f < m.triangles.size(); ++f)
    m.triangle_labels.push_back(m.vertices[m.triangles[f][0]].z() > 0 ? 1 : 0);  // top imaged
  writeMesh(dir + "/mesh.ply", m);
  writeTextAtomically(dir + "/report.json", R"({"command": "fuse"})");
  std::string kind;
  const ViewerScene scene = loadViewerScene(dir, &kind);
  EXPECT_EQ(kind, "fuse");
  ASSERT_EQ(scene.layers.size(), 2u);
  EXPECT_EQ(scene.layers[0].name, "imaged");
  EXPECT_EQ(scene.layers[1].name, "occlusion");
  std::size_t imaged = 0;
  for (int l : m.triangle_labels) imaged += l == 1;
  EXPECT_EQ(scene.layers[0].mesh.triangles.size(), imaged);
  EXPECT_EQ(scene.layers[1].mesh.triangles.size(), m.triangles.size() - imaged);
}

/// A ring of `n` cameras (640 x 480, f = 600, principal point off centre) at radius 0.12 m and
/// height 0.03 m around the origin, looking at it.
CameraSet ring(int n) {
  Eigen::Matrix3d K;
  K << 600, 0, 330, 0, 610, 230, 0, 0, 1;
  CameraSet cameras;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    cameras.push_back(
        Camera::lookAt({0.12 * std::cos(a), 0.12 * std::sin(a), 0.03}, {0, 0, 0}, {0, 0, 1}, K, 640, 480));
  }
  return cameras;
}

/// An inspection of a sphere of `segments` whose deviation is each vertex's height (blue below,
/// red above), every vertex curved.
DeviationResult heightDeviation(int segments) {
  DeviationResult r;
  r.cad = sphere(segments);
  for (const auto& v : r.cad.vertices) {
    r.signed_distance.push_back(v.z());
    r.classes.push_back(VertexClass::Curved);
  }
  return r;
}

TEST(Viewer, InMemoryScenesEqualTheFolderScenes) {
  const std::string dir = test::tempDir("viewer_memory");
  // An inspection as `inspect` writes it (deviation = height) and as it holds it in memory.
  const DeviationResult r = heightDeviation(16);
  writeDeviationPly(dir + "/deviation.ply", r, 0.05);
  writeTextAtomically(dir + "/report.json", R"({"command": "inspect", "color_range": 0.05, "units": "m"})");
  const ViewerScene folder = loadViewerScene(dir);
  const ViewerScene memory = inspectionScene(r, 0.05, "m", folder.title);
  ASSERT_EQ(memory.layers.size(), 1u);
  EXPECT_EQ(memory.layers[0].mesh.colors, folder.layers[0].mesh.colors);
  ASSERT_EQ(memory.color_bars.size(), 1u);
  EXPECT_EQ(memory.color_bars[0].label, "signed deviation (m)");
  EXPECT_EQ(memory.color_bars[0].stops, folder.color_bars[0].stops);
  EXPECT_NE(test::inputErrorOf([&] { inspectionScene(r, 0, "m", "t"); }).find("color_range"),
            std::string::npos);
  // A fusion with its scans' cameras: the tag layers and one frustum layer of 8 segments each.
  Mesh m = sphere(16);
  for (std::size_t f = 0; f < m.triangles.size(); ++f) m.triangle_labels.push_back(f % 3 == 0 ? 1 : 0);
  const ViewerScene fused = fusionScene(m, "fuse", ring(3));
  ASSERT_EQ(fused.layers.size(), 2u);
  EXPECT_EQ(fused.layers[0].mesh.triangles.size() + fused.layers[1].mesh.triangles.size(),
            m.triangles.size());
  ASSERT_EQ(fused.lines.size(), 1u);
  EXPECT_EQ(fused.lines[0].segments.size(), 3u * 16u);
  // defaultFrustumDepth: a quarter of the median camera distance to the mesh centre (0.12 m
  // horizontally, 0.03 m up).
  EXPECT_NEAR(defaultFrustumDepth(ring(3), fused), 0.25 * std::hypot(0.12, 0.03), 1e-12);
  const ViewerScene mesh = meshScene(m, "reconstruct", ring(4));
  ASSERT_EQ(mesh.lines.size(), 1u);
  EXPECT_EQ(mesh.lines[0].points.size(), 4u);
}

/// Float triples of a base64 array.
std::vector<Eigen::Vector3d> decodePoints(const nlohmann::json& text) {
  std::vector<Eigen::Vector3d> out;
  if (text.is_null()) return out;
  const std::string bytes = base64Decode(text.get<std::string>());
  EXPECT_EQ(bytes.size() % (3 * sizeof(float)), 0u);
  const float* f = reinterpret_cast<const float*>(bytes.data());
  for (std::size_t i = 0; i + 3 <= bytes.size() / sizeof(float); i += 3)
    out.emplace_back(f[i], f[i + 1], f[i + 2]);
  return out;
}

TEST(Viewer, FrustaDecodeToTheRaysThroughTheImageCorners) {
  const CameraSet cameras = ring(5);
  const double depth = 0.04;
  ViewerScene scene;
  scene.layers.push_back({"mesh", sphere(16), {200, 190, 170}});
  scene.lines.push_back(cameraFrusta(cameras, depth));
  ViewerSummary s;
  const nlohmann::json data = pageData(viewerHtml(scene, {}, &s));
  ASSERT_EQ(data["lines"].size(), 1u);
  const auto& L = data["lines"][0];
  EXPECT_EQ(L["name"], "cameras");
  EXPECT_EQ(L["segment_count"], 8u * cameras.size());
  EXPECT_EQ(s.segments, 8u * cameras.size());
  const Eigen::Vector3d centre = scene.layers[0].mesh.bounds().center();
  const std::vector<Eigen::Vector3d> seg = decodePoints(L["segments"]);
  const std::vector<Eigen::Vector3d> dots = decodePoints(L["points"]);
  ASSERT_EQ(seg.size(), 16u * cameras.size());
  ASSERT_EQ(dots.size(), cameras.size());
  // Ground truth, independent of unproject: the corner is the camera centre plus the world ray
  // through the image corner, scaled to reach camera z = depth. float32 positions: 1e-7 m.
  const double tol = 1e-7;
  for (std::size_t c = 0; c < cameras.size(); ++c) {
    const Camera& cam = cameras[c];
    const Eigen::Vector3d o = cam.center();
    const double w = cam.width() - 0.5, h = cam.height() - 0.5;
    const Eigen::Vector2d pix[4] = {{-0.5, -0.5}, {w, -0.5}, {w, h}, {-0.5, h}};
    Eigen::Vector3d corner[4];
    for (int k = 0; k < 4; ++k) {
      const Ray r = cam.ray(pix[k]);
      corner[k] = o + r.direction * (depth / r.direction.dot(cam.viewDirection()));
      // and back: the corner projects to the image corner
      EXPECT_LT((cam.project(corner[k]) - pix[k]).norm(), 1e-6);
    }
    EXPECT_LT((dots[c] + centre - o).norm(), tol);
    for (int k = 0; k < 4; ++k) {
      EXPECT_LT((seg[16 * c + 2 * k] + centre - o).norm(), tol) << "camera " << c << " ray " << k;
      EXPECT_LT((seg[16 * c + 2 * k + 1] + centre - corner[k]).norm(), tol) << "camera " << c << " ray " << k;
      EXPECT_LT((seg[16 * c + 8 + 2 * k] + centre - corner[k]).norm(), tol)
          << "camera " << c << " edge " << k;
      EXPECT_LT((seg[16 * c + 8 + 2 * k + 1] + centre - corner[(k + 1) % 4]).norm(), tol)
          << "camera " << c << " edge " << k;
    }
  }
  EXPECT_NE(test::inputErrorOf([&] { cameraFrusta(cameras, 0); }).find("frustum depth"), std::string::npos);
}

TEST(Viewer, PlannedViewsAreDotsWithALineToTheirAim) {
  const std::string dir = test::tempDir("viewer_views");
  // As `vdbscan plan` writes it (PlanResult::toJson), ranks out of order.
  writeTextAtomically(dir + "/VIEWS.json", R"({"views": [
    {"rank": 2, "candidate": 7, "position": [0.5, -0.25, 0.125], "look_at": [0, 0, 0.01],
     "predicted_gain": 0.002, "visible_area": 0.003, "targets": 1},
    {"rank": 1, "candidate": 3, "position": [-0.375, 0.25, 0.5], "look_at": [0.01, 0, 0],
     "predicted_gain": 0.004, "visible_area": 0.005, "targets": 2}], "targets": [], "unreachable": []})");
  const std::vector<ViewerPlannedView> views = readPlannedViews(dir + "/VIEWS.json");
  ASSERT_EQ(views.size(), 2u);
  EXPECT_EQ(views[0].rank, 1);
  EXPECT_EQ(views[0].predicted_gain, 0.004);
  EXPECT_EQ(views[1].position, Eigen::Vector3d(0.5, -0.25, 0.125));
  ViewerScene scene;
  scene.layers.push_back({"mesh", sphere(16), {200, 190, 170}});
  addCamerasAndViews(scene, "", dir + "/VIEWS.json");
  ASSERT_EQ(scene.lines.size(), 1u);
  const nlohmann::json data = pageData(viewerHtml(scene));
  const auto& L = data["lines"][0];
  const Eigen::Vector3d centre = scene.layers[0].mesh.bounds().center();
  const auto seg = decodePoints(L["segments"]), dots = decodePoints(L["points"]);
  ASSERT_EQ(seg.size(), 4u);
  ASSERT_EQ(dots.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_LT((dots[i] + centre - views[i].position).norm(), 1e-7);
    EXPECT_LT((seg[2 * i] + centre - views[i].position).norm(), 1e-7);
    EXPECT_LT((seg[2 * i + 1] + centre - views[i].look_at).norm(), 1e-7);
  }
  // Malformed files name the file and the view.
  writeTextAtomically(dir + "/bad.json",
                      R"({"views": [{"rank": 1, "position": [0, 0, 0], "look_at": [1, 0, 0],
    "predicted_gain": 1}, {"rank": 2, "position": [0, 0], "look_at": [1, 0, 0], "predicted_gain": 1}]})");
  const std::string e = test::inputErrorOf([&] { readPlannedViews(dir + "/bad.json"); });
  EXPECT_NE(e.find("bad.json: views[1]: 'position'"), std::string::npos) << e;
  writeTextAtomically(dir + "/none.json", R"({"cameras": []})");
  EXPECT_NE(test::inputErrorOf([&] { readPlannedViews(dir + "/none.json"); }).find("none.json: no 'views'"),
            std::string::npos);
}

TEST(Viewer, ActiveVoxelsArePointsAtTheirCentresExactlyBelowTheBudget) {
  // 60 single voxels and one 8^3 tile of a bool grid with 5 mm voxels and an offset.
  auto grid = openvdb::BoolGrid::create(false);
  grid->setName("solid");
  auto xform = openvdb::math::Transform::createLinearTransform(0.005);
  xform->postTranslate(openvdb::Vec3d(0.1, -0.2, 0.3));
  grid->setTransform(xform);
  std::set<std::array<double, 3>> expected;
  auto acc = grid->getAccessor();
  for (int i = 0; i < 60; ++i) {
    const openvdb::Coord ijk(i * 3 - 50, (i * 7) % 23 - 11, -i);
    acc.setValueOn(ijk, true);
  }
  grid->tree().addTile(1, openvdb::Coord(64, 64, 64), true, true);
  for (auto it = grid->cbeginValueOn(); it; ++it) {
    openvdb::CoordBBox b;
    it.getBoundingBox(b);
    for (auto ijk = b.begin(); ijk; ++ijk) {
      const openvdb::Vec3d w = xform->indexToWorld(*ijk);
      expected.insert({w.x(), w.y(), w.z()});
    }
  }
  ASSERT_EQ(expected.size(), 60u + 512u);
  std::size_t total = 0;
  const ViewerLines all = activeVoxelPoints(*grid, 1000, &total);
  EXPECT_EQ(total, 572u);
  ASSERT_EQ(all.points.size(), 572u);
  std::set<std::array<double, 3>> got;
  for (const auto& p : all.points) got.insert({p.x(), p.y(), p.z()});
  EXPECT_EQ(got, expected);
  // Over the budget: every ceil(572 / 100) = 6th voxel, 96 of them, all active voxel centres.
  const ViewerLines some = activeVoxelPoints(*grid, 100);
  EXPECT_EQ(some.points.size(), 96u);
  for (const auto& p : some.points) EXPECT_TRUE(expected.count({p.x(), p.y(), p.z()}));

  // Through a workspace file and the page: the decoded points are the voxel centres (float32).
  const std::string dir = test::tempDir("viewer_points");
  Workspace ws(xform);
  ws.insert("solid", grid);
  ws.save(dir + "/workspace.vdb");
  const ViewerScene scene = workspacePointsScene(dir + "/workspace.vdb", "solid", 1000);
  ASSERT_EQ(scene.lines.size(), 1u);
  EXPECT_NE(scene.notes[0].find("all 572 active voxels"), std::string::npos) << scene.notes[0];
  const nlohmann::json data = pageData(viewerHtml(scene));
  EXPECT_EQ(data["layers"].size(), 0u);
  const Eigen::Vector3d centre(data["center"][0].get<double>(), data["center"][1].get<double>(),
                               data["center"][2].get<double>());
  const auto dots = decodePoints(data["lines"][0]["points"]);
  ASSERT_EQ(dots.size(), 572u);
  for (std::size_t i = 0; i < dots.size(); ++i) EXPECT_LT((dots[i] + centre - all.points[i]).norm(), 1e-6);
  const ViewerScene decimated = workspacePointsScene(dir, "solid", 100);
  EXPECT_NE(decimated.notes[0].find("decimated for display: 96 of 572"), std::string::npos)
      << decimated.notes[0];
  const std::string e = test::inputErrorOf([&] { workspacePointsScene(dir + "/workspace.vdb", "sdf", 100); });
  EXPECT_NE(e.find("no grid 'sdf' (grids: solid)"), std::string::npos) << e;
}

// ---- in a real browser -----------------------------------------------------------------

std::string chromium() {
  for (const char* name : {"chromium", "chromium-browser"}) {
    const std::string cmd = std::string("command -v ") + name + " >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return name;
  }
  return "";
}

struct BrowserRun {
  cv::Mat screenshot;  ///< BGR, 800 x 600
  std::string status;  ///< the page's status line after loading
};

BrowserRun openInBrowser(const std::string& html_path, const std::string& tag) {
  BrowserRun run;
  const std::string dir = test::tempDir(tag);
  const std::string flags =
      " --headless --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader"
      " --user-data-dir=" +
      dir + "/profile --window-size=800,600 --hide-scrollbars";
  const std::string url = "file://" + fs::absolute(html_path).string();
  const std::string png = dir + "/shot.png", dom = dir + "/dom.html";
  const std::string shot = "timeout 120 " + chromium() + flags + " --screenshot=" + png + " " + url + " >" +
                           dir + "/shot.log 2>&1";
  const std::string dump =
      "timeout 120 " + chromium() + flags + " --dump-dom " + url + " >" + dom + " 2>" + dir + "/dom.log";
  EXPECT_EQ(std::system(shot.c_str()), 0) << shot;
  EXPECT_EQ(std::system(dump.c_str()), 0) << dump;
  run.screenshot = cv::imread(png, cv::IMREAD_COLOR);
  const std::string text = readTextFile(dom);
  const auto at = text.find("id=\"status\"");
  if (at != std::string::npos) {
    const auto open = text.find('>', at), close = text.find('<', at);
    run.status = text.substr(open + 1, close - open - 1);
  }
  return run;
}

/// Fraction of the pixels of `roi` farther than 30 (sum of channel differences) from the
/// page background #1e2228.
double nonBackground(const cv::Mat& image, const cv::Rect& roi) {
  int n = 0;
  for (int y = roi.y; y < roi.y + roi.height; ++y)
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const cv::Vec3b& p = image.at<cv::Vec3b>(y, x);
      n += std::abs(p[0] - 0x28) + std::abs(p[1] - 0x22) + std::abs(p[2] - 0x1e) > 30;
    }
  return double(n) / roi.area();
}

TEST(ViewerBrowser, DrawsTheMeshInTheCentreWithoutError) {
  if (chromium().empty()) GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  const std::string dir = test::tempDir("viewer_mesh");
  writeMesh(dir + "/sphere.ply", sphere(48));
  const ViewerScene scene = loadViewerScene(dir + "/sphere.ply");
  writeTextAtomically(dir + "/view.html", viewerHtml(scene));
  const BrowserRun run = openInBrowser(dir + "/view.html", "viewer_mesh_browser");
  ASSERT_FALSE(run.screenshot.empty());
  ASSERT_EQ(run.screenshot.cols, 800);
  EXPECT_EQ(run.status.rfind("rendered", 0), 0u) << run.status;
  // The sphere (radius 0.05 at distance 3.1 radii of its bounding sphere, 40 degree field of
  // view) covers the centre of the view: its central 100 x 100 pixels are all drawn; the
  // bottom corners (no panel there) are background.
  EXPECT_GT(nonBackground(run.screenshot, cv::Rect(350, 250, 100, 100)), 0.99);
  EXPECT_LT(nonBackground(run.screenshot, cv::Rect(0, 560, 40, 40)), 0.01);
  EXPECT_LT(nonBackground(run.screenshot, cv::Rect(760, 560, 40, 40)), 0.01);
}

TEST(ViewerBrowser, DrawsTheFrustaAndThePlannedViewsBesideTheMesh) {
  if (chromium().empty()) GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  const std::string dir = test::tempDir("viewer_frusta");
  writeMesh(dir + "/mesh.ply", sphere(48));
  writeCamerasJson(dir + "/cameras.json", ring(8));
  writeTextAtomically(dir + "/VIEWS.json", R"({"views": [
    {"rank": 1, "position": [0.09, -0.09, 0.08], "look_at": [0, 0, 0], "predicted_gain": 0.004},
    {"rank": 2, "position": [-0.1, -0.06, -0.06], "look_at": [0, 0, 0], "predicted_gain": 0.002}]})");
  ViewerScene scene = loadViewerScene(dir);
  addCamerasAndViews(scene, dir + "/cameras.json", dir + "/VIEWS.json", 0.03);
  ASSERT_EQ(scene.lines.size(), 2u);
  ViewerSummary s;
  writeTextAtomically(dir + "/view.html", viewerHtml(scene, {}, &s));
  EXPECT_EQ(s.segments, 8u * 8u + 2u);
  EXPECT_EQ(s.points, 8u + 2u);
  const BrowserRun run = openInBrowser(dir + "/view.html", "viewer_frusta_browser");
  ASSERT_FALSE(run.screenshot.empty());
  EXPECT_EQ(run.status, "rendered " + std::to_string(s.triangles) + " triangles, 66 segments, 10 points");
  EXPECT_GT(nonBackground(run.screenshot, cv::Rect(350, 250, 100, 100)), 0.99);
  // Pixels of the frusta's green (120, 230, 140) and of the planned views' magenta
  // (255, 80, 200), within 60 levels per channel (antialiasing), outside the panel.
  int green = 0, magenta = 0;
  for (int y = 0; y < run.screenshot.rows; ++y)
    for (int x = 0; x < run.screenshot.cols; ++x) {
      if (x < 360 && y < 300) continue;  // the panel
      const cv::Vec3b p = run.screenshot.at<cv::Vec3b>(y, x);
      const auto near = [&](int r, int g, int b) {
        return std::abs(p[2] - r) < 60 && std::abs(p[1] - g) < 60 && std::abs(p[0] - b) < 60;
      };
      green += near(120, 230, 140);
      magenta += near(255, 80, 200);
    }
  EXPECT_GT(green, 200) << "frustum lines drawn";
  EXPECT_GT(magenta, 40) << "planned view dots and lines drawn";
}

TEST(ViewerBrowser, InspectionShowsTheDeviationColoursAndTheColourBar) {
  if (chromium().empty()) GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  const std::string dir = test::tempDir("viewer_inspect");
  // An inspect folder: the CAD with a deviation equal to its height (blue below, red above).
  const DeviationResult r = heightDeviation(48);
  writeDeviationPly(dir + "/deviation.ply", r, 0.05);
  writeTextAtomically(dir + "/report.json", R"({"command": "inspect", "color_range": 0.05})");
  std::string kind;
  const ViewerScene scene = loadViewerScene(dir, &kind);
  EXPECT_EQ(kind, "inspect");
  ASSERT_EQ(scene.color_bars.size(), 1u);
  writeTextAtomically(dir + "/view.html", viewerHtml(scene));
  const BrowserRun run = openInBrowser(dir + "/view.html", "viewer_inspect_browser");
  ASSERT_FALSE(run.screenshot.empty());
  EXPECT_EQ(run.status.rfind("rendered", 0), 0u) << run.status;
  EXPECT_GT(nonBackground(run.screenshot, cv::Rect(350, 250, 100, 100)), 0.99);
  // The colour bar: right 24 px, 28 px wide, from 20 % to 80 % of the height; red at the top
  // (+range), blue at the bottom (-range), as deviationColor; 40 levels of tolerance for the
  // gradient's interpolation over a few pixels.
  const cv::Vec3b top = run.screenshot.at<cv::Vec3b>(126, 762),
                  bottom = run.screenshot.at<cv::Vec3b>(474, 762);
  const Color red = deviationColor(0.05, 0.05), blue = deviationColor(-0.05, 0.05);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(top[2 - c], red[c], 40) << "channel " << c;
    EXPECT_NEAR(bottom[2 - c], blue[c], 40) << "channel " << c;
  }
  // The sphere is coloured by the deviation (its height): 8 pixels inside the top of its
  // outline on the centre column it is red (the top limb, z near +0.045), 8 pixels inside the
  // bottom blue (the bottom limb, z near -0.045, as the view looks down at about 27 degrees).
  int first = -1, last = -1;
  for (int y = 0; y < run.screenshot.rows; ++y) {
    if (nonBackground(run.screenshot, cv::Rect(400, y, 1, 1)) > 0) {
      if (first < 0) first = y;
      last = y;
    }
  }
  ASSERT_GT(last - first, 100) << "the sphere's outline on the centre column";
  const cv::Vec3b upper = run.screenshot.at<cv::Vec3b>(first + 8, 400);
  const cv::Vec3b lower = run.screenshot.at<cv::Vec3b>(last - 8, 400);
  EXPECT_GT(int(upper[2]), int(upper[0])) << "upper part red > blue";
  EXPECT_GT(int(lower[0]), int(lower[2])) << "lower part blue > red";
}

}  // namespace
}  // namespace vdbscan
