// The flags `hull` and `reconstruct` share: the data set, its overrides, the views, the
// segmentation used without masks, and the carving volume and rule.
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
  std::string cameras, masks;
  int resolution = 128;
  double voxel_size = 0;
  std::vector<double> box;
  std::string segment = "threshold";
  double threshold = 0.19;
  std::string views = "good";
  std::string voxel_test = "centre";
  int min_views = 0;
};

/// Adds DATASET and the shared flags to `app`, bound to `flags`.
void addTurntableFlags(CLI::App& app, TurntableFlags& flags);

DatasetOptions datasetOptions(const TurntableFlags& flags);
SilhouetteInputOptions silhouetteOptions(const TurntableFlags& flags);
/// InputError for a --box whose min is not below its max.
VisualHullOptions hullOptions(const TurntableFlags& flags);
/// The flags as given, for the report's "parameters".
nlohmann::json toJson(const TurntableFlags& flags);

}  // namespace vdbscan::cli
