// Range-scan files: 16-bit PNG and PFM depth, the 3DMatch layout (written by the simulator's
// writer and read back) and the TUM RGB-D layout with nearest-timestamp association.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/range_io.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

namespace fs = std::filesystem;

std::vector<DepthImage> smallScans(int views) {
  RangeScanOptions o;
  o.ring.views = views;
  o.ring.width = 64;
  o.ring.height = 48;
  o.ring.focal_px = 60;
  return simulateDepthScans(makeScene("box"), o);
}

TEST(RangeIo, ThreeDMatchRoundTripKeepsDepthToTheMillimetreAndPosesExactly) {
  const std::vector<DepthImage> scans = smallScans(3);
  const std::string dir = test::tempDir("range3dm");
  const auto files = write3DMatchScene(dir, scans);
  EXPECT_EQ(files.size(), 1u + 2u * 3u);
  EXPECT_TRUE(fs::exists(dir + "/seq-01/frame-000002.depth.png"));
  const RangeSequence seq = readRangeScans(dir);
  EXPECT_EQ(seq.layout, "3dmatch");
  ASSERT_EQ(seq.scans.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const DepthImage& a = scans[k];
    const DepthImage& b = seq.scans[k];
    ASSERT_EQ(b.width(), a.width());
    EXPECT_TRUE(b.camera.K().isApprox(a.camera.K(), 1e-15));
    EXPECT_LT((b.camera.camFromWorld().matrix() - a.camera.camFromWorld().matrix()).cwiseAbs().maxCoeff(),
              1e-12);
    for (std::size_t p = 0; p < a.depth.size(); ++p) {
      EXPECT_NEAR(b.depth[p], a.depth[p], 0.5e-3 + 1e-7) << "pixel " << p;  // millimetre steps
      EXPECT_EQ(b.depth[p] > 0, a.depth[p] >= 0.5e-3);
    }
  }
}

TEST(RangeIo, PfmRoundTripIsExactAndInfinityIsNoReturn) {
  const std::string dir = test::tempDir("rangepfm");
  std::vector<float> d = {0.5f, 1.25f, 0.0f, 3.0f, 2.0f, 7.5f};
  writePfmDepth(dir + "/a.pfm", d, 3, 2);
  int w, h;
  EXPECT_EQ(readPfmDepth(dir + "/a.pfm", &w, &h), d);
  EXPECT_EQ(w, 3);
  EXPECT_EQ(h, 2);
  d[1] = std::numeric_limits<float>::infinity();
  writePfmDepth(dir + "/b.pfm", d, 3, 2);
  EXPECT_EQ(readPfmDepth(dir + "/b.pfm", &w, &h)[1], 0.0f);
}

/// A two-frame TUM sequence of one flat wall 2 m in front of the camera.
std::string writeTum(const std::string& dir, double second_frame_time) {
  fs::create_directories(dir + "/depth");
  cv::Mat m(480, 640, CV_16UC1, cv::Scalar(10000));  // 2 m at 1/5000
  writeImage(dir + "/depth/1305031102.100000.png", m);
  writeImage(dir + "/depth/" + std::to_string(second_frame_time) + ".png", m);
  writeTextAtomically(dir + "/groundtruth.txt",
                      "# timestamp tx ty tz qx qy qz qw\n"
                      "1305031102.0900 0 0 0 0 0 0 1\n"
                      "1305031102.1050 1 2 3 0 0 0.70710678 0.70710678\n"
                      "1305031102.5000 5 5 5 0 0 0 1\n");
  return dir;
}

TEST(RangeIo, ExrRoundTripIsExactInfinityIsNoReturnAndExrFramesReadIn3DMatch) {
  const std::string dir = test::tempDir("rangeexr");
  std::vector<float> d = {0.5f, 1.2345678f, 0.0f, 3.0f, 2.0f, 7.5e-3f};
  writeExrDepth(dir + "/a.exr", d, 3, 2);
  int w = 0, h = 0;
  EXPECT_EQ(readExrDepth(dir + "/a.exr", &w, &h), d);  // 32-bit float: bit for bit
  EXPECT_EQ(w, 3);
  EXPECT_EQ(h, 2);
  d[1] = std::numeric_limits<float>::infinity();
  writeExrDepth(dir + "/b.exr", d, 3, 2);
  EXPECT_EQ(readExrDepth(dir + "/b.exr", &w, &h)[1], 0.0f);
  // A 3-channel EXR and a file that is not an EXR are refused by name.
  setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  std::vector<uchar> bytes;
  ASSERT_TRUE(cv::imencode(".exr", cv::Mat(2, 2, CV_32FC3, cv::Scalar(1, 2, 3)), bytes));
  writeTextAtomically(dir + "/c.exr", std::string(bytes.begin(), bytes.end()));
  EXPECT_NE(test::inputErrorOf([&] {
              readExrDepth(dir + "/c.exr", &w, &h);
            }).find("c.exr: expected a single-channel float OpenEXR"),
            std::string::npos);
  writeTextAtomically(dir + "/e.exr", "not an exr");
  EXPECT_NE(test::inputErrorOf([&] { readExrDepth(dir + "/e.exr", &w, &h); }).find("e.exr"),
            std::string::npos);
  // A 3DMatch frame stored as .depth.exr reads exactly.
  const std::vector<DepthImage> scans = smallScans(1);
  write3DMatchScene(dir + "/scene", scans);
  fs::remove(dir + "/scene/seq-01/frame-000000.depth.png");
  writeExrDepth(dir + "/scene/seq-01/frame-000000.depth.exr", scans[0].depth, scans[0].width(),
                scans[0].height());
  const RangeSequence seq = readRangeScans(dir + "/scene");
  ASSERT_EQ(seq.scans.size(), 1u);
  EXPECT_EQ(seq.scans[0].depth, scans[0].depth);
}

TEST(RangeIo, TumPairsEachFrameWithTheNearestPoseAndSkipsFramesWithoutOne) {
  const std::string dir = writeTum(test::tempDir("rangetum"), 1305031102.3);
  const RangeSequence seq = readRangeScans(dir);
  EXPECT_EQ(seq.layout, "tum");
  ASSERT_EQ(seq.scans.size(), 1u);  // the second frame is 0.2 s from every pose
  EXPECT_EQ(seq.skipped_without_pose, 1);
  const DepthImage& s = seq.scans[0];
  EXPECT_FLOAT_EQ(s.at(10, 10), 2.0f);
  // 1305031102.1050 is nearer than .0900: translation (1, 2, 3), 90 degrees about z.
  EXPECT_LT((s.camera.center() - Eigen::Vector3d(1, 2, 3)).norm(), 1e-9);
  EXPECT_NEAR(s.camera.fx(), 525.0, 0);
  RangeReadOptions o;
  o.max_time_difference = 0.3;
  EXPECT_EQ(readRangeScans(dir, o).scans.size(), 2u);
}

TEST(RangeIo, MalformedScansNameTheFile) {
  const std::string dir = test::tempDir("rangebad");
  write3DMatchScene(dir, smallScans(2));
  const std::string pose = dir + "/seq-01/frame-000001.pose.txt";
  // A pose that is not a rotation.
  writeTextAtomically(pose, "2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_NE(test::inputErrorOf([&] {
              readRangeScans(dir);
            }).find("frame-000001.pose.txt: the pose's 3x3 block is not a rotation"),
            std::string::npos);
  // A missing pose.
  fs::remove(pose);
  EXPECT_NE(test::inputErrorOf([&] { readRangeScans(dir); }).find("frame-000001.pose.txt: missing pose file"),
            std::string::npos);
  write3DMatchScene(dir, smallScans(2));
  // A frame of another size.
  writeImage(dir + "/seq-01/frame-000001.depth.png", cv::Mat(10, 10, CV_16UC1, cv::Scalar(0)));
  EXPECT_NE(test::inputErrorOf([&] { readRangeScans(dir); }).find("frame-000001.depth.png: 10x10 pixels"),
            std::string::npos);
  // An 8-bit image.
  writeImage(dir + "/seq-01/frame-000001.depth.png", cv::Mat(48, 64, CV_8UC1, cv::Scalar(0)));
  EXPECT_NE(
      test::inputErrorOf([&] { readRangeScans(dir); }).find("expected a 16-bit single-channel depth PNG"),
      std::string::npos);
  // NaN and negative readings in a PFM frame.
  fs::remove(dir + "/seq-01/frame-000001.depth.png");
  std::vector<float> d(64 * 48, 1.0f);
  d[70] = -2.0f;
  writePfmDepth(dir + "/seq-01/frame-000001.depth.pfm", d, 64, 48);
  EXPECT_NE(test::inputErrorOf([&] {
              readRangeScans(dir);
            }).find("frame-000001.depth.pfm: pixel (6, 1) has depth -2"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              readRangeScans(test::tempDir("rangeempty"));
            }).find("not a range-scan folder"),
            std::string::npos);
}

/// Every reading of the virtual image is the nearest point in its pixel: each point projects
/// into the image, no point of a pixel is nearer than its reading (1e-6 relative, float), and
/// every pixel with points holds one of them.
TEST(RangeIo, PointCloudBecomesTheNearestReturnPerPixelOfAVirtualCameraAtTheOrigin) {
  const std::vector<DepthImage> scans = smallScans(2);
  const DepthImage& src = scans[1];
  const std::vector<Eigen::Vector3d> cam_points = cloudFromDepthImage(src);
  ASSERT_EQ(cam_points.size(), src.returns());
  const DepthImage img = depthImageFromCloud(cam_points, src.camera.worldFromCam(), "cloud.ply");
  EXPECT_EQ(img.name, "cloud.ply");
  // The virtual camera sits at the sensor origin and the pixel follows the points' spacing:
  // 1.25 times the source's 1/60 in the tangent plane, within 30 %.
  EXPECT_LT((img.camera.worldFromCam().translation() - src.camera.worldFromCam().translation()).norm(),
            1e-12);
  EXPECT_NEAR(1.0 / img.camera.fx(), 1.25 / 60, 0.3 * 1.25 / 60);
  std::vector<float> nearest(img.depth.size(), 0.0f);
  for (const Eigen::Vector3d& pc : cam_points) {
    const Eigen::Vector3d w = src.camera.worldFromCam() * pc;
    Eigen::Vector2d px;
    ASSERT_TRUE(img.camera.project(w, &px));
    const int i = static_cast<int>(std::floor(px.x() + 0.5)), j = static_cast<int>(std::floor(px.y() + 0.5));
    ASSERT_TRUE(i >= 0 && i < img.width() && j >= 0 && j < img.height())
        << px.transpose() << " in " << img.width() << "x" << img.height();
    const float z = static_cast<float>((img.camera.camFromWorld() * w).z());
    float& n = nearest[static_cast<std::size_t>(j) * img.width() + i];
    if (n == 0 || z < n) n = z;
  }
  for (std::size_t k = 0; k < nearest.size(); ++k)
    EXPECT_NEAR(img.depth[k], nearest[k], 1e-6 * nearest[k] + 1e-9);
  // Most points keep a pixel of their own (the rest share one with a nearer point).
  EXPECT_GT(img.returns(), cam_points.size() / 2);

  EXPECT_NE(test::inputErrorOf([&] {
              depthImageFromCloud({}, Eigen::Isometry3d::Identity(), "e.ply");
            }).find("e.ply: the point cloud is empty"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              depthImageFromCloud({Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, NAN)},
                                  Eigen::Isometry3d::Identity(), "n.ply");
            }).find("n.ply: point 1 is not finite"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              depthImageFromCloud({Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-1, 0.1, 0)},
                                  Eigen::Isometry3d::Identity(), "w.ply");
            }).find("more than 70 degrees"),
            std::string::npos);
}

TEST(RangeIo, StripeAndLineScanFoldersRoundTrip) {
  for (RangeModel model : {RangeModel::Stripe, RangeModel::Line}) {
    RangeScanOptions o;
    o.ring.views = 2;
    o.ring.width = 40;
    o.ring.height = 30;
    o.ring.focal_px = 40;
    o.sensor = model;
    o.line_profiles = 50;
    const std::vector<DepthImage> scans = simulateRangeScans(makeScene("box"), o);
    const std::string dir = test::tempDir(model == RangeModel::Stripe ? "rangestripe" : "rangeline");
    EXPECT_EQ(writeFanScene(dir, scans).size(), 5u);
    const RangeSequence seq = readRangeScans(dir);
    EXPECT_EQ(seq.layout, model == RangeModel::Stripe ? "stripe" : "line");
    ASSERT_EQ(seq.scans.size(), 2u);
    for (std::size_t k = 0; k < 2; ++k) {
      const DepthImage &a = scans[k], &b = seq.scans[k];
      EXPECT_EQ(b.model, model);
      EXPECT_EQ(b.depth, a.depth);  // float PFM: exact
      EXPECT_GT(b.returns(), 100u);
      EXPECT_NEAR(b.fan.angle0, a.fan.angle0, 1e-12);
      EXPECT_NEAR(b.fan.angle_step, a.fan.angle_step, 1e-12);
      EXPECT_EQ(b.fan.pitch, a.fan.pitch);
      // Every reading lands on the same world point (poses to 17 digits).
      for (int j = 0; j < a.height(); j += 7)
        for (int i = 0; i < a.width(); i += 5)
          EXPECT_LT((b.point(i, j, 0.3) - a.point(i, j, 0.3)).norm(), 1e-12);
    }
  }
  DepthImage pinhole = smallScans(1).front();
  EXPECT_NE(
      test::inputErrorOf([&] { writeFanScene(test::tempDir("rangefanbad"), {pinhole}); }).find("3DMatch"),
      std::string::npos);
}

TEST(RangeIo, WorldFrameCloudsReadAsTheSameScansAsSensorFrameOnes) {
  const std::vector<DepthImage> scans = smallScans(2);
  const std::string sensor = test::tempDir("rangeply_sensor"), world = test::tempDir("rangeply_world");
  writePlyCloudScene(sensor, scans);
  writePlyCloudScene(world, scans);
  // The same clouds with their points moved into the world frame.
  for (int k = 0; k < 2; ++k) {
    const std::string cloud = world + "/cloud-00000" + std::to_string(k) + ".ply";
    Mesh m = readMesh(cloud);
    for (Eigen::Vector3d& v : m.vertices) v = scans[static_cast<std::size_t>(k)].camera.worldFromCam() * v;
    writeMesh(cloud, m);
  }
  RangeReadOptions o;
  o.cloud_frame = CloudFrame::World;
  const RangeSequence a = readRangeScans(sensor), b = readRangeScans(world, o);
  ASSERT_EQ(b.scans.size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    ASSERT_EQ(a.scans[k].depth.size(), b.scans[k].depth.size());
    EXPECT_EQ(a.scans[k].width(), b.scans[k].width());
    // Float coordinates moved and back: each reading within 1e-5 relative.
    std::size_t differ = 0;
    for (std::size_t i = 0; i < a.scans[k].depth.size(); ++i)
      differ += std::abs(a.scans[k].depth[i] - b.scans[k].depth[i]) > 1e-5f * a.scans[k].depth[i] + 1e-7f;
    EXPECT_LE(differ, a.scans[k].depth.size() / 1000) << "scan " << k;
    EXPECT_GT(b.scans[k].returns(), a.scans[k].returns() * 99 / 100);
  }
}

TEST(RangeIo, PlyCloudFolderRoundTripAndMalformedCloudsNameTheFile) {
  const std::vector<DepthImage> scans = smallScans(3);
  const std::string dir = test::tempDir("rangeply");
  EXPECT_EQ(writePlyCloudScene(dir, scans).size(), 6u);
  RangeSequence seq = readRangeScans(dir);
  EXPECT_EQ(seq.layout, "ply");
  ASSERT_EQ(seq.scans.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(seq.scans[k].name, (fs::path(dir) / ("cloud-00000" + std::to_string(k) + ".ply")).string());
    // Same sensor origin; float coordinates keep the returns to 1e-6 relative.
    EXPECT_LT(
        (seq.scans[k].camera.worldFromCam().translation() - scans[k].camera.worldFromCam().translation())
            .norm(),
        1e-12);
    EXPECT_GT(seq.scans[k].returns(), scans[k].returns() / 2);
  }
  const std::string cloud = dir + "/cloud-000001.ply";
  auto errorOf = [&] { return test::inputErrorOf([&] { readRangeScans(dir); }); };
  // A missing pose.
  fs::rename(dir + "/cloud-000001.pose.txt", dir + "/keep.txt");
  EXPECT_NE(errorOf().find("cloud-000001.pose.txt: missing pose file"), std::string::npos) << errorOf();
  fs::rename(dir + "/keep.txt", dir + "/cloud-000001.pose.txt");
  const std::string header = "ply\nformat ascii 1.0\nelement vertex 2\n";
  // NaN coordinates, an empty cloud, a list where z should be a scalar, no z at all.
  writeTextAtomically(cloud, header +
                                 "property float x\nproperty float y\nproperty float z\nend_header\n"
                                 "0 0 1\n0 nan 1\n");
  EXPECT_NE(errorOf().find("cloud-000001.ply"), std::string::npos) << errorOf();
  writeTextAtomically(cloud,
                      "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                      "property float z\nend_header\n");
  EXPECT_NE(errorOf().find("cloud-000001.ply: the point cloud is empty"), std::string::npos) << errorOf();
  writeTextAtomically(cloud, header +
                                 "property float x\nproperty float y\nproperty list uchar float z\n"
                                 "end_header\n0 0 1 1\n0 0 1 2\n");
  EXPECT_NE(errorOf().find("cloud-000001.ply"), std::string::npos) << errorOf();
  EXPECT_NE(errorOf().find("x, y and z"), std::string::npos) << errorOf();
  writeTextAtomically(cloud, header + "property float x\nproperty float y\nend_header\n0 0\n0 1\n");
  EXPECT_NE(errorOf().find("cloud-000001.ply"), std::string::npos) << errorOf();
}

}  // namespace
}  // namespace vdbscan
