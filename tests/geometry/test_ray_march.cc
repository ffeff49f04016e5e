// The hierarchical ray march (empty nodes and tiles in one step) returns the same first hit as
// the plain Amanatides–Woo voxel walk on every ray of a set that includes rays lying in node
// faces, through node corners and along tile edges; the walk itself is checked against dense
// sampling of the ray.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "vdbscan/geometry/ray_march.h"

namespace vdbscan {
namespace {

// Voxels, leaf-level tiles (8^3), an upper-level tile (128^3) and far-apart voxels (so rays
// cross absent root children).
openvdb::BoolGrid::Ptr testGrid() {
  auto grid = openvdb::BoolGrid::create(false);
  auto& tree = grid->tree();
  tree.addTile(2, openvdb::Coord(128, 0, 0), true, true);    // voxels [128, 256) x [0, 128)^2
  tree.addTile(2, openvdb::Coord(0, 0, 128), false, false);  // an inactive tile
  tree.addTile(1, openvdb::Coord(16, 16, 16), true, true);   // [16, 24)^3
  tree.addTile(1, openvdb::Coord(40, 8, 64), true, true);
  tree.addTile(1, openvdb::Coord(-64, -8, 24), true, true);
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> c(-100, 120);
  for (int i = 0; i < 400; ++i) tree.setValueOn(openvdb::Coord(c(rng), c(rng), c(rng)), true);
  tree.setValueOn(openvdb::Coord(4100, 5, 5), true);
  tree.setValueOn(openvdb::Coord(-4200, 7, 7), true);
  return grid;
}

struct TestRay {
  openvdb::Vec3d o, d;
};

std::vector<TestRay> testRays() {
  std::vector<TestRay> rays;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-150, 270), s(-1, 1);
  for (int i = 0; i < 3000; ++i) rays.push_back({{u(rng), u(rng), u(rng)}, {s(rng), s(rng), s(rng)}});
  // Grazing: in the faces of leaves and nodes (index x.5 is a cell boundary), along their edges,
  // through their corners, axis-parallel and diagonal.
  for (int k = -2; k <= 34; ++k) {
    const double b = 8.0 * k - 0.5;
    rays.push_back({{-300, b, 20}, {1, 0, 0}});
    rays.push_back({{-300, b, b}, {1, 0, 0}});
    rays.push_back({{20, -300, b}, {0, 1, 0}});
    rays.push_back({{b, b, -300}, {0, 0, 1}});
    rays.push_back({{-300, -300 + b + 300.0, b}, {1, 1, 0}});
    rays.push_back({{b - 200, b - 200, b - 200}, {1, 1, 1}});
    rays.push_back({{b + 200, b - 200, 17}, {-1, 1, 0}});
    rays.push_back({{127.5, b, -300}, {0, 0, 1}});
    rays.push_back({{255.5, 127.5, b}, {-1, 0, 0}});
    rays.push_back({{b, 127.5, 127.5}, {1, -1e-9, 1e-9}});
  }
  // Long rays through absent root children to the far voxels.
  rays.push_back({{-5000, 7, 7}, {1, 0, 0}});
  rays.push_back({{5000, 5, 5}, {-1, 0, 0}});
  rays.push_back({{0, 5, 5}, {1, 0, 0}});
  return rays;
}

TEST(RayMarch, HierarchicalAgreesWithTheVoxelWalkOnEveryRay) {
  auto grid = testGrid();
  const RayMarcher marcher(
      grid, openvdb::CoordBBox(openvdb::Coord(-4300, -300, -300), openvdb::Coord(4300, 400, 400)));
  int hits = 0, grazing_hits = 0;
  std::int64_t walk_cells = 0, march_cells = 0;
  const auto rays = testRays();
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const auto& r = rays[i];
    const MarchHit w = marcher.marchIndex(r.o, r.d, 0, 1e5, MarchMode::VoxelWalk);
    const MarchHit h = marcher.marchIndex(r.o, r.d, 0, 1e5, MarchMode::Hierarchical);
    ASSERT_EQ(w.hit, h.hit) << "ray " << i << " " << r.o << " " << r.d;
    if (!w.hit) continue;
    ASSERT_EQ(w.voxel, h.voxel) << "ray " << i << " " << r.o << " " << r.d;
    ASSERT_EQ(w.t, h.t) << "ray " << i;
    EXPECT_TRUE(grid->tree().isValueOn(w.voxel));
    ++hits;
    if (i >= 3000) ++grazing_hits;
    walk_cells += w.cells;
    march_cells += h.cells;
  }
  EXPECT_GT(hits, 300);
  EXPECT_GT(grazing_hits, 80);
  // The far voxels are found across 4000 voxels of absent nodes.
  const MarchHit far = marcher.marchIndex({-5000, 7, 7}, {1, 0, 0}, 0, 1e5);
  ASSERT_TRUE(far.hit);
  EXPECT_EQ(far.voxel, openvdb::Coord(-4200, 7, 7));
  EXPECT_LT(far.cells, 20);
  EXPECT_LT(march_cells * 5, walk_cells) << "the march should visit far fewer cells";
}

TEST(RayMarch, TheWalkFindsTheFirstActiveVoxelAlongTheRay) {
  // Ground truth by dense sampling (1/64 voxel) of rays that do not graze: no active voxel
  // before the hit, the hit's cube is on the ray, and no hit means none on the whole ray.
  auto grid = testGrid();
  const RayMarcher marcher(grid, openvdb::CoordBBox(openvdb::Coord(-300), openvdb::Coord(400)));
  const auto& tree = grid->tree();
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-150, 270), s(-1, 1);
  for (int i = 0; i < 200; ++i) {
    openvdb::Vec3d o(u(rng), u(rng), u(rng)), d(s(rng), s(rng), s(rng));
    d.normalize();
    const MarchHit w = marcher.marchIndex(o, d, 0, 300, MarchMode::VoxelWalk);
    const double end = w.hit ? w.t - 1e-6 : 300;
    for (double t = 0; t < end; t += 1.0 / 64) {
      const openvdb::Vec3d p = o + t * d;
      const openvdb::Coord c(int(std::floor(p[0] + 0.5)), int(std::floor(p[1] + 0.5)),
                             int(std::floor(p[2] + 0.5)));
      if (!marcher.bounds().isInside(c)) continue;
      ASSERT_FALSE(tree.isValueOn(c)) << "ray " << i << " passes active " << c << " at t " << t;
    }
    if (w.hit) {
      const openvdb::Vec3d p = o + (w.t + 1e-6) * d;
      for (int a = 0; a < 3; ++a) EXPECT_NEAR(p[a], w.voxel[a], 0.5 + 1e-5) << "ray " << i;
    }
  }
}

TEST(RayMarch, WorldRaysUseTheGridTransformAndTheMaximumDistance) {
  auto grid = openvdb::BoolGrid::create(false);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
  grid->tree().setValueOn(openvdb::Coord(40, 0, 0), true);  // world x in [9.875, 10.125)
  const RayMarcher marcher(grid, openvdb::CoordBBox(openvdb::Coord(-100), openvdb::Coord(100)));
  const MarchHit h = marcher.marchWorld({0, 0, 0}, {2, 0, 0}, 20);
  ASSERT_TRUE(h.hit);
  EXPECT_EQ(h.voxel, openvdb::Coord(40, 0, 0));
  EXPECT_NEAR(h.t, 9.875, 1e-12);  // world distance to the voxel's face
  EXPECT_FALSE(marcher.marchWorld({0, 0, 0}, {1, 0, 0}, 9.8).hit);
  EXPECT_FALSE(marcher.marchWorld({0, 0, 0}, {-1, 0, 0}, 20).hit);
  EXPECT_FALSE(marcher.marchWorld({0, 0, 0}, {0, 0, 0}, 20).hit);
}

}  // namespace
}  // namespace vdbscan
