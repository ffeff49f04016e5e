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

struct Context;

struct TurntableFlags {
  std::string dataset;
  DatasetOptions dataset_options;      ///< --cameras, --masks
  VisualHullOptions hull;              ///< --resolution, --voxel-size, --voxel-test, --min-views
  std::vector<double> box;             ///< --box, applied by hullOptions()
  SilhouetteInputOptions silhouettes;  ///< --views, --segment, --threshold
  std::string support_plane;           ///< --support-plane nx,ny,nz,d, applied by hullOptions()
  bool no_support_plane = false;       ///< --no-support-plane: ignore the data set's plane
  bool strict = false;                 ///< --strict: a result with warnings exits 1 (trustStatus)
};

/// Adds DATASET and the shared flags to `app`, bound to `flags`.
void addTurntableFlags(CLI::App& app, TurntableFlags& flags);

/// The hull options with --box and --support-plane; InputError for a --box whose min is not
/// below its max or a malformed --support-plane.
VisualHullOptions hullOptions(const TurntableFlags& flags);
/// The flags as given, for the report's "parameters".
nlohmann::json toJson(const TurntableFlags& flags);

/// Adds --strict, bound to `strict` (what trustStatus does with it).
void addStrictFlag(CLI::App& app, bool* strict);

/// The end of `segment`, `hull` and `reconstruct`, whose results carry trust checks (status
/// "ok" or "check", docs/turntable.md "Reading the report"): with warnings, one line on stderr
/// says so (with the warnings themselves under --quiet, which silences the summary that lists
/// them), so that scripts and logs see it; the exit status is 0, or with `strict` 1 while the
/// outputs are still written (they are what the user must look at; docs/cli.md). Sets
/// report["summary"]["status"] and ["warnings"].
int trustStatus(Context& ctx, const std::string& command, const std::vector<std::string>& warnings,
                bool strict);

}  // namespace vdbscan::cli
