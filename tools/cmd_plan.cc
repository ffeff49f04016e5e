// `vdbscan plan WORKSPACE.vdb --out VIEWS.json`: next-best-view planning over a fused workspace
// (docs/range-scans.md, "Planning").
#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/plan/plan.h"

namespace vdbscan::cli {
namespace {

struct PlanCliOptions {
  std::string workspace;
  std::string out;
  std::string mesh;
  std::vector<double> positions;
  std::string mask;
  std::string mask_grid = "placement";
  std::string plan_volume;
  PlanOptions plan;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Plan the next views of a range scanner over a fused workspace (Reed & Allen): the\n"
      "occlusion-tagged surface is clustered into patches; a candidate sensor position sees a\n"
      "patch within its standoff, breakdown angle and field of view when the ray from the patch\n"
      "to it, marched through the workspace's sparse tree, is not blocked. Views are ranked\n"
      "greedily by the patch area no better view sees; patches no admissible position sees are\n"
      "listed as unreachable. Writes VIEWS.json: views (rank, position, look_at,\n"
      "predicted_gain), targets (name, area, centroid, normal) and unreachable targets.\n"
      "Example:\n"
      "  vdbscan fuse data/city --out city-fused\n"
      "  vdbscan plan city-fused/workspace.vdb --mesh city-fused/mesh.ply --elevation 0,90 \\\n"
      "      --out city-views.json --plan-volume city-plan.vdb\n"
      "--placement mask --mask ARM.vdb takes the candidate positions from the active voxels of a\n"
      "bool grid (e.g. what an arm can reach); --plan-volume FILE.vdb writes the plan volume, the\n"
      "visible target area from every cell of a grid over the placement region (Reed & Allen);\n"
      "--plan-volume-target target_007 adds the positions that see that one patch (grid\n"
      "plan_volume_target_007). --score density ranks views by expected samples (area x\n"
      "cos(angle) x (radius / distance)^2) instead of area.");
  app.add_option("WORKSPACE", opt.workspace, "workspace.vdb of `fuse` (grids 'solid' and 'labels')")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--out", opt.out, "Views file (JSON)")->required();
  app.add_option("--mesh", opt.mesh,
                 "Tagged mesh.ply of the same `fuse` run (default: faces tagged from the labels)")
      ->check(CLI::ExistingFile);
  PlanOptions& p = opt.plan;
  app.add_option("--views", p.views, "Ranked views to return")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  addEnumOption(app, "--placement", p.placement,
                "Sensor positions: sphere, ring, poses (--positions) or mask (--mask)");
  app.add_option("--mask", opt.mask,
                 "Placement mask: a .vdb whose bool grid's active voxels are the allowed positions")
      ->check(CLI::ExistingFile);
  app.add_option("--mask-grid", opt.mask_grid, "Grid of --mask to use")->capture_default_str();
  app.add_option("--plan-volume", opt.plan_volume,
                 "Also write the plan volume (grid 'plan_volume': visible target area per sensor position) "
                 "to this .vdb");
  app.add_option("--plan-volume-cells", p.plan_volume_cells,
                 "Cells per side of the plan volume (with --plan-volume)")
      ->check(CLI::Range(2, 512));
  app.add_option("--plan-volume-target", p.plan_volume_targets,
                 "Also write the plan volume of this target (a name from VIEWS.json, e.g. target_007; "
                 "repeatable) as grid plan_volume_NAME (with --plan-volume)");
  addEnumOption(app, "--score", p.score,
                "Rank views by the area they see, or by density: area x the samples per unit area "
                "relative to a head-on view from the placement radius");
  app.add_option("--candidates", p.candidates, "Sphere points, or ring azimuths per level")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  app.add_option("--radius", p.radius, "Distance of sphere and ring positions from the box centre (0 = fit)")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  app.add_option_function<std::vector<double>>(
         "--elevation",
         [](const std::vector<double>& e) {
           opt.plan.elevation_min_deg = e[0];
           opt.plan.elevation_max_deg = e[1];
         },
         "Elevation limits MIN,MAX of sphere and ring positions, degrees (default -90,90)")
      ->delimiter(',')
      ->expected(2);
  app.add_option("--ring-levels", p.ring_levels, "Ring elevations between the limits")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  app.add_option("--positions", opt.positions, "Sensor positions x,y,z,x,y,z,... for --placement poses")
      ->delimiter(',');
  app.add_option("--standoff-min", p.standoff_min, "Closest sensor-to-surface distance, world units")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  app.add_option("--standoff-max", p.standoff_max, "Farthest sensor-to-surface distance (0 = no limit)")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  app.add_option("--breakdown", p.breakdown_deg, "Largest angle between surface normal and view ray, degrees")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 90.0));
  app.add_option("--fov", p.fov_deg, "Full angle of the sensor's viewing cone, degrees")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 180.0));
  addEnumOption(app, "--unknown", p.unknown, "Unknown space blocks visibility rays, or is transparent");
  app.add_option("--cluster", p.cluster_voxels, "Patch cell edge, voxels")
      ->capture_default_str()
      ->check(kFinitePositive);
  app.add_option("--direction-bins", p.direction_bins,
                 "Direction table: bins in latitude (twice in longitude)")
      ->capture_default_str()
      ->check(CLI::Range(4, 1024));
}

int run(Context& ctx) {
  PlanOptions po = opt.plan;
  po.parallelism = ctx.parallelism;
  if (opt.positions.size() % 3 != 0) throw InputError("--positions: expected x,y,z triples");
  for (std::size_t k = 0; k + 2 < opt.positions.size(); k += 3)
    po.positions.emplace_back(opt.positions[k], opt.positions[k + 1], opt.positions[k + 2]);
  if (!opt.plan_volume.empty() && po.plan_volume_cells == 0) po.plan_volume_cells = 64;
  if (opt.plan_volume.empty() && po.plan_volume_cells != 0)
    throw InputError("--plan-volume-cells: give --plan-volume FILE.vdb to write the plan volume to");
  if (opt.plan_volume.empty() && !po.plan_volume_targets.empty())
    throw InputError("--plan-volume-target: give --plan-volume FILE.vdb to write the plan volumes to");
  if (po.placement == Placement::Mask) {
    if (opt.mask.empty()) throw InputError("--placement mask: give --mask MASK.vdb");
    const Workspace m = Workspace::load(opt.mask);
    if (!m.has(opt.mask_grid)) throw InputError(opt.mask + ": no grid '" + opt.mask_grid + "' (--mask-grid)");
    po.placement_mask = m.get<openvdb::BoolGrid>(opt.mask_grid);
    ctx.addInput(opt.mask);
  } else if (!opt.mask.empty()) {
    throw InputError("--mask: only with --placement mask");
  }
  if (!opt.plan_volume.empty()) checkOutputPath(opt.plan_volume, "--plan-volume");
  try {
    po.validate();
  } catch (const InputError& e) {
    throw InputError(std::string("options: ") + e.what());
  }
  checkOutputPath(opt.out, "--out");
  FusionResult ws;
  {
    Timer t(ctx, "read");
    const Workspace w = Workspace::load(opt.workspace);
    if (!w.has("solid") || !w.has("labels"))
      throw InputError(opt.workspace + ": not a fused workspace (needs the grids 'solid' and 'labels')");
    ws.solid = w.get<openvdb::BoolGrid>("solid");
    ws.labels = w.get<openvdb::Int32Grid>("labels");
    ctx.addInput(opt.workspace);
    if (!opt.mesh.empty()) {
      ws.mesh = readMesh(opt.mesh);
      if (!ws.mesh.hasLabels()) throw InputError(opt.mesh + ": no face property 'label' (not a tagged mesh)");
      ctx.addInput(opt.mesh);
    }
  }
  PlanSummary s;
  PlanResult r;
  {
    Timer t(ctx, "plan");
    r = planViews(ws, po, &s, ctx.progress);
  }
  nlohmann::json doc = r.toJson();
  doc["parameters"] = po.toJson();
  doc["summary"] = s.toJson();
  writeTextAtomically(opt.out, doc.dump(2) + "\n");
  ctx.addOutput(opt.out);
  if (r.plan_volume) {
    Workspace pv(r.plan_volume->transformPtr());
    pv.insert("plan_volume", r.plan_volume);
    for (const auto& g : r.target_plan_volumes) pv.insert(g->getName(), g);
    pv.setMeta("provenance", "vdbscan " VDBSCAN_VERSION " plan of " + opt.workspace);
    pv.setMeta("parameters", po.toJson().dump());
    pv.save(opt.plan_volume);
    ctx.addOutput(opt.plan_volume);
  }
  ctx.report["parameters"] = po.toJson();
  ctx.report["summary"] = s.toJson();
  ctx.print(s.briefReport());
  for (const auto& v : r.views) {
    ctx.print("view " + std::to_string(v.rank) + ": position " + std::to_string(v.position.x()) + "," +
              std::to_string(v.position.y()) + "," + std::to_string(v.position.z()) + " gain " +
              std::to_string(v.predicted_gain));
  }
  ctx.print("wrote " + opt.out);
  return kExitOk;
}

const bool registered = registerCommand(
    {"plan", "Fused workspace -> ranked next views, predicted gains, unreachable targets", 29, setup, run});

}  // namespace
}  // namespace vdbscan::cli
