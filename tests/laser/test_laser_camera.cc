// Laser–camera calibration (laser/laser_camera.h) against the ground truth of the paper's
// synthetic protocol: random 3-D lines seen by a simulated camera and 2-D laser.
#include <gtest/gtest.h>

#include <random>

#include "support/test_support.h"
#include "vdbscan/laser/laser_camera.h"
#include "vdbscan/synth/line_scene.h"

namespace vdbscan {
namespace {

// calibrateLaserCamera's summary (its product, cam_from_laser, is in it too).
LaserCalibrationSummary solve(const std::vector<PlaneConstraint>& constraints,
                              const LaserCalibrationOptions& options = {}) {
  LaserCalibrationSummary s;
  const Eigen::Isometry3d estimate = calibrateLaserCamera(constraints, options, &s);
  EXPECT_EQ(estimate.matrix(), s.cam_from_laser.matrix());
  return s;
}

struct Errors {
  double rot_deg = 0, tr_pct = 0;
};

/// Mean errors over `trials` scenes of `lines` lines at `noise_px`.
Errors meanErrors(int lines, double noise_px, int trials, unsigned seed) {
  std::mt19937 rng(seed);
  Errors e;
  for (int k = 0; k < trials; ++k) {
    LineSceneOptions so;
    so.lines = lines;
    so.image_noise_px = noise_px;
    const LineScene scene = simulateLineScene(so, rng);
    const LaserCalibrationSummary s = solve(scene.constraints);
    e.rot_deg += rotationErrorDeg(scene.cam_from_laser, s.cam_from_laser) / trials;
    e.tr_pct += translationErrorPercent(scene.cam_from_laser, s.cam_from_laser) / trials;
  }
  return e;
}

TEST(LaserCamera, ZeroNoiseRecoversTheTransform) {
  // Exact data: the closed form is already exact up to rounding and LM keeps it; 1e-6 (the
  // issue's bound) in degrees and percent is far above double rounding on mm-sized data.
  std::mt19937 rng(1);
  for (int k = 0; k < 10; ++k) {
    const LineScene scene = simulateLineScene(LineSceneOptions{}, rng);
    const LaserCalibrationSummary s = solve(scene.constraints);
    EXPECT_LT(rotationErrorDeg(scene.cam_from_laser, s.cam_from_laser), 1e-6);
    EXPECT_LT(translationErrorPercent(scene.cam_from_laser, s.cam_from_laser), 1e-6);
    EXPECT_LT(s.final_rms, 1e-6);
    EXPECT_FALSE(s.degenerate) << s.degeneracy;
    EXPECT_EQ(s.initialisation, "closed form");
    EXPECT_EQ(s.constraints, 20);
  }
}

TEST(LaserCamera, FromAGuessFarFromTheTruth) {
  // 20 degrees and 200 mm off: LM on SE(3) converges to the same exact answer.
  std::mt19937 rng(2);
  const LineScene scene = simulateLineScene(LineSceneOptions{}, rng);
  LaserCalibrationOptions opt;
  opt.use_initial_guess = true;
  opt.initial_cam_from_laser = scene.cam_from_laser;
  opt.initial_cam_from_laser.linear() =
      Eigen::AngleAxisd(20.0 * M_PI / 180.0, Eigen::Vector3d(0.3, -1, 0.2).normalized()).toRotationMatrix() *
      scene.cam_from_laser.rotation();
  opt.initial_cam_from_laser.translation() += Eigen::Vector3d(150, -100, 80);
  const LaserCalibrationSummary s = solve(scene.constraints, opt);
  EXPECT_EQ(s.initialisation, "user guess");
  EXPECT_GT(s.initial_rms, 10.0);
  EXPECT_TRUE(converged(s.termination)) << toString(s.termination) << " " << s.message;
  EXPECT_LT(rotationErrorDeg(scene.cam_from_laser, s.cam_from_laser), 1e-6);
  EXPECT_LT(translationErrorPercent(scene.cam_from_laser, s.cam_from_laser), 1e-6);
}

TEST(LaserCamera, ErrorsGrowWithImageNoise) {
  // The paper's first protocol with 25 trials per level instead of 100 (the full curves are
  // in docs/laser-camera.md). Means of 25 trials are within about 20 % of the 100-trial means
  // (measured), so each level 2x the noise must show a clearly larger mean error, and at
  // 1 px the errors stay below 0.4 deg and 8 % (100-trial means: 0.21 deg and 4.0 %; the
  // translation is only 130 mm long, so 4 % is 5 mm at lines 1 to 3 m away).
  const Errors e1 = meanErrors(20, 1.0, 25, 10);
  const Errors e3 = meanErrors(20, 3.0, 25, 11);
  const Errors e6 = meanErrors(20, 6.0, 25, 12);
  EXPECT_LT(e1.rot_deg, 0.4);
  EXPECT_LT(e1.tr_pct, 8.0);
  EXPECT_LT(e1.rot_deg, e3.rot_deg);
  EXPECT_LT(e3.rot_deg, e6.rot_deg);
  EXPECT_LT(e1.tr_pct, e3.tr_pct);
  EXPECT_LT(e3.tr_pct, e6.tr_pct);
  // Roughly linear in the noise at these levels (a small-noise estimator): 3x the noise gives
  // 2x..4.5x the error.
  EXPECT_GT(e3.rot_deg / e1.rot_deg, 2.0);
  EXPECT_LT(e3.rot_deg / e1.rot_deg, 4.5);
}

TEST(LaserCamera, ErrorsShrinkWithMoreLines) {
  // The paper's second protocol at 3 px, 25 trials: 4x the lines halves the error (1/sqrt(N)),
  // so 10 -> 40 -> 160 lines must decrease.
  const Errors e10 = meanErrors(10, 3.0, 25, 20);
  const Errors e40 = meanErrors(40, 3.0, 25, 21);
  const Errors e160 = meanErrors(160, 3.0, 25, 22);
  EXPECT_GT(e10.rot_deg, e40.rot_deg);
  EXPECT_GT(e40.rot_deg, e160.rot_deg);
  EXPECT_GT(e10.tr_pct, e40.tr_pct);
  EXPECT_GT(e40.tr_pct, e160.tr_pct);
}

TEST(LaserCamera, AnalyticAndAutomaticJacobiansAgree) {
  std::mt19937 rng(3);
  LineSceneOptions so;
  so.image_noise_px = 3.0;
  const LineScene scene = simulateLineScene(so, rng);
  LaserCalibrationOptions a, b;
  b.analytic_jacobian = false;
  const auto sa = solve(scene.constraints, a);
  const auto sb = solve(scene.constraints, b);
  // The same minimum of the same cost; tolerances 1e-6 deg and mm, far below the noise effect.
  EXPECT_LT(rotationErrorDeg(sa.cam_from_laser, sb.cam_from_laser), 1e-6);
  EXPECT_LT((sa.cam_from_laser.translation() - sb.cam_from_laser.translation()).norm(), 1e-6);
  EXPECT_NEAR(sa.final_rms, sb.final_rms, 1e-9);
  // A wrong analytic Jacobian still reaches the minimum, but slowly: on the benchmark's
  // 200-line scene a rotation block off by 2x took 22 iterations and 4x took 66, against 4
  // with automatic derivatives. The right one takes as few as the automatic one (the
  // counts may differ by the last tiny steps at the 1e-15 tolerance).
  std::mt19937 rng42(42);
  LineSceneOptions big;
  big.lines = 200;
  big.image_noise_px = 3.0;
  const LineScene scene200 = simulateLineScene(big, rng42);
  const auto ta = solve(scene200.constraints, a);
  const auto tb = solve(scene200.constraints, b);
  EXPECT_LE(ta.iterations, tb.iterations + 1);
  EXPECT_LE(sa.iterations, sb.iterations + 1);
}

TEST(LaserCamera, CovarianceMatchesTheSpreadOfEstimates) {
  // The predicted standard deviation must be the spread over repeated noisy scenes to within
  // a factor 2 (40 trials: the sample spread itself is uncertain by ~11 %, and the scenes
  // differ).
  std::mt19937 rng(4);
  double pred_rot = 0, pred_tr = 0, sq_rot = 0, sq_tr = 0;
  const int trials = 40;
  for (int k = 0; k < trials; ++k) {
    LineSceneOptions so;
    so.image_noise_px = 2.0;
    const LineScene scene = simulateLineScene(so, rng);
    const auto s = solve(scene.constraints);
    ASSERT_TRUE(s.covariance_ok);
    pred_rot += s.rotation_sigma_deg / trials;
    pred_tr += s.translation_sigma / trials;
    sq_rot += std::pow(rotationErrorDeg(scene.cam_from_laser, s.cam_from_laser), 2) / trials;
    sq_tr += (scene.cam_from_laser.translation() - s.cam_from_laser.translation()).squaredNorm() / trials;
  }
  EXPECT_GT(pred_rot, 0.5 * std::sqrt(sq_rot));
  EXPECT_LT(pred_rot, 2.0 * std::sqrt(sq_rot));
  EXPECT_GT(pred_tr, 0.5 * std::sqrt(sq_tr));
  EXPECT_LT(pred_tr, 2.0 * std::sqrt(sq_tr));
}

TEST(LaserCamera, CovarianceIsTheMonteCarloCovarianceOfOneScene) {
  // One scene's geometry (20 lines, the laser points exact), its image end points re-drawn
  // with 2 px of noise in each of 400 trials: the Monte-Carlo covariance of the estimates
  // (tangent space: the rotation vector of R_est R_true^T, then t_est - t_true) against the
  // predicted covariance averaged over the trials. Per tangent axis, the standard deviations
  // must agree within 10 % (the sample standard deviation of 400 trials is itself uncertain by
  // 1/sqrt(800) = 3.5 %; measured: ratios 0.963 to 1.037), and every correlation coefficient
  // within 0.15 (measured: at most 0.084 apart; their sampling error is about 0.05).
  std::mt19937 rng(41);
  LineSceneOptions so;
  so.image_noise_px = 0.0;
  const LineScene scene = simulateLineScene(so, rng);
  const Eigen::Isometry3d& truth = scene.cam_from_laser;
  const Eigen::Vector2d c(0.5 * (so.width - 1), 0.5 * (so.height - 1));
  std::normal_distribution<double> gauss(0.0, 2.0);
  const int trials = 400;
  Matrix6d mc = Matrix6d::Zero(), predicted = Matrix6d::Zero();
  for (int k = 0; k < trials; ++k) {
    std::vector<PlaneConstraint> cs;
    for (std::size_t i = 0; i < scene.constraints.size(); ++i) {
      const Eigen::Vector2d a = scene.image_segments[i].first + Eigen::Vector2d(gauss(rng), gauss(rng));
      const Eigen::Vector2d b = scene.image_segments[i].second + Eigen::Vector2d(gauss(rng), gauss(rng));
      PlaneConstraint pc = planeThroughCameraCenter((a - c) / so.focal_px, (b - c) / so.focal_px);
      pc.points_in_laser = scene.constraints[i].points_in_laser;
      cs.push_back(pc);
    }
    const auto s = solve(cs);
    ASSERT_TRUE(s.covariance_ok);
    const Eigen::AngleAxisd aa(s.cam_from_laser.rotation() * truth.rotation().transpose());
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = aa.angle() * aa.axis();
    e.tail<3>() = s.cam_from_laser.translation() - truth.translation();
    mc += e * e.transpose() / trials;
    predicted += s.covariance / trials;
  }
  for (int j = 0; j < 6; ++j) {
    const double ratio = std::sqrt(predicted(j, j) / mc(j, j));
    std::printf("axis %d: predicted sigma %.4g, Monte-Carlo %.4g, ratio %.3f\n", j,
                std::sqrt(predicted(j, j)), std::sqrt(mc(j, j)), ratio);
    EXPECT_NEAR(ratio, 1.0, 0.10) << "tangent axis " << j;
  }
  double worst = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i + 1; j < 6; ++j) {
      const double rp = predicted(i, j) / std::sqrt(predicted(i, i) * predicted(j, j));
      const double rm = mc(i, j) / std::sqrt(mc(i, i) * mc(j, j));
      worst = std::max(worst, std::abs(rp - rm));
      EXPECT_NEAR(rp, rm, 0.15) << "tangent axes " << i << ", " << j;
    }
  std::printf("largest correlation difference %.3f\n", worst);
}

TEST(LaserCamera, RobustLossResistsWrongCorrespondences) {
  // 40 lines at 1 px, 4 of them with the laser point moved 200 mm sideways in the scan plane
  // (a wrong break point picked on a neighbouring object). Cauchy at 5 mm (about the 1-px
  // residual at 3 m) must land near the estimate from the clean data (within 1.5x its error
  // plus 0.05 deg / 0.5 %), and plain least squares clearly further off.
  std::mt19937 rng(5);
  LineSceneOptions so;
  so.lines = 40;
  so.image_noise_px = 1.0;
  LineScene scene = simulateLineScene(so, rng);
  const auto clean = solve(scene.constraints);
  for (int k = 0; k < 4; ++k) {
    Eigen::Vector3d& p = scene.constraints[k * 10].points_in_laser[0];
    p += 200.0 * Eigen::Vector3d(-p.y(), p.x(), 0).normalized();
  }
  LaserCalibrationOptions plain, robust;
  robust.loss = LaserLoss::Cauchy;
  robust.loss_scale = 5.0;
  const auto sp = solve(scene.constraints, plain);
  const auto sr = solve(scene.constraints, robust);
  const Eigen::Isometry3d& T = scene.cam_from_laser;
  const double clean_rot = rotationErrorDeg(T, clean.cam_from_laser),
               clean_tr = translationErrorPercent(T, clean.cam_from_laser);
  EXPECT_LT(rotationErrorDeg(T, sr.cam_from_laser), 1.5 * clean_rot + 0.05);
  EXPECT_LT(translationErrorPercent(T, sr.cam_from_laser), 1.5 * clean_tr + 0.5);
  EXPECT_GT(rotationErrorDeg(T, sp.cam_from_laser), 2.0 * rotationErrorDeg(T, sr.cam_from_laser));
  EXPECT_GT(translationErrorPercent(T, sp.cam_from_laser),
            2.0 * translationErrorPercent(T, sr.cam_from_laser));
  std::printf("clean %.3f deg %.2f %%, cauchy %.3f deg %.2f %%, plain %.3f deg %.2f %%\n", clean_rot,
              clean_tr, rotationErrorDeg(T, sr.cam_from_laser), translationErrorPercent(T, sr.cam_from_laser),
              rotationErrorDeg(T, sp.cam_from_laser), translationErrorPercent(T, sp.cam_from_laser));
}

TEST(LaserCamera, ParallelLinesAreReportedDegenerate) {
  // Lines all parallel to one direction: sliding the laser along it changes no residual. With
  // and without noise (10 scenes each) the summary must say so (and name translation as the
  // weak direction), while random lines at the same noise are not flagged.
  for (double noise : {0.0, 3.0})
    for (unsigned seed = 0; seed < 10; ++seed) {
      std::mt19937 rng(60 + seed);
      LineSceneOptions so;
      so.parallel = true;
      so.image_noise_px = noise;
      const LineScene scene = simulateLineScene(so, rng);
      LaserCalibrationOptions opt;
      opt.use_initial_guess = true;  // the closed form has no unique null vector either
      opt.initial_cam_from_laser = scene.cam_from_laser;
      const auto s = solve(scene.constraints, opt);
      EXPECT_TRUE(s.degenerate) << "noise " << noise << " rcond " << s.rcond;
      EXPECT_NE(s.degeneracy.find("translation"), std::string::npos) << s.degeneracy;
      if (noise == 0) {
        // Noise-free parallel lines: exactly singular, no covariance.
        EXPECT_TRUE(s.singular) << s.rcond;
        EXPECT_FALSE(s.covariance_ok);
      } else {
        // Noisy: near-degenerate, not singular. The covariance is kept and names the weak
        // direction's standard deviation; the estimate's actual error along that direction is
        // within 4 of them (a wrong sigma by 4x or more would show in 10 scenes).
        EXPECT_FALSE(s.singular) << s.rcond;
        ASSERT_TRUE(s.covariance_ok);
        EXPECT_GT(s.weakest_sigma, 0.0);
        EXPECT_NE(s.degeneracy.find("standard deviation along it"), std::string::npos) << s.degeneracy;
        // The tangent of the Jacobian: R -> exp(w) R (camera frame), t -> t + dt.
        const Eigen::AngleAxisd dR(
            Eigen::Matrix3d(s.cam_from_laser.rotation() * scene.cam_from_laser.rotation().transpose()));
        Eigen::Matrix<double, 6, 1> e;
        e.head<3>() = dR.angle() * dR.axis();
        e.tail<3>() = s.cam_from_laser.translation() - scene.cam_from_laser.translation();
        EXPECT_LT(std::abs(e.dot(s.weakest_direction)), 4 * s.weakest_sigma)
            << "error " << e.transpose() << " sigma " << s.weakest_sigma;
      }
      so.parallel = false;
      const auto r = solve(simulateLineScene(so, rng).constraints);
      EXPECT_FALSE(r.degenerate) << "noise " << noise << " rcond " << r.rcond;
    }
}

TEST(LaserCamera, TooFewConstraintsIsAnInputError) {
  std::mt19937 rng(7);
  LineSceneOptions so;
  so.lines = 5;
  const LineScene scene = simulateLineScene(so, rng);
  LaserCalibrationOptions opt;
  opt.use_initial_guess = true;
  EXPECT_NE(test::inputErrorOf([&] { solve(scene.constraints, opt); }).find("at least 6"), std::string::npos);
  so.lines = 7;  // enough for LM from a guess, not for the closed form (needs 8 in a plane)
  const LineScene seven = simulateLineScene(so, rng);
  EXPECT_NE(test::inputErrorOf([&] { solve(seven.constraints); }).find("initial guess"), std::string::npos);
  opt.initial_cam_from_laser = seven.cam_from_laser;
  EXPECT_LT(rotationErrorDeg(seven.cam_from_laser, calibrateLaserCamera(seven.constraints, opt)), 1e-6);
}

TEST(LaserCamera, BoardPlaneConstraints) {
  // Zhang & Pless: a board in 6 poses, the laser's points on it, the board plane known in the
  // camera frame. Exact data -> exact transform (closed form with the offset column); 1 mm
  // range noise -> errors below 0.5 deg and 3 % (the lever arm is 130 mm; 30 points per pose).
  const Eigen::Isometry3d truth = LineSceneOptions().cam_from_laser;
  std::mt19937 rng(8);
  std::normal_distribution<double> g(0, 1);
  for (double noise : {0.0, 1.0}) {
    std::vector<PlaneConstraint> cs;
    for (int k = 0; k < 6; ++k) {
      // Board plane in the camera frame, 1.2 to 2 m ahead, tilted up to 30 degrees.
      const Eigen::Vector3d n =
          (Eigen::Vector3d(0, 0, -1) + 0.5 * Eigen::Vector3d(g(rng), g(rng), 0.2 * g(rng))).normalized();
      const Eigen::Vector3d c(100 * g(rng), 100 * g(rng), 1200 + 800 * (k / 5.0));
      PlaneConstraint pc;
      pc.normal_in_cam = n;
      pc.offset = -n.dot(c);
      // Laser beams in the scan plane hitting it: intersect rays from the laser origin.
      const Eigen::Isometry3d laser_from_cam = truth.inverse();
      const Eigen::Vector3d nl = laser_from_cam.rotation() * n;
      const double dl = pc.offset + n.dot(truth.translation());  // plane in the laser frame: nl . p + dl = 0
      for (int i = 0; i < 30; ++i) {
        const double a = (80.0 + 20.0 * i / 29.0) * M_PI / 180.0;
        const Eigen::Vector3d dir(std::cos(a), std::sin(a), 0);
        const double s = -dl / nl.dot(dir);
        ASSERT_GT(s, 0);
        pc.points_in_laser.push_back(dir * (s + noise * g(rng)));
      }
      cs.push_back(pc);
    }
    const auto s = solve(cs);
    EXPECT_FALSE(s.degenerate) << s.briefReport();
    if (noise == 0) {
      EXPECT_LT(rotationErrorDeg(truth, s.cam_from_laser), 1e-6);
      EXPECT_LT(translationErrorPercent(truth, s.cam_from_laser), 1e-6);
    } else {
      EXPECT_LT(rotationErrorDeg(truth, s.cam_from_laser), 0.5);
      EXPECT_LT(translationErrorPercent(truth, s.cam_from_laser), 3.0);
      EXPECT_NEAR(s.final_rms, 1.0, 0.2);  // the range noise, seen through cos(incidence) ~ 1
    }
  }
}

TEST(LaserCamera, CorrespondencesFromAGuess) {
  // The protocol's scenes are hard for matching: every crossing lies on the image of the scan
  // plane, so 20 lines put a plane every degree or two along it. Measured over 50 scenes at
  // 1 px with the true transform as the guess (1 degree tolerance, ratio 2): 91 % of the
  // points matched right, 2.2 % wrong, the rest dropped as ambiguous; with a guess 0.3 degree
  // off, 60 % and 10 %. So the test asserts, over 20 scenes: exact data and the true guess ->
  // no wrong match and at least 80 % matched; 1 px -> at least 80 % right, at most 5 % wrong.
  for (double noise : {0.0, 1.0}) {
    std::mt19937 rng(9);
    int right = 0, wrong = 0, total = 0;
    for (int trial = 0; trial < 20; ++trial) {
      LineSceneOptions so;
      so.image_noise_px = noise;
      const LineScene scene = simulateLineScene(so, rng);
      std::vector<PlaneConstraint> planes;
      std::vector<Eigen::Vector3d> points;
      for (const auto& c : scene.constraints) {
        planes.push_back(c);
        planes.back().points_in_laser.clear();
        points.push_back(c.points_in_laser[0]);
      }
      for (const auto& m : matchPointsToPlanes(planes, points, scene.cam_from_laser))
        for (const auto& p : m.points_in_laser) {
          const int k = std::stoi(m.label.substr(5));  // "line K"
          (scene.constraints[k].points_in_laser[0] == p ? right : wrong)++;
        }
      total += so.lines;
    }
    if (noise == 0) {
      EXPECT_EQ(wrong, 0);
    }
    EXPECT_GE(right, 0.8 * total) << "noise " << noise;
    EXPECT_LE(wrong, 0.05 * total) << "noise " << noise;
  }
  PlaneConstraint off;
  off.offset = 3;
  EXPECT_NE(test::inputErrorOf([&] {
              matchPointsToPlanes({off}, {Eigen::Vector3d(1, 0, 0)}, Eigen::Isometry3d::Identity());
            }).find("camera centre"),
            std::string::npos);
}

TEST(LaserCamera, OptionsAreValidated) {
  LaserCalibrationOptions o;
  EXPECT_NO_THROW(o.validate());
  o.loss_scale = 0;
  EXPECT_NE(test::inputErrorOf([&] { o.validate(); }).find("loss_scale"), std::string::npos);
  EXPECT_EQ(parseEnum<LaserLoss>("cauchy"), LaserLoss::Cauchy);
  EXPECT_NE(test::inputErrorOf([] { parseEnum<LaserLoss>("l1"); }).find("l1"), std::string::npos);
  PlaneConstraint bad;
  bad.normal_in_cam = Eigen::Vector3d(0, 0, 2);
  bad.points_in_laser.assign(8, Eigen::Vector3d(1, 2, 0));
  EXPECT_NE(test::inputErrorOf([&] { solve({bad}); }).find("unit length"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
