// Simulated turntable data sets: one camera on a ring around the object (equivalently, the
// object on a turntable in front of a fixed camera), rendering colour images and exact
// silhouette masks, written as the data-set folder of CLI.md that every pipeline reads.
//
// Frames: the turntable axis is `up` through the centre of the object's bounding box; view k
// sits at azimuth start_azimuth_deg + 360 k / views (counter-clockwise seen from above), at
// `elevation_deg` above the plane through the centre, and looks at the centre with the
// image's up direction along `up`.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

struct TurntableOptions {
  int views = 36;         ///< cameras on the ring, 1..3600
  int width = 640;        ///< image width, pixels
  int height = 480;       ///< image height, pixels
  double focal_px = 800;  ///< focal length fx = fy, pixels; principal point at the centre
  /// Camera centre to object centre, world units; 0 = automatic: the closest distance at
  /// which the object's bounding sphere fits inside `fill` of the smaller image half-size
  /// from every view, so the object is fully in view.
  double distance = 0;
  double fill = 0.85;            ///< for distance = 0: fraction of the half-size used, (0, 1]
  double elevation_deg = 20;     ///< camera height above the object centre, degrees, (-89, 89)
  double start_azimuth_deg = 0;  ///< azimuth of view 0, degrees, from the first horizontal axis
  /// The turntable axis, world frame (need not be unit length). The horizontal axes are the
  /// world axes left when `up` is the closest to x, y or z.
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  Distortion distortion;  ///< lens distortion of every camera (none by default)
  /// Scales the scene about the origin before anything else (1 = as given); the ground
  /// truth written is the scaled mesh.
  double object_scale = 1.0;
  Color background = {0, 0, 0};  ///< RGB of the colour images where the object is not seen
  bool texture = true;           ///< procedural solid texture; off: vertex colours or grey
  int supersampling = 2;         ///< per axis, for colour images and masks (1..16)
  bool shadows = false;          ///< cast shadows in the colour images
  /// Name recorded in manifest.json (the scene name or mesh file given).
  std::string scene_name;
  /// World unit recorded in cameras.json and manifest.json.
  std::string units = "m";
  // Captures from other rigs (docs/turntable.md, "Captures from other rigs"): the intrinsics a
  // 3x4 matrix of a structure-from-motion upgrade or a cropped sensor gives, and an object that
  // leaves some images.
  /// fy / fx (non-square pixels), > 0; 1 = square pixels.
  double aspect = 1.0;
  /// Skew K(0,1) as a fraction of fx (e.g. 0.024), finite.
  double skew = 0.0;
  /// The images are a crop of a larger sensor: the principal point lies at the image centre
  /// plus this offset, pixels (e.g. (0, -1357) puts it far above the image). Each camera is
  /// turned about its centre so that the object centre still projects to the image centre.
  Eigen::Vector2d principal_offset = Eigen::Vector2d::Zero();
  /// Every `off_frame_every`-th view (views 0, n, 2n, ...; 0 = none) is aimed off the object:
  /// the object centre projects at the image centre plus `off_frame_shift` times the image
  /// size (fractions of width and height), so part of the object leaves that image.
  int off_frame_every = 0;
  Eigen::Vector2d off_frame_shift = Eigen::Vector2d(0.35, 0.0);
  /// Write the cameras as `projections.txt` instead of cameras.json: one 3x4 projection matrix
  /// per line (12 numbers, row by row, in image order), as a structure-from-motion upgrade
  /// gives them: P = s K [R | t] with a scale s of its own in each view, negative in every
  /// other one (view k: s = (-1)^k (1 + k) / fx), which a reader must decompose back into
  /// K, R and t. The matrices hold no lens distortion: validate() refuses both together.
  bool projection_matrices = false;
  /// Threads of the renderer (rows of each view); any count gives the same images.
  Parallelism parallelism;

  /// Throws InputError naming the bad field.
  void validate() const;
};

/// The cameras of the ring, named "view_000", "view_001"... (three digits, more for more than
/// 1000 views). Throws InputError for invalid options, an empty scene, or a camera centre
/// inside the (scaled) scene.
CameraSet turntableCameras(const TurntableOptions& options, const Mesh& scene);

/// What writeTurntable() wrote.
struct TurntableSummary {
  int views = 0;
  std::string scene;  ///< TurntableOptions::scene_name
  std::string folder;
  std::vector<std::string> images;  ///< FOLDER/view_000.png ...
  std::vector<std::string> masks;   ///< FOLDER/masks/view_000.png ...
  std::string cameras_file;         ///< FOLDER/cameras.json (or projections.txt)
  std::string ground_truth;         ///< FOLDER/ground_truth.ply
  std::string manifest;             ///< FOLDER/manifest.json
  double distance = 0;              ///< camera to object centre, world units (as used)
  std::size_t triangles = 0;        ///< of the ground truth
  /// Smallest and largest fraction of image pixels covered by the object over the views.
  double min_coverage = 0, max_coverage = 0;
  /// Views whose mask touches the image border (the object may be cut off there).
  int views_touching_border = 0;
  double seconds = 0;  ///< wall time

  /// "wrote 36 views of 'torus' (8192 triangles) to DIR: 36 images, 36 masks, cameras.json,
  /// ground_truth.ply, manifest.json" (projections.txt for the projection matrices).
  std::string briefReport() const;
  /// views, triangles, distance, min_coverage, max_coverage, views_touching_border, seconds.
  nlohmann::json toJson() const;
};

/// Renders and writes the data-set folder `out_dir` (created with its parents):
///   view_NNN.png        colour images (8-bit BGR PNG)
///   masks/view_NNN.png  exact silhouettes (8-bit, 255 = object)
///   cameras.json        the cameras (io/camera_io.h), image sizes and distortion included
///                       (or projections.txt, TurntableOptions::projection_matrices)
///   ground_truth.ply    the (scaled, triangulated) scene mesh, world units
///   manifest.json       scene, options, counts, units and the file list
/// Every file is written atomically; manifest.json is written last, so its presence marks a
/// complete folder. Progress is reported per view. Throws as turntableCameras, IoError when
/// a file cannot be written, Cancelled when `progress` asks.
TurntableSummary writeTurntable(const Mesh& scene, const TurntableOptions& options,
                                const std::string& out_dir, Progress* progress = nullptr);

}  // namespace vdbscan
