// Simulated camera images of a mesh: silhouettes, depth maps and shaded colour images.
//
// Every renderer samples pixel centres (Camera convention: pixel (i, j) is centred at image
// point (i, j)), with optional n x n supersampling inside each pixel; rays come from
// Camera::ray, so lens distortion is honoured. Rows are rendered in parallel (the options'
// `parallelism`); each pixel depends on nothing but its own rays, so any thread count gives
// the same image bit for bit.
#pragma once

#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/raycaster.h"

namespace vdbscan {

/// A deterministic solid texture: a 3-D checkerboard of two colours whose cells also vary in
/// brightness (a hash of the cell index), so that photo-consistency has something to match.
struct TextureOptions {
  /// Edge of a checker cell, world units; 0 = the object's bounding-box diagonal / 16.
  double cell_size = 0;
  Color color_a = {200, 70, 40};    ///< RGB
  Color color_b = {235, 215, 150};  ///< RGB
  /// Brightness of each cell is scaled by a factor in [1 - variation, 1].
  double variation = 0.3;
  std::uint32_t seed = 1;
};

/// The texture's RGB colour at a world point (cell_size must be > 0 here).
Color textureColor(const Eigen::Vector3d& point_in_world, const TextureOptions& options);

struct SilhouetteOptions {
  /// Samples per pixel along each axis (1 = pixel centre only); a pixel is set (255) when at
  /// least half of its samples hit the mesh. 1..16.
  int supersampling = 1;
  Parallelism parallelism;  ///< threads, over rows
  void validate() const;    ///< InputError naming the bad field
};

struct DepthOptions {
  /// Value of pixels whose ray hits nothing, and of those hitting beyond max_depth.
  double background = 0.0;
  /// Largest depth reported, world units (camera z).
  double max_depth = std::numeric_limits<double>::infinity();
  Parallelism parallelism;  ///< threads, over rows
  void validate() const;
};

struct ColorOptions {
  /// Samples per pixel along each axis, averaged (anti-aliasing). 1..16.
  int supersampling = 1;
  /// Background RGB where no ray hits.
  Color background = {0, 0, 0};
  /// Direction *towards* the light (need not be unit length), in the camera frame when
  /// `light_in_camera` (x right, y down, z forward; the default is above, left and behind
  /// the camera, so every turntable view is lit alike), else in the world frame.
  Eigen::Vector3d light_direction = Eigen::Vector3d(-0.3, -0.5, -1.0);
  bool light_in_camera = true;
  /// Fraction of the albedo seen without direct light, in [0, 1].
  double ambient = 0.25;
  /// Cast shadows from the directional light (one occlusion ray per hit).
  bool shadows = false;
  /// Albedo source: the solid texture when true; else the mesh's vertex colours
  /// (interpolated) when it has them; else `albedo`.
  bool texture = true;
  TextureOptions texture_options;
  Color albedo = {200, 200, 200};  ///< RGB
  Parallelism parallelism;         ///< threads, over rows
  void validate() const;
};

/// Binary silhouette, CV_8UC1, 255 where the mesh is seen, 0 elsewhere. Every renderer throws
/// InputError for invalid options or a camera without an image size, Cancelled when
/// `progress` asks (checked between blocks of rows).
cv::Mat renderSilhouette(const RayCaster& caster, const Camera& camera, const SilhouetteOptions& options = {},
                         Progress* progress = nullptr);

/// Depth map, CV_64FC1: camera-z depth (not distance along the ray) of the closest hit, world
/// units, at each pixel centre; DepthOptions::background where nothing is hit.
cv::Mat renderDepth(const RayCaster& caster, const Camera& camera, const DepthOptions& options = {},
                    Progress* progress = nullptr);

/// Colour image, CV_8UC3 in OpenCV's BGR order: Lambertian shading
/// albedo * (ambient + (1 - ambient) * max(0, n.l)) with the geometric normal turned towards
/// the viewer, optionally shadowed, over a uniform background. When `silhouette` is given it
/// also receives the silhouette of the same samples (what renderSilhouette with the same
/// supersampling gives), at no extra ray cost.
cv::Mat renderColor(const RayCaster& caster, const Camera& camera, const ColorOptions& options = {},
                    cv::Mat* silhouette = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
