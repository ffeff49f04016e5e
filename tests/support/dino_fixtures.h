// The Middlebury dino sparse ring as the carve and segmentation tests and the carving benchmark
// use it (header-only, so that benchmarks/ can include it too): the 15 good-silhouette views,
// recipe masks, and the raw P = K [R t] of the par file (parsed here, so the exactness test
// uses the file's numbers exactly as published, without the camera reader's
// re-orthonormalisation).
#pragma once

#include <fstream>
#include <map>
#include <mutex>
#include <opencv2/core.hpp>
#include <set>
#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/turntable/segmentation.h"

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

/// Loads the dino once per program (cached); `folder` is the data-set folder. IoError or
/// InputError (from the readers) when its files are missing or malformed.
inline const Dino& loadDino(const std::string& folder) {
  static std::map<std::string, Dino> cache;
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(folder);
  if (it != cache.end()) return it->second;
  Dino d;
  std::set<std::string> good;
  {
    std::ifstream in(folder + "/dinoSR_good_silhouette_images.txt");
    std::string line;
    while (in >> line) good.insert(line);
  }
  const CameraSet all = readMiddleburyPar(folder + "/dinoSR_par.txt", 640, 480);
  std::ifstream par(folder + "/dinoSR_par.txt");
  int count = 0;
  par >> count;
  for (int c = 0; c < count; ++c) {
    std::string name;
    double k[9], r[9], t[3];
    par >> name;
    for (double& x : k) par >> x;
    for (double& x : r) par >> x;
    for (double& x : t) par >> x;
    if (!good.count(name)) continue;
    Eigen::Matrix3d K, R;
    K << k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8];
    R << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
    Matrix34d Rt;
    Rt.leftCols<3>() = R;
    Rt.col(3) = Eigen::Vector3d(t[0], t[1], t[2]);
    d.P.push_back(K * Rt);
    d.names.push_back(name.substr(0, name.size() - 4));
    d.images.push_back(readImage(folder + "/" + name));
    d.cameras.push_back(all[c]);
  }
  SegmentOptions recipe;  // the defaults are the recipe
  d.masks = segmentImages(d.images, recipe);
  return cache.emplace(folder, std::move(d)).first->second;
}

}  // namespace vdbscan::test
