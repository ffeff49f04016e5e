// The laser-camera paper's synthetic protocol (synth/line_scene.h): without noise every laser
// point lies on its plane under the true transform, the segments are in the image, and the
// counts are as asked.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/synth/line_scene.h"

namespace vdbscan {
namespace {

TEST(LineScene, NoiseFreeConstraintsHoldExactly) {
  std::mt19937 rng(5);
  LineSceneOptions o;
  o.lines = 30;
  const LineScene scene = simulateLineScene(o, rng);
  ASSERT_EQ(scene.constraints.size(), 30u);
  ASSERT_EQ(scene.image_segments.size(), 30u);
  EXPECT_TRUE(scene.cam_from_laser.isApprox(o.cam_from_laser));
  for (std::size_t k = 0; k < scene.constraints.size(); ++k) {
    const PlaneConstraint& c = scene.constraints[k];
    ASSERT_EQ(c.points_in_laser.size(), 1u);
    EXPECT_EQ(c.points_in_laser[0].z(), 0.0);  // in the scan plane
    const Eigen::Vector3d X = scene.cam_from_laser * c.points_in_laser[0];
    EXPECT_LT(std::abs(c.normal_in_cam.dot(X) + c.offset), 1e-9 * X.norm()) << k;
    EXPECT_NEAR(c.normal_in_cam.norm(), 1.0, 1e-12);
    for (const Eigen::Vector2d& u : {scene.image_segments[k].first, scene.image_segments[k].second}) {
      EXPECT_GE(u.x(), 0);
      EXPECT_LE(u.x(), o.width - 1);
      EXPECT_GE(u.y(), 0);
      EXPECT_LE(u.y(), o.height - 1);
    }
  }
}

TEST(LineScene, ParallelLinesShareADirection) {
  // Every image line of a parallel scene is the image of a 3-D line along one direction d, so
  // every plane through the camera centre contains d: the normals are all perpendicular to it.
  std::mt19937 rng(6);
  LineSceneOptions o;
  o.parallel = true;
  const LineScene scene = simulateLineScene(o, rng);
  const Eigen::Vector3d d =
      scene.constraints[0].normal_in_cam.cross(scene.constraints[1].normal_in_cam).normalized();
  for (const PlaneConstraint& c : scene.constraints) EXPECT_LT(std::abs(c.normal_in_cam.dot(d)), 1e-9);
  o.lines = 0;
  EXPECT_THROW(simulateLineScene(o, rng), InputError);
}

}  // namespace
}  // namespace vdbscan
