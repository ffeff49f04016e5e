// Exactness against the dense rule (issue 3): voxel-centre testing on an N^3 partition of the
// dino's published box, recipe masks, pixel = floor(u/w + 0.5), projections outside the image
// keep the voxel, the 15 good views. The published dense counts are 533,882 (N = 128) and
// 4,271,117 (N = 256); the sparse engine in Centre mode must keep exactly the same voxels.
#include <gtest/gtest.h>

#include "support/dino_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/carve/dense_hull.h"
#include "vdbscan/carve/silhouette_evidence.h"

namespace vdbscan {
namespace {

void checkExact(int n, std::uint64_t expected) {
  VDBSCAN_REQUIRE_DATA(folder, "middlebury/dinoSparseRing");
  const test::Dino& dino = test::loadDino(folder);
  ASSERT_EQ(dino.P.size(), 15u);
  const openvdb::Coord res(n);
  const DenseHullResult dense = denseVisualHull(dino.masks, dino.P, dino.box_min, dino.box_max, res);
  EXPECT_EQ(dense.kept, expected);

  SilhouetteEvidence ev = SilhouetteEvidence::fromProjectionMatrices(dino.masks, dino.P, dino.names);
  const CarveVolume vol = CarveVolume::fromBoxResolution(
      openvdb::Vec3d(dino.box_min.x(), dino.box_min.y(), dino.box_min.z()),
      openvdb::Vec3d(dino.box_max.x(), dino.box_max.y(), dino.box_max.z()), res);
  CarveOptions opt;
  opt.voxel_test = VoxelTest::Centre;
  CarveSummary summary;
  auto grid = carve({&ev}, vol, opt, &summary);
  EXPECT_EQ(summary.kept_voxels, expected) << summary.fullReport();
  // Same set: equal counts and every dense voxel active in the sparse grid.
  auto acc = grid->getConstAccessor();
  std::uint64_t missing = 0;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        if (dense.at(i, j, k) && !acc.isValueOn(openvdb::Coord(i, j, k))) ++missing;
  EXPECT_EQ(missing, 0u);
  EXPECT_EQ(grid->activeVoxelCount(), dense.kept);
}

TEST(Exactness, DinoDenseRule128) { checkExact(128, 533882); }
TEST(Exactness, DinoDenseRule256) { checkExact(256, 4271117); }

}  // namespace
}  // namespace vdbscan
