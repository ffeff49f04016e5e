// ICP against known transforms. The acceptance case: a mesh moved by a known
// transform, 10 % of its vertices replaced by outliers and a hole cut, registered against an
// independently sampled copy of the surface: transform within 0.01 voxel and 0.01 degrees.
// Units here are voxels (the part is about 60 voxels across).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <random>

#include "support/data_dir.h"
#include "support/inspect_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/inspect/icp.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {
namespace {

using test::damagedSource;
using test::icpPart;
using test::randomPose;

Eigen::Affine3d knownTransform() {
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  T.linear() = Eigen::AngleAxisd(25.0 * M_PI / 180, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(5, -3, 7);
  return T;
}

void expectRecovered(const Eigen::Affine3d& found, const Eigen::Affine3d& truth, double tol_voxel,
                     double tol_deg) {
  const Eigen::Affine3d err = truth.inverse() * found;
  EXPECT_LT(rotationAngleDeg(err.linear()), tol_deg);
  // Translation error where it matters: the largest displacement of a part corner.
  double worst = 0;
  for (const auto& v : icpPart().vertices)
    worst = std::max(worst, (found * (truth.inverse() * v) - v).norm());
  EXPECT_LT(worst, tol_voxel);
}

TEST(Icp, AcceptanceAgainstAnIndependentMeshFromMoments) {
  const Eigen::Affine3d truth = knownTransform();
  const auto src = damagedSource(truth, 1);
  // Target: the same surface cut into different triangles (0.9-voxel edges).
  const IcpTarget target = IcpTarget::fromMesh(refineMesh(icpPart(), 0.9));
  IcpOptions o;
  o.coarse = CoarseAlignment::Moments;
  IcpSummary s;
  const Eigen::Affine3d T = alignIcp(src, target, o, &s);
  SCOPED_TRACE(s.briefReport());
  expectRecovered(T, truth, 0.01, 0.01);
  EXPECT_EQ(s.termination, Termination::Converged);
  // The kept pairs are the 90 % inliers (exactly on the surface) less the outliers that
  // happen to lie near it; their residual is round-off.
  EXPECT_GT(s.inliers, 0.85 * src.size());
  EXPECT_LT(s.inliers, 0.95 * src.size());
  EXPECT_LT(s.final_rms_distance, 1e-6);
}

TEST(Icp, AcceptanceAgainstAnIndependentPointCloud) {
  const Eigen::Affine3d truth = knownTransform();
  const auto src = damagedSource(truth, 2);
  std::vector<Eigen::Vector3d> pts, normals;
  // Random points of the faces with their exact normals: a copy of the surface that shares
  // no point with the source; about 0.05 voxel^2 per sample.
  samplePointsOnSurface(icpPart(), 200000, 5, &pts, &normals);
  const IcpTarget target = IcpTarget::fromPoints(pts, normals);
  IcpOptions o;
  o.coarse = CoarseAlignment::Moments;
  IcpSummary s;
  const Eigen::Affine3d T = alignIcp(src, target, o, &s);
  SCOPED_TRACE(s.briefReport());
  // Point-to-plane against exact tangent planes: only pairs matched across a crease are
  // biased, and the median rule drops most of them.
  expectRecovered(T, truth, 0.01, 0.01);
}

TEST(Icp, PointToPointTrimmedFromAUserStart) {
  const Eigen::Affine3d truth = knownTransform();
  const auto src = damagedSource(truth, 3);
  const IcpTarget target = IcpTarget::fromMesh(refineMesh(icpPart(), 0.9));
  IcpOptions o;
  o.metric = IcpMetric::PointToPoint;
  o.rejection = IcpRejection::Trimmed;
  o.trim_fraction = 0.8;  // below the 90 % inlier share, so no outlier is kept at the end
  o.max_iterations = 500;
  o.max_points = 2500;  // a stride subset, to keep this slowly converging case quick
  Eigen::Affine3d start = truth;
  start.prerotate(Eigen::AngleAxisd(4.0 * M_PI / 180, Eigen::Vector3d::UnitX()));
  start.pretranslate(Eigen::Vector3d(1.5, -2, 1));
  o.initial = start;
  IcpSummary s;
  const Eigen::Affine3d T = alignIcp(src, target, o, &s);
  SCOPED_TRACE(s.briefReport());
  // Point-to-point converges linearly; 500 steps bring it well within the acceptance bounds.
  expectRecovered(T, truth, 0.01, 0.01);
  EXPECT_EQ(s.inliers, static_cast<std::size_t>(std::ceil(0.8 * 2500)));
}

TEST(Icp, UniformScaleForDataInOtherUnits) {
  // Source in "metres" of a part modelled in millimetres: scale 1000 and a rotation.
  Eigen::Affine3d truth = knownTransform();
  truth.linear() *= 1000.0;
  truth.translation() *= 1000.0;
  std::vector<Eigen::Vector3d> src;
  const Mesh fine = refineMesh(icpPart(), 2.0);
  Mesh cad = icpPart();
  for (auto& v : cad.vertices) v *= 1000.0;
  for (const auto& v : fine.vertices) src.push_back(truth.inverse() * (1000.0 * v));
  for (int metric = 0; metric < 2; ++metric) {
    IcpOptions o;
    o.metric = metric ? IcpMetric::PointToPlane : IcpMetric::PointToPoint;
    o.coarse = CoarseAlignment::Moments;
    o.estimate_scale = true;
    // No outliers here, so no rejection: on noise-free data the median rule keeps only the
    // pairs that fit to round-off, and the three faces around a corner of a polyhedron fit
    // exactly under any scaling about that corner (docs/inspection.md, limitations).
    o.rejection = IcpRejection::None;
    // Point-to-point converges linearly, and slowly in scale: tighter step tolerances.
    o.max_iterations = metric ? 100 : 3000;
    if (!metric) o.translation_tolerance = 1e-9;
    IcpSummary s;
    const Eigen::Affine3d T = alignIcp(src, IcpTarget::fromMesh(cad), o, &s);
    SCOPED_TRACE(s.briefReport());
    // The scale to 1e-6 relative, the pose as above in the part's own units (x 1000).
    EXPECT_NEAR(s.scale, 1000.0, 1e-3);
    EXPECT_LT(rotationAngleDeg((truth.inverse() * T).linear()), 0.01);
    EXPECT_LT((T.translation() - truth.translation()).norm(), 0.01 * 1000.0);
  }
}

TEST(Icp, SerialAndParallelGiveTheSameTransform) {
  const Eigen::Affine3d truth = knownTransform();
  const auto src = damagedSource(truth, 4);
  const IcpTarget target = IcpTarget::fromMesh(refineMesh(icpPart(), 0.9));
  IcpOptions o;
  o.coarse = CoarseAlignment::Moments;
  o.parallelism.threads = 1;
  const Eigen::Affine3d a = alignIcp(src, target, o);
  o.parallelism.threads = 2;
  const Eigen::Affine3d b = alignIcp(src, target, o);
  EXPECT_EQ(a.matrix(), b.matrix());
}

TEST(Icp, SummaryNamesItsTerminationAndSerialisesItself) {
  const Eigen::Affine3d truth = knownTransform();
  const auto src = damagedSource(truth, 5);
  const IcpTarget target = IcpTarget::fromMesh(refineMesh(icpPart(), 0.9));
  IcpOptions o;
  o.metric = IcpMetric::PointToPoint;  // converges linearly: 2 steps do not get there
  o.max_iterations = 2;
  Eigen::Affine3d start = truth;
  start.pretranslate(Eigen::Vector3d(1.5, -2, 1));
  o.initial = start;
  IcpSummary s;
  const Eigen::Affine3d T = alignIcp(src, target, o, &s);
  EXPECT_EQ(s.termination, Termination::IterationLimit);
  EXPECT_EQ(s.iterations, 2);
  EXPECT_NE(s.briefReport().find("(iteration-limit)"), std::string::npos) << s.briefReport();
  EXPECT_NE(s.message.find("iteration limit"), std::string::npos) << s.message;
  const nlohmann::json j = s.toJson();
  EXPECT_EQ(j["termination"], "iteration-limit");
  EXPECT_EQ(j["iterations"], 2);
  EXPECT_EQ(j["inliers"], s.inliers);
  EXPECT_EQ(j["target_from_source"][1][3].get<double>(), T(1, 3));
  EXPECT_EQ(j["rotation_deg"].get<double>(), rotationAngleDeg(T.linear()));
}

// The acceptance case above from 3 poses drawn over the whole sphere of rotations: the global
// start finds the basin, ICP the same 0.01 voxel / 0.01 degree as from the moments' start. The
// issue's 50 poses (about 5 s each on the shared 2 cores) are benchmarks/bench_inspect.cc's
// BM_IcpFromAnyPose50, which counts the poses outside these tolerances (docs/benchmarks.md).
TEST(Icp, GlobalStartFromAnyPose) {
  const IcpTarget target = IcpTarget::fromMesh(refineMesh(icpPart(), 0.9));
  std::mt19937 rng(18);
  int worst_iterations = 0;
  for (int seed = 0; seed < 3; ++seed) {
    const Eigen::Affine3d truth = randomPose(rng, 100);
    const auto src = damagedSource(truth, 100 + seed);
    IcpOptions o;
    o.coarse = CoarseAlignment::Global;
    o.max_points = 3000;
    IcpSummary s;
    const Eigen::Affine3d T = alignIcp(src, target, o, &s);
    SCOPED_TRACE("seed " + std::to_string(seed) + ": " + s.briefReport());
    expectRecovered(T, truth, 0.01, 0.01);
    EXPECT_EQ(s.termination, Termination::Converged);
    EXPECT_GE(s.coarse_candidates, 24);
    worst_iterations = std::max(worst_iterations, s.iterations);
  }
  EXPECT_LT(worst_iterations, 100);
}

// The Stanford bunny (about 10 units across, no symmetry) against its own mesh: the source is
// the mesh refined to 0.15-unit edges, 10 % of its vertices pushed up to 0.5 units off, in 6
// random poses (16 before; BM_IcpFromAnyPose50 runs 50). Recovered to 0.01 unit (0.1 % of its
// size) and 0.01 degree.
TEST(Icp, BunnyFromAnyPose) {
  VDBSCAN_REQUIRE_DATA(path, "meshes/bunny-lowres.obj");
  const Mesh bunny = readMesh(path);
  const IcpTarget target = IcpTarget::fromMesh(bunny);
  const Mesh fine = refineMesh(bunny, 0.15);
  std::mt19937 rng(1839);
  std::uniform_real_distribution<double> off(-0.5, 0.5);
  for (int seed = 0; seed < 6; ++seed) {
    const Eigen::Affine3d truth = randomPose(rng, 20);
    std::vector<Eigen::Vector3d> src;
    for (std::size_t i = 0; i < fine.vertices.size(); ++i) {
      Eigen::Vector3d p = fine.vertices[i];
      if (i % 10 == 0) p += Eigen::Vector3d(off(rng), off(rng), off(rng));
      src.push_back(truth.inverse() * p);
    }
    IcpOptions o;
    o.coarse = CoarseAlignment::Global;
    o.max_points = 5000;
    IcpSummary s;
    const Eigen::Affine3d T = alignIcp(src, target, o, &s);
    SCOPED_TRACE("seed " + std::to_string(seed) + ": " + s.briefReport());
    const Eigen::Affine3d err = truth.inverse() * T;
    EXPECT_LT(rotationAngleDeg(err.linear()), 0.01);
    double worst = 0;
    for (const auto& v : bunny.vertices) worst = std::max(worst, (T * (truth.inverse() * v) - v).norm());
    EXPECT_LT(worst, 0.01);
    EXPECT_EQ(s.termination, Termination::Converged);
  }
}

TEST(Icp, EnumNamesAreTheCommandLineNames) {
  EXPECT_EQ(parseEnum<CoarseAlignment>("global"), CoarseAlignment::Global);
  EXPECT_EQ(parseEnum<IcpMetric>("point-to-point"), IcpMetric::PointToPoint);
  EXPECT_EQ(toString(IcpMetric::PointToPlane), "point-to-plane");
  EXPECT_EQ(parseEnum<IcpRejection>("lmeds"), IcpRejection::LeastMedian);
  EXPECT_EQ(toString(IcpRejection::Trimmed), "trimmed");
  EXPECT_EQ(parseEnum<CoarseAlignment>("moments"), CoarseAlignment::Moments);
  EXPECT_NE(test::inputErrorOf([] { parseEnum<IcpRejection>("ransac"); }).find("lmeds, trimmed, none"),
            std::string::npos);
}

TEST(Icp, BadInputIsRejectedWithTheFieldName) {
  const IcpTarget mesh = IcpTarget::fromMesh(icpPart());
  const std::vector<Eigen::Vector3d> src = refineMesh(icpPart(), 20.0).vertices;  // enough points
  auto err = [&](IcpOptions o) { return test::inputErrorOf([&] { alignIcp(src, mesh, o); }); };
  IcpOptions o;
  o.trim_fraction = 0;
  EXPECT_NE(err(o).find("trim_fraction"), std::string::npos);
  o = {};
  o.max_iterations = 0;
  EXPECT_NE(err(o).find("max_iterations"), std::string::npos);
  o = {};
  o.coarse = CoarseAlignment::Moments;
  o.initial = Eigen::Affine3d::Identity();
  EXPECT_NE(err(o).find("initial"), std::string::npos);
  o = {};
  Eigen::Affine3d shear = Eigen::Affine3d::Identity();
  shear(0, 1) = 0.3;
  o.initial = shear;
  EXPECT_NE(err(o).find("initial"), std::string::npos);
  // Too few points, and point-to-plane without target normals.
  EXPECT_NE(test::inputErrorOf([&] {
              alignIcp(std::vector<Eigen::Vector3d>{Eigen::Vector3d::Zero()}, mesh);
            }).find("at least 6"),
            std::string::npos);
  const IcpTarget cloud = IcpTarget::fromPoints(src);
  EXPECT_NE(test::inputErrorOf([&] { alignIcp(src, cloud); }).find("normals"), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              IcpTarget::fromPoints(src, std::vector<Eigen::Vector3d>{Eigen::Vector3d::UnitZ()});
            }).find("normals"),
            std::string::npos);
}

}  // namespace
}  // namespace vdbscan
