// The mark-measurement pipeline (multiview/measure_marks.h) on a rendered image of the
// simulated mirror rig (synth/mark_rig.h): every mark found in all four views, triangulated
// against the target's exact centres, the pair of views chosen, serial == parallel.
#include <gtest/gtest.h>

#include <cstdio>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/multiview/measure_marks.h"
#include "vdbscan/synth/mark_rig.h"

namespace vdbscan {
namespace {

TEST(MeasureMarks, MirrorRigMarksFromOneImage) {
  // The whole pipeline on one rendered mirror-rig image (4 views in its quadrants): every mark
  // of the target is found in all four views and triangulated within 0.02 mm (mark centres
  // are good to ~0.02 px; at 450 mm and 1400 px focal length 1 px is 0.32 mm, and the ellipse
  // centre's perspective offset adds up to ~0.01 mm).
  const std::vector<View> views = mirrorRigViews();
  const MarkTarget target = gridMarkTarget(5, 4, 15, 1.5, {0, 5});
  MarkRenderOptions ro;
  ro.noise_sigma = 2;
  const cv::Mat img = renderMarkImage(views, target, ro);
  const MarkMeasurement m = measureMarks(views, std::vector<cv::Mat>(4, img));
  ASSERT_EQ(m.points.size(), target.centers_in_world.size()) << m.briefReport();
  double worst_all = 0, worst_pair = 0;
  for (const MeasuredMark& p : m.points) {
    EXPECT_EQ(p.views.size(), 4u);
    double best = 1e9;
    Eigen::Vector3d truth = Eigen::Vector3d::Zero();
    for (const auto& c : target.centers_in_world)
      if ((c - p.all_views.point_in_world).norm() < best)
        best = (c - p.all_views.point_in_world).norm(), truth = c;
    worst_all = std::max(worst_all, best);
    ASSERT_TRUE(p.in_best_pair);
    worst_pair = std::max(worst_pair, (p.best_pair.point_in_world - truth).norm());
  }
  std::printf("%s\nworst error: all views %.4f mm, best pair %.4f mm\n", m.briefReport().c_str(), worst_all,
              worst_pair);
  EXPECT_LT(worst_all, 0.02);
  EXPECT_LT(worst_pair, 0.03);
  // Adjacent views of the rig (90 degrees apart in azimuth, 50 degrees elevation) meet at
  // about 54 degrees, opposite ones at about 80: every view sees every mark, so the point-set
  // score (sum of sin of the angle) must pick one of the two opposite pairs, 0+2 or 1+3.
  ASSERT_NE(m.pair_choice.best(), nullptr);
  const PointPair& b = *m.pair_choice.best();
  EXPECT_TRUE((b.a == 0 && b.b == 2) || (b.a == 1 && b.b == 3)) << m.pair_choice.reason;
}

TEST(MeasureMarks, SerialEqualsParallelAndReportsItself) {
  const std::vector<View> views = mirrorRigViews(640, 480, 700);
  const MarkTarget target = gridMarkTarget(4, 3, 20, 2.0, {0, 5});
  const cv::Mat img = renderMarkImage(views, target);
  MarkMeasurementOptions one, two;
  one.parallelism = Parallelism{1};
  two.parallelism = Parallelism{2};
  const MarkMeasurement a = measureMarks(views, std::vector<cv::Mat>(4, img), one);
  const MarkMeasurement b = measureMarks(views, std::vector<cv::Mat>(4, img), two);
  ASSERT_EQ(a.points.size(), b.points.size());
  ASSERT_FALSE(a.points.empty());
  for (size_t k = 0; k < a.points.size(); ++k)
    EXPECT_EQ(a.points[k].all_views.point_in_world, b.points[k].all_views.point_in_world);
  const nlohmann::json j = a.toJson();
  EXPECT_EQ(j["point_count"], a.points.size());
  EXPECT_EQ(j["views"].size(), 4u);
  EXPECT_EQ(j["views"][1]["region"][0], views[1].region.x);
  EXPECT_EQ(j["matching"]["tracks"], a.matching.tracks);
  EXPECT_EQ(j["points"][0]["all_views"]["point_in_world"][2], a.points[0].all_views.point_in_world.z());
  EXPECT_NE(a.briefReport().find("points triangulated"), std::string::npos);
}

TEST(MeasureMarks, BadInput) {
  const std::vector<View> views = mirrorRigViews(64, 48, 50);
  const cv::Mat img(48, 64, CV_8U, cv::Scalar(200));
  EXPECT_NE(test::inputErrorOf([&] { measureMarks(views, {img}); }).find("4 views for 1 images"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] {
              measureMarks(views, std::vector<cv::Mat>(4, cv::Mat(40, 64, CV_8U)));
            }).find("64x40 image"),
            std::string::npos);
  MarkMeasurementOptions bad;
  bad.max_rms_px = 0;
  EXPECT_NE(test::inputErrorOf([&] { bad.validate(); }).find("max_rms_px"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
