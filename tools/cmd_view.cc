// `vdbscan view RESULT --out VIEW.html`: one self-contained HTML page that shows a mesh, a
// workspace or a result folder in 3-D, offline (docs/viewer.md).
#include <cmath>
#include <filesystem>
#include <utility>

#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/view/viewer.h"

namespace vdbscan::cli {
namespace {

struct ViewCommandOptions {
  std::string input;
  std::string out;
  std::string cameras;  ///< camera file whose frusta are drawn ("" = RESULT folder's cameras.json)
  std::string views;    ///< VIEWS.json of `vdbscan plan` ("" = RESULT folder's VIEWS.json / views.json)
  double frustum_depth = 0;
  std::string points;  ///< grid whose active voxels are drawn as points
  std::size_t max_points = 200000;
  ViewerOptions viewer;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Write one self-contained HTML file that shows RESULT in 3-D in any browser, offline:\n"
      "three.js (Debian's libjs-three) inlined, the geometry embedded as base64 binary;\n"
      "drag to orbit, right-drag to pan, wheel to zoom, one toggle per layer.\n"
      "RESULT is a mesh (.ply .obj .stl .off), a workspace .vdb (its 'solid' meshed at the voxel\n"
      "boundary, else its 'sdf' at 0), or a result folder: inspect (the CAD coloured by the\n"
      "deviation, with the colour bar), fuse (imaged and occlusion surface as two layers),\n"
      "reconstruct (mesh.ply with its colours). Beyond --max-triangles the display copy is\n"
      "decimated by vertex clustering and the page says so.\n"
      "Cameras (--cameras, or cameras.json in a RESULT folder) are drawn as frusta and the\n"
      "ranked views of `vdbscan plan` (--views, or VIEWS.json / views.json in the folder) as\n"
      "sensor dots with a line to their aim, each a layer with a toggle. --points GRID shows a\n"
      "workspace grid's active voxels as points instead (every k-th beyond --max-points).\n"
      "Examples:\n"
      "  vdbscan view out/torus --out out/torus/view.html\n"
      "  vdbscan view out/inspect --out out/inspect/view.html\n"
      "  vdbscan view out/city/mesh.ply --cameras data/city/cameras.json --views city-views.json \\\n"
      "      --out city.html\n"
      "  vdbscan view out/torus/workspace.vdb --points solid --out solid-voxels.html");
  app.add_option("RESULT", opt.input, "Mesh file, workspace .vdb or result folder")->required();
  app.add_option("--out", opt.out, "The HTML file to write")->required();
  app.add_option("--max-triangles", opt.viewer.max_triangles, "Display budget in triangles (>= 1000)")
      ->capture_default_str();
  app.add_option("--cameras", opt.cameras,
                 "Camera file (cameras.json), data-set folder or range-scan folder (3DMatch, TUM) drawn as "
                 "frusta (default: RESULT "
                 "folder's cameras.json)");
  app.add_option("--views", opt.views,
                 "VIEWS.json of vdbscan plan drawn as planned sensor positions (default: RESULT folder's "
                 "VIEWS.json or views.json)");
  app.add_option("--frustum-depth", opt.frustum_depth,
                 "Depth of the drawn frusta, world units (0: a quarter of the median camera distance)")
      ->capture_default_str();
  app.add_option("--points", opt.points,
                 "Show this grid's active voxels as points (RESULT a .vdb or folder)");
  app.add_option("--max-points", opt.max_points, "Display budget of --points (>= 1)")->capture_default_str();
  app.add_option("--three-js", opt.viewer.three_js, "three.js to inline (the non-module build)")
      ->capture_default_str();
  app.add_option("--orbit-controls-js", opt.viewer.orbit_controls_js, "three.js OrbitControls to inline")
      ->capture_default_str();
}

int run(Context& ctx) {
  checkOutputPath(opt.out, "--out");
  try {
    opt.viewer.validate();
  } catch (const InputError& e) {
    throw InputError(std::string("--max-triangles: ") + e.what());
  }
  if (opt.frustum_depth < 0 || !std::isfinite(opt.frustum_depth))
    throw InputError("--frustum-depth: must be >= 0, got " + std::to_string(opt.frustum_depth));
  if (opt.max_points < 1) throw InputError("--max-points: must be >= 1");
  ViewerScene scene;
  std::string kind;
  {
    Timer t(ctx, "load");
    if (!opt.points.empty()) {
      scene = workspacePointsScene(opt.input, opt.points, opt.max_points);
      kind = "workspace points";
    } else {
      scene = loadViewerScene(opt.input, &kind, ctx.progress);
    }
    namespace fs = std::filesystem;
    std::string cameras = opt.cameras, views = opt.views;
    if (fs::is_directory(opt.input)) {
      const fs::path dir(opt.input);
      if (cameras.empty() && fs::exists(dir / "cameras.json")) cameras = (dir / "cameras.json").string();
      for (const char* name : {"VIEWS.json", "views.json"})
        if (views.empty() && fs::exists(dir / name)) views = (dir / name).string();
    }
    for (const auto& [file, flag] : {std::pair{cameras, "--cameras"}, std::pair{views, "--views"}})
      if (!file.empty() && !fs::exists(file))
        throw InputError(std::string(flag) + ": " + file + ": no such file");
    addCamerasAndViews(scene, cameras, views, opt.frustum_depth);
    if (!cameras.empty()) ctx.addInput(cameras);
    if (!views.empty()) ctx.addInput(views);
  }
  ctx.addInput(opt.input);
  ViewerSummary summary;
  std::string html;
  {
    Timer t(ctx, "html");
    html = viewerHtml(scene, opt.viewer, &summary);
  }
  summary.input_kind = kind;
  {
    Timer t(ctx, "write");
    writeTextAtomically(opt.out, html);
  }
  ctx.addOutput(opt.out);
  auto& p = ctx.report["parameters"];
  p["max_triangles"] = opt.viewer.max_triangles;
  p["three_js"] = opt.viewer.three_js;
  p["frustum_depth"] = opt.frustum_depth;
  if (!opt.points.empty()) {
    p["points"] = opt.points;
    p["max_points"] = opt.max_points;
  }
  ctx.report["summary"] = summary.toJson();
  ctx.print(opt.out + ": " + summary.briefReport());
  return kExitOk;
}

const bool registered = registerCommand(
    {"view", "Write a self-contained HTML page showing a result in 3-D (offline)", 92, setup, run});

}  // namespace
}  // namespace vdbscan::cli
