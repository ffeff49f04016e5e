#include "vdbscan/synth/range.h"

#include <cmath>
#include <random>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/synth/render.h"

namespace vdbscan {

TurntableOptions defaultRangeRing() {
  TurntableOptions t;
  t.views = 8;
  t.width = 320;
  t.height = 240;
  t.focal_px = 300;
  t.elevation_deg = 30;
  t.supersampling = 1;
  return t;
}

void RangeScanOptions::validate() const {
  ring.validate();
  if (!(noise_sigma >= 0) || !std::isfinite(noise_sigma))
    throw InputError("range simulator: noise_sigma must be >= 0, got " + std::to_string(noise_sigma));
  if (!(dropout >= 0 && dropout < 1))
    throw InputError("range simulator: dropout must be in [0, 1), got " + std::to_string(dropout));
  if (!(max_depth > 0)) throw InputError("range simulator: max_depth must be > 0");
}

DepthImage simulateDepthImage(const RayCaster& caster, const Camera& camera, const RangeScanOptions& options,
                              std::uint32_t view) {
  options.validate();
  DepthOptions d;
  d.background = 0.0;
  d.max_depth = options.max_depth;
  d.parallelism = options.ring.parallelism;
  const cv::Mat depth = renderDepth(caster, camera, d);
  DepthImage img;
  img.camera = camera;
  img.name = camera.name();
  img.depth.resize(static_cast<std::size_t>(depth.cols) * depth.rows);
  std::mt19937 rng(options.seed + view);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int j = 0; j < depth.rows; ++j) {
    for (int i = 0; i < depth.cols; ++i) {
      double z = depth.at<double>(j, i);
      if (z > 0) {
        if (options.dropout > 0 && uniform(rng) < options.dropout) z = 0;
        if (z > 0 && options.noise_sigma > 0) z = std::max(0.0, z + options.noise_sigma * noise(rng));
      }
      img.depth[static_cast<std::size_t>(j) * depth.cols + i] = static_cast<float>(z);
    }
  }
  return img;
}

std::vector<DepthImage> simulateDepthScans(const Mesh& scene, const RangeScanOptions& options,
                                           Progress* progress) {
  options.validate();
  Mesh scaled = scene;
  if (options.ring.object_scale != 1.0) {
    scaled.transform(Eigen::Affine3d(Eigen::Scaling(options.ring.object_scale)));
  }
  TurntableOptions ring = options.ring;
  ring.object_scale = 1.0;
  const CameraSet cameras = turntableCameras(ring, scaled);
  const RayCaster caster(scaled);
  std::vector<DepthImage> scans;
  ProgressStage stage(progress, "simulating range scans");
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    scans.push_back(simulateDepthImage(caster, cameras[v], options, static_cast<std::uint32_t>(v)));
    stage.update(static_cast<double>(v + 1) / static_cast<double>(cameras.size()));
  }
  return scans;
}

}  // namespace vdbscan
