#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/synth/mark_rig.h"

namespace vdbscan {
namespace {

using test::inputErrorOf;

namespace fs = std::filesystem;

// Cameras on a ring around the origin, looking at it, for `width` x `height` images.
CameraSet ringCameras(int n, int width, int height) {
  CameraSet cams;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    const Eigen::Vector3d centre(3 * std::cos(a), 0, 3 * std::sin(a));
    Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
    K(0, 0) = K(1, 1) = 50 + i;
    K(0, 2) = (width - 1) / 2.0;
    K(1, 2) = (height - 1) / 2.0;
    cams.push_back(
        Camera::lookAt(centre, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), K, width, height));
  }
  return cams;
}

// A folder with `n` PNG images view0..view{n-1} of `width` x `height`.
std::string makeFolder(const std::string& tag, int n, int width, int height) {
  const std::string dir = test::tempDir(tag);
  for (int i = 0; i < n; ++i) {
    writeImage(dir + "/view" + std::to_string(i) + ".png",
               cv::Mat(height, width, CV_8UC3, cv::Scalar(i, 2 * i, 3 * i)));
  }
  return dir;
}

TEST(Dataset, JsonCamerasMatchedByName) {
  const std::string dir = makeFolder("ds_json", 3, 32, 24);
  CameraSet cams = ringCameras(3, 32, 24);
  for (int i = 0; i < 3; ++i) cams[static_cast<size_t>(i)].setName("view" + std::to_string(i));
  cams[2].setName("view2.png");  // a name with its extension matches too
  // Written in reverse order: the names, not the order, decide.
  writeCamerasJson(dir + "/cameras.json", CameraSet(cams.rbegin(), cams.rend()));
  fs::create_directories(dir + "/masks");
  for (int i = 0; i < 3; ++i)
    writeImage(dir + "/masks/view" + std::to_string(i) + (i == 1 ? ".pgm" : ".png"),
               cv::Mat(24, 32, CV_8UC1, cv::Scalar(255)));
  std::ofstream(dir + "/notes.txt") << "not a camera file\n";

  const Dataset ds = openDataset(dir);
  ASSERT_EQ(ds.size(), 3u);
  EXPECT_EQ(ds.camera_file, dir + "/cameras.json");
  EXPECT_EQ(ds.units, "m");
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(fs::path(ds.image_paths[i]).filename(), "view" + std::to_string(i) + ".png");
    EXPECT_EQ(ds.cameras[i].name(), "view" + std::to_string(i));
    EXPECT_EQ(ds.cameras[i].fx(), 50.0 + static_cast<double>(i)) << "matched by name";
  }
  ASSERT_TRUE(ds.hasMasks());
  EXPECT_EQ(fs::path(ds.mask_paths[1]).filename(), "view1.pgm");
  EXPECT_TRUE(ds.good_silhouette.empty());
  EXPECT_EQ(ds.goodViews(), (std::vector<int>{0, 1, 2}));
}

// The support plane: from cameras.json (as `calibrate --turntable` writes it) when there is no
// manifest.json, the manifest's when both give one, normalised; a malformed one names the file.
TEST(Dataset, SupportPlaneFromTheCameraFileOrTheManifest) {
  const std::string dir = makeFolder("ds_plane", 3, 32, 24);
  CameraSet cams = ringCameras(3, 32, 24);
  for (int i = 0; i < 3; ++i) cams[static_cast<size_t>(i)].setName("view" + std::to_string(i));
  nlohmann::json doc = camerasToJson(cams);
  writeCamerasJson(dir + "/cameras.json", cams);
  EXPECT_FALSE(openDataset(dir).support_plane);
  doc["support_plane"] = {{"normal", {0, 2, 0}}, {"offset", 1}};
  std::ofstream(dir + "/cameras.json") << doc.dump(2);
  const Dataset from_cameras = openDataset(dir);
  ASSERT_TRUE(from_cameras.support_plane);
  EXPECT_EQ(from_cameras.support_plane->normal, Eigen::Vector3d(0, 1, 0));
  EXPECT_EQ(from_cameras.support_plane->offset, 0.5);
  std::ofstream(dir + "/manifest.json") << R"({"support_plane": {"normal": [0, 0, 1], "offset": -0.25}})";
  const Dataset from_manifest = openDataset(dir);
  ASSERT_TRUE(from_manifest.support_plane);
  EXPECT_EQ(from_manifest.support_plane->normal, Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(from_manifest.support_plane->offset, -0.25);
  fs::remove(dir + "/manifest.json");
  doc["support_plane"] = {{"normal", {0, 0, 0}}, {"offset", 1}};
  std::ofstream(dir + "/cameras.json") << doc.dump(2);
  const std::string msg = inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg.find("cameras.json"), std::string::npos) << msg;
  EXPECT_NE(msg.find("support_plane"), std::string::npos) << msg;
}

TEST(Dataset, ProjectionMatricesByOrderTakeImageSize) {
  const std::string dir = makeFolder("ds_p", 4, 40, 30);
  std::ofstream out(dir + "/projections.txt");
  out.precision(17);
  out << "# P for view0..view3\n";
  const CameraSet cams = ringCameras(4, 40, 30);
  for (const Camera& c : cams) {
    const Matrix34d P = c.projectionMatrix();
    for (int k = 0; k < 12; ++k) out << P(k / 4, k % 4) << ' ';
    out << '\n';
  }
  out.close();
  std::ofstream(dir + "/README.txt") << "1 2 3\n";
  const Dataset ds = openDataset(dir);
  ASSERT_EQ(ds.size(), 4u);
  EXPECT_EQ(fs::path(ds.camera_file).filename(), "projections.txt");
  EXPECT_FALSE(ds.hasMasks());
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_NEAR(ds.cameras[i].fx(), cams[i].fx(), 1e-9);
    EXPECT_LT((ds.cameras[i].center() - cams[i].center()).norm(), 1e-9);
    EXPECT_EQ(ds.cameras[i].width(), 40);
    EXPECT_EQ(ds.cameras[i].height(), 30);
    EXPECT_EQ(ds.cameras[i].name(), "view" + std::to_string(i)) << "unnamed cameras take the image's name";
  }
}

TEST(Dataset, CountMismatchNamesBothCountsAndPlaces) {
  const std::string dir = makeFolder("ds_count", 3, 16, 12);
  writeCamerasJson(dir + "/cameras.json", ringCameras(2, 16, 12));
  const std::string msg = inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg.find("2 cameras"), std::string::npos) << msg;
  EXPECT_NE(msg.find("3 images"), std::string::npos) << msg;
  EXPECT_NE(msg.find(dir + "/cameras.json"), std::string::npos) << msg;
  EXPECT_NE(msg.find("folder " + dir), std::string::npos) << msg;
}

TEST(Dataset, SizeMismatch) {
  const std::string dir = makeFolder("ds_size", 2, 16, 12);
  writeImage(dir + "/view1.png", cv::Mat(12, 20, CV_8UC3, cv::Scalar(1)));
  writeCamerasJson(dir + "/cameras.json", ringCameras(2, 16, 12));
  const std::string msg = inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg.find("view1.png is 20x12"), std::string::npos) << msg;
  EXPECT_NE(msg.find("is 16x12"), std::string::npos) << msg;
}

TEST(Dataset, MaskProblems) {
  const std::string dir = makeFolder("ds_mask", 2, 16, 12);
  writeCamerasJson(dir + "/cameras.json", ringCameras(2, 16, 12));
  fs::create_directories(dir + "/masks");
  writeImage(dir + "/masks/view0.png", cv::Mat(12, 16, CV_8UC1, cv::Scalar(255)));
  std::string msg = inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg.find("no mask for image " + dir + "/view1.png"), std::string::npos) << msg;
  writeImage(dir + "/masks/view1.png", cv::Mat(6, 8, CV_8UC1, cv::Scalar(255)));
  msg = inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg.find("view1.png is 8x6"), std::string::npos) << msg;
  // An explicit mask folder that does not exist is an I/O problem.
  DatasetOptions options;
  options.masks_dir = dir + "/nowhere";
  EXPECT_THROW(openDataset(dir, options), IoError);
}

TEST(Dataset, OverridesAndMissingPieces) {
  const std::string empty = test::tempDir("ds_empty");
  EXPECT_NE(inputErrorOf([&] { openDataset(empty); }).find("no images"), std::string::npos);
  EXPECT_THROW(openDataset(empty + "/absent"), IoError);

  const std::string dir = makeFolder("ds_over", 2, 16, 12);
  EXPECT_NE(inputErrorOf([&] { openDataset(dir); }).find("no camera file"), std::string::npos);
  const std::string elsewhere = test::tempDir("ds_over_cams");
  writeMiddleburyPar(elsewhere + "/x_par.txt", [] {
    CameraSet c = ringCameras(2, 16, 12);
    c[0].setName("view1");  // deliberately swapped: matched by name
    c[1].setName("view0");
    return c;
  }());
  fs::create_directories(elsewhere + "/m");
  for (const char* n : {"view0", "view1"})
    writeImage(elsewhere + "/m/" + n + ".png", cv::Mat(12, 16, CV_8UC1, cv::Scalar(0)));
  DatasetOptions options;
  options.cameras_file = elsewhere + "/x_par.txt";
  options.masks_dir = elsewhere + "/m";
  const Dataset ds = openDataset(dir, options);
  EXPECT_EQ(ds.camera_file, options.cameras_file);
  EXPECT_EQ(ds.cameras[0].fx(), 51.0);
  EXPECT_EQ(ds.cameras[1].fx(), 50.0);
  ASSERT_EQ(ds.mask_paths.size(), 2u);
  EXPECT_EQ(ds.mask_paths[0], elsewhere + "/m/view0.png");

  // A par file naming an image that is not there.
  CameraSet wrong = ringCameras(2, 16, 12);
  wrong[0].setName("view0");
  wrong[1].setName("other");
  writeMiddleburyPar(elsewhere + "/y_par.txt", wrong);
  options.cameras_file = elsewhere + "/y_par.txt";
  const std::string msg = inputErrorOf([&] { openDataset(dir, options); });
  EXPECT_NE(msg.find("no camera named 'view1'"), std::string::npos) << msg;
}

TEST(Dataset, GoodSilhouetteList) {
  const std::string dir = makeFolder("ds_good", 3, 16, 12);
  CameraSet cams = ringCameras(3, 16, 12);
  for (int i = 0; i < 3; ++i) cams[static_cast<size_t>(i)].setName("view" + std::to_string(i));
  writeMiddleburyPar(dir + "/v_par.txt", cams);
  std::ofstream(dir + "/v_good_silhouette_images.txt") << "view0.png\nview2.png\n";
  Dataset ds = openDataset(dir);
  EXPECT_EQ(ds.good_silhouette, (std::vector<bool>{true, false, true}));
  EXPECT_EQ(ds.goodViews(), (std::vector<int>{0, 2}));
  std::ofstream(dir + "/v_good_silhouette_images.txt") << "view0.png\nview9.png\n";
  EXPECT_NE(inputErrorOf([&] { openDataset(dir); }).find("_good_silhouette_images.txt:2: 'view9.png'"),
            std::string::npos);
}

TEST(Dataset, MiddleburyDino) {
  VDBSCAN_REQUIRE_DATA(dir, "middlebury/dinoSparseRing");
  const Dataset ds = openDataset(dir);
  ASSERT_EQ(ds.size(), 16u);
  EXPECT_EQ(fs::path(ds.camera_file).filename(), "dinoSR_par.txt");
  EXPECT_FALSE(ds.hasMasks());
  ASSERT_EQ(ds.good_silhouette.size(), 16u);
  const std::vector<int> good = ds.goodViews();
  EXPECT_EQ(good.size(), 15u);
  EXPECT_FALSE(ds.good_silhouette[5]) << "dinoSR0006 is the view the authors left out";
  for (size_t i = 0; i < 16; ++i) {
    EXPECT_EQ(ds.cameras[i].name(), fs::path(ds.image_paths[i]).stem().string());
    EXPECT_EQ(ds.cameras[i].width(), 640);
    EXPECT_EQ(ds.cameras[i].height(), 480);
  }
}

TEST(Dataset, ViewsMatchImagesByFieldNameOrOrder) {
  // Two ordinary cameras named after their images, then the same without names (by order),
  // then a camera whose size is not its image's (InputError naming both).
  const std::string dir = test::tempDir("viewset");
  std::vector<View> views = mirrorRigViews(64, 48);
  views.resize(2);
  for (View& v : views) v.region = {};
  cv::Mat img(48, 64, CV_8U, cv::Scalar(200));
  writeImage(dir + "/a.png", img);
  writeImage(dir + "/b.png", img);
  views[0].name = "b";  // named after the second image: matched by name, not order
  views[1].name = "a";
  writeViews(dir + "/cameras.json", views, "mm");
  Dataset set = openDataset(dir);
  ASSERT_EQ(set.image_of_view.size(), 2u);
  EXPECT_EQ(set.image_of_view[0], 1);
  EXPECT_EQ(set.image_of_view[1], 0);
  EXPECT_EQ(set.views[0].effectiveRegion(), cv::Rect(0, 0, 64, 48));
  views[0].name = views[1].name = "";
  writeViews(dir + "/cameras.json", views, "mm");
  set = openDataset(dir);
  EXPECT_EQ(set.image_of_view[0], 0);
  EXPECT_EQ(set.image_of_view[1], 1);
  writeImage(dir + "/b.png", cv::Mat(40, 64, CV_8U, cv::Scalar(0)));
  const std::string msg = test::inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg.find("b.png is 64x40"), std::string::npos) << msg;
}

TEST(Dataset, ViewsNamingAMissingImage) {
  // A folder with only the camera file of views that name image 'rig'.
  const std::string dir = test::tempDir("views_noimage");
  std::vector<View> views = mirrorRigViews(640, 480);
  for (View& v : views) v.image = "rig";
  writeViews(dir + "/cameras.json", views, "mm");
  const std::string msg2 = test::inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg2.find("no image"), std::string::npos) << msg2;
}

TEST(Dataset, ViewsSharingOneImage) {
  // The mirror rig: four views, regions of one image. Refused unless the caller takes views.
  const std::string dir = test::tempDir("views_shared");
  std::vector<View> views = mirrorRigViews(640, 480);
  for (View& v : views) v.image = "rig.png";  // a file name works too
  writeViews(dir + "/cameras.json", views, "mm");
  writeImage(dir + "/rig.png", cv::Mat(480, 640, CV_8U, cv::Scalar(200)));
  const std::string msg = test::inputErrorOf([&] { openDataset(dir); });
  EXPECT_NE(msg.find("one camera per image"), std::string::npos) << msg;
  DatasetOptions options;
  options.shared_images = true;
  const Dataset ds = openDataset(dir, options);
  EXPECT_EQ(ds.units, "mm");
  ASSERT_EQ(ds.views.size(), 4u);
  EXPECT_TRUE(ds.cameras.empty());
  for (size_t v = 0; v < 4; ++v) {
    EXPECT_EQ(ds.image_of_view[v], 0);
    EXPECT_EQ(ds.views[v].image, "rig");
    EXPECT_EQ(ds.views[v].name, views[v].name);
    EXPECT_EQ(ds.views[v].region, views[v].region);
  }
}

TEST(Dataset, FolderAmbiguitiesAreErrors) {
  // The folder errors no test reached: two images with one base name, several _par.txt,
  // several projection-matrix files, several masks for one image.
  {
    const std::string dir = makeFolder("ds_dup", 2, 16, 12);
    writeImage(dir + "/view1.jpg", cv::Mat(12, 16, CV_8UC3, cv::Scalar(1, 2, 3)));
    writeCamerasJson(dir + "/cameras.json", ringCameras(2, 16, 12));
    const std::string msg = inputErrorOf([&] { openDataset(dir); });
    EXPECT_NE(msg.find("images 'view1.jpg' and 'view1.png' have the same base name"), std::string::npos)
        << msg;
  }
  {
    const std::string dir = makeFolder("ds_pars", 2, 16, 12);
    writeMiddleburyPar(dir + "/a_par.txt", ringCameras(2, 16, 12));
    writeMiddleburyPar(dir + "/b_par.txt", ringCameras(2, 16, 12));
    const std::string msg = inputErrorOf([&] { openDataset(dir); });
    EXPECT_NE(msg.find("several Middlebury camera files"), std::string::npos) << msg;
    EXPECT_NE(msg.find("choose one with --cameras"), std::string::npos) << msg;
  }
  {
    const std::string dir = makeFolder("ds_pmats", 2, 16, 12);
    const std::string P = "50 0 7.5 0\n0 50 5.5 0\n0 0 1 3\n";
    for (const char* name : {"/p1.txt", "/p2.txt"}) std::ofstream(dir + name) << P << P;
    const std::string msg = inputErrorOf([&] { openDataset(dir); });
    EXPECT_NE(msg.find("several projection-matrix files"), std::string::npos) << msg;
  }
  {
    const std::string dir = makeFolder("ds_masks2", 2, 16, 12);
    writeCamerasJson(dir + "/cameras.json", ringCameras(2, 16, 12));
    fs::create_directories(dir + "/masks");
    for (const char* name : {"/masks/view0.png", "/masks/view0.pgm", "/masks/view1.png"})
      writeImage(dir + name, cv::Mat(12, 16, CV_8UC1, cv::Scalar(255)));
    const std::string msg = inputErrorOf([&] { openDataset(dir); });
    EXPECT_NE(msg.find("several masks for image " + dir + "/view0.png"), std::string::npos) << msg;
  }
}

}  // namespace
}  // namespace vdbscan
