// Leave-one-view-out on the Middlebury sparse rings (issue #14): reconstruct without view k
// (the hull, then GVC and space carving inside it), render the coloured solid into view k
// (renderSolidColors: the first voxel each pixel's ray meets, its colour grid value) and compare
// with the photograph k, which none of the three has seen: the silhouette IoU against view k's
// mask, and the mean absolute colour difference (0..255, mean over the three channels) over the
// pixels inside view k's mask that the rendering colours. The hull is coloured by the same
// rule (surfaceColors) so that only the shape differs. Four held-out views per set.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "support/test_support.h"
#include "vdbscan/carve/photo_consistency.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/turntable/silhouettes.h"

namespace vdbscan {
namespace {

struct Measure {
  double iou = 0, mad = 0, colored = 0;  ///< colored: fraction of the mask's pixels coloured
};

Measure compare(const ColorRendering& r, const cv::Mat& photo, const cv::Mat& mask) {
  std::uint64_t inter = 0, uni = 0, in_mask = 0, n = 0;
  double sum = 0;
  for (int j = 0; j < mask.rows; ++j) {
    for (int i = 0; i < mask.cols; ++i) {
      const bool m = mask.at<std::uint8_t>(j, i) != 0, h = r.hit.at<std::uint8_t>(j, i) != 0;
      inter += m && h;
      uni += m || h;
      if (!m) continue;
      ++in_mask;
      if (!r.colored.at<std::uint8_t>(j, i)) continue;
      const cv::Vec3b& a = r.bgr.at<cv::Vec3b>(j, i);
      const cv::Vec3b& b = photo.at<cv::Vec3b>(j, i);
      sum += (std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2])) / 3.0;
      ++n;
    }
  }
  Measure out;
  out.iou = uni ? double(inter) / uni : 0.0;
  out.mad = n ? sum / n : 0.0;
  out.colored = in_mask ? double(n) / in_mask : 0.0;
  return out;
}

void leaveOneOut(const std::string& folder, double threshold, const char* name) {
  initializeOpenVDB();
  SilhouetteInputOptions so;
  so.segmentation.threshold = threshold;
  so.keep_images = true;
  const SilhouetteInputs all = loadSilhouettes(openDataset(folder), so);
  const int nv = static_cast<int>(all.cameras.size());
  ASSERT_GE(nv, 15);
  std::printf("%s, %d views, 96^3: held-out view | hull IoU, MAD | gvc IoU, MAD | space-carving IoU, MAD\n",
              name, nv);
  for (int k : {0, 4, 8, 12}) {
    std::vector<cv::Mat> images, masks;
    CameraSet cameras;
    for (int v = 0; v < nv; ++v) {
      if (v == k) continue;
      images.push_back(all.images[v]);
      masks.push_back(all.masks[v]);
      cameras.push_back(all.cameras[v]);
    }
    VisualHullOptions ho;
    ho.resolution = 96;
    const openvdb::BoolGrid::Ptr hull = visualHull(masks, cameras, ho);
    const openvdb::Vec3SGrid::Ptr hull_color = surfaceColors(*hull, images, masks, cameras);
    const PhotoCarving gvc = generalizedVoxelColoring(*hull, images, masks, cameras);
    const PhotoCarving sc = spaceCarving(*hull, images, masks, cameras);
    const Camera& cam = all.cameras[k];
    const Measure h = compare(renderSolidColors(*hull, *hull_color, cam), all.images[k], all.masks[k]);
    const Measure g = compare(renderSolidColors(*gvc.solid, *gvc.color, cam), all.images[k], all.masks[k]);
    const Measure s = compare(renderSolidColors(*sc.solid, *sc.color, cam), all.images[k], all.masks[k]);
    std::printf("  %s | %.4f %.2f (%.3f coloured) | %.4f %.2f (%.3f) | %.4f %.2f (%.3f)\n",
                cam.name().c_str(), h.iou, h.mad, h.colored, g.iou, g.mad, g.colored, s.iou, s.mad,
                s.colored);
    // Photo-consistency removes what the photographs disprove: the held-out photograph agrees
    // better in colour with both than with the hull, on every view (measured: by 1.0 to 4.5
    // of 255).
    EXPECT_LT(g.mad, h.mad) << cam.name();
    EXPECT_LT(s.mad, h.mad) << cam.name();
    EXPECT_LT(s.mad, g.mad + 1.0) << cam.name();  // measured: space carving 0.3 to 0.8 below GVC
    // The silhouette: NOT better than the hull's (the goal; docs/turntable.md): at the
    // default threshold both carve into the object near its outline where the lighting varies,
    // so the held-out IoU drops by up to 0.016 (GVC) and 0.026 (space carving) where the hull
    // is good, and gains where it is poor (dinoSR0005, 0014). Asserted: at most 0.04 below.
    EXPECT_GT(g.iou, h.iou - 0.04) << cam.name();
    EXPECT_GT(s.iou, h.iou - 0.04) << cam.name();
    // Every method colours nearly all of the held-out silhouette (measured >= 0.952).
    EXPECT_GT(std::min({h.colored, g.colored, s.colored}), 0.94) << cam.name();
  }
}

TEST(LeaveOneViewOut, DinoSparseRing) {
  VDBSCAN_REQUIRE_DATA(folder, "middlebury/dinoSparseRing");
  leaveOneOut(folder, 0.19, "dinoSparseRing");
}

TEST(LeaveOneViewOut, TempleSparseRing) {
  VDBSCAN_REQUIRE_DATA(folder, "middlebury/templeSparseRing");
  leaveOneOut(folder, 0.3, "templeSparseRing");  // the temple needs 0.3 (docs/turntable.md)
}

}  // namespace
}  // namespace vdbscan
