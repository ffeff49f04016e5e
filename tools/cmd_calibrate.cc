// `vdbscan calibrate IMAGES... --board COLSxROWS --square MM --out CAMERAS`: chessboard camera
// calibration (Zhang), with standard deviations, outlier views and the turntable axis.
#include "command.h"
#include "vdbscan/calib/calibrate.h"
#include "vdbscan/calib/stereo.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/opencv_calibration.h"

namespace vdbscan::cli {
namespace {

// Flags bound to the library's options (their defaults are the library's), and the inputs.
struct CalibrateArgs {
  std::vector<std::string> images;
  std::string board;
  double square = 0;
  std::string out;
  std::string overlays;
  std::string intrinsics;
  std::vector<std::string> right;
  std::string stereo_list;
  CalibrationOptions options;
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
      "  vdbscan calibrate obj*.png --board 6x8 --square 30 --mode extrinsics --intrinsics cam.yml --out "
      "cameras.json\n"
      "Stereo rig (left/right pairs of the same board poses, in the same order; or OpenCV's list):\n"
      "  vdbscan calibrate left*.jpg --right right*.jpg --board 9x6 --square 25 --out stereo.yml\n"
      "  vdbscan calibrate --stereo-list data/opencv-chessboard/stereo_calib.xml --board 9x6 --square 25 "
      "--out rig.json");
  app.add_option("IMAGES", args.images,
                 "Chessboard photographs (one camera, one image size); with --right the left ones");
  app.add_option("--board", args.board, "Inner corners COLSxROWS, e.g. 9x6")->required();
  app.add_option("--square", args.square, "Edge of one square, mm (the unit of all translations)")
      ->required()
      ->check(kFinitePositive);
  app.add_option("--out", args.out, "Camera set to write: .json, _par.txt, .yml/.yaml or .xml")->required();
  CalibrationOptions& o = args.options;
  addEnumOption(app, "--detector", o.detection.detector,
                "Chessboard detector: findChessboardCorners + cornerSubPix, or sector based");
  app.add_option("--subpix-window", o.detection.subpix_half_window,
                 "cornerSubPix half window in px (classic detector; 11 = OpenCV's sample)")
      ->capture_default_str()
      ->check(kFinitePositive);
  app.add_flag("--exclude-outliers", o.intrinsics.exclude_outliers,
               "Drop views whose RMS is > 3x the median and > median + 3 sigma (MAD), and fit again");
  app.add_option("--overlays", args.overlays,
                 "Write a PNG per view with detected (green) and reprojected (red) corners");
  addEnumOption(app, "--mode", o.mode, "Intrinsics and poses, intrinsics only, or poses under --intrinsics");
  app.add_option("--intrinsics", args.intrinsics,
                 "Known intrinsics for --mode extrinsics (.json or OpenCV .yml)");
  app.add_option(
         "--turntable", o.turntable_views,
         "The first N images are turntable positions in table order: fit the axis, one camera per position")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  app.add_flag("--regularize", o.turntable.regularize, "Put the turntable poses on the fitted exact circle");
  app.add_option("--radial", o.intrinsics.radial, "Radial distortion terms to estimate: 0..3 (k1 k2 k3)")
      ->capture_default_str()
      ->check(CLI::Range(0, 3));
  app.add_flag("!--no-tangential", o.intrinsics.tangential, "Hold the tangential terms p1 p2 at zero");
  app.add_flag("--fix-aspect", o.intrinsics.fix_aspect_ratio, "Hold fy = fx (OpenCV CALIB_FIX_ASPECT_RATIO)");
  app.add_option(
      "--right", args.right,
      "Stereo: the right camera's images, pair by pair with IMAGES (the left ones); --out then holds "
      "both cameras (.json: 'left' at the origin and 'right'; .yml/.xml: M1 D1 M2 D2 R T E F)");
  app.add_option(
      "--stereo-list", args.stereo_list,
      "Stereo: the pairs from an OpenCV image list (stereo_calib.xml: left, right, left, right, ...)");
}

int runStereo(Context& ctx, const BoardSpec& board, const CalibrationOptions& opt) {
  if (!args.stereo_list.empty() && (!args.right.empty() || !args.images.empty()))
    throw InputError("--stereo-list gives the pairs; do not also give IMAGES or --right");
  if (opt.turntable_views > 0 || opt.turntable.regularize || opt.mode != CalibrationMode::Full ||
      !args.intrinsics.empty() || !args.overlays.empty() || opt.intrinsics.fix_aspect_ratio)
    throw InputError(
        "stereo calibration takes none of --turntable, --regularize, --mode, --intrinsics, --overlays, "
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
    throw InputError("stereo: " + std::to_string(left.size()) + " left images but " +
                     std::to_string(right.size()) +
                     " right images (--right); they must come in pairs, in the same order");
  for (const auto& p : left) ctx.addInput(p);
  for (const auto& p : right) ctx.addInput(p);
  auto& par = ctx.report["parameters"];
  par["stereo"] = true;
  par["stereo_list"] = args.stereo_list;

  std::vector<BoardDetection> dl, dr;
  {
    Timer t(ctx, "detect");
    dl = detectBoards(left, board, opt.detection, ctx.progress);
    dr = detectBoards(right, board, opt.detection, ctx.progress);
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
    writeStereoCalibration(args.out, r);
    ctx.addOutput(args.out);
  }
  ctx.report["summary"] = r.toJson();
  ctx.print(r.briefReport());
  ctx.print("  wrote " + args.out);
  return kExitOk;
}

int run(Context& ctx) {
  const BoardSpec board = BoardSpec::parse(args.board, args.square);
  CalibrationOptions opt = args.options;
  opt.parallelism = opt.detection.parallelism = ctx.parallelism;
  auto& par0 = ctx.report["parameters"];
  par0["board"] = args.board;
  par0["square_mm"] = args.square;
  par0["detector"] = toString(opt.detection.detector);
  par0["subpix_half_window"] = opt.detection.subpix_half_window;
  par0["radial"] = opt.intrinsics.radial;
  par0["tangential"] = opt.intrinsics.tangential;
  par0["exclude_outliers"] = opt.intrinsics.exclude_outliers;
  if (!args.right.empty() || !args.stereo_list.empty()) return runStereo(ctx, board, opt);
  if (args.images.empty())
    throw InputError("no calibration images given (IMAGES, or --right / --stereo-list for a rig)");
  if (!args.intrinsics.empty()) {
    if (opt.mode != CalibrationMode::ExtrinsicsOnly)
      throw InputError("--intrinsics is only used with --mode extrinsics");
    opt.known_intrinsics = readIntrinsics(args.intrinsics);
    ctx.addInput(args.intrinsics);
  }
  for (const auto& p : args.images) ctx.addInput(p);
  auto& par = ctx.report["parameters"];
  par["mode"] = toString(opt.mode);
  par["turntable"] = opt.turntable_views;
  par["regularize"] = opt.turntable.regularize;
  par["fix_aspect"] = opt.intrinsics.fix_aspect_ratio;

  CalibrationResult result;
  {
    Timer t(ctx, "detect");
    result.detections = detectBoards(args.images, board, opt.detection, ctx.progress);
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
  ctx.report["summary"] = result.toJson();
  ctx.print(result.briefReport());
  ctx.print("  wrote " + args.out);
  return kExitOk;
}

const bool registered =
    registerCommand({"calibrate", "Calibrate a camera from chessboard photographs", 20, setup, run});

}  // namespace
}  // namespace vdbscan::cli
