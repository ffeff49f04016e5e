// The whole inspection (ICP + deviations) and its report files, on a box whose reconstruction
// is the CAD shrunk by a known amount and moved by a known transform.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "support/inspect_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/svg.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {
namespace {

using test::cadPart;
using test::errorUpToBoxSymmetry;

// The CAD shrunk by 0.2 mm per side (an eroded reconstruction), then moved by a small known
// rigid motion, as a scanner's frame would differ from the CAD's.
Mesh erodedAndMoved(Eigen::Affine3d* recon_from_cad) {
  Mesh m = test::offsetPart(1.3, -0.2);
  const Eigen::Affine3d T =
      test::rigidMotion(2.0, Eigen::Vector3d(0.3, -1, 0.5), Eigen::Vector3d(0.8, -0.5, 1.2));
  m.transform(T);
  *recon_from_cad = T;
  return m;
}

TEST(Inspection, RegistersThenMeasuresTheErosion) {
  Eigen::Affine3d moved;
  const Mesh recon = erodedAndMoved(&moved);
  InspectionOptions o;
  o.deviation.sample_spacing = 2.0;
  InspectionSummary s;
  const InspectionResult r = inspectMesh(recon, cadPart(), o, &s);
  SCOPED_TRACE(s.briefReport());
  ASSERT_TRUE(s.registered);
  // The eroded box is centred on the CAD and shares its axes, so the ideal fit undoes the
  // motion. Unlike the exact surfaces of test_icp.cc, no pose fits every pair here: the
  // residuals are 0.2 mm everywhere and the pairs near the edges switch between faces, which
  // leaves shallow local minima; measured 0.03° and 0.011 mm, so 0.05° and 0.02 mm. The class
  // medians move by at most the pose error times the part's half-size: 0.003 mm for them, the
  // single corner maximum 0.015 mm.
  const Eigen::Affine3d err = r.cad_from_reconstruction * moved;
  EXPECT_LT(rotationAngleDeg(err.linear()), 0.05);
  EXPECT_LT(err.translation().norm(), 0.02);
  auto cls = [&](VertexClass c) { return s.deviation.per_class[static_cast<int>(c)]; };
  EXPECT_NEAR(cls(VertexClass::Planar).median, 0.2, 0.003);
  EXPECT_NEAR(cls(VertexClass::Edge).median, 0.2 * std::sqrt(2.0), 0.003);
  EXPECT_NEAR(cls(VertexClass::Corner).median, 0.2 * std::sqrt(3.0), 0.003);
  EXPECT_NEAR(s.deviation.overall.max_negative, -0.2 * std::sqrt(3.0), 0.015);
  EXPECT_EQ(s.deviation.overall.max_positive, 0.0);
}

TEST(Inspection, ReportFilesSayWhatWasMeasured) {
  Eigen::Affine3d moved;
  const Mesh recon = erodedAndMoved(&moved);
  InspectionOptions o;
  o.deviation.sample_spacing = 2.0;
  InspectionSummary s;
  const InspectionResult r = inspectMesh(recon, cadPart(), o, &s);
  const std::string dir = test::tempDir("inspect_report");
  ReportOptions ro;
  ro.units = "mm";
  ro.image_size = 128;
  ro.inputs = {{"reconstruction", "eroded <box>"}};
  ro.parallelism.threads = 1;
  writeInspectionReport(dir, r, s, ro);

  const auto j = nlohmann::json::parse(readTextFile(dir + "/report.json"));
  EXPECT_DOUBLE_EQ(j["classes"]["corner"]["median"].get<double>(), s.deviation.per_class[3].median);
  EXPECT_EQ(j["classes"]["corner"]["count"].get<int>(), 8);
  EXPECT_EQ(j["overall"]["count"].get<std::size_t>(), r.deviation.cad.vertices.size());
  EXPECT_EQ(j["icp"]["termination"], "converged");

  // deviation.ply: readMesh sees the geometry and colours; the deviation scalar sits at a
  // fixed offset of each 32-byte vertex record (6 floats, 3 uchar, float, uchar).
  const Mesh ply = readMesh(dir + "/deviation.ply");
  ASSERT_EQ(ply.vertices.size(), r.deviation.cad.vertices.size());
  EXPECT_TRUE(ply.hasColors());
  EXPECT_EQ(ply.triangles.size(), r.deviation.cad.triangles.size());
  const std::string bytes = readTextFile(dir + "/deviation.ply");
  const std::size_t body = bytes.find("end_header\n") + std::strlen("end_header\n");
  for (std::size_t i = 0; i < ply.vertices.size(); i += 97) {
    float dev;
    std::memcpy(&dev, bytes.data() + body + i * 32 + 27, 4);
    EXPECT_FLOAT_EQ(dev, static_cast<float>(r.deviation.signed_distance[i]));
    EXPECT_EQ(static_cast<int>(static_cast<unsigned char>(bytes[body + i * 32 + 31])),
              static_cast<int>(r.deviation.classes[i]));
  }

  // report.html: self-contained (4 embedded PNG views, inline SVG, no external reference),
  // the table's corner median, escaped inputs.
  const std::string html = readTextFile(dir + "/report.html");
  std::size_t pngs = 0;
  for (std::size_t at = html.find("data:image/png;base64,"); at != std::string::npos;
       at = html.find("data:image/png;base64,", at + 1))
    ++pngs;
  EXPECT_EQ(pngs, 4u);
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_EQ(html.find("src='http"), std::string::npos);
  EXPECT_EQ(html.find("href='http"), std::string::npos);
  EXPECT_NE(html.find("eroded &lt;box&gt;"), std::string::npos);
  std::ostringstream corner;
  corner << std::setprecision(4) << s.deviation.per_class[3].median;
  EXPECT_NE(html.find("<td>" + corner.str() + "</td>"), std::string::npos);  // the corner median
}

// The pre-aligned case above from 15 poses with rotations uniform over the whole sphere and
// translations up to 200 mm: the global start and ICP reach the same tolerances as from a 2°
// start (0.05° and 0.02 mm, measured 0.03° and 0.011 mm there), and the planar median. The
// issue's 50 poses (41 s of test time under load) are bench_inspect's
// BM_InspectErodedPartFromAnyPose50, which counts the poses outside these tolerances.
TEST(Inspection, ErodedPartFromAnyPose) {
  std::mt19937 rng(2026);
  const Mesh cad = cadPart();
  const Mesh eroded = test::offsetPart(1.3, -0.2);
  double worst_corner = 0;
  for (int seed = 0; seed < 15; ++seed) {
    const Eigen::Affine3d moved = test::randomPose(rng, 200);
    Mesh recon = eroded;
    recon.transform(moved);
    InspectionOptions o;
    o.icp.coarse = CoarseAlignment::Global;
    o.deviation.sample_spacing = 2.0;
    InspectionSummary s;
    const InspectionResult r = inspectMesh(recon, cad, o, &s);
    SCOPED_TRACE("seed " + std::to_string(seed) + ": " + s.briefReport());
    EXPECT_FALSE(s.registration_failed);
    const auto [deg, mm] = errorUpToBoxSymmetry(r.cad_from_reconstruction * moved);
    EXPECT_LT(deg, 0.05);
    EXPECT_LT(mm, 0.02);
    auto cls = [&](VertexClass c) { return s.deviation.per_class[static_cast<int>(c)]; };
    EXPECT_NEAR(cls(VertexClass::Planar).median, 0.2, 0.003);
    // The median of the 8 corners follows the pose error at the corners: measured at most
    // 0.0044 mm over the benchmark's 50 poses (2 are beyond the pre-aligned test's 0.003), so
    // 0.006.
    EXPECT_NEAR(cls(VertexClass::Corner).median, 0.2 * std::sqrt(3.0), 0.006);
    worst_corner = std::max(worst_corner, std::abs(cls(VertexClass::Corner).median - 0.2 * std::sqrt(3.0)));
  }
  std::printf("worst corner-median error over 15 poses: %.4f mm\n", worst_corner);
}

// Registration that cannot succeed: a sphere (radius 50 mm) against a box (80 x 60 x 40 mm).
// Whether or not ICP converges, the kept pairs' RMS distance is many mm against a 1.08 mm limit
// (1 % of the box's diagonal): reported failed in the summary, report.json and at the top of the HTML.
TEST(Inspection, SphereAgainstBoxIsReportedFailed) {
  SceneOptions mm;
  mm.scale = 1000;
  const Mesh sphere = makeScene("sphere", mm), box = makeScene("box", mm);
  InspectionOptions o;
  o.icp.coarse = CoarseAlignment::Global;
  InspectionSummary s;
  const InspectionResult r = inspectMesh(sphere, box, o, &s);
  SCOPED_TRACE(s.briefReport());
  EXPECT_TRUE(s.registration_failed);
  EXPECT_NEAR(s.registration_rms_limit, 0.01 * std::sqrt(80.0 * 80 + 60 * 60 + 40 * 40), 1e-9);
  EXPECT_GT(s.icp.final_rms_distance, 2 * s.registration_rms_limit);
  ASSERT_FALSE(s.registration_problems.empty());
  EXPECT_NE(s.briefReport().find("RMS distance of the kept pairs"), std::string::npos);
  EXPECT_EQ(s.briefReport().rfind("REGISTRATION FAILED", 0), 0u);
  const nlohmann::json j = inspectionJson(r, s);
  EXPECT_TRUE(j["registration"]["failed"].get<bool>());
  EXPECT_EQ(j["registration"]["problems"].size(), s.registration_problems.size());
  ReportOptions ro;
  ro.image_size = 64;
  const std::string html = inspectionHtml(r, s, ro);
  const std::size_t banner = html.find("id='registration-failed'");
  ASSERT_NE(banner, std::string::npos);
  EXPECT_LT(banner, html.find("<h2>Deviation"));  // at the top, before any number of the part
  EXPECT_NE(html.find(xmlEscape(s.registration_problems.front())), std::string::npos);
  // The same pair registered as it should be (the box against itself) is not failed.
  InspectionSummary ok;
  inspectMesh(refineMesh(box, 5.0), box, o, &ok);
  EXPECT_FALSE(ok.registration_failed) << ok.briefReport();
  EXPECT_EQ(inspectionHtml(r, ok, ro).find("id='registration-failed'"), std::string::npos);
}

// A registration stopped at the iteration cap is failed whatever its residual.
TEST(Inspection, IterationCapIsReportedFailed) {
  Eigen::Affine3d moved;
  const Mesh recon = erodedAndMoved(&moved);
  InspectionOptions o;
  o.icp.metric = IcpMetric::PointToPoint;  // converges linearly: 3 steps do not get there
  o.icp.max_iterations = 3;
  o.deviation.sample_spacing = 5.0;
  InspectionSummary s;
  inspectMesh(recon, cadPart(), o, &s);
  EXPECT_EQ(s.icp.termination, Termination::IterationLimit);
  EXPECT_TRUE(s.registration_failed);
  ASSERT_FALSE(s.registration_problems.empty());
  EXPECT_NE(s.registration_problems.front().find("3 iterations"), std::string::npos);
  // An implausibly strict inlier share is a failure too, and says so with the numbers.
  o = {};
  o.min_inlier_fraction = 1.0;
  o.icp.rejection = IcpRejection::Trimmed;
  o.icp.trim_fraction = 0.9;
  inspectMesh(recon, cadPart(), o, &s);
  EXPECT_TRUE(s.registration_failed);
  EXPECT_NE(s.briefReport().find("90 % of the points kept as pairs (at least 100 % expected)"),
            std::string::npos)
      << s.briefReport();
}

// Small components (CT noise specks) are dropped by area relative to the largest: the
// eroded part plus a 1 mm cube 30 mm off it, and a 12 mm cube, with min_component 0.01: the
// speck (6 mm^2 of 9,700) goes, the 12 mm cube (864 mm^2) stays.
TEST(Inspection, SmallComponentsAreDropped) {
  Eigen::Affine3d moved;
  Mesh recon = erodedAndMoved(&moved);
  const std::size_t part_faces = recon.faceCount();
  SceneOptions speck;
  speck.scale = 1000.0 / 80;  // the box scene is 80 mm long at scale 1000
  Mesh small = makeScene("box", speck);
  for (auto& v : small.vertices)
    v = Eigen::Vector3d(0, 0, 30) + v.cwiseQuotient(Eigen::Vector3d(1, 0.75, 0.5));
  Mesh big = makeScene("box", speck);
  for (auto& v : big.vertices)
    v = Eigen::Vector3d(100, 0, 0) + 12.0 * v.cwiseQuotient(Eigen::Vector3d(1, 0.75, 0.5));
  recon.append(small);
  recon.append(big);
  std::size_t dropped = 0, faces = 0, components = 0;
  const Mesh kept = dropSmallComponents(recon, 0.01, &dropped, &faces, &components);
  EXPECT_EQ(components, 3u);
  EXPECT_EQ(dropped, 1u);
  EXPECT_EQ(faces, small.faceCount());
  EXPECT_EQ(kept.faceCount(), part_faces + big.faceCount());
  EXPECT_EQ(kept.vertices.size(), recon.vertices.size() - small.vertices.size());
  EXPECT_NEAR(kept.bounds().max().x(), 106.0, 1e-9);                   // the 12 mm cube is still there
  EXPECT_EQ(dropSmallComponents(recon, 1.0).faceCount(), part_faces);  // --largest
  EXPECT_EQ(dropSmallComponents(recon, 0.0).faceCount(), recon.faceCount());
  // Through inspectMesh: the summary counts them.
  InspectionOptions o;
  o.min_component = 1.0;
  o.deviation.sample_spacing = 5.0;
  InspectionSummary s;
  inspectMesh(recon, cadPart(), o, &s);
  EXPECT_EQ(s.components_dropped, 2u);
  EXPECT_FALSE(s.registration_failed) << s.briefReport();
  o.min_component = 1.5;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("min_component"), std::string::npos);
}

TEST(Inspection, Base64OfTheRfcVectors) {
  EXPECT_EQ(base64Encode(""), "");
  EXPECT_EQ(base64Encode("f"), "Zg==");
  EXPECT_EQ(base64Encode("fo"), "Zm8=");
  EXPECT_EQ(base64Encode("foo"), "Zm9v");
  EXPECT_EQ(base64Encode("foobar"), "Zm9vYmFy");
}

TEST(Inspection, DefaultOptionsAreValid) {
  InspectionOptions o;
  o.validate();
  ReportOptions{}.validate();
  // A volume-preserving CT threshold needs no reference volume: inspectCtVolume takes the CAD's.
  o.ct.threshold.method = ThresholdMethod::VolumePreserving;
  o.validate();
  o.deviation.sample_spacing = -1;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("sample_spacing"), std::string::npos);
}

TEST(Inspection, BadOptionsNameTheField) {
  ReportOptions ro;
  ro.image_size = 8;
  EXPECT_NE(test::inputErrorOf([&] { ro.validate(); }).find("image_size"), std::string::npos);
  Mesh empty;
  EXPECT_NE(test::inputErrorOf([&] { inspectMesh(empty, cadPart()); }).find("reconstruction"),
            std::string::npos);
}

}  // namespace
}  // namespace vdbscan
