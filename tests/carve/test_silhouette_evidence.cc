// Silhouette evidence on cameras of any 3x4 projection matrix (issue 17): skew, non-square
// pixels and a principal point far outside the image (the images a crop of a larger sensor), as
// the decomposition of a structure-from-motion P gives them. The sparse hierarchy must keep
// exactly the voxels of the dense rules written with P X alone (the voxel centre's pixel; the
// rounded rectangle of the eight corners' pixels), and the automatic working box must hold the
// object.
#include <gtest/gtest.h>

#include <cmath>

#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/carve/dense_hull.h"
#include "vdbscan/carve/silhouette_evidence.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/synth/render.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan {
namespace {

/// The intrinsics on a smaller sensor crop: K01 = 0.024 fx, fy / fx = 0.71, and the
/// principal point 300 px above the centre of the 240x192 image (35 degrees off the axis).
TurntableOptions cropRig(int views) {
  TurntableOptions tt;
  tt.views = views;
  tt.width = 240;
  tt.height = 192;
  tt.focal_px = 600;
  tt.aspect = 0.71;
  tt.skew = 0.024;
  tt.principal_offset = Eigen::Vector2d(0.0, -300.0);
  tt.elevation_deg = 25;
  return tt;
}

/// The cameras as a reader of P-matrix files makes them: each P scaled by a negative number
/// (a valid P for the same camera) and decomposed.
CameraSet viaProjectionMatrices(const CameraSet& cameras) {
  CameraSet out;
  for (const auto& cam : cameras) {
    out.push_back(Camera::fromProjectionMatrix(-2.5 * cam.projectionMatrix(), cam.width(), cam.height()));
    out.back().setName(cam.name());
  }
  return out;
}

struct Rig {
  CameraSet cameras;
  std::vector<cv::Mat> masks;
  Eigen::AlignedBox3d object;
};

Rig makeRig(const std::string& scene_name, const TurntableOptions& tt) {
  const Mesh scene = makeScene(scene_name);
  const RayCaster caster(scene);
  Rig rig;
  const CameraSet cameras = turntableCameras(tt, scene);
  for (const auto& cam : cameras) rig.masks.push_back(renderSilhouette(caster, cam));
  rig.cameras = viaProjectionMatrices(cameras);
  rig.object = caster.bounds();
  return rig;
}

TEST(SilhouetteEvidenceAnyK, DecomposedCamerasHaveTheCropIntrinsics) {
  const Rig rig = makeRig("torus", cropRig(8));
  for (const auto& cam : rig.cameras) {
    EXPECT_NEAR(cam.fy() / cam.fx(), 0.71, 1e-9);
    EXPECT_NEAR(cam.skew() / cam.fx(), 0.024, 1e-9);
    EXPECT_LT(cam.cy(), -150.0);  // far outside the 192-pixel-high image
    // The object centre projects well inside every image.
    const Eigen::Vector2d c = cam.project(rig.object.center());
    EXPECT_TRUE(cam.inImage(c)) << c.transpose();
  }
  for (const auto& m : rig.masks) EXPECT_GT(cv::countNonZero(m), 1000);
}

// Centre rule: the sparse engine equals denseVisualHull, which projects every voxel centre with
// P X; once with the evidence built from the cameras, once from the raw matrices.
TEST(SilhouetteEvidenceAnyK, SparseHullEqualsDenseRuleWithPX) {
  const Rig rig = makeRig("torus", cropRig(24));
  Eigen::AlignedBox3d box = rig.object;
  const Eigen::Vector3d grow = 0.3 * box.sizes();
  box.min() -= grow;
  box.max() += grow;
  const openvdb::Coord res(96, 96, 48);
  std::vector<Matrix34d> P;
  for (const auto& cam : rig.cameras) P.push_back(cam.projectionMatrix());
  const DenseHullResult dense = denseVisualHull(rig.masks, P, box.min(), box.max(), res);
  ASSERT_GT(dense.kept, 5000u);
  ASSERT_LT(dense.kept, static_cast<std::uint64_t>(res[0]) * res[1] * res[2] / 2);

  SilhouetteEvidence from_cameras(rig.masks, rig.cameras);
  SilhouetteEvidence from_matrices = SilhouetteEvidence::fromProjectionMatrices(rig.masks, P);
  const CarveVolume vol =
      CarveVolume::fromBoxResolution(openvdb::Vec3d(box.min().x(), box.min().y(), box.min().z()),
                                     openvdb::Vec3d(box.max().x(), box.max().y(), box.max().z()), res);
  for (SilhouetteEvidence* ev : {&from_cameras, &from_matrices}) {
    CarveOptions opt;
    opt.voxel_test = VoxelTest::Centre;
    CarveSummary summary;
    auto grid = carve({ev}, vol, opt, &summary);
    // The hierarchy really carved whole blocks (not a top block kept Full by every view).
    ASSERT_GT(summary.levels.front().visited, 0u);
    EXPECT_GT(summary.box_view_tests, 100u);
    auto acc = grid->getConstAccessor();
    std::uint64_t mismatches = 0;
    for (int k = 0; k < res[2]; ++k)
      for (int j = 0; j < res[1]; ++j)
        for (int i = 0; i < res[0]; ++i)
          mismatches += dense.at(i, j, k) != acc.isValueOn(openvdb::Coord(i, j, k));
    EXPECT_EQ(mismatches, 0u);
    EXPECT_EQ(static_cast<std::uint64_t>(grid->activeVoxelCount()), dense.kept);
  }
}

// Footprint rule: a view carves a voxel when the rounded pixel rectangle of its eight corners'
// P X lies inside the image and holds no object pixel; written here with P alone.
TEST(SilhouetteEvidenceAnyK, FootprintHierarchyEqualsRuleWithPX) {
  const Rig rig = makeRig("box", cropRig(12));
  Eigen::AlignedBox3d box = rig.object;
  const Eigen::Vector3d grow = 0.3 * box.sizes();
  box.min() -= grow;
  box.max() += grow;
  const openvdb::Coord res(48, 48, 48);
  const CarveVolume vol =
      CarveVolume::fromBoxResolution(openvdb::Vec3d(box.min().x(), box.min().y(), box.min().z()),
                                     openvdb::Vec3d(box.max().x(), box.max().y(), box.max().z()), res);
  SilhouetteEvidence ev(rig.masks, rig.cameras);
  CarveOptions opt;
  opt.voxel_test = VoxelTest::Footprint;
  auto grid = carve({&ev}, vol, opt);
  auto acc = grid->getConstAccessor();
  const Eigen::Vector3d step = box.sizes().cwiseQuotient(Eigen::Vector3d(res[0], res[1], res[2]));
  std::uint64_t kept = 0, mismatches = 0;
  for (int k = 0; k < res[2]; ++k)
    for (int j = 0; j < res[1]; ++j)
      for (int i = 0; i < res[0]; ++i) {
        bool keep = true;
        for (std::size_t v = 0; v < rig.cameras.size() && keep; ++v) {
          const Matrix34d P = rig.cameras[v].projectionMatrix();
          const cv::Mat& m = rig.masks[v];
          double u0 = 1e300, u1 = -1e300, w0 = 1e300, w1 = -1e300;
          bool front = true;
          for (int c = 0; c < 8; ++c) {
            const Eigen::Vector3d X =
                box.min() + step.cwiseProduct(Eigen::Vector3d(i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2)));
            const Eigen::Vector3d h = P * X.homogeneous();
            front = front && h.z() > 0;
            u0 = std::min(u0, h.x() / h.z());
            u1 = std::max(u1, h.x() / h.z());
            w0 = std::min(w0, h.y() / h.z());
            w1 = std::max(w1, h.y() / h.z());
          }
          if (!front) continue;
          const double i0 = std::floor(u0 + 0.5), i1 = std::floor(u1 + 0.5);
          const double j0 = std::floor(w0 + 0.5), j1 = std::floor(w1 + 0.5);
          if (i0 < 0 || j0 < 0 || i1 >= m.cols || j1 >= m.rows) continue;  // not wholly in the image
          bool any = false;
          for (int y = int(j0); y <= int(j1) && !any; ++y)
            for (int x = int(i0); x <= int(i1) && !any; ++x) any = m.at<std::uint8_t>(y, x) != 0;
          keep = any;
        }
        kept += keep;
        mismatches += keep != acc.isValueOn(openvdb::Coord(i, j, k));
      }
  EXPECT_GT(kept, 1000u);
  EXPECT_LT(kept, static_cast<std::uint64_t>(res[0]) * res[1] * res[2] / 2);
  // Corners on a pixel boundary may round either way between the two formulas: none expected.
  EXPECT_EQ(mismatches, 0u);
}

// The automatic working box works on such cameras: it holds the object, the frusta are found,
// and the hull reprojects onto the masks.
TEST(SilhouetteEvidenceAnyK, AutomaticWorkingBoxAndReprojection) {
  const Rig rig = makeRig("torus", cropRig(24));
  VisualHullOptions opt;
  opt.resolution = 200;
  VisualHullSummary s;
  const auto solid = visualHull(rig.masks, rig.cameras, opt, &s);
  EXPECT_TRUE(s.box.contains(rig.object)) << s.box.min().transpose() << " .. " << s.box.max().transpose();
  EXPECT_LT(s.box.sizes().maxCoeff(), 2.0 * rig.object.sizes().maxCoeff());
  const auto drawn = reprojectSolid(*solid, rig.cameras);
  for (std::size_t v = 0; v < drawn.size(); ++v) EXPECT_GE(maskIoU(drawn[v], rig.masks[v]), 0.97) << v;
}

}  // namespace
}  // namespace vdbscan

namespace vdbscan {
namespace {

// An object partly out of frame in a third of the views: the views' frusta have no common part
// that holds it (the old working box cut it), the working volume search does not cut it.
TEST(WorkingVolume, NeverClipsAnObjectPartlyOutOfFrame) {
  TurntableOptions tt;
  tt.views = 24;
  tt.width = 240;
  tt.height = 180;
  tt.focal_px = 300;
  tt.elevation_deg = 30;
  tt.off_frame_every = 3;
  tt.off_frame_shift = Eigen::Vector2d(0.35, 0.0);
  const Mesh scene = makeScene("torus");
  const RayCaster caster(scene);
  const CameraSet cameras = turntableCameras(tt, scene);
  std::vector<cv::Mat> masks;
  for (const auto& cam : cameras) masks.push_back(renderSilhouette(caster, cam));
  // What the frusta alone give does not hold the object.
  bool frusta_hold_it = false;
  try {
    frusta_hold_it = frustumIntersectionBox(cameras).contains(caster.bounds());
  } catch (const InputError&) {  // no common part at all
  }
  EXPECT_FALSE(frusta_hold_it);
  VisualHullOptions opt;
  opt.resolution = 200;
  VisualHullSummary s;
  const auto solid = visualHull(masks, cameras, opt, &s);
  EXPECT_TRUE(s.box.contains(caster.bounds()));
  EXPECT_FALSE(s.touches_box);
  EXPECT_TRUE(s.warnings.empty());
  EXPECT_GE(s.box_passes, 2);
  EXPECT_EQ(s.min_views, 12);  // half of 24
  const auto drawn = reprojectSolid(*solid, cameras);
  for (std::size_t v = 0; v < drawn.size(); ++v) EXPECT_GE(maskIoU(drawn[v], masks[v]), 0.97) << v;
  const nlohmann::json j = s.toJson();
  EXPECT_EQ(j["touches_box"], false);
  EXPECT_EQ(j["min_views"], 12);

  // A box given by hand that cuts the object is kept as given, and reported.
  Eigen::AlignedBox3d cut = caster.bounds();
  cut.max().x() -= 0.3 * cut.sizes().x();
  opt.box = cut;
  const auto clipped = visualHull(masks, cameras, opt, &s);
  EXPECT_TRUE(s.touches_box);
  EXPECT_EQ(s.box_growths, 0);
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("+x"), std::string::npos) << s.warnings[0];
  EXPECT_NE(s.warnings[0].find("given"), std::string::npos) << s.warnings[0];
}

}  // namespace
}  // namespace vdbscan
