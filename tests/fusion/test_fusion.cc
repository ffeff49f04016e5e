// Range-scan fusion against ground truth: simulated depth cameras, laser stripe scanners and
// line scanners on a turntable around a sphere and the three-box `city` (which hides parts of
// itself), fused on the carving engine. The checks are parameterised over the sensor model.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>

#include "support/test_support.h"
#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/fusion/fusion.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/io/range_io.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

/// Voxels active in `a` and not in `b`.
openvdb::Index64 onlyIn(const openvdb::BoolGrid& a, const openvdb::BoolGrid& b) {
  auto d = a.deepCopy();
  d->tree().voxelizeActiveTiles();
  d->tree().topologyDifference(b.tree());
  return d->activeVoxelCount();
}

/// Voxels where two label grids differ (active values compared over both).
openvdb::Index64 labelDifferences(const openvdb::Int32Grid& a, const openvdb::Int32Grid& b) {
  openvdb::Index64 n = 0;
  auto ba = b.getConstAccessor();
  auto aa = a.getConstAccessor();
  for (auto it = a.cbeginValueOn(); it; ++it) {
    for (auto c = it.getBoundingBox().begin(); c; ++c) n += ba.getValue(*c) != *it;
  }
  for (auto it = b.cbeginValueOn(); it; ++it) {
    for (auto c = it.getBoundingBox().begin(); c; ++c) n += !aa.isValueOn(*c);
  }
  return n;
}

/// Distance from `p` to the surface of an axis-aligned box (0 on it, positive inside too).
double boxSurfaceDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d c = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
  const Eigen::Vector3d q = (p - c).cwiseAbs() - h;
  const double outside = q.cwiseMax(0.0).norm();
  const double inside = std::min(q.maxCoeff(), 0.0);
  return std::abs(outside + inside);
}

/// The imaged recall each sensor must reach (solid, or with the TSDF). Measured with the solid:
/// depth camera 0.742 / 0.693 (sphere / city), stripe 0.639 / 0.640, line 0.988 / 0.639; with
/// the TSDF 0.997 or more for all.
double minimumRecall(const std::string& scene, RangeModel sensor, bool tsdf) {
  if (tsdf) return 0.99;
  if (sensor == RangeModel::Pinhole) return scene == "sphere" ? 0.72 : 0.67;
  if (sensor == RangeModel::Line && scene == "sphere") return 0.97;
  return 0.62;
}

struct Scene {
  std::string name;
  Mesh mesh;
  std::vector<DepthImage> scans;
};

/// `profiles`: of a line scan (0 = the simulator's 720, a full revolution).
Scene simulate(const std::string& name, int views, RangeModel sensor = RangeModel::Pinhole,
               int profiles = 0) {
  Scene s{name, makeScene(name), {}};
  RangeScanOptions o;
  o.ring.views = views;
  o.sensor = sensor;
  if (profiles > 0) o.line_profiles = profiles;
  s.scans = simulateRangeScans(s.mesh, o);
  return s;
}

std::string sensorName(RangeModel m) { return toString(m); }

FusionOptions fusionOptions(int threads) {
  FusionOptions o;
  o.resolution = 64;
  o.parallelism.threads = threads;
  return o;
}

/// Every voxel whose centre is inside the true object is in the solid.
void expectContainsObject(const Scene& s, const openvdb::BoolGrid& solid) {
  const RayCaster caster(s.mesh);
  const Eigen::AlignedBox3d b = caster.bounds();
  const openvdb::math::Transform& x = solid.transform();
  const openvdb::Coord lo = x.worldToIndexCellCentered(openvdb::Vec3d(b.min().x(), b.min().y(), b.min().z()));
  const openvdb::Coord hi = x.worldToIndexCellCentered(openvdb::Vec3d(b.max().x(), b.max().y(), b.max().z()));
  auto acc = solid.getConstAccessor();
  std::size_t inside = 0, missing = 0;
  for (auto it = openvdb::CoordBBox(lo, hi).begin(); it; ++it) {
    const openvdb::Vec3d w = x.indexToWorld(*it);
    if (!caster.contains(Eigen::Vector3d(w[0], w[1], w[2]))) continue;
    ++inside;
    missing += !acc.isValueOn(*it);
  }
  EXPECT_GT(inside, 1000u) << s.name;
  EXPECT_EQ(missing, 0u) << s.name << ": object voxels carved, of " << inside;
}

/// Distance of each imaged face's centroid to the true surface, in voxels.
std::vector<double> imagedFaceDistances(const Scene& s, const Mesh& mesh, double voxel) {
  auto dist = [&](const Eigen::Vector3d& p) {
    if (s.name == "sphere") return std::abs(p.norm() - 0.05);
    double d = 1e300;
    const Eigen::AlignedBox3d boxes[3] = {
        {Eigen::Vector3d(-0.06, -0.02, 0.0), Eigen::Vector3d(-0.02, 0.02, 0.08)},
        {Eigen::Vector3d(0.00, -0.01, 0.0), Eigen::Vector3d(0.05, 0.04, 0.05)},
        {Eigen::Vector3d(-0.03, -0.06, 0.0), Eigen::Vector3d(0.03, -0.04, 0.03)}};
    for (const auto& b : boxes) d = std::min(d, boxSurfaceDistance(p, b.min(), b.max()));
    return d;
  };
  std::vector<double> out;
  for (std::size_t f = 0; f < mesh.quads.size(); ++f) {
    if (mesh.quad_labels[f] != static_cast<int>(SurfaceTag::Imaged)) continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) c += 0.25 * mesh.vertices[mesh.quads[f][k]];
    out.push_back(dist(c) / voxel);
  }
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    if (mesh.triangle_labels[f] != static_cast<int>(SurfaceTag::Imaged)) continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) c += mesh.vertices[mesh.triangles[f][k]] / 3.0;
    out.push_back(dist(c) / voxel);
  }
  return out;
}

/// Imaged recall: the fraction of the true surface points the scans read (every 3rd pixel of
/// every scan: the simulator's exact ray hits) whose nearest face centroid of `mesh` is tagged
/// imaged (a point with no face centroid within two voxels counts as not imaged).
double imagedRecall(const Scene& s, const Mesh& mesh, double voxel) {
  std::map<std::array<long, 3>, std::vector<std::pair<Eigen::Vector3d, bool>>> cells;
  auto key = [&](const Eigen::Vector3d& p) {
    return std::array<long, 3>{std::lround(std::floor(p.x() / voxel)), std::lround(std::floor(p.y() / voxel)),
                               std::lround(std::floor(p.z() / voxel))};
  };
  const int imaged = static_cast<int>(SurfaceTag::Imaged);
  for (std::size_t f = 0; f < mesh.quads.size(); ++f) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) c += 0.25 * mesh.vertices[mesh.quads[f][k]];
    cells[key(c)].push_back({c, mesh.quad_labels[f] == imaged});
  }
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) c += mesh.vertices[mesh.triangles[f][k]] / 3.0;
    cells[key(c)].push_back({c, mesh.triangle_labels[f] == imaged});
  }
  std::size_t points = 0, hits = 0;
  for (const DepthImage& scan : s.scans) {
    for (int j = 0; j < scan.height(); j += 3) {
      for (int i = 0; i < scan.width(); i += 3) {
        if (!(scan.at(i, j) > 0)) continue;
        const Eigen::Vector3d p = scan.point(i, j, scan.at(i, j));
        const auto k = key(p);
        double best = 4 * voxel * voxel;
        bool tag = false;
        for (long dz = -2; dz <= 2; ++dz) {
          for (long dy = -2; dy <= 2; ++dy) {
            for (long dx = -2; dx <= 2; ++dx) {
              const auto it = cells.find({k[0] + dx, k[1] + dy, k[2] + dz});
              if (it == cells.end()) continue;
              for (const auto& [c, t] : it->second) {
                const double d2 = (c - p).squaredNorm();
                if (d2 < best) {
                  best = d2;
                  tag = t;
                }
              }
            }
          }
        }
        ++points;
        hits += tag;
      }
    }
  }
  return points ? double(hits) / double(points) : 0.0;
}

/// A scene and a sensor model.
class FusionScenes : public ::testing::TestWithParam<std::tuple<std::string, RangeModel>> {
 protected:
  std::string scene() const { return std::get<0>(GetParam()); }
  RangeModel sensor() const { return std::get<1>(GetParam()); }
  std::string label() const { return scene() + " (" + sensorName(sensor()) + ")"; }
};
/// The depth camera only (point clouds, the no-return study).
class FusionDepthScenes : public ::testing::TestWithParam<std::string> {};

/// The scenes' fusion options: the object's bounds and a margin as the working volume (the
/// bottoms are never in view, so the bounds of the returns would cut them off), and the
/// paper's setting: the simulated background is empty, so a pixel with no return saw free
/// space (up to a range beyond the working box). With NoReturn::Unknown the occlusion area can
/// grow (see FusionScenes.UnknownNoReturnShrinksTheUnknownVolume).
FusionOptions sceneOptions(const Scene& s) {
  FusionOptions o = fusionOptions(2);
  const Eigen::AlignedBox3d b = s.mesh.bounds();
  const Eigen::Vector3d pad = 0.1 * b.sizes();
  for (int a = 0; a < 3; ++a) {
    o.box_min[a] = b.min()[a] - pad[a];
    o.box_max[a] = b.max()[a] + pad[a];
  }
  o.range.no_return = NoReturn::Free;
  o.range.max_range = 10;
  return o;
}

/// Every edge of the mesh is shared by exactly two faces, each way once (closed, oriented).
void expectClosed(const Mesh& m) {
  std::map<std::pair<int, int>, int> edges;
  auto add = [&](int a, int b) { ++edges[{a, b}]; };
  for (const auto& q : m.quads)
    for (int k = 0; k < 4; ++k) add(q[k], q[(k + 1) % 4]);
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) add(t[k], t[(k + 1) % 3]);
  std::size_t bad = 0;
  for (const auto& [e, n] : edges) {
    const auto back = edges.find({e.second, e.first});
    bad += n != 1 || back == edges.end() || back->second != 1;
  }
  EXPECT_GT(edges.size(), 1000u);
  EXPECT_EQ(bad, 0u) << "edges not shared by exactly two faces, of " << edges.size();
}

TEST_P(FusionScenes, ContainsObjectImagedFacesNearSurfaceAndViewsAccumulate) {
  const Scene s = simulate(scene(), 8, sensor());
  SCOPED_TRACE(label());
  const FusionOptions o = sceneOptions(s);
  FusionSummary sum;
  const FusionResult r = fuseScans(s.scans, o, &sum);
  expectContainsObject(s, *r.solid);

  // Something was carved by every scan of the ring and the labels add up.
  ASSERT_EQ(sum.scans.size(), 8u);
  EXPECT_GT(sum.scans[0].voxels_carved, sum.volume_voxels / 50);
  EXPECT_EQ(sum.free_voxels + sum.occupied_voxels + sum.unknown_voxels, sum.volume_voxels);
  EXPECT_EQ(sum.volume_voxels - sum.free_voxels, r.solid->activeVoxelCount());
  EXPECT_GT(sum.occupied_voxels, 500u);

  // Imaged faces lie within one voxel of the true surface.
  const std::vector<double> d = imagedFaceDistances(s, r.mesh, sum.voxel_size);
  ASSERT_GT(d.size(), 500u);
  const double worst = *std::max_element(d.begin(), d.end());
  const double within =
      std::count_if(d.begin(), d.end(), [](double x) { return x <= 1.0; }) / double(d.size());
  std::vector<double> sorted = d;
  std::sort(sorted.begin(), sorted.end());
  std::printf("%s: %zu imaged faces, median %.3f, max %.3f voxels from the surface, %.4f within 1 voxel\n",
              label().c_str(), d.size(), sorted[sorted.size() / 2], worst, within);
  EXPECT_LE(worst, 1.0) << s.name << ": imaged face " << worst << " voxels from the surface";
  EXPECT_GT(sum.imaged_area, 0.0);
  const double recall = imagedRecall(s, r.mesh, sum.voxel_size);
  std::printf("%s: imaged recall %.4f\n", label().c_str(), recall);
  // Depth camera: measured 0.742 (sphere) and 0.693 (city): the faces of the voxel solid farther
  // than one voxel from every reading (the conservative footprint test at grazing views) cannot
  // be imaged under the one-voxel rule. The fan sensors: see minimumRecall.
  EXPECT_GT(recall, minimumRecall(scene(), sensor(), false)) << s.name;

  // As views are added the imaged area grows and the solid, the unknown space in it and the
  // occlusion area shrink.
  for (std::size_t k = 0; k < sum.scans.size(); ++k)
    std::printf("  scan %zu: carved %llu, imaged %.6f, occlusion %.6f\n", k,
                static_cast<unsigned long long>(sum.scans[k].voxels_carved), sum.scans[k].imaged_area,
                sum.scans[k].occlusion_area);
  for (std::size_t k = 1; k < sum.scans.size(); ++k) {
    EXPECT_GE(sum.scans[k].imaged_area, sum.scans[k - 1].imaged_area) << s.name << ": scan " << k;
    EXPECT_LE(sum.scans[k].kept_voxels, sum.scans[k - 1].kept_voxels) << s.name << ": scan " << k;
    EXPECT_LE(sum.scans[k].occlusion_area, sum.scans[k - 1].occlusion_area) << s.name << ": scan " << k;
  }
  // A line scan is a whole turntable revolution: its first scan images more (measured 2.9x and
  // 3.2x from the first to the eighth scan, sphere and city, against > 4x for the others).
  EXPECT_GT(sum.scans.back().imaged_area,
            (sensor() == RangeModel::Line ? 2 : 4) * sum.scans.front().imaged_area);
}

TEST_P(FusionDepthScenes, UnknownNoReturnShrinksTheUnknownVolume) {
  // With no return = unknown a view carves only the cone of rays that hit the object: the cone's
  // side is a new boundary between free space and space no ray has crossed (occlusion), and
  // its area can exceed the wall area the cone removes, so the occlusion area may grow (it does
  // here after the second view); the unknown volume never grows.
  const Scene s = simulate(GetParam(), 4);
  FusionOptions o = fusionOptions(2);
  FusionSummary sum;
  fuseScans(s.scans, o, &sum);
  for (std::size_t k = 1; k < sum.scans.size(); ++k)
    EXPECT_LE(sum.scans[k].kept_voxels, sum.scans[k - 1].kept_voxels) << s.name << ": scan " << k;
  EXPECT_GT(sum.scans[1].occlusion_area, sum.scans[0].occlusion_area) << s.name;
}

TEST_P(FusionScenes, TsdfPutsImagedFacesOnTheSurfaceAndKeepsTheMeshClosed) {
  const Scene s = simulate(scene(), 8, sensor());
  SCOPED_TRACE(label());
  FusionOptions o = sceneOptions(s);
  o.tsdf = true;
  FusionSummary sum;
  const FusionResult r = fuseScans(s.scans, o, &sum);
  expectContainsObject(s, *r.solid);
  ASSERT_TRUE(r.tsdf && r.tsdf_weight);
  expectClosed(r.mesh);
  std::vector<double> d = imagedFaceDistances(s, r.mesh, sum.voxel_size);
  ASSERT_GT(d.size(), 1000u);
  std::sort(d.begin(), d.end());
  const double recall = imagedRecall(s, r.mesh, sum.voxel_size);
  std::printf(
      "%s TSDF: %zu imaged faces, median %.3f, 90%% %.3f, max %.3f voxels from the surface; recall %.4f\n",
      label().c_str(), d.size(), d[d.size() / 2], d[d.size() * 9 / 10], d.back(), recall);
  // Depth camera, measured: median 0.054 / 0.038 voxels (sphere / city), max 0.96 / 0.99,
  // recall 0.9997.
  EXPECT_LE(d[d.size() / 2], 0.1) << s.name;
  EXPECT_LE(d.back(), 1.0) << s.name;
  EXPECT_GT(recall, minimumRecall(scene(), sensor(), true)) << s.name;
  for (std::size_t k = 0; k < sum.scans.size(); ++k)
    std::printf("  scan %zu: imaged %.6f, occlusion %.6f\n", k, sum.scans[k].imaged_area,
                sum.scans[k].occlusion_area);
  for (std::size_t k = 1; k < sum.scans.size(); ++k)
    EXPECT_LE(sum.scans[k].occlusion_area, sum.scans[k - 1].occlusion_area) << s.name << ": scan " << k;
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, FusionScenes,
    ::testing::Combine(::testing::Values("sphere", "city"),
                       ::testing::Values(RangeModel::Pinhole, RangeModel::Stripe, RangeModel::Line)),
    [](const auto& info) { return std::get<0>(info.param) + "_" + sensorName(std::get<1>(info.param)); });
INSTANTIATE_TEST_SUITE_P(Scenes, FusionDepthScenes, ::testing::Values("sphere", "city"));

/// The same scans as PLY point clouds with their sensor origins (io/range_io.h,
/// depthImageFromCloud: a virtual camera per cloud) and as depth images: both solids contain
/// the object voxel by voxel. The depth images' imaged faces lie within one voxel of the
/// surface; the clouds' within 1.15 voxels at the 95th percentile and 1.5 voxels at most: the
/// virtual pixels are coarser (1.25 x the points' spacing, so that few are empty), a reading
/// stands for its whole pixel, so carving stops up to a slope x pixel earlier, and a reading is
/// unprojected through its pixel's centre, up to half a pixel beside the point it came from
/// (measured: 95th percentile 1.00 sphere, 1.08 city; max 1.08, 1.26).
/// No return is unknown for both (a cloud's empty virtual pixels are gaps, not free space).
TEST_P(FusionDepthScenes, PlyCloudsAndDepthImagesBothContainTheObjectWithImagedFacesOnIt) {
  Scene s = simulate(GetParam(), 8);
  FusionOptions o = sceneOptions(s);
  o.range.no_return = NoReturn::Unknown;
  std::vector<DepthImage> clouds;
  for (const DepthImage& d : s.scans)
    clouds.push_back(depthImageFromCloud(cloudFromDepthImage(d), d.camera.worldFromCam(), d.name + ".ply"));
  double imaged[2];
  for (int k = 0; k < 2; ++k) {
    FusionSummary sum;
    const FusionResult r = fuseScans(k ? clouds : s.scans, o, &sum);
    SCOPED_TRACE(k ? "ply clouds" : "depth images");
    expectContainsObject(s, *r.solid);
    std::vector<double> d = imagedFaceDistances(s, r.mesh, sum.voxel_size);
    ASSERT_GT(d.size(), 300u);
    std::sort(d.begin(), d.end());
    const double worst = d.back(), p95 = d[d.size() * 95 / 100];
    std::printf(
        "%s from %s: %zu imaged faces, 95th percentile %.3f, max %.3f voxels from the surface, "
        "imaged area %.6f\n",
        s.name.c_str(), k ? "PLY clouds" : "depth images", d.size(), p95, worst, sum.imaged_area);
    EXPECT_LE(p95, k ? 1.15 : 1.0);
    EXPECT_LE(worst, k ? 1.5 : 1.0);
    imaged[k] = sum.imaged_area;
  }
  // The clouds lose no imaged surface: measured +44 % (sphere) and +16 % (city) over the depth
  // images, whose finer pixels leave more faces of the voxel solid beyond one voxel of a reading.
  EXPECT_GT(imaged[1], 0.9 * imaged[0]);
}

/// The sensor models; line scans of 240 profiles a revolution here (the threads and append
/// checks fuse many times; the property does not depend on the profile count).
class FusionSensors : public ::testing::TestWithParam<RangeModel> {};
constexpr int kFewProfiles = 240;

TEST_P(FusionSensors, OneAndTwoThreadsGiveIdenticalGrids) {
  const Scene s = simulate("city", 4, GetParam(), kFewProfiles);
  const FusionResult a = fuseScans(s.scans, fusionOptions(1));
  const FusionResult b = fuseScans(s.scans, fusionOptions(2));
  EXPECT_EQ(onlyIn(*a.solid, *b.solid), 0u);
  EXPECT_EQ(onlyIn(*b.solid, *a.solid), 0u);
  EXPECT_EQ(labelDifferences(*a.labels, *b.labels), 0u);
  EXPECT_EQ(a.mesh.quads, b.mesh.quads);
  EXPECT_EQ(a.mesh.quad_labels, b.mesh.quad_labels);
  FusionOptions o1 = fusionOptions(1), o2 = fusionOptions(2);
  o1.tsdf = o2.tsdf = true;
  const FusionResult ta = fuseScans(s.scans, o1), tb = fuseScans(s.scans, o2);
  std::size_t differ = 0, n = 0;
  auto wb = tb.tsdf_weight->getConstAccessor();
  auto tbacc = tb.tsdf->getConstAccessor();
  auto taacc = ta.tsdf->getConstAccessor();
  for (auto it = ta.tsdf_weight->cbeginValueOn(); it; ++it, ++n)
    differ +=
        *it != wb.getValue(it.getCoord()) || taacc.getValue(it.getCoord()) != tbacc.getValue(it.getCoord());
  EXPECT_GT(n, 10000u);
  EXPECT_EQ(differ, 0u);
  EXPECT_EQ(ta.tsdf_weight->activeVoxelCount(), tb.tsdf_weight->activeVoxelCount());
  EXPECT_EQ(ta.mesh.vertices.size(), tb.mesh.vertices.size());
  EXPECT_EQ(ta.mesh.quads, tb.mesh.quads);
}

TEST_P(FusionSensors, AScanAddedTwiceChangesNothingAndAppendingEqualsOneRun) {
  const Scene s = simulate("city", 6, GetParam(), kFewProfiles);
  const FusionResult all = fuseScans(s.scans, fusionOptions(2));
  // Appending the same scans again.
  FusionSummary again;
  const FusionResult twice = addScans(all, s.scans, fusionOptions(2), &again);
  EXPECT_EQ(onlyIn(*all.solid, *twice.solid), 0u);
  EXPECT_EQ(onlyIn(*twice.solid, *all.solid), 0u);
  // Not one label changes (returns lying exactly on a voxel face, as on the city's walls, find
  // the same voxel in both runs).
  EXPECT_EQ(labelDifferences(*all.labels, *twice.labels), 0u);
  for (const auto& r : again.scans) EXPECT_EQ(r.voxels_carved, 0u);
  // Half, then the other half, into the same workspace.
  const std::vector<DepthImage> first(s.scans.begin(), s.scans.begin() + 3),
      rest(s.scans.begin() + 3, s.scans.end());
  FusionOptions o = fusionOptions(2);
  FusionSummary hs;
  const FusionResult half = fuseScans(first, o, &hs);
  // Appended scans carve in the first run's working box: give the one-shot run the same box.
  o.box_min = hs.box_min;
  o.box_max = hs.box_max;
  o.voxel_size = hs.voxel_size;
  const FusionResult whole = fuseScans(s.scans, o);
  const FusionResult appended = addScans(half, rest, o);
  EXPECT_EQ(onlyIn(*whole.solid, *appended.solid), 0u);
  EXPECT_EQ(onlyIn(*appended.solid, *whole.solid), 0u);
  EXPECT_EQ(labelDifferences(*whole.labels, *appended.labels), 0u);
  // With the TSDF, appending integrates the same readings in the same order: identical grids.
  o.tsdf = true;
  const FusionResult twhole = fuseScans(s.scans, o);
  const FusionResult tappended = addScans(fuseScans(first, o), rest, o);
  std::size_t differ = 0;
  auto ta = tappended.tsdf->getConstAccessor();
  auto wa = tappended.tsdf_weight->getConstAccessor();
  auto tw = twhole.tsdf->getConstAccessor();
  for (auto it = twhole.tsdf_weight->cbeginValueOn(); it; ++it)
    differ += *it != wa.getValue(it.getCoord()) || tw.getValue(it.getCoord()) != ta.getValue(it.getCoord());
  EXPECT_GT(twhole.tsdf_weight->activeVoxelCount(), 10000u);
  EXPECT_EQ(twhole.tsdf_weight->activeVoxelCount(), tappended.tsdf_weight->activeVoxelCount());
  EXPECT_EQ(differ, 0u);
}

TEST_P(FusionSensors, HierarchyKeepsExactlyThePerVoxelRule) {
  // No second traversal: the engine's block verdicts keep the same voxels as asking every view
  // about every voxel.
  const Scene s = simulate("city", 3, GetParam());
  FusionOptions o = fusionOptions(2);
  o.resolution = 32;
  o.mesh = false;
  FusionSummary sum;
  const FusionResult r = fuseScans(s.scans, o, &sum);
  RangeEvidence ev(s.scans, o.range);
  EvidenceFrame frame;
  frame.index_to_world = r.solid->transformPtr();
  ev.bind(frame);
  const openvdb::CoordBBox box = r.labels->evalActiveVoxelBoundingBox();
  auto acc = r.solid->getConstAccessor();
  std::size_t mismatch = 0, carved = 0;
  for (auto it = box.begin(); it; ++it) {
    bool empty = false;
    for (int v = 0; v < ev.viewCount() && !empty; ++v)
      empty = ev.classifyVoxel(v, *it, nullptr).verdict == Verdict::Empty;
    carved += empty;
    mismatch += empty == acc.isValueOn(*it);
  }
  EXPECT_GT(carved, box.volume() / 4);
  EXPECT_EQ(mismatch, 0u);
}

INSTANTIATE_TEST_SUITE_P(Sensors, FusionSensors,
                         ::testing::Values(RangeModel::Pinhole, RangeModel::Stripe, RangeModel::Line),
                         [](const auto& info) { return sensorName(info.param); });

TEST(Fusion, NoReturnIsUnknownByDefaultOrFreeUpToMaxRange) {
  const Scene s = simulate("sphere", 1);
  DepthImage blank = s.scans[0];
  std::fill(blank.depth.begin(), blank.depth.end(), 0.0f);
  FusionOptions o = fusionOptions(2);
  o.voxel_size = 0.004;
  o.box_min = openvdb::Vec3d(-0.06);
  o.box_max = openvdb::Vec3d(0.06);
  FusionSummary unknown;
  fuseScans({blank}, o, &unknown);
  EXPECT_EQ(unknown.scans[0].voxels_carved, 0u);
  o.range.no_return = NoReturn::Free;
  o.range.max_range = 10.0;  // the whole box is within range
  FusionSummary free;
  fuseScans({blank}, o, &free);
  // Everything the camera sees of the box is free; the box is partly outside its frustum.
  EXPECT_GT(free.scans[0].voxels_carved, free.volume_voxels / 4);
  EXPECT_EQ(free.occupied_voxels, 0u);
}

TEST(Fusion, BadScansAndOptionsNameTheProblem) {
  Scene s = simulate("sphere", 1);
  s.scans[0].name = "frame-000007.depth.png";
  s.scans[0].depth[5] = std::nanf("");
  EXPECT_NE(test::inputErrorOf([&] { fuseScans(s.scans); }).find("frame-000007.depth.png"),
            std::string::npos);
  s.scans[0].depth[5] = -1.0f;
  EXPECT_NE(test::inputErrorOf([&] { fuseScans(s.scans); }).find("pixel (5, 0)"), std::string::npos);
  s.scans[0].depth.pop_back();
  EXPECT_NE(test::inputErrorOf([&] { fuseScans(s.scans); }).find("depth values for a"), std::string::npos);
  FusionOptions o;
  o.resolution = 2;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("resolution"), std::string::npos);
  o = FusionOptions{};
  o.range.no_return = NoReturn::Free;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("max_range"), std::string::npos);
  EXPECT_NO_THROW(FusionOptions{}.validate());
  EXPECT_NE(test::inputErrorOf([&] { fuseScans({}); }).find("no scans"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
