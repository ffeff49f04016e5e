// `vdbscan calibrate IMAGES... --board COLSxROWS --square MM --out CAMERAS`: chessboard camera
// calibration (Zhang), with standard deviations, outlier views and the turntable axis.
#include <cstdio>
#include <sstream>

#include "command.h"
#include "vdbscan/calib/calibrate.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"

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
  std::string report;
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
      "  vdbscan calibrate obj*.png --board 6x8 --square 30 --mode extrinsics --intrinsics cam.yml --out cameras.json");
  app.add_option("IMAGES", args.images, "Chessboard photographs (one camera, one image size)")->required();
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
}

std::string fmt(const char* f, double a, double b = 0) {
  char buf[128];
  std::snprintf(buf, sizeof(buf), f, a, b);
  return buf;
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
  if (!args.intrinsics.empty()) {
    if (opt.mode != CalibrationMode::ExtrinsicsOnly)
      throw InputError("--intrinsics is only used with --mode extrinsics");
    opt.known_intrinsics = readIntrinsics(args.intrinsics);
    ctx.addInput(args.intrinsics);
  }
  for (const auto& p : args.images) ctx.addInput(p);
  auto& par = ctx.report["parameters"];
  par["board"] = args.board;
  par["square_mm"] = args.square;
  par["detector"] = args.detector;
  par["subpix_half_window"] = args.subpix_half_window;
  par["mode"] = args.mode;
  par["exclude_outliers"] = args.exclude_outliers;
  par["turntable"] = args.turntable;
  par["regularize"] = args.regularize;
  par["radial"] = args.radial;
  par["tangential"] = !args.no_tangential;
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
