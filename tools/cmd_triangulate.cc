// `vdbscan triangulate DATASET --out POINTS.ply`: circular marks seen in several calibrated
// views (ordinary images, or regions of one image as with a mirror rig) -> 3-D points from all
// views and from the chosen pair of views, with covariances (docs/triangulation.md).
#include <cmath>
#include <filesystem>
#include <sstream>

#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/multiview/measure_marks.h"
#include "vdbscan/synth/mark_rig.h"

namespace vdbscan::cli {
namespace {

// Flags bound to the library's options (their defaults are the library's), and the inputs.
struct TriangulateArgs {
  std::string dataset;
  std::string out;
  std::string pair_out;
  std::string cameras;
  std::string simulate;
  MarkMeasurementOptions options;
  MarkRenderOptions render;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Detect circular marks (dark dots on a bright background, or --polarity bright) in every\n"
      "view of DATASET, match them across views with the epipolar constraint, triangulate each\n"
      "from all the views that see it (DLT, then least squares on the reprojection error with\n"
      "distortion, and its covariance) and from the pair of views that shares the most marks\n"
      "weighted by the sine of the triangulation angle. DATASET is a folder of images and a\n"
      "cameras.json; a camera with a 'region' sees only that rectangle of its 'image' (several\n"
      "views in one image, as through mirrors: docs/formats.md). When DATASET/truth.json holds\n"
      "\"points_in_world\", the report gives every point's distance to the nearest true point.\n"
      "--simulate-mirror-rig DIR writes such a data set (one image, four views) and exits.\n"
      "Examples:\n"
      "  vdbscan triangulate --simulate-mirror-rig rig\n"
      "  vdbscan triangulate rig --out rig-out/marks.ply --pair-out rig-out/pair.ply --json "
      "rig-out/report.json");
  app.add_option("DATASET", opt.dataset, "Folder with images and cameras.json");
  app.add_option("--out", opt.out, "3-D points from all views (.ply, .obj)");
  app.add_option("--pair-out", opt.pair_out, "Also write the points from the chosen pair of views");
  app.add_option("--cameras", opt.cameras, "Camera file to use instead of DATASET/cameras.json");
  MarkMeasurementOptions& o = opt.options;
  addEnumOption(app, "--polarity", o.detection.polarity, "Marks darker than the background, or brighter");
  app.add_option("--max-epipolar", o.matching.max_epipolar_px,
                 "Largest distance of a match from its epipolar line, px")
      ->capture_default_str();
  app.add_option("--pixel-sigma", o.triangulation.pixel_sigma,
                 "Noise of a mark centre, px (scales the covariances)")
      ->capture_default_str();
  app.add_option("--max-rms", o.max_rms_px, "Drop points whose reprojection RMS exceeds this, px")
      ->capture_default_str();
  app.add_option("--min-area", o.detection.min_area_px, "Smallest mark area, px^2")->capture_default_str();
  app.add_option("--max-area", o.detection.max_area_px, "Largest mark area, px^2")->capture_default_str();
  app.add_option(
      "--simulate-mirror-rig", opt.simulate,
      "Write a simulated mirror-rig data set (rig.png, cameras.json, truth.json) to this folder and exit");
  app.add_option("--noise", opt.render.noise_sigma, "With --simulate-mirror-rig: image noise, grey levels")
      ->capture_default_str();
}

int simulate(Context& ctx) {
  if (!opt.dataset.empty() || !opt.out.empty())
    throw InputError("--simulate-mirror-rig writes a data set and takes no DATASET or --out");
  const std::vector<View> views = mirrorRigViews();
  const MarkTarget target = gridMarkTarget(5, 4, 15, 1.5, {0, 5});
  MarkRenderOptions ro = opt.render;
  ro.parallelism = ctx.parallelism;
  ro.validate();
  std::vector<View> named = views;
  for (View& v : named) v.image = "rig";
  makeDirectories(opt.simulate);
  const std::string dir = opt.simulate;
  writeImage(dir + "/rig.png", renderMarkImage(views, target, ro));
  writeViews(dir + "/cameras.json", named, "mm");
  nlohmann::json truth;
  truth["units"] = "mm";
  truth["mark_radius"] = target.radius;
  truth["points_in_world"] = nlohmann::json::array();
  for (const auto& c : target.centers_in_world) truth["points_in_world"].push_back(vectorJson(c));
  writeTextAtomically(dir + "/truth.json", truth.dump(2) + "\n");
  for (const char* f : {"/rig.png", "/cameras.json", "/truth.json"}) ctx.addOutput(dir + f);
  ctx.report["parameters"] = {{"noise", ro.noise_sigma}, {"marks", target.centers_in_world.size()}};
  ctx.print("wrote " + dir + "/rig.png (four views of " + std::to_string(target.centers_in_world.size()) +
            " marks), cameras.json, truth.json");
  return kExitOk;
}

int run(Context& ctx) {
  if (!opt.simulate.empty()) return simulate(ctx);
  if (opt.dataset.empty()) throw InputError("give DATASET (a folder of images and cameras.json)");
  if (opt.out.empty()) throw InputError("give --out POINTS.ply");
  MarkMeasurementOptions mo = opt.options;
  mo.parallelism = ctx.parallelism;
  mo.validate();

  const Dataset set = [&] {
    Timer t(ctx, "read");
    DatasetOptions dso;
    dso.cameras_file = opt.cameras;
    dso.shared_images = true;
    return openDataset(opt.dataset, dso);
  }();
  ctx.addInput(set.camera_file);
  std::vector<bool> listed(set.image_paths.size(), false);
  for (const int i : set.image_of_view)
    if (!listed[static_cast<size_t>(i)]) {
      listed[static_cast<size_t>(i)] = true;
      ctx.addInput(set.image_paths[static_cast<size_t>(i)]);
    }
  const MarkMeasurement m = [&] {
    Timer t(ctx, "measure");
    return measureMarks(set, mo, ctx.progress);
  }();
  if (m.points.empty())
    throw InputError(opt.dataset + ": no mark was matched in two views (" + m.matching.briefReport() + ")");

  // Optional ground truth.
  std::vector<Eigen::Vector3d> truth;
  const std::string truth_file = (std::filesystem::path(opt.dataset) / "truth.json").string();
  if (std::filesystem::exists(truth_file)) {
    const nlohmann::json t = nlohmann::json::parse(readTextFile(truth_file), nullptr, false);
    if (t.is_discarded() || !t.contains("points_in_world") || !t["points_in_world"].is_array())
      throw InputError(truth_file + ": expected an object with an array 'points_in_world'");
    for (const auto& p : t["points_in_world"]) {
      if (!p.is_array() || p.size() != 3 || !p[0].is_number() || !p[1].is_number() || !p[2].is_number())
        throw InputError(truth_file + ": every entry of 'points_in_world' must be 3 numbers");
      truth.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
    }
    ctx.addInput(truth_file);
  }
  auto nearestTruth = [&](const Eigen::Vector3d& x) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& t : truth) best = std::min(best, (t - x).norm());
    return best;
  };

  Mesh all, pair;
  for (const MeasuredMark& p : m.points) {
    all.vertices.push_back(p.all_views.point_in_world);
    if (p.in_best_pair) pair.vertices.push_back(p.best_pair.point_in_world);
  }
  {
    Timer t(ctx, "write");
    writeMesh(opt.out, all);
    ctx.addOutput(opt.out);
    if (!opt.pair_out.empty()) {
      writeMesh(opt.pair_out, pair);
      ctx.addOutput(opt.pair_out);
    }
  }
  ctx.report["parameters"] = {
      {"polarity", toString(mo.detection.polarity)}, {"max_epipolar_px", mo.matching.max_epipolar_px},
      {"pixel_sigma", mo.triangulation.pixel_sigma}, {"max_rms_px", mo.max_rms_px},
      {"min_area_px", mo.detection.min_area_px},     {"max_area_px", mo.detection.max_area_px},
      {"threads", ctx.parallelism.threads}};
  nlohmann::json s = m.toJson();
  s["units"] = set.units;
  // Against the ground truth: every point's distance to the nearest true point.
  double err_all_sum = 0, err_all_max = 0, err_pair_sum = 0, err_pair_max = 0;
  int n_pair = 0;
  if (!truth.empty()) {
    for (std::size_t k = 0; k < m.points.size(); ++k) {
      const MeasuredMark& p = m.points[k];
      const double e = nearestTruth(p.all_views.point_in_world);
      s["points"][k]["all_views"]["error"] = e;
      err_all_sum += e;
      err_all_max = std::max(err_all_max, e);
      if (p.in_best_pair) {
        const double ep = nearestTruth(p.best_pair.point_in_world);
        s["points"][k]["best_pair"]["error"] = ep;
        err_pair_sum += ep;
        err_pair_max = std::max(err_pair_max, ep);
        ++n_pair;
      }
    }
    s["truth"] = {{"file", truth_file},
                  {"all_views_mean_error", err_all_sum / static_cast<double>(m.points.size())},
                  {"all_views_max_error", err_all_max},
                  {"best_pair_mean_error", n_pair ? err_pair_sum / n_pair : 0.0},
                  {"best_pair_max_error", err_pair_max}};
  }
  ctx.report["summary"] = s;

  ctx.print(m.briefReport());
  std::ostringstream line;
  line.precision(3);
  line << m.points.size() << " points, mean 1-sigma " << s["mean_sigma"].get<double>() << " "
       << (set.units.empty() ? "units" : set.units) << " (for " << mo.triangulation.pixel_sigma << " px)";
  ctx.print(line.str());
  if (!truth.empty()) {
    std::ostringstream t;
    t.precision(3);
    t << "against truth.json: all views mean " << err_all_sum / static_cast<double>(m.points.size())
      << ", max " << err_all_max << "; pair mean " << (n_pair ? err_pair_sum / n_pair : 0.0) << ", max "
      << err_pair_max;
    ctx.print(t.str());
  }
  ctx.print("wrote " + opt.out + (opt.pair_out.empty() ? "" : " and " + opt.pair_out));
  return kExitOk;
}

const bool registered = registerCommand(
    {"triangulate", "Marks in several calibrated views -> 3-D points (all views and best pair)", 75, setup,
     run});

}  // namespace
}  // namespace vdbscan::cli
