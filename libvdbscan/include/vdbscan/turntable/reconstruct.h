// The turntable pipeline in one call (docs/turntable.md): a data-set folder of photographs,
// cameras and optional masks -> silhouettes -> visual hull on the carving engine -> watertight
// mesh by dual marching cubes -> colours from the views -> preview.
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "vdbscan/carve/visual_hull.h"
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

struct ReconstructOptions {
  /// "hull" (the visual hull). Photo-consistent carving ("space-carving", "gvc") is planned.
  std::string method = "hull";
  /// Carving: resolution, working box, engine options.
  VisualHullOptions hull;
  /// Which views, and the segmentation used when the data set has no masks.
  SilhouetteInputOptions silhouettes;
  /// Mesh with triangles (true) or quads (false); sharp-feature placement of the dual vertices.
  bool triangles = true;
  bool sharp_features = false;
  /// Sample vertex colours from the photographs.
  bool color = true;
  ColorizeOptions colorize;

  /// True when valid; otherwise false with the reason in `why`.
  bool validate(std::string* why = nullptr) const;
};

struct ReconstructSummary {
  int images = 0;                       ///< in the data set
  std::vector<int> views_used;          ///< indices of the views carved with
  std::string masks_source;             ///< "files" or the segmentation method's name
  std::vector<double> foreground_fraction;  ///< per view used
  VisualHullSummary hull;
  std::size_t kept_voxels = 0;
  std::size_t mesh_vertices = 0, mesh_faces = 0;
  MeshTopology topology;
  ColorizeSummary colorize;
  double masks_s = 0, carve_s = 0, mesh_s = 0, color_s = 0, total_s = 0;
};

struct Reconstruction {
  Workspace workspace;   ///< grid "solid", metadata (units, provenance, parameters)
  Mesh mesh;             ///< closed, in world units of the data set
  cv::Mat preview;       ///< BGR: the first used photograph beside the mesh rendered from its camera
  ReconstructSummary summary;
};

/// Runs the pipeline on an opened data set. InputError on invalid options or unusable inputs
/// (see openDataset, segmentImages, visualHull); Cancelled when `progress` asks.
Reconstruction reconstructTurntable(const Dataset& dataset, const ReconstructOptions& options = {},
                                    const Parallelism& parallelism = {}, Progress* progress = nullptr);

}  // namespace vdbscan
