#include "turntable_flags.h"

#include <iostream>

#include "command.h"
#include "vdbscan/carve/support_plane.h"
#include "vdbscan/core/error.h"

namespace vdbscan::cli {

void addTurntableFlags(CLI::App& app, TurntableFlags& f) {
  app.add_option("DATASET", f.dataset, "Data-set folder")->required();
  app.add_option("--resolution", f.hull.resolution,
                 "Voxels along the longest side of the working box (voxel edges must stay >= 1.44e-5 world "
                 "units, OpenVDB's smallest)")
      ->capture_default_str()
      ->check(CLI::Range(4, 8192));
  app.add_option(
      "--voxel-size", f.hull.voxel_size,
      "Voxel edge in world units (overrides --resolution); at least 1.44e-5, OpenVDB's smallest voxel");
  app.add_option("--box", f.box,
                 "Working box minx,miny,minz,maxx,maxy,maxz, world units (default: from the cameras)")
      ->delimiter(',')
      ->expected(6);
  app.add_option("--cameras", f.dataset_options.cameras_file, "Camera file to use instead of the folder's");
  app.add_option("--masks", f.dataset_options.masks_dir, "Mask folder to use instead of DATASET/masks");
  addEnumOption(app, "--segment", f.silhouettes.segmentation.method, "Segmentation when there are no masks",
                {toString(SegmentMethod::Threshold), toString(SegmentMethod::Otsu),
                 toString(SegmentMethod::Edges), toString(SegmentMethod::ColorKey)});
  app.add_option("--threshold", f.silhouettes.segmentation.threshold,
                 "Threshold of --segment threshold, in [0,1)")
      ->capture_default_str();
  SegmentOptions& seg = f.silhouettes.segmentation;
  app.add_option_function<std::vector<int>>(
         "--key",
         [&seg](const std::vector<int>& rgb) {
           seg.key_bgr = {rgb[2], rgb[1], rgb[0]};
           seg.estimate_key = false;
         },
         "Backdrop colour R,G,B of --segment colorkey (default: estimated from each image's border)")
      ->delimiter(',')
      ->expected(3);
  app.add_option_function<std::string>(
         "--views", [&f](const std::string& v) { f.silhouettes.good_views_only = v == "good"; },
         "good (the data set's good-silhouette list, if any) or all")
      ->default_str(f.silhouettes.good_views_only ? "good" : "all")
      ->check(CLI::IsMember({"good", "all"}));
  addEnumOption(app, "--voxel-test", f.hull.carve.voxel_test,
                "Voxel rule: the classic hull (centre) or conservative (footprint)");
  app.add_option("--min-views", f.hull.carve.min_views,
                 "Keep only voxels seen by at least this many views (at least --min-view-fraction of them)")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  app.add_option("--min-view-fraction", f.hull.min_view_fraction,
                 "Keep only voxels seen by at least this fraction of the views (0 = the classic rule)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  app.add_option(
         "--stray-view-fraction", f.hull.stray_view_fraction,
         "Drop pieces of the hull seen by fewer than this fraction of the views that see its best-seen "
         "piece (stray cone ends; 0 keeps every piece)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--support-plane", f.support_plane,
                 "Plane the object stands on, nx,ny,nz,d (object where n.x + d >= 0, world units); "
                 "everything beyond it is empty (default: the data set's manifest.json, if any)");
  app.add_flag("--no-support-plane", f.no_support_plane, "Ignore the data set's support plane");
  addStrictFlag(app, &f.strict);
}

void addStrictFlag(CLI::App& app, bool* strict) {
  app.add_flag("--strict", *strict,
               "A result with warnings (status 'check') exits 1; its outputs are still written, to be "
               "looked at (default: exit 0, the status said on stderr)");
}

int trustStatus(Context& ctx, const std::string& command, const std::vector<std::string>& warnings,
                bool strict) {
  auto& summary = ctx.report["summary"];
  summary["status"] = warnings.empty() ? "ok" : "check";
  summary["warnings"] = warnings;
  if (warnings.empty()) return kExitOk;
  const std::string prefix = "vdbscan " + command + ": ";
  if (ctx.quiet) {
    for (const auto& w : warnings) std::cerr << prefix << "warning: " << w << "\n";
  }
  std::cerr << prefix << "status check: " << warnings.size()
            << " warning(s); the result may be wrong where they say"
            << (strict ? " (--strict: exit 1, the outputs are written to be looked at)" : "") << "\n";
  if (!strict) return kExitOk;
  ctx.commit_on_failure = true;
  return kExitFailure;
}

VisualHullOptions hullOptions(const TurntableFlags& f) {
  VisualHullOptions o = f.hull;
  if (!f.box.empty()) {
    o.box = Eigen::AlignedBox3d(Eigen::Vector3d(f.box[0], f.box[1], f.box[2]),
                                Eigen::Vector3d(f.box[3], f.box[4], f.box[5]));
    if (o.box.isEmpty() || (o.box.sizes().array() <= 0).any()) {
      throw InputError("--box: min must be below max on every axis");
    }
  }
  if (!f.support_plane.empty()) {
    if (f.no_support_plane) throw InputError("--support-plane and --no-support-plane exclude each other");
    o.support_plane = parseSupportPlane(f.support_plane, "--support-plane");
  }
  return o;
}

nlohmann::json toJson(const TurntableFlags& f) {
  const SegmentOptions& seg = f.silhouettes.segmentation;
  nlohmann::json j = {{"dataset", f.dataset},
                      {"resolution", f.hull.resolution},
                      {"voxel_size", f.hull.voxel_size},
                      {"views", f.silhouettes.good_views_only ? "good" : "all"},
                      {"voxel_test", toString(f.hull.carve.voxel_test)},
                      {"min_views", f.hull.carve.min_views},
                      {"min_view_fraction", f.hull.min_view_fraction},
                      {"stray_view_fraction", f.hull.stray_view_fraction},
                      {"segment", toString(seg.method)},
                      {"threshold", seg.threshold}};
  if (seg.method == SegmentMethod::ColorKey)
    j["key_rgb"] = seg.estimate_key ? nlohmann::json("estimated")
                                    : nlohmann::json({seg.key_bgr[2], seg.key_bgr[1], seg.key_bgr[0]});
  if (!f.box.empty()) j["box"] = f.box;
  if (!f.support_plane.empty()) j["support_plane"] = f.support_plane;
  if (f.no_support_plane) j["support_plane"] = "none";
  if (f.strict) j["strict"] = true;
  if (!f.dataset_options.cameras_file.empty()) j["cameras"] = f.dataset_options.cameras_file;
  if (!f.dataset_options.masks_dir.empty()) j["masks"] = f.dataset_options.masks_dir;
  return j;
}

}  // namespace vdbscan::cli
