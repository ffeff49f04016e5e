// The support plane as evidence: every voxel on the far side is carved, none on the object's
// side, boxes agree with the per-voxel rule in both voxel tests, and a hull carved with the
// plane is exactly the hull without it cut by the half-space.
#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/carve/support_plane.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/synth/render.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan {
namespace {

/// Per-voxel rule, by hand: the signed distance of the voxel's centre (Centre) or of its
/// cube's farthest corner (Footprint).
bool keptByRule(const Plane& p, const openvdb::math::Transform& xf, const openvdb::Coord& c, VoxelTest test) {
  const double h = test == VoxelTest::Footprint ? 0.5 : 0.0;
  double best = -1e300;
  for (int k = 0; k < 8; ++k) {
    const openvdb::Vec3d idx(c.x() + ((k & 1) ? h : -h), c.y() + ((k & 2) ? h : -h),
                             c.z() + ((k & 4) ? h : -h));
    const openvdb::Vec3d w = xf.indexToWorld(idx);
    best = std::max(best, p.signedDistance(Eigen::Vector3d(w[0], w[1], w[2])));
  }
  return best >= 0;
}

TEST(SupportPlane, HierarchyMatchesThePerVoxelRuleInBothModes) {
  Plane p;
  p.normal = Eigen::Vector3d(0.3, -0.2, 1.0);
  p.offset = -0.1037;  // not through voxel corners: no ties for rounding to decide
  SupportPlaneEvidence plane(p);
  EXPECT_NEAR(plane.plane().normal.norm(), 1.0, 1e-15);
  const CarveVolume vol =
      CarveVolume::fromBoxResolution(openvdb::Vec3d(-1, -1, -1), openvdb::Vec3d(1, 1, 1), openvdb::Coord(64));
  for (VoxelTest test : {VoxelTest::Centre, VoxelTest::Footprint}) {
    CarveOptions opt;
    opt.voxel_test = test;
    const auto solid = carve({&plane}, vol, opt);
    auto acc = solid->getConstAccessor();
    std::uint64_t kept = 0, wrong = 0;
    for (auto it = vol.index_box.begin(); it; ++it) {
      const bool rule = keptByRule(p, *vol.transform, *it, test);
      kept += rule;
      wrong += rule != acc.isValueOn(*it);
    }
    EXPECT_EQ(wrong, 0u) << toString(test);
    EXPECT_GT(kept, 64u * 64 * 64 / 4);
    EXPECT_LT(kept, 64u * 64 * 64 * 3 / 4);
  }
}

TEST(SupportPlane, NeverCountsAsASeenView) {
  Plane p;
  p.normal = Eigen::Vector3d::UnitZ();
  p.offset = 0;
  SupportPlaneEvidence plane(p);
  EvidenceFrame f;
  f.index_to_world = openvdb::math::Transform::createLinearTransform(1.0);
  plane.bind(f);
  const auto above =
      plane.classifyBox(0, openvdb::CoordBBox(openvdb::Coord(0, 0, 2), openvdb::Coord(3)), nullptr);
  EXPECT_EQ(above.verdict, Verdict::Full);
  EXPECT_FALSE(above.seen);
  EXPECT_EQ(plane.classifyVoxel(0, openvdb::Coord(0, 0, -2), nullptr).verdict, Verdict::Empty);
  EXPECT_EQ(plane.classifyVoxel(0, openvdb::Coord(0, 0, 0), nullptr).verdict, Verdict::Full);
}

TEST(SupportPlane, HullWithThePlaneIsTheHullCutByTheHalfSpace) {
  const Mesh scene = makeScene("torus");
  const RayCaster caster(scene);
  TurntableOptions tt;
  tt.views = 12;
  tt.width = 160;
  tt.height = 120;
  tt.focal_px = 200;
  tt.elevation_deg = 45;
  const CameraSet cameras = turntableCameras(tt, scene);
  std::vector<cv::Mat> masks;
  for (const auto& cam : cameras) masks.push_back(renderSilhouette(caster, cam));
  VisualHullOptions ho;
  ho.resolution = 64;
  ho.box = caster.bounds();
  ho.box.min() -= Eigen::Vector3d::Constant(0.01);
  ho.box.max() += Eigen::Vector3d::Constant(0.01);
  const auto hull = visualHull(masks, cameras, ho);
  Plane p;
  p.normal = Eigen::Vector3d::UnitZ();
  p.offset = -caster.bounds().min().z();  // the plane under the torus
  ho.support_plane = p;
  const auto cut = visualHull(masks, cameras, ho);
  openvdb::BoolTree expected(hull->tree());
  expected.voxelizeActiveTiles();
  {
    openvdb::BoolTree below(false);
    for (auto it = expected.cbeginValueOn(); it; ++it) {
      if (!keptByRule(p, hull->transform(), it.getCoord(), VoxelTest::Centre))
        below.setValueOn(it.getCoord());
    }
    ASSERT_GT(below.activeVoxelCount(), 1000u);  // the cone under the torus
    expected.topologyDifference(below);
  }
  openvdb::BoolTree a(cut->tree()), b(expected);
  a.topologyDifference(expected);
  b.topologyDifference(cut->tree());
  EXPECT_EQ(a.activeVoxelCount() + b.activeVoxelCount(), 0u);
}

TEST(SupportPlane, BadPlanesAreInputErrors) {
  EXPECT_NE(test::inputErrorOf([] { parseSupportPlane("0,0,1", "--support-plane"); }).find("--support-plane"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([] { parseSupportPlane("0,0,0,1", "--support-plane"); }).find("non-zero"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([] { parseSupportPlane("0,0,x,1", "--support-plane"); }).find("four numbers"),
            std::string::npos);
  const Plane p = parseSupportPlane("0,0,2,1", "--support-plane");
  EXPECT_DOUBLE_EQ(p.normal.z(), 1.0);
  EXPECT_DOUBLE_EQ(p.offset, 0.5);
}

}  // namespace
}  // namespace vdbscan
