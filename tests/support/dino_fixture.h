// The Middlebury dino sparse ring as the carve and segmentation tests use it: the 15 good-silhouette views,
// recipe masks, and the raw P = K [R t] of the par file (parsed here, so the exactness test
// uses the file's numbers exactly as published, without the camera reader's
// re-orthonormalisation).
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"

namespace vdbscan::test {

struct Dino {
  std::vector<std::string> names;  ///< "dinoSR0001", ... (good views only)
  std::vector<cv::Mat> images;     ///< BGR
  std::vector<cv::Mat> masks;      ///< recipe masks
  std::vector<Matrix34d> P;        ///< raw K [R t]
  CameraSet cameras;               ///< io's reader
  Eigen::Vector3d box_min{-0.061897, -0.018874, -0.057845};
  Eigen::Vector3d box_max{0.010897, 0.068227, 0.015495};
};

/// Loads the dino once per test program (cached); `folder` is the data-set folder.
const Dino& loadDino(const std::string& folder);

}  // namespace vdbscan::test
