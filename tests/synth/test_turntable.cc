#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/render.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan {
namespace {

namespace fs = std::filesystem;

double iou(const cv::Mat& a, const cv::Mat& b) {
  const double inter = cv::countNonZero(a & b);
  const double uni = cv::countNonZero(a | b);
  return uni > 0 ? inter / uni : 1.0;
}

TurntableOptions smallRing(int views) {
  TurntableOptions o;
  o.views = views;
  o.width = 160;
  o.height = 120;
  o.focal_px = 180;
  o.supersampling = 1;
  return o;
}

// The written folder is a data set every pipeline can open; reading its cameras and ground
// truth back and re-rendering gives the masks again, and the masks of the box agree with the
// exact projection of its 8 corners (the silhouette of a convex polyhedron is the convex hull
// of its projected vertices).
TEST(Turntable, WritesADataSetWhoseCamerasReprojectTheGroundTruthOntoTheMasks) {
  const std::string dir = test::tempDir("turntable") + "/box";
  TurntableOptions o = smallRing(8);
  o.scene_name = "box";
  const Mesh box = makeScene("box");
  o.parallelism = Parallelism{2};
  const TurntableSummary s = writeTurntable(box, o, dir);
  EXPECT_EQ(s.views, 8);
  EXPECT_EQ(s.toJson()["views"], 8);
  EXPECT_EQ(s.toJson()["views_touching_border"], 0);
  EXPECT_EQ(s.briefReport(), "wrote 8 views of 'box' (12 triangles) to " + dir +
                                 ": 8 images, 8 masks, cameras.json, ground_truth.ply, manifest.json");
  ASSERT_EQ(s.images.size(), 8u);
  EXPECT_EQ(fs::path(s.images[3]).filename(), "view_003.png");
  EXPECT_EQ(fs::path(s.masks[3]).parent_path().filename(), "masks");
  EXPECT_EQ(s.views_touching_border, 0);
  EXPECT_GT(s.min_coverage, 0.05);

  const Dataset ds = openDataset(dir);
  ASSERT_EQ(ds.size(), 8u);
  ASSERT_TRUE(ds.hasMasks());
  EXPECT_EQ(fs::path(ds.camera_file).filename(), "cameras.json");
  EXPECT_EQ(ds.units, "m");

  const Mesh truth = readMesh(dir + "/ground_truth.ply");
  EXPECT_EQ(truth.vertices, box.vertices) << "double precision ground truth";
  EXPECT_NEAR(enclosedVolume(truth), sceneInfo("box").volume, 1e-18);
  const RayCaster caster(truth);
  for (std::size_t k = 0; k < ds.size(); ++k) {
    SCOPED_TRACE(k);
    const Camera& cam = ds.cameras[k];
    EXPECT_EQ(cam.width(), 160);
    EXPECT_EQ(cam.name(), fs::path(ds.image_paths[k]).stem().string());
    const cv::Mat mask = readMask(ds.mask_paths[k]);
    const cv::Mat again = renderSilhouette(caster, cam);
    EXPECT_GE(iou(mask, again), 0.999);
    const cv::Mat image = readImage(ds.image_paths[k]);
    EXPECT_EQ(image.size(), mask.size());
    // Background (black) exactly outside the mask, lit object inside it.
    cv::Mat grey;
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    EXPECT_EQ(cv::countNonZero(grey & ~mask), 0);
    EXPECT_GT(cv::mean(grey, mask)[0], 30);

    std::vector<cv::Point2f> corners;
    for (const auto& v : box.vertices) {
      const Eigen::Vector2d p = cam.project(v);
      corners.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    }
    std::vector<cv::Point2f> hull;
    cv::convexHull(corners, hull);
    const double exact = cv::contourArea(hull);
    EXPECT_NEAR(cv::countNonZero(mask), exact, 0.02 * exact);
  }

  const nlohmann::json manifest = nlohmann::json::parse(readTextFile(dir + "/manifest.json"));
  EXPECT_EQ(manifest["scene"], "box");
  EXPECT_EQ(manifest["views"], 8);
  EXPECT_EQ(manifest["units"], "m");
  EXPECT_EQ(manifest["files"]["images"].size(), 8u);
  EXPECT_NEAR(manifest["options"]["distance"].get<double>(), s.distance, 1e-12);
}

TEST(Turntable, CamerasCircleTheObjectAtTheirElevationAndSeeItWhole) {
  TurntableOptions o = smallRing(12);
  o.elevation_deg = 30;
  const Mesh torus = makeScene("torus");
  const CameraSet cams = turntableCameras(o, torus);
  ASSERT_EQ(cams.size(), 12u);
  const double d = (cams[0].center() - Eigen::Vector3d::Zero()).norm();
  for (std::size_t k = 0; k < cams.size(); ++k) {
    const Eigen::Vector3d c = cams[k].center();
    EXPECT_NEAR(c.norm(), d, 1e-12);
    EXPECT_NEAR(std::asin(c.z() / d) * 180 / 3.14159265358979, 30.0, 1e-9);
    EXPECT_NEAR(std::atan2(c.y(), c.x()) * 180 / 3.14159265358979, k <= 6 ? 30.0 * k : 30.0 * k - 360, 1e-9);
    // The object's centre projects to the principal point, and world up is image up.
    const Eigen::Vector2d p = cams[k].project(Eigen::Vector3d::Zero());
    EXPECT_NEAR(p.x(), 79.5, 1e-9);
    EXPECT_NEAR(p.y(), 59.5, 1e-9);
    EXPECT_LT(cams[k].project(Eigen::Vector3d(0, 0, 0.01)).y(), 59.5);
    // Every vertex is in the image (automatic distance).
    for (const auto& v : torus.vertices) ASSERT_TRUE(cams[k].inImage(cams[k].project(v)));
  }
  // The bunny is y-up: asking for that axis rings the cameras around y.
  o.up = Eigen::Vector3d::UnitY();
  const CameraSet y_up = turntableCameras(o, torus);
  for (const auto& cam : y_up) EXPECT_NEAR(cam.center().y() / d, std::sin(30 * 3.14159265358979 / 180), 1e-9);
}

TEST(Turntable, DistortionAndObjectScaleReachTheFiles) {
  const std::string dir = test::tempDir("turntable") + "/dist";
  TurntableOptions o = smallRing(3);
  o.distortion.k1 = -0.1;
  o.object_scale = 1000;  // millimetres
  o.units = "mm";
  o.texture = false;
  writeTurntable(makeScene("sphere"), o, dir);
  std::string units;
  const CameraSet cams = readCamerasJson(dir + "/cameras.json", &units);
  EXPECT_EQ(units, "mm");
  ASSERT_EQ(cams.size(), 3u);
  EXPECT_DOUBLE_EQ(cams[1].distortion().k1, -0.1);
  const Mesh truth = readMesh(dir + "/ground_truth.ply");
  EXPECT_NEAR(truth.bounds().max().x(), 50.0, 1e-12);
  // With distortion the mask still matches a re-render from the cameras read back.
  const RayCaster caster(truth);
  EXPECT_GE(iou(readMask(dir + "/masks/view_001.png"), renderSilhouette(caster, cams[1])), 0.999);
}

// Cameras written as a structure-from-motion upgrade gives them (projections.txt: P = s K [R | t]
// with a scale of its own per view and the sign flipped in every other one): the data set reads
// back the simulator's cameras, skew, aspect and off-image principal point included.
TEST(Turntable, ProjectionMatricesWithTheirOwnScalesReadBackAsTheCameras) {
  const std::string dir = test::tempDir("turntable") + "/pmat";
  TurntableOptions o = smallRing(4);
  o.aspect = 0.71;
  o.skew = 0.024;
  o.principal_offset = Eigen::Vector2d(0, -300);
  o.projection_matrices = true;
  o.texture = false;
  const Mesh sphere = makeScene("sphere");
  const TurntableSummary s = writeTurntable(sphere, o, dir);
  EXPECT_EQ(fs::path(s.cameras_file).filename(), "projections.txt");
  EXPECT_NE(s.briefReport().find("4 masks, projections.txt, ground_truth.ply"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir + "/cameras.json"));
  const Dataset ds = openDataset(dir);
  EXPECT_EQ(ds.camera_file, s.cameras_file);
  const CameraSet truth = turntableCameras(o, sphere);
  ASSERT_EQ(ds.cameras.size(), truth.size());
  // The written matrices: their bottom rows differ in scale and alternate in sign.
  const std::string text = readTextFile(s.cameras_file);
  std::istringstream lines(text);
  std::string line;
  std::vector<double> depth_scale;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream row(line);
    Matrix34d P;
    for (int i = 0; i < 12; ++i) row >> P(i / 4, i % 4);
    ASSERT_LT(depth_scale.size(), truth.size());
    const Matrix34d Pn = truth[depth_scale.size()].projectionMatrix();
    const double s_k = P.norm() / Pn.norm() * (P.cwiseProduct(Pn).sum() >= 0 ? 1.0 : -1.0);
    EXPECT_LT((P - s_k * Pn).norm(), 1e-12 * P.norm());
    depth_scale.push_back(s_k);
  }
  ASSERT_EQ(depth_scale.size(), 4u);
  for (std::size_t k = 0; k < 4; ++k)
    EXPECT_NEAR(depth_scale[k], (k % 2 ? -1.0 : 1.0) * (1.0 + k) / 180.0, 1e-12);
  for (std::size_t k = 0; k < truth.size(); ++k) {
    SCOPED_TRACE(k);
    EXPECT_LT((ds.cameras[k].K() - truth[k].K()).norm(), 1e-9 * truth[k].K().norm());
    EXPECT_LT((ds.cameras[k].center() - truth[k].center()).norm(), 1e-12);
    EXPECT_LT((ds.cameras[k].camFromWorld().linear() - truth[k].camFromWorld().linear()).norm(), 1e-12);
  }
  o.distortion.k1 = -0.1;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("distortion"), std::string::npos);
}

TEST(Turntable, BadInputIsAnInputError) {
  const Mesh sphere = makeScene("sphere");
  TurntableOptions o = smallRing(0);
  EXPECT_THROW(turntableCameras(o, sphere), InputError);
  o = smallRing(4);
  o.distance = 0.03;  // inside the sphere of radius 0.05
  try {
    turntableCameras(o, sphere);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("inside"), std::string::npos) << e.what();
  }
  o = smallRing(4);
  o.elevation_deg = 90;
  EXPECT_THROW(turntableCameras(o, sphere), InputError);
  o = smallRing(4);
  o.focal_px = 0;
  EXPECT_THROW(turntableCameras(o, sphere), InputError);
  EXPECT_THROW(turntableCameras(smallRing(4), Mesh{}), InputError);
  const std::string dir = test::tempDir("turntable") + "/bad";
  o = smallRing(0);
  EXPECT_THROW(writeTurntable(sphere, o, dir), InputError);
  EXPECT_FALSE(fs::exists(dir + "/manifest.json"));
}

TEST(Turntable, RealBunnyDataSet) {
  VDBSCAN_REQUIRE_DATA(bunny_path, "meshes/bunny-lowres.obj");
  SceneInfo info;
  const Mesh bunny = loadScene(bunny_path, {}, &info);
  EXPECT_EQ(info.genus, -1);
  const MeshTopology topo = analyzeTopology(bunny);
  ASSERT_TRUE(topo.closed && topo.manifold && topo.oriented);
  EXPECT_EQ(topo.genus, 0);
  TurntableOptions o = smallRing(4);
  o.up = Eigen::Vector3d::UnitY();
  const std::string dir = test::tempDir("turntable") + "/bunny";
  const TurntableSummary s = writeTurntable(bunny, o, dir);
  EXPECT_EQ(s.triangles, 3674u);
  EXPECT_EQ(s.views_touching_border, 0);
  EXPECT_GT(s.min_coverage, 0.05);
  // A point well inside the bunny's body (its volume is positive: outward faces) is inside.
  EXPECT_GT(enclosedVolume(bunny), 0);
}

}  // namespace
}  // namespace vdbscan
