#include "vdbscan/synth/render.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {

void checkSupersampling(int n, const char* who) {
  if (n < 1 || n > 16) {
    throw InputError(std::string(who) + ": supersampling must be in 1..16, got " + std::to_string(n));
  }
}

void checkCamera(const Camera& camera) {
  if (camera.width() <= 0 || camera.height() <= 0) {
    throw InputError("render: camera '" + camera.name() + "' has no image size (" +
                     std::to_string(camera.width()) + " x " + std::to_string(camera.height()) + ")");
  }
}

/// Calls row(y) for every image row, in parallel over blocks of rows unless serial, and
/// reports progress (and checks for cancellation) once per block.
template <typename RowFn>
void forEachRow(int height, const Parallelism& parallelism, Progress* progress, const std::string& stage_name,
                const RowFn& row) {
  ProgressStage stage(progress, stage_name);
  constexpr int kRowsPerBlock = 8;
  parallelForChunks(0, height, kRowsPerBlock, parallelism, {progress},
                    [&](std::int64_t begin, std::int64_t end) {
                      for (int y = int(begin); y < int(end); ++y) row(y);
                    });
}

/// Offset of sample k of n inside a pixel, in pixels from its centre.
double subOffset(int k, int n) { return (k + 0.5) / n - 0.5; }

std::uint64_t mix(std::uint64_t x) {  // splitmix64's finaliser
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace

Color textureColor(const Eigen::Vector3d& p, const TextureOptions& o) {
  const auto ix = static_cast<std::int64_t>(std::floor(p.x() / o.cell_size));
  const auto iy = static_cast<std::int64_t>(std::floor(p.y() / o.cell_size));
  const auto iz = static_cast<std::int64_t>(std::floor(p.z() / o.cell_size));
  const Color& base = ((ix + iy + iz) & 1) ? o.color_b : o.color_a;
  std::uint64_t h = mix(o.seed);
  h = mix(h ^ static_cast<std::uint64_t>(ix));
  h = mix(h ^ static_cast<std::uint64_t>(iy));
  h = mix(h ^ static_cast<std::uint64_t>(iz));
  const double unit = static_cast<double>(h >> 11) * 0x1.0p-53;  // [0, 1)
  const double factor = 1.0 - o.variation * unit;
  Color c;
  for (int k = 0; k < 3; ++k) c[k] = static_cast<std::uint8_t>(std::lround(base[k] * factor));
  return c;
}

void SilhouetteOptions::validate() const { checkSupersampling(supersampling, "silhouette options"); }

void DepthOptions::validate() const {
  if (!(max_depth > 0)) throw InputError("depth options: max_depth must be positive");
}

void ColorOptions::validate() const {
  checkSupersampling(supersampling, "colour options");
  if (!(ambient >= 0 && ambient <= 1)) throw InputError("colour options: ambient must be in [0, 1]");
  if (!(light_direction.norm() > 0) || !light_direction.allFinite()) {
    throw InputError("colour options: light_direction must be a non-zero vector");
  }
  if (texture && !(texture_options.cell_size >= 0)) {
    throw InputError("colour options: texture cell_size must be >= 0 (0 = automatic)");
  }
  if (!(texture_options.variation >= 0 && texture_options.variation <= 1)) {
    throw InputError("colour options: texture variation must be in [0, 1]");
  }
}

cv::Mat renderSilhouette(const RayCaster& caster, const Camera& camera, const SilhouetteOptions& options,
                         Progress* progress) {
  options.validate();
  checkCamera(camera);
  const int n = options.supersampling;
  const int needed = (n * n + 1) / 2;
  cv::Mat image(camera.height(), camera.width(), CV_8UC1, cv::Scalar(0));
  forEachRow(camera.height(), options.parallelism, progress, "silhouette", [&](int y) {
    auto* out = image.ptr<std::uint8_t>(y);
    for (int x = 0; x < camera.width(); ++x) {
      int hits = 0;
      for (int sy = 0; sy < n && hits < needed; ++sy) {
        for (int sx = 0; sx < n && hits < needed; ++sx) {
          const Ray ray = camera.ray(Eigen::Vector2d(x + subOffset(sx, n), y + subOffset(sy, n)));
          if (caster.occluded(ray)) ++hits;
        }
      }
      out[x] = hits >= needed ? 255 : 0;
    }
  });
  return image;
}

cv::Mat renderDepth(const RayCaster& caster, const Camera& camera, const DepthOptions& options,
                    Progress* progress) {
  options.validate();
  checkCamera(camera);
  cv::Mat image(camera.height(), camera.width(), CV_64FC1, cv::Scalar(options.background));
  const Eigen::Vector3d axis = camera.viewDirection();
  forEachRow(camera.height(), options.parallelism, progress, "depth", [&](int y) {
    auto* out = image.ptr<double>(y);
    RayHit hit;
    for (int x = 0; x < camera.width(); ++x) {
      const Ray ray = camera.ray(Eigen::Vector2d(x, y));
      if (!caster.intersect(ray, &hit)) continue;
      // Camera z of the hit: the ray leaves the centre, so z = t * (direction . axis).
      const double depth = hit.t * ray.direction.dot(axis);
      if (depth <= options.max_depth) out[x] = depth;
    }
  });
  return image;
}

cv::Mat renderColor(const RayCaster& caster, const Camera& camera, const ColorOptions& options,
                    cv::Mat* silhouette, Progress* progress) {
  options.validate();
  checkCamera(camera);
  TextureOptions texture = options.texture_options;
  if (texture.cell_size == 0) texture.cell_size = caster.bounds().diagonal().norm() / 16.0;
  if (!(texture.cell_size > 0)) texture.cell_size = 1.0;  // a degenerate (flat) mesh
  const Eigen::Vector3d light =
      (options.light_in_camera
           ? Eigen::Vector3d(camera.camFromWorld().linear().transpose() * options.light_direction)
           : options.light_direction)
          .normalized();
  const Mesh& mesh = caster.mesh();
  const bool vertex_colors = !options.texture && mesh.hasColors();
  const int n = options.supersampling;
  const double shadow_eps = 1e-7 * caster.bounds().diagonal().norm();
  const int needed = (n * n + 1) / 2;
  cv::Mat image(camera.height(), camera.width(), CV_8UC3);
  cv::Mat mask;
  if (silhouette) mask.create(camera.height(), camera.width(), CV_8UC1);
  forEachRow(camera.height(), options.parallelism, progress, "colour", [&](int y) {
    auto* out = image.ptr<cv::Vec3b>(y);
    auto* mask_row = silhouette ? mask.ptr<std::uint8_t>(y) : nullptr;
    RayHit hit;
    for (int x = 0; x < camera.width(); ++x) {
      double rgb[3] = {0, 0, 0};
      int hits = 0;
      for (int sy = 0; sy < n; ++sy) {
        for (int sx = 0; sx < n; ++sx) {
          const Ray ray = camera.ray(Eigen::Vector2d(x + subOffset(sx, n), y + subOffset(sy, n)));
          if (!caster.intersect(ray, &hit)) {
            for (int k = 0; k < 3; ++k) rgb[k] += options.background[k];
            continue;
          }
          ++hits;
          const Eigen::Vector3d normal =
              hit.frontFacing(ray.direction) ? hit.normal : Eigen::Vector3d(-hit.normal);
          double lit = std::max(0.0, normal.dot(light));
          if (lit > 0 && options.shadows && caster.occluded(Ray{hit.point, light}, shadow_eps)) lit = 0;
          const double shade = options.ambient + (1.0 - options.ambient) * lit;
          double albedo[3];
          if (options.texture) {
            const Color c = textureColor(hit.point, texture);
            for (int k = 0; k < 3; ++k) albedo[k] = c[k];
          } else if (vertex_colors) {
            const auto& tri = mesh.triangles[hit.triangle];
            const double w0 = 1.0 - hit.u - hit.v;
            for (int k = 0; k < 3; ++k) {
              albedo[k] = w0 * mesh.colors[tri[0]][k] + hit.u * mesh.colors[tri[1]][k] +
                          hit.v * mesh.colors[tri[2]][k];
            }
          } else {
            for (int k = 0; k < 3; ++k) albedo[k] = options.albedo[k];
          }
          for (int k = 0; k < 3; ++k) rgb[k] += albedo[k] * shade;
        }
      }
      if (mask_row) mask_row[x] = hits >= needed ? 255 : 0;
      cv::Vec3b& px = out[x];
      for (int k = 0; k < 3; ++k) {
        const long v = std::lround(rgb[k] / (n * n));
        px[2 - k] = static_cast<std::uint8_t>(std::clamp(v, 0L, 255L));  // RGB -> BGR
      }
    }
  });
  if (silhouette) *silhouette = mask;
  return image;
}

}  // namespace vdbscan
