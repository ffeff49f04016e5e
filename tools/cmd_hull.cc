// `vdbscan hull DATASET --resolution N --out WORKSPACE.vdb`: the visual hull on the sparse
// carving engine.
#include <filesystem>
#include <sstream>

#include "command.h"
#include "vdbscan/carve/segmentation.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan::cli {
namespace {

struct HullCliOptions {
  std::string dataset;
  std::string out;
  std::string cameras, masks;
  int resolution = 128;
  double voxel_size = 0;
  std::vector<double> box;
  std::string segment = "threshold";
  double threshold = 0.19;
  std::string views = "good";
  std::string voxel_test = "centre";
  int min_views = 0;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Carve the visual hull of a data-set folder (photographs or masks/ + one camera file:\n"
      "cameras.json, Middlebury *_par.txt or a list of 3x4 projection matrices) on the sparse\n"
      "hierarchical engine, and write a workspace .vdb with the BoolGrid 'solid' (active =\n"
      "may be occupied) and metadata (units, provenance, parameters).\n"
      "Without masks, silhouettes come from --segment (default: the Middlebury recipe).\n"
      "The working box is --box, or else found from the cameras (intersection of the view\n"
      "frusta, then a coarse hull). --voxel-test centre is the classic hull (a voxel stays when\n"
      "its centre projects onto the object in every view that sees it); footprint never\n"
      "carves a voxel any part of which projects onto the object (conservative, fatter).\n"
      "Examples:\n"
      "  vdbscan hull ../shared/data/middlebury/dinoSparseRing --resolution 256 --out dino.vdb\n"
      "  vdbscan hull data/torus --voxel-size 0.0005 --box -0.06,-0.06,-0.02,0.06,0.06,0.02 --out torus.vdb\n"
      "  vdbscan info dino.vdb");
  app.add_option("DATASET", opt.dataset, "Data-set folder")->required();
  app.add_option("--out", opt.out, "Workspace file (.vdb) to write")->required();
  app.add_option("--resolution", opt.resolution, "Voxels along the longest side of the working box")
      ->capture_default_str()
      ->check(CLI::Range(4, 8192));
  app.add_option("--voxel-size", opt.voxel_size, "Voxel edge in world units (overrides --resolution)");
  app.add_option("--box", opt.box, "Working box minx,miny,minz,maxx,maxy,maxz, world units (default: from the cameras)")
      ->delimiter(',')
      ->expected(6);
  app.add_option("--cameras", opt.cameras, "Camera file to use instead of the folder's");
  app.add_option("--masks", opt.masks, "Mask folder to use instead of DATASET/masks");
  app.add_option("--segment", opt.segment, "Segmentation when there are no masks: threshold|otsu|edges|colorkey")
      ->capture_default_str()
      ->check(CLI::IsMember({"threshold", "otsu", "edges", "colorkey"}));
  app.add_option("--threshold", opt.threshold, "Threshold of --segment threshold, in [0,1)")->capture_default_str();
  app.add_option("--views", opt.views, "good (the data set's good-silhouette list, if any) or all")
      ->capture_default_str()
      ->check(CLI::IsMember({"good", "all"}));
  app.add_option("--voxel-test", opt.voxel_test, "centre (classic hull) or footprint (conservative)")
      ->capture_default_str()
      ->check(CLI::IsMember({"centre", "footprint"}));
  app.add_option("--min-views", opt.min_views, "Keep only voxels seen whole by at least this many views")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
}

int run(Context& ctx) {
  DatasetOptions dso;
  dso.cameras_file = opt.cameras;
  dso.masks_dir = opt.masks;
  Dataset ds;
  {
    Timer t(ctx, "open");
    ds = openDataset(opt.dataset, dso);
  }
  ctx.addInput(opt.dataset);
  ctx.addInput(ds.camera_file);
  std::vector<int> use;
  if (opt.views == "good") {
    use = ds.goodViews();
  } else {
    for (std::size_t i = 0; i < ds.size(); ++i) use.push_back(static_cast<int>(i));
  }
  if (use.empty()) throw InputError(opt.dataset + ": no view to carve with");

  std::vector<cv::Mat> masks;
  CameraSet cameras;
  std::string masks_source = "files";
  {
    Timer t(ctx, "masks");
    for (int i : use) cameras.push_back(ds.cameras[i]);
    if (ds.hasMasks()) {
      for (int i : use) masks.push_back(readMask(ds.mask_paths[i]));
    } else {
      SegmentOptions so;
      so.method = parseSegmentMethod(opt.segment);
      so.threshold = opt.threshold;
      std::vector<cv::Mat> images;
      for (int i : use) images.push_back(readImage(ds.image_paths[i]));
      masks = segmentImages(images, so, nullptr, ctx.parallelism, ctx.progress);
      masks_source = "segment " + opt.segment;
    }
  }

  VisualHullOptions ho;
  ho.resolution = opt.resolution;
  ho.voxel_size = opt.voxel_size;
  if (!opt.box.empty()) {
    ho.box = Eigen::AlignedBox3d(Eigen::Vector3d(opt.box[0], opt.box[1], opt.box[2]),
                                 Eigen::Vector3d(opt.box[3], opt.box[4], opt.box[5]));
    if (ho.box.isEmpty()) throw InputError("hull: --box min must be below max on every axis");
  }
  ho.carve.voxel_test = opt.voxel_test == "centre" ? VoxelTest::Centre : VoxelTest::Footprint;
  ho.carve.min_views = opt.min_views;
  VisualHullSummary hs;
  Workspace ws(1.0);
  {
    Timer t(ctx, "carve");
    ws = visualHull(masks, cameras, ho, &hs, ctx.parallelism, ctx.progress);
  }

  nlohmann::json params;
  params["resolution"] = opt.resolution;
  params["voxel_size"] = opt.voxel_size;
  params["box"] = {hs.box.min().x(), hs.box.min().y(), hs.box.min().z(), hs.box.max().x(), hs.box.max().y(), hs.box.max().z()};
  params["box_source"] = hs.box_source;
  params["views"] = opt.views;
  params["voxel_test"] = opt.voxel_test;
  params["min_views"] = opt.min_views;
  params["masks"] = masks_source;
  if (!ds.hasMasks()) {
    params["segment"] = opt.segment;
    params["threshold"] = opt.threshold;
  }
  ws.setMeta("units", ds.units.empty() ? "camera world units" : ds.units);
  ws.setMeta("provenance", "vdbscan " VDBSCAN_VERSION " hull of " + std::to_string(cameras.size()) + " views of " +
                               opt.dataset + " (cameras " + ds.camera_file + ", masks " + masks_source + ")");
  ws.setMeta("parameters", params.dump());
  {
    Timer t(ctx, "write");
    ws.save(opt.out);
  }
  ctx.addOutput(opt.out);
  ctx.report["parameters"] = params;

  auto& s = ctx.report["summary"];
  s["views"] = hs.views;
  s["view_names"] = nlohmann::json::array();
  for (const auto& c : cameras) s["view_names"].push_back(c.name());
  s["kept_voxels"] = hs.carve.kept_voxels;
  s["volume_voxels"] = hs.carve.volume_voxels;
  s["resolution"] = {hs.resolution[0], hs.resolution[1], hs.resolution[2]};
  s["voxel_size"] = {hs.voxel_size[0], hs.voxel_size[1], hs.voxel_size[2]};
  s["volume"] = hs.volume;
  s["box_view_tests"] = hs.carve.box_view_tests;
  s["voxel_view_tests"] = hs.carve.voxel_view_tests;
  s["levels"] = nlohmann::json::array();
  for (const auto& l : hs.carve.levels) {
    s["levels"].push_back({{"block", l.block}, {"visited", l.visited}, {"empty", l.empty}, {"full", l.full}, {"split", l.split}});
  }
  s["carve_s"] = hs.carve.carve_s;

  std::ostringstream line;
  line << "hull of " << hs.views << " views: " << hs.carve.kept_voxels << " voxels kept of " << hs.carve.volume_voxels
       << " (" << hs.resolution[0] << "x" << hs.resolution[1] << "x" << hs.resolution[2] << ", voxel "
       << hs.voxel_size[0] << "), " << hs.seconds << " s";
  ctx.print(line.str());
  std::ostringstream box;
  box << "  working box (" << hs.box_source << ") " << hs.box.min().transpose() << " .. " << hs.box.max().transpose()
      << "; hull volume " << hs.volume << " (" << ws.meta("units") << ")^3";
  ctx.print(box.str());
  ctx.print("  wrote " + opt.out);
  return kExitOk;
}

const bool registered = registerCommand({"hull", "Visual hull of a data set on the sparse carving engine", 25, setup, run});

}  // namespace
}  // namespace vdbscan::cli
