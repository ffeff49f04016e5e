// Simulated turntable calibration against exact ground truth (issue 5's acceptance): a
// 7x9-square, 30 mm board (6x8 inner corners) under a known 2560x1920 wide-angle camera with
// radial distortion; 24 table positions (15 degree steps, camera 400 mm from the table at 40
// degrees elevation) plus 48 hand-held views tilted by 45 degrees in all directions, each
// filling the frame (synth/calibration_rig.h, the recommended capture of docs/calibration.md).
//
// Noise: the accuracy and uncertainty test adds 0.3 px Gaussian noise per coordinate to the
// exact corner projections, 50 times, and calibrates each set with the full pipeline (OpenCV
// initialisation, Ceres refinement, corner-order resolution, axis fit). Rendering and
// detecting is checked separately on a subset of the views: the classic detector's corners are
// within about 0.1 px of the truth there, so 0.3 px is the pessimistic case, and rendering 72
// 5-megapixel images per repetition would take minutes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "vdbscan/calib/calibrate.h"
#include "vdbscan/core/error.h"
#include "vdbscan/synth/calibration_rig.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

constexpr double kNoisePx = 0.3;  // corner noise per coordinate, px (issue 5)
constexpr int kRuns = 50;         // noisy repetitions (issue 5)

const TurntableCapture& capture() {
  static const TurntableCapture c = makeTurntableCapture(TurntableCaptureSpec{}, simulatedBoard());
  return c;
}

BoardSpec board() { return simulatedBoard(); }

// The simulated lens has radial distortion only (k1, k2); the model estimated matches it.
IntrinsicsOptions simulatedLensModel() {
  IntrinsicsOptions o;
  o.radial = 2;
  o.tangential = false;
  return o;
}

std::vector<BoardDetection> exactDetections() {
  const TurntableCapture& c = capture();
  std::vector<BoardDetection> out;
  for (std::size_t i = 0; i < c.cam_from_board.size(); ++i) {
    BoardDetection d;
    d.name = (static_cast<int>(i) < c.positions ? "pos" : "tilt") + std::to_string(i);
    d.found = true;
    d.image_size = cv::Size(c.camera.width(), c.camera.height());
    d.corners = projectBoard(board(), c.camera, c.cam_from_board[i]);
    out.push_back(d);
  }
  return out;
}

double rotationErrorDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

double relativeTranslationError(const Eigen::Isometry3d& est, const Eigen::Isometry3d& truth) {
  return (est.translation() - truth.translation()).norm() / truth.translation().norm();
}

// (rotation vector, translation), the parameters whose standard deviations are reported. Near
// a half turn the rotation vector jumps to its antipode (r -> r (1 - 2 pi / |r|), the same
// rotation); of the two, the one nearer `near` is taken so that the spread is continuous.
Vector6d poseVector(const Eigen::Isometry3d& T, const Vector6d* near = nullptr) {
  const Eigen::AngleAxisd aa(T.rotation());
  Vector6d v;
  v << aa.angle() * aa.axis(), T.translation();
  if (near && aa.angle() > 0) {
    const Eigen::Vector3d other = v.head<3>() * (1 - 2 * M_PI / aa.angle());
    if ((other - near->head<3>()).norm() < (v.head<3>() - near->head<3>()).norm()) v.head<3>() = other;
  }
  return v;
}

// The support plane of a turntable calibration: the board plane z = 0 of the world frame, its
// normal towards the cameras (every camera centre on the object's side), which is the table's
// plane: in the camera frame its normal is the table axis (to 1e-9, exact corners).
TEST(Turntable, SupportPlaneIsTheBoardPlaneOnTheCamerasSide) {
  const TurntableCapture& c = capture();
  CalibrationOptions opt;
  opt.turntable_views = c.positions;
  opt.intrinsics = simulatedLensModel();
  opt.intrinsics.covariance = false;
  const CalibrationResult r = calibrateDetections(exactDetections(), board(), opt);
  ASSERT_TRUE(r.support_plane);
  EXPECT_EQ(r.support_plane->offset, 0.0);
  EXPECT_EQ(std::abs(r.support_plane->normal.z()), 1.0);
  for (const Camera& cam : r.cameras) EXPECT_GT(r.support_plane->signedDistance(cam.center()), 0.0);
  const Eigen::Vector3d up_in_cam = r.cameras[0].camFromWorld().linear() * r.support_plane->normal;
  const Eigen::Vector3d true_axis = c.cam_from_table.linear() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(std::abs(up_in_cam.dot(true_axis)), 1.0, 1e-9);
  // Without a turntable there is no plane.
  opt.turntable_views = 0;
  EXPECT_FALSE(calibrateDetections(exactDetections(), board(), opt).support_plane);
}

// Renders of a subset of the views (4 table positions and 4 tilted views, the most
// foreshortened ones included), detected with the classic detector.
TEST(Turntable, RendersAreDetectedToSubPixel) {
  const TurntableCapture& c = capture();
  const BoardSpec b = board();
  const ChessboardRenderer renderer(b, c.camera, simulatedPhotoOptions());
  DetectionOptions dopt;
  dopt.subpix_half_window = 7;  // squares are 60-150 px here
  Eigen::Isometry3d flip;
  flip.matrix() = b.flip();
  double ss = 0;
  int n = 0;
  for (int i : {0, 5, 11, 18, 24, 37, 50, 63}) {
    const BoardDetection d = detectBoard(renderer.render(c.cam_from_board[i], 100 + i), b, dopt);
    ASSERT_TRUE(d.found) << "view " << i << ": " << d.failure;
    auto truth = projectBoard(board(), c.camera, c.cam_from_board[i]);
    const auto truth_flipped = projectBoard(b, c.camera, c.cam_from_board[i] * flip);
    if ((truth_flipped[0] - d.corners[0]).norm() < (truth[0] - d.corners[0]).norm()) truth = truth_flipped;
    double vs = 0;
    for (std::size_t k = 0; k < truth.size(); ++k) vs += (truth[k] - d.corners[k]).squaredNorm();
    ss += vs;
    n += static_cast<int>(truth.size());
    // Per view 0.2 px: well under the 0.3 px per coordinate (0.42 px radial) of the noise model.
    EXPECT_LT(std::sqrt(vs / truth.size()), 0.2) << "view " << i;
  }
  std::printf("8 renders: detected corners vs truth: rms %.4f px (radial)\n", std::sqrt(ss / n));
  EXPECT_LT(std::sqrt(ss / n), 0.15);
}

// Issue 5's acceptance at 0.3 px: in every one of 50 noisy calibrations the focal length is
// within 0.2 %, the principal point within 1 px, and the turntable poses regularised onto the
// fitted circle within 0.1 degrees and 0.1 % of their distance; the standard deviations
// reported by one calibration agree with the spread over the 50 within a factor of 1.5. Some
// positions are given in the reversed corner order, which the pipeline must undo.
TEST(Turntable, AccuracyAndStandardDeviationsAtPointThreePixels) {
  const TurntableCapture& c = capture();
  const BoardSpec b = board();
  const std::vector<BoardDetection> exact = exactDetections();
  const std::vector<int> reversed = {3, 10, 17};  // detector numbered them from the other end
  CalibrationOptions opt;
  opt.turntable_views = c.positions;
  opt.intrinsics = simulatedLensModel();
  TurntableFitOptions regularized;
  regularized.regularize = true;

  std::vector<std::array<double, 9>> intr;
  std::vector<std::vector<Vector6d>> poses(c.positions);  // per position, per run
  IntrinsicsResult reported;
  double worst_f = 0, worst_pp = 0, worst_deg = 0, worst_rel = 0, worst_reg_deg = 0, worst_reg_rel = 0;
  double worst_axis_deg = 0, worst_angle_deg = 0, ss_deg = 0, ss_rel = 0;
  const Eigen::Vector3d true_axis = c.cam_from_table.linear() * Eigen::Vector3d::UnitZ();
  for (int run = 0; run < kRuns; ++run) {
    std::mt19937 rng(1000 + run);
    std::normal_distribution<double> noise(0.0, kNoisePx);
    std::vector<BoardDetection> dets = exact;
    for (auto& d : dets)
      for (auto& p : d.corners) p += Eigen::Vector2d(noise(rng), noise(rng));
    for (int i : reversed) reverseCornerOrder(dets[i]);
    opt.intrinsics.covariance = run == 0;  // the reported sigmas: one calibration's
    const CalibrationResult r = calibrateDetections(dets, b, opt);
    if (run == 0) reported = r.intrinsics;
    for (int i = 0; i < c.positions; ++i)
      ASSERT_EQ(r.flipped[i], std::find(reversed.begin(), reversed.end(), i) != reversed.end())
          << "position " << i;
    ASSERT_TRUE(r.intrinsics.outlier_views.empty());
    const Camera& k = r.intrinsics.camera;
    const Distortion& d = k.distortion();
    intr.push_back({k.fx(), k.fy(), k.cx(), k.cy(), d.k1, d.k2, d.p1, d.p2, d.k3});
    worst_f = std::max({worst_f, std::abs(k.fx() / c.camera.fx() - 1), std::abs(k.fy() / c.camera.fy() - 1)});
    worst_pp = std::max(worst_pp, Eigen::Vector2d(k.cx() - c.camera.cx(), k.cy() - c.camera.cy()).norm());

    std::vector<Eigen::Isometry3d> measured;
    for (int i = 0; i < c.positions; ++i) {
      const Eigen::Isometry3d& est = r.intrinsics.views[i].cam_from_board;
      measured.push_back(est);
      poses[i].push_back(poseVector(est, poses[i].empty() ? nullptr : &poses[i].front()));
      const double deg = rotationErrorDeg(est, c.cam_from_board[i]),
                   rel = relativeTranslationError(est, c.cam_from_board[i]);
      worst_deg = std::max(worst_deg, deg);
      worst_rel = std::max(worst_rel, rel);
      ss_deg += deg * deg;
      ss_rel += rel * rel;
    }
    const TurntableFit fit = fitTurntable(measured, regularized);
    if (run == 0) {  // the pipeline's --regularize gives the object views exactly these poses
      CalibrationOptions ropt = opt;
      ropt.turntable.regularize = true;
      ropt.intrinsics.covariance = false;
      const CalibrationResult rr = calibrateDetections(dets, b, ropt);
      ASSERT_EQ(static_cast<int>(rr.cameras.size()), c.positions);
      for (int i = 0; i < c.positions; ++i)
        EXPECT_TRUE(rr.cameras[i].camFromWorld().isApprox(fit.cam_from_world[i], 1e-9)) << "position " << i;
    }
    for (int i = 0; i < c.positions; ++i) {
      worst_reg_deg = std::max(worst_reg_deg, rotationErrorDeg(fit.cam_from_world[i], c.cam_from_board[i]));
      worst_reg_rel =
          std::max(worst_reg_rel, relativeTranslationError(fit.cam_from_world[i], c.cam_from_board[i]));
      worst_angle_deg = std::max(worst_angle_deg, std::abs(fit.angles_rad[i] - c.angles_rad[i]) * 180 / M_PI);
    }
    worst_axis_deg =
        std::max(worst_axis_deg, std::acos(std::min(1.0, fit.axis_in_cam.dot(true_axis))) * 180 / M_PI);
  }
  const int samples = kRuns * c.positions;
  std::printf("worst of %d: focal %.4f %%, principal point %.3f px; axis %.4f deg, table angles %.4f deg\n",
              kRuns, 100 * worst_f, worst_pp, worst_axis_deg, worst_angle_deg);
  std::printf(
      "turntable poses as measured: worst %.4f deg %.4f %%, rms %.4f deg %.4f %%; regularised: worst %.4f "
      "deg "
      "%.4f %%\n",
      worst_deg, 100 * worst_rel, std::sqrt(ss_deg / samples), 100 * std::sqrt(ss_rel / samples),
      worst_reg_deg, 100 * worst_reg_rel);
  EXPECT_LT(worst_f, 0.002);
  EXPECT_LT(worst_pp, 1.0);
  EXPECT_LT(worst_reg_deg, 0.1);
  EXPECT_LT(worst_reg_rel, 0.001);
  // The single measured poses meet the bounds on average (rms); their worst case over 1200
  // samples does not always (see docs/calibration.md), which is what the circle fixes.
  EXPECT_LT(std::sqrt(ss_deg / samples), 0.1);
  EXPECT_LT(std::sqrt(ss_rel / samples), 0.001);
  EXPECT_LT(worst_axis_deg, 0.05);
  EXPECT_LT(worst_angle_deg, 0.1);

  auto spread = [&](auto get) {
    double m = 0, m2 = 0;
    for (int k = 0; k < kRuns; ++k) m += get(k);
    m /= kRuns;
    for (int k = 0; k < kRuns; ++k) m2 += (get(k) - m) * (get(k) - m);
    return std::sqrt(m2 / (kRuns - 1));
  };
  // The sample standard deviation of 50 runs is itself uncertain by about 10 %, so a factor
  // of 1.5 either way is about 4 of its standard deviations.
  double lo = 1e9, hi = 0;
  for (int p = 0; p < 9; ++p) {
    const double empirical = spread([&](int k) { return intr[k][p]; });
    const char* name = intrinsicParameterNames()[p];
    if (reported.sigma[p] == 0) {  // held parameter: no spread either
      EXPECT_EQ(empirical, 0.0) << name;
      continue;
    }
    const double ratio = reported.sigma[p] / empirical;
    std::printf("  %s reported %.4g empirical %.4g ratio %.2f\n", name, reported.sigma[p], empirical, ratio);
    EXPECT_GT(ratio, 1 / 1.5) << name;
    EXPECT_LT(ratio, 1.5) << name;
    lo = std::min(lo, ratio);
    hi = std::max(hi, ratio);
  }
  for (int i = 0; i < c.positions; ++i)
    for (int p = 0; p < 6; ++p) {
      const double empirical = spread([&](int k) { return poses[i][k][p]; });
      const double ratio = reported.views[i].pose_sigma[p] / empirical;
      EXPECT_GT(ratio, 1 / 1.5) << "position " << i << " pose parameter " << p;
      EXPECT_LT(ratio, 1.5) << "position " << i << " pose parameter " << p;
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
    }
  std::printf(
      "reported / empirical standard deviation: %.2f .. %.2f over 9 intrinsics and 24 x 6 pose parameters\n",
      lo, hi);
}

// OpenCV initialising on 24 of the 72 views (IntrinsicsOptions::max_initial_views) reaches
// the same optimum as on all of them: the Ceres refinement of all views has one minimum here.
TEST(Turntable, InitialisingOnASubsetReachesTheSameOptimum) {
  std::vector<BoardDetection> dets = exactDetections();
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, kNoisePx);
  for (auto& d : dets)
    for (auto& p : d.corners) p += Eigen::Vector2d(noise(rng), noise(rng));
  IntrinsicsOptions opt = simulatedLensModel();
  opt.covariance = false;
  const IntrinsicsResult subset = calibrateIntrinsics(dets, board(), opt);
  opt.max_initial_views = 0;
  const IntrinsicsResult all = calibrateIntrinsics(dets, board(), opt);
  // 1e-6 px: both stop at Ceres' tolerances (1e-14 relative), far below the 0.24 px sigma.
  EXPECT_NEAR(subset.camera.fx(), all.camera.fx(), 1e-6);
  EXPECT_NEAR(subset.camera.cx(), all.camera.cx(), 1e-6);
  EXPECT_NEAR(subset.camera.cy(), all.camera.cy(), 1e-6);
  EXPECT_NEAR(subset.camera.distortion().k1, all.camera.distortion().k1, 1e-9);
  EXPECT_NEAR(subset.rms_px, all.rms_px, 1e-9);
  for (std::size_t i = 0; i < dets.size(); ++i)
    EXPECT_LT(
        (subset.views[i].cam_from_board.translation() - all.views[i].cam_from_board.translation()).norm(),
        1e-6);
}

}  // namespace
}  // namespace vdbscan
