// The whole inspection (ICP + deviations) and its report files, on a box whose reconstruction
// is the CAD shrunk by a known amount and moved by a known transform.
#include <gtest/gtest.h>

#include <cstring>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/inspect_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {
namespace {

using test::cadPart;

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
