// Chessboard detection and Zhang calibration time, with plain OpenCV as the peer in the same
// run: OpenCV's 13 left sample images (640x480, 9x6 corners; needs VDBSCAN_DATA, skips
// otherwise) and 48 simulated 1280x960 views of a 6x8-corner board (24 turntable positions +
// 24 tilted views, synth/calibration_rig.h, rendered once outside the timing).
//
// Ours: detectBoards / calibrateIntrinsics / calibrateDetections (OpenCV initialisation, Ceres
// refinement, covariance of every parameter, turntable fit). Peer: what a user of OpenCV
// writes: imread + findChessboardCorners + cornerSubPix with the same settings, and
// cv::calibrateCamera with default flags, with and without its stdDeviations outputs (which
// are wrong in OpenCV 4.6, opencv issue 19803, but cost the same). The ratios (peer CPU time
// / our CPU time) are printed at the end. Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "support/data_dir.h"
#include "vdbscan/calib/calibrate.h"
#include "vdbscan/synth/calibration_rig.h"
#include "vdbscan/synth/chessboard.h"

namespace {

using namespace vdbscan;

std::vector<std::string> opencvImages() {
  std::vector<std::string> paths;
  const std::string dir = test::dataPath("opencv-chessboard");
  if (dir.empty()) return paths;
  for (int i = 1; i <= 14; ++i) {
    if (i == 10) continue;
    char name[64];
    std::snprintf(name, sizeof(name), "/left%02d.jpg", i);
    paths.push_back(dir + name);
  }
  return paths;
}

// --- the peer: plain OpenCV -------------------------------------------------------------

std::vector<std::vector<cv::Point2f>> peerDetect(const std::vector<cv::Mat>& images, cv::Size pattern,
                                                 int half_window) {
  std::vector<std::vector<cv::Point2f>> all;
  for (const auto& grey : images) {
    std::vector<cv::Point2f> corners;
    if (cv::findChessboardCorners(grey, pattern, corners,
                                  cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
      cv::cornerSubPix(grey, corners, cv::Size(half_window, half_window), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-4));
      all.push_back(corners);
    }
  }
  return all;
}

double peerCalibrate(const std::vector<std::vector<cv::Point2f>>& corners, const BoardSpec& board,
                     cv::Size size, int flags, bool std_deviations) {
  std::vector<cv::Point3f> obj;
  for (const auto& X : board.objectPoints()) obj.emplace_back(float(X.x()), float(X.y()), float(X.z()));
  std::vector<std::vector<cv::Point3f>> objs(corners.size(), obj);
  cv::Mat K, dist, si, se, errs;
  std::vector<cv::Mat> rvecs, tvecs;
  if (std_deviations)
    return cv::calibrateCamera(objs, corners, size, K, dist, rvecs, tvecs, si, se, errs, flags);
  return cv::calibrateCamera(objs, corners, size, K, dist, rvecs, tvecs, flags);
}

std::vector<std::vector<cv::Point2f>> toCv(const std::vector<BoardDetection>& dets) {
  std::vector<std::vector<cv::Point2f>> out;
  for (const auto& d : dets) {
    if (!d.found) continue;
    std::vector<cv::Point2f> pts;
    for (const auto& c : d.corners) pts.emplace_back(float(c.x()), float(c.y()));
    out.push_back(pts);
  }
  return out;
}

// --- OpenCV's sample set ----------------------------------------------------------------

void BM_OpenCvDetect(benchmark::State& state) {
  const auto paths = opencvImages();
  if (paths.empty()) return state.SkipWithError("VDBSCAN_DATA not set");
  DetectionOptions opt;
  opt.detector = state.range(0) ? DetectorKind::SectorBased : DetectorKind::Classic;
  opt.parallelism = Parallelism{static_cast<int>(state.range(1))};
  for (auto _ : state) {
    auto d = detectBoards(paths, BoardSpec::parse("9x6", 25), opt);
    benchmark::DoNotOptimize(d);
  }
  state.SetLabel(std::string(state.range(0) ? "sb" : "classic") + ", 13 views, " +
                 std::to_string(state.range(1)) + " thread(s)");
}
BENCHMARK(BM_OpenCvDetect)->Args({0, 1})->Args({0, 2})->Args({1, 2})->Unit(benchmark::kMillisecond);

void BM_PeerOpenCvDetect(benchmark::State& state) {
  const auto paths = opencvImages();
  if (paths.empty()) return state.SkipWithError("VDBSCAN_DATA not set");
  for (auto _ : state) {
    std::vector<cv::Mat> images;
    for (const auto& p : paths) images.push_back(cv::imread(p, cv::IMREAD_GRAYSCALE));
    benchmark::DoNotOptimize(peerDetect(images, cv::Size(9, 6), 11));
  }
  state.SetLabel("OpenCV imread + findChessboardCorners + cornerSubPix, 1 thread");
}
BENCHMARK(BM_PeerOpenCvDetect)->Unit(benchmark::kMillisecond);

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

void BM_PeerOpenCvCalibrate(benchmark::State& state) {
  const auto paths = opencvImages();
  if (paths.empty()) return state.SkipWithError("VDBSCAN_DATA not set");
  const BoardSpec board = BoardSpec::parse("9x6", 25);
  const auto corners = toCv(detectBoards(paths, board));
  double rms = 0;
  for (auto _ : state) rms = peerCalibrate(corners, board, cv::Size(640, 480), 0, state.range(0) != 0);
  state.SetLabel(std::string("cv::calibrateCamera, default flags, ") + (state.range(0) ? "with" : "no") +
                 " stdDeviations, rms " + std::to_string(rms));
}
BENCHMARK(BM_PeerOpenCvCalibrate)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

// --- 48 simulated views ------------------------------------------------------------------

struct Simulated {
  BoardSpec board;
  cv::Size size;
  std::vector<cv::Mat> images;
};

// The test rig's geometry (tests/calib/test_turntable.cc) at half its resolution, with 24
// tilted views instead of 48: 1280x960, f = 700 px.
const Simulated& simulated() {
  static const Simulated s = [] {
    Simulated r;
    r.board = simulatedBoard();
    TurntableCaptureSpec spec;
    const Camera& full = spec.camera;
    Eigen::Matrix3d K = full.K();
    K.topRows<2>() *= 0.5;
    K(0, 2) = (full.cx() + 0.5) * 0.5 - 0.5;  // pixel centres: (c + 0.5) scales
    K(1, 2) = (full.cy() + 0.5) * 0.5 - 0.5;
    spec.camera =
        Camera(K, Eigen::Isometry3d::Identity(), full.width() / 2, full.height() / 2, full.distortion());
    spec.tilted_views = 24;
    const TurntableCapture capture = makeTurntableCapture(spec, r.board);
    r.size = cv::Size(capture.camera.width(), capture.camera.height());
    r.images = renderTurntableCapture(capture, r.board, simulatedPhotoOptions(), 10);
    return r;
  }();
  return s;
}

std::vector<BoardDetection> simulatedDetections() {
  const Simulated& s = simulated();
  DetectionOptions dopt;
  dopt.subpix_half_window = 7;
  std::vector<BoardDetection> dets;
  for (std::size_t i = 0; i < s.images.size(); ++i) {
    dets.push_back(detectBoard(s.images[i], s.board, dopt));
    dets.back().name = "view" + std::to_string(i);
  }
  return dets;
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

void BM_PeerSimulatedDetect(benchmark::State& state) {
  const Simulated& s = simulated();
  std::size_t found = 0;
  for (auto _ : state) found = peerDetect(s.images, cv::Size(6, 8), 7).size();
  state.SetLabel("OpenCV findChessboardCorners + cornerSubPix, 1 thread, " + std::to_string(found) +
                 " found");
}
BENCHMARK(BM_PeerSimulatedDetect)->Unit(benchmark::kMillisecond);

void BM_SimulatedCalibrate(benchmark::State& state) {
  const Simulated& s = simulated();
  const auto dets = simulatedDetections();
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
                 " covariance, rms " + std::to_string(rms) + ", ceres iterations " +
                 std::to_string(iterations));
}
BENCHMARK(BM_SimulatedCalibrate)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_PeerSimulatedCalibrate(benchmark::State& state) {
  const Simulated& s = simulated();
  const auto corners = toCv(simulatedDetections());
  double rms = 0;
  for (auto _ : state) rms = peerCalibrate(corners, s.board, s.size, 0, state.range(0) != 0);
  state.SetLabel(std::string("cv::calibrateCamera, default flags, ") + (state.range(0) ? "with" : "no") +
                 " stdDeviations, rms " + std::to_string(rms));
}
BENCHMARK(BM_PeerSimulatedCalibrate)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

// Keeps every run's CPU time and prints peer / ours after the table. CPU time, not wall time:
// the pairs compared are single-threaded, and CPU time is far less disturbed by other jobs on
// a shared machine.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs)
      if (!r.error_occurred) times_[r.benchmark_name()] = r.GetAdjustedCPUTime();
    ConsoleReporter::ReportRuns(runs);
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    const char* pairs[][3] = {
        {"BM_PeerOpenCvDetect", "BM_OpenCvDetect/0/1", "OpenCV set, detection (1 thread)"},
        {"BM_PeerOpenCvCalibrate/1", "BM_OpenCvCalibrate/1",
         "OpenCV set, calibration with standard deviations"},
        {"BM_PeerOpenCvCalibrate/0", "BM_OpenCvCalibrate/0", "OpenCV set, calibration without"},
        {"BM_PeerSimulatedDetect", "BM_SimulatedDetect", "48 simulated views, detection"},
        {"BM_PeerSimulatedCalibrate/1", "BM_SimulatedCalibrate/1",
         "48 simulated views, calibration with standard deviations"},
        {"BM_PeerSimulatedCalibrate/0", "BM_SimulatedCalibrate/0", "48 simulated views, calibration without"},
    };
    std::printf("\nratio OpenCV / vdbscan, CPU time (> 1: vdbscan faster)\n");
    for (const auto& p : pairs) {
      const auto a = times_.find(p[0]), b = times_.find(p[1]);
      if (a == times_.end() || b == times_.end()) continue;
      std::printf("  %-58s %8.2f\n", p[2], a->second / b->second);
    }
  }

 private:
  std::map<std::string, double> times_;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}
