// The turntable pipeline in one call (docs/turntable.md): a data-set folder of photographs,
// cameras and optional masks -> silhouettes -> visual hull on the carving engine -> watertight
// mesh by dual marching cubes -> colours from the views -> preview.
#pragma once

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/carve/photo_consistency.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/turntable/colorize.h"
#include "vdbscan/turntable/segmentation.h"
#include "vdbscan/turntable/silhouettes.h"

namespace vdbscan {

/// How the solid is carved.
enum class ReconstructMethod {
  Hull,          ///< the visual hull
  SpaceCarving,  ///< space carving of the hull: plane sweeps (carve/photo_consistency.h)
  Gvc            ///< generalized voxel colouring of the hull (carve/photo_consistency.h)
};

template <>
struct EnumNames<ReconstructMethod> {
  static constexpr const char* what = "reconstruction method";
  static constexpr std::pair<ReconstructMethod, const char*> table[] = {
      {ReconstructMethod::Hull, "hull"},
      {ReconstructMethod::SpaceCarving, "space-carving"},
      {ReconstructMethod::Gvc, "gvc"}};
};

struct ReconstructOptions {
  /// Hull (the visual hull), Gvc (the hull, then generalized voxel colouring inside it) or
  /// SpaceCarving (the hull, then Kutulakos & Seitz's plane sweeps inside it).
  ReconstructMethod method = ReconstructMethod::Hull;
  /// Carving: resolution, working box, engine options, support plane.
  VisualHullOptions hull;
  /// Use the data set's support plane (Dataset::support_plane) when `hull.support_plane` is
  /// not given.
  bool dataset_support_plane = true;
  /// Photo-consistency (methods Gvc and SpaceCarving): test, threshold, min views, passes. Its `parallelism`
  /// is not used.
  PhotoConsistencyOptions photo;
  /// Which views, and the segmentation used when the data set has no masks.
  SilhouetteInputOptions silhouettes;
  /// Mesh with triangles (true) or quads (false); sharp-feature placement of the dual vertices.
  bool triangles = true;
  bool sharp_features = false;
  /// Vertex colours: from the colour grid of photo-consistency (method gvc), else sampled from
  /// the photographs (`colorize`).
  bool color = true;
  ColorizeOptions colorize;
  /// Threads of every stage (the nested options' `parallelism` fields are not used).
  Parallelism parallelism;

  /// Throws InputError naming the bad field (or the stage's options).
  void validate() const;
};

struct ReconstructSummary {
  int images = 0;                           ///< in the data set
  std::vector<int> views_used;              ///< indices of the views carved with
  std::string masks_source;                 ///< "files" or the segmentation method's name
  std::vector<double> foreground_fraction;  ///< per view used
  VisualHullSummary hull;
  std::string support_plane;      ///< "dataset", "given" or "none"
  std::string method;             ///< toString(ReconstructMethod)
  PhotoConsistencySummary photo;  ///< methods Gvc and SpaceCarving
  std::size_t hull_voxels = 0;    ///< of the visual hull
  std::size_t kept_voxels = 0;
  std::size_t mesh_vertices = 0, mesh_triangles = 0, mesh_quads = 0;
  MeshTopology topology;
  ColorizeSummary colorize;
  /// Where the vertex colours come from: "grid" (method gvc: the colour grid of the kept
  /// surface voxels, colorizeFromGrid), "views" (the photographs, colorizeFromViews), "" when
  /// colours were not sampled.
  std::string color_source;
  // What a user must know to trust the mesh (docs/turntable.md, "Reading the report").
  std::vector<double> view_iou;  ///< per view used: the solid reprojected vs the mask carved with
  double min_iou = 0, mean_iou = 0;
  /// Area fraction of the mesh surface no photograph sees (-1 when colours were not sampled).
  double unseen_surface_fraction = -1;
  bool touches_box = false;           ///< the solid reaches a side of the working box
  std::vector<std::string> warnings;  ///< each problem found, naming the views; empty = "ok"
  double masks_s = 0, carve_s = 0, photo_s = 0, mesh_s = 0, color_s = 0,
         total_s = 0;  ///< wall time per stage

  /// "ok" when there is no warning, else "check" (the mesh may be wrong: read the warnings).
  std::string status() const { return warnings.empty() ? "ok" : "check"; }
  /// "from 12 of 36 views (files masks): 123 voxels at 128x128x128, mesh 1234 vertices 2468
  /// faces (closed, manifold, ...), reprojection IoU 0.97-0.99, 3 % of the surface unseen,
  /// 1.2 s", then one "warning: ..." line per warning.
  std::string briefReport() const;
  /// status, warnings, images, views_used, view_indices, masks, foreground_fraction,
  /// working_box, box_source, touches_box, min_views, stray_pieces, stray_volume,
  /// stray_most_views (the hull's pieces dropped: VisualHullOptions::stray_view_fraction), resolution,
  /// voxel_size, kept_voxels, volume, mesh (meshFactsJson), components, view_iou (per view name), min_iou,
  /// mean_iou, unseen_vertices, color_source, unseen_surface_fraction, carve (the engine's brief report),
  /// method, support_plane, hull_voxels, photo (gvc, space-carving: PhotoConsistencySummary::toJson, with the
  /// per-pass table).
  nlohmann::json toJson() const;
  std::vector<std::string> view_names;  ///< per view used, for the report
  /// When the masks were segmented: the segmentation's figures (border colours, whether the
  /// colour key was estimated); in the JSON as "segmentation".
  SegmentSummary segmentation;
};

struct Reconstruction {
  Workspace workspace;  ///< grids "solid" (and "color" for gvc), metadata (units, provenance, parameters)
  Mesh mesh;            ///< closed, in world units of the data set
  cv::Mat preview;      ///< BGR: the first used photograph beside the mesh rendered from its camera
  /// The masks carved with (CV_8UC1, 255 = object), one per view used, named by its camera:
  /// what `reconstruct` writes to masks/ so that they can be checked by eye.
  std::vector<cv::Mat> masks;
  std::vector<std::string> mask_names;
};

/// Runs the pipeline on an opened data set. InputError on invalid options or unusable inputs
/// (see openDataset, segmentImages, visualHull); Cancelled when `progress` asks.
Reconstruction reconstructTurntable(const Dataset& dataset, const ReconstructOptions& options = {},
                                    ReconstructSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
