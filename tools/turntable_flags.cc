#include "turntable_flags.h"

#include "vdbscan/core/error.h"

namespace vdbscan::cli {

void addTurntableFlags(CLI::App& app, TurntableFlags& f) {
  app.add_option("DATASET", f.dataset, "Data-set folder")->required();
  app.add_option("--resolution", f.resolution, "Voxels along the longest side of the working box")
      ->capture_default_str()
      ->check(CLI::Range(4, 8192));
  app.add_option("--voxel-size", f.voxel_size, "Voxel edge in world units (overrides --resolution)");
  app.add_option("--box", f.box, "Working box minx,miny,minz,maxx,maxy,maxz, world units (default: from the cameras)")
      ->delimiter(',')
      ->expected(6);
  app.add_option("--cameras", f.cameras, "Camera file to use instead of the folder's");
  app.add_option("--masks", f.masks, "Mask folder to use instead of DATASET/masks");
  app.add_option("--segment", f.segment, "Segmentation when there are no masks: threshold|otsu|edges|colorkey")
      ->capture_default_str()
      ->check(CLI::IsMember({"threshold", "otsu", "edges", "colorkey"}));
  app.add_option("--threshold", f.threshold, "Threshold of --segment threshold, in [0,1)")->capture_default_str();
  app.add_option("--views", f.views, "good (the data set's good-silhouette list, if any) or all")
      ->capture_default_str()
      ->check(CLI::IsMember({"good", "all"}));
  app.add_option("--voxel-test", f.voxel_test, "centre (classic hull) or footprint (conservative)")
      ->capture_default_str()
      ->check(CLI::IsMember({"centre", "footprint"}));
  app.add_option("--min-views", f.min_views, "Keep only voxels seen whole by at least this many views")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
}

DatasetOptions datasetOptions(const TurntableFlags& f) {
  DatasetOptions o;
  o.cameras_file = f.cameras;
  o.masks_dir = f.masks;
  return o;
}

SilhouetteInputOptions silhouetteOptions(const TurntableFlags& f) {
  SilhouetteInputOptions o;
  o.good_views_only = f.views == "good";
  o.segmentation.method = parseSegmentMethod(f.segment);
  o.segmentation.threshold = f.threshold;
  return o;
}

VisualHullOptions hullOptions(const TurntableFlags& f) {
  VisualHullOptions o;
  o.resolution = f.resolution;
  o.voxel_size = f.voxel_size;
  if (!f.box.empty()) {
    o.box = Eigen::AlignedBox3d(Eigen::Vector3d(f.box[0], f.box[1], f.box[2]), Eigen::Vector3d(f.box[3], f.box[4], f.box[5]));
    if (o.box.isEmpty() || (o.box.sizes().array() <= 0).any()) {
      throw InputError("--box: min must be below max on every axis");
    }
  }
  o.carve.voxel_test = f.voxel_test == "centre" ? VoxelTest::Centre : VoxelTest::Footprint;
  o.carve.min_views = f.min_views;
  return o;
}

nlohmann::json toJson(const TurntableFlags& f) {
  nlohmann::json j = {{"dataset", f.dataset},       {"resolution", f.resolution}, {"voxel_size", f.voxel_size},
                      {"views", f.views},           {"voxel_test", f.voxel_test}, {"min_views", f.min_views},
                      {"segment", f.segment},       {"threshold", f.threshold}};
  if (!f.box.empty()) j["box"] = f.box;
  if (!f.cameras.empty()) j["cameras"] = f.cameras;
  if (!f.masks.empty()) j["masks"] = f.masks;
  return j;
}

}  // namespace vdbscan::cli
