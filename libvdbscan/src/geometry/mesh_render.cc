#include "vdbscan/geometry/mesh_render.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "vdbscan/geometry/mesh_ops.h"

namespace vdbscan {

namespace mesh_render_internal {

/// A triangle in the camera frame (centre at the origin) with the cross products of its
/// corners: for a ray direction d, w_k = d . e[k] are its barycentric weights up to a common
/// factor (e[0] = B x C weighs A, e[1] = C x A weighs B, e[2] = A x B weighs C), their sum is
/// d . n with n = (B - A) x (C - A), and the hit lies at camera depth det / (d . n) with
/// det = A . (B x C). A side shared by two triangles gives the same cross product with opposite
/// signs in both (a x b = -(b x a) holds exactly in floating point), so a ray through it
/// cannot miss both: coverage is watertight.
struct CameraTriangle {
  Eigen::Vector3d e[3];
  double det = 0;

  CameraTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    e[0] = b.cross(c);
    e[1] = c.cross(a);
    e[2] = a.cross(b);
    det = a.dot(e[0]);
  }
  /// Depth along `d` (camera z when d.z = 1) where the ray through `d` meets the triangle, or
  /// a non-positive / NaN value when it does not meet it in front of the camera. `w` receives
  /// the three weights.
  double depth(const Eigen::Vector3d& d, double w[3]) const {
    w[0] = d.dot(e[0]);
    w[1] = d.dot(e[1]);
    w[2] = d.dot(e[2]);
    const bool pos = w[0] >= 0 && w[1] >= 0 && w[2] >= 0;
    const bool neg = w[0] <= 0 && w[1] <= 0 && w[2] <= 0;
    const double sum = w[0] + w[1] + w[2];
    if (!(pos || neg) || sum == 0) return -1;
    return det / sum;
  }
};

std::uint8_t toByte(double v) { return static_cast<std::uint8_t>(std::lrint(std::clamp(v, 0.0, 255.0))); }

}  // namespace mesh_render_internal

using namespace mesh_render_internal;

RgbImage renderMeshPreview(const Mesh& mesh, const Camera& camera, const MeshPreviewOptions& options) {
  options.validate();
  const int W = camera.width(), H = camera.height();
  RgbImage out;
  out.width = W;
  out.height = H;
  out.pixels.assign(static_cast<std::size_t>(W) * H, options.background);
  if (mesh.faceCount() == 0 || W <= 0 || H <= 0) return out;
  mesh.validate("preview mesh");
  const std::vector<Eigen::Vector3i> tris = triangleList(mesh);
  std::vector<Eigen::Vector3d> v(mesh.vertices.size());
  const Eigen::Isometry3d& cam_from_world = camera.camFromWorld();
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = cam_from_world * mesh.vertices[i];

  // Each pixel's ray direction (x, y, 1) in the camera frame, and a grid of W x H cells over
  // their (x, y) in which every pixel is filed: a triangle then visits the cells its projection
  // covers. Under distortion the pixels are not evenly spread over the cells, which changes
  // nothing but the cost.
  const std::size_t n_pixels = out.pixels.size();
  std::vector<Eigen::Vector2d> dir(n_pixels);
  Eigen::AlignedBox2d extent;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const Eigen::Vector3d d = camera.pixelToCameraDirection(Eigen::Vector2d(x, y));
      dir[static_cast<std::size_t>(y) * W + x] = d.head<2>() / d.z();
      extent.extend(dir[static_cast<std::size_t>(y) * W + x]);
    }
  const Eigen::Vector2d lo = extent.min();
  const Eigen::Vector2d cell(extent.sizes().x() > 0 ? extent.sizes().x() / W : 1.0,
                             extent.sizes().y() > 0 ? extent.sizes().y() / H : 1.0);
  auto cellX = [&](double x) {
    return std::clamp(static_cast<int>(std::floor((x - lo.x()) / cell.x())), 0, W - 1);
  };
  auto cellY = [&](double y) {
    return std::clamp(static_cast<int>(std::floor((y - lo.y()) / cell.y())), 0, H - 1);
  };
  std::vector<std::uint32_t> cell_begin(n_pixels + 1, 0), cell_pixels(n_pixels);
  std::vector<std::uint32_t> pixel_cell(n_pixels);
  for (std::size_t p = 0; p < n_pixels; ++p) {
    pixel_cell[p] = static_cast<std::uint32_t>(cellY(dir[p].y()) * W + cellX(dir[p].x()));
    ++cell_begin[pixel_cell[p] + 1];
  }
  for (std::size_t c = 0; c < n_pixels; ++c) cell_begin[c + 1] += cell_begin[c];
  {
    std::vector<std::uint32_t> fill(cell_begin.begin(), cell_begin.end() - 1);
    for (std::size_t p = 0; p < n_pixels; ++p)
      cell_pixels[fill[pixel_cell[p]]++] = static_cast<std::uint32_t>(p);
  }

  // The cells each triangle may cover: the box of its projected corners (widened by rounding)
  // when it lies wholly in front of the camera, every cell when it crosses the camera plane.
  struct CellRect {
    int x0, y0, x1, y1;  // inclusive; x0 > x1 when none
  };
  std::vector<CellRect> rect(tris.size(), CellRect{1, 1, 0, 0});
  for (std::size_t f = 0; f < tris.size(); ++f) {
    const Eigen::Vector3d* c[3] = {&v[tris[f][0]], &v[tris[f][1]], &v[tris[f][2]]};
    const int in_front = (c[0]->z() > 0) + (c[1]->z() > 0) + (c[2]->z() > 0);
    if (in_front == 0) continue;
    if (in_front < 3) {
      rect[f] = {0, 0, W - 1, H - 1};
      continue;
    }
    Eigen::AlignedBox2d box;
    for (int k = 0; k < 3; ++k) box.extend(Eigen::Vector2d(c[k]->head<2>() / c[k]->z()));
    const Eigen::Vector2d slack = 1e-12 * (box.min().cwiseAbs() + box.max().cwiseAbs()).array() + 1e-300;
    box.min() -= slack;
    box.max() += slack;
    if (box.max().x() < extent.min().x() || box.min().x() > extent.max().x() ||
        box.max().y() < extent.min().y() || box.min().y() > extent.max().y()) {
      continue;
    }
    rect[f] = {cellX(box.min().x()), cellY(box.min().y()), cellX(box.max().x()), cellY(box.max().y())};
  }

  // Bands of cell rows, each with the triangles that reach it in index order: a band's pixels
  // are written by one task only, and the nearest hit (the first of equally near ones) wins.
  constexpr int kBandRows = 8;
  const int bands = (H + kBandRows - 1) / kBandRows;
  std::vector<std::uint32_t> band_begin(bands + 1, 0);
  for (const CellRect& r : rect) {
    if (r.x0 > r.x1) continue;
    for (int b = r.y0 / kBandRows; b <= r.y1 / kBandRows; ++b) ++band_begin[b + 1];
  }
  for (int b = 0; b < bands; ++b) band_begin[b + 1] += band_begin[b];
  std::vector<std::uint32_t> band_tris(band_begin.back());
  {
    std::vector<std::uint32_t> fill(band_begin.begin(), band_begin.end() - 1);
    for (std::size_t f = 0; f < tris.size(); ++f) {
      const CellRect& r = rect[f];
      if (r.x0 > r.x1) continue;
      for (int b = r.y0 / kBandRows; b <= r.y1 / kBandRows; ++b)
        band_tris[fill[b]++] = static_cast<std::uint32_t>(f);
    }
  }

  std::vector<double> depth(n_pixels, std::numeric_limits<double>::infinity());
  std::vector<std::int32_t> hit(n_pixels, -1);
  parallelFor(0, bands, options.parallelism, {}, [&](std::int64_t b) {
    const int row0 = static_cast<int>(b) * kBandRows, row1 = std::min(H, row0 + kBandRows) - 1;
    for (std::uint32_t i = band_begin[b]; i < band_begin[b + 1]; ++i) {
      const std::uint32_t f = band_tris[i];
      const CameraTriangle t(v[tris[f][0]], v[tris[f][1]], v[tris[f][2]]);
      const CellRect& r = rect[f];
      for (int cy = std::max(r.y0, row0); cy <= std::min(r.y1, row1); ++cy) {
        for (std::uint32_t k = cell_begin[cy * W + r.x0]; k < cell_begin[cy * W + r.x1 + 1]; ++k) {
          const std::uint32_t p = cell_pixels[k];
          double w[3];
          const double s = t.depth(Eigen::Vector3d(dir[p].x(), dir[p].y(), 1.0), w);
          if (s > 0 && s < depth[p]) {
            depth[p] = s;
            hit[p] = static_cast<std::int32_t>(f);
          }
        }
      }
    }
  });

  const bool colored = mesh.hasColors();
  parallelForChunks(0, static_cast<std::int64_t>(n_pixels), 4096, options.parallelism, {},
                    [&](std::int64_t begin, std::int64_t end) {
                      for (std::int64_t p = begin; p < end; ++p) {
                        if (hit[p] < 0) continue;
                        const Eigen::Vector3i& tri = tris[hit[p]];
                        const Eigen::Vector3d& a = v[tri[0]];
                        const CameraTriangle t(a, v[tri[1]], v[tri[2]]);
                        const Eigen::Vector3d d(dir[p].x(), dir[p].y(), 1.0);
                        double w[3];
                        t.depth(d, w);
                        const double sum = w[0] + w[1] + w[2];
                        const double u = w[1] / sum, vv = w[2] / sum;
                        Eigen::Vector3d rgb(170, 170, 170);
                        if (colored) {
                          auto c = [&](int i) {
                            return Eigen::Vector3d(mesh.colors[i][0], mesh.colors[i][1], mesh.colors[i][2]);
                          };
                          rgb = (1 - u - vv) * c(tri[0]) + u * c(tri[1]) + vv * c(tri[2]);
                        }
                        const Eigen::Vector3d n = triangleUnitNormal(a, v[tri[1]], v[tri[2]]);
                        const double shade = 0.35 + 0.65 * std::abs(n.dot(d.normalized()));
                        rgb *= colored ? std::min(1.0, 0.6 + 0.4 * shade) : shade;
                        out.pixels[p] = {toByte(rgb[0]), toByte(rgb[1]), toByte(rgb[2])};
                      }
                    });
  return out;
}

}  // namespace vdbscan
