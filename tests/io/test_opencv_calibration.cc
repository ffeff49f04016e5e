// OpenCV calibration files (io/opencv_calibration.h): what is written is what OpenCV's field
// names say and reads back exactly; intrinsics from every camera file kind; image-pair lists.
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/core/persistence.hpp>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/opencv_calibration.h"

namespace vdbscan {
namespace {

Camera lens() {
  Eigen::Matrix3d K;
  K << 812.25, 0, 319.75, 0, 810.5, 241.125, 0, 0, 1;
  Distortion d;
  d.k1 = -0.21;
  d.k2 = 0.125;
  d.p1 = 1e-3;
  d.p2 = -5e-4;
  d.k3 = 0.0625;
  return Camera(K, Eigen::Isometry3d::Identity(), 640, 480, d);
}

// K, image size and the five distortion coefficients, to compare bit for bit.
std::vector<double> intrinsics(const Camera& c) {
  const Distortion& d = c.distortion();
  std::vector<double> v(c.K().data(), c.K().data() + 9);
  v.insert(v.end(), {double(c.width()), double(c.height()), d.k1, d.k2, d.p1, d.p2, d.k3});
  return v;
}

TEST(OpenCvCalibration, FormatsByName) {
  EXPECT_EQ(calibrationFileFormat("a/b/Cameras.JSON"), CalibrationFileFormat::CamerasJson);
  EXPECT_EQ(calibrationFileFormat("dino_par.txt"), CalibrationFileFormat::MiddleburyPar);
  EXPECT_EQ(calibrationFileFormat("cam.yml"), CalibrationFileFormat::OpenCvYaml);
  EXPECT_EQ(calibrationFileFormat("cam.yaml"), CalibrationFileFormat::OpenCvYaml);
  EXPECT_EQ(calibrationFileFormat("cam.Xml"), CalibrationFileFormat::OpenCvXml);
  EXPECT_EQ(calibrationFileFormat("cam.txt"), CalibrationFileFormat::Unknown);
}

TEST(OpenCvCalibration, WrittenIntrinsicsReadBackExactly) {
  const std::string dir = test::tempDir("opencv_calib");
  OpenCvCalibration c;
  c.camera = lens();
  c.board_width = 9;
  c.board_height = 6;
  c.square_size = 25;
  c.intrinsics_sigma = {0.5, 0.5, 0.25, 0.25, 1e-3, 2e-3, 1e-5, 1e-5, 3e-3};
  c.avg_reprojection_error = 0.41;
  c.extrinsics.push_back((Eigen::Matrix<double, 6, 1>() << 0.1, -0.2, 0.3, 10, 20, 500).finished());
  c.camera_names = {"left01"};
  for (const std::string name : {"/cam.yml", "/cam.xml"}) {
    writeOpenCvCalibration(dir + name, c);
    EXPECT_EQ(intrinsics(readIntrinsics(dir + name)), intrinsics(c.camera)) << name;
    cv::FileStorage fs(dir + name, cv::FileStorage::READ);
    cv::Mat ext, sigma;
    fs["extrinsic_parameters"] >> ext;
    fs["intrinsics_std_deviations"] >> sigma;
    ASSERT_EQ(ext.rows, 1);
    ASSERT_EQ(ext.cols, 6);
    EXPECT_EQ(ext.at<double>(0, 5), 500.0);
    EXPECT_EQ(sigma.at<double>(8), 3e-3);
    EXPECT_EQ(static_cast<double>(fs["square_size"]), 25.0);
  }
  EXPECT_THROW(writeOpenCvCalibration(dir + "/cam.json", c), InputError);
}

TEST(OpenCvCalibration, StereoFieldsOfOpenCvsSample) {
  const std::string dir = test::tempDir("opencv_stereo");
  OpenCvStereoCalibration c;
  c.left = c.right = lens();
  c.right_from_left.translation() = Eigen::Vector3d(-120, 2, 5);
  c.pairs = 12;
  c.rms = 0.09;
  writeOpenCvStereoCalibration(dir + "/rig.yml", c);
  cv::FileStorage fs(dir + "/rig.yml", cv::FileStorage::READ);
  for (const char* key : {"M1", "D1", "M2", "D2", "R", "T", "E", "F", "rms", "pairs", "M1_D1_std_deviations",
                          "M2_D2_std_deviations", "rvec_T_std_deviations"})
    EXPECT_FALSE(fs[key].empty()) << key;
  cv::Mat T;
  fs["T"] >> T;
  EXPECT_EQ(T.at<double>(0), -120.0);
  EXPECT_EQ(static_cast<int>(fs["pairs"]), 12);
}

TEST(OpenCvCalibration, IntrinsicsFromEveryCameraFile) {
  const std::string dir = test::tempDir("intrinsics");
  Camera posed = lens();
  posed.setCamFromWorld(Eigen::Isometry3d(Eigen::Translation3d(1, 2, 3)));
  writeCamerasJson(dir + "/cameras.json", {posed});
  const Camera from_json = readIntrinsics(dir + "/cameras.json");
  EXPECT_EQ(intrinsics(from_json), intrinsics(lens()));
  EXPECT_TRUE(from_json.camFromWorld().isApprox(Eigen::Isometry3d::Identity()));
  std::ofstream(dir + "/k.txt") << "K = [ 812.25 0 319.75 ; 0 810.5 241.125 ; 0 0 1 ];\n";
  const std::string no_size = test::inputErrorOf([&] { readIntrinsics(dir + "/k.txt"); });
  EXPECT_NE(no_size.find("k.txt"), std::string::npos) << no_size;
  const Camera from_txt = readIntrinsics(dir + "/k.txt", cv::Size(640, 480));
  EXPECT_EQ(from_txt.K(), lens().K());
  EXPECT_EQ(from_txt.width(), 640);
  EXPECT_EQ(readIntrinsics(dir + "/k.txt", cv::Size(640, 480), true).cx(), 318.75);
  std::ofstream(dir + "/k.ini") << "fx=1\n";
  EXPECT_NE(test::inputErrorOf([&] { readIntrinsics(dir + "/k.ini"); }).find("k.ini"), std::string::npos);
  EXPECT_THROW(readIntrinsics(dir + "/absent.yml"), IoError);
  std::ofstream(dir + "/empty.yml") << "%YAML:1.0\n---\nimage_width: 640\n";
  EXPECT_NE(test::inputErrorOf([&] { readIntrinsics(dir + "/empty.yml"); }).find("camera_matrix"),
            std::string::npos);
}

TEST(OpenCvCalibration, ImageListErrors) {
  const std::string dir = test::tempDir("stereo_list");
  EXPECT_THROW(readStereoImageList(dir + "/missing.xml"), IoError);
  {
    std::ofstream f(dir + "/pairs.txt");
    f << "a.png b.png\n";
  }
  EXPECT_NE(test::inputErrorOf([&] { readStereoImageList(dir + "/pairs.txt"); }).find("pairs.txt"),
            std::string::npos);
  {
    std::ofstream f(dir + "/none.yml");
    f << "%YAML:1.0\n---\nimages: [ a.png ]\n";
  }
  EXPECT_NE(test::inputErrorOf([&] { readStereoImageList(dir + "/none.yml"); }).find("imagelist"),
            std::string::npos);
  {
    std::ofstream f(dir + "/ok.yml");
    f << "%YAML:1.0\n---\nimagelist: [ l1.png, r1.png, /abs/l2.png, r2.png ]\n";
  }
  const auto pairs = readStereoImageList(dir + "/ok.yml");
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0].first, dir + "/l1.png");
  EXPECT_EQ(pairs[1].first, "/abs/l2.png");
  EXPECT_EQ(pairs[1].second, dir + "/r2.png");
}

// OpenCV 4.6's FileStorage parsers allocate what a matrix's rows and cols say (48 GB for a
// mangled size) and crash on sizes that are not numbers or on NUL bytes (libFuzzer found 14
// such inputs, now in tests/fuzz/regressions/opencv_*): the text is checked first.
TEST(OpenCvCalibration, MalformedMatrixSizesAndNulBytesAreRefusedBeforeOpenCvParses) {
  const std::string dir = test::tempDir("opencv_hostile");
  const std::string head =
      "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n";
  const std::string tail = "   dt: d\n   data: [ 800., 0., 320., 0., 800., 240., 0., 0., 1. ]\n";
  std::ofstream(dir + "/a.yml") << head << "   rows: M)%Y03\n   cols: 3\n" << tail;
  std::ofstream(dir + "/b.yml") << head << "   rows: 3\n   cols: 99999\n" << tail;
  std::ofstream(dir + "/c.yml") << head << "   rows: 3\n   cols: 3\n" << tail;
  std::ofstream(dir + "/d.xml", std::ios::binary)
      << "<?xml version=" + std::string(2, '\0') + "\"1.0\"?>\n<opencv_storage>\n</opencv_storage>\n";
  EXPECT_NE(test::inputErrorOf([&] { readIntrinsics(dir + "/a.yml"); }).find("rows 'M)%Y03' is not a size"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { readIntrinsics(dir + "/b.yml"); }).find("cols 99999 is above 10000"),
            std::string::npos);
  EXPECT_EQ(readIntrinsics(dir + "/c.yml").fx(), 800.0);  // the same file, well formed
  EXPECT_NE(test::inputErrorOf([&] { readIntrinsics(dir + "/d.xml"); }).find("NUL bytes"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
