#include "vdbscan/synth/turntable.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/render.h"

namespace vdbscan {

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Maps a render's progress onto [from, to] of the parent stage; the render's own begin/end
/// are swallowed so the parent's bar stays one stage, and cancellation passes through.
class SubProgress : public Progress {
 public:
  SubProgress(Progress* parent, double from, double to) : parent_(parent), from_(from), to_(to) {}
  bool update(double fraction) override {
    if (!parent_) return true;
    return parent_->update(from_ + (to_ - from_) * std::clamp(fraction, 0.0, 1.0));
  }

 private:
  Progress* parent_;
  double from_, to_;
};

std::string viewName(int k, int views) {
  const std::size_t digits = std::max<std::size_t>(3, std::to_string(views - 1).size());
  const std::string number = std::to_string(k);
  return "view_" + std::string(digits - std::min(digits, number.size()), '0') + number;
}

/// Two unit horizontal axes (e1, e2) with e1 x e2 = up.
void horizontalAxes(const Eigen::Vector3d& up, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  int axis = 0;
  up.cwiseAbs().maxCoeff(&axis);
  // The world axis after `up`'s closest one, cyclically (z -> x, x -> y, y -> z), keeps the
  // frame right-handed for the three axis-aligned cases.
  const Eigen::Vector3d a = Eigen::Vector3d::Unit((axis + 1) % 3);
  *e1 = (a - a.dot(up) * up).normalized();
  *e2 = up.cross(*e1);
}

struct Ring {
  Eigen::Vector3d center;
  double radius = 0;  ///< bounding sphere about `center`
};

Ring boundingSphere(const Mesh& scene) {
  Ring ring;
  ring.center = scene.bounds().center();
  for (const auto& v : scene.vertices) ring.radius = std::max(ring.radius, (v - ring.center).norm());
  return ring;
}

double ringDistance(const TurntableOptions& o, const Ring& ring) {
  if (o.distance > 0) return o.distance;
  // tan of the half field of view the sphere may fill, along the narrower image direction. Away
  // from the principal point (a cropped sensor) a small angle covers more pixels, by up to
  // 1 + |n|^2 at the normalised image position n of the image centre.
  const double nx = -o.principal_offset.x() / o.focal_px,
               ny = -o.principal_offset.y() / (o.aspect * o.focal_px);
  const double stretch = 1.0 + nx * nx + ny * ny;
  const double tan_half =
      o.fill * 0.5 * std::min(o.width / o.focal_px, o.height / (o.aspect * o.focal_px)) / stretch;
  return ring.radius * std::sqrt(1.0 + 1.0 / (tan_half * tan_half));
}

Mesh scaledScene(const Mesh& scene, double scale) {
  Mesh out;
  out.vertices = scene.vertices;
  out.triangles = scene.triangles;
  out.quads = scene.quads;
  out.colors = scene.colors;
  out.validate("turntable scene");
  out.triangulate();
  if (out.triangles.empty()) throw InputError("turntable scene: the mesh has no faces");
  if (scale != 1.0) {
    for (auto& v : out.vertices) v *= scale;
  }
  return out;
}

CameraSet ringCameras(const TurntableOptions& o, const Ring& ring, double distance) {
  const Eigen::Vector3d up = o.up.normalized();
  Eigen::Vector3d e1, e2;
  horizontalAxes(up, &e1, &e2);
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = o.focal_px;
  K(1, 1) = o.aspect * o.focal_px;
  K(0, 1) = o.skew * o.focal_px;
  // Pixel centres run from 0 to width-1 (camera.h), so the image centre is (width-1)/2.
  const Eigen::Vector2d image_centre(0.5 * (o.width - 1), 0.5 * (o.height - 1));
  K(0, 2) = image_centre.x() + o.principal_offset.x();
  K(1, 2) = image_centre.y() + o.principal_offset.y();
  const double el = o.elevation_deg * kPi / 180.0;
  CameraSet cameras;
  for (int k = 0; k < o.views; ++k) {
    const double az = (o.start_azimuth_deg + 360.0 * k / o.views) * kPi / 180.0;
    const Eigen::Vector3d centre =
        ring.center + distance * (std::cos(el) * (std::cos(az) * e1 + std::sin(az) * e2) + std::sin(el) * up);
    Camera camera = Camera::lookAt(centre, ring.center, up, K, o.width, o.height, o.distortion);
    // Turn the camera about its centre so that the object centre lands on `aim` rather than on
    // the principal point: the minimal rotation taking the optical axis to the aim's ray.
    Eigen::Vector2d aim = image_centre;
    if (o.off_frame_every > 0 && k % o.off_frame_every == 0)
      aim += o.off_frame_shift.cwiseProduct(Eigen::Vector2d(o.width, o.height));
    Eigen::Vector2d undistorted = aim;
    if (!o.distortion.isZero()) {
      const Eigen::Vector3d n = K.inverse() * Eigen::Vector3d(aim.x(), aim.y(), 1.0);
      const Eigen::Vector2d u = o.distortion.undistort(n.head<2>());
      undistorted = (K * Eigen::Vector3d(u.x(), u.y(), 1.0)).head<2>();
    }
    const Eigen::Vector3d ray = K.inverse() * Eigen::Vector3d(undistorted.x(), undistorted.y(), 1.0);
    const Eigen::Matrix3d turn =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), ray.normalized()).toRotationMatrix();
    if (!turn.isIdentity(0)) {
      Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
      cam_from_world.linear() = turn * camera.camFromWorld().linear();
      cam_from_world.translation() = -(cam_from_world.linear() * centre);
      camera.setCamFromWorld(cam_from_world);
    }
    camera.setName(viewName(k, o.views));
    cameras.push_back(std::move(camera));
  }
  return cameras;
}

void checkCamerasOutside(const CameraSet& cameras, const RayCaster& caster, double distance) {
  for (const auto& cam : cameras) {
    if (caster.contains(cam.center())) {
      std::ostringstream ss;
      ss << "turntable: camera " << cam.name() << " at distance " << distance
         << " from the object centre is inside the object; use a larger --distance (or 0 for automatic)";
      throw InputError(ss.str());
    }
  }
}

bool touchesBorder(const cv::Mat& mask) {
  const int w = mask.cols, h = mask.rows;
  for (int x = 0; x < w; ++x) {
    if (mask.at<std::uint8_t>(0, x) || mask.at<std::uint8_t>(h - 1, x)) return true;
  }
  for (int y = 0; y < h; ++y) {
    if (mask.at<std::uint8_t>(y, 0) || mask.at<std::uint8_t>(y, w - 1)) return true;
  }
  return false;
}

/// The cameras as a structure-from-motion upgrade writes them: P = s K [R | t] per line, with
/// a scale of its own in each view and the sign flipped in every other one, so that a reader
/// that assumes a normalised P (K(2,2) = 1, positive depth) gets them wrong.
std::string projectionMatricesText(const CameraSet& cameras) {
  std::ostringstream out;
  out << "# " << cameras.size()
      << " cameras, one 3x4 projection matrix per line (row by row), in image order; each P = s K [R | t]"
         " with its own scale s\n";
  out.precision(17);
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    const double s = (k % 2 ? -1.0 : 1.0) * (1.0 + static_cast<double>(k)) / cameras[k].fx();
    const Matrix34d P = s * cameras[k].projectionMatrix();
    for (int i = 0; i < 12; ++i) out << (i ? " " : "") << P(i / 4, i % 4);
    out << "\n";
  }
  return out.str();
}

nlohmann::json optionsJson(const TurntableOptions& o, double distance) {
  nlohmann::json j;
  j["views"] = o.views;
  j["width"] = o.width;
  j["height"] = o.height;
  j["focal_px"] = o.focal_px;
  j["distance"] = distance;
  j["distance_automatic"] = o.distance == 0;
  j["fill"] = o.fill;
  j["elevation_deg"] = o.elevation_deg;
  j["start_azimuth_deg"] = o.start_azimuth_deg;
  j["up"] = {o.up.x(), o.up.y(), o.up.z()};
  j["distortion"] = {{"k1", o.distortion.k1},
                     {"k2", o.distortion.k2},
                     {"p1", o.distortion.p1},
                     {"p2", o.distortion.p2},
                     {"k3", o.distortion.k3}};
  j["object_scale"] = o.object_scale;
  j["background_rgb"] = {o.background[0], o.background[1], o.background[2]};
  j["texture"] = o.texture;
  j["supersampling"] = o.supersampling;
  j["shadows"] = o.shadows;
  j["aspect"] = o.aspect;
  j["skew"] = o.skew;
  j["principal_offset"] = {o.principal_offset.x(), o.principal_offset.y()};
  j["off_frame_every"] = o.off_frame_every;
  j["off_frame_shift"] = {o.off_frame_shift.x(), o.off_frame_shift.y()};
  j["projection_matrices"] = o.projection_matrices;
  return j;
}

}  // namespace

void TurntableOptions::validate() const {
  auto bad = [](const std::string& what) { throw InputError("turntable options: " + what); };
  if (views < 1 || views > 3600) bad("views must be in 1..3600, got " + std::to_string(views));
  if (width < 1 || height < 1 || width > 16384 || height > 16384) {
    bad("image size must be in 1..16384 pixels, got " + std::to_string(width) + " x " +
        std::to_string(height));
  }
  if (!(focal_px > 0) || !std::isfinite(focal_px)) bad("focal length must be positive (pixels)");
  if (!(distance >= 0) || !std::isfinite(distance)) bad("distance must be >= 0 (0 = automatic)");
  if (!(fill > 0 && fill <= 1)) bad("fill must be in (0, 1]");
  if (!(std::abs(elevation_deg) < 89)) bad("elevation must be within (-89, 89) degrees");
  if (!std::isfinite(start_azimuth_deg)) bad("start azimuth must be finite");
  if (!(up.norm() > 0) || !up.allFinite()) bad("up must be a non-zero vector");
  if (!(object_scale > 0) || !std::isfinite(object_scale)) bad("object scale must be positive");
  if (supersampling < 1 || supersampling > 16) bad("supersampling must be in 1..16");
  if (!(aspect > 0) || !std::isfinite(aspect)) bad("aspect (fy / fx) must be positive");
  if (!std::isfinite(skew)) bad("skew must be finite");
  if (!principal_offset.allFinite()) bad("principal point offset must be finite");
  if (off_frame_every < 0) bad("off-frame period must be >= 0 (0 = none)");
  if (!off_frame_shift.allFinite()) bad("off-frame shift must be finite");
  if (projection_matrices && !distortion.isZero())
    bad("projection matrices cannot hold lens distortion; write cameras.json (no --projection-matrices)");
}

CameraSet turntableCameras(const TurntableOptions& options, const Mesh& scene) {
  options.validate();
  const Mesh scaled = scaledScene(scene, options.object_scale);
  const Ring ring = boundingSphere(scaled);
  const double distance = ringDistance(options, ring);
  CameraSet cameras = ringCameras(options, ring, distance);
  checkCamerasOutside(cameras, RayCaster(scaled), distance);
  return cameras;
}

std::string TurntableSummary::briefReport() const {
  std::ostringstream line;
  line << "wrote " << views << " views of '" << scene << "' (" << triangles << " triangles) to " << folder
       << ": " << views << " images, " << views << " masks, "
       << std::filesystem::path(cameras_file).filename().string() << ", ground_truth.ply, manifest.json";
  return line.str();
}

nlohmann::json TurntableSummary::toJson() const {
  return {{"views", views},
          {"triangles", triangles},
          {"distance", distance},
          {"min_coverage", min_coverage},
          {"max_coverage", max_coverage},
          {"views_touching_border", views_touching_border},
          {"seconds", seconds}};
}

TurntableSummary writeTurntable(const Mesh& scene, const TurntableOptions& options,
                                const std::string& out_dir, Progress* progress) {
  const auto start = std::chrono::steady_clock::now();
  options.validate();
  const Mesh scaled = scaledScene(scene, options.object_scale);
  const Ring ring = boundingSphere(scaled);
  const double distance = ringDistance(options, ring);
  const CameraSet cameras = ringCameras(options, ring, distance);
  const RayCaster caster(scaled);
  checkCamerasOutside(cameras, caster, distance);

  namespace fs = std::filesystem;
  const std::string masks_dir = (fs::path(out_dir) / "masks").string();
  makeDirectories(masks_dir);

  TurntableSummary summary;
  summary.views = options.views;
  summary.scene = options.scene_name;
  summary.folder = out_dir;
  summary.distance = distance;
  summary.triangles = scaled.triangles.size();
  summary.min_coverage = 1.0;

  ColorOptions color;
  color.supersampling = options.supersampling;
  color.background = options.background;
  color.texture = options.texture;
  color.shadows = options.shadows;
  color.parallelism = options.parallelism;

  {
    ProgressStage stage(progress, "rendering views");
    for (int k = 0; k < options.views; ++k) {
      const Camera& cam = cameras[k];
      const double n = options.views;
      SubProgress view_progress(progress, k / n, (k + 1) / n);
      // One pass gives both: the mask is the majority vote of the colour image's samples.
      cv::Mat mask;
      const cv::Mat image = renderColor(caster, cam, color, &mask, &view_progress);
      const std::string image_path = (fs::path(out_dir) / (cam.name() + ".png")).string();
      const std::string mask_path = (fs::path(masks_dir) / (cam.name() + ".png")).string();
      writeImage(image_path, image);
      writeImage(mask_path, mask);
      summary.images.push_back(image_path);
      summary.masks.push_back(mask_path);
      const double coverage = static_cast<double>(cv::countNonZero(mask)) / (mask.rows * mask.cols);
      summary.min_coverage = std::min(summary.min_coverage, coverage);
      summary.max_coverage = std::max(summary.max_coverage, coverage);
      if (touchesBorder(mask)) ++summary.views_touching_border;
      stage.update(static_cast<double>(k + 1) / options.views);
    }
  }

  if (options.projection_matrices) {
    summary.cameras_file = (fs::path(out_dir) / "projections.txt").string();
    writeTextAtomically(summary.cameras_file, projectionMatricesText(cameras));
  } else {
    summary.cameras_file = (fs::path(out_dir) / "cameras.json").string();
    writeCamerasJson(summary.cameras_file, cameras, options.units);
  }
  summary.ground_truth = (fs::path(out_dir) / "ground_truth.ply").string();
  // Double-precision vertices: the ground truth must be exactly what was rendered.
  MeshWriteOptions exact;
  exact.double_precision = true;
  writeMesh(summary.ground_truth, scaled, exact);

  nlohmann::json manifest;
  manifest["format"] = "vdbscan-turntable";
  manifest["version"] = 1;
  manifest["scene"] = options.scene_name;
  manifest["units"] = options.units;
  manifest["views"] = options.views;
  manifest["image_size"] = {options.width, options.height};
  manifest["options"] = optionsJson(options, distance);
  const Eigen::AlignedBox3d box = scaled.bounds();
  manifest["ground_truth"] = {{"file", "ground_truth.ply"},
                              {"vertices", scaled.vertices.size()},
                              {"triangles", scaled.triangles.size()},
                              {"bounds_min", {box.min().x(), box.min().y(), box.min().z()}},
                              {"bounds_max", {box.max().x(), box.max().y(), box.max().z()}},
                              {"turntable_center", {ring.center.x(), ring.center.y(), ring.center.z()}},
                              {"bounding_radius", ring.radius}};
  // The turntable plane the object stands on: through its lowest point along `up`, normal up
  // (io/dataset.h reads it as Dataset::support_plane).
  {
    const Eigen::Vector3d up = options.up.normalized();
    double lowest = std::numeric_limits<double>::infinity();
    for (const auto& v : scaled.vertices) lowest = std::min(lowest, up.dot(v));
    manifest["support_plane"] = {{"normal", {up.x(), up.y(), up.z()}}, {"offset", -lowest}};
  }
  nlohmann::json images = nlohmann::json::array(), masks = nlohmann::json::array();
  for (const auto& cam : cameras) {
    images.push_back(cam.name() + ".png");
    masks.push_back("masks/" + cam.name() + ".png");
  }
  manifest["files"] = {
      {"images", images}, {"masks", masks}, {"cameras", fs::path(summary.cameras_file).filename().string()}};
  manifest["coverage"] = {{"min", summary.min_coverage}, {"max", summary.max_coverage}};
  manifest["views_touching_border"] = summary.views_touching_border;
  summary.manifest = (fs::path(out_dir) / "manifest.json").string();
  writeTextAtomically(summary.manifest, manifest.dump(2) + "\n");
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace vdbscan
