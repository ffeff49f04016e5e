// `vdbscan calib-laser --scans ... --images ... --intrinsics FILE --out TRANSFORM.json`:
// laser–camera extrinsic calibration (docs/laser-camera.md).
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "command.h"
#include "vdbscan/calib/calibrate.h"
#include "vdbscan/laser/image_lines.h"
#include "vdbscan/laser/laser_board.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/opencv_calibration.h"

namespace vdbscan::cli {
namespace {

struct CalibLaserArgs {
  std::vector<std::string> scans, images;
  std::string intrinsics, out, overlays;
  std::string board = "";
  double square = 0;
  bool one_based = false;
  std::vector<double> guess;
  std::string loss = "none";
  double loss_scale = 10;
  double inlier_distance = 40;
  double margin = 1.0;
  std::string detector = "classic";
} args;

void setup(CLI::App& app) {
  app.description(
      "Laser-camera extrinsic calibration: the rigid transform cam_from_laser that puts the\n"
      "points of a 2-D laser range scanner on what a calibrated camera sees. Constraint: a\n"
      "chessboard in several poses (Zhang & Pless 2004): the camera finds the board plane, the\n"
      "laser points on the board must lie on it; point-to-plane distances minimised by\n"
      "Levenberg-Marquardt on SE(3) (Ceres), closed-form start, covariance, degeneracy check.\n"
      "Scan k goes with image k. Scans: Hokuyo range logs (.log: one range per line, 0 to 180\n"
      "degrees in 0.25 degree steps, mm). Intrinsics: cameras.json / OpenCV .yml (as written by\n"
      "`vdbscan calibrate`) or the Caltech toolbox's text (K = [...]; kc = [...]).\n"
      "Translations and residuals in the scan unit (mm); --square in the same unit.\n"
      "\n"
      "Example, on the TAPAS data (14 poses, board of 100 mm squares, 8x5 inner corners):\n"
      "  d=../shared/data/tapas-laser-camera\n"
      "  vdbscan calib-laser --scans $d/0*_hokuyo.log --images $d/Image-*.png \\\n"
      "      --intrinsics $d/camera_intrinsics.txt --board 8x5 --square 100 \\\n"
      "      --out laser/cam_from_laser.json --overlays laser/overlays --json laser/report.json");
  app.add_option("--scans", args.scans, "Laser scans, one per image, in the same order: .log (Hokuyo), or .xyz / .ply point files with --guess")->required();
  app.add_option("--images", args.images, "Camera images, one per scan")->required();
  app.add_option("--intrinsics", args.intrinsics, "Camera intrinsics: .json, .yml/.yaml/.xml, or Caltech-toolbox .txt")
      ->required();
  app.add_option("--out", args.out, "Transform to write (JSON, see docs/formats.md)")->required();
  app.add_option("--board", args.board, "Chessboard inner corners COLSxROWS")->required();
  app.add_option("--square", args.square, "Edge of one square, in the scan unit (mm)")->required()->check(CLI::PositiveNumber);
  app.add_flag("--one-based", args.one_based, "Caltech-toolbox intrinsics with a one-based principal point (subtract 1)");
  app.add_option("--guess", args.guess,
                 "Initial cam_from_laser: rotation vector (degrees) and translation, RX,RY,RZ,TX,TY,TZ "
                 "(default: the closed-form estimate)")
      ->delimiter(',')
      ->expected(6);
  app.add_option("--loss", args.loss, "Robust loss: none, huber or cauchy")->check(CLI::IsMember({"none", "huber", "cauchy"}));
  app.add_option("--loss-scale", args.loss_scale, "Robust loss scale, scan units")->check(CLI::PositiveNumber);
  app.add_option("--inlier-distance", args.inlier_distance,
                 "Laser points this close to a board plane (scan units) are the board's, after the first estimate")
      ->check(CLI::PositiveNumber);
  app.add_option("--margin", args.margin, "Board outline: the inner-corner grid grown by this many squares")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--detector", args.detector, "Chessboard detector: classic or sb")->check(CLI::IsMember({"classic", "sb"}));
  app.add_option("--overlays", args.overlays,
                 "Write a PNG per view: board outline (green), detected image lines (blue), laser points "
                 "projected with the estimate (red on the board, yellow elsewhere); and SCAN_profile.png, "
                 "the scan from above (segments green, corners magenta, jumps cyan, board beams red)");
}

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), f, a, b, c);
  return buf;
}

int run(Context& ctx) {
  if (args.scans.size() != args.images.size())
    throw InputError(std::to_string(args.scans.size()) + " scans but " + std::to_string(args.images.size()) +
                     " images: give one image per scan, in the same order");
  const Camera intrinsics = readIntrinsics(args.intrinsics, readImageSize(args.images.front()), args.one_based);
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

  BoardLaserOptions opt;
  opt.board = BoardSpec::parse(args.board, args.square);
  opt.detection.detector = parseDetectorKind(args.detector);
  opt.calibration.loss = parseLaserLoss(args.loss);
  opt.calibration.loss_scale = args.loss_scale;
  opt.inlier_distance = args.inlier_distance;
  opt.outline_margin_squares = args.margin;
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
  par["loss"] = args.loss;
  par["loss_scale"] = args.loss_scale;
  par["inlier_distance"] = args.inlier_distance;
  par["margin_squares"] = args.margin;
  par["detector"] = args.detector;
  par["guess"] = args.guess;

  BoardLaserResult result;
  {
    Timer t(ctx, "calibrate");
    result = calibrateWithBoard(scans, args.images, intrinsics, opt, ctx.parallelism, ctx.progress);
  }
  const LaserCalibrationSummary& s = result.summary;
  if (s.degenerate)
    throw InputError("calib-laser: degenerate data, the transform is not determined: " + s.degeneracy);

  nlohmann::json out;
  const Eigen::Isometry3d& T = s.cam_from_laser;
  const Eigen::Quaterniond q(T.rotation());
  out["cam_from_laser"] = {{"rotation", matrixJson(T.rotation())},
                           {"quaternion_xyzw", {q.x(), q.y(), q.z(), q.w()}},
                           {"translation", {T.translation().x(), T.translation().y(), T.translation().z()}}};
  out["units"] = "scan units (mm for Hokuyo logs)";
  out["covariance_tangent"] = matrixJson(s.covariance);
  out["rotation_sigma_deg"] = s.rotation_sigma_deg;
  out["translation_sigma"] = s.translation_sigma;
  out["rms"] = s.final_rms;
  out["constraints"] = s.constraints;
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
        writeImage(ppath, drawProfile(*scan.profile, analyseProfile(*scan.profile), result.views[k].beams));
        ctx.addOutput(ppath);
      }
  }

  auto& sum = ctx.report["summary"];
  sum["cam_from_laser"] = out["cam_from_laser"];
  sum["rotation_sigma_deg"] = s.rotation_sigma_deg;
  sum["translation_sigma"] = s.translation_sigma;
  sum["initial_rms"] = s.initial_rms;
  sum["rms"] = s.final_rms;
  sum["max_abs_residual"] = s.max_abs_residual;
  sum["termination"] = s.termination;
  sum["iterations"] = s.iterations;
  sum["initialisation"] = s.initialisation;
  sum["rcond"] = s.rcond;
  sum["constraints"] = s.constraints;
  sum["used_views"] = result.used_views;
  sum["fraction_inside"] = result.fraction_inside;
  nlohmann::json views = nlohmann::json::array();
  for (const auto& v : result.views) {
    nlohmann::json j = {{"image", v.image}, {"scan", v.scan}, {"used", v.board_found && !v.plane.points_in_laser.empty()}};
    if (!v.failure.empty()) j["failure"] = v.failure;
    if (v.board_found) {
      j["board_rms_px"] = v.board_rms_px;
      j["board_distance"] = std::abs(v.plane.offset);
      j["laser_points"] = v.plane.points_in_laser.size();
      j["projected_inside"] = v.projected_inside;
      j["rms"] = v.rms;
    }
    views.push_back(j);
  }
  sum["views"] = views;

  const Eigen::AngleAxisd aa(T.rotation());
  ctx.print(std::to_string(result.used_views) + " of " + std::to_string(result.views.size()) + " views used, " +
            std::to_string(s.constraints) + " laser points on the boards; RMS " +
            fmt("%.2f -> %.2f (max %.2f)", s.initial_rms, s.final_rms, s.max_abs_residual) + ", " +
            std::to_string(s.iterations) + " iterations, " + s.termination);
  ctx.print("  cam_from_laser: rotation " + fmt("%.3f deg", aa.angle() * 180 / M_PI) + " about " +
            fmt("(%.4f, %.4f, %.4f)", aa.axis().x(), aa.axis().y(), aa.axis().z()) + ", translation " +
            fmt("(%.1f, %.1f, %.1f)", T.translation().x(), T.translation().y(), T.translation().z()));
  ctx.print("  sigma: rotation " + fmt("%.3f deg", s.rotation_sigma_deg) + ", translation " +
            fmt("%.1f", s.translation_sigma) + "; rcond " + fmt("%.3g", s.rcond));
  ctx.print("  " + fmt("%.1f %%", 100 * result.fraction_inside) +
            " of the board's laser points project inside the board outline");
  for (const auto& v : result.views)
    if (!v.failure.empty()) ctx.print("  " + v.image + ": " + v.failure);
  ctx.print("  wrote " + args.out);
  return kExitOk;
}

const bool registered =
    registerCommand({"calib-laser", "Laser-camera extrinsic calibration (board planes)", 25, setup, run});

}  // namespace
}  // namespace vdbscan::cli
