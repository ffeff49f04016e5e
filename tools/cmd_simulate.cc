// `vdbscan simulate turntable`: render a synthetic turntable data set (colour images, exact
// masks, cameras, ground truth) from a built-in scene or a mesh file. `simulate ct`: a CT
// phantom volume (synth/ct_phantom.h) written as NRRD. `simulate range`: depth cameras on a
// ring (synth/range.h) written in the 3DMatch layout (io/range_io.h).
#include <filesystem>
#include <sstream>

#include "command.h"
#include "ct_flags.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/range_io.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/synth/board_scans.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan::cli {
namespace {

struct SimulateArgs {
  std::string kind;
  std::string scene;
  std::string out;
  TurntableOptions turntable;
  SceneOptions scene_options;
  std::string up = "z";
  std::vector<double> distortion;
  std::vector<int> background;
  std::vector<double> principal_offset, off_frame_shift;  // captures from other rigs
  std::string units;
  bool overwrite = false;
  // simulate ct
  CtPhantomOptions phantom;
  std::vector<double> ct_spacing;
  SampleType ct_type = SampleType::Float32;
  CLI::Option* ct_thickness = nullptr;  // given on the command line, or the default to scale
  CLI::Option* ct_margin = nullptr;
} args;

// --- simulate range -----------------------------------------------------------------------
struct RangeArgs {
  std::string sensor = "depth";
  RangeScanOptions scan;
  double depth_scale = 1000;
  std::string format = "3dmatch";  // or "ply": point clouds with their sensor poses
  CLI::App* app = nullptr;         // the ring flags are shared with turntable; range has its own defaults
} range_args;

void addRangeFlags(CLI::App& app) {
  range_args.app = &app;
  app.add_option("--sensor", range_args.sensor,
                 "range: sensor model: depth (a pinhole depth camera), stripe (a laser stripe scanner swept "
                 "linearly), line (a line scanner beside a turntable)")
      ->check(CLI::IsMember({"depth", "stripe", "line"}))
      ->capture_default_str();
  app.add_option("--profiles", range_args.scan.line_profiles, "range, line: profiles per scan")
      ->capture_default_str();
  app.add_option("--sweep", range_args.scan.line_sweep_deg, "range, line: turntable sweep per scan, degrees")
      ->capture_default_str();
  app.add_option("--depth-noise", range_args.scan.noise_sigma,
                 "range: Gaussian noise on each reading, world units")
      ->capture_default_str();
  app.add_option("--dropout", range_args.scan.dropout, "range: fraction of returns dropped")
      ->capture_default_str();
  app.add_option("--depth-scale", range_args.depth_scale, "range: PNG depth values per world unit")
      ->capture_default_str();
  app.add_option("--format", range_args.format,
                 "range: 3dmatch (depth PNGs) or ply (cloud-NNNNNN.ply point clouds in the sensor frame "
                 "with cloud-NNNNNN.pose.txt)")
      ->check(CLI::IsMember({"3dmatch", "ply"}))
      ->capture_default_str();
}

int runRange(Context& ctx) {
  if (args.scene.empty()) throw InputError("simulate range needs --scene NAME-or-MESH");
  if (args.out.empty()) throw InputError("simulate range needs --out DIR");
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(args.out, ec) && !fs::is_empty(args.out, ec) &&
      !fs::exists(fs::path(args.out) / "camera-intrinsics.txt") &&
      !fs::exists(fs::path(args.out) / "cloud-000000.ply") &&
      !fs::exists(fs::path(args.out) / "stripe-scanner.txt") &&
      !fs::exists(fs::path(args.out) / "line-scanner.txt") && !args.overwrite) {
    throw InputError(
        args.out +
        ": the folder is not empty and holds no simulated range scans; choose another --out or pass "
        "--overwrite");
  }
  fs::remove_all(fs::path(args.out) / "seq-01", ec);  // stale frames would join the new set
  if (fs::is_directory(args.out, ec)) {
    std::vector<fs::path> stale;  // stale clouds and fan scans too
    for (const auto& e : fs::directory_iterator(args.out, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("cloud-", 0) == 0 || name.rfind("stripe-", 0) == 0 || name.rfind("line-", 0) == 0)
        stale.push_back(e.path());
    }
    for (const auto& f : stale) fs::remove(f, ec);
  }
  const RangeModel sensor = parseEnum<RangeModel>(range_args.sensor);
  if (sensor != RangeModel::Pinhole && range_args.app->get_option("--format")->count() > 0)
    throw InputError(
        "--format: stripe and line scans have their own layout (docs/formats.md); --format is for "
        "--sensor depth");
  if (range_args.format == "ply" || sensor != RangeModel::Pinhole) {
    // A 3DMatch camera would hide the clouds or the fan scans from the reader.
    fs::remove(fs::path(args.out) / "camera-intrinsics.txt", ec);
    fs::remove(fs::path(args.out) / "camera-distortion.txt", ec);
  }
  RangeScanOptions o = range_args.scan;
  o.sensor = sensor;
  const TurntableOptions& t = args.turntable;
  // The ring flags: given values, else the range simulator's defaults.
  auto given = [](const char* flag) { return range_args.app->get_option(flag)->count() > 0; };
  if (given("--views")) o.ring.views = t.views;
  if (given("--width")) o.ring.width = t.width;
  if (given("--height")) o.ring.height = t.height;
  if (given("--focal")) o.ring.focal_px = t.focal_px;
  if (given("--elevation")) o.ring.elevation_deg = t.elevation_deg;
  o.ring.distance = t.distance;
  o.ring.start_azimuth_deg = t.start_azimuth_deg;
  o.ring.object_scale = t.object_scale;
  o.ring.up = args.up == "x"   ? Eigen::Vector3d::UnitX()
              : args.up == "y" ? Eigen::Vector3d::UnitY()
                               : Eigen::Vector3d::UnitZ();
  if (!args.distortion.empty()) {
    o.ring.distortion = Distortion{args.distortion[0], args.distortion[1], args.distortion[2],
                                   args.distortion[3], args.distortion[4]};
  }
  o.ring.parallelism = ctx.parallelism;
  o.validate();
  if (!(range_args.depth_scale > 0)) throw InputError("--depth-scale must be > 0");
  const bool built_in = isSceneName(args.scene);
  Mesh scene;
  {
    Timer timer(ctx, "load_scene");
    scene = loadScene(args.scene, args.scene_options);
  }
  if (!built_in) ctx.addInput(args.scene);
  std::vector<DepthImage> scans;
  {
    Timer timer(ctx, "render");
    scans = simulateRangeScans(scene, o, ctx.progress);
  }
  std::vector<std::string> files;
  {
    Timer timer(ctx, "write");
    files = sensor != RangeModel::Pinhole ? writeFanScene(args.out, scans)
            : range_args.format == "ply"  ? writePlyCloudScene(args.out, scans)
                                          : write3DMatchScene(args.out, scans, range_args.depth_scale);
    if (o.ring.object_scale != 1.0) scene.transform(Eigen::Affine3d(Eigen::Scaling(o.ring.object_scale)));
    const std::string gt = (fs::path(args.out) / "ground_truth.ply").string();
    writeMesh(gt, scene);
    files.push_back(gt);
  }
  ctx.addOutput(args.out);
  for (const auto& f : files) ctx.addOutput(f);
  auto& p = ctx.report["parameters"];
  p["kind"] = "range";
  p["sensor"] = range_args.sensor;
  p["scene"] = args.scene;
  p["views"] = o.ring.views;
  p["width"] = o.ring.width;
  p["height"] = o.ring.height;
  p["focal_px"] = o.ring.focal_px;
  p["elevation_deg"] = o.ring.elevation_deg;
  p["noise"] = o.noise_sigma;
  p["dropout"] = o.dropout;
  p["depth_scale"] = range_args.depth_scale;
  p["format"] = sensor == RangeModel::Pinhole ? range_args.format : range_args.sensor;
  if (sensor == RangeModel::Line) {
    p["profiles"] = o.line_profiles;
    p["sweep_deg"] = o.line_sweep_deg;
  }
  std::size_t returns = 0;
  for (const auto& s : scans) returns += s.returns();
  ctx.report["summary"] = {{"views", scans.size()}, {"returns", returns}};
  std::ostringstream line;
  const char* what = sensor == RangeModel::Stripe ? " stripe scans"
                     : sensor == RangeModel::Line ? " line scans"
                                                  : " depth views";
  line << "wrote " << scans.size() << what << " of '" << args.scene << "' (" << scans.front().width() << "x"
       << scans.front().height() << " readings, " << returns << " returns) to " << args.out
       << (sensor == RangeModel::Stripe ? " in the stripe layout"
           : sensor == RangeModel::Line ? " in the line layout"
           : range_args.format == "ply" ? " as PLY point clouds"
                                        : " in the 3DMatch layout")
       << "; fuse with: vdbscan fuse " << args.out << " --out FUSED";
  ctx.print(line.str());
  return kExitOk;
}
// --- end of simulate range -----------------------------------------------------------------

// --- simulate laser-board (#18) ------------------------------------------------------------
// 3-D laser scans of a board in clutter with the camera's photographs (synth/board_scans.h),
// the point files, images and intrinsics `vdbscan calib-laser` reads (docs/laser-camera.md).
struct LaserBoardArgs {
  BoardScanOptions scan;
} laser_board_args;

void addLaserBoardFlags(CLI::App& app) {
  BoardScanOptions& o = laser_board_args.scan;
  app.add_option("--board-poses", o.poses, "laser-board: board poses (views)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--range-noise", o.range_noise, "laser-board: Gaussian range noise along each ray, mm")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  app.add_flag("--parallel-boards", o.parallel,
               "laser-board: every board with the same normal (degenerate data, for the warning path)");
  app.add_option("--board-seed", o.seed, "laser-board: seed of the poses and the noise")
      ->capture_default_str();
}

int runLaserBoard(Context& ctx) {
  if (args.out.empty()) throw InputError("simulate laser-board needs --out DIR");
  BoardScanOptions o = laser_board_args.scan;
  if (o.parallel) o.min_tilt_deg = o.max_tilt_deg = 20;
  BoardScans set;
  std::pair<std::vector<std::string>, std::vector<std::string>> paths;
  {
    Timer timer(ctx, "render_and_write");
    set = simulateBoardScans(o);
    paths = writeBoardScans(set, o, args.out);
  }
  for (const auto& f : paths.first) ctx.addOutput(f);
  for (const auto& f : paths.second) ctx.addOutput(f);
  ctx.addOutput(args.out + "/intrinsics.yml");
  ctx.addOutput(args.out + "/truth.json");
  auto& p = ctx.report["parameters"];
  p["kind"] = "laser-board";
  p["poses"] = o.poses;
  p["range_noise"] = o.range_noise;
  p["parallel_boards"] = o.parallel;
  p["seed"] = o.seed;
  std::size_t points = 0;
  for (const auto& s : set.scans) points += s.size();
  const Eigen::AngleAxisd aa(set.cam_from_laser.rotation());
  const Eigen::Vector3d t = set.cam_from_laser.translation();
  char line[256];
  std::snprintf(line, sizeof(line),
                "%d views of a 7x5 board (30 mm squares) in clutter, %zu points in all, range noise %.3g mm; "
                "cam_from_laser: rotation %.3f deg, translation (%.1f, %.1f, %.1f) mm (truth.json)",
                o.poses, points, o.range_noise, aa.angle() * 180 / M_PI, t.x(), t.y(), t.z());
  ctx.report["summary"] = {{"views", o.poses}, {"points", points}};
  ctx.print(line);
  return kExitOk;
}

void setup(CLI::App& app) {
  app.description(
      "Render a synthetic data set with exact ground truth.\n"
      "\n"
      "  turntable  a camera on a ring around the object (= the object on a turntable): colour\n"
      "             images DIR/view_000.png..., exact silhouettes DIR/masks/view_000.png...,\n"
      "             DIR/cameras.json, DIR/ground_truth.ply (the scene, world units) and\n"
      "             DIR/manifest.json. The folder is a data set for `vdbscan hull` and friends.\n"
      "  ct         a CT scan of the object (partial volume, slice profile, in-plane blur,\n"
      "             noise, tilt about the scanner x axis) as one NRRD volume --out FILE.nrrd\n"
      "             that `vdbscan ct` reads. Lengths in the scene's units (metres unless\n"
      "             --scale): the defaults are the CT paper's scanner (0.205 mm pixels, 1.5 mm\n"
      "             slices every 1 mm), multiplied by --scale.\n"
      "  range      depth cameras on the ring (--sensor depth): DIR/camera-intrinsics.txt,\n"
      "             DIR/seq-01/frame-NNNNNN.depth.png (16-bit, --depth-scale per world unit,\n"
      "             millimetres for a scene in metres) + frame-NNNNNN.pose.txt (camera-to-world),\n"
      "             the 3DMatch layout `vdbscan fuse` reads, and DIR/ground_truth.ply.\n"
      "             Defaults: 8 views of 320x240 px, focal 300 px, elevation 30 deg.\n"
      "             --sensor stripe: a laser stripe scanner at each ring position (--width rays\n"
      "             per fan, --height stripe positions): DIR/stripe-scanner.txt and\n"
      "             DIR/stripe-NNNNNN.range.pfm + .pose.txt. --sensor line: a line scanner\n"
      "             beside a turntable (--profiles per --sweep degrees, elevations from\n"
      "             +--elevation to -): DIR/line-scanner.txt, DIR/line-NNNNNN.range.pfm +\n"
      "             .poses.txt (docs/formats.md).\n"
      "\n"
      "Built-in scenes (metres): sphere, torus, box, box-holes, box-dent (a pit the visual hull\n"
      "cannot see), bowl, test-part (1 x 4 x 9 cm), city (three boxes hiding each other); or\n"
      "give a mesh file (.ply .obj .stl .off). The turntable axis is --up through the centre of\n"
      "the object's bounding box; --distance 0 places the cameras so the object is fully seen.\n"
      "\n"
      "Example:\n"
      "  vdbscan simulate turntable --scene box-dent --views 36 --out data/dent\n"
      "  vdbscan simulate turntable --scene bunny.obj --up y --width 1024 --height 768 "
      "--focal 1200 --out data/bunny\n"
      "  vdbscan simulate ct --scene test-part --blur 0.3e-3 --noise 10 --air -1000 --material 2000 "
      "--out part.nrrd");
  app.add_option("KIND", args.kind, "What to simulate: turntable, range, ct or laser-board")
      ->required()
      ->check(CLI::IsMember({"turntable", "range", "ct", "laser-board"}));
  app.add_option("--scene", args.scene, "Built-in scene name or mesh file");
  app.add_option("--out", args.out, "Output data-set folder (created); ct: the NRRD volume file");
  CtPhantomOptions& ph = args.phantom;
  app.add_option("--spacing", args.ct_spacing,
                 "ct: pixel x, y and slice step z, world units (default 0.205e-3,0.205e-3,1e-3 x scale)")
      ->delimiter(',')
      ->expected(3);
  args.ct_thickness =
      app.add_option("--slice-thickness", ph.slice_thickness,
                     "ct: width of the slice profile, world units (default 1.5e-3 x scale; 0 = point)");
  app.add_option("--blur", ph.blur_sigma,
                 "ct: in-plane Gaussian point-spread sigma, world units (default 0)");
  app.add_option("--tilt", ph.tilt_deg,
                 "ct: part rotated about the scanner x axis through its centroid, degrees")
      ->capture_default_str();
  app.add_option("--air", ph.background_value, "ct: value of empty space")->capture_default_str();
  app.add_option("--material", ph.material_value, "ct: value of fully covered voxels")->capture_default_str();
  app.add_option("--noise", ph.noise_sigma, "ct: Gaussian noise sigma, value units")->capture_default_str();
  args.ct_margin =
      app.add_option("--margin", ph.margin, "ct: air around the part, world units (default 2e-3 x scale)");
  app.add_option("--seed", ph.seed, "ct: noise seed")->capture_default_str();
  app.add_option("--subsamples", ph.subsamples, "ct: sub-sample rows per pixel across y (x is exact)")
      ->capture_default_str();
  app.add_option("--slice-subsamples", ph.slice_subsamples, "ct: sub-samples across the slice profile")
      ->capture_default_str();
  addEnumOption(app, "--type", args.ct_type, "ct: NRRD sample type: float32 or int16 (rounded)",
                {"float32", "int16", "uint16"});
  TurntableOptions& t = args.turntable;
  app.add_option("--views", t.views, "Number of views on the ring")->capture_default_str();
  app.add_option("--width", t.width, "Image width, pixels")->capture_default_str();
  app.add_option("--height", t.height, "Image height, pixels")->capture_default_str();
  app.add_option("--focal", t.focal_px, "Focal length, pixels")->capture_default_str();
  app.add_option("--distance", t.distance,
                 "Camera to object centre, world units (0 = automatic: object fully in view)")
      ->capture_default_str();
  app.add_option("--elevation", t.elevation_deg, "Camera elevation above the object centre, degrees")
      ->capture_default_str();
  app.add_option("--start-azimuth", t.start_azimuth_deg, "Azimuth of the first view, degrees")
      ->capture_default_str();
  app.add_option("--up", args.up, "Turntable axis: x, y or z (the bunny is y-up)")
      ->check(CLI::IsMember({"x", "y", "z"}))
      ->capture_default_str();
  app.add_flag("--texture,!--no-texture", t.texture, "Procedural 3-D checker texture (default on)");
  app.add_flag("--shadows", t.shadows, "Cast shadows in the colour images");
  app.add_option("--background", args.background, "Background colour R,G,B (0..255), default 0,0,0")
      ->delimiter(',')
      ->expected(3);
  app.add_option("--distortion", args.distortion, "Lens distortion k1,k2,p1,p2,k3 (OpenCV order)")
      ->delimiter(',')
      ->expected(5);
  // Captures from other rigs: the intrinsics of a cropped sensor or an SfM upgrade, and an
  // object that leaves some images.
  app.add_option("--aspect", t.aspect, "Pixel aspect fy / fx (non-square pixels)")->capture_default_str();
  app.add_option("--skew", t.skew, "Skew K(0,1) as a fraction of fx")->capture_default_str();
  app.add_option("--principal-offset", args.principal_offset,
                 "Principal point minus the image centre DX,DY, pixels (the images a crop of a larger "
                 "sensor; the cameras turn so that the object stays centred)")
      ->delimiter(',')
      ->expected(2);
  app.add_option("--off-frame-every", t.off_frame_every,
                 "Aim every N-th view off the object so that part of it leaves the image (0 = none)")
      ->capture_default_str();
  app.add_option("--off-frame-shift", args.off_frame_shift,
                 "Where those views put the object centre: image centre + DX,DY times the image size "
                 "(default 0.35,0)")
      ->delimiter(',')
      ->expected(2);
  app.add_flag("--projection-matrices", t.projection_matrices,
               "Write the cameras as projections.txt (one 3x4 matrix P = s K [R | t] per line, each with "
               "its own scale and sign, as structure from motion gives them) instead of cameras.json");
  app.add_option("--supersampling", t.supersampling, "Samples per pixel along each axis")
      ->capture_default_str();
  app.add_option("--scale", t.object_scale, "Scale the object by this factor (1000: metres -> millimetres)")
      ->capture_default_str();
  app.add_option("--units", args.units,
                 "World unit recorded in the files (default: m, mm for --scale 1000, "
                 "'unknown' for a mesh file)");
  app.add_option("--resolution", args.scene_options.resolution, "Segments around curved built-in scenes")
      ->capture_default_str();
  app.add_option("--holes", args.scene_options.holes, "Holes of the box-holes scene (its genus)")
      ->capture_default_str();
  addRangeFlags(app);
  addLaserBoardFlags(app);
  app.add_flag("--overwrite", args.overwrite,
               "Write into a non-empty --out that holds no simulated data set (a previous one is always "
               "replaced)");
}

std::string defaultUnits(bool built_in, double scale) {
  if (!built_in) return "unknown";
  if (scale == 1.0) return "m";
  if (scale == 1000.0) return "mm";
  if (scale == 100.0) return "cm";
  std::ostringstream ss;
  ss << "m/" << scale;
  return ss.str();
}

/// Whether `folder` holds a data set written by this command (its manifest says so).
bool isSimulatedDataset(const std::string& folder) {
  try {
    const auto manifest = nlohmann::json::parse(readTextFile(folder + "/manifest.json"));
    return manifest.value("format", "") == "vdbscan-turntable";
  } catch (const std::exception&) {
    return false;
  }
}

/// A previous simulated data set in --out is replaced; any other non-empty folder only with
/// --overwrite. Either way only the files a turntable data set consists of are removed, since
/// stale views would otherwise join the new set, and only when the new set is committed (a
/// run that is stopped or fails leaves the previous set whole, core/atomic_file.h).
void prepareFolder(const std::string& out, bool overwrite) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(out, ec)) return;
  if (!fs::is_directory(out, ec)) throw InputError(out + ": --out exists and is not a folder");
  if (fs::is_empty(out, ec)) return;
  if (!overwrite && !isSimulatedDataset(out)) {
    throw InputError(out +
                     ": the folder is not empty and holds no simulated data set; choose another --out "
                     "or pass --overwrite");
  }
  auto isView = [](const fs::path& p) {
    const std::string name = p.filename().string();
    return name.rfind("view_", 0) == 0 && p.extension() == ".png";
  };
  for (const fs::path& dir : {fs::path(out), fs::path(out) / "masks"}) {
    if (!fs::is_directory(dir, ec)) continue;
    for (const auto& entry : fs::directory_iterator(dir)) {
      if (entry.is_regular_file() && isView(entry.path())) removeAtCommit(entry.path().string());
    }
  }
  for (const char* name : {"cameras.json", "projections.txt", "ground_truth.ply", "manifest.json"}) {
    removeAtCommit((fs::path(out) / name).string());
  }
}

int runCt(Context& ctx) {
  if (args.scene.empty()) throw InputError("simulate ct needs --scene NAME-or-MESH");
  if (args.out.empty()) throw InputError("simulate ct needs --out VOLUME.nrrd");
  checkOutputPath(args.out, "--out");
  const double scale = args.turntable.object_scale;
  SceneOptions so = args.scene_options;
  so.scale = scale;
  CtPhantomOptions o = args.phantom;
  const CtPhantomOptions defaults;
  // Lengths not given follow the scene's scale (their defaults are metres).
  if (args.ct_thickness->count() == 0) o.slice_thickness = defaults.slice_thickness * scale;
  if (args.ct_margin->count() == 0) o.margin = defaults.margin * scale;
  o.spacing = args.ct_spacing.empty()
                  ? defaults.spacing * scale
                  : openvdb::Vec3d(args.ct_spacing[0], args.ct_spacing[1], args.ct_spacing[2]);
  o.parallelism = ctx.parallelism;
  // Keep the noise of the air in the file: store samples down to 6 sigma below it (a lower
  // one occurs once in 1e9 samples), and read them back with that background.
  if (o.noise_sigma > 0) o.grid_background = o.background_value - 6.0 * o.noise_sigma;
  o.validate();

  const bool built_in = isSceneName(args.scene);
  SceneInfo info;
  Mesh scene;
  {
    Timer timer(ctx, "load_scene");
    scene = loadScene(args.scene, so, &info);
  }
  if (!built_in) ctx.addInput(args.scene);
  CtPhantomSummary s;
  const openvdb::FloatGrid::Ptr volume = [&] {
    Timer timer(ctx, "scan");
    return makeCtPhantom(scene, o, &s, ctx.progress);
  }();
  {
    Timer timer(ctx, "write");
    writeNrrdVolume(args.out, *volume, s.dims, args.ct_type, ctx.progress);
  }
  ctx.addOutput(args.out);

  auto& p = ctx.report["parameters"];
  p = o.toJson();
  p["kind"] = "ct";
  p["scene"] = args.scene;
  p["object_scale"] = scale;
  p["air"] = o.background_value;  // the flags' names of background_value and material_value
  p["material"] = o.material_value;
  p["type"] = toString(args.ct_type);
  if (built_in) {
    p["resolution"] = so.resolution;
    p["holes"] = so.holes;
  }
  auto& sum = ctx.report["summary"];
  sum = s.toJson();
  if (built_in) {
    sum["ground_truth_volume"] = info.volume;
    sum["ground_truth_area"] = info.area;
  }
  std::ostringstream line;
  line << "wrote " << args.out << ": CT scan of '" << args.scene << "', " << s.dims.x() << "x" << s.dims.y()
       << "x" << s.dims.z() << " " << toString(args.ct_type) << " samples, spacing " << o.spacing[0] << " x "
       << o.spacing[1] << " x " << o.spacing[2] << ", slice thickness " << o.slice_thickness << ", blur "
       << o.blur_sigma << ", tilt " << o.tilt_deg << " deg";
  ctx.print(line.str());
  std::ostringstream detail;
  detail << "  part volume " << s.part_volume << " (coverage " << s.coverage_volume << "), air "
         << o.background_value << ", material " << o.material_value << ", noise " << o.noise_sigma
         << "; read back with: vdbscan ct " << args.out << " --background "
         << o.grid_background.value_or(o.background_value) << " --threshold vpm --reference-volume "
         << s.part_volume;
  ctx.print(detail.str());
  return kExitOk;
}

int run(Context& ctx) {
  if (args.kind == "ct") return runCt(ctx);
  if (args.kind == "range") return runRange(ctx);
  if (args.kind == "laser-board") return runLaserBoard(ctx);
  if (args.kind != "turntable") {
    throw InputError("simulate " + args.kind +
                     " is not yet available (available: simulate turntable, simulate ct)");
  }
  if (args.scene.empty()) throw InputError("simulate turntable needs --scene NAME-or-MESH");
  if (args.out.empty()) throw InputError("simulate turntable needs --out DIR");
  checkOutputFolder(args.out, "--out");

  TurntableOptions t = args.turntable;
  t.up = args.up == "x"   ? Eigen::Vector3d::UnitX()
         : args.up == "y" ? Eigen::Vector3d::UnitY()
                          : Eigen::Vector3d::UnitZ();
  if (!args.distortion.empty()) {
    t.distortion = Distortion{args.distortion[0], args.distortion[1], args.distortion[2], args.distortion[3],
                              args.distortion[4]};
  }
  if (!args.background.empty()) {
    for (int k = 0; k < 3; ++k) {
      if (args.background[k] < 0 || args.background[k] > 255) {
        throw InputError("--background: each of R,G,B must be in 0..255");
      }
      t.background[k] = static_cast<std::uint8_t>(args.background[k]);
    }
  }
  if (!args.principal_offset.empty())
    t.principal_offset = Eigen::Vector2d(args.principal_offset[0], args.principal_offset[1]);
  if (!args.off_frame_shift.empty())
    t.off_frame_shift = Eigen::Vector2d(args.off_frame_shift[0], args.off_frame_shift[1]);
  const bool built_in = isSceneName(args.scene);
  t.scene_name = args.scene;
  t.units = args.units.empty() ? defaultUnits(built_in, t.object_scale) : args.units;
  t.parallelism = ctx.parallelism;
  t.validate();
  prepareFolder(args.out, args.overwrite);

  SceneInfo info;
  Mesh scene;
  {
    Timer timer(ctx, "load_scene");
    scene = loadScene(args.scene, args.scene_options, &info);
  }
  if (!built_in) ctx.addInput(args.scene);

  auto& p = ctx.report["parameters"];
  p["kind"] = args.kind;
  p["scene"] = args.scene;
  p["views"] = t.views;
  p["width"] = t.width;
  p["height"] = t.height;
  p["focal_px"] = t.focal_px;
  p["distance"] = t.distance;
  p["elevation_deg"] = t.elevation_deg;
  p["start_azimuth_deg"] = t.start_azimuth_deg;
  p["up"] = args.up;
  p["texture"] = t.texture;
  p["shadows"] = t.shadows;
  p["supersampling"] = t.supersampling;
  p["object_scale"] = t.object_scale;
  p["units"] = t.units;
  p["distortion"] = {t.distortion.k1, t.distortion.k2, t.distortion.p1, t.distortion.p2, t.distortion.k3};
  p["background_rgb"] = {t.background[0], t.background[1], t.background[2]};
  p["aspect"] = t.aspect;
  p["skew"] = t.skew;
  p["principal_offset"] = {t.principal_offset.x(), t.principal_offset.y()};
  p["off_frame_every"] = t.off_frame_every;
  p["off_frame_shift"] = {t.off_frame_shift.x(), t.off_frame_shift.y()};
  p["projection_matrices"] = t.projection_matrices;
  if (built_in) {
    p["resolution"] = args.scene_options.resolution;
    p["holes"] = args.scene_options.holes;
  }

  TurntableSummary s;
  {
    Timer timer(ctx, "render_and_write");
    s = writeTurntable(scene, t, args.out, ctx.progress);
  }
  ctx.addOutput(args.out);
  for (const auto& f : s.images) ctx.addOutput(f);
  for (const auto& f : s.masks) ctx.addOutput(f);
  ctx.addOutput(s.cameras_file);
  ctx.addOutput(s.ground_truth);
  ctx.addOutput(s.manifest);

  auto& sum = ctx.report["summary"];
  sum = s.toJson();
  if (built_in) {
    const double k = t.object_scale;
    sum["ground_truth_volume"] = info.volume * k * k * k;
    sum["ground_truth_area"] = info.area * k * k;
    sum["ground_truth_genus"] = info.genus;
    sum["ground_truth_volume_exact"] = info.exact;
  }

  ctx.print(s.briefReport());
  std::ostringstream detail;
  detail << "  " << t.width << "x" << t.height << " px, focal " << t.focal_px << " px, camera distance "
         << s.distance << " " << (t.units == "unknown" ? "world units" : t.units) << ", elevation "
         << t.elevation_deg << " deg; object covers " << static_cast<int>(100 * s.min_coverage + 0.5) << "-"
         << static_cast<int>(100 * s.max_coverage + 0.5) << " % of the image";
  ctx.print(detail.str());
  if (s.views_touching_border > 0) {
    ctx.print("  warning: the object touches the image border in " + std::to_string(s.views_touching_border) +
              " views (raise --distance or lower --focal)");
  }
  return kExitOk;
}

const bool registered =
    registerCommand({"simulate", "Render synthetic data sets with exact ground truth (turntable, range, ct)",
                     10, setup, run});

}  // namespace
}  // namespace vdbscan::cli
