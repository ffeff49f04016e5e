// Chessboard detection and Zhang calibration time: OpenCV's 13 left sample images (640x480,
// 9x6 corners; needs VDBSCAN_DATA, skips otherwise) and 48 simulated 1280x960 views of a 6x8
// board (24 turntable positions + 24 tilted views, rendered once outside the timing).
// Calibration includes the Ceres refinement and the covariance of all parameters.
// Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cstdlib>

#include "vdbscan/calib/calibrate.h"
#include "vdbscan/synth/chessboard.h"

namespace {

using namespace vdbscan;

std::vector<std::string> opencvImages() {
  std::vector<std::string> paths;
  const char* env = std::getenv("VDBSCAN_DATA");
  if (!env) return paths;
  for (int i = 1; i <= 14; ++i) {
    if (i == 10) continue;
    char name[64];
    std::snprintf(name, sizeof(name), "/opencv-chessboard/left%02d.jpg", i);
    paths.push_back(std::string(env) + name);
  }
  return paths;
}

void BM_OpenCvDetect(benchmark::State& state) {
  const auto paths = opencvImages();
  if (paths.empty()) return state.SkipWithError("VDBSCAN_DATA not set");
  DetectionOptions opt;
  opt.detector = state.range(0) ? DetectorKind::SectorBased : DetectorKind::Classic;
  for (auto _ : state) {
    auto d = detectBoards(paths, BoardSpec::parse("9x6", 25), opt, Parallelism{static_cast<int>(state.range(1))});
    benchmark::DoNotOptimize(d);
  }
  state.SetLabel(std::string(state.range(0) ? "sb" : "classic") + ", 13 views, " + std::to_string(state.range(1)) +
                 " thread(s)");
}
BENCHMARK(BM_OpenCvDetect)->Args({0, 1})->Args({0, 2})->Args({1, 2})->Unit(benchmark::kMillisecond);

void BM_OpenCvCalibrate(benchmark::State& state) {
  const auto paths = opencvImages();
  if (paths.empty()) return state.SkipWithError("VDBSCAN_DATA not set");
  const BoardSpec board = BoardSpec::parse("9x6", 25);
  const auto detections = detectBoards(paths, board);
  IntrinsicsOptions opt;
  opt.covariance = state.range(0) != 0;
  for (auto _ : state) benchmark::DoNotOptimize(calibrateIntrinsics(detections, board, opt));
  state.SetLabel(opt.covariance ? "with covariance" : "no covariance");
}
BENCHMARK(BM_OpenCvCalibrate)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

struct Simulated {
  BoardSpec board;
  std::vector<cv::Mat> images;
};

const Simulated& simulated() {
  static const Simulated s = [] {
    Simulated r;
    r.board.cols = 6;
    r.board.rows = 8;
    r.board.square = 30;
    Eigen::Matrix3d K;
    K << 1800, 0, 645.3, 0, 1795, 478.2, 0, 0, 1;
    Distortion d;
    d.k1 = -0.12;
    d.k2 = 0.09;
    const Camera camera(K, Eigen::Isometry3d::Identity(), 1280, 960, d);
    ChessboardSpec spec;
    spec.squares_x = 7;
    spec.squares_y = 9;
    spec.square_size = 30;
    ChessboardRenderOptions ro;
    ro.supersampling = 2;
    ro.blur_sigma_px = 0.8;
    ro.noise_sigma = 2;
    ChessboardRenderer renderer(spec, camera, ro);
    const Eigen::Vector3d half(75, 105, 0);
    for (int i = 0; i < 48; ++i) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      if (i < 24) {  // the board on a table seen from 40 degrees elevation, turned 15 degrees a step
        T.linear() = (Eigen::AngleAxisd(-(90 + 40) * M_PI / 180, Eigen::Vector3d::UnitX()) *
                      Eigen::AngleAxisd(i * M_PI / 12, Eigen::Vector3d::UnitZ()))
                         .toRotationMatrix();
      } else {  // tilted in front of the camera
        const double a = (i - 24) * M_PI / 12;
        T.linear() = (Eigen::AngleAxisd(0.6 * std::cos(a), Eigen::Vector3d::UnitX()) *
                      Eigen::AngleAxisd(0.6 * std::sin(a), Eigen::Vector3d::UnitY()))
                         .toRotationMatrix();
      }
      T.translation() = Eigen::Vector3d(0, 0, 650) - T.linear() * half;
      r.images.push_back(renderer.render(T, 10 + i));
    }
    return r;
  }();
  return s;
}

void BM_SimulatedDetect(benchmark::State& state) {
  const Simulated& s = simulated();
  DetectionOptions opt;
  opt.subpix_half_window = 7;
  int found = 0;
  for (auto _ : state) {
    found = 0;
    for (const auto& im : s.images) found += detectBoard(im, s.board, opt).found;
  }
  state.SetLabel("48 views 1280x960, classic, 1 thread, " + std::to_string(found) + " found");
}
BENCHMARK(BM_SimulatedDetect)->Unit(benchmark::kMillisecond);

void BM_SimulatedCalibrate(benchmark::State& state) {
  const Simulated& s = simulated();
  DetectionOptions dopt;
  dopt.subpix_half_window = 7;
  std::vector<BoardDetection> dets;
  for (std::size_t i = 0; i < s.images.size(); ++i) {
    dets.push_back(detectBoard(s.images[i], s.board, dopt));
    dets.back().name = "view" + std::to_string(i);
  }
  CalibrationOptions opt;
  opt.intrinsics.covariance = state.range(0) != 0;
  opt.turntable_views = 24;
  double rms = 0;
  int iterations = 0;
  for (auto _ : state) {
    const auto r = calibrateDetections(dets, s.board, opt);
    rms = r.intrinsics.rms_px;
    iterations = r.intrinsics.ceres_iterations;
  }
  state.SetLabel(std::string("48 views, turntable fit, ") + (opt.intrinsics.covariance ? "with" : "no") +
                 " covariance, rms " + std::to_string(rms) + ", ceres iterations " + std::to_string(iterations));
}
BENCHMARK(BM_SimulatedCalibrate)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
