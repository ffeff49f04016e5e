// The carving engine's seed: carving inside an existing solid keeps exactly what carving from
// the box with all the evidence together keeps, never asks a view about space the seed does not
// hold, and is thread-count independent.
#include <gtest/gtest.h>
#include <openvdb/tools/Count.h>

#include <random>

#include "support/test_support.h"
#include "vdbscan/carve/carving_engine.h"

namespace vdbscan {
namespace {

/// One view: the voxels whose centre lies in a ball (index space) are kept, the others carved.
/// Exact for boxes: Empty when the box's nearest point is outside the ball, Full when its
/// farthest corner is inside.
class BallEvidence : public Evidence {
 public:
  BallEvidence(openvdb::Vec3d centre, double radius) : c_(centre), r_(radius) {}
  std::string name() const override { return "ball"; }
  int viewCount() const override { return 1; }
  void bind(const EvidenceFrame&) override {}
  Classification classifyBox(int, const openvdb::CoordBBox& box, EvidenceState*) const override {
    double near2 = 0, far2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double lo = box.min()[a], hi = box.max()[a];
      const double d = c_[a] < lo ? lo - c_[a] : (c_[a] > hi ? c_[a] - hi : 0.0);
      const double f = std::max(std::abs(c_[a] - lo), std::abs(c_[a] - hi));
      near2 += d * d;
      far2 += f * f;
    }
    if (near2 > r_ * r_) return {Verdict::Empty, true};
    if (far2 <= r_ * r_) return {Verdict::Full, true};
    return {Verdict::Split, true};
  }
  Classification classifyVoxel(int, const openvdb::Coord& ijk, EvidenceState*) const override {
    const double d2 = (openvdb::Vec3d(ijk.asVec3d()) - c_).lengthSqr();
    return {d2 <= r_ * r_ ? Verdict::Full : Verdict::Empty, true};
  }

 private:
  openvdb::Vec3d c_;
  double r_;
};

/// Never carves anything; with `split_boxes` it never decides a box either, so the engine
/// descends everywhere down to single voxels (and asks the seed about every block on the way).
class NothingEvidence : public Evidence {
 public:
  explicit NothingEvidence(bool split_boxes) : split_(split_boxes) {}
  std::string name() const override { return "nothing"; }
  int viewCount() const override { return 1; }
  void bind(const EvidenceFrame&) override {}
  Classification classifyBox(int, const openvdb::CoordBBox&, EvidenceState*) const override {
    return {split_ ? Verdict::Split : Verdict::Full, true};
  }
  Classification classifyVoxel(int, const openvdb::Coord&, EvidenceState*) const override {
    return {Verdict::Full, true};
  }

 private:
  bool split_;
};

CarveVolume unitVolume(int n) {
  return CarveVolume::fromBoxResolution(openvdb::Vec3d(0), openvdb::Vec3d(n), openvdb::Coord(n));
}

/// Active voxels of `a` not in `b` plus those of `b` not in `a`.
openvdb::Index64 symmetricDifference(const openvdb::BoolTree& a, const openvdb::BoolTree& b) {
  openvdb::BoolTree x(a), y(b);
  x.topologyDifference(b);
  y.topologyDifference(a);
  return x.activeVoxelCount() + y.activeVoxelCount();
}

TEST(CarvingEngineSeed, CarvingASeedEqualsCarvingWithAllTheEvidenceAtOnce) {
  const int n = 200;
  BallEvidence a(openvdb::Vec3d(90, 100, 100), 70), b(openvdb::Vec3d(130, 95, 105), 60);
  CarveOptions opt;
  CarveSummary both_summary, seeded_summary;
  const auto both = carve({&a, &b}, unitVolume(n), opt, &both_summary);
  const auto first = carve({&a}, unitVolume(n), opt);
  CarveVolume from_first = CarveVolume::fromSolid(*first);
  EXPECT_EQ(from_first.index_box, first->evalActiveVoxelBoundingBox());
  const auto seeded = carve({&b}, from_first, opt, &seeded_summary);
  ASSERT_GT(both->activeVoxelCount(), 100000u);
  EXPECT_EQ(symmetricDifference(both->tree(), seeded->tree()), 0u);
  EXPECT_EQ(seeded_summary.kept_voxels, both_summary.kept_voxels);
  EXPECT_GT(seeded_summary.outside_seed, 0u);
  // The seed's voxels are never re-tested by the first ball; only b is asked, and only where
  // the seed is.
  EXPECT_LT(seeded_summary.box_view_tests + seeded_summary.voxel_view_tests,
            both_summary.box_view_tests + both_summary.voxel_view_tests);
  EXPECT_EQ(seeded->getName(), "solid");
  EXPECT_EQ(seeded->transform(), first->transform());
}

TEST(CarvingEngineSeed, AnySeedIsReproducedExactlyWhenNoViewCarves) {
  // Tiles, dense and sparse leaves, lone voxels, and a part outside the working box.
  openvdb::BoolGrid::Ptr seed = openvdb::BoolGrid::create(false);
  seed->tree().sparseFill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(127)), true, true);  // a tile
  seed->tree().sparseFill(openvdb::CoordBBox(openvdb::Coord(130, 5, 9), openvdb::Coord(170, 44, 61)), true,
                          true);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> u(-20, 300);
  for (int i = 0; i < 20000; ++i) seed->tree().setValueOn(openvdb::Coord(u(rng), u(rng), u(rng)), true);
  const openvdb::CoordBBox box(openvdb::Coord(2, -7, 1), openvdb::Coord(260, 250, 233));
  CarveVolume vol;
  vol.transform = openvdb::math::Transform::createLinearTransform(0.5);
  vol.index_box = box;
  vol.seed = seed->treePtr();
  openvdb::BoolTree expected(seed->tree());
  openvdb::BoolTree clip(false);
  clip.sparseFill(box, true, true);
  expected.topologyIntersection(clip);
  for (bool split : {false, true}) {
    NothingEvidence nothing(split);
    for (int threads : {1, 2}) {
      for (int voxel_block : {1, 4}) {
        CarveOptions opt;
        opt.parallelism.threads = threads;
        opt.voxel_block = voxel_block;
        CarveSummary s;
        const auto got = carve({&nothing}, vol, opt, &s);
        EXPECT_EQ(symmetricDifference(got->tree(), expected), 0u)
            << "split " << split << ", " << threads << " threads, voxel_block " << voxel_block;
        EXPECT_EQ(s.kept_voxels, expected.activeVoxelCount());
        // Descending everywhere, the seed drops most blocks before any view is asked: the
        // voxels tested one by one are at most the seed's (20,000 lone voxels, the 128^3 tile
        // is split too and its voxels are all tested).
        if (split) {
          EXPECT_GT(s.outside_seed, 100000u);
          EXPECT_LE(s.voxels_tested, expected.activeVoxelCount());
        }
      }
    }
  }
}

TEST(CarvingEngineSeed, SerialAndParallelSeededCarvesAreIdentical) {
  BallEvidence a(openvdb::Vec3d(60, 70, 64), 50), b(openvdb::Vec3d(80, 64, 60), 45);
  const auto first = carve({&a}, unitVolume(160));
  CarveOptions one, two;
  one.parallelism.threads = 1;
  two.parallelism.threads = 2;
  const auto s1 = carve({&b}, CarveVolume::fromSolid(*first), one);
  const auto s2 = carve({&b}, CarveVolume::fromSolid(*first), two);
  EXPECT_EQ(symmetricDifference(s1->tree(), s2->tree()), 0u);
  EXPECT_EQ(s1->tree().leafCount(), s2->tree().leafCount());
  EXPECT_EQ(s1->tree().activeTileCount(), s2->tree().activeTileCount());
}

// The focus: only its voxels may be carved, and blocks without one are kept without asking any
// view. Carving ball b inside the seed of ball a with a random focus keeps exactly the seed
// minus (focus voxels outside b), in 1 and 2 threads.
TEST(CarvingEngineFocus, OnlyFocusVoxelsAreCarvedAndOnlyTheyAreAsked) {
  BallEvidence a(openvdb::Vec3d(60, 70, 64), 50), b(openvdb::Vec3d(80, 64, 60), 45);
  const auto first = carve({&a}, unitVolume(160));
  auto focus = std::make_shared<openvdb::BoolTree>(false);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> u(0, 159);
  for (int i = 0; i < 30000; ++i) focus->setValueOn(openvdb::Coord(u(rng), u(rng), u(rng)), true);
  // Expected: seed minus the focus voxels that b carves (centre outside b).
  openvdb::BoolTree expected(first->tree()), carved(false);
  for (auto it = focus->cbeginValueOn(); it; ++it) {
    if (b.classifyVoxel(0, it.getCoord(), nullptr).verdict == Verdict::Empty)
      carved.setValueOn(it.getCoord());
  }
  expected.topologyDifference(carved);
  ASSERT_GT(carved.activeVoxelCount(), 1000u);
  for (int threads : {1, 2}) {
    CarveVolume vol = CarveVolume::fromSolid(*first);
    vol.focus = focus;
    CarveOptions opt;
    opt.parallelism.threads = threads;
    CarveSummary s;
    const auto got = carve({&b}, vol, opt, &s);
    EXPECT_EQ(symmetricDifference(got->tree(), expected), 0u) << threads << " threads";
    EXPECT_GT(s.outside_focus, 0u);
    // Single voxels asked: only focus voxels inside the seed.
    EXPECT_LE(s.voxel_view_tests, focus->activeVoxelCount());
  }
}

TEST(CarvingEngineSeed, AnEmptySeedIsAnInputError) {
  openvdb::BoolGrid::Ptr empty = openvdb::BoolGrid::create(false);
  empty->setName("solid");
  EXPECT_NE(test::inputErrorOf([&] { CarveVolume::fromSolid(*empty); }).find("no active voxel"),
            std::string::npos);
}

}  // namespace
}  // namespace vdbscan
