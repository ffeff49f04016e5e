// `vdbscan acquire --scene NAME-or-MESH --views N --out DIR`: the closed acquisition loop on a
// simulated scene (docs/range-scans.md, "The acquisition loop").
#include <filesystem>

#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/svg.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/plan/acquire.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"
#include "view_output.h"

namespace vdbscan::cli {
namespace {

struct AcquireCliOptions {
  std::string scene;
  std::string out;
  std::string baseline;  ///< "" = planned
  bool compare = false;
  bool no_view = false;
  double padding = 0.1;
  AcquireOptions loop;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Run the closed acquisition loop on a simulated scene: scan it with the range simulator\n"
      "from a first view, fuse, plan the next view (as `plan`), scan from it, fuse it in, until\n"
      "the occlusion area is under --stop-occlusion or --views are spent. --baseline runs the\n"
      "same loop with random admissible views or a uniform ring instead; --compare runs both\n"
      "baselines beside the planned loop. The sensor reports no return as free space up to\n"
      "four times the sensor's distance. Writes to --out:\n"
      "  coverage.csv    per run and view: imaged fraction of the true surface, occlusion area,\n"
      "                  predicted and measured gain\n"
      "  coverage.svg    imaged fraction against views, one line per run\n"
      "  mesh.ply        the tagged surface of the (first) run; workspace.vdb its grids\n"
      "  report.json     options, every step of every run\n"
      "  view.html       the tagged surface and the scans' frusta in 3-D (docs/viewer.md;\n"
      "                  --no-view skips it)\n"
      "Example:\n"
      "  vdbscan acquire --scene city --views 8 --compare --out city-acquire");
  app.add_option("--scene", opt.scene, "Built-in scene name or a mesh file (PLY, OBJ, STL, OFF)")->required();
  app.add_option("--out", opt.out, "Output folder (created)")->required();
  addNoViewFlag(app, &opt.no_view);
  AcquireOptions& o = opt.loop;
  app.add_option("--views", o.views, "View budget, the first view included")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  app.add_option("--baseline", opt.baseline, "Run a baseline instead of planning: random or ring")
      ->check(CLI::IsMember({"random", "ring"}));
  app.add_flag("--compare", opt.compare, "Also run the random and ring baselines");
  app.add_option("--seed", o.seed, "Random baseline: seed")->capture_default_str();
  app.add_option("--stop-occlusion", o.stop_occlusion_area, "Stop when the occlusion area is at most this")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  app.add_option("--resolution", o.fusion.resolution, "Voxels along the working box's longest side")
      ->capture_default_str()
      ->check(CLI::Range(8, 4096));
  app.add_option("--width", o.width, "Sensor image width, pixels")
      ->capture_default_str()
      ->check(CLI::Range(8, 8192));
  app.add_option("--height", o.height, "Sensor image height, pixels")
      ->capture_default_str()
      ->check(CLI::Range(8, 8192));
  app.add_option("--focal", o.focal_px, "Sensor focal length, pixels")
      ->capture_default_str()
      ->check(kFinitePositive);
  app.add_option("--candidates", o.plan.candidates, "Planner: sphere positions")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  addEnumOption(app, "--unknown", o.plan.unknown,
                "Planner: Unknown space is transparent to visibility rays (only Occupied voxels block), or "
                "blocks (conservative: predicts 8-13 % less than the scans then measure)");
  app.add_option("--padding", opt.padding, "Working box: the scene's bounds grown by this fraction")
      ->capture_default_str()
      ->check(kFinitePositive);
}

const char* colorOf(ViewPolicy p) {
  return p == ViewPolicy::Planned ? "#1b7837" : p == ViewPolicy::Ring ? "#2166ac" : "#b2182b";
}

int run(Context& ctx) {
  namespace fs = std::filesystem;
  checkOutputFolder(opt.out, "--out");
  Mesh scene;
  {
    Timer t(ctx, "scene");
    scene = loadScene(opt.scene);
  }
  ctx.addInput(opt.scene);
  AcquireOptions o = opt.loop;
  o.parallelism = ctx.parallelism;
  const Eigen::AlignedBox3d b = scene.bounds();
  const double pad = opt.padding * b.sizes().maxCoeff();
  for (int a = 0; a < 3; ++a) {
    o.fusion.box_min[a] = b.min()[a] - pad;
    o.fusion.box_max[a] = b.max()[a] + pad;
  }
  const double half_diag = 0.5 * (b.sizes() + 2 * pad * Eigen::Vector3d::Ones()).norm();
  o.fusion.range.no_return = NoReturn::Free;
  o.fusion.range.max_range = 4 * placementRadius(half_diag, o.plan.fov_deg);
  samplePointsOnSurface(scene, 20000, 1, &o.truth_points);
  try {
    o.validate();
  } catch (const InputError& e) {
    throw InputError(std::string("options: ") + e.what());
  }
  const RayCaster caster(scene);
  RangeScanOptions sim;
  sim.ring.parallelism = ctx.parallelism;
  std::uint32_t view = 0;
  const RangeSensorFn sensor = [&](const Camera& c) {
    DepthImage d = simulateDepthImage(caster, c, sim, view);
    d.name = "view_" + std::to_string(view++);
    return d;
  };

  std::vector<ViewPolicy> policies;
  policies.push_back(opt.baseline.empty() ? ViewPolicy::Planned : parseEnum<ViewPolicy>(opt.baseline));
  if (opt.compare) {
    for (ViewPolicy p : {ViewPolicy::Planned, ViewPolicy::Random, ViewPolicy::Ring})
      if (p != policies.front()) policies.push_back(p);
  }
  std::vector<AcquireSummary> runs;
  AcquireResult first;
  for (ViewPolicy p : policies) {
    Timer t(ctx, "acquire_" + toString(p));
    o.policy = p;
    view = 0;
    AcquireSummary s;
    AcquireResult r = acquire(sensor, o, &s, ctx.progress);
    if (runs.empty()) first = std::move(r);
    runs.push_back(std::move(s));
  }

  makeDirectories(opt.out);
  const auto path = [&](const char* f) { return (fs::path(opt.out) / f).string(); };
  std::string csv = "policy,";
  csv += runs.front().coverageCsv().substr(0, runs.front().coverageCsv().find('\n') + 1);
  LineChart chart;
  chart.title = "Imaged fraction of the true surface: " + opt.scene;
  chart.x_label = "views";
  chart.y_label = "imaged fraction";
  for (const auto& s : runs) {
    const std::string table = s.coverageCsv();
    std::size_t pos = table.find('\n') + 1;
    while (pos < table.size()) {
      const std::size_t end = table.find('\n', pos);
      csv += s.policy + "," + table.substr(pos, end - pos + 1);
      pos = end + 1;
    }
    ChartSeries line;
    line.label = s.policy;
    line.color = colorOf(parseEnum<ViewPolicy>(s.policy));
    for (const auto& st : s.steps) {
      line.x.push_back(st.view + 1);
      line.y.push_back(st.imaged_fraction);
    }
    chart.series.push_back(line);
  }
  {
    Timer t(ctx, "write");
    writeTextAtomically(path("coverage.csv"), csv);
    writeTextAtomically(path("coverage.svg"), lineChartSvg(chart));
    writeMesh(path("mesh.ply"), first.workspace.mesh);
    Workspace ws(first.workspace.solid->transformPtr());
    ws.insert("solid", first.workspace.solid);
    ws.insert("labels", first.workspace.labels);
    ws.setMeta("provenance",
               "vdbscan " VDBSCAN_VERSION " acquire (" + runs.front().policy + ") of " + opt.scene);
    ws.save(path("workspace.vdb"));
  }
  for (const char* f : {"coverage.csv", "coverage.svg", "mesh.ply", "workspace.vdb"}) ctx.addOutput(path(f));
  bool wrote_view = false;
  wrote_view = writeViewHtml(
      ctx, path("view.html"), opt.no_view,
      [&] {
        CameraSet scans;
        for (const DepthImage& d : first.scans) scans.push_back(d.camera);
        return fusionScene(first.workspace.mesh, "acquire (" + runs.front().policy + "): " + opt.scene,
                           scans);
      },
      "acquire");
  ctx.writeReportTo(path("report.json"));
  ctx.report["parameters"] = {{"scene", opt.scene},
                              {"views", o.views},
                              {"resolution", o.fusion.resolution},
                              {"sensor", {o.width, o.height, o.focal_px}},
                              {"plan", o.plan.toJson()},
                              {"fusion", o.fusion.toJson()}};
  ctx.report["summary"]["runs"] = nlohmann::json::array();
  for (const auto& s : runs) {
    ctx.report["summary"]["runs"].push_back(s.toJson());
    ctx.print(s.briefReport());
  }
  ctx.print("wrote " + opt.out + "/{coverage.csv,coverage.svg,mesh.ply,workspace.vdb,report.json" +
            (wrote_view ? ",view.html}" : "}"));
  return kExitOk;
}

const bool registered =
    registerCommand({"acquire", "Simulated scene -> planned range views, fused (closed loop), with baselines",
                     30, setup, run});

}  // namespace
}  // namespace vdbscan::cli
