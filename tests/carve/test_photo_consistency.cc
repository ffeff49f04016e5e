// Generalized voxel colouring on the carving engine, against simulated turntables of textured
// scenes: the incremental item buffers give the carved set of the from-scratch rebuild on
// every pass, any thread count gives the same solid and colours, bad input is an InputError.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "support/test_support.h"
#include "vdbscan/carve/photo_consistency.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/mesh/dual_marching_cubes.h"
#include "vdbscan/synth/render.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan {
namespace {

struct Scene {
  Mesh mesh;
  std::unique_ptr<RayCaster> caster;
  CameraSet cameras;
  std::vector<cv::Mat> images, masks;
  Plane support;
};

Scene simulate(const std::string& name, int views, int width, int height, double focal, double elevation,
               double ambient = ColorOptions{}.ambient) {
  Scene s;
  s.mesh = makeScene(name);
  s.caster = std::make_unique<RayCaster>(s.mesh);
  TurntableOptions tt;
  tt.views = views;
  tt.width = width;
  tt.height = height;
  tt.focal_px = focal;
  tt.elevation_deg = elevation;
  s.cameras = turntableCameras(tt, s.mesh);
  ColorOptions co;
  co.supersampling = 2;
  co.ambient = ambient;
  for (const auto& cam : s.cameras) {
    cv::Mat mask;
    s.images.push_back(renderColor(*s.caster, cam, co, &mask));
    s.masks.push_back(mask);
  }
  s.support.normal = Eigen::Vector3d::UnitZ();
  s.support.offset = -s.caster->bounds().min().z();
  return s;
}

openvdb::BoolGrid::Ptr hullOf(const Scene& s, int resolution) {
  VisualHullOptions ho;
  ho.resolution = resolution;
  ho.support_plane = s.support;
  return visualHull(s.masks, s.cameras, ho);
}

openvdb::Index64 symmetricDifference(const openvdb::BoolTree& a, const openvdb::BoolTree& b) {
  openvdb::BoolTree x(a), y(b);
  x.topologyDifference(b);
  y.topologyDifference(a);
  return x.activeVoxelCount() + y.activeVoxelCount();
}

/// Generalized voxel colouring or space carving: the same inputs, options and outputs.
using PhotoMethod = PhotoCarving (*)(const openvdb::BoolGrid&, const std::vector<cv::Mat>&,
                                     const std::vector<cv::Mat>&, const CameraSet&,
                                     const PhotoConsistencyOptions&, PhotoConsistencySummary*, Progress*);

void expectIncrementalEqualsRebuild(PhotoMethod method, int resolution) {
  const Scene s = simulate("torus", 12, 200, 150, 250, 45);
  const auto hull = hullOf(s, resolution);
  std::vector<openvdb::BoolTree::Ptr> solids[2];
  std::vector<PhotoPass> passes[2];
  for (int mode = 0; mode < 2; ++mode) {
    PhotoConsistencyOptions po;
    po.incremental = mode == 0;
    po.after_pass = [&, mode](const PhotoPass& p, const openvdb::BoolGrid& g) {
      passes[mode].push_back(p);
      solids[mode].push_back(std::make_shared<openvdb::BoolTree>(g.tree()));
    };
    PhotoConsistencySummary sum;
    method(*hull, s.images, s.masks, s.cameras, po, &sum, nullptr);
    EXPECT_EQ(sum.termination, Termination::Converged) << sum.message;
  }
  ASSERT_EQ(solids[0].size(), solids[1].size());
  ASSERT_GE(solids[0].size(), 3u);  // several passes carve
  std::uint64_t marched_incremental = 0, marched_rebuild = 0;
  for (std::size_t k = 0; k < solids[0].size(); ++k) {
    EXPECT_EQ(symmetricDifference(*solids[0][k], *solids[1][k]), 0u) << "pass " << k + 1;
    EXPECT_EQ(passes[0][k].carved, passes[1][k].carved) << "pass " << k + 1;
    if (k > 0) {
      marched_incremental += passes[0][k].pixels_marched;
      marched_rebuild += passes[1][k].pixels_marched;
    }
  }
  EXPECT_GT(passes[0].front().carved, 0u);
  for (std::size_t k = 0; k < passes[0].size(); ++k) EXPECT_EQ(passes[0][k].tested, passes[1][k].tested);
  // After the first pass only the pixels whose voxel was carved are marched again.
  EXPECT_LT(marched_incremental * 4, marched_rebuild);
}

TEST(PhotoConsistency, IncrementalItemBuffersCarveWhatTheRebuildCarvesEveryPass) {
  expectIncrementalEqualsRebuild(&generalizedVoxelColoring, 64);
}

// Space carving: the item buffers of the cameras in front are updated after every plane that
// carves (and the others at the end of the sweep); the reference rebuilds them from scratch
// after every such plane (at 40^3: the rebuild costs every pixel after every plane).
// Every sweep's solid must be the same.
TEST(PhotoConsistency, SpaceCarvingIncrementalItemBuffersCarveWhatTheRebuildCarvesEverySweep) {
  expectIncrementalEqualsRebuild(&spaceCarving, 40);
}

void expectThreadsAgree(PhotoMethod method) {
  const Scene s = simulate("torus", 12, 200, 150, 250, 45);
  const auto hull = hullOf(s, 64);
  PhotoCarving r[2];
  for (int t = 0; t < 2; ++t) {
    PhotoConsistencyOptions po;
    po.parallelism.threads = t + 1;
    r[t] = method(*hull, s.images, s.masks, s.cameras, po, nullptr, nullptr);
  }
  EXPECT_EQ(symmetricDifference(r[0].solid->tree(), r[1].solid->tree()), 0u);
  EXPECT_EQ(r[0].solid->tree().leafCount(), r[1].solid->tree().leafCount());
  ASSERT_GT(r[0].color->activeVoxelCount(), 1000u);
  ASSERT_EQ(r[0].color->activeVoxelCount(), r[1].color->activeVoxelCount());
  auto acc = r[1].color->getConstAccessor();
  std::uint64_t differ = 0;
  for (auto it = r[0].color->cbeginValueOn(); it; ++it) differ += !(acc.getValue(it.getCoord()) == *it);
  EXPECT_EQ(differ, 0u);
  EXPECT_LT(r[0].solid->activeVoxelCount(), hull->activeVoxelCount());
}

TEST(PhotoConsistency, OneAndTwoThreadsGiveTheSameSolidAndColours) {
  expectThreadsAgree(&generalizedVoxelColoring);
}

TEST(PhotoConsistency, SpaceCarvingOneAndTwoThreadsGiveTheSameSolidAndColours) {
  expectThreadsAgree(&spaceCarving);
}

/// What a method makes of the README's demo scene at half its image size: the textured torus,
/// 36 views from 45 degrees above (so the hole is seen), the hull with the support plane at
/// 96^3, then the method with the default (chromaticity, window-adaptive) test. Ground truth:
/// the analytic torus (major radius 0.04, tube 0.015) for every voxel, the simulator's mesh
/// for the volume.
struct TorusOutcome {
  PhotoConsistencySummary sum;
  std::uint64_t inside = 0, carved_inside = 0, carved_deep = 0;
  MeshTopology topo, hull_topo;
  double hull_error = 0, error = 0;  ///< enclosed volume against the simulator's mesh, - 1
};

TorusOutcome carveDemoTorus(PhotoMethod method) {
  TorusOutcome o;
  const Scene s = simulate("torus", 36, 480, 360, 600, 45);
  const auto hull = hullOf(s, 96);
  const double vs = hull->voxelSize().x();
  auto depthInside = [&](const openvdb::Coord& c) {  // voxels, > 0 inside the torus
    const openvdb::Vec3d p = hull->indexToWorld(c);
    return (0.015 - std::hypot(std::hypot(p.x(), p.y()) - 0.04, p.z())) / vs;
  };
  const PhotoCarving r = method(*hull, s.images, s.masks, s.cameras, {}, &o.sum, nullptr);
  openvdb::BoolTree carved(hull->tree());
  carved.topologyDifference(r.solid->tree());
  for (auto it = hull->tree().cbeginValueOn(); it; ++it) {
    openvdb::CoordBBox b;
    it.getBoundingBox(b);
    for (auto c = b.begin(); c; ++c) o.inside += depthInside(*c) > 0;
  }
  for (auto it = carved.cbeginValueOn(); it; ++it) {
    openvdb::CoordBBox b;
    it.getBoundingBox(b);
    for (auto c = b.begin(); c; ++c) {
      o.carved_inside += depthInside(*c) > 0;
      o.carved_deep += depthInside(*c) > 1;
    }
  }
  const double truth = enclosedVolume(s.mesh);
  const Mesh hull_mesh = meshMask(*hull);
  const Mesh mesh = meshMask(*r.solid);
  o.topo = analyzeTopology(mesh);
  o.hull_topo = analyzeTopology(hull_mesh);
  o.hull_error = enclosedVolume(hull_mesh) / truth - 1;
  o.error = enclosedVolume(mesh) / truth - 1;
  std::printf(
      "%s on the demo torus at 96^3: %zu passes, carved %llu (centre inside %llu of %llu, deeper than a "
      "voxel %llu), volume %+.1f %% (hull %+.1f %%), %s, %.1f s\n",
      o.sum.method.c_str(), o.sum.passes.size(), static_cast<unsigned long long>(o.sum.carved_voxels),
      static_cast<unsigned long long>(o.carved_inside), static_cast<unsigned long long>(o.inside),
      static_cast<unsigned long long>(o.carved_deep), 100 * o.error, 100 * o.hull_error,
      o.topo.briefReport().c_str(), o.sum.seconds);
  return o;
}

// GVC must carve the hull's cap over the hole (one component, genus 1), carve no voxel lying
// more than one voxel inside the torus, at most 0.5 % of the voxels whose centre is inside,
// and bring the volume to within 8 % (the hull: over 12 %).
TEST(PhotoConsistency, DemoTorusBecomesOneComponentOfGenusOneWithoutCarvingTheObject) {
  const TorusOutcome o = carveDemoTorus(&generalizedVoxelColoring);
  EXPECT_EQ(o.sum.termination, Termination::Converged) << o.sum.message;
  EXPECT_GT(o.sum.carved_voxels, 1000u);
  EXPECT_EQ(o.carved_deep, 0u);
  EXPECT_LE(o.carved_inside * 200, o.inside) << o.carved_inside << " of " << o.inside;
  EXPECT_GE(o.hull_topo.components, 2u);  // the cap: what the hull cannot carve
  EXPECT_TRUE(o.topo.closed && o.topo.manifold) << o.topo.briefReport();
  EXPECT_EQ(o.topo.components, 1u) << o.topo.briefReport();
  EXPECT_EQ(o.topo.genus, 1) << o.topo.briefReport();
  EXPECT_GT(o.hull_error, 0.12);
  EXPECT_LT(std::abs(o.error), 0.08) << "hull " << o.hull_error;
}

// Space carving on the same scene, same test and threshold: the same acceptance.
TEST(PhotoConsistency, SpaceCarvingDemoTorusBecomesOneComponentOfGenusOneWithoutCarvingTheObject) {
  const TorusOutcome o = carveDemoTorus(&spaceCarving);
  EXPECT_EQ(o.sum.termination, Termination::Converged) << o.sum.message;
  EXPECT_GT(o.sum.carved_voxels, 1000u);
  EXPECT_EQ(o.carved_deep, 0u);
  EXPECT_LE(o.carved_inside * 200, o.inside) << o.carved_inside << " of " << o.inside;
  EXPECT_TRUE(o.topo.closed && o.topo.manifold) << o.topo.briefReport();
  EXPECT_EQ(o.topo.components, 1u) << o.topo.briefReport();
  EXPECT_EQ(o.topo.genus, 1) << o.topo.briefReport();
  EXPECT_LT(std::abs(o.error), 0.08) << "hull " << o.hull_error;
}

/// Signed distance to the surface of the analytic scene, world units, > 0 inside.
double depthInScene(const std::string& name, const openvdb::Vec3d& p) {
  if (name == "box-dent") {  // 0.08 x 0.08 x 0.05 centred, pit |x|, |y| < 0.02 from z = 0 up
    const double block = std::min({0.04 - std::abs(p.x()), 0.04 - std::abs(p.y()), 0.025 - std::abs(p.z())});
    const double dx = std::abs(p.x()) - 0.02, dy = std::abs(p.y()) - 0.02, dz = -p.z();
    const double out = std::hypot(std::max(dx, 0.0), std::max(dy, 0.0), std::max(dz, 0.0));
    return std::min(block, out > 0 ? out : std::max({dx, dy, dz}));
  }
  const double r = p.length();  // bowl: shell 0.04..0.05 below its rim at z = 0
  return std::min({0.05 - r, r - 0.04, -p.z()});
}

/// What a method makes of the concave scene box-dent (issue #14): textured, 36 views from 45
/// degrees, hull with the support plane at 64^3 (the 128^3 takes 100 s: measured in
/// docs/turntable.md), then the method with the defaults. Ground truth: the analytic scene for
/// every voxel, and the pit's depth on the centre column (from the rim z = 0.025 down to the
/// first solid voxel; the truth is 0.025, 17.9 voxels).
struct DentOutcome {
  PhotoConsistencySummary sum;
  std::uint64_t carved_inside = 0, carved_deep = 0;
  double vs = 0, depth = 0, hull_depth = 0, truth = 0.025;
  MeshTopology topo;
};

DentOutcome carveBoxDent(PhotoMethod method) {
  DentOutcome o;
  const std::string name = "box-dent";
  const Scene s = simulate(name, 36, 480, 360, 600, 45);
  const auto hull = hullOf(s, 64);
  const double vs = o.vs = hull->voxelSize().x();
  const PhotoCarving r = method(*hull, s.images, s.masks, s.cameras, {}, &o.sum, nullptr);
  openvdb::BoolTree carved(hull->tree());
  carved.topologyDifference(r.solid->tree());
  for (auto it = carved.cbeginValueOn(); it; ++it) {
    openvdb::CoordBBox b;
    it.getBoundingBox(b);
    for (auto c = b.begin(); c; ++c) {
      const double d = depthInScene(name, hull->indexToWorld(*c)) / vs;
      o.carved_inside += d > 0;
      o.carved_deep += d > 1;
    }
  }
  const double rim = 0.025;
  auto depthOf = [&](const openvdb::BoolGrid& g) {
    auto acc = g.getConstAccessor();
    const openvdb::Coord top = openvdb::Coord::round(g.worldToIndex(openvdb::Vec3d(0, 0, rim)));
    for (int k = 0; k < 200; ++k) {
      const openvdb::Coord c = top.offsetBy(0, 0, -k);
      if (acc.isValueOn(c)) return rim - (g.indexToWorld(c).z() + 0.5 * vs);
    }
    return -1.0;
  };
  o.hull_depth = depthOf(*hull);
  o.depth = depthOf(*r.solid);
  o.topo = analyzeTopology(meshMask(*r.solid));
  std::printf(
      "%s on box-dent at 64^3: %zu passes, carved %llu (centre inside %llu, deeper than a voxel %llu); "
      "concavity %.1f of %.1f voxels (hull %.1f); %s, %.1f s\n",
      o.sum.method.c_str(), o.sum.passes.size(), static_cast<unsigned long long>(o.sum.carved_voxels),
      static_cast<unsigned long long>(o.carved_inside), static_cast<unsigned long long>(o.carved_deep),
      o.depth / vs, o.truth / vs, o.hull_depth / vs, o.topo.briefReport().c_str(), o.sum.seconds);
  return o;
}

// GVC carves into the pit the hull fills (its depth on the centre column: hull 0, truth 17.9
// voxels, measured 4.9) and no voxel more than one voxel inside the object. NOT met yet
// (docs/turntable.md): the pit's full depth and genus 0 (consistent air is left in the pit,
// genus 10 here); the bowl, whose 10 mm shell is 6.4 voxels thick at 64^3, is carved inside
// at this resolution (236 voxels deeper than a voxel; none at 128^3), so it is not asserted.
TEST(PhotoConsistency, BoxDentIsCarvedIntoButNeverInsideTheObject) {
  const DentOutcome o = carveBoxDent(&generalizedVoxelColoring);
  EXPECT_EQ(o.sum.termination, Termination::Converged) << o.sum.message;
  EXPECT_GT(o.sum.carved_voxels, 1000u);
  EXPECT_EQ(o.carved_deep, 0u);
  EXPECT_LE(o.hull_depth, o.vs);
  EXPECT_GT(o.depth, 0.25 * o.truth);
  EXPECT_LE(o.depth, o.truth + o.vs);  // never below the concavity's floor
}

// Space carving, the same scene and defaults: the same acceptance (the pit carved deeper than
// the hull's, never below its floor, nothing more than a voxel inside the object).
TEST(PhotoConsistency, SpaceCarvingBoxDentIsCarvedIntoButNeverInsideTheObject) {
  const DentOutcome o = carveBoxDent(&spaceCarving);
  EXPECT_EQ(o.sum.termination, Termination::Converged) << o.sum.message;
  EXPECT_GT(o.sum.carved_voxels, 1000u);
  EXPECT_EQ(o.carved_deep, 0u);
  EXPECT_LE(o.hull_depth, o.vs);
  EXPECT_GT(o.depth, 0.25 * o.truth);
  EXPECT_LE(o.depth, o.truth + o.vs);
}

// renderSolidColors and surfaceColors against the simulator: the hull of the textured sphere
// lit uniformly (ambient 1: every pixel is the texture's albedo, the same in every view), seen
// from a ring in the plane of its centre (whose hull is close to the sphere), coloured by
// surfaceColors and rendered into one of its own views, covers the view's mask (IoU >= 0.96 at
// 64^3: voxel terraces of 1.5 px against the exact outline) and has the photograph's colours
// (MAD over the coloured mask pixels below 15 of 255: a voxel's colour is the mean of the
// checker over the voxel, so pixels near a checker edge differ); a colour grid of another
// transform is an InputError.
TEST(PhotoConsistency, RenderedColourGridMatchesTheViewItWasColouredFrom) {
  const Scene s = simulate("sphere", 24, 200, 150, 250, 0, 1.0);
  const auto hull = hullOf(s, 64);
  const openvdb::Vec3SGrid::Ptr color = surfaceColors(*hull, s.images, s.masks, s.cameras);
  EXPECT_GT(color->activeVoxelCount(), 1000u);
  const ColorRendering out = renderSolidColors(*hull, *color, s.cameras[3]);
  std::uint64_t inter = 0, uni = 0, n = 0, in_mask = 0;
  double mad = 0;
  for (int j = 0; j < out.hit.rows; ++j) {
    for (int i = 0; i < out.hit.cols; ++i) {
      const bool m = s.masks[3].at<std::uint8_t>(j, i) != 0, h = out.hit.at<std::uint8_t>(j, i) != 0;
      inter += m && h;
      uni += m || h;
      in_mask += m;
      if (!m || !out.colored.at<std::uint8_t>(j, i)) continue;
      const cv::Vec3b& a = out.bgr.at<cv::Vec3b>(j, i);
      const cv::Vec3b& b = s.images[3].at<cv::Vec3b>(j, i);
      mad += (std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2])) / 3.0;
      ++n;
    }
  }
  std::printf("sphere hull at 64^3 rendered into view 3: IoU %.4f, MAD %.2f over %.3f of the mask\n",
              double(inter) / uni, mad / n, double(n) / in_mask);
  ASSERT_GT(n, in_mask * 9 / 10);
  EXPECT_GE(double(inter) / uni, 0.96);
  EXPECT_LT(mad / n, 15.0);  // measured 12.9
  openvdb::Vec3SGrid::Ptr moved = color->deepCopy();
  moved->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  EXPECT_NE(test::inputErrorOf([&] { renderSolidColors(*hull, *moved, s.cameras[3]); }).find("transform"),
            std::string::npos);
}

// Ctrl-C: a cancellation requested after the first pass (sweep) stops both methods with
// Cancelled before another pass completes (the command then writes nothing).
TEST(PhotoConsistency, CancellationStopsBetweenPasses) {
  const Scene s = simulate("torus", 12, 200, 150, 250, 45);
  const auto hull = hullOf(s, 40);
  for (PhotoMethod method : {PhotoMethod(&generalizedVoxelColoring), PhotoMethod(&spaceCarving)}) {
    Progress progress;
    int passes = 0;
    PhotoConsistencyOptions po;
    po.after_pass = [&](const PhotoPass&, const openvdb::BoolGrid&) {
      ++passes;
      progress.requestCancel();
    };
    EXPECT_THROW(method(*hull, s.images, s.masks, s.cameras, po, nullptr, &progress), Cancelled);
    EXPECT_EQ(passes, 1);
  }
}

TEST(PhotoConsistency, BadInputIsAnInputErrorNamingTheViewOrOption) {
  const Scene s = simulate("sphere", 4, 80, 60, 100, 30);
  VisualHullOptions ho;
  ho.resolution = 16;
  ho.box = s.caster->bounds();
  const auto hull = visualHull(s.masks, s.cameras, ho);
  PhotoConsistencyOptions po;
  po.threshold = 300;
  EXPECT_NE(test::inputErrorOf([&] { po.validate(); }).find("threshold"), std::string::npos);
  po = {};
  po.min_views = 1;
  EXPECT_NE(test::inputErrorOf([&] { po.validate(); }).find("min_views"), std::string::npos);
  po = {};
  po.adaptive_radius = 17;
  EXPECT_NE(test::inputErrorOf([&] { po.validate(); }).find("adaptive radius"), std::string::npos);
  po = {};
  po.min_component = 1;
  EXPECT_NE(test::inputErrorOf([&] { po.validate(); }).find("min_component"), std::string::npos);
  EXPECT_NO_THROW(PhotoConsistencyOptions{}.validate());
  std::vector<cv::Mat> grey = s.masks;  // masks only: no colour
  EXPECT_NE(test::inputErrorOf([&] {
              generalizedVoxelColoring(*hull, grey, s.masks, s.cameras);
            }).find("has no colour image"),
            std::string::npos);
  EXPECT_NE(
      test::inputErrorOf([&] { spaceCarving(*hull, grey, s.masks, s.cameras); }).find("has no colour image"),
      std::string::npos);
  po = {};
  po.max_passes = 0;
  EXPECT_NE(
      test::inputErrorOf([&] { spaceCarving(*hull, s.images, s.masks, s.cameras, po); }).find("max_passes"),
      std::string::npos);
  std::vector<cv::Mat> small = s.images;
  cv::resize(s.images[2], small[2], cv::Size(40, 30));
  const std::string e =
      test::inputErrorOf([&] { generalizedVoxelColoring(*hull, small, s.masks, s.cameras); });
  EXPECT_NE(e.find(s.cameras[2].name()), std::string::npos) << e;
  EXPECT_NE(e.find("40x30"), std::string::npos) << e;
}

}  // namespace
}  // namespace vdbscan
