// `vdbscan view RESULT --out VIEW.html`: one self-contained HTML page that shows a mesh, a
// workspace or a result folder in 3-D, offline (docs/viewer.md).
#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/view/viewer.h"

namespace vdbscan::cli {
namespace {

struct ViewCommandOptions {
  std::string input;
  std::string out;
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
      "Examples:\n"
      "  vdbscan view out/torus --out out/torus/view.html\n"
      "  vdbscan view out/inspect --out out/inspect/view.html");
  app.add_option("RESULT", opt.input, "Mesh file, workspace .vdb or result folder")->required();
  app.add_option("--out", opt.out, "The HTML file to write")->required();
  app.add_option("--max-triangles", opt.viewer.max_triangles, "Display budget in triangles (>= 1000)")
      ->capture_default_str();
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
  ViewerScene scene;
  std::string kind;
  {
    Timer t(ctx, "load");
    scene = loadViewerScene(opt.input, &kind, ctx.progress);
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
  ctx.report["summary"] = summary.toJson();
  ctx.print(opt.out + ": " + summary.briefReport());
  return kExitOk;
}

const bool registered = registerCommand(
    {"view", "Write a self-contained HTML page showing a result in 3-D (offline)", 92, setup, run});

}  // namespace
}  // namespace vdbscan::cli
