// `vdbscan calib-laser --scans ... --images ... --intrinsics FILE --out TRANSFORM.json`:
// laser–camera extrinsic calibration (docs/laser-camera.md).
#include <filesystem>
#include <iostream>

#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/io/opencv_calibration.h"
#include "vdbscan/laser/image_lines.h"
#include "vdbscan/laser/laser_board.h"

namespace vdbscan::cli {
namespace {

// Flags bound to the library's options (their defaults are the library's), and the inputs.
struct CalibLaserArgs {
  std::vector<std::string> scans, images;
  std::string intrinsics, out, overlays;
  std::string board;
  double square = 0;
  bool one_based = false;
  bool strict = false;
  std::vector<double> guess;
  BoardLaserOptions options;
} args;

void setup(CLI::App& app) {
  app.description(
      "Laser-camera extrinsic calibration: the rigid transform cam_from_laser that puts the\n"
      "points of a laser range scanner (2-D or 3-D) on what a calibrated camera sees. Constraint:\n"
      "a chessboard in several poses (Zhang & Pless 2004): the camera finds the board plane, the\n"
      "laser points on the board must lie on it; point-to-plane distances minimised by\n"
      "Levenberg-Marquardt on SE(3) (Ceres), closed-form start, covariance, degeneracy check.\n"
      "Scan k goes with image k. Scans: Hokuyo range logs (.log: one range per line, 0 to 180\n"
      "degrees in 0.25 degree steps, mm; the board is the profile's straight segment that moves\n"
      "between poses), or point files of a 3-D scanner (.xyz, .ply; the board is the planar\n"
      "patch, one per scan, that makes the transform consistent over all poses). No guess is\n"
      "needed; --guess selects the board points of point files whose points lie in one plane.\n"
      "Intrinsics: cameras.json / OpenCV .yml (as written by\n"
      "`vdbscan calibrate`) or the Caltech toolbox's text (K = [...]; kc = [...]).\n"
      "Translations and residuals in the scan unit (mm); --square in the same unit.\n"
      "\n"
      "Example, on the TAPAS data (14 poses, board of 100 mm squares, 8x5 inner corners):\n"
      "  d=../shared/data/tapas-laser-camera\n"
      "  vdbscan calib-laser --scans $d/0*_hokuyo.log --images $d/Image-*.png \\\n"
      "      --intrinsics $d/camera_intrinsics.txt --board 8x5 --square 100 \\\n"
      "      --out laser/cam_from_laser.json --overlays laser/overlays --json laser/report.json\n"
      "Exit status: 0 with the transform written, also for near-degenerate data (a warning on\n"
      "stderr, in the transform file and in the report's summary: status check); 1 with the\n"
      "transform written but marked failed when fewer than half of the board's laser points\n"
      "project inside the board outline with it (status failed); 2 (nothing written) for bad\n"
      "input, singular data, or near-degenerate data with --strict.");
  app.add_option("--scans", args.scans,
                 "Laser scans, one per image, in the same order: .log (Hokuyo), or .xyz / .ply point files")
      ->required();
  app.add_option("--images", args.images, "Camera images, one per scan")->required();
  app.add_option("--intrinsics", args.intrinsics,
                 "Camera intrinsics: .json, .yml/.yaml/.xml, or Caltech-toolbox .txt")
      ->required();
  app.add_option("--out", args.out, "Transform to write (JSON, see docs/formats.md)")->required();
  app.add_option("--board", args.board, "Chessboard inner corners COLSxROWS")->required();
  app.add_option("--square", args.square, "Edge of one square, in the scan unit (mm)")
      ->required()
      ->check(kFinitePositive);
  app.add_flag("--one-based", args.one_based,
               "Caltech-toolbox intrinsics with a one-based principal point (subtract 1)");
  app.add_option("--guess", args.guess,
                 "Initial cam_from_laser: rotation vector (degrees) and translation, RX,RY,RZ,TX,TY,TZ; "
                 "selects the board points from the start (not used for point files whose board planes "
                 "are found; default: the closed-form estimate)")
      ->delimiter(',')
      ->expected(6);
  app.add_flag(
      "--strict", args.strict,
      "Refuse near-degenerate data (default: warn with the weak direction, still write the transform)");
  BoardLaserOptions& o = args.options;
  addEnumOption(app, "--loss", o.calibration.loss, "Robust loss");
  app.add_option("--loss-scale", o.calibration.loss_scale, "Robust loss scale, scan units")
      ->capture_default_str()
      ->check(kFinitePositive);
  app.add_option(
         "--inlier-distance", o.inlier_distance,
         "Laser points this close to a board plane (scan units) are the board's, after the first estimate")
      ->capture_default_str()
      ->check(kFinitePositive);
  app.add_option("--margin", o.outline_margin_squares,
                 "Board outline: the inner-corner grid grown by this many squares")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  addEnumOption(app, "--detector", o.detection.detector, "Chessboard detector");
  app.add_option("--overlays", args.overlays,
                 "Write a PNG per view: board outline (green), detected image lines (blue), laser points "
                 "projected with the estimate (red on the board, yellow elsewhere); and SCAN_profile.png, "
                 "the scan from above (segments green, corners magenta, jumps cyan, board beams red)");
}

int run(Context& ctx) {
  if (args.scans.size() != args.images.size())
    throw InputError(std::to_string(args.scans.size()) + " scans but " + std::to_string(args.images.size()) +
                     " images: give one image per scan, in the same order");
  const Camera intrinsics =
      readIntrinsics(args.intrinsics, readImageSize(args.images.front()), args.one_based);
  ctx.addInput(args.intrinsics);
  std::vector<LaserScan> scans;
  {
    Timer t(ctx, "read");
    for (const auto& p : args.scans) {
      scans.push_back(readLaserScan(p));
      ctx.addInput(p);
    }
    for (const auto& p : args.images) ctx.addInput(p);
  }

  BoardLaserOptions opt = args.options;
  opt.board = BoardSpec::parse(args.board, args.square);
  opt.parallelism = ctx.parallelism;
  if (!args.guess.empty()) {
    opt.calibration.use_initial_guess = true;
    Eigen::Vector3d rv(args.guess[0], args.guess[1], args.guess[2]);
    rv *= M_PI / 180.0;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    if (rv.norm() > 0) T.linear() = Eigen::AngleAxisd(rv.norm(), rv.normalized()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(args.guess[3], args.guess[4], args.guess[5]);
    opt.calibration.initial_cam_from_laser = T;
  }
  auto& par = ctx.report["parameters"];
  par["constraint"] = "board";
  par["board"] = args.board;
  par["square"] = args.square;
  par["loss"] = toString(opt.calibration.loss);
  par["loss_scale"] = opt.calibration.loss_scale;
  par["inlier_distance"] = opt.inlier_distance;
  par["margin_squares"] = opt.outline_margin_squares;
  par["detector"] = toString(opt.detection.detector);
  par["guess"] = args.guess;
  par["strict"] = args.strict;

  BoardLaserResult result;
  {
    Timer t(ctx, "calibrate");
    result = calibrateWithBoard(scans, args.images, intrinsics, opt, ctx.progress);
  }
  const LaserCalibrationSummary& s = result.summary;
  // Singular data has no transform to write; near-degenerate data has one with a weak
  // direction: a warning (stderr, the transform file, the report) unless --strict.
  if (s.singular || (s.degenerate && args.strict)) {
    throw InputError(std::string("calib-laser: degenerate data") +
                     (s.singular ? ", the transform is not determined: " : " (--strict): ") + s.degeneracy);
  }
  if (s.degenerate)
    std::cerr << "vdbscan calib-laser: warning: near-degenerate data: " << s.degeneracy << "\n";

  // The transform file (docs/formats.md): the estimate and its uncertainty from the summary.
  nlohmann::json summary = result.toJson();
  summary["warnings"] = nlohmann::json::array();
  if (s.degenerate) summary["warnings"].push_back("near-degenerate data: " + s.degeneracy);
  // The independent check (BoardLaserResult::checkFailed): a failure, the file still written.
  const bool check_failed = result.checkFailed();
  const std::string check_message = result.checkFailure();
  if (check_failed) summary["warnings"].push_back(check_message);
  summary["status"] = result.status();
  nlohmann::json out;
  for (const char* key : {"cam_from_laser", "covariance_tangent", "rotation_sigma_deg", "translation_sigma",
                          "rms", "constraints"})
    out[key] = summary[key];
  out["units"] = "scan units (mm for Hokuyo logs)";
  if (check_failed) out["failed"] = check_message;
  if (s.degenerate) {
    out["warning"] = "near-degenerate data: " + s.degeneracy;
    out["weakest_direction"] = summary["weakest_direction"];
    out["weakest_sigma"] = s.weakest_sigma;
  }
  {
    Timer t(ctx, "write");
    writeTextAtomically(args.out, out.dump(2) + "\n");
    ctx.addOutput(args.out);
    if (!args.overlays.empty())
      for (std::size_t k = 0; k < result.views.size(); ++k) {
        if (!result.views[k].board_found) continue;
        const std::string path = (std::filesystem::path(args.overlays) /
                                  (std::filesystem::path(args.images[k]).stem().string() + ".png"))
                                     .string();
        // Detected image lines (blue, sub-pixel, distortion removed) under the laser points.
        const cv::Mat image = readImage(args.images[k], cv::IMREAD_GRAYSCALE);
        cv::Mat overlay = drawBoardLaserOverlay(result, scans, intrinsics, static_cast<int>(k));
        overlay = drawImageLines(overlay, intrinsics, detectImageLines(image, intrinsics));
        writeImage(path, overlay);
        ctx.addOutput(path);
        // The scan seen from above: segments, break points, the beams taken as the board's.
        const LaserScan& scan = scans[k];
        const std::string ppath =
            (std::filesystem::path(args.overlays) / (scan.name + "_profile.png")).string();
        if (!scan.profile) continue;  // point files have no profile to draw
        writeImage(ppath, drawProfile(*scan.profile, analyseProfile(*scan.profile), result.views[k].beams));
        ctx.addOutput(ppath);
      }
  }

  ctx.report["summary"] = summary;
  ctx.print(result.briefReport());
  ctx.print("  wrote " + args.out);
  if (check_failed) {
    std::cerr << "vdbscan calib-laser: failed: " << check_message << "\n";
    ctx.commit_on_failure = true;  // the written transform says it failed
    return kExitFailure;
  }
  return kExitOk;
}

const bool registered =
    registerCommand({"calib-laser", "Laser-camera extrinsic calibration (board planes)", 25, setup, run});

}  // namespace
}  // namespace vdbscan::cli
