#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"
#include "vdbscan/turntable/reconstruct.h"

namespace vdbscan {
namespace {

// The whole turntable pipeline on a simulated torus seen from 50 degrees above its plane, where
// the silhouettes show the hole ((R - r) sin e > r cos e for R = 0.04, r = 0.015): the visual
// hull must keep the hole (genus 1), contain the torus, and mesh closed and manifold.
TEST(Reconstruct, SimulatedTorusEndToEnd) {
  const std::string dir = test::tempDir("recon") + "/torus";
  const Mesh torus = makeScene("torus");
  const SceneInfo info = sceneInfo("torus");
  TurntableOptions tt;
  tt.views = 24;
  tt.width = 240;
  tt.height = 180;
  tt.focal_px = 300;
  tt.elevation_deg = 50;
  writeTurntable(torus, tt, dir);

  const Dataset ds = openDataset(dir);
  ASSERT_TRUE(ds.hasMasks());
  ReconstructOptions ro;
  ro.hull.resolution = 96;
  ReconstructSummary s;
  const Reconstruction r = reconstructTurntable(ds, ro, &s);
  EXPECT_EQ(s.views_used.size(), 24u);
  EXPECT_EQ(s.masks_source, "files");
  EXPECT_TRUE(s.topology.closed);
  EXPECT_TRUE(s.topology.manifold);
  EXPECT_TRUE(s.topology.oriented);
  EXPECT_EQ(s.topology.genus, 1);
  const nlohmann::json j = s.toJson();
  EXPECT_EQ(j["views_used"], 24);
  EXPECT_EQ(j["mesh"]["genus"], 1);
  EXPECT_EQ(j["mesh"]["vertices"], r.mesh.vertices.size());
  EXPECT_EQ(j["kept_voxels"], s.kept_voxels);
  EXPECT_EQ(s.briefReport().rfind("from 24 of 24 views (files masks): ", 0), 0u) << s.briefReport();
  // The hull contains the object (conservative carving), and 24 views bound it tightly: the
  // torus' hull from a ring of views is at most a few tens of percent larger than the torus.
  const double mesh_volume = enclosedVolume(r.mesh);
  EXPECT_GT(mesh_volume, 0.98 * info.volume);
  EXPECT_LT(mesh_volume, 1.6 * info.volume);
  EXPECT_EQ(r.mesh.colors.size(), r.mesh.vertices.size());
  // Every camera is 50 degrees above the torus' plane: what faces up on the upper half is seen;
  // the underside, and the hull's uncarved cone below the torus, are not. Of the upper-half
  // vertices whose normal points up (z > 0.5), at most 5 % may be unseen (the inside of the
  // hole is partly occluded).
  const auto normals = faceAveragedNormals(r.mesh);
  std::size_t up = 0, up_unseen = 0;
  for (std::size_t i = 0; i < r.mesh.vertices.size(); ++i) {
    if (r.mesh.vertices[i].z() > 0 && normals[i].z() > 0.5f) {
      ++up;
      if (r.mesh.colors[i] == ColorizeOptions().unseen) ++up_unseen;
    }
  }
  EXPECT_GT(up, r.mesh.vertices.size() / 10);
  EXPECT_LT(up_unseen, up / 20);
  EXPECT_EQ(r.preview.cols, 2 * tt.width);
  EXPECT_EQ(r.preview.rows, tt.height);
  EXPECT_TRUE(r.workspace.has("solid"));
  EXPECT_FALSE(r.workspace.meta("parameters").empty());
  EXPECT_EQ(s.color_source, "views");
}

// Method gvc colours the mesh from the workspace's colour grid (one visibility computation, the
// item buffers'): the mesh's colours are exactly colorizeFromGrid's of the saved grid, the
// report says so, and the upward faces the cameras see are coloured (at most 5 % grey).
void expectColouredFromTheGrid(ReconstructMethod method) {
  const std::string dir = test::tempDir("recon_" + toString(method)) + "/torus";
  TurntableOptions tt;
  tt.views = 24;
  tt.width = 240;
  tt.height = 180;
  tt.focal_px = 300;
  tt.elevation_deg = 50;
  writeTurntable(makeScene("torus"), tt, dir);
  ReconstructOptions ro;
  ro.method = method;
  ro.hull.resolution = 64;
  ReconstructSummary s;
  const Reconstruction r = reconstructTurntable(openDataset(dir), ro, &s);
  // The per-pass table is in the report (space carving: one row per sweep, with its direction).
  const nlohmann::json photo = s.toJson()["photo"];
  EXPECT_EQ(photo["method"], toString(method));
  ASSERT_GE(photo["passes"].size(), 2u);
  EXPECT_EQ(photo["passes"][0].contains("sweep"), method == ReconstructMethod::SpaceCarving);
  EXPECT_LT(s.kept_voxels, s.hull_voxels);
  EXPECT_EQ(s.color_source, "grid");
  EXPECT_EQ(s.toJson()["color_source"], "grid");
  ASSERT_TRUE(r.workspace.has("color"));
  Mesh again = r.mesh;
  colorizeFromGrid(again, *r.workspace.get<openvdb::Vec3SGrid>("color"));
  EXPECT_EQ(again.colors, r.mesh.colors);
  const auto normals = faceAveragedNormals(r.mesh);
  std::size_t up = 0, up_unseen = 0;
  for (std::size_t i = 0; i < r.mesh.vertices.size(); ++i) {
    if (r.mesh.vertices[i].z() > 0 && normals[i].z() > 0.5f) {
      ++up;
      if (r.mesh.colors[i] == ColorizeOptions().unseen) ++up_unseen;
    }
  }
  EXPECT_GT(up, r.mesh.vertices.size() / 10);
  EXPECT_LT(up_unseen, up / 20) << up_unseen << " of " << up;
}

TEST(Reconstruct, GvcColoursTheMeshFromTheColourGrid) { expectColouredFromTheGrid(ReconstructMethod::Gvc); }

TEST(Reconstruct, SpaceCarvingColoursTheMeshFromTheColourGrid) {
  expectColouredFromTheGrid(ReconstructMethod::SpaceCarving);
}

TEST(Reconstruct, ValidatesTheMethodsOptions) {
  ReconstructOptions ro;
  ro.method = ReconstructMethod::SpaceCarving;
  EXPECT_NO_THROW(ro.validate());
  ro.photo.min_views = 1;
  EXPECT_NE(test::inputErrorOf([&] { ro.validate(); }).find("min_views"), std::string::npos);
  ro.photo.min_views = 2;
  ReconstructOptions gvc;
  gvc.method = ReconstructMethod::Gvc;
  EXPECT_NO_THROW(gvc.validate());
  gvc.photo.threshold = 0;
  EXPECT_NE(test::inputErrorOf([&] { gvc.validate(); }).find("threshold"), std::string::npos);
  EXPECT_NO_THROW(ReconstructOptions{}.validate());
  EXPECT_EQ(parseEnum<ReconstructMethod>("space-carving"), ReconstructMethod::SpaceCarving);
  Dataset empty;
  EXPECT_THROW(reconstructTurntable(empty, ro), InputError);
}

}  // namespace
}  // namespace vdbscan

namespace vdbscan {
namespace {

// Captures from other rigs (issue 17). Each simulated capture reproduces one way a real
// capture differs from the Middlebury sets; each must reconstruct without hand-tuning, with the
// solid reprojecting onto the simulator's exact masks with IoU >= 0.97 in every view and the
// mesh's volume within 3 % of the scene's, and the report must say it is to be trusted.
struct CaptureResult {
  ReconstructSummary summary;
  Reconstruction reconstruction;
  CameraSet cameras;                 ///< of the data set
  std::vector<cv::Mat> truth_masks;  ///< the simulator's exact masks
  double volume_error = 0;           ///< |mesh volume / scene volume - 1|
};

TurntableOptions smallRing(int views) {
  TurntableOptions tt;
  tt.views = views;
  tt.width = 240;
  tt.height = 192;
  tt.focal_px = 300;
  // In the plane of the object's centre: a ring above it leaves a cone under the object that no
  // view can carve (34 % of a box's volume at 25 degrees, measured), which is the visual hull,
  // not an error. From this ring the hull of the sphere is within 1 % of it (its poles bulge by
  // 1.8 %, the 24 tangent cones add 0.6 % around the equator).
  tt.elevation_deg = 0;
  return tt;
}

/// Simulates `scene_name` with `tt`, optionally moves the masks away (so that the pipeline
/// segments the photographs), reconstructs and compares with the ground truth.
CaptureResult runCapture(const std::string& tag, const std::string& scene_name, const TurntableOptions& tt,
                         const ReconstructOptions& ro, bool drop_masks) {
  const std::string dir = test::tempDir("capture") + "/" + tag;
  writeTurntable(makeScene(scene_name), tt, dir);
  CaptureResult r;
  {
    const Dataset truth = openDataset(dir);
    for (const auto& p : truth.mask_paths) r.truth_masks.push_back(readMask(p));
  }
  if (drop_masks) std::filesystem::rename(dir + "/masks", dir + "_truth_masks");
  const Dataset ds = openDataset(dir);
  EXPECT_EQ(ds.hasMasks(), !drop_masks);
  r.cameras = ds.cameras;
  r.reconstruction = reconstructTurntable(ds, ro, &r.summary);
  r.volume_error = std::abs(enclosedVolume(r.reconstruction.mesh) / sceneInfo(scene_name).volume - 1.0);
  return r;
}

/// Per-view IoU of the solid against the simulator's masks.
std::vector<double> truthIoU(const CaptureResult& r) {
  const auto solid = r.reconstruction.workspace.get<openvdb::BoolGrid>("solid");
  const auto drawn = reprojectSolid(*solid, r.cameras);
  std::vector<double> iou;
  for (std::size_t v = 0; v < drawn.size(); ++v) iou.push_back(maskIoU(drawn[v], r.truth_masks[v]));
  return iou;
}

void expectTrustworthy(const CaptureResult& r) {
  const ReconstructSummary& s = r.summary;
  EXPECT_EQ(s.status(), "ok") << s.briefReport();
  EXPECT_FALSE(s.touches_box);
  EXPECT_EQ(s.topology.components, 1u) << s.briefReport();
  EXPECT_TRUE(s.topology.closed && s.topology.manifold);
  EXPECT_LT(r.volume_error, 0.03) << s.briefReport();
  ASSERT_EQ(s.view_iou.size(), r.truth_masks.size());
  const std::vector<double> iou = truthIoU(r);
  for (std::size_t v = 0; v < iou.size(); ++v) {
    EXPECT_GE(iou[v], 0.97) << "view " << v;
    EXPECT_GE(s.view_iou[v], 0.97) << "view " << v;
  }
  const nlohmann::json j = s.toJson();
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["touches_box"], false);
  EXPECT_EQ(j["view_iou"].size(), iou.size());
  EXPECT_EQ(r.reconstruction.masks.size(), iou.size());
  // The preview shows the mesh: its rendered half is not all background.
  const cv::Mat& preview = r.reconstruction.preview;
  cv::Mat rendered = preview(cv::Rect(preview.cols / 2, 0, preview.cols / 2, preview.rows)).clone();
  cv::Mat grey;
  cv::cvtColor(rendered, grey, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(grey != grey.at<std::uint8_t>(0, 0)), 1000);
}

ReconstructOptions captureOptions() {
  ReconstructOptions ro;
  ro.hull.resolution = 200;
  return ro;
}

// Cameras as the decomposition of a P matrix gives them (skew 0.024 fx, fy / fx = 0.71, the
// principal point far above the image: a crop of a larger sensor).
TEST(ReconstructCapture, CropSensorIntrinsics) {
  TurntableOptions tt = smallRing(24);
  tt.aspect = 0.71;
  tt.skew = 0.024;
  tt.focal_px = 600;
  tt.principal_offset = Eigen::Vector2d(0.0, -300.0);
  const CaptureResult r = runCapture("crop", "sphere", tt, captureOptions(), false);
  EXPECT_EQ(r.summary.hull.box_source, "cameras");
  expectTrustworthy(r);
}

// The capture of issue 17, part 1, as it came: 36 views of 720x576 whose cameras exist only as
// 3x4 projection matrices, each with its own scale and every other one with its sign flipped
// (projections.txt), which decompose into skew 0.024 fx, fy / fx = 0.71 and a principal point
// 1070 px above the image (cy = -1070). The automatic working box used to fail ("the cameras'
// viewing frusta do not intersect") and a given box was kept whole (every view called the top
// block Full): both ways must carve the sphere.
TEST(ReconstructCapture, ProjectionMatricesOfACroppedSensor) {
  TurntableOptions tt = smallRing(36);
  tt.width = 720;
  tt.height = 576;
  tt.focal_px = 900;
  tt.aspect = 0.71;
  tt.skew = 0.024;
  tt.principal_offset = Eigen::Vector2d(0.0, -1357.5);  // cy = 287.5 - 1357.5
  tt.projection_matrices = true;
  tt.supersampling = 1;  // masks sampled at the pixel centres (the size, in less time)
  const CaptureResult r = runCapture("pmatrices", "sphere", tt, captureOptions(), false);
  ASSERT_EQ(r.cameras.size(), 36u);
  for (const Camera& cam : r.cameras) {
    EXPECT_NEAR(cam.skew() / cam.fx(), 0.024, 1e-9) << cam.name();
    EXPECT_NEAR(cam.fy() / cam.fx(), 0.71, 1e-9) << cam.name();
    EXPECT_NEAR(cam.cy(), -1070.0, 1e-6) << cam.name();
    EXPECT_NEAR(cam.fx(), 900.0, 1e-6) << cam.name();
  }
  EXPECT_EQ(r.summary.hull.box_source, "cameras");
  expectTrustworthy(r);
  // The frusta's common part holds the sphere (radius 0.05 about the origin).
  const Eigen::AlignedBox3d frusta = frustumIntersectionBox(r.cameras);
  EXPECT_TRUE(frusta.contains(
      Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-0.05), Eigen::Vector3d::Constant(0.05))));
  // A box given by hand, twice the sphere's: the hull is carved out of it, not kept whole (the
  // top 128^3 block is split, and blocks are found empty).
  VisualHullOptions given;
  given.box = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-0.1), Eigen::Vector3d::Constant(0.1));
  given.resolution = 128;
  VisualHullSummary hs;
  const auto solid = visualHull(r.truth_masks, r.cameras, given, &hs);
  EXPECT_FALSE(hs.touches_box);
  ASSERT_FALSE(hs.carve.levels.empty());
  EXPECT_EQ(hs.carve.levels.front().block, 128);
  EXPECT_EQ(hs.carve.levels.front().split, 1u);
  EXPECT_GT(hs.carve.levels[2].empty, 0u);
  EXPECT_LT(std::abs(hs.volume / sceneInfo("sphere").volume - 1.0), 0.03) << hs.briefReport();
  const auto drawn = reprojectSolid(*solid, r.cameras);
  for (std::size_t v = 0; v < drawn.size(); ++v) EXPECT_GE(maskIoU(drawn[v], r.truth_masks[v]), 0.97) << v;
}

// A third of the views aimed off the object: part of it leaves those images. The working box
// must not cut it (the frusta's common part does).
TEST(ReconstructCapture, ObjectPartlyOutOfFrame) {
  TurntableOptions tt = smallRing(24);
  tt.off_frame_every = 3;
  tt.off_frame_shift = Eigen::Vector2d(0.35, 0.0);
  const CaptureResult r = runCapture("offframe", "sphere", tt, captureOptions(), false);
  // The simulator really cut the object in those views.
  int cut = 0;
  for (const auto& m : r.truth_masks) {
    cv::Mat right = m.col(m.cols - 1);
    cut += cv::countNonZero(right) > 0;
  }
  EXPECT_EQ(cut, 8);
  expectTrustworthy(r);
}

// A blue backdrop and no key given: the key is the border's dominant colour.
TEST(ReconstructCapture, BlueBackdropWithoutKey) {
  TurntableOptions tt = smallRing(24);
  tt.background = {0, 0, 255};
  ReconstructOptions ro = captureOptions();
  ro.silhouettes.segmentation.method = SegmentMethod::ColorKey;
  ro.silhouettes.segmentation.dilate_px = 2;
  ro.silhouettes.segmentation.erode_px = 2;
  const CaptureResult r = runCapture("blue", "sphere", tt, ro, true);
  EXPECT_EQ(r.summary.masks_source, "colorkey");
  EXPECT_TRUE(r.summary.segmentation.key_estimated);
  for (const auto& c : r.summary.segmentation.border_bgr) {
    EXPECT_EQ(c[0], 255);  // B
    EXPECT_EQ(c[1], 0);
    EXPECT_EQ(c[2], 0);
  }
  for (std::size_t v = 0; v < r.truth_masks.size(); ++v)
    EXPECT_GE(maskIoU(r.reconstruction.masks[v], r.truth_masks[v]), 0.97) << v;
  expectTrustworthy(r);
}

// The dark-backdrop recipe on a blue backdrop takes everything for the object: an error naming
// the views and the likely cause, not a mesh of the whole box.
TEST(ReconstructCapture, ThresholdOnABrightBackdropIsAnError) {
  const std::string dir = test::tempDir("capture") + "/bright";
  TurntableOptions tt = smallRing(6);
  tt.background = {0, 0, 255};
  writeTurntable(makeScene("box"), tt, dir);
  std::filesystem::remove_all(dir + "/masks");
  const std::string msg =
      test::inputErrorOf([&] { reconstructTurntable(openDataset(dir), captureOptions()); });
  EXPECT_NE(msg.find("implausible foreground in 6 of 6"), std::string::npos) << msg;
  EXPECT_NE(msg.find("view_000"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not dark"), std::string::npos) << msg;
}

}  // namespace
}  // namespace vdbscan
