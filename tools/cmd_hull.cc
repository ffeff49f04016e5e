// `vdbscan hull DATASET --resolution N --out WORKSPACE.vdb`: the visual hull on the sparse
// carving engine.
#include <filesystem>
#include <sstream>

#include "command.h"
#include "turntable_flags.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/turntable/silhouettes.h"

namespace vdbscan::cli {
namespace {

struct HullCliOptions {
  TurntableFlags turntable;
  std::string out;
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
  addTurntableFlags(app, opt.turntable);
  app.add_option("--out", opt.out, "Workspace file (.vdb) to write")->required();
}

int run(Context& ctx) {
  checkOutputPath(opt.out, "--out");
  const TurntableFlags& f = opt.turntable;
  VisualHullOptions ho = hullOptions(f);
  ho.parallelism = ctx.parallelism;
  SilhouetteInputOptions so = f.silhouettes;
  so.parallelism = ctx.parallelism;
  Dataset ds;
  {
    Timer t(ctx, "open");
    ds = openDataset(f.dataset, f.dataset_options);
  }
  ctx.addInput(f.dataset);
  ctx.addInput(ds.camera_file);
  // The data set's support plane, as `reconstruct` uses it (#14).
  if (!ho.support_plane && !f.no_support_plane && ds.support_plane) ho.support_plane = ds.support_plane;
  SilhouetteInputs in;
  {
    Timer t(ctx, "masks");
    in = loadSilhouettes(ds, so, ctx.progress);
  }
  const CameraSet& cameras = in.cameras;
  const std::string masks_source = in.masks_source == "files" ? "files" : "segment " + in.masks_source;
  VisualHullSummary hs;
  openvdb::BoolGrid::Ptr solid;
  {
    Timer t(ctx, "carve");
    solid = visualHull(in.masks, cameras, ho, &hs, ctx.progress);
  }
  Workspace ws(solid->transformPtr());
  ws.insert("solid", solid);

  nlohmann::json params = toJson(f);
  params["box"] = {hs.box.min().x(), hs.box.min().y(), hs.box.min().z(),
                   hs.box.max().x(), hs.box.max().y(), hs.box.max().z()};
  params["box_source"] = hs.box_source;
  params["masks"] = masks_source;
  ws.setMeta("units", ds.units.empty() ? "camera world units" : ds.units);
  ws.setMeta("provenance", "vdbscan " VDBSCAN_VERSION " hull of " + std::to_string(cameras.size()) +
                               " views of " + f.dataset + " (cameras " + ds.camera_file + ", masks " +
                               masks_source + ")");
  ws.setMeta("parameters", params.dump());
  {
    Timer t(ctx, "write");
    ws.save(opt.out);
  }
  ctx.addOutput(opt.out);
  ctx.report["parameters"] = params;

  auto& s = ctx.report["summary"];
  s = hs.toJson();
  s["view_names"] = nlohmann::json::array();
  for (const auto& c : cameras) s["view_names"].push_back(c.name());

  ctx.print(hs.briefReport());
  std::ostringstream box;
  box << "  working box (" << hs.box_source << ") " << hs.box.min().transpose() << " .. "
      << hs.box.max().transpose() << "; hull volume " << hs.volume << " (" << ws.meta("units") << ")^3";
  ctx.print(box.str());
  ctx.print("  wrote " + opt.out);
  // What to check before trusting the hull: implausible masks, a hull touching its box.
  std::vector<std::string> warnings = in.warnings;
  warnings.insert(warnings.end(), hs.warnings.begin(), hs.warnings.end());
  for (const auto& w : warnings) ctx.print("  warning: " + w);
  if (!warnings.empty()) ctx.print("status: check (the hull may be wrong where the warnings say)");
  return trustStatus(ctx, "hull", warnings, f.strict);
}

const bool registered =
    registerCommand({"hull", "Visual hull of a data set on the sparse carving engine", 25, setup, run});

}  // namespace
}  // namespace vdbscan::cli
