// `vdbscan reconstruct DATASET --out DIR`: the turntable pipeline in one shot.
#include <filesystem>
#include <sstream>

#include "command.h"
#include "turntable_flags.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/turntable/reconstruct.h"
#include "view_output.h"

namespace vdbscan::cli {
namespace {

struct ReconstructCliOptions {
  TurntableFlags turntable;
  std::string out;
  ReconstructOptions options;  ///< --method, --no-color, --quads, --sharp
  bool no_view = false;
} opt;

void setup(CLI::App& app) {
  app.description(
      "From a data-set folder of photographs (PNG/JPEG/PPM), one camera file (cameras.json,\n"
      "Middlebury *_par.txt, or a text list of 3x4 projection matrices) and optional masks/,\n"
      "carve the visual hull on the sparse engine (and, with --method gvc or space-carving, carve\n"
      "it further by photo-consistency), mesh it watertight with dual marching cubes,\n"
      "colour it from the photographs, and write into DIR:\n"
      "  mesh.ply        the coloured mesh (binary PLY, world units of the cameras)\n"
      "  workspace.vdb   the workspace with the 'solid' grid (vdbscan info shows it)\n"
      "  preview.png     the first photograph beside the mesh seen by the same camera\n"
      "  report.json     views used, voxels, mesh checks, time per stage, and what to check:\n"
      "                  status (ok / check), warnings, reprojection IoU per view, components,\n"
      "                  unseen surface fraction, whether the solid touches the working box\n"
      "  masks/          the masks carved with, one PNG per view\n"
      "Without masks, silhouettes come from --segment (default: the Middlebury recipe, a\n"
      "threshold of 0.19 on the brightest channel for a dark backdrop).\n"
      "Examples:\n"
      "  vdbscan simulate turntable --scene torus --views 36 --out data/torus\n"
      "  vdbscan reconstruct data/torus --out out/torus\n"
      "  vdbscan reconstruct ../shared/data/middlebury/dinoSparseRing --resolution 256 --out out/dino");
  addTurntableFlags(app, opt.turntable);
  app.add_option("--out", opt.out, "Output folder (created)")->required();
  addEnumOption(app, "--method", opt.options.method,
                "Carving: hull (the visual hull), gvc (the hull, then generalized voxel colouring) or "
                "space-carving (the hull, then plane sweeps along the six axis directions)");
  ReconstructOptions& ro = opt.options;
  addEnumOption(app, "--photo-test", ro.photo.test, "Photo-consistency test of gvc and space-carving");
  app.add_option("--photo-threshold", ro.photo.threshold,
                 "gvc, space-carving: largest standard deviation (0..255; RGB, or chromaticity x 255 for "
                 "chroma) of a "
                 "consistent voxel, in (0, 255]")
      ->capture_default_str();
  app.add_option("--photo-window", ro.photo.adaptive_radius,
                 "gvc, space-carving with adaptive/chroma: radius (pixels, 0..16) of the window around a "
                 "voxel's pixels whose "
                 "texture variation raises its threshold; 0 = its own pixels")
      ->capture_default_str();
  app.add_option(
         "--photo-min-component", ro.photo.min_component,
         "gvc, space-carving: drop pieces smaller than this fraction of the largest, in [0, 1); 0 keeps all")
      ->capture_default_str();
  app.add_option("--photo-min-views", ro.photo.min_views,
                 "gvc, space-carving: a voxel seen by fewer views (space-carving: cameras in front of the "
                 "plane) is never carved by colour (>= 2)")
      ->capture_default_str();
  app.add_option("--max-passes", ro.photo.max_passes, "gvc: at most this many passes; space-carving: sweeps")
      ->capture_default_str();
  app.add_flag_function(
      "--no-color", [&ro](std::int64_t) { ro.color = false; },
      "Do not sample vertex colours from the photographs");
  app.add_flag_function(
      "--quads", [&ro](std::int64_t) { ro.triangles = false; }, "Write quads instead of triangles");
  app.add_flag("--sharp", opt.options.sharp_features, "Sharp-feature placement of the dual vertices (QEF)");
  addNoViewFlag(app, &opt.no_view);
}

int run(Context& ctx) {
  checkOutputFolder(opt.out, "--out");
  const TurntableFlags& f = opt.turntable;
  ReconstructOptions ro = opt.options;
  ro.hull = hullOptions(f);
  ro.dataset_support_plane = !f.no_support_plane;
  ro.silhouettes = f.silhouettes;
  ro.parallelism = ctx.parallelism;
  ro.validate();

  Dataset ds;
  {
    Timer t_open(ctx, "open");
    ds = openDataset(f.dataset, f.dataset_options);
  }
  ctx.addInput(f.dataset);
  ctx.addInput(ds.camera_file);

  ReconstructSummary s;
  const Reconstruction r = reconstructTurntable(ds, ro, &s, ctx.progress);

  namespace fs = std::filesystem;
  const ResultFolder files(opt.out);
  {
    Timer t(ctx, "write");
    writeMesh(files.mesh, r.mesh);
    r.workspace.save(files.workspace);
    writeImage(files.preview, r.preview);
  }
  for (const auto& p : {files.mesh, files.workspace, files.preview}) ctx.addOutput(p);
  // The masks carved with (read or segmented), to be checked by eye: DIR/masks/NAME.png.
  {
    Timer t(ctx, "write_masks");
    for (std::size_t v = 0; v < r.masks.size(); ++v) {
      const std::string path = (fs::path(opt.out) / "masks" / (r.mask_names[v] + ".png")).string();
      writeImage(path, r.masks[v]);
      ctx.addOutput(path);
    }
  }
  ctx.writeReportTo(files.report);

  auto& timings = ctx.report["timings_s"];
  timings["masks"] = s.masks_s;
  timings["carve"] = s.carve_s;
  timings["photo"] = s.photo_s;
  timings["mesh"] = s.mesh_s;
  timings["color"] = s.color_s;
  ctx.report["parameters"] = toJson(f);
  ctx.report["parameters"]["method"] = toString(ro.method);
  if (ro.method != ReconstructMethod::Hull) {
    ctx.report["parameters"]["photo_test"] = toString(ro.photo.test);
    ctx.report["parameters"]["photo_threshold"] = ro.photo.threshold;
    ctx.report["parameters"]["photo_min_views"] = ro.photo.min_views;
    ctx.report["parameters"]["photo_window"] = ro.photo.adaptive_radius;
    ctx.report["parameters"]["photo_min_component"] = ro.photo.min_component;
    ctx.report["parameters"]["max_passes"] = ro.photo.max_passes;
  }
  ctx.report["parameters"]["color"] = ro.color;
  ctx.report["parameters"]["triangles"] = ro.triangles;
  ctx.report["parameters"]["sharp"] = ro.sharp_features;
  ctx.report["summary"] = s.toJson();
  writeViewHtml(
      ctx, (fs::path(opt.out) / "view.html").string(), opt.no_view,
      [&] {
        return meshScene(r.mesh, "reconstruct: " + fs::path(ds.folder).filename().string(), ds.cameras);
      },
      "reconstruct");
  ctx.print("reconstructed " + ds.folder + " " + s.briefReport());
  if (!s.photo.passes.empty()) ctx.print(s.photo.fullReport());
  ctx.print("wrote " + files.mesh + ", " + files.workspace + ", " + files.preview + ", " + files.report +
            " and " + std::to_string(r.masks.size()) + " masks in " + (fs::path(opt.out) / "masks").string());
  if (!s.warnings.empty()) {
    ctx.print("status: check (" + std::to_string(s.warnings.size()) +
              " warning(s) above; the mesh may be wrong where they say)");
  }
  return trustStatus(ctx, "reconstruct", s.warnings, f.strict);
}

const bool registered = registerCommand(
    {"reconstruct", "Photographs + cameras -> watertight coloured mesh, in one shot", 30, setup, run});

}  // namespace
}  // namespace vdbscan::cli
