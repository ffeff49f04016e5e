#include "vdbscan/turntable/colorize.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/raycaster.h"

namespace vdbscan {

namespace {

Eigen::Vector3d sampleBilinear(const cv::Mat& image, double u, double v) {
  // Pixel centres at integer coordinates (Camera convention); clamp at the border.
  const double x = std::clamp(u, 0.0, image.cols - 1.0), y = std::clamp(v, 0.0, image.rows - 1.0);
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const int x1 = std::min(x0 + 1, image.cols - 1), y1 = std::min(y0 + 1, image.rows - 1);
  const double fx = x - x0, fy = y - y0;
  auto px = [&](int r, int c) -> Eigen::Vector3d {
    if (image.channels() == 1) {
      const double g = image.at<std::uint8_t>(r, c);
      return {g, g, g};
    }
    const cv::Vec3b& b = image.at<cv::Vec3b>(r, c);
    return {double(b[2]), double(b[1]), double(b[0])};  // BGR -> RGB
  };
  return (1 - fy) * ((1 - fx) * px(y0, x0) + fx * px(y0, x1)) +
         fy * ((1 - fx) * px(y1, x0) + fx * px(y1, x1));
}

}  // namespace

void ColorizeOptions::validate() const {
  if (!(occlusion_margin >= 0) || !std::isfinite(occlusion_margin)) {
    throw InputError("colorize: occlusion_margin must be >= 0 (0 = automatic), got " +
                     std::to_string(occlusion_margin));
  }
  if (!(max_angle_deg >= 0 && max_angle_deg <= 90)) {
    throw InputError("colorize: max_angle_deg must be in [0, 90], got " + std::to_string(max_angle_deg));
  }
}

std::string ColorizeSummary::briefReport() const {
  std::ostringstream s;
  s << vertices << " vertices, " << unseen_vertices << " unseen, " << mean_views_per_vertex
    << " views per seen vertex, " << seconds << " s";
  return s.str();
}

nlohmann::json ColorizeSummary::toJson() const {
  return {{"vertices", vertices},
          {"unseen_vertices", unseen_vertices},
          {"mean_views_per_vertex", mean_views_per_vertex},
          {"seconds", seconds}};
}

void colorizeFromViews(Mesh& mesh, const std::vector<cv::Mat>& images, const CameraSet& cameras,
                       const ColorizeOptions& options, ColorizeSummary* summary, Progress* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  if (images.size() != cameras.size()) {
    throw InputError("colorize: " + std::to_string(images.size()) + " images but " +
                     std::to_string(cameras.size()) + " cameras");
  }
  for (std::size_t i = 0; i < images.size(); ++i) {
    const cv::Mat& im = images[i];
    if (im.empty() || im.depth() != CV_8U || (im.channels() != 1 && im.channels() != 3)) {
      throw InputError("colorize: image of view " + cameras[i].name() + " is not 8-bit grey or BGR");
    }
    if (im.cols != cameras[i].width() || im.rows != cameras[i].height()) {
      throw InputError("colorize: image of view " + cameras[i].name() + " is " + std::to_string(im.cols) +
                       "x" + std::to_string(im.rows) + " but its camera is " +
                       std::to_string(cameras[i].width()) + "x" + std::to_string(cameras[i].height()));
    }
  }
  ColorizeSummary local;
  local.vertices = mesh.vertices.size();
  mesh.colors.assign(mesh.vertices.size(), options.unseen);
  auto finish = [&] {
    local.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (summary) *summary = local;
  };
  if (mesh.faceCount() == 0 || cameras.empty()) {
    local.unseen_vertices = mesh.vertices.size();
    finish();
    return;
  }
  const std::vector<Eigen::Vector3f> normals = mesh.hasNormals() ? mesh.normals : faceAveragedNormals(mesh);
  const RayCaster caster(mesh);
  const double margin =
      options.occlusion_margin > 0 ? options.occlusion_margin : 0.01 * caster.bounds().diagonal().norm();
  const double min_cos = std::cos(options.max_angle_deg * M_PI / 180.0);
  std::vector<Eigen::Vector3d> centers;
  for (const auto& c : cameras) centers.push_back(c.center());

  std::atomic<std::size_t> unseen{0}, view_sum{0};
  const std::size_t n = mesh.vertices.size();
  parallelForChunks(0, static_cast<std::int64_t>(n), 1024, options.parallelism, {progress},
                    [&](std::int64_t lo, std::int64_t hi) {
                      for (std::size_t i = std::size_t(lo); i != std::size_t(hi); ++i) {
                        const Eigen::Vector3d x = mesh.vertices[i];
                        const Eigen::Vector3d normal = normals[i].cast<double>();
                        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
                        double weight = 0;
                        int views = 0;
                        for (std::size_t v = 0; v < cameras.size(); ++v) {
                          Eigen::Vector3d to_cam = centers[v] - x;
                          const double dist = to_cam.norm();
                          if (dist <= margin) continue;
                          to_cam /= dist;
                          const double c = normal.dot(to_cam);
                          if (c < min_cos) continue;
                          Eigen::Vector2d pix;
                          if (!cameras[v].project(x, &pix) || !cameras[v].inImage(pix)) continue;
                          // Cast from the vertex towards the camera, starting past the vertex's own surface.
                          if (caster.occluded(Ray{x, to_cam}, margin, dist)) continue;
                          const double w = c * c;
                          sum += w * sampleBilinear(images[v], pix.x(), pix.y());
                          weight += w;
                          ++views;
                        }
                        if (weight > 0) {
                          const Eigen::Vector3d rgb = sum / weight;
                          mesh.colors[i] = {
                              static_cast<std::uint8_t>(std::lround(std::clamp(rgb[0], 0.0, 255.0))),
                              static_cast<std::uint8_t>(std::lround(std::clamp(rgb[1], 0.0, 255.0))),
                              static_cast<std::uint8_t>(std::lround(std::clamp(rgb[2], 0.0, 255.0)))};
                          view_sum += views;
                        } else {
                          ++unseen;
                        }
                      }
                    });
  local.unseen_vertices = unseen;
  const std::size_t seen = n - local.unseen_vertices;
  local.mean_views_per_vertex = seen ? double(view_sum) / double(seen) : 0.0;
  finish();
}

void GridColorOptions::validate() const {
  if (!(radius_voxels >= 0.5 && radius_voxels <= 8)) {
    throw InputError("colorize: radius_voxels must be in [0.5, 8], got " + std::to_string(radius_voxels));
  }
}

void colorizeFromGrid(Mesh& mesh, const openvdb::Vec3SGrid& color, const GridColorOptions& options,
                      ColorizeSummary* summary, Progress* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  if (!color.transform().isLinear() || !color.hasUniformVoxels()) {
    throw InputError("colorize: the colour grid \"" + color.getName() +
                     "\" needs a linear transform with cubic voxels");
  }
  ColorizeSummary local;
  local.vertices = mesh.vertices.size();
  mesh.colors.assign(mesh.vertices.size(), options.unseen);
  const double r = options.radius_voxels, r2 = r * r;
  const int reach = static_cast<int>(std::ceil(r));
  std::atomic<std::size_t> unseen{0}, used_sum{0};
  parallelForChunks(0, static_cast<std::int64_t>(mesh.vertices.size()), 4096, options.parallelism, {progress},
                    [&](std::int64_t lo, std::int64_t hi) {
                      auto acc = color.getConstAccessor();  // one accessor per chunk, never shared
                      std::size_t chunk_unseen = 0, chunk_used = 0;
                      for (std::int64_t i = lo; i < hi; ++i) {
                        const Eigen::Vector3d& x = mesh.vertices[std::size_t(i)];
                        const openvdb::Vec3d p = color.worldToIndex(openvdb::Vec3d(x.x(), x.y(), x.z()));
                        const openvdb::Coord c0 = openvdb::Coord::round(p);
                        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
                        double weight = 0;
                        int used = 0;
                        for (int dx = -reach; dx <= reach; ++dx) {
                          for (int dy = -reach; dy <= reach; ++dy) {
                            for (int dz = -reach; dz <= reach; ++dz) {
                              const openvdb::Coord c = c0.offsetBy(dx, dy, dz);
                              const double d2 = (openvdb::Vec3d(c.x(), c.y(), c.z()) - p).lengthSqr();
                              if (d2 > r2) continue;
                              openvdb::Vec3s v;
                              if (!acc.probeValue(c, v)) continue;
                              const double w = 1.0 / (0.25 + d2);
                              sum += w * Eigen::Vector3d(v.x(), v.y(), v.z());
                              weight += w;
                              ++used;
                            }
                          }
                        }
                        if (used == 0) {
                          ++chunk_unseen;
                          continue;
                        }
                        const Eigen::Vector3d rgb = 255.0 * sum / weight;
                        mesh.colors[std::size_t(i)] = {
                            static_cast<std::uint8_t>(std::lround(std::clamp(rgb[0], 0.0, 255.0))),
                            static_cast<std::uint8_t>(std::lround(std::clamp(rgb[1], 0.0, 255.0))),
                            static_cast<std::uint8_t>(std::lround(std::clamp(rgb[2], 0.0, 255.0)))};
                        chunk_used += std::size_t(used);
                      }
                      unseen += chunk_unseen;
                      used_sum += chunk_used;
                    });
  local.unseen_vertices = unseen;
  const std::size_t seen = local.vertices - local.unseen_vertices;
  local.mean_views_per_vertex = seen ? double(used_sum) / double(seen) : 0.0;
  local.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = local;
}

}  // namespace vdbscan
