#include "vdbscan/synth/range.h"

#include <cmath>
#include <random>

#include "vdbscan/core/error.h"
#include "vdbscan/core/parallel.h"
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
  if (!(line_sweep_deg >= 0 && line_sweep_deg <= 360))
    throw InputError("range simulator: line_sweep_deg must be in [0, 360], got " +
                     std::to_string(line_sweep_deg));
}

namespace {

/// Noise and dropout of `options` drawn per pixel in row order from seed + view (as
/// simulateDepthImage).
void addNoise(std::vector<float>& depth, const RangeScanOptions& options, std::uint32_t view) {
  std::mt19937 rng(options.seed + view);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (float& d : depth) {
    double z = d;
    if (z > 0) {
      if (options.dropout > 0 && uniform(rng) < options.dropout) z = 0;
      if (z > 0 && options.noise_sigma > 0) z = std::max(0.0, z + options.noise_sigma * noise(rng));
    }
    d = static_cast<float>(z);
  }
}

/// Casts every ray of a fan image (DepthImage::point gives its geometry).
void castFan(const RayCaster& caster, DepthImage& img, const RangeScanOptions& options) {
  img.depth.assign(static_cast<std::size_t>(img.width()) * img.height(), 0.0f);
  parallelFor(0, img.height(), options.ring.parallelism, {}, [&](std::int64_t j) {
    for (int i = 0; i < img.width(); ++i) {
      const Eigen::Vector3d o = img.point(i, static_cast<int>(j), 0.0);
      const Ray ray{o, (img.point(i, static_cast<int>(j), 1.0) - o).normalized()};
      RayHit hit;
      if (caster.intersect(ray, &hit, 0, options.max_depth))
        img.depth[static_cast<std::size_t>(j) * img.width() + i] = static_cast<float>(hit.t);
    }
  });
}

}  // namespace

std::vector<DepthImage> simulateRangeScans(const Mesh& scene, const RangeScanOptions& options,
                                           Progress* progress) {
  if (options.sensor == RangeModel::Pinhole) return simulateDepthScans(scene, options, progress);
  options.validate();
  Mesh scaled = scene;
  if (options.ring.object_scale != 1.0)
    scaled.transform(Eigen::Affine3d(Eigen::Scaling(options.ring.object_scale)));
  TurntableOptions ring = options.ring;
  ring.object_scale = 1.0;
  const CameraSet cameras = turntableCameras(ring, scaled);
  const RayCaster caster(scaled);
  const Eigen::Vector3d centre = scaled.bounds().center();
  double radius = 0;
  for (const auto& v : scaled.vertices) radius = std::max(radius, (v - centre).norm());
  const Eigen::Vector3d up = ring.up.normalized();
  const int W = ring.width, H = ring.height;
  const double fan = 2 * std::atan(0.5 * W / ring.focal_px);
  std::vector<DepthImage> scans;
  ProgressStage stage(progress, "simulating range scans");
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    Camera cam = cameras[v];
    if (options.sensor == RangeModel::Line && ring.views > 1) {
      TurntableOptions one = ring;
      one.views = 1;
      one.start_azimuth_deg = ring.start_azimuth_deg + 360.0 * static_cast<double>(v) / ring.views;
      one.elevation_deg = ring.elevation_deg * (1 - 2.0 * static_cast<double>(v) / (ring.views - 1));
      cam = turntableCameras(one, scaled).front();
      cam.setName(cameras[v].name());
    }
    DepthImage img;
    img.model = options.sensor;
    img.name = cam.name();
    img.fan.angle_step = fan / W;
    img.fan.angle0 = -0.5 * (W - 1) * img.fan.angle_step;
    const Eigen::Isometry3d world_from_cam = cam.worldFromCam();
    Eigen::Isometry3d sensor_from_world;
    int rows = H;
    if (options.sensor == RangeModel::Stripe) {
      // One pitch for all scans (one scanner): the first ring camera's distance.
      img.fan.pitch = (cameras.front().center() - centre).norm() / ring.focal_px;
      Eigen::Isometry3d cam_from_sensor = Eigen::Isometry3d::Identity();
      cam_from_sensor.translation() = Eigen::Vector3d(0, -0.5 * (H - 1) * img.fan.pitch, 0);
      sensor_from_world = (world_from_cam * cam_from_sensor).inverse();
    } else {
      // The fan vertical: sensor x = image up, y = image right.
      Eigen::Isometry3d cam_from_sensor = Eigen::Isometry3d::Identity();
      cam_from_sensor.linear() << 0, 1, 0, -1, 0, 0, 0, 0, 1;
      const Eigen::Isometry3d world_from_sensor = world_from_cam * cam_from_sensor;
      rows = options.line_profiles;
      const double sweep = options.line_sweep_deg * M_PI / 180;
      const double step = sweep / rows;
      img.fan.pitch = 1.5 * radius * step;
      for (int j = 0; j < rows; ++j) {
        // The turntable turns the object by phi: in the object's frame the sensor turns by -phi.
        const double phi = (j + 0.5) * step - 0.5 * sweep;
        Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
        turn.linear() = Eigen::AngleAxisd(-phi, up).toRotationMatrix();
        turn.translation() = centre - turn.linear() * centre;
        img.fan.profiles.push_back((turn * world_from_sensor).inverse());
      }
      sensor_from_world = img.fan.profiles.front();
    }
    img.camera = Camera(Eigen::Matrix3d::Identity(), sensor_from_world, W, rows);
    img.camera.setName(cam.name());
    castFan(caster, img, options);
    addNoise(img.depth, options, static_cast<std::uint32_t>(v));
    scans.push_back(std::move(img));
    stage.update(static_cast<double>(v + 1) / static_cast<double>(cameras.size()));
  }
  return scans;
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
