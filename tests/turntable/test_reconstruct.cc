#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/io/dataset.h"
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
}

TEST(Reconstruct, RejectsUnknownMethod) {
  ReconstructOptions ro;
  ro.method = ReconstructMethod::SpaceCarving;
  EXPECT_NE(test::inputErrorOf([&] { ro.validate(); }).find("space-carving"), std::string::npos);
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
