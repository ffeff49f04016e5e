// Simulated mark targets and the mirror rig (synth/mark_rig.h): the grid, the four views in the
// image's quadrants, and renders with dark marks where the views project them.
#include <gtest/gtest.h>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/synth/mark_rig.h"

namespace vdbscan {
namespace {

TEST(MarkRig, GridAndViews) {
  const MarkTarget t = gridMarkTarget(5, 4, 15, 1.5, {0, 5});
  ASSERT_EQ(t.centers_in_world.size(), 20u);
  EXPECT_EQ(t.centers_in_world[0], Eigen::Vector3d(-30, -22.5, 0));
  EXPECT_EQ(t.centers_in_world[5].z(), 5.0);               // row 1 at the second height
  EXPECT_THROW(gridMarkTarget(2, 2, 3, 1.5), InputError);  // marks would touch
  const std::vector<View> views = mirrorRigViews(640, 480);
  ASSERT_EQ(views.size(), 4u);
  for (std::size_t v = 0; v < 4; ++v) {
    EXPECT_EQ(views[v].camera.width(), 640);
    EXPECT_EQ(views[v].region,
              cv::Rect(static_cast<int>(v % 2) * 320, static_cast<int>(v / 2) * 240, 320, 240));
    Eigen::Vector2d px;
    ASSERT_TRUE(views[v].camera.project(Eigen::Vector3d::Zero(), &px));
    EXPECT_TRUE(views[v].region.contains(cv::Point(static_cast<int>(px.x()), static_cast<int>(px.y())))) << v;
  }
}

TEST(MarkRig, RenderHasDarkMarksAndDoesNotDependOnThreads) {
  const std::vector<View> views = mirrorRigViews(640, 480, 700);
  const MarkTarget t = gridMarkTarget(3, 2, 20, 2.5);
  MarkRenderOptions one, two;
  one.parallelism = Parallelism{1};
  two.parallelism = Parallelism{2};
  const cv::Mat a = renderMarkImage(views, t, one), b = renderMarkImage(views, t, two);
  ASSERT_EQ(a.type(), CV_8UC1);
  EXPECT_EQ(cv::countNonZero(a != b), 0);
  for (const View& v : views)
    for (const Eigen::Vector3d& c : t.centers_in_world) {
      const Eigen::Vector2d px = v.camera.project(c);
      EXPECT_LT(a.at<std::uint8_t>(cvRound(px.y()), cvRound(px.x())), 125) << v.name;
    }
  EXPECT_GT(a.at<std::uint8_t>(2, 2), 180);  // background
  MarkRenderOptions bad;
  bad.supersampling = 0;
  EXPECT_THROW(renderMarkImage(views, t, bad), InputError);
}

}  // namespace
}  // namespace vdbscan
