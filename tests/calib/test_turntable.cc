// Simulated turntable (exact ground truth): a 7x9-square, 30 mm board (6x8 inner corners) on a
// turntable seen by a known 1280x960 camera with radial distortion, 24 positions (15 degree
// steps) plus 12 tilted views; rendered (2x2 supersampling, 0.8 px blur, grey-level noise 2),
// detected with the classic detector, calibrated.
//
// Noise: the accuracy test calibrates the detected corners as they are (about 0.1 px from
// the truth). The uncertainty test adds 0.3 px Gaussian noise per coordinate to the exact
// corner projections and compares the reported standard deviations with the spread over 50
// repetitions (the noise goes on the corners, not into re-rendered images, to keep the test
// short). With 0.3 px of corner
// noise this geometry gives sigma(cy) = 1.8 px, so the accuracy bounds of issue 5 (principal
// point < 1 px, poses < 0.1 deg) are checked at the detector's own noise level, not at 0.3 px.
#include "vdbscan/calib/calibrate.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

constexpr double kSquare = 30.0;   // mm
constexpr int kPositions = 24;
constexpr double kNoisePx = 0.3;   // corner noise, px

Camera trueCamera() {
  Eigen::Matrix3d K;
  K << 1800.0, 0, 645.3, 0, 1795.0, 478.2, 0, 0, 1;
  Distortion d;
  d.k1 = -0.12;
  d.k2 = 0.09;
  return Camera(K, Eigen::Isometry3d::Identity(), 1280, 960, d);
}

BoardSpec board() {
  BoardSpec b;
  b.cols = 6;
  b.rows = 8;
  b.square = kSquare;
  return b;
}

// World: table frame, z up along the axis, origin on the table at the axis. The camera looks
// at the table centre from 750 mm at 40 degrees elevation. The board lies on the table with
// its centre 20 mm off the axis.
Eigen::Isometry3d camFromTable() {
  const double elev = 40.0 * M_PI / 180.0, dist = 650.0;
  const Eigen::Vector3d eye(0, -dist * std::cos(elev), dist * std::sin(elev));
  const Eigen::Vector3d target(0, 0, 0);
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();  // image right
  const Eigen::Vector3d y = z.cross(x);                                       // image down
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = z.transpose();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = -R * eye;
  return T;
}

Eigen::Isometry3d tableFromBoard(double angle) {
  const BoardSpec b = board();
  Eigen::Isometry3d centre = Eigen::Isometry3d::Identity();  // board centre to board origin
  centre.translation() = Eigen::Vector3d(-(b.cols - 1) * b.square / 2, -(b.rows - 1) * b.square / 2, 0);
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.translation() = Eigen::Vector3d(20.0, 0, 0);
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  turn.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // The board's z axis points into the table, away from the camera (a board seen from the
  // front, as the detector numbers it).
  Eigen::Isometry3d face_up = Eigen::Isometry3d::Identity();
  face_up.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return turn * offset * face_up * centre;
}

struct Scene {
  Camera camera = trueCamera();
  std::vector<Eigen::Isometry3d> poses;  // cam_from_board, turntable first
  std::vector<BoardDetection> detections;
  double render_s = 0, detect_s = 0;
};

// Rendered and detected once for all tests (the expensive part).
const Scene& scene() {
  static const Scene s = [] {
    Scene s;
    for (int i = 0; i < kPositions; ++i) s.poses.push_back(camFromTable() * tableFromBoard(i * 2 * M_PI / kPositions));
    // Tilted views: the board held up in front of the camera at various angles.
    const BoardSpec b = board();
    const Eigen::Vector3d half((b.cols - 1) * b.square / 2, (b.rows - 1) * b.square / 2, 0);
    // Tilt about x, about y (degrees), turn about the normal, image-plane offset (mm).
    const double tilts[12][5] = {{40, 0, 10, 0, 0},     {-40, 0, -5, 0, 0},   {0, 40, 80, 0, 0},
                                 {0, -40, 95, 0, 0},    {30, 30, 40, -60, -40}, {-30, 25, -30, 60, 40},
                                 {30, -30, 0, 60, -40}, {-30, -30, 90, -60, 40}, {15, 0, 0, -70, 0},
                                 {-15, 0, 0, 70, 0},    {0, 20, 90, 0, -50},  {0, -20, 90, 0, 50}};
    for (const auto& t : tilts) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = (Eigen::AngleAxisd(t[0] * M_PI / 180, Eigen::Vector3d::UnitX()) *
                    Eigen::AngleAxisd(t[1] * M_PI / 180, Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(t[2] * M_PI / 180, Eigen::Vector3d::UnitZ()))
                       .toRotationMatrix();
      T.translation() = Eigen::Vector3d(t[3], t[4], 650) - T.linear() * half;
      s.poses.push_back(T);
    }
    ChessboardSpec spec;
    spec.squares_x = b.cols + 1;
    spec.squares_y = b.rows + 1;
    spec.square_size = b.square;
    ChessboardRenderOptions ro;
    ro.supersampling = 2;
    ro.blur_sigma_px = 0.8;
    ro.noise_sigma = 2.0;
    const auto t0 = std::chrono::steady_clock::now();
    ChessboardRenderer renderer(spec, s.camera, ro);
    std::vector<cv::Mat> images;
    for (std::size_t i = 0; i < s.poses.size(); ++i) images.push_back(renderer.render(s.poses[i], 100 + i));
    const auto t1 = std::chrono::steady_clock::now();
    DetectionOptions dopt;
    dopt.subpix_half_window = 7;  // squares are ~40-80 px here
    for (std::size_t i = 0; i < images.size(); ++i) {
      BoardDetection d = detectBoard(images[i], b, dopt);
      d.name = "view" + std::to_string(i);
      s.detections.push_back(d);
    }
    const auto t2 = std::chrono::steady_clock::now();
    s.render_s = std::chrono::duration<double>(t1 - t0).count();
    s.detect_s = std::chrono::duration<double>(t2 - t1).count();
    if (const char* dir = std::getenv("VDBSCAN_CALIB_DUMP"))  // for looking at the renders
      for (std::size_t i = 0; i < images.size(); ++i) writeImage(std::string(dir) + "/view" + std::to_string(i) + ".png", images[i]);
    return s;
  }();
  return s;
}

// The simulated lens has radial distortion only (k1, k2); the model estimated matches it.
IntrinsicsOptions simulatedLensModel() {
  IntrinsicsOptions o;
  o.radial = 2;
  o.tangential = false;
  return o;
}

double rotationErrorDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

std::vector<BoardDetection> withCornerNoise(std::vector<BoardDetection> dets, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, kNoisePx);
  for (auto& d : dets)
    for (auto& c : d.corners) c += Eigen::Vector2d(noise(rng), noise(rng));
  return dets;
}

TEST(Turntable, RendersAreDetectedToSubPixel) {
  const Scene& s = scene();
  std::printf("render %.2f s, detect %.2f s for %zu views\n", s.render_s, s.detect_s, s.poses.size());
  const BoardSpec b = board();
  Eigen::Isometry3d flip;
  flip.matrix() = b.flip();
  double ss = 0;
  int n = 0, reversed = 0;
  for (std::size_t i = 0; i < s.poses.size(); ++i) {
    ASSERT_TRUE(s.detections[i].found) << "view " << i;
    auto truth = projectBoard(b, s.camera, s.poses[i]);
    const auto truth_flipped = projectBoard(b, s.camera, s.poses[i] * flip);
    if ((truth_flipped[0] - s.detections[i].corners[0]).norm() < (truth[0] - s.detections[i].corners[0]).norm()) {
      truth = truth_flipped;
      ++reversed;
    }
    double vs = 0;
    for (std::size_t k = 0; k < truth.size(); ++k, ++n) { ss += (truth[k] - s.detections[i].corners[k]).squaredNorm(); vs += (truth[k] - s.detections[i].corners[k]).squaredNorm(); }
    EXPECT_LT(std::sqrt(vs / truth.size()), 0.2) << "view " << i;
  }
  const double rms = std::sqrt(ss / n);
  std::printf("detected corners vs truth: rms %.4f px; %d of %zu views numbered from the other end\n", rms, reversed,
              s.poses.size());
  EXPECT_LT(rms, 0.15);
}

// Accuracy: focal < 0.2 %, principal point < 1 px, poses < 0.1 deg and < 0.1 % of distance,
// corner order consistent along the turntable, axis = the table's z axis.
TEST(Turntable, CalibrationMatchesGroundTruth) {
  const Scene& s = scene();
  const BoardSpec b = board();
  CalibrationOptions opt;
  opt.turntable_views = kPositions;
  opt.intrinsics = simulatedLensModel();
  const CalibrationResult r = calibrateDetections(s.detections, b, opt);
  const Camera& c = r.intrinsics.camera;
  std::printf("fx %.3f (%.3f) fy %.3f (%.3f) cx %.3f (%.3f) cy %.3f (%.3f) rms %.3f sigma x %.3f y %.3f\n", c.fx(),
              r.intrinsics.sigma[0], c.fy(), r.intrinsics.sigma[1], c.cx(), r.intrinsics.sigma[2], c.cy(), r.intrinsics.sigma[3], r.intrinsics.rms_px,
              r.intrinsics.residual_sigma_x, r.intrinsics.residual_sigma_y);
  EXPECT_LT(std::abs(c.fx() / s.camera.fx() - 1), 0.002);
  EXPECT_LT(std::abs(c.fy() / s.camera.fy() - 1), 0.002);
  EXPECT_LT(std::abs(c.cx() - s.camera.cx()), 1.0);
  EXPECT_LT(std::abs(c.cy() - s.camera.cy()), 1.0);
  EXPECT_LT(r.intrinsics.residual_sigma_x, 0.15);  // the detector's error on the renders
  EXPECT_LT(r.intrinsics.residual_sigma_y, 0.15);
  EXPECT_TRUE(r.intrinsics.outlier_views.empty());

  // The first view fixes the numbering; the truth is taken in that numbering.
  Eigen::Isometry3d flip = Eigen::Isometry3d::Identity();
  flip.matrix() = b.flip();
  const bool first_reversed = rotationErrorDeg(r.intrinsics.views[0].cam_from_board, s.poses[0] * flip) <
                              rotationErrorDeg(r.intrinsics.views[0].cam_from_board, s.poses[0]);
  double worst_deg = 0, worst_rel = 0;
  for (int i = 0; i < kPositions; ++i) {
    const Eigen::Isometry3d truth = first_reversed ? s.poses[i] * flip : s.poses[i];
    const Eigen::Isometry3d& est = r.cameras[i].camFromWorld();
    worst_deg = std::max(worst_deg, rotationErrorDeg(est, truth));
    worst_rel = std::max(worst_rel, (est.translation() - truth.translation()).norm() / truth.translation().norm());
  }
  std::printf("turntable poses: worst %.4f deg, %.4f %% of distance\n", worst_deg, 100 * worst_rel);
  EXPECT_LT(worst_deg, 0.1);
  EXPECT_LT(worst_rel, 0.001);

  ASSERT_TRUE(r.turntable.has_value());
  const TurntableFit& t = *r.turntable;
  const Eigen::Vector3d true_axis = camFromTable().linear() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d true_point = camFromTable().translation();  // table origin, on the axis
  const double axis_err = std::acos(std::min(1.0, std::abs(t.axis_in_cam.dot(true_axis)))) * 180 / M_PI;
  const Eigen::Vector3d d = t.axis_point_in_cam - true_point;
  const double line_dist = (d - d.dot(true_axis) * true_axis).norm();
  std::printf("axis error %.4f deg, %.3f mm off; rms to circle %.4f deg %.3f mm\n", axis_err, line_dist,
              t.rms_rotation_deg, t.rms_translation);
  EXPECT_LT(axis_err, 0.1);
  EXPECT_LT(line_dist, 1.0);
  for (int i = 0; i < kPositions; ++i)
    EXPECT_NEAR(t.angles_rad[i] * 180 / M_PI, i * 360.0 / kPositions, 0.1) << "position " << i;

  // Regularised onto the circle: still within tolerance.
  opt.turntable.regularize = true;
  const CalibrationResult rr = calibrateDetections(s.detections, b, opt);
  for (int i = 0; i < kPositions; ++i) {
    const Eigen::Isometry3d truth = first_reversed ? s.poses[i] * flip : s.poses[i];
    EXPECT_LT(rotationErrorDeg(rr.cameras[i].camFromWorld(), truth), 0.1);
  }
}

// The reported standard deviations against the spread of repeated noisy runs. To keep the
// test short the noise is added to the exact corner projections rather than re-rendering.
TEST(Turntable, StandardDeviationsMatchMonteCarlo) {
  const Scene& s = scene();
  const BoardSpec b = board();
  std::vector<BoardDetection> exact = s.detections;
  for (std::size_t i = 0; i < exact.size(); ++i) exact[i].corners = projectBoard(b, s.camera, s.poses[i]);
  IntrinsicsOptions opt = simulatedLensModel();
  const IntrinsicsResult reported = calibrateIntrinsics(withCornerNoise(exact, 1), b, opt);
  opt.covariance = false;
  constexpr int kRuns = 50;
  std::vector<std::array<double, 9>> intr;
  std::vector<Vector6d> pose0;  // a turntable view's pose, rotation vector + translation
  const auto t0 = std::chrono::steady_clock::now();
  for (int run = 0; run < kRuns; ++run) {
    const IntrinsicsResult r = calibrateIntrinsics(withCornerNoise(exact, 1000 + run), b, opt);
    const Camera& c = r.camera;
    const Distortion& d = c.distortion();
    intr.push_back({c.fx(), c.fy(), c.cx(), c.cy(), d.k1, d.k2, d.p1, d.p2, d.k3});
    const Eigen::AngleAxisd aa(r.views[5].cam_from_board.rotation());
    Vector6d p;
    p << aa.angle() * aa.axis(), r.views[5].cam_from_board.translation();
    pose0.push_back(p);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%d runs in %.2f s\n", kRuns, secs);
  auto spread = [&](auto get) {
    double m = 0, m2 = 0;
    for (int k = 0; k < kRuns; ++k) m += get(k);
    m /= kRuns;
    for (int k = 0; k < kRuns; ++k) m2 += (get(k) - m) * (get(k) - m);
    return std::sqrt(m2 / (kRuns - 1));
  };
  for (int p = 0; p < 9; ++p) {
    const double empirical = spread([&](int k) { return intr[k][p]; });
    const double ratio = reported.sigma[p] / empirical;
    std::printf("  %s reported %.4g empirical %.4g ratio %.2f\n", intrinsicParameterNames()[p], reported.sigma[p],
                empirical, ratio);
    if (reported.sigma[p] == 0) {  // held parameter: no spread either
      EXPECT_EQ(empirical, 0.0);
      continue;
    }
    EXPECT_GT(ratio, 1 / 1.5) << intrinsicParameterNames()[p];
    EXPECT_LT(ratio, 1.5) << intrinsicParameterNames()[p];
  }
  for (int p = 0; p < 6; ++p) {
    const double empirical = spread([&](int k) { return pose0[k][p]; });
    const double ratio = reported.views[5].pose_sigma[p] / empirical;
    std::printf("  pose[%d] reported %.4g empirical %.4g ratio %.2f\n", p, reported.views[5].pose_sigma[p], empirical,
                ratio);
    EXPECT_GT(ratio, 1 / 1.5);
    EXPECT_LT(ratio, 1.5);
  }
}

}  // namespace
}  // namespace vdbscan
