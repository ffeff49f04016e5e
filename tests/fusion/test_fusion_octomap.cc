// Labels against OctoMap (Debian's liboctomap-dev): the same rays (every return with its
// sensor origin, OcTree::insertPointCloud per scan) at the same voxel size, on a grid aligned
// with OctoMap's keys, compared voxel by voxel over the voxels either of them knows.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "vdbscan/fusion/fusion.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"

#ifdef VDBSCAN_HAVE_OCTOMAP
#include <octomap/octomap.h>
#endif

namespace vdbscan {
namespace {

TEST(FusionOctoMap, LabelsAgreeVoxelByVoxel) {
#ifndef VDBSCAN_HAVE_OCTOMAP
  GTEST_SKIP() << "octomap was not found by CMake (install liboctomap-dev: tools/scripts/install-deps.sh)";
#else
  const Mesh scene = makeScene("city");
  RangeScanOptions so;
  so.ring.views = 8;
  const std::vector<DepthImage> scans = simulateDepthScans(scene, so);
  // Not a divisor of the city's wall coordinates: returns on a wall lying exactly on a voxel
  // face would fall on either side by rounding (OctoMap's points are floats, ours doubles).
  const double voxel = 0.00213;
  // A working box on OctoMap's key grid (voxel centres at (k + 0.5) * voxel), around the scene.
  FusionOptions o;
  o.voxel_size = voxel;
  o.mesh = false;
  const Eigen::AlignedBox3d b = scene.bounds();
  for (int a = 0; a < 3; ++a) {
    o.box_min[a] = (std::floor(b.min()[a] / voxel) - 6) * voxel;
    o.box_max[a] = (std::ceil(b.max()[a] / voxel) + 6) * voxel;
  }
  FusionSummary sum;
  const FusionResult r = fuseScans(scans, o, &sum);

  octomap::OcTree tree(voxel);
  for (const DepthImage& s : scans) {
    octomap::Pointcloud pc;
    for (int j = 0; j < s.height(); ++j) {
      for (int i = 0; i < s.width(); ++i) {
        if (!(s.at(i, j) > 0)) continue;
        const Eigen::Vector3d p = s.camera.unproject(Eigen::Vector2d(i, j), s.at(i, j));
        pc.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      }
    }
    const Eigen::Vector3d c = s.camera.center();
    tree.insertPointCloud(pc, octomap::point3d(static_cast<float>(c.x()), static_cast<float>(c.y()),
                                               static_cast<float>(c.z())));
  }

  const openvdb::CoordBBox box = r.labels->evalActiveVoxelBoundingBox();
  auto acc = r.labels->getConstAccessor();
  std::size_t known = 0, agree = 0, free_unknown = 0, occ_unknown = 0, unknown_free = 0, unknown_occ = 0,
              free_occ = 0, occ_free = 0;
  for (auto it = box.begin(); it; ++it) {
    const openvdb::Vec3d w = r.labels->transform().indexToWorld(*it);
    const auto ours = static_cast<SpaceLabel>(acc.getValue(*it));
    const octomap::OcTreeNode* n = tree.search(w[0], w[1], w[2]);
    const int theirs = n == nullptr ? 0 : tree.isNodeOccupied(n) ? 2 : 1;
    const int mine = static_cast<int>(ours);
    if (mine == 0 && theirs == 0) continue;
    ++known;
    if (mine == theirs) {
      ++agree;
    } else if (theirs == 0) {
      (mine == 1 ? free_unknown : occ_unknown)++;
    } else if (mine == 0) {
      (theirs == 1 ? unknown_free : unknown_occ)++;
    } else {
      (mine == 1 ? free_occ : occ_free)++;
    }
  }
  const double fraction = double(agree) / double(known);
  std::printf(
      "octomap agreement %.4f of %zu known voxels; ours/theirs: free/unknown %zu, occupied/unknown %zu, "
      "unknown/free %zu, unknown/occupied %zu, free/occupied %zu, occupied/free %zu\n",
      fraction, known, free_unknown, occ_unknown, unknown_free, unknown_occ, free_occ, occ_free);
  const std::size_t both = agree + free_occ + occ_free;
  std::printf("agreement where both know: %.5f of %zu\n", double(agree) / double(both), both);
  EXPECT_GT(known, 50000u);
  // Every voxel we call free OctoMap knows (a pixel ray crosses it), and where both know a voxel
  // they agree (measured 0.9994; the rest: OctoMap's log-odds, where a voxel hit once and
  // crossed by more rays ends free, and end points at a voxel face, floats vs doubles).
  EXPECT_EQ(free_unknown, 0u);
  EXPECT_GE(double(agree) / double(both), 0.999);
  // Over the voxels either knows: measured 0.885, NOT the 0.99. The difference is
  // unknown (ours) / free (OctoMap), 11 % of the known voxels: OctoMap frees every voxel a ray's
  // centre line crosses before its end point; our solid frees a voxel only when its whole cube
  // lies in front of every reading of its footprint, so voxels just in front of a surface seen
  // at a grazing angle, and voxels at silhouettes whose footprint holds a pixel without a return
  // (unknown), stay in the solid (docs/range-scans.md).
  EXPECT_GE(fraction, 0.88);
  EXPECT_GT(double(unknown_free) / double(known - agree), 0.95);
#endif
}

}  // namespace
}  // namespace vdbscan
