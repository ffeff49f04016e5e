#include <gtest/gtest.h>

#include <cmath>

#include "vdbscan/core/error.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/turntable/colorize.h"

namespace vdbscan {
namespace {

Camera lookingAtOrigin(const Eigen::Vector3d& center, int w, int h, double f) {
  Eigen::Matrix3d K;
  K << f, 0, (w - 1) / 2.0, 0, f, (h - 1) / 2.0, 0, 0, 1;
  return Camera::lookAt(center, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), K, w, h);
}

// Two cameras on opposite sides of a sphere, each seeing a uniformly coloured image: exact
// visibility must give every vertex facing one camera that camera's colour, exactly.
TEST(Colorize, OppositeViewsColourTheirOwnHemisphere) {
  Mesh sphere = makeScene("sphere");  // radius 0.05 m at the origin
  const CameraSet cams = {lookingAtOrigin({0.3, 0, 0}, 64, 48, 100),
                          lookingAtOrigin({-0.3, 0, 0}, 64, 48, 100)};
  const std::vector<cv::Mat> images = {cv::Mat(48, 64, CV_8UC3, cv::Scalar(0, 0, 255)),   // red (BGR)
                                       cv::Mat(48, 64, CV_8UC3, cv::Scalar(255, 0, 0))};  // blue
  // Ground truth per vertex: the cosine between its (radial) normal and the direction to each
  // camera; a view counts when that cosine exceeds cos(80 deg). Vertices within 0.05 of that
  // limit are not checked (the mesh's face-averaged normals differ slightly from radial).
  const double limit = std::cos(80.0 * M_PI / 180.0), band = 0.05;
  auto cosTo = [](const Eigen::Vector3d& x, const Eigen::Vector3d& c) {
    return x.normalized().dot((c - x).normalized());
  };
  for (int threads : {1, 2}) {
    Mesh m = sphere;
    ColorizeSummary summary;
    ColorizeOptions co;
    co.parallelism = Parallelism{threads};
    colorizeFromViews(m, images, cams, co, &summary);
    ASSERT_EQ(m.colors.size(), m.vertices.size());
    int red = 0, blue = 0, unseen = 0;
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
      const double ca = cosTo(m.vertices[i], cams[0].center()), cb = cosTo(m.vertices[i], cams[1].center());
      if (ca > limit + band && cb < 0) {
        EXPECT_EQ(m.colors[i], (Color{255, 0, 0})) << i;
        ++red;
      } else if (cb > limit + band && ca < 0) {
        EXPECT_EQ(m.colors[i], (Color{0, 0, 255})) << i;
        ++blue;
      } else if (ca < limit - band && cb < limit - band) {
        EXPECT_EQ(m.colors[i], (Color{128, 128, 128})) << i;
        ++unseen;
      }
    }
    EXPECT_GT(red, static_cast<int>(m.vertices.size() / 5));
    EXPECT_GT(blue, static_cast<int>(m.vertices.size() / 5));
    EXPECT_GE(summary.unseen_vertices, static_cast<std::size_t>(unseen));
    EXPECT_NEAR(summary.mean_views_per_vertex, 1.0, 1e-12);  // no vertex is seen by both
  }
}

TEST(Colorize, RejectsImagesOfTheWrongSize) {
  Mesh sphere = makeScene("sphere");
  const CameraSet cams = {lookingAtOrigin({0.3, 0, 0}, 64, 48, 100)};
  EXPECT_THROW(colorizeFromViews(sphere, {cv::Mat(40, 64, CV_8UC3)}, cams), InputError);
  EXPECT_THROW(colorizeFromViews(sphere, {}, cams), InputError);
}

}  // namespace
}  // namespace vdbscan
