// OpenCV's chessboard sample images in the shared data (`opencv-chessboard`): 13 photographs
// left01 .. left14 (there is no left10), 640x480, 9x6 inner corners. Shared by the calib tests.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

namespace vdbscan::test {

/// The first `count` (at most 13) of the left images in `dir`, in order.
inline std::vector<std::string> opencvLeftImages(const std::string& dir, int count = 13) {
  std::vector<std::string> paths;
  for (int i = 1; i <= 14 && static_cast<int>(paths.size()) < count; ++i) {
    if (i == 10) continue;  // the sample set has no left10
    char name[32];
    std::snprintf(name, sizeof(name), "/left%02d.jpg", i);
    paths.push_back(dir + name);
  }
  return paths;
}

}  // namespace vdbscan::test
