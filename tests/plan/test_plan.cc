// View planning against ground truth: simulated range scans of the three-box `city` fused at
// low resolution, planned over with the fusion's own occlusion tags.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "support/test_support.h"
#include "vdbscan/fusion/fusion.h"
#include "vdbscan/geometry/ray_march.h"
#include "vdbscan/plan/plan.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

struct Fused {
  Mesh scene;
  FusionResult ws;
};

// Four views of the city from the default 30-degree ring, fused at 48 voxels.
const Fused& city() {
  static const Fused f = [] {
    Fused out;
    out.scene = makeScene("city");
    RangeScanOptions o;
    o.ring.views = 4;
    o.ring.width = 160;
    o.ring.height = 120;
    o.ring.focal_px = 150;
    FusionOptions fo;
    fo.resolution = 48;
    out.ws = fuseScans(simulateDepthScans(out.scene, o), fo);
    return out;
  }();
  return f;
}

TEST(PlanOptions, DefaultsAreValidAndBadFieldsAreNamed) {
  EXPECT_NO_THROW(PlanOptions{}.validate());
  PlanOptions o;
  o.breakdown_deg = 95;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("breakdown_deg"), std::string::npos);
  o = {};
  o.placement = Placement::Poses;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("poses"), std::string::npos);
  o = {};
  o.standoff_min = 1;
  o.standoff_max = 0.5;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("standoff_max"), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { planViews(FusionResult{}); }).find("solid"), std::string::npos);
}

TEST(PlanTargets, PatchesCoverEveryOcclusionFaceOnce) {
  const Fused& f = city();
  const double voxel = f.ws.solid->transform().voxelSize()[0];
  const auto targets = occlusionTargets(f.ws.mesh, 4 * voxel);
  ASSERT_FALSE(targets.empty());
  double area = 0;
  int faces = 0;
  for (const auto& t : targets) {
    area += t.area;
    faces += t.faces;
    EXPECT_NEAR(t.normal.norm(), 1.0, 1e-9);
  }
  int occlusion_faces = 0;
  for (int l : f.ws.mesh.quad_labels) occlusion_faces += l == static_cast<int>(SurfaceTag::Occlusion);
  for (int l : f.ws.mesh.triangle_labels) occlusion_faces += l == static_cast<int>(SurfaceTag::Occlusion);
  EXPECT_EQ(faces, occlusion_faces);
  EXPECT_NEAR(area, taggedArea(f.ws.mesh, SurfaceTag::Occlusion), 1e-9 * area);
}

TEST(PlanRays, TheMarchAgreesWithTheVoxelWalkOnTheFusedSolid) {
  // Every direction cell of a set of patches, over the real workspace (tiles from the engine).
  const Fused& f = city();
  const RayMarcher marcher(f.ws.solid, f.ws.labels->evalActiveVoxelBoundingBox());
  const double voxel = f.ws.solid->transform().voxelSize()[0];
  const auto targets = occlusionTargets(f.ws.mesh, 4 * voxel);
  int hits = 0, rays = 0;
  std::int64_t walk = 0, march = 0;
  for (std::size_t t = 0; t < targets.size(); t += 7) {
    const Eigen::Vector3d s = targets[t].centroid + 0.75 * voxel * targets[t].normal;
    for (int k = 0; k < 200; ++k) {
      const double z = 1.0 - 2.0 * (k + 0.5) / 200, r = std::sqrt(1 - z * z), a = 2.39996323 * k;
      const openvdb::Vec3d d(r * std::cos(a), r * std::sin(a), z);
      const MarchHit w = marcher.marchWorld({s.x(), s.y(), s.z()}, d, 10, MarchMode::VoxelWalk);
      const MarchHit h = marcher.marchWorld({s.x(), s.y(), s.z()}, d, 10, MarchMode::Hierarchical);
      ASSERT_EQ(w.hit, h.hit);
      if (w.hit) {
        ASSERT_EQ(w.voxel, h.voxel);
        ASSERT_EQ(w.t, h.t);
        ++hits;
      }
      ++rays;
      walk += w.cells;
      march += h.cells;
    }
  }
  EXPECT_GT(hits, rays / 10);
  EXPECT_LT(hits, rays);
  EXPECT_LE(march, walk);
}

TEST(Plan, TheFloorUnderTheCityIsUnreachableFromTheUpperHemisphere) {
  const Fused& f = city();
  PlanOptions o;
  o.elevation_min_deg = 0;
  PlanSummary s;
  const PlanResult r = planViews(f.ws, o, &s);
  ASSERT_FALSE(r.targets.empty());
  std::vector<bool> unreachable(r.targets.size(), false);
  for (int u : r.unreachable) unreachable[u] = true;
  // The floor of the solid under the boxes (below z = 0, facing down within 20 degrees) needs a
  // sensor under the horizon. All of its patches are reported, with their names.
  int down = 0;
  double down_area = 0;
  for (std::size_t t = 0; t < r.targets.size(); ++t) {
    if (r.targets[t].centroid.z() < 0 && r.targets[t].normal.z() < -std::cos(3.14159265358979 * 20 / 180)) {
      ++down;
      down_area += r.targets[t].area;
      EXPECT_TRUE(unreachable[t]) << r.targets[t].name << " n " << r.targets[t].normal.transpose() << " c "
                                  << r.targets[t].centroid.transpose() << " seen " << r.targets[t].seen_by;
    }
  }
  ASSERT_GT(down, 0);
  // The solid contains the boxes, so what lies under them is at least their footprint.
  double footprint = 0;
  for (const auto& tri : f.scene.triangles) {
    const Eigen::Vector3d n = (f.scene.vertices[tri[1]] - f.scene.vertices[tri[0]])
                                  .cross(f.scene.vertices[tri[2]] - f.scene.vertices[tri[0]]);
    if (n.z() < 0 && std::abs(n.normalized().z()) > 0.99) footprint += 0.5 * n.norm();
  }
  EXPECT_GE(s.unreachable_area, down_area - 1e-12);
  EXPECT_GE(down_area, footprint);
  const nlohmann::json j = r.toJson();
  ASSERT_EQ(j["unreachable"].size(), r.unreachable.size());
  EXPECT_EQ(j["unreachable"][0]["name"], r.targets[r.unreachable[0]].name);
  // From the whole sphere the downward patches can be seen.
  PlanSummary all;
  planViews(f.ws, PlanOptions{}, &all);
  EXPECT_LT(all.unreachable_area, 0.5 * down_area);
}

TEST(Plan, RankedViewsSeeWhatTheyPredictAlongExactRays) {
  // The lookup table answers for a direction cell; the exact ray from each patch to the chosen
  // sensor position agrees for at least 90 % of the predicted area.
  const Fused& f = city();
  PlanOptions o;
  o.elevation_min_deg = 0;
  o.views = 3;
  const PlanResult r = planViews(f.ws, o);
  ASSERT_EQ(r.views.size(), 3u);
  const RayMarcher marcher(f.ws.solid, f.ws.labels->evalActiveVoxelBoundingBox());
  const double voxel = f.ws.solid->transform().voxelSize()[0];
  double prev = 1e300;
  for (const auto& v : r.views) {
    EXPECT_GT(v.predicted_gain, 0);
    EXPECT_LE(v.predicted_gain, prev);  // greedy: gains never increase
    EXPECT_LE(v.predicted_gain, v.visible_area + 1e-15);
    prev = v.predicted_gain;
    double agree = 0;
    for (int t : v.targets) {
      const PlanTarget& tg = r.targets[t];
      const Eigen::Vector3d s = tg.centroid + 0.75 * voxel * tg.normal;
      const Eigen::Vector3d d = v.position - s;
      const MarchHit h = marcher.marchWorld({s.x(), s.y(), s.z()}, {d.x(), d.y(), d.z()}, d.norm());
      if (!h.hit) agree += tg.area;
    }
    EXPECT_GE(agree, 0.9 * v.visible_area) << "view " << v.rank;
  }
}

TEST(Plan, OneAndTwoThreadsGiveTheSameRankedViews) {
  const Fused& f = city();
  PlanOptions o;
  o.views = 4;
  o.parallelism.threads = 1;
  const PlanResult a = planViews(f.ws, o);
  o.parallelism.threads = 2;
  const PlanResult b = planViews(f.ws, o);
  ASSERT_EQ(a.views.size(), b.views.size());
  for (std::size_t k = 0; k < a.views.size(); ++k) {
    EXPECT_EQ(a.views[k].candidate, b.views[k].candidate);
    EXPECT_EQ(a.views[k].predicted_gain, b.views[k].predicted_gain);
    EXPECT_EQ(a.views[k].targets, b.views[k].targets);
  }
  EXPECT_EQ(a.unreachable, b.unreachable);
  EXPECT_EQ(a.toJson().dump(), b.toJson().dump());
}

TEST(Plan, RingAndPosePlacementsAndTheTransparentRule) {
  const Fused& f = city();
  PlanOptions o;
  o.placement = Placement::Ring;
  o.candidates = 12;
  o.elevation_min_deg = o.elevation_max_deg = 30;
  const PlanResult ring = planViews(f.ws, o);
  ASSERT_EQ(ring.candidates.size(), 12u);
  for (const auto& c : ring.candidates) EXPECT_GT(c.z(), 0);
  // A single pose inside the solid is inadmissible: nothing is reachable, and every patch is
  // reported so.
  o = {};
  o.placement = Placement::Poses;
  const openvdb::Vec3d inside = f.ws.solid->indexToWorld(f.ws.solid->tree().cbeginValueOn().getCoord());
  o.positions = {Eigen::Vector3d(inside[0], inside[1], inside[2])};
  PlanSummary s;
  const PlanResult poses = planViews(f.ws, o, &s);
  ASSERT_EQ(poses.candidates.size(), 1u);
  EXPECT_FALSE(poses.admissible[0]);
  EXPECT_EQ(s.admissible, 0u);
  EXPECT_TRUE(poses.views.empty());
  EXPECT_EQ(poses.unreachable.size(), poses.targets.size());
  EXPECT_NEAR(s.unreachable_area, taggedArea(f.ws.mesh, SurfaceTag::Occlusion), 1e-9);
  // Unknown space transparent: only Occupied voxels block, so at least as much is visible.
  PlanOptions blocks, transparent;
  transparent.unknown = UnknownSpace::Transparent;
  PlanSummary sb, st;
  planViews(f.ws, blocks, &sb);
  planViews(f.ws, transparent, &st);
  EXPECT_LE(st.unreachable_area, sb.unreachable_area);
}

// The plan volume is the same lookup as the candidates' scores at every cell of a grid over
// the placement region: no cell inside the solid is active, no value exceeds the total target
// area, 1 and 2 threads give the same grid, and a mask placement on the plan volume's own
// cells ranks first the cell of the largest value, with that value as its visible area
// (float rounding: 1e-6 relative), which exact rays confirm for 90 % of it.
TEST(Plan, PlanVolumeScoresEveryPositionAndAMaskPlacesOnIt) {
  const Fused& f = city();
  PlanOptions o;
  o.plan_volume_cells = 12;
  o.parallelism.threads = 1;
  PlanSummary s;
  const PlanResult r = planViews(f.ws, o, &s);
  ASSERT_TRUE(r.plan_volume);
  EXPECT_EQ(r.plan_volume->getName(), "plan_volume");
  ASSERT_GT(r.plan_volume->activeVoxelCount(), 0u);
  const openvdb::CoordBBox pb = r.plan_volume->evalActiveVoxelBoundingBox();
  EXPECT_GE(pb.min().x(), 0);
  EXPECT_LE(pb.max().x(), 11);
  auto inside = f.ws.solid->getConstAccessor();
  float best = 0;
  openvdb::Coord best_ijk;
  for (auto it = r.plan_volume->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d w = r.plan_volume->indexToWorld(it.getCoord());
    EXPECT_FALSE(inside.isValueOn(f.ws.solid->transform().worldToIndexNodeCentered(w)));
    EXPECT_GT(*it, 0.0f);
    EXPECT_LE(*it, s.target_area * (1 + 1e-6));
    if (*it > best) {
      best = *it;
      best_ijk = it.getCoord();
    }
  }
  o.parallelism.threads = 2;
  const PlanResult r2 = planViews(f.ws, o);
  ASSERT_EQ(r2.plan_volume->activeVoxelCount(), r.plan_volume->activeVoxelCount());
  auto acc2 = r2.plan_volume->getConstAccessor();
  for (auto it = r.plan_volume->cbeginValueOn(); it; ++it) EXPECT_EQ(acc2.getValue(it.getCoord()), *it);

  // The plan volume's active cells as a placement mask.
  auto mask = openvdb::BoolGrid::create(false);
  mask->setTransform(r.plan_volume->transform().copy());
  for (auto it = r.plan_volume->cbeginValueOn(); it; ++it) mask->tree().setValueOn(it.getCoord(), true);
  PlanOptions m;
  m.placement = Placement::Mask;
  m.placement_mask = mask;
  m.views = 1;
  const PlanResult rm = planViews(f.ws, m);
  ASSERT_EQ(rm.candidates.size(), r.plan_volume->activeVoxelCount());
  ASSERT_EQ(rm.views.size(), 1u);
  EXPECT_NEAR(rm.views[0].visible_area, best, 1e-6 * best);
  const openvdb::Vec3d bw = r.plan_volume->indexToWorld(best_ijk);
  // Ties of the largest value go to the lower candidate index; the chosen cell has the value.
  const openvdb::Coord chosen = r.plan_volume->transform().worldToIndexNodeCentered(
      openvdb::Vec3d(rm.views[0].position.x(), rm.views[0].position.y(), rm.views[0].position.z()));
  EXPECT_EQ(r.plan_volume->tree().getValue(chosen), best) << bw;
  const RayMarcher marcher(f.ws.solid, f.ws.labels->evalActiveVoxelBoundingBox());
  const double voxel = f.ws.solid->transform().voxelSize()[0];
  double agree = 0;
  for (int t : rm.views[0].targets) {
    const PlanTarget& tg = rm.targets[t];
    const Eigen::Vector3d st = tg.centroid + 0.75 * voxel * tg.normal;
    const Eigen::Vector3d d = rm.views[0].position - st;
    if (!marcher.marchWorld({st.x(), st.y(), st.z()}, {d.x(), d.y(), d.z()}, d.norm()).hit) agree += tg.area;
  }
  EXPECT_GE(agree, 0.9 * rm.views[0].visible_area);

  // One mask voxel: one candidate, at its centre.
  auto one = openvdb::BoolGrid::create(false);
  one->setTransform(openvdb::math::Transform::createLinearTransform(0.01));
  one->tree().setValueOn(openvdb::Coord(30, -20, 40), true);
  m.placement_mask = one;
  const PlanResult r1 = planViews(f.ws, m);
  ASSERT_EQ(r1.candidates.size(), 1u);
  EXPECT_LT((r1.candidates[0] - Eigen::Vector3d(0.30, -0.20, 0.40)).norm(), 1e-12);

  PlanOptions bad;
  bad.placement = Placement::Mask;
  EXPECT_NE(test::inputErrorOf([&] { bad.validate(); }).find("placement mask"), std::string::npos);
  bad = {};
  bad.plan_volume_cells = 1;
  EXPECT_NE(test::inputErrorOf([&] { bad.validate(); }).find("plan_volume_cells"), std::string::npos);
}

}  // namespace
// The sample-density weight against its closed form: head-on from the reference distance 1,
// half the density at 60 degrees, a quarter at twice the distance, none from behind.
TEST(PlanScore, SampleDensityWeightIsCosineOverDistanceSquared) {
  PlanTarget t;
  t.centroid = Eigen::Vector3d(1, 2, 3);
  t.normal = Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(sampleDensityWeight(t, t.centroid + Eigen::Vector3d(0, 0, 2), 2.0), 1.0, 1e-15);
  const double s60 = std::sin(M_PI / 3), c60 = std::cos(M_PI / 3);
  EXPECT_NEAR(sampleDensityWeight(t, t.centroid + 2 * Eigen::Vector3d(s60, 0, c60), 2.0), 0.5, 1e-15);
  EXPECT_NEAR(sampleDensityWeight(t, t.centroid + Eigen::Vector3d(0, 0, 4), 2.0), 0.25, 1e-15);
  EXPECT_EQ(sampleDensityWeight(t, t.centroid - Eigen::Vector3d(0, 0, 1), 2.0), 0.0);
}

// Density scoring ranks by expected samples: of two poses in the same direction from the box
// centre, the farther one sees more area and the nearer one more samples. Each view's score is
// the sum of its new patches' area x weight, recomputed here from the targets.
TEST(PlanScore, DensityPrefersTheNearerOfTwoPosesThatSeeTheSame) {
  const Fused& f = city();
  PlanOptions o;
  o.views = 1;
  o.parallelism.threads = 1;
  const PlanResult first = planViews(f.ws, o);
  ASSERT_EQ(first.views.size(), 1u);
  // The best sphere position and the same direction 1.25x farther from the box centre, the
  // farther one first; both aim at the centre, so the patches' directions are nearly equal.
  const Eigen::Vector3d c = first.look_at, p = first.views[0].position;
  PlanOptions poses = o;
  poses.placement = Placement::Poses;
  poses.positions = {c + 1.25 * (p - c), p};
  poses.fov_deg = 60;  // both keep every patch in view
  const PlanResult area = planViews(f.ws, poses);
  poses.score = PlanScore::Density;
  const PlanResult density = planViews(f.ws, poses);
  ASSERT_EQ(area.views.size(), 1u);
  ASSERT_EQ(density.views.size(), 1u);
  EXPECT_EQ(density.views[0].candidate, 1);
  double expected = 0;
  for (int t : density.views[0].targets)
    expected += density.targets[t].area * sampleDensityWeight(density.targets[t], p, density.radius);
  EXPECT_NEAR(density.views[0].score, expected, 1e-12 * expected);
  EXPECT_EQ(area.views[0].score, area.views[0].predicted_gain);
  // The farther pose keeps more of the city in its cone and wins on area; the nearer one gives
  // (1.25)^2 = 1.56x the samples per unit area and wins on density.
  EXPECT_EQ(area.views[0].candidate, 0);
  EXPECT_GT(area.views[0].visible_area, density.views[0].visible_area);
}

// Per-target plan volumes: with every target requested, the plan volume at each cell is the
// sum of the per-target volumes there (float rounding, 1e-5 relative), each per-target value
// is that target's area, and an unknown name is refused by name.
TEST(Plan, PerTargetPlanVolumesSumToThePlanVolume) {
  const Fused& f = city();
  PlanOptions o;
  o.plan_volume_cells = 8;
  const PlanResult probe = planViews(f.ws, o);
  for (const auto& t : probe.targets) o.plan_volume_targets.push_back(t.name);
  const PlanResult r = planViews(f.ws, o);
  ASSERT_EQ(r.target_plan_volumes.size(), r.targets.size());
  std::map<openvdb::Coord, double> sum;
  for (std::size_t k = 0; k < r.targets.size(); ++k) {
    const auto& g = r.target_plan_volumes[k];
    EXPECT_EQ(g->getName(), "plan_volume_" + r.targets[k].name);
    EXPECT_EQ(g->transform(), r.plan_volume->transform());
    for (auto it = g->cbeginValueOn(); it; ++it) {
      EXPECT_NEAR(*it, r.targets[k].area, 1e-6 * r.targets[k].area);
      sum[it.getCoord()] += *it;
    }
  }
  ASSERT_EQ(sum.size(), r.plan_volume->activeVoxelCount());
  auto acc = r.plan_volume->getConstAccessor();
  for (const auto& [ijk, v] : sum) EXPECT_NEAR(acc.getValue(ijk), v, 1e-5 * v);
  o.plan_volume_targets = {"target_999999"};
  EXPECT_NE(test::inputErrorOf([&] { planViews(f.ws, o); }).find("target_999999"), std::string::npos);
  PlanOptions no_volume;
  no_volume.plan_volume_targets = {"target_000"};
  EXPECT_NE(test::inputErrorOf([&] { no_volume.validate(); }).find("plan_volume_cells"), std::string::npos);
}

}  // namespace vdbscan
