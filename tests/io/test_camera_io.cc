#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <fstream>
#include <random>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/synth/mark_rig.h"

namespace vdbscan {
namespace {

using test::inputErrorOf;

Camera makeCamera(std::mt19937& rng, const std::string& name, const Distortion& d = {}) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = 900 + 100 * u(rng);
  K(1, 1) = 910 + 100 * u(rng);
  K(0, 1) = 0.5 * u(rng);
  K(0, 2) = 320 + 5 * u(rng);
  K(1, 2) = 240 + 5 * u(rng);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(3.0 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized())
                      .toRotationMatrix();
  pose.translation() = Eigen::Vector3d(0.1 * u(rng), 0.1 * u(rng), 3 + u(rng));
  Camera cam(K, pose, 640, 480, d);
  cam.setName(name);
  return cam;
}

void writeFile(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

void expectSameCamera(const Camera& a, const Camera& b, double tol) {
  EXPECT_EQ(a.name(), b.name());
  EXPECT_EQ(a.width(), b.width());
  EXPECT_EQ(a.height(), b.height());
  EXPECT_LE((a.K() - b.K()).cwiseAbs().maxCoeff(), tol * a.K().norm());
  EXPECT_LE((a.camFromWorld().matrix() - b.camFromWorld().matrix()).cwiseAbs().maxCoeff(), tol);
  EXPECT_EQ(a.distortion().k1, b.distortion().k1);
  EXPECT_EQ(a.distortion().k2, b.distortion().k2);
  EXPECT_EQ(a.distortion().p1, b.distortion().p1);
  EXPECT_EQ(a.distortion().p2, b.distortion().p2);
  EXPECT_EQ(a.distortion().k3, b.distortion().k3);
}

TEST(CameraIo, JsonRoundTrip) {
  std::mt19937 rng(1);
  CameraSet cams = {makeCamera(rng, "view0001", {-0.2, 0.05, 0.001, -0.002, 0.003}),
                    makeCamera(rng, "view0002"), makeCamera(rng, "")};
  const std::string path = test::tempDir("camio") + "/cameras.json";
  writeCamerasJson(path, cams, "mm");
  std::string units;
  const CameraSet back = readCamerasJson(path, &units);
  EXPECT_EQ(units, "mm");
  ASSERT_EQ(back.size(), cams.size());
  // Doubles are written with round-trip precision; the pose passes through re-orthonormalisation.
  for (size_t i = 0; i < cams.size(); ++i) expectSameCamera(cams[i], back[i], 1e-15);
  EXPECT_EQ(detectCameraFileFormat(path), CameraFileFormat::Json);
  EXPECT_EQ(readCameras(path).size(), 3u);
  const auto doc = nlohmann::json::parse(readTextFile(path));
  EXPECT_EQ(doc["version"], kCamerasJsonVersion);
  EXPECT_EQ(doc["format"], "vdbscan-cameras");
  EXPECT_EQ(doc["cameras"][0]["cam_from_world"]["R"].size(), 9u);
}

TEST(CameraIo, JsonErrors) {
  const std::string dir = test::tempDir("camio_json");
  writeFile(dir + "/bad.json", "{\n  \"version\": 1,\n  \"cameras\": [ 1, ]\n}\n");
  EXPECT_NE(inputErrorOf([&] { readCamerasJson(dir + "/bad.json"); }).find("bad.json:3:"), std::string::npos);
  writeFile(dir + "/v2.json", R"({"version": 2, "cameras": []})");
  EXPECT_NE(inputErrorOf([&] { readCamerasJson(dir + "/v2.json"); }).find("version 2"), std::string::npos);
  writeFile(dir + "/nofx.json",
            R"({"version": 1, "cameras": [{"name": "a", "width": 4, "height": 3,
               "K": {"fy": 1, "cx": 1, "cy": 1},
               "cam_from_world": {"R": [1,0,0,0,1,0,0,0,1], "t": [0,0,0]}}]})");
  const std::string msg = inputErrorOf([&] { readCamerasJson(dir + "/nofx.json"); });
  EXPECT_NE(msg.find("K.fx"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'a'"), std::string::npos) << msg;
  writeFile(dir + "/notrot.json",
            R"({"version": 1, "cameras": [{"width": 4, "height": 3,
               "K": {"fx": 1, "fy": 1, "cx": 1, "cy": 1},
               "cam_from_world": {"R": [1,0,0,0,2,0,0,0,1], "t": [0,0,0]}}]})");
  EXPECT_NE(inputErrorOf([&] { readCamerasJson(dir + "/notrot.json"); }).find("not a rotation"),
            std::string::npos);
  EXPECT_THROW(readCamerasJson(dir + "/missing.json"), IoError);
}

TEST(CameraIo, ProjectionMatrixListWithComments) {
  std::mt19937 rng(2);
  CameraSet truth = {makeCamera(rng, ""), makeCamera(rng, ""), makeCamera(rng, "")};
  std::ostringstream text;
  text.precision(17);
  text << "# three cameras, P = K [R | t], row-major\n\n";
  const Matrix34d P0 = truth[0].projectionMatrix();
  for (int k = 0; k < 12; ++k) text << P0(k / 4, k % 4) << (k == 11 ? "  # one line\n" : " ");
  text << "\n   # second camera as three rows, scaled by -3\n";
  const Matrix34d P1 = -3.0 * truth[1].projectionMatrix();
  for (int r = 0; r < 3; ++r)
    text << P1(r, 0) << " " << P1(r, 1) << " " << P1(r, 2) << " " << P1(r, 3) << "\r\n";
  const Matrix34d P2 = 1e-3 * truth[2].projectionMatrix();
  for (int k = 0; k < 12; ++k) text << P2(k / 4, k % 4) << " ";
  text << "\n";
  const std::string path = test::tempDir("camio_p") + "/projections.txt";
  writeFile(path, text.str());
  EXPECT_EQ(detectCameraFileFormat(path), CameraFileFormat::ProjectionMatrices);
  const CameraSet got = readCameras(path, 640, 480);
  ASSERT_EQ(got.size(), 3u);
  for (size_t i = 0; i < 3; ++i) expectSameCamera(truth[i], got[i], 1e-9);
}

TEST(CameraIo, ProjectionMatrixErrors) {
  const std::string dir = test::tempDir("camio_perr");
  writeFile(dir + "/five.txt", "# c\n1 2 3 4 5\n");
  EXPECT_NE(inputErrorOf([&] {
              readProjectionMatrices(dir + "/five.txt", 64, 48);
            }).find("five.txt:2: expected 12 numbers"),
            std::string::npos);
  writeFile(dir + "/letters.txt", "1 0 0 0\n0 1 x 0\n0 0 1 1\n");
  EXPECT_NE(
      inputErrorOf([&] { readProjectionMatrices(dir + "/letters.txt", 64, 48); }).find("letters.txt:2: 'x'"),
      std::string::npos);
  writeFile(dir + "/partial.txt", "1 0 0 0 0 1 0 0 0 0 1 1\n1 0 0 0\n0 1 0 0\n");
  EXPECT_NE(inputErrorOf([&] {
              readProjectionMatrices(dir + "/partial.txt", 64, 48);
            }).find("partial.txt:2: camera 2 has only 2"),
            std::string::npos);
  writeFile(dir + "/singular.txt", "\n1 2 3 4 2 4 6 8 0 0 1 1\n");
  EXPECT_NE(inputErrorOf([&] {
              readProjectionMatrices(dir + "/singular.txt", 64, 48);
            }).find("singular.txt:2: camera 1: projection matrix is singular"),
            std::string::npos);
  writeFile(dir + "/empty.txt", "# nothing\n");
  EXPECT_THROW(readProjectionMatrices(dir + "/empty.txt", 64, 48), InputError);
  EXPECT_THROW(readProjectionMatrices(dir + "/five.txt", 0, 48), InputError) << "needs a size";
}

TEST(CameraIo, MiddleburyWriteReadRoundTrip) {
  std::mt19937 rng(3);
  CameraSet cams = {makeCamera(rng, "a0001"), makeCamera(rng, "a0002")};
  const std::string path = test::tempDir("camio_par") + "/a_par.txt";
  writeMiddleburyPar(path, cams);
  EXPECT_EQ(readTextFile(path).substr(0, 8), "2\na0001.");
  EXPECT_EQ(detectCameraFileFormat(path), CameraFileFormat::MiddleburyPar);
  const CameraSet back = readCameras(path, 640, 480);
  ASSERT_EQ(back.size(), 2u);
  // 17 significant digits in text.
  for (size_t i = 0; i < 2; ++i) expectSameCamera(cams[i], back[i], 1e-15);

  cams[0].setDistortion({0.1, 0, 0, 0, 0});
  EXPECT_NE(inputErrorOf([&] { writeMiddleburyPar(path, cams); }).find("distortion"), std::string::npos);
}

TEST(CameraIo, MiddleburyErrors) {
  const std::string dir = test::tempDir("camio_parerr");
  const std::string good = "x.png 100 0 50 0 100 40 0 0 1 1 0 0 0 1 0 0 0 1 0 0 1\n";
  writeFile(dir + "/count_par.txt", "3\n" + good + good);
  EXPECT_NE(inputErrorOf([&] {
              readMiddleburyPar(dir + "/count_par.txt", 100, 80);
            }).find("count_par.txt:1: the count line says 3 cameras but 2"),
            std::string::npos);
  writeFile(dir + "/short_par.txt", "2\n" + good + "y.png 100 0 50 0 100 40 0 0 1 1 0 0\n");
  EXPECT_NE(inputErrorOf([&] {
              readMiddleburyPar(dir + "/short_par.txt", 100, 80);
            }).find("short_par.txt:3: expected 22 fields"),
            std::string::npos);
  writeFile(dir + "/letters_par.txt", "1\nx.png 100 0 50 0 100 40 0 0 1 1 0 0 0 1 0 0 0 1 0 zero 1\n");
  EXPECT_NE(inputErrorOf([&] {
              readMiddleburyPar(dir + "/letters_par.txt", 100, 80);
            }).find("letters_par.txt:2: 'zero' (field 21) is not a finite number"),
            std::string::npos);
  writeFile(dir + "/nocount_par.txt", good);
  EXPECT_NE(inputErrorOf([&] {
              readMiddleburyPar(dir + "/nocount_par.txt", 100, 80);
            }).find("nocount_par.txt:1: the first line must be the camera count"),
            std::string::npos);
  writeFile(dir + "/rot_par.txt", "1\nx.png 100 0 50 0 100 40 0 0 1 1 0 0 0 1 0 0 0 -1 0 0 1\n");
  EXPECT_NE(inputErrorOf([&] {
              readMiddleburyPar(dir + "/rot_par.txt", 100, 80);
            }).find("rot_par.txt:2: R is not a rotation"),
            std::string::npos);
}

// The published Middlebury calibration: 16 cameras on one ring (constant latitude on the
// Stanford gantry) around the dino, whose bounding box centre every camera sees.
TEST(CameraIo, MiddleburyDinoRing) {
  VDBSCAN_REQUIRE_DATA(par, "middlebury/dinoSparseRing/dinoSR_par.txt");
  const CameraSet cams = readCameras(par, 640, 480);
  ASSERT_EQ(cams.size(), 16u);
  EXPECT_EQ(cams[0].name(), "dinoSR0001");
  EXPECT_EQ(cams[15].name(), "dinoSR0016");
  EXPECT_DOUBLE_EQ(cams[0].fx(), 3310.4);
  EXPECT_DOUBLE_EQ(cams[0].cy(), 200.55);

  Eigen::MatrixXd C(16, 3);
  for (int i = 0; i < 16; ++i) C.row(i) = cams[static_cast<size_t>(i)].center().transpose();
  const Eigen::RowVector3d mean = C.colwise().mean();
  const Eigen::MatrixXd D = C.rowwise() - mean;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(D, Eigen::ComputeThinV);
  const Eigen::Vector3d e1 = svd.matrixV().col(0), e2 = svd.matrixV().col(1), normal = svd.matrixV().col(2);
  // Algebraic (Kasa) circle fit in the plane: x^2 + y^2 = a x + b y + c.
  Eigen::MatrixXd A(16, 3);
  Eigen::VectorXd b(16);
  for (int i = 0; i < 16; ++i) {
    const double x = D.row(i).dot(e1), y = D.row(i).dot(e2);
    A.row(i) << x, y, 1.0;
    b(i) = x * x + y * y;
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(b);
  const double cx = s(0) / 2, cy = s(1) / 2, radius = std::sqrt(s(2) + cx * cx + cy * cy);
  double plane_residual = 0, circle_residual = 0;
  for (int i = 0; i < 16; ++i) {
    plane_residual = std::max(plane_residual, std::abs(D.row(i).dot(normal)));
    const double x = D.row(i).dot(e1), y = D.row(i).dot(e2);
    circle_residual = std::max(circle_residual, std::abs(std::hypot(x - cx, y - cy) - radius));
  }
  // Measured: radius 0.632 m, residuals ~1e-13 m (the ring is exact to the printed digits).
  // Tolerance 1e-6 of the radius: far below what a mis-read field or a transposed R would give.
  EXPECT_NEAR(radius, 0.632, 0.001);
  EXPECT_LT(plane_residual, 1e-6 * radius);
  EXPECT_LT(circle_residual, 1e-6 * radius);

  const Eigen::Vector3d box_centre(-0.0255, 0.0247, -0.0212);
  for (const Camera& cam : cams) {
    Eigen::Vector2d pixel;
    ASSERT_TRUE(cam.project(box_centre, &pixel)) << cam.name();
    EXPECT_TRUE(cam.inImage(pixel)) << cam.name() << " " << pixel.transpose();
    // The camera looks at the object: the box centre is within 10 degrees of the optical axis.
    const Eigen::Vector3d to = (box_centre - cam.center()).normalized();
    EXPECT_GT(to.dot(cam.viewDirection()), std::cos(10.0 * M_PI / 180.0)) << cam.name();
  }
}

TEST(CameraIo, DetectsParByContent) {
  const std::string dir = test::tempDir("camio_detect");
  writeFile(dir + "/renamed.txt", "1\nx.png 100 0 50 0 100 40 0 0 1 1 0 0 0 1 0 0 0 1 0 0 1\n");
  EXPECT_EQ(detectCameraFileFormat(dir + "/renamed.txt"), CameraFileFormat::MiddleburyPar);
  writeFile(dir + "/cams", "  {\"version\": 1, \"cameras\": []}");
  EXPECT_EQ(detectCameraFileFormat(dir + "/cams"), CameraFileFormat::Json);
  EXPECT_THROW(detectCameraFileFormat(dir + "/absent.txt"), IoError);
}

TEST(CameraIo, ViewsFileRoundTripAndErrors) {
  const std::string dir = test::tempDir("views");
  std::vector<View> views = mirrorRigViews(640, 480);
  for (View& v : views) v.image = "rig";
  writeViews(dir + "/cameras.json", views, "mm");
  std::string units;
  const std::vector<View> back = readViews(dir + "/cameras.json", &units);
  EXPECT_EQ(units, "mm");
  ASSERT_EQ(back.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(back[i].region, views[i].region);
    EXPECT_EQ(back[i].image, "rig");
    EXPECT_LT((back[i].camera.K() - views[i].camera.K()).norm(), 1e-12);
  }
  std::string text = readTextFile(dir + "/cameras.json");
  text.replace(text.find("\"width\": 320"), 12, "\"width\": 999");
  writeTextAtomically(dir + "/bad.json", text);
  const std::string msg = test::inputErrorOf([&] { readViews(dir + "/bad.json"); });
  EXPECT_NE(msg.find("bad.json"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not inside"), std::string::npos) << msg;
}

TEST(CameraIo, JsonIntegersAreNotNarrowed) {
  std::mt19937 rng(3);
  const std::string dir = test::tempDir("camio_narrow");
  nlohmann::json doc = camerasToJson({makeCamera(rng, "v")});
  auto read = [&](const nlohmann::json& d) {
    writeFile(dir + "/cameras.json", d.dump());
    return readCamerasJson(dir + "/cameras.json");
  };
  ASSERT_EQ(read(doc).front().width(), 640);
  // 2^32 + 640 was narrowed to 640 and accepted.
  nlohmann::json wide = doc;
  wide["cameras"][0]["width"] = 4294967936ull;
  EXPECT_NE(inputErrorOf([&] { read(wide); }).find("'width' is 4294967936, expected 1 .. 1048576 pixels"),
            std::string::npos);
  // No upper bound on the size before: a 10^7-pixel-wide camera is not a camera.
  nlohmann::json huge = doc;
  huge["cameras"][0]["height"] = 10000000;
  EXPECT_NE(inputErrorOf([&] { read(huge); }).find("'height' is 10000000"), std::string::npos);
  nlohmann::json negative = doc;
  negative["cameras"][0]["width"] = -640;
  EXPECT_NE(inputErrorOf([&] { read(negative); }).find("'width' is -640"), std::string::npos);
  nlohmann::json version = doc;
  version["version"] = 4294967297ull;  // 2^32 + 1: narrowed to 1 before
  EXPECT_NE(inputErrorOf([&] { read(version); }).find("unsupported cameras.json version 4294967297"),
            std::string::npos);
}

TEST(CameraIo, ViewRegionCheckDoesNotOverflow) {
  std::mt19937 rng(4);
  const std::string dir = test::tempDir("camio_region");
  nlohmann::json doc = camerasToJson({makeCamera(rng, "v")});
  auto read = [&](int x, long long width) {
    doc["cameras"][0]["region"] = {{"x", x}, {"y", 0}, {"width", width}, {"height", 10}};
    writeFile(dir + "/cameras.json", doc.dump());
    return readViews(dir + "/cameras.json");
  };
  EXPECT_EQ(read(600, 40).front().region, cv::Rect(600, 0, 40, 10));
  EXPECT_NE(inputErrorOf([&] { read(600, 41); }).find("is not inside the 640x480 image"), std::string::npos);
  // x + width wrapped to a negative int (signed overflow) and passed the check.
  EXPECT_NE(inputErrorOf([&] { read(2147483647, 10); }).find("'region.x' is 2147483647, out of range"),
            std::string::npos);
  EXPECT_NE(inputErrorOf([&] { read(10, 4294967296ll); }).find("'region.width'"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
