// Inspection: ICP and closest-point distances, with Open3D beside them in
// benchmarks/inspect_peers.py (same point sets, written here to $VDBSCAN_BENCH_TMP, default
// /tmp/vdbscan-bench-inspect), and the CT accuracy paper's parameter study (`--study`).
// Results: docs/benchmarks.md and docs/inspection.md.
//
// ICP case: the Stanford bunny ($VDBSCAN_DATA/meshes/bunny-lowres.obj; a test-part block with
// a sphere on it when absent) scaled to a 100-unit bounding-box diagonal; 100k source points
// and 100k independent target points sampled uniformly on its faces (target normals: the
// face normals), Gaussian noise of 0.05 units on both, stored as float; the source moved by
// 3° and 1 unit. Point-to-plane, no rejection but a 5-unit correspondence limit, at most 30
// iterations: Open3D's registration_icp defaults, so both do the same job.
// Distance case: a sphere of radius 50 and 1,046,528 triangles, 1M query points within 0.5 of it.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "support/ct_fixtures.h"
#include "support/data_dir.h"
#include "support/inspect_fixtures.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/inspect/closest_point.h"
#include "vdbscan/inspect/icp.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

namespace {

using namespace vdbscan;

std::string tmpDir() {
  const char* d = std::getenv("VDBSCAN_BENCH_TMP");
  return d && *d ? d : "/tmp/vdbscan-bench-inspect";
}

Mesh icpSurface(std::string* name) {
  const std::string bunny = test::dataPath("meshes/bunny-lowres.obj");
  Mesh m;
  if (!bunny.empty()) {
    try {
      m = readMesh(bunny);
      *name = "bunny";
    } catch (const std::exception&) {
    }
  }
  if (m.empty()) {
    m = makeScene("test-part");
    Mesh ball = makeScene("sphere");
    for (auto& v : ball.vertices) v = 0.2 * v + Eigen::Vector3d(0.005, 0.0, 0.045);
    m.append(ball);
    *name = "test-part+sphere";
  }
  m.triangulate();
  const Eigen::AlignedBox3d box = m.bounds();
  const double s = 100.0 / box.diagonal().norm();
  for (auto& v : m.vertices) v = (v - box.center()) * s;
  return m;
}

// Uniform samples of the surface with Gaussian noise, stored as float for both sides.
void samplePoints(const Mesh& m, std::size_t n, unsigned seed, double noise,
                  std::vector<Eigen::Vector3d>* pts, std::vector<Eigen::Vector3d>* normals) {
  std::vector<Eigen::Vector3d> p, nrm;
  samplePointsOnSurface(m, n, seed, &p, &nrm);
  std::mt19937 rng(seed + 1000);
  std::normal_distribution<double> g(0, noise);
  for (std::size_t k = 0; k < n; ++k) {
    pts->push_back((p[k] + Eigen::Vector3d(g(rng), g(rng), g(rng))).cast<float>().cast<double>());
    if (normals) normals->push_back(nrm[k].cast<float>().cast<double>());
  }
}

struct IcpCase {
  std::vector<Eigen::Vector3d> src, tgt, tgt_normals;
  Eigen::Affine3d truth = Eigen::Affine3d::Identity();  // target_from_source
  std::string surface;
};

const IcpCase& icpCase() {
  static const IcpCase c = [] {
    IcpCase c;
    const Mesh m = icpSurface(&c.surface);
    c.truth.linear() =
        Eigen::AngleAxisd(3.0 * M_PI / 180, Eigen::Vector3d(1, 1, 0.3).normalized()).toRotationMatrix();
    c.truth.translation() = Eigen::Vector3d(0.6, -0.5, 0.6);
    std::vector<Eigen::Vector3d> src_in_target;
    samplePoints(m, 100000, 1, 0.05, &src_in_target, nullptr);
    for (const auto& p : src_in_target) c.src.push_back((c.truth.inverse() * p).cast<float>().cast<double>());
    samplePoints(m, 100000, 2, 0.05, &c.tgt, &c.tgt_normals);
    Mesh s, t;
    s.vertices = c.src;
    t.vertices = c.tgt;
    for (const auto& n : c.tgt_normals) t.normals.push_back(n.cast<float>());
    makeDirectories(tmpDir());
    writeMesh(tmpDir() + "/icp_source.ply", s);
    writeMesh(tmpDir() + "/icp_target.ply", t);
    return c;
  }();
  return c;
}

IcpOptions benchIcpOptions(int threads) {
  IcpOptions o;
  o.metric = IcpMetric::PointToPlane;
  o.rejection = IcpRejection::None;
  o.max_distance = 5.0;
  o.max_iterations = 30;
  o.translation_tolerance = 1e-5;  // 1e-7 of the diagonal
  o.rotation_tolerance_deg = 1e-5;
  o.parallelism.threads = threads;
  return o;
}

void BM_IcpPointToPlane100k(benchmark::State& state) {
  const IcpCase& c = icpCase();
  const int threads = static_cast<int>(state.range(0));
  IcpSummary s;
  Eigen::Affine3d T;
  double seconds = 1e30;  // best of the iterations, as the peer's best of 3
  for (auto _ : state) {
    // Open3D's registration_icp builds its k-d tree inside the call: so do we here.
    const auto t0 = std::chrono::steady_clock::now();
    const IcpTarget target = IcpTarget::fromPoints(c.tgt, c.tgt_normals);
    T = alignIcp(c.src, target, benchIcpOptions(threads), &s);
    seconds = std::min(seconds, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  const Eigen::Affine3d err = c.truth.inverse() * T;
  state.counters["iterations"] = s.iterations;
  state.counters["rms"] = s.final_rms_distance;
  state.counters["rot_err_deg"] = rotationAngleDeg(err.linear());
  state.counters["trans_err"] = (T.translation() - c.truth.translation()).norm();
  state.counters["best_s"] = seconds;
  nlohmann::json j;
  j["surface"] = c.surface;
  j["threads"] = threads;
  j["iterations"] = s.iterations;
  j["rms"] = s.final_rms_distance;
  j["inliers"] = s.inliers;
  j["seconds"] = seconds;  // target build + registration, as Open3D's call
  j["target_from_source"] = matrixJson(T);
  j["truth"] = matrixJson(c.truth);
  writeTextAtomically(tmpDir() + "/icp_ours_" + std::to_string(threads) + ".json", j.dump(2));
}
BENCHMARK(BM_IcpPointToPlane100k)
    ->Arg(1)
    ->Arg(2)
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

struct DistanceCase {
  Mesh sphere;
  std::vector<Eigen::Vector3d> queries;
};

const DistanceCase& distanceCase() {
  static const DistanceCase c = [] {
    DistanceCase c;
    SceneOptions so;
    so.resolution = 1024;  // 1024 x 512 quads -> 1,048,576 triangles (less at the poles)
    so.scale = 1000;
    c.sphere = makeScene("sphere", so);
    std::mt19937 rng(9);
    std::normal_distribution<double> g(0, 1);
    // A shell of +-0.5 (1 % of the radius) around the sphere: where CAD vertices lie from a
    // reconstruction being inspected.
    std::uniform_real_distribution<double> r(49.5, 50.5);
    for (int i = 0; i < 1000000; ++i) {
      const Eigen::Vector3d d = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      c.queries.push_back((r(rng) * d).cast<float>().cast<double>());
    }
    Mesh q;
    q.vertices = c.queries;
    writeMesh(tmpDir() + "/dist_mesh.ply", c.sphere);
    writeMesh(tmpDir() + "/dist_queries.ply", q);
    return c;
  }();
  return c;
}

void BM_TreeBuild1M(benchmark::State& state) {
  const DistanceCase& c = distanceCase();
  Parallelism par;
  par.threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    TriangleTree tree(c.sphere, par);
    benchmark::DoNotOptimize(tree.nodeCount());
  }
  state.counters["triangles"] = static_cast<double>(c.sphere.triangles.size());
}
BENCHMARK(BM_TreeBuild1M)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DistanceQueries1M(benchmark::State& state) {
  const DistanceCase& c = distanceCase();
  const TriangleTree tree(c.sphere);
  const int threads = static_cast<int>(state.range(0));
  double sum = 0;
  for (auto _ : state) {
    ClosestPointOptions o;
    o.parallelism.threads = threads;
    const auto hits = tree.closestAll(c.queries, o);
    sum = 0;
    for (const auto& h : hits) sum += h.distance;
  }
  state.counters["queries_per_s"] = benchmark::Counter(static_cast<double>(c.queries.size()),
                                                       benchmark::Counter::kIsIterationInvariantRate);
  state.counters["mean_dist"] = sum / c.queries.size();
}
BENCHMARK(BM_DistanceQueries1M)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------------------------------------
// Registration from any pose at the size of issue #18's real pair: a reconstruction of about
// 1.5M faces with 1,400 small noise components (cubes of 0.2 units) against a CAD of about
// 35k vertices, in a random pose (rotation uniform over the sphere). The surface is
// icpSurface()'s (bunny or its stand-in, 100-unit diagonal): the reconstruction is it refined
// to 1.5M faces, the CAD refined to 35k vertices. inspectMesh with coarse = global,
// min_component = 0.01 (drops the specks) and the library's defaults otherwise (200k ICP
// points, least-median point-to-plane), then the deviations at the CAD's vertices.
struct GlobalCase {
  Mesh recon, cad;
  Eigen::Affine3d recon_from_cad = Eigen::Affine3d::Identity();
};

const GlobalCase& globalCase() {
  static const GlobalCase c = [] {
    GlobalCase c;
    std::string name;
    const Mesh m = icpSurface(&name);
    auto refineTo = [&](std::size_t faces) {
      double edge = 10.0;
      Mesh r = refineMesh(m, edge);
      while (r.faceCount() < faces) {
        edge *= std::sqrt(double(r.faceCount()) / double(faces)) * 0.98;
        r = refineMesh(m, edge);
      }
      return r;
    };
    c.recon = refineTo(1500000);
    c.cad = refineTo(70000);  // about 35k vertices
    std::mt19937 rng(18);
    std::uniform_real_distribution<double> u(-50, 50);
    Mesh cube = makeScene("box");
    for (auto& v : cube.vertices) v = v.cwiseQuotient(Eigen::Vector3d(0.08, 0.06, 0.04)) * 0.2;
    for (int k = 0; k < 1400; ++k) {
      Mesh speck = cube;
      const Eigen::Vector3d at(u(rng), u(rng), u(rng));
      for (auto& v : speck.vertices) v += at;
      c.recon.append(speck);
    }
    std::normal_distribution<double> g;
    Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
    q.normalize();
    c.recon_from_cad.linear() = q.toRotationMatrix();
    c.recon_from_cad.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
    c.recon.transform(c.recon_from_cad);
    // The pair for inspect_peers.py (Open3D's FPFH + RANSAC + ICP, and `vdbscan inspect` from
    // the files), with the true pose.
    makeDirectories(tmpDir());
    writeMesh(tmpDir() + "/anypose_recon.ply", c.recon);
    writeMesh(tmpDir() + "/anypose_cad.ply", c.cad);
    nlohmann::json j;
    j["recon_from_cad"] = matrixJson(c.recon_from_cad);
    j["surface"] = name;
    writeTextAtomically(tmpDir() + "/anypose_truth.json", j.dump(2));
    return c;
  }();
  return c;
}

void BM_InspectFromAnyPose(benchmark::State& state) {
  const GlobalCase& c = globalCase();
  InspectionOptions o;
  o.icp.coarse = CoarseAlignment::Global;
  o.min_component = 0.01;
  o.parallelism.threads = static_cast<int>(state.range(0));
  InspectionSummary s;
  InspectionResult r;
  double seconds = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    r = inspectMesh(c.recon, c.cad, o, &s);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const Eigen::Affine3d err = r.cad_from_reconstruction * c.recon_from_cad;
  state.counters["recon_faces"] = static_cast<double>(c.recon.faceCount());
  state.counters["cad_vertices"] = static_cast<double>(c.cad.vertices.size());
  state.counters["dropped"] = static_cast<double>(s.components_dropped);
  state.counters["failed"] = s.registration_failed;
  state.counters["rot_err_deg"] = rotationAngleDeg(err.linear());
  state.counters["trans_err"] = err.translation().norm();
  state.counters["icp_s"] = s.seconds_icp;
  state.counters["deviation_s"] = s.seconds_deviation;
  state.counters["iterations"] = s.icp.iterations;
  nlohmann::json j;
  j["seconds"] = seconds;
  j["seconds_icp"] = s.seconds_icp;
  j["seconds_deviation"] = s.seconds_deviation;
  j["rotation_error_deg"] = rotationAngleDeg(err.linear());
  j["translation_error"] = err.translation().norm();
  j["failed"] = s.registration_failed;
  j["threads"] = state.range(0);
  writeTextAtomically(tmpDir() + "/anypose_ours.json", j.dump(2));
}
BENCHMARK(BM_InspectFromAnyPose)->Arg(2)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// The any-pose acceptance, 50 poses (the unit tests in tests/inspect/test_icp.cc run 3
// and 6 of them): Arg 0 the irregular tetrahedron against its own surface cut into 0.9-voxel
// triangles (source: 1.5-voxel refinement, 10 % outliers, a hole; 3000 ICP points); Arg 1 the
// Stanford bunny against its own mesh (0.15-unit refinement, 10 % of the vertices up to 0.5
// off; 5000 points; skipped without $VDBSCAN_DATA). Global coarse start, then the robust ICP.
// `misses` counts the poses outside 0.01 voxel (unit) / 0.01 degree or not converged: the
// acceptance is misses = 0; worst_* are the largest errors over the 50.
void BM_IcpFromAnyPose50(benchmark::State& state) {
  const bool bunny_case = state.range(0) == 1;
  Mesh target_mesh, fine;
  std::vector<Eigen::Vector3d> check;
  if (bunny_case) {
    const std::string path = test::dataPath("meshes/bunny-lowres.obj");
    if (path.empty()) {
      state.SkipWithError("needs $VDBSCAN_DATA/meshes/bunny-lowres.obj");
      return;
    }
    target_mesh = readMesh(path);
    fine = refineMesh(target_mesh, 0.15);
    check = target_mesh.vertices;
  } else {
    target_mesh = refineMesh(test::icpPart(), 0.9);
    check = test::icpPart().vertices;
  }
  const IcpTarget target = IcpTarget::fromMesh(target_mesh);
  int misses = 0;
  double worst_deg = 0, worst_dist = 0, seconds = 0;
  for (auto _ : state) {
    std::mt19937 rng(bunny_case ? 1839 : 18);
    std::uniform_real_distribution<double> off(-0.5, 0.5);
    for (int seed = 0; seed < 50; ++seed) {
      const Eigen::Affine3d truth = test::randomPose(rng, bunny_case ? 20 : 100);
      std::vector<Eigen::Vector3d> src;
      if (bunny_case) {
        for (std::size_t i = 0; i < fine.vertices.size(); ++i) {
          Eigen::Vector3d p = fine.vertices[i];
          if (i % 10 == 0) p += Eigen::Vector3d(off(rng), off(rng), off(rng));
          src.push_back(truth.inverse() * p);
        }
      } else {
        src = test::damagedSource(truth, 100 + seed);
      }
      IcpOptions o;
      o.coarse = CoarseAlignment::Global;
      o.max_points = bunny_case ? 5000 : 3000;
      IcpSummary s;
      const auto t0 = std::chrono::steady_clock::now();
      const Eigen::Affine3d T = alignIcp(src, target, o, &s);
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const Eigen::Affine3d err = truth.inverse() * T;
      const double deg = rotationAngleDeg(err.linear());
      double dist = 0;
      for (const auto& v : check) dist = std::max(dist, (T * (truth.inverse() * v) - v).norm());
      worst_deg = std::max(worst_deg, deg);
      worst_dist = std::max(worst_dist, dist);
      if (deg >= 0.01 || dist >= 0.01 || s.termination != Termination::Converged) ++misses;
    }
  }
  state.counters["poses"] = 50;
  state.counters["misses"] = misses;
  state.counters["worst_deg"] = worst_deg;
  state.counters["worst_dist"] = worst_dist;
  state.counters["s_per_pose"] = seconds / 50;
}
BENCHMARK(BM_IcpFromAnyPose50)->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// The CAD part and its 0.2 mm erosion from 50 poses (tests/inspect/test_inspection.cc's
// ErodedPartFromAnyPose runs the first 15): inspectMesh with the global start; `misses` counts
// the poses reported failed or outside 0.05 deg / 0.02 mm (up to the box's symmetry) or with a
// planar median off 0.2 mm by 0.003 or a corner median off 0.2 sqrt 3 by 0.006.
void BM_InspectErodedPartFromAnyPose50(benchmark::State& state) {
  const Mesh cad = test::cadPart();
  const Mesh eroded = test::offsetPart(1.3, -0.2);
  int misses = 0;
  double worst_deg = 0, worst_mm = 0, worst_corner = 0;
  for (auto _ : state) {
    std::mt19937 rng(2026);
    for (int seed = 0; seed < 50; ++seed) {
      const Eigen::Affine3d moved = test::randomPose(rng, 200);
      Mesh recon = eroded;
      recon.transform(moved);
      InspectionOptions o;
      o.icp.coarse = CoarseAlignment::Global;
      o.deviation.sample_spacing = 2.0;
      InspectionSummary s;
      const InspectionResult r = inspectMesh(recon, cad, o, &s);
      const auto [deg, mm] = test::errorUpToBoxSymmetry(r.cad_from_reconstruction * moved);
      const double planar = s.deviation.per_class[static_cast<int>(VertexClass::Planar)].median;
      const double corner = std::abs(s.deviation.per_class[static_cast<int>(VertexClass::Corner)].median -
                                     0.2 * std::sqrt(3.0));
      worst_deg = std::max(worst_deg, deg);
      worst_mm = std::max(worst_mm, mm);
      worst_corner = std::max(worst_corner, corner);
      if (s.registration_failed || deg >= 0.05 || mm >= 0.02 || std::abs(planar - 0.2) > 0.003 ||
          corner > 0.006)
        ++misses;
    }
  }
  state.counters["poses"] = 50;
  state.counters["misses"] = misses;
  state.counters["worst_deg"] = worst_deg;
  state.counters["worst_mm"] = worst_mm;
  state.counters["worst_corner_mm"] = worst_corner;
}
BENCHMARK(BM_InspectErodedPartFromAnyPose50)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// The CT accuracy paper's parameter study on phantoms of its test part.

struct StudyRow {
  const char* name;
  double tilt_deg, slice_step, slice_thickness;
  ThresholdMethod method;
};

int runStudy() {
  const Mesh cad = test::cadPart();
  const StudyRow rows[] = {
      {"reference (0°, 1.5 mm / 1 mm, VPM)", 0, 1.0, 1.5, ThresholdMethod::VolumePreserving},
      {"45° orientation", 45, 1.0, 1.5, ThresholdMethod::VolumePreserving},
      {"slices 3 mm / 3 mm", 0, 3.0, 3.0, ThresholdMethod::VolumePreserving},
      {"Otsu threshold", 0, 1.0, 1.5, ThresholdMethod::Otsu},
      {"MPM threshold", 0, 1.0, 1.5, ThresholdMethod::MomentPreserving},
  };
  std::printf(
      "| setting | meshing | threshold | overall median | overall max | edges median | edges max | corners "
      "median | corners max | planar median | planar max |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const StudyRow& row : rows) {
    CtPhantomOptions po = test::paperScanner(test::CtUnits::Millimetres);
    po.spacing.z() = row.slice_step;
    po.slice_thickness = row.slice_thickness;
    po.noise_sigma = 5.0;
    po.tilt_deg = row.tilt_deg;
    CtPhantomSummary ps;
    const auto density = makeCtPhantom(cad, po, &ps);
    for (bool sharp : {false, true}) {
      InspectionOptions io;
      io.icp.initial = Eigen::Affine3d(ps.scan_from_part.inverse());
      io.deviation.sample_spacing = 0.5;
      io.ct.threshold.method = row.method;
      io.ct.sharp_features = sharp;
      InspectionSummary s;
      inspectCtVolume(*density, cad, io, &s);
      const CtSurfaceSummary& cs = s.ct;
      const DeviationSummary& d = s.deviation;
      auto cls = [&](VertexClass c) { return d.per_class[static_cast<int>(c)]; };
      std::printf("| %s | %s | %.1f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", row.name,
                  sharp ? "sharp" : "plain", cs.thresholds.threshold, d.overall.median, d.overall.max_abs,
                  cls(VertexClass::Edge).median, cls(VertexClass::Edge).max_abs,
                  cls(VertexClass::Corner).median, cls(VertexClass::Corner).max_abs,
                  cls(VertexClass::Planar).median, cls(VertexClass::Planar).max_abs);
      std::fflush(stdout);
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--study") == 0) return runStudy();
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
