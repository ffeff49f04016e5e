// Laser–camera calibration (laser/laser_camera.h): time per calibration on the paper's
// synthetic scenes (20 and 200 lines at 3 px image noise; closed-form start, LM, covariance),
// and, with --protocol, the paper's synthetic protocol tables (mean errors over 100 trials per
// level) that docs/laser-camera.md shows; --dump LINES FILE writes a timed scene for the peer.
// Peer: benchmarks/laser_peers.py (SciPy's
// least_squares on the same residuals). Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

#include "vdbscan/laser/laser_camera.h"
#include "vdbscan/synth/line_scene.h"

namespace {

using namespace vdbscan;

LineScene scene(int lines, unsigned seed) {
  std::mt19937 rng(seed);
  LineSceneOptions so;
  so.lines = lines;
  so.image_noise_px = 3.0;
  return simulateLineScene(so, rng);
}

void BM_LaserCalibration(benchmark::State& state) {
  const LineScene s = scene(static_cast<int>(state.range(0)), 42);
  LaserCalibrationOptions opt;
  opt.analytic_jacobian = state.range(1) != 0;
  double rms = 0;
  for (auto _ : state) {
    LaserCalibrationSummary r;
    benchmark::DoNotOptimize(calibrateLaserCamera(s.constraints, opt, &r));
    rms = r.final_rms;
  }
  state.counters["rms_mm"] = rms;
  state.SetLabel(std::to_string(state.range(0)) + " lines, " +
                 (opt.analytic_jacobian ? "analytic" : "autodiff") + " Jacobian");
}
BENCHMARK(BM_LaserCalibration)
    ->Args({20, 1})
    ->Args({200, 1})
    ->Args({20, 0})
    ->Args({200, 0})
    ->Unit(benchmark::kMicrosecond);

void BM_LaserClosedForm(benchmark::State& state) {
  const LineScene s = scene(static_cast<int>(state.range(0)), 42);
  for (auto _ : state) benchmark::DoNotOptimize(closedFormCamFromLaser(s.constraints));
  state.SetLabel(std::to_string(state.range(0)) + " lines");
}
BENCHMARK(BM_LaserClosedForm)->Arg(20)->Arg(200)->Unit(benchmark::kMicrosecond);

/// Mean and median errors of `trials` calibrations.
void protocolRow(const char* label, double x, int lines, double noise, int trials, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<double> rot, tr;
  int degenerate = 0;
  for (int k = 0; k < trials; ++k) {
    LineSceneOptions so;
    so.lines = lines;
    so.image_noise_px = noise;
    const LineScene sc = simulateLineScene(so, rng);
    LaserCalibrationSummary r;
    calibrateLaserCamera(sc.constraints, {}, &r);
    rot.push_back(rotationErrorDeg(sc.cam_from_laser, r.cam_from_laser));
    tr.push_back(translationErrorPercent(sc.cam_from_laser, r.cam_from_laser));
    degenerate += r.degenerate;
  }
  auto mean = [](const std::vector<double>& v) {
    double m = 0;
    for (double e : v) m += e / v.size();
    return m;
  };
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return 0.5 * (v[(v.size() - 1) / 2] + v[v.size() / 2]);
  };
  std::printf("| %s %g | %.3g | %.3g | %.3g | %.3g | %d |\n", label, x, mean(rot), median(rot), mean(tr),
              median(tr), degenerate);
}

void protocol() {
  std::printf("Protocol 1: 20 random lines, image noise 0..10 px, 100 trials per level\n\n");
  std::printf(
      "| noise (px) | e_rot mean (deg) | e_rot median | e_tr mean (%%) | e_tr median | degenerate |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (int noise = 0; noise <= 10; ++noise) protocolRow("", noise, 20, noise, 100, 1000 + noise);
  std::printf("\nProtocol 2: 3 px image noise, 5..200 lines, 100 trials per level\n\n");
  std::printf("| lines | e_rot mean (deg) | e_rot median | e_tr mean (%%) | e_tr median | degenerate |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (int lines : {5, 8, 10, 20, 50, 100, 200}) {
    if (lines < 6) {
      // One laser point per line, six unknowns: calibrateLaserCamera refuses it (InputError).
      std::printf("| %d | not solvable: %d point-plane pairs < 6 unknowns | | | | |\n", lines, lines);
      continue;
    }
    protocolRow("", lines, lines, 3.0, 100, 2000 + lines);
  }
}

}  // namespace

/// Writes the benchmark's scene of `lines` lines for the peer: a line "truth qx qy qz qw tx
/// ty tz", then one line "nx ny nz d px py pz" per point-plane pair.
void dump(int lines, const char* path) {
  const LineScene s = scene(lines, 42);
  std::FILE* f = std::fopen(path, "w");
  if (!f) return;
  const Eigen::Quaterniond q(s.cam_from_laser.rotation());
  const Eigen::Vector3d t = s.cam_from_laser.translation();
  std::fprintf(f, "truth %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", q.x(), q.y(), q.z(), q.w(), t.x(),
               t.y(), t.z());
  for (const auto& c : s.constraints)
    for (const auto& p : c.points_in_laser)
      std::fprintf(f, "%.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", c.normal_in_cam.x(), c.normal_in_cam.y(),
                   c.normal_in_cam.z(), c.offset, p.x(), p.y(), p.z());
  std::fclose(f);
}

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--protocol") == 0) {
      protocol();
      return 0;
    }
    if (std::strcmp(argv[i], "--dump") == 0 && i + 2 < argc) {
      dump(std::atoi(argv[i + 1]), argv[i + 2]);
      return 0;
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
