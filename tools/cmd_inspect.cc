// `vdbscan inspect RECON CAD --out DIR`: register a reconstruction to its CAD model, measure
// the signed deviation at every CAD vertex, and write report.json, report.html and
// deviation.ply (docs/inspection.md).
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "command.h"
#include "ct_flags.h"
#include "mesh_report.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/scenes.h"
#include "view_output.h"

namespace vdbscan::cli {
namespace {

struct InspectCliOptions {
  std::string recon, cad, out;
  double cad_scale = 1.0;
  std::string initial;  // a transform file, read into inspection.icp.initial
  std::string registered_mesh;
  bool accept_unconverged = false;
  bool no_view = false;
  InspectionOptions inspection;  // the flags below bind to its fields: the library's defaults
  ReportOptions report;
  // CT input.
  bool ct = false;
  CtFlags ct_flags;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Compare a reconstruction with its CAD model as the CT accuracy paper does\n"
      "(docs/inspection.md): register RECON to CAD by a robust ICP (point-to-plane, least-median\n"
      "rejection; --coarse global from any pose, --coarse moments for a pose the principal axes\n"
      "fix, --initial for a known one), then"
      "measure at every CAD vertex the distance to the closest point of the reconstruction,\n"
      "signed by the CAD normal (positive: the reconstruction lies outside the CAD). Vertices\n"
      "are classed planar / curved / edge / corner by the sum of the absolute dihedral angles\n"
      "around them. Writes DIR/report.json, DIR/report.html (tables, histogram, coloured\n"
      "views; self-contained), DIR/deviation.ply (CAD with a per-vertex 'deviation'\n"
      "property and colours) and DIR/view.html (the same in 3-D, docs/viewer.md; --no-view\n"
      "skips it). Meshes: PLY, OBJ, STL, OFF; CAD may also be a built-in scene\n"
      "name (vdbscan simulate --help). With --ct, RECON is a CT volume (as for `vdbscan ct`,\n"
      "or a .vdb workspace with a 'density' grid) meshed first; --threshold vpm then takes the\n"
      "CAD's volume as its reference unless --reference-volume is given.\n"
      "Examples:\n"
      "  vdbscan inspect scan.ply part.stl --samples 0.5 --units mm --out out/inspect\n"
      "  vdbscan inspect --ct phantom.vdb test-part --cad-scale 1000 --threshold mpm --sharp --out out/ct");
  app.add_option("RECON", opt.recon, "Reconstructed mesh (or, with --ct, a CT volume)")->required();
  app.add_option("CAD", opt.cad, "CAD mesh (PLY, OBJ, STL, OFF) or built-in scene name")->required();
  app.add_option("--out", opt.out, "Output folder")->required();
  addNoViewFlag(app, &opt.no_view);
  app.add_option("--cad-scale", opt.cad_scale, "Multiply the CAD's coordinates (e.g. 1000: metres to mm)")
      ->capture_default_str();
  InspectionOptions& io = opt.inspection;
  IcpOptions& icp = io.icp;
  VertexClassOptions& classes = io.deviation.classes;
  app.add_flag_callback(
      "--no-register", [] { opt.inspection.register_icp = false; },
      "Measure RECON where it is (already in the CAD frame)");
  addEnumOption(app, "--metric", icp.metric, "ICP metric");
  addEnumOption(app, "--rejection", icp.rejection, "Far pairs: lmeds (2.5 robust sigma), trimmed, none");
  app.add_option("--trim", icp.trim_fraction, "Trimmed: fraction of pairs kept")->capture_default_str();
  app.add_option("--lmeds-k", icp.lmeds_k, "Least-median: robust sigmas kept")->capture_default_str();
  app.add_option("--max-distance", icp.max_distance,
                 "ICP: drop pairs farther than this (CAD units; 0 = no limit)");
  addEnumOption(app, "--coarse", icp.coarse,
                "Pre-alignment: none (identity or --initial), moments (4 principal-axis starts), global (24+ "
                "starts about the moment frames, from any pose)");
  app.add_option("--min-component", io.min_component,
                 "Drop RECON components smaller than this fraction of the largest's area (0 = keep all)")
      ->capture_default_str();
  app.add_flag_callback(
      "--largest", [] { opt.inspection.min_component = 1.0; }, "Keep only RECON's largest component");
  app.add_option("--min-inliers", io.min_inlier_fraction,
                 "Registration fails below this fraction of points kept as pairs")
      ->capture_default_str();
  app.add_option("--max-rms", io.max_rms_fraction,
                 "Registration fails above this RMS distance, as a fraction of the CAD diagonal")
      ->capture_default_str();
  app.add_flag("--accept-unconverged", opt.accept_unconverged,
               "Exit 0 even when the registration failed (the report still says so)");
  app.add_option("--initial", opt.initial,
                 "Start transform cad_from_recon: a text file of 16 numbers (4x4, row-major) or 12 (3x4)");
  app.add_flag("--scale", icp.estimate_scale, "Also estimate a uniform scale (RECON in other units)");
  app.add_option("--max-iterations", icp.max_iterations, "ICP iterations at most")->capture_default_str();
  app.add_option("--icp-points", icp.max_points,
                 "Register a subset of at most this many RECON vertices (0 = all)")
      ->capture_default_str();
  app.add_option(
      "--samples", io.deviation.sample_spacing,
      "Refine the CAD so no edge exceeds this length: dense samples (CAD units; 0 = its vertices)");
  app.add_option("--planar-max-deg", classes.planar_max_deg, "Dihedral sum at most this: planar")
      ->capture_default_str();
  app.add_option("--edge-min-deg", classes.edge_min_deg, "Dihedral sum at least this: edge (below: curved)")
      ->capture_default_str();
  app.add_option("--corner-min-deg", classes.corner_min_deg, "Dihedral sum at least this: corner")
      ->capture_default_str();
  app.add_option("--range", opt.report.color_range,
                 "Deviation at the ends of the colour scale (0 = 95th percentile of |deviation|)");
  app.add_option("--units", opt.report.units, "Unit name shown in the report (e.g. mm)");
  app.add_option("--image-size", opt.report.image_size, "Pixels of each rendered view")
      ->capture_default_str();
  app.add_option("--registered", opt.registered_mesh,
                 "Also write RECON moved into the CAD frame (mesh file)");
  app.add_flag("--ct", opt.ct, "RECON is a CT volume: mesh it first (flags below as for `vdbscan ct`)");
  addCtThresholdFlags(app, opt.ct_flags, "--ct: ");
  app.get_option("--reference-volume")
      ->description("--ct vpm: reference volume, world units^3 (default: the CAD's)");
  addCtVolumeFlags(app, opt.ct_flags, "--ct: ");
}

Eigen::Affine3d readTransform(const std::string& path) {
  std::istringstream in(readTextFile(path));
  std::vector<double> v;
  std::string tok;
  while (in >> tok) {
    // Accept JSON-ish or comma-separated numbers too: strip brackets and commas.
    std::string clean;
    for (char c : tok)
      if (c != '[' && c != ']' && c != ',') clean += c;
    if (clean.empty()) continue;
    char* end = nullptr;
    const double x = std::strtod(clean.c_str(), &end);
    if (*end != '\0')
      throw InputError(path, 0, "not a number: '" + tok + "' (expected 12 or 16 numbers, row-major)");
    v.push_back(x);
  }
  if (v.size() != 12 && v.size() != 16) {
    throw InputError(
        path, 0,
        "expected 12 or 16 numbers (a 3x4 or 4x4 matrix, row-major), found " + std::to_string(v.size()));
  }
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 4; ++k) T(i, k) = v[i * 4 + k];
  if (v.size() == 16 && (v[12] != 0 || v[13] != 0 || v[14] != 0 || v[15] != 1)) {
    throw InputError(path, 0, "the last row of a 4x4 transform must be 0 0 0 1");
  }
  return T;
}

// --ct: the volume as `vdbscan ct` reads it, or a .vdb workspace's "density" grid.
openvdb::FloatGrid::Ptr readCtVolume(Context& ctx, const VolumeReadOptions& ro) {
  Timer t(ctx, "read");
  if (opt.recon.size() > 4 && opt.recon.substr(opt.recon.size() - 4) == ".vdb") {
    Workspace ws = Workspace::load(opt.recon);
    if (!ws.has("density")) throw InputError(opt.recon + ": the workspace has no 'density' grid");
    return ws.get<openvdb::FloatGrid>("density");
  }
  return readVolume(opt.recon, ro, nullptr, ctx.progress);
}

int run(Context& ctx) {
  InspectionOptions& io = opt.inspection;
  io.parallelism = ctx.parallelism;
  if (!opt.initial.empty()) {
    io.icp.initial = readTransform(opt.initial);
    ctx.addInput(opt.initial);
  }
  if (!(opt.cad_scale > 0)) throw InputError("--cad-scale must be positive");
  const CtFlags& ctf = opt.ct_flags;
  if (opt.ct) {
    io.ct = surfaceOptions(ctf, ctx.parallelism);  // vpm without a reference: the CAD's volume
    io.ct.detect_padding = !ctf.read.background;   // --background overrides padding detection
  }
  io.validate();
  ReportOptions& ro = opt.report;
  ro.parallelism = ctx.parallelism;
  ro.validate();

  SceneOptions cad_scale;
  cad_scale.scale = opt.cad_scale;
  const Mesh cad = [&] {
    Timer t(ctx, "read_cad");
    return loadScene(opt.cad, cad_scale);
  }();
  ctx.addInput(opt.cad);
  Mesh recon;
  InspectionResult r;
  InspectionSummary summary;
  if (opt.ct) {
    const openvdb::FloatGrid::Ptr density = readCtVolume(ctx, volumeReadOptions(ctf));
    ctx.addInput(opt.recon);
    {
      Timer t(ctx, "mesh_and_inspect");
      r = inspectCtVolume(*density, cad, io, &summary, ctx.progress);
    }
    recon = std::move(r.reconstruction);
    const CtSurfaceSummary& ss = summary.ct;
    auto& s = ctx.report["summary"]["ct"];
    s = ss.toJson();
    s["mesh"].update(meshFacts(recon, ss.topology));
    ctx.print(opt.recon + ": " + ss.briefReport());
  } else {
    if (ctf.raw_dims->count() || ctf.spacing->count() || ctf.surface.sharp_features || ctf.read.background ||
        ctf.surface.threshold.reference_volume) {
      throw InputError(
          "the CT flags (--raw-dims, --spacing, --sharp, --background, --reference-volume) need --ct");
    }
    {
      Timer t(ctx, "read_recon");
      recon = readMesh(opt.recon);
    }
    ctx.addInput(opt.recon);
    Timer t(ctx, "inspect");
    r = inspectMesh(recon, cad, io, &summary, ctx.progress);
  }
  const double samples = io.deviation.sample_spacing;
  ro.inputs = {
      {"reconstruction", opt.recon + (opt.ct ? " (CT, threshold " + ctf.threshold +
                                                   (ctf.surface.sharp_features ? ", sharp" : "") + ")"
                                             : "")},
      {"CAD", opt.cad + (opt.cad_scale != 1 ? " x " + std::to_string(opt.cad_scale) : "")},
      {"registration", !io.register_icp ? "none"
                                        : toString(io.icp.metric) + ", " + toString(io.icp.rejection) +
                                              ", start " + toString(io.icp.coarse) +
                                              (opt.initial.empty() ? "" : " from " + opt.initial)},
      {"CAD vertices", std::to_string(r.deviation.cad.vertices.size()) +
                           (samples > 0 ? " (refined to edges <= " + std::to_string(samples) + ")" : "")}};
  bool wrote_view = false;
  {
    Timer t(ctx, "report");
    writeInspectionReport(opt.out, r, summary, ro);
    for (const char* f : {"report.json", "report.html", "deviation.ply"}) ctx.addOutput(opt.out + "/" + f);
    wrote_view = writeViewHtml(
        ctx, opt.out + "/view.html", opt.no_view,
        [&] {
          return inspectionScene(r.deviation, reportColorRange(r.deviation, ro), ro.units,
                                 "inspection: " + std::filesystem::path(opt.out).filename().string());
        },
        "inspect");
    if (!opt.registered_mesh.empty()) {
      Mesh moved = recon;
      moved.transform(r.cad_from_reconstruction);
      writeMesh(opt.registered_mesh, moved);
      ctx.addOutput(opt.registered_mesh);
    }
  }
  auto& p = ctx.report["parameters"];
  p["register"] = io.register_icp;
  p["metric"] = toString(io.icp.metric);
  p["rejection"] = toString(io.icp.rejection);
  p["coarse"] = toString(io.icp.coarse);
  p["scale"] = io.icp.estimate_scale;
  p["samples"] = samples;
  p["cad_scale"] = opt.cad_scale;
  const VertexClassOptions& classes = io.deviation.classes;
  p["class_thresholds_deg"] = {classes.planar_max_deg, classes.edge_min_deg, classes.corner_min_deg};
  p["threads"] = ctx.parallelism.threads;
  if (opt.ct) {
    p["threshold"] = ctf.threshold;
    p["sharp"] = ctf.surface.sharp_features;
  }
  p["min_component"] = io.min_component;
  p["min_inlier_fraction"] = io.min_inlier_fraction;
  p["max_rms_fraction"] = io.max_rms_fraction;
  p["accept_unconverged"] = opt.accept_unconverged;
  ctx.report["summary"]["inspection"] = inspectionJson(r, summary, ro);
  ctx.print(summary.briefReport());
  ctx.print(opt.out + ": report.html, report.json, deviation.ply" +
            std::string(wrote_view ? ", view.html" : ""));
  if (summary.registration_failed) {
    // Also on stderr, so that --quiet and scripts see it; the report files say it at the top.
    std::cerr << "vdbscan inspect: registration failed (" << summary.registration_problems.front() << ")"
              << (opt.accept_unconverged ? "; accepted (--accept-unconverged)" : "") << "\n";
    if (!opt.accept_unconverged) {
      ctx.commit_on_failure = true;  // the report is what tells the user the registration failed
      return kExitFailure;
    }
  }
  return kExitOk;
}

const bool registered = registerCommand(
    {"inspect", "Register a reconstruction to its CAD model; deviation report", 80, setup, run});

}  // namespace
}  // namespace vdbscan::cli
