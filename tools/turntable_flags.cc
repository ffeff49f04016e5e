#include "turntable_flags.h"

#include "command.h"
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
  app.add_option_function<std::string>(
         "--views", [&f](const std::string& v) { f.silhouettes.good_views_only = v == "good"; },
         "good (the data set's good-silhouette list, if any) or all")
      ->default_str(f.silhouettes.good_views_only ? "good" : "all")
      ->check(CLI::IsMember({"good", "all"}));
  addEnumOption(app, "--voxel-test", f.hull.carve.voxel_test,
                "Voxel rule: the classic hull (centre) or conservative (footprint)");
  app.add_option("--min-views", f.hull.carve.min_views,
                 "Keep only voxels seen whole by at least this many views")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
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
                      {"segment", toString(seg.method)},
                      {"threshold", seg.threshold}};
  if (!f.box.empty()) j["box"] = f.box;
  if (!f.dataset_options.cameras_file.empty()) j["cameras"] = f.dataset_options.cameras_file;
  if (!f.dataset_options.masks_dir.empty()) j["masks"] = f.dataset_options.masks_dir;
  return j;
}

}  // namespace vdbscan::cli
