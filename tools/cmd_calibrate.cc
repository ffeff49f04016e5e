// `vdbscan calibrate IMAGES... --board COLSxROWS --square MM --out CAMERAS`: chessboard camera
// calibration (Zhang), with standard deviations, outlier views and the turntable axis.
#include <cmath>
#include <cstdio>
#include <sstream>

#include "command.h"
#include "vdbscan/calib/calibrate.h"
#include "vdbscan/calib/stereo.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/opencv_calibration.h"

namespace vdbscan::cli {
namespace {

struct CalibrateArgs {
  std::vector<std::string> images;
  std::string board = "";
  double square = 0;
  std::string out;
  std::string detector = "classic";
  int subpix_half_window = 11;
  bool exclude_outliers = false;
  std::string overlays;
  std::string mode = "full";
  std::string intrinsics;
  int turntable = 0;
  bool regularize = false;
  int radial = 3;
  bool no_tangential = false;
  bool fix_aspect = false;
  std::vector<std::string> right;
  std::string stereo_list;
} args;

void setup(CLI::App& app) {
  app.description(
      "Calibrate a camera from photographs of a planar chessboard (Zhang's method), with the\n"
      "standard deviation of every parameter, per-view reprojection errors and outlier views;\n"
      "for a turntable, the rotation axis and the object views' poses.\n"
      "\n"
      "--board counts INNER corners (a board of 10x7 squares has 9x6). Translations come out in\n"
      "the unit of --square (mm). --out chooses the format by name: cameras.json (the project's\n"
      "camera set), NAME_par.txt (Middlebury; needs --radial 0 --no-tangential), .yml/.xml\n"
      "(OpenCV). --json writes the full report (RMS, per-view errors, parameters with standard\n"
      "deviations, axis).\n"
      "\n"
      "Example, on OpenCV's sample images (RMS about 0.41 px, left02 flagged as an outlier):\n"
      "  vdbscan calibrate data/opencv-chessboard/left*.jpg --board 9x6 --square 25 \\\n"
      "      --out calib/cameras.json --json calib/report.json --overlays calib/overlays\n"
      "Turntable: list the N table positions first, in order, then any extra tilted views:\n"
      "  vdbscan calibrate pos*.png tilt*.png --board 6x8 --square 30 --turntable 24 --out cameras.json\n"
      "Known intrinsics, poses only:\n"
      "  vdbscan calibrate obj*.png --board 6x8 --square 30 --mode extrinsics --intrinsics cam.yml --out cameras.json\n"
      "Stereo rig (left/right pairs of the same board poses, in the same order; or OpenCV's list):\n"
      "  vdbscan calibrate left*.jpg --right right*.jpg --board 9x6 --square 25 --out stereo.yml\n"
      "  vdbscan calibrate --stereo-list data/opencv-chessboard/stereo_calib.xml --board 9x6 --square 25 --out rig.json");
  app.add_option("IMAGES", args.images, "Chessboard photographs (one camera, one image size); with --right the left ones");
  app.add_option("--board", args.board, "Inner corners COLSxROWS, e.g. 9x6")->required();
  app.add_option("--square", args.square, "Edge of one square, mm (the unit of all translations)")
      ->required()
      ->check(CLI::PositiveNumber);
  app.add_option("--out", args.out, "Camera set to write: .json, _par.txt, .yml/.yaml or .xml")->required();
  app.add_option("--detector", args.detector, "classic (findChessboardCorners + cornerSubPix) or sb (sector based)")
      ->check(CLI::IsMember({"classic", "sb"}));
  app.add_option("--subpix-window", args.subpix_half_window,
                 "cornerSubPix half window in px (classic detector; 11 = OpenCV's sample)")
      ->check(CLI::PositiveNumber);
  app.add_flag("--exclude-outliers", args.exclude_outliers,
               "Drop views whose RMS is > 3x the median and > median + 3 sigma (MAD), and fit again");
  app.add_option("--overlays", args.overlays, "Write a PNG per view with detected (green) and reprojected (red) corners");
  app.add_option("--mode", args.mode, "full, intrinsics (no poses) or extrinsics (poses under --intrinsics)")
      ->check(CLI::IsMember({"full", "intrinsics", "extrinsics"}));
  app.add_option("--intrinsics", args.intrinsics, "Known intrinsics for --mode extrinsics (.json or OpenCV .yml)");
  app.add_option("--turntable", args.turntable,
                 "The first N images are turntable positions in table order: fit the axis, one camera per position")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--regularize", args.regularize, "Put the turntable poses on the fitted exact circle");
  app.add_option("--radial", args.radial, "Radial distortion terms to estimate: 0..3 (k1 k2 k3)")->check(CLI::Range(0, 3));
  app.add_flag("--no-tangential", args.no_tangential, "Hold the tangential terms p1 p2 at zero");
  app.add_flag("--fix-aspect", args.fix_aspect, "Hold fy = fx (OpenCV CALIB_FIX_ASPECT_RATIO)");
  app.add_option("--right", args.right,
                 "Stereo: the right camera's images, pair by pair with IMAGES (the left ones); --out then holds "
                 "both cameras (.json: 'left' at the origin and 'right'; .yml/.xml: M1 D1 M2 D2 R T E F)");
  app.add_option("--stereo-list", args.stereo_list,
                 "Stereo: the pairs from an OpenCV image list (stereo_calib.xml: left, right, left, right, ...)");
}

std::string fmt(const char* f, double a, double b = 0) {
  char buf[128];
  std::snprintf(buf, sizeof(buf), f, a, b);
  return buf;
}

std::string vec3(const double* v, const char* f) {
  return "(" + fmt(f, v[0]) + ", " + fmt(f, v[1]) + ", " + fmt(f, v[2]) + ")";
}

std::string intrinsicsLine(const char* label, const Camera& c, const std::array<double, 9>& sigma) {
  return std::string("  ") + label + " fx " + fmt("%.2f +- %.2f", c.fx(), sigma[0]) + "  fy " +
         fmt("%.2f +- %.2f", c.fy(), sigma[1]) + "  cx " + fmt("%.2f +- %.2f", c.cx(), sigma[2]) + "  cy " +
         fmt("%.2f +- %.2f", c.cy(), sigma[3]) + "  k1 " + fmt("%.4f +- %.4f", c.distortion().k1, sigma[4]);
}

int runStereo(Context& ctx, const BoardSpec& board, const CalibrationOptions& opt) {
  if (!args.stereo_list.empty() && (!args.right.empty() || !args.images.empty()))
    throw InputError("--stereo-list gives the pairs; do not also give IMAGES or --right");
  if (args.turntable > 0 || args.regularize || args.mode != "full" || !args.intrinsics.empty() ||
      !args.overlays.empty() || args.fix_aspect)
    throw InputError("stereo calibration takes none of --turntable, --regularize, --mode, --intrinsics, --overlays, "
                     "--fix-aspect");
  std::vector<std::string> left = args.images, right = args.right;
  if (!args.stereo_list.empty()) {
    ctx.addInput(args.stereo_list);
    for (const auto& [l, r] : readStereoImageList(args.stereo_list)) {
      left.push_back(l);
      right.push_back(r);
    }
  }
  if (left.size() != right.size())
    throw InputError("stereo: " + std::to_string(left.size()) + " left images but " + std::to_string(right.size()) +
                     " right images (--right); they must come in pairs, in the same order");
  for (const auto& p : left) ctx.addInput(p);
  for (const auto& p : right) ctx.addInput(p);
  auto& par = ctx.report["parameters"];
  par["stereo"] = true;
  par["stereo_list"] = args.stereo_list;

  std::vector<BoardDetection> dl, dr;
  {
    Timer t(ctx, "detect");
    dl = detectBoards(left, board, opt.detection, ctx.parallelism, ctx.progress);
    dr = detectBoards(right, board, opt.detection, ctx.parallelism, ctx.progress);
  }
  StereoOptions so;
  so.intrinsics = opt.intrinsics;
  StereoResult r;
  {
    Timer t(ctx, "calibrate");
    r = calibrateStereo(dl, dr, board, so, ctx.progress);
  }
  {
    Timer t(ctx, "write");
    writeStereoCalibration(args.out, r, board);
    ctx.addOutput(args.out);
  }
  const nlohmann::json report = stereoReportJson(r, board);
  ctx.report["calibration"] = report;
  auto& s = ctx.report["summary"];
  s["pairs"] = r.pairs;
  s["skipped_pairs"] = r.skipped_pairs;
  s["rms_px"] = r.rms_px;
  s["baseline"] = r.baseline;
  s["right_from_left"] = report["right_from_left"];
  s["intrinsics"] = report["intrinsics"];

  ctx.print(std::to_string(r.pairs) + " of " + std::to_string(left.size()) + " pairs used, joint RMS " +
            fmt("%.3f px", r.rms_px) + " (each camera alone: left " + fmt("%.3f", r.left.rms_px) + ", right " +
            fmt("%.3f px)", r.right.rms_px));
  ctx.print(intrinsicsLine("left ", r.left_camera, r.left_sigma));
  ctx.print(intrinsicsLine("right", r.right_camera, r.right_sigma));
  const Eigen::AngleAxisd aa(r.right_from_left.rotation());
  Vector6d v;
  v << aa.angle() * aa.axis(), r.right_from_left.translation();
  const Vector6d& sg = r.right_from_left_sigma;
  ctx.print("  right_from_left: rotation " + fmt("%.3f deg", aa.angle() * 180.0 / M_PI) +
            ", rvec " + vec3(v.data(), "%.5f") + " +- " + vec3(sg.data(), "%.5f") + " rad");
  ctx.print("    t " + vec3(v.data() + 3, "%.3f") + " +- " + vec3(sg.data() + 3, "%.3f") + " mm, baseline " +
            fmt("%.3f mm", r.baseline));
  for (const auto& [side, res] : {std::pair<const char*, const IntrinsicsResult*>{"left", &r.left}, {"right", &r.right}})
    if (!res->outlier_views.empty()) {
      std::string line = std::string("  outlier views of the ") + side + " camera" +
                         (args.exclude_outliers ? " (their pairs left out):" : ":");
      for (const auto& n : res->outlier_views) line += " " + n;
      ctx.print(line);
    }
  if (!r.skipped_pairs.empty()) {
    std::string line = "  pairs left out:";
    for (const auto& n : r.skipped_pairs) line += " " + n;
    ctx.print(line);
  }
  ctx.print("  wrote " + args.out);
  return kExitOk;
}

int run(Context& ctx) {
  const BoardSpec board = BoardSpec::parse(args.board, args.square);
  CalibrationOptions opt;
  opt.mode = parseCalibrationMode(args.mode);
  opt.detection.detector = parseDetectorKind(args.detector);
  opt.detection.subpix_half_window = args.subpix_half_window;
  opt.intrinsics.exclude_outliers = args.exclude_outliers;
  opt.intrinsics.radial = args.radial;
  opt.intrinsics.tangential = !args.no_tangential;
  opt.intrinsics.fix_aspect_ratio = args.fix_aspect;
  opt.turntable_views = args.turntable;
  opt.turntable.regularize = args.regularize;
  auto& par0 = ctx.report["parameters"];
  par0["board"] = args.board;
  par0["square_mm"] = args.square;
  par0["detector"] = args.detector;
  par0["subpix_half_window"] = args.subpix_half_window;
  par0["radial"] = args.radial;
  par0["tangential"] = !args.no_tangential;
  par0["exclude_outliers"] = args.exclude_outliers;
  if (!args.right.empty() || !args.stereo_list.empty()) return runStereo(ctx, board, opt);
  if (args.images.empty()) throw InputError("no calibration images given (IMAGES, or --right / --stereo-list for a rig)");
  if (!args.intrinsics.empty()) {
    if (opt.mode != CalibrationMode::ExtrinsicsOnly)
      throw InputError("--intrinsics is only used with --mode extrinsics");
    opt.known_intrinsics = readIntrinsics(args.intrinsics);
    ctx.addInput(args.intrinsics);
  }
  for (const auto& p : args.images) ctx.addInput(p);
  auto& par = ctx.report["parameters"];
  par["mode"] = args.mode;
  par["turntable"] = args.turntable;
  par["regularize"] = args.regularize;
  par["fix_aspect"] = args.fix_aspect;

  CalibrationResult result;
  {
    Timer t(ctx, "detect");
    result.detections = detectBoards(args.images, board, opt.detection, ctx.parallelism, ctx.progress);
  }
  {
    Timer t(ctx, "calibrate");
    result = calibrateDetections(std::move(result.detections), board, opt, ctx.progress);
  }
  {
    Timer t(ctx, "write");
    writeCalibration(args.out, result);
    ctx.addOutput(args.out);
    if (!args.overlays.empty())
      for (const auto& p : writeCalibrationOverlays(args.overlays, result)) ctx.addOutput(p);
  }

  const IntrinsicsResult& in = result.intrinsics;
  const nlohmann::json report = calibrationReportJson(result);
  ctx.report["calibration"] = report;
  auto& s = ctx.report["summary"];
  s["views"] = result.detections.size();
  s["used_views"] = in.used_views;
  s["failed_views"] = in.failed_views;
  s["outlier_views"] = in.outlier_views;
  s["rms_px"] = in.rms_px;
  s["residual_sigma_px"] = report["residual_sigma_px"];
  s["intrinsics"] = report["intrinsics"];
  if (result.turntable) s["turntable"] = report["turntable"];

  const Camera& c = in.camera;
  ctx.print(std::to_string(in.used_views) + " of " + std::to_string(result.detections.size()) +
            " views used, RMS " + fmt("%.3f px", in.rms_px) + " (sigma x " + fmt("%.3f", in.residual_sigma_x) +
            ", y " + fmt("%.3f px)", in.residual_sigma_y));
  if (opt.mode != CalibrationMode::ExtrinsicsOnly) {
    ctx.print("  fx " + fmt("%.2f +- %.2f", c.fx(), in.sigma[0]) + "  fy " + fmt("%.2f +- %.2f", c.fy(), in.sigma[1]) +
              "  cx " + fmt("%.2f +- %.2f", c.cx(), in.sigma[2]) + "  cy " + fmt("%.2f +- %.2f px", c.cy(), in.sigma[3]));
    const Distortion& d = c.distortion();
    ctx.print("  k1 " + fmt("%.4f +- %.4f", d.k1, in.sigma[4]) + "  k2 " + fmt("%.4f +- %.4f", d.k2, in.sigma[5]) +
              "  p1 " + fmt("%.5f +- %.5f", d.p1, in.sigma[6]) + "  p2 " + fmt("%.5f +- %.5f", d.p2, in.sigma[7]) +
              "  k3 " + fmt("%.4f +- %.4f", d.k3, in.sigma[8]));
  }
  if (!in.failed_views.empty()) {
    std::string line = "  no board in:";
    for (const auto& n : in.failed_views) line += " " + n;
    ctx.print(line);
  }
  if (!in.outlier_views.empty()) {
    std::string line = std::string("  outlier views") + (in.refit ? " (excluded, refitted):" : ":");
    for (const auto& n : in.outlier_views) line += " " + n;
    ctx.print(line);
  }
  if (result.turntable) {
    const TurntableFit& t = *result.turntable;
    const auto& a = t.axis_in_cam;
    std::ostringstream line;
    line << "  turntable axis (camera frame) " << a.x() << " " << a.y() << " " << a.z() << ", off-circle RMS "
         << t.rms_rotation_deg << " deg " << t.rms_translation << " mm";
    ctx.print(line.str());
  }
  ctx.print("  wrote " + args.out);
  return kExitOk;
}

const bool registered = registerCommand({"calibrate", "Calibrate a camera from chessboard photographs", 20, setup, run});

}  // namespace
}  // namespace vdbscan::cli
