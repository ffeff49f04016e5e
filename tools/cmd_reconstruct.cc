// `vdbscan reconstruct DATASET --out DIR`: the turntable pipeline in one shot.
#include <filesystem>
#include <sstream>

#include "command.h"
#include "mesh_report.h"
#include "turntable_flags.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/turntable/reconstruct.h"

namespace vdbscan::cli {
namespace {

struct ReconstructCliOptions {
  TurntableFlags turntable;
  std::string out;
  std::string method = "hull";
  bool no_color = false;
  bool quads = false;
  bool sharp = false;
} opt;

void setup(CLI::App& app) {
  app.description(
      "From a data-set folder of photographs (PNG/JPEG/PPM), one camera file (cameras.json,\n"
      "Middlebury *_par.txt, or a text list of 3x4 projection matrices) and optional masks/,\n"
      "carve the visual hull on the sparse engine, mesh it watertight with dual marching cubes,\n"
      "colour it from the photographs, and write into DIR:\n"
      "  mesh.ply        the coloured mesh (binary PLY, world units of the cameras)\n"
      "  workspace.vdb   the workspace with the 'solid' grid (vdbscan info shows it)\n"
      "  preview.png     the first photograph beside the mesh seen by the same camera\n"
      "  report.json     views used, voxels, mesh checks, time per stage\n"
      "Without masks, silhouettes come from --segment (default: the Middlebury recipe, a\n"
      "threshold of 0.19 on the brightest channel for a dark backdrop).\n"
      "Examples:\n"
      "  vdbscan simulate turntable --scene torus --views 36 --out data/torus\n"
      "  vdbscan reconstruct data/torus --out out/torus\n"
      "  vdbscan reconstruct ../shared/data/middlebury/dinoSparseRing --resolution 256 --out out/dino");
  addTurntableFlags(app, opt.turntable);
  app.add_option("--out", opt.out, "Output folder (created)")->required();
  app.add_option("--method", opt.method, "hull (space-carving and gvc are planned)")->capture_default_str();
  app.add_flag("--no-color", opt.no_color, "Do not sample vertex colours from the photographs");
  app.add_flag("--quads", opt.quads, "Write quads instead of triangles");
  app.add_flag("--sharp", opt.sharp, "Sharp-feature placement of the dual vertices (QEF)");
}

int run(Context& ctx) {
  const TurntableFlags& f = opt.turntable;
  ReconstructOptions ro;
  ro.method = opt.method;
  ro.hull = hullOptions(f);
  ro.silhouettes = silhouetteOptions(f);
  ro.color = !opt.no_color;
  ro.triangles = !opt.quads;
  ro.sharp_features = opt.sharp;
  std::string why;
  if (!ro.validate(&why)) throw InputError(why);

  Dataset ds;
  {
    Timer t_open(ctx, "open");
    ds = openDataset(f.dataset, datasetOptions(f));
  }
  ctx.addInput(f.dataset);
  ctx.addInput(ds.camera_file);

  const Reconstruction r = reconstructTurntable(ds, ro, ctx.parallelism, ctx.progress);
  const ReconstructSummary& s = r.summary;

  namespace fs = std::filesystem;
  const std::string mesh_path = (fs::path(opt.out) / "mesh.ply").string();
  const std::string ws_path = (fs::path(opt.out) / "workspace.vdb").string();
  const std::string preview_path = (fs::path(opt.out) / "preview.png").string();
  const std::string report_path = (fs::path(opt.out) / "report.json").string();
  {
    Timer t(ctx, "write");
    writeMesh(mesh_path, r.mesh);
    r.workspace.save(ws_path);
    writeImage(preview_path, r.preview);
  }
  for (const auto& p : {mesh_path, ws_path, preview_path}) ctx.addOutput(p);
  ctx.writeReportTo(report_path);

  auto& timings = ctx.report["timings_s"];
  timings["masks"] = s.masks_s;
  timings["carve"] = s.carve_s;
  timings["mesh"] = s.mesh_s;
  timings["color"] = s.color_s;
  ctx.report["parameters"] = toJson(f);
  ctx.report["parameters"]["method"] = opt.method;
  ctx.report["parameters"]["color"] = !opt.no_color;
  ctx.report["parameters"]["triangles"] = !opt.quads;
  ctx.report["parameters"]["sharp"] = opt.sharp;
  const openvdb::Vec3d vs = s.hull.voxel_size;
  ctx.report["summary"] = {
      {"images", s.images},
      {"views_used", s.views_used.size()},
      {"view_indices", s.views_used},
      {"masks", s.masks_source},
      {"foreground_fraction", s.foreground_fraction},
      {"working_box", {{s.hull.box.min().x(), s.hull.box.min().y(), s.hull.box.min().z()},
                       {s.hull.box.max().x(), s.hull.box.max().y(), s.hull.box.max().z()}}},
      {"box_source", s.hull.box_source},
      {"resolution", {s.hull.resolution.x(), s.hull.resolution.y(), s.hull.resolution.z()}},
      {"voxel_size", {vs[0], vs[1], vs[2]}},
      {"kept_voxels", s.kept_voxels},
      {"volume", s.hull.volume},
      {"mesh", meshFacts(r.mesh, s.topology)},
      {"unseen_vertices", s.colorize.unseen_vertices},
      {"carve", s.hull.carve.briefReport()}};

  std::ostringstream line;
  line << "reconstructed " << ds.folder << " from " << s.views_used.size() << " of " << s.images << " views ("
       << s.masks_source << " masks): " << s.kept_voxels << " voxels at " << s.hull.resolution.x() << "x"
       << s.hull.resolution.y() << "x" << s.hull.resolution.z() << ", mesh " << s.mesh_vertices << " vertices "
       << s.mesh_faces << " faces (" << meshFactsLine(s.topology) << ")"
       << ", " << s.total_s << " s";
  ctx.print(line.str());
  ctx.print("wrote " + mesh_path + ", " + ws_path + ", " + preview_path + ", " + report_path);
  return kExitOk;
}

const bool registered =
    registerCommand({"reconstruct", "Photographs + cameras -> watertight coloured mesh, in one shot", 30, setup, run});

}  // namespace
}  // namespace vdbscan::cli
