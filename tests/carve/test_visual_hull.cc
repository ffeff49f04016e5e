// The visual hull on the real Middlebury dino (15 good views, recipe masks): inside the
// published box grown by 10 %, reprojecting onto every view's mask with IoU >= 0.97; serial
// and parallel runs give the same grid; bad inputs give InputError; stray pieces dropped.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "support/dino_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/carve/silhouette_evidence.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/synth/render.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan {
namespace {

Eigen::AlignedBox3d publishedBox(const test::Dino& d, double grow) {
  Eigen::AlignedBox3d b(d.box_min, d.box_max);
  const Eigen::Vector3d g = b.sizes() * grow;
  return Eigen::AlignedBox3d(b.min() - g, b.max() + g);
}

TEST(VisualHull, DinoInsideGrownBoxAndReprojectsOntoMasks) {
  VDBSCAN_REQUIRE_DATA(folder, "middlebury/dinoSparseRing");
  const test::Dino& dino = test::loadDino(folder);
  VisualHullOptions opt;
  opt.resolution = 256;
  // The classic (voxel-centre) hull: the conservative footprint test grows the hull by about
  // a voxel footprint plus a pixel (IoU 0.946 .. 0.976 at this resolution), measured.
  ASSERT_EQ(opt.carve.voxel_test, VoxelTest::Centre);
  VisualHullSummary s;
  const openvdb::BoolGrid::Ptr solid = visualHull(dino.masks, dino.cameras, opt, &s);
  EXPECT_EQ(solid->getName(), "solid");
  EXPECT_EQ(s.carve.kept_voxels, std::uint64_t(solid->activeVoxelCount()));
  ASSERT_GT(solid->activeVoxelCount(), 0);
  // The working box holds the published box (the object is never cut), and every active
  // voxel's cube lies inside the published box grown by 10 % (measured: 8.8 % beyond it on -y,
  // under 2 % elsewhere). The pieces on the -z side that only 8 of the 15 views see (2.9 cm
  // beyond the box) are dropped as strays; before, they took the box to +45 %.
  EXPECT_TRUE(s.box.contains(Eigen::AlignedBox3d(dino.box_min, dino.box_max)));
  EXPECT_FALSE(s.touches_box);
  EXPECT_GT(s.stray_pieces, 0);
  EXPECT_LT(s.stray_most_views, s.best_piece_views);
  EXPECT_EQ(s.best_piece_views, 15);
  const Eigen::AlignedBox3d grown = publishedBox(dino, 0.10);
  const openvdb::CoordBBox ib = solid->evalActiveVoxelBoundingBox();
  for (int c = 0; c < 8; ++c) {
    const openvdb::Vec3d idx((c & 1) ? ib.max().x() + 0.5 : ib.min().x() - 0.5,
                             (c & 2) ? ib.max().y() + 0.5 : ib.min().y() - 0.5,
                             (c & 4) ? ib.max().z() + 0.5 : ib.min().z() - 0.5);
    const openvdb::Vec3d w = solid->transform().indexToWorld(idx);
    EXPECT_TRUE(grown.contains(Eigen::Vector3d(w[0], w[1], w[2]))) << "hull corner " << w;
  }
  const auto reproj = reprojectSolid(*solid, dino.cameras);
  for (std::size_t v = 0; v < reproj.size(); ++v) {
    const double iou = maskIoU(reproj[v], dino.masks[v]);
    cv::Mat r = reproj[v] != 0, m = dino.masks[v] != 0;
    EXPECT_GE(iou, 0.97) << dino.names[v] << ": extra " << cv::countNonZero(r & ~m) << " missing "
                         << cv::countNonZero(m & ~r) << " of " << cv::countNonZero(m) << " mask pixels";
  }
}

TEST(VisualHull, SerialAndParallelGiveTheSameGrid) {
  VDBSCAN_REQUIRE_DATA(folder, "middlebury/dinoSparseRing");
  const test::Dino& dino = test::loadDino(folder);
  for (VoxelTest mode : {VoxelTest::Centre, VoxelTest::Footprint}) {
    VisualHullOptions opt;
    opt.resolution = 128;
    opt.box = publishedBox(dino, 0.05);
    opt.carve.voxel_test = mode;
    opt.parallelism = Parallelism{1};
    auto a = visualHull(dino.masks, dino.cameras, opt);
    opt.parallelism = Parallelism{2};
    auto b = visualHull(dino.masks, dino.cameras, opt);
    EXPECT_EQ(a->activeVoxelCount(), b->activeVoxelCount());
    EXPECT_TRUE(a->tree().hasSameTopology(b->tree()));
    EXPECT_EQ(a->tree().leafCount(), b->tree().leafCount());
    EXPECT_EQ(a->tree().activeTileCount(), b->tree().activeTileCount());
  }
}

TEST(VisualHull, BadInputsGiveInputError) {
  Camera cam(Eigen::Matrix3d::Identity(), Eigen::Isometry3d::Identity(), 64, 48);
  cv::Mat good(48, 64, CV_8UC1, cv::Scalar(0));
  cv::circle(good, cv::Point(32, 24), 10, cv::Scalar(255), -1);
  // Zero views.
  EXPECT_THROW(SilhouetteEvidence({}, {}), InputError);
  // Mask size different from the camera's image size; the message names the sizes.
  try {
    const SilhouetteEvidence ev({cv::Mat(40, 64, CV_8UC1, cv::Scalar(255))}, {cam});
    FAIL() << "no exception for " << ev.viewCount() << " view(s)";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("64x40"), std::string::npos) << e.what();
  }
  // Empty mask (no object pixel) and empty image.
  EXPECT_THROW(SilhouetteEvidence({cv::Mat(48, 64, CV_8UC1, cv::Scalar(0))}, {cam}), InputError);
  EXPECT_THROW(SilhouetteEvidence({cv::Mat()}, {cam}), InputError);
  // Counts differ; wrong type.
  EXPECT_THROW(SilhouetteEvidence({good, good}, {cam}), InputError);
  EXPECT_THROW(SilhouetteEvidence({cv::Mat(48, 64, CV_8UC3, cv::Scalar(255, 255, 255))}, {cam}), InputError);
  // visualHull: one view cannot bound a working box; invalid options.
  EXPECT_THROW(visualHull({good}, {cam}), InputError);
  VisualHullOptions bad;
  bad.resolution = 0;
  EXPECT_THROW(visualHull({good}, {cam}, bad), InputError);
  CarveOptions co;
  co.start_block = 100;
  EXPECT_NE(test::inputErrorOf([&] { co.validate(); }).find("start_block"), std::string::npos);
  VisualHullOptions vb;
  vb.coarse_resolution = 2;
  EXPECT_NE(test::inputErrorOf([&] { vb.validate(); }).find("coarse resolution"), std::string::npos);
  vb = VisualHullOptions{};
  vb.carve.voxel_block = 3;
  EXPECT_NE(test::inputErrorOf([&] { vb.validate(); }).find("voxel_block"), std::string::npos);
}

TEST(VisualHull, DefaultOptionsAreValid) {
  EXPECT_NO_THROW(CarveOptions{}.validate());
  EXPECT_NO_THROW(VisualHullOptions{}.validate());
  EXPECT_NO_THROW(ReprojectOptions{}.validate());
  EXPECT_EQ(toString(VoxelTest::Centre), "centre");
  EXPECT_EQ(parseEnum<VoxelTest>("footprint"), VoxelTest::Footprint);
  EXPECT_EQ(parseEnum<ReprojectMode>("centre"), ReprojectMode::Centre);
  EXPECT_THROW(parseEnum<VoxelTest>("corner"), InputError);
}

TEST(VisualHull, SummariesSerialiseThemselves) {
  VisualHullSummary s;
  s.views = 3;
  s.carve.kept_voxels = 12;
  s.carve.volume_voxels = 64;
  s.carve.levels = {{4, 1, 0, 0, 1}, {1, 8, 2, 6, 0}};
  s.resolution = openvdb::Coord(4);
  s.voxel_size = openvdb::Vec3d(0.5);
  s.box_source = "given";
  const nlohmann::json j = s.toJson();
  EXPECT_EQ(j["views"], 3);
  EXPECT_EQ(j["kept_voxels"], 12);
  EXPECT_EQ(j["volume_voxels"], 64);
  EXPECT_EQ(j["levels"].size(), 2u);
  EXPECT_EQ(j["levels"][1]["full"], 6);
  EXPECT_EQ(j["resolution"][2], 4);
  EXPECT_EQ(j["box_source"], "given");
  EXPECT_EQ(s.briefReport().rfind("hull of 3 views: 12 voxels kept of 64 (4x4x4, voxel 0.5)", 0), 0u)
      << s.briefReport();
  EXPECT_EQ(s.carve.toJson()["levels"][0]["block"], 4);
}

}  // namespace
}  // namespace vdbscan

namespace vdbscan {
namespace {

// min_views: a voxel must be seen whole by that many views. With every view seeing the whole
// scene, min_views = V keeps the same hull; V + 1 keeps nothing.
TEST(VisualHull, MinViewsCountsViewsThatSeeTheVoxel) {
  const int W = 64, H = 48;
  CameraSet cams;
  std::vector<cv::Mat> masks;
  for (int v = 0; v < 4; ++v) {
    // Cameras on a ring at distance 1, looking at the origin.
    const double a = v * M_PI / 2;
    const Eigen::Vector3d c(std::cos(a), std::sin(a), 0.0);
    Eigen::Matrix3d K;
    K << 60, 0, (W - 1) / 2.0, 0, 60, (H - 1) / 2.0, 0, 0, 1;
    // Image up is world -z (the frame this test was written in).
    cams.push_back(Camera::lookAt(c, Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitZ(), K, W, H));
    cv::Mat m(H, W, CV_8UC1, cv::Scalar(0));
    cv::circle(m, cv::Point(W / 2, H / 2), 10, cv::Scalar(255), -1);
    masks.push_back(m);
  }
  VisualHullOptions opt;
  opt.resolution = 32;
  opt.box = Eigen::AlignedBox3d(Eigen::Vector3d(-0.2, -0.2, -0.2), Eigen::Vector3d(0.2, 0.2, 0.2));
  const auto base = visualHull(masks, cams, opt);
  opt.carve.min_views = 4;
  const auto all = visualHull(masks, cams, opt);
  EXPECT_GT(base->activeVoxelCount(), 1000);
  EXPECT_EQ(all->activeVoxelCount(), base->activeVoxelCount());
  // More views than there are could keep no voxel: refused up front (issue #23 row 14).
  opt.carve.min_views = 5;
  EXPECT_NE(test::inputErrorOf([&] { visualHull(masks, cams, opt); }).find("min_views"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan

namespace vdbscan {
namespace {

// Stray pieces (issue 17): 8 views in a ring around a sphere (radius 0.05) leave pieces beyond
// the ring that only the 4 views facing them see, each inside those views' silhouettes (every
// other view has them behind it or outside its image), and that min_view_fraction 0.5 keeps.
// The views do not agree on them (4 of 8, the sphere 8 of 8): dropped by default, reported; with
// stray_view_fraction 0 they stay.
TEST(VisualHull, StrayPiecesTheViewsDoNotAgreeOnAreDropped) {
  const Mesh sphere = makeScene("sphere");
  const RayCaster caster(sphere);
  TurntableOptions tt;
  tt.views = 8;
  tt.width = 160;
  tt.height = 120;
  tt.focal_px = 200;
  tt.elevation_deg = 0;
  const CameraSet cameras = turntableCameras(tt, sphere);
  std::vector<cv::Mat> masks;
  for (const auto& cam : cameras) masks.push_back(renderSilhouette(caster, cam));

  // The automatic box: one piece, the box fitted to the sphere.
  VisualHullOptions opt;
  opt.resolution = 64;
  VisualHullSummary s;
  const auto solid = visualHull(masks, cameras, opt, &s);
  EXPECT_EQ(s.pieces, 1);
  EXPECT_GE(s.stray_pieces, 4);
  EXPECT_EQ(s.stray_most_views, 4);
  EXPECT_EQ(s.best_piece_views, 8);
  EXPECT_GT(s.stray_volume, 0);
  EXPECT_FALSE(s.touches_box);
  EXPECT_LT(s.box.sizes().maxCoeff(), 0.15) << s.box.min().transpose() << " .. " << s.box.max().transpose();
  EXPECT_NE(s.briefReport().find("stray piece(s)"), std::string::npos);
  EXPECT_EQ(s.toJson()["stray_most_views"], 4);
  EXPECT_EQ(s.carve.kept_voxels, std::uint64_t(solid->activeVoxelCount()));

  // A given box that holds the pieces: with the filter off they stay; on, only they go, none
  // of their voxels within 1.5 radii of the centre (measured: the nearest at 1.7, where most
  // views no longer see it: the sphere fills 85 % of the image height).
  opt.box = Eigen::AlignedBox3d(Eigen::Vector3d(-0.35, -0.35, -0.1), Eigen::Vector3d(0.35, 0.35, 0.1));
  opt.resolution = 140;
  VisualHullSummary kept_s, cut_s;
  VisualHullOptions keep = opt;
  keep.stray_view_fraction = 0;
  const auto all = visualHull(masks, cameras, keep, &kept_s);
  const auto cut = visualHull(masks, cameras, opt, &cut_s);
  EXPECT_GE(kept_s.pieces, 9);
  EXPECT_EQ(kept_s.stray_pieces, 0);
  EXPECT_EQ(cut_s.pieces, 1);
  EXPECT_EQ(cut_s.stray_pieces, kept_s.pieces - 1);
  EXPECT_EQ(cut_s.stray_most_views, 4);
  std::uint64_t dropped = 0;
  double nearest = 1e9;
  auto cut_acc = cut->getConstAccessor();
  openvdb::BoolTree all_voxels(all->tree());
  all_voxels.voxelizeActiveTiles();
  for (auto it = all_voxels.cbeginValueOn(); it; ++it) {
    if (cut_acc.isValueOn(it.getCoord())) continue;
    ++dropped;
    const openvdb::Vec3d w = all->transform().indexToWorld(it.getCoord());
    nearest = std::min(nearest, w.length());
  }
  EXPECT_GT(nearest, 0.075);
  EXPECT_GT(dropped, 0u);
  EXPECT_EQ(std::uint64_t(all->activeVoxelCount()) - dropped, std::uint64_t(cut->activeVoxelCount()));
  opt.stray_view_fraction = 1.5;
  EXPECT_NE(test::inputErrorOf([&] { opt.validate(); }).find("stray view fraction"), std::string::npos);
}

struct CancelAtOnce : Progress {
  bool update(double f) override {
    requestCancel();
    return Progress::update(f);
  }
};

TEST(VisualHull, ProgressCancelsTheCarve) {
  Camera cam(Eigen::Matrix3d::Identity(), Eigen::Isometry3d::Identity(), 64, 48);
  cv::Mat m(48, 64, CV_8UC1, cv::Scalar(255));
  SilhouetteEvidence ev({m}, {cam});
  const CarveVolume vol =
      CarveVolume::fromBoxResolution(openvdb::Vec3d(-1, -1, 1), openvdb::Vec3d(1, 1, 3), openvdb::Coord(64));
  CancelAtOnce progress;
  CarveOptions co;
  co.parallelism = Parallelism{2};
  EXPECT_THROW(carve({&ev}, vol, co, nullptr, &progress), Cancelled);
}

}  // namespace
}  // namespace vdbscan
