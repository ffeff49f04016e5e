#include <gtest/gtest.h>

#include <filesystem>

#include "support/test_support.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"
#include "vdbscan/turntable/silhouettes.h"

namespace vdbscan {
namespace {

namespace fs = std::filesystem;

std::string simulatedSphere() {
  const std::string dir = test::tempDir("silhouettes") + "/sphere";
  TurntableOptions tt;
  tt.views = 6;
  tt.width = 120;
  tt.height = 90;
  tt.focal_px = 150;
  tt.texture = false;  // plain bright albedo on black: the threshold recipe applies
  writeTurntable(makeScene("sphere"), tt, dir);
  return dir;
}

TEST(Silhouettes, MasksFromFilesAndFromSegmentationAgree) {
  const std::string dir = simulatedSphere();
  const Dataset with_masks = openDataset(dir);
  ASSERT_TRUE(with_masks.hasMasks());
  const SilhouetteInputs files = loadSilhouettes(with_masks);
  EXPECT_EQ(files.masks_source, "files");
  EXPECT_EQ(files.views, (std::vector<int>{0, 1, 2, 3, 4, 5}));  // no good-view list: all
  EXPECT_TRUE(files.images.empty());                             // not asked for
  ASSERT_EQ(files.masks.size(), 6u);
  for (std::size_t k = 0; k < files.masks.size(); ++k) {
    EXPECT_DOUBLE_EQ(files.foreground_fraction[k], foregroundFraction(files.masks[k]));
    EXPECT_EQ(files.cameras[k].name(), with_masks.cameras[k].name());
  }

  // Without masks/ the same views are segmented by the recipe; on a bright object on black the
  // threshold finds the exact silhouette, so the result is the exact render put through the
  // recipe's dilate-10 / erode-7 clean-up (IoU > 0.97 allows the dark, grazing limb pixels).
  fs::rename(dir + "/masks", dir + "/exact");
  const Dataset without = openDataset(dir);
  ASSERT_FALSE(without.hasMasks());
  SilhouetteInputOptions opt;
  opt.keep_images = true;
  const SilhouetteInputs seg = loadSilhouettes(without, opt);
  EXPECT_EQ(seg.masks_source, "threshold");
  ASSERT_EQ(seg.images.size(), 6u);
  for (std::size_t k = 0; k < seg.masks.size(); ++k) {
    EXPECT_GT(maskIoU(seg.masks[k], dilateErode(files.masks[k], 10, 7)), 0.97) << k;
    EXPECT_GE(seg.foreground_fraction[k], files.foreground_fraction[k]) << k;  // the recipe only grows
  }
}

TEST(Silhouettes, NoViewLeftIsAnInputError) {
  Dataset ds = openDataset(simulatedSphere());
  ds.good_silhouette.assign(ds.size(), false);
  EXPECT_THROW(loadSilhouettes(ds), InputError);
  SilhouetteInputOptions all;
  all.good_views_only = false;
  EXPECT_EQ(loadSilhouettes(ds, all).views.size(), ds.size());
}

}  // namespace
}  // namespace vdbscan
