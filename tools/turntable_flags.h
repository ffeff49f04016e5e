// The flags `hull` and `reconstruct` share: the data set, its overrides, the views, the
// segmentation used without masks, and the carving volume and rule. They bind to the
// library's Options fields, so their defaults are the library's.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/turntable/silhouettes.h"

namespace vdbscan::cli {

struct TurntableFlags {
  std::string dataset;
  DatasetOptions dataset_options;      ///< --cameras, --masks
  VisualHullOptions hull;              ///< --resolution, --voxel-size, --voxel-test, --min-views
  std::vector<double> box;             ///< --box, applied by hullOptions()
  SilhouetteInputOptions silhouettes;  ///< --views, --segment, --threshold
  std::string support_plane;           ///< --support-plane nx,ny,nz,d, applied by hullOptions()
  bool no_support_plane = false;       ///< --no-support-plane: ignore the data set's plane
};

/// Adds DATASET and the shared flags to `app`, bound to `flags`.
void addTurntableFlags(CLI::App& app, TurntableFlags& flags);

/// The hull options with --box and --support-plane; InputError for a --box whose min is not
/// below its max or a malformed --support-plane.
VisualHullOptions hullOptions(const TurntableFlags& flags);
/// The flags as given, for the report's "parameters".
nlohmann::json toJson(const TurntableFlags& flags);

}  // namespace vdbscan::cli
