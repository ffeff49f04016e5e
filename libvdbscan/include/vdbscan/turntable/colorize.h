// Colours of a reconstructed surface sampled from the photographs that see it.
#pragma once

#include <openvdb/openvdb.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

struct ColorizeOptions {
  /// A view sees a vertex when the segment from the camera centre to the vertex meets no other
  /// part of the mesh closer than `occlusion_margin` (world units) to the vertex. 0 = 1 % of
  /// the mesh's bounding-box diagonal (about a voxel of a 128^3 reconstruction).
  double occlusion_margin = 0;
  /// Views whose direction is within this angle (degrees) of grazing are ignored.
  double max_angle_deg = 80.0;
  /// Colour of vertices that no view sees.
  Color unseen = {128, 128, 128};
  /// Threads, over vertices; any count gives the same colours.
  Parallelism parallelism;

  /// Throws InputError naming the bad field and its value.
  void validate() const;
};

struct ColorizeSummary {
  std::size_t vertices = 0;
  std::size_t unseen_vertices = 0;   ///< no view saw them
  double mean_views_per_vertex = 0;  ///< over seen vertices
  double seconds = 0;                ///< wall time

  /// "12345 vertices, 12 unseen, 4.2 views per seen vertex, 0.3 s".
  std::string briefReport() const;
  /// vertices, unseen_vertices, mean_views_per_vertex, seconds.
  nlohmann::json toJson() const;
};

/// Sets `mesh.colors`: per vertex the average of the images' pixels (bilinear) over the views
/// that see it, weighted by cos^2 of the angle between the vertex normal and the direction to
/// the camera. Normals come from `mesh.normals`, or from the faces when absent. `images` are
/// 8-bit BGR (or grey), one per camera, each of its camera's size (InputError otherwise).
/// Visibility is exact ray casting against the mesh itself. Cancelled when `progress` asks.
void colorizeFromViews(Mesh& mesh, const std::vector<cv::Mat>& images, const CameraSet& cameras,
                       const ColorizeOptions& options = {}, ColorizeSummary* summary = nullptr,
                       Progress* progress = nullptr);

struct GridColorOptions {
  /// A vertex takes the colours of the coloured voxels whose centres lie within this distance
  /// of it, in voxels of the colour grid, in [0.5, 8]. A marching-cubes vertex of a voxel mask
  /// lies half a voxel outside the surface voxels it separates from empty space, so 1.5
  /// reaches its face and edge neighbours.
  double radius_voxels = 1.5;
  /// Colour of vertices with no coloured voxel within the radius.
  Color unseen = {128, 128, 128};
  /// Threads, over vertices; any count gives the same colours.
  Parallelism parallelism;

  /// Throws InputError naming the bad field and its value.
  void validate() const;
};

/// Sets `mesh.colors` from a colour grid (photo-consistency's "color": per surface voxel the
/// mean of the 8-bit RGB of its pixels / 255; vertices in the grid's world frame): per vertex
/// the mean of the voxels within `radius_voxels`, weighted by 1 / (1/4 + d^2) with d the
/// distance in voxels (the nearest dominate, a voxel under the vertex is not averaged away),
/// rounded to 8 bits. `summary->mean_views_per_vertex` is the mean number of voxels used per
/// coloured vertex. InputError for invalid options or a grid with a non-uniform or non-linear
/// transform; Cancelled when `progress` asks.
void colorizeFromGrid(Mesh& mesh, const openvdb::Vec3SGrid& color, const GridColorOptions& options = {},
                      ColorizeSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
