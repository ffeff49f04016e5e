// Points triangulated per second: ours (N-view DLT on undistorted coordinates, then the
// Levenberg-Marquardt refinement through the distorted camera model and the 3x3 covariance;
// or the DLT alone)
// for two and four views of the simulated mirror rig, beside OpenCV's cv::triangulatePoints
// (two views only, linear), with cv::undistortPoints first so that both start from distorted
// pixels. 20,000 points in a 60 mm box with 0.2 px noise, generated once outside the timing;
// one thread. The label of each two-view case gives the ratio of its CPU time to OpenCV's,
// measured in the same process (CPU time, because the machine is shared). Results: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <ctime>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <random>

#include "vdbscan/multiview/triangulation.h"
#include "vdbscan/synth/mark_rig.h"

namespace {

using namespace vdbscan;

constexpr int kPoints = 20000;

struct Data {
  CameraSet cameras;
  std::vector<Eigen::Vector3d> truth;
  std::vector<std::vector<Eigen::Vector2d>> pixels;  // [view][point]
};

const Data& data() {
  static const Data d = [] {
    Data r;
    for (const View& v : mirrorRigViews()) r.cameras.push_back(v.camera);
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(-30, 30);
    std::normal_distribution<double> noise(0, 0.2);
    r.pixels.resize(4);
    for (int k = 0; k < kPoints; ++k) {
      const Eigen::Vector3d X(u(rng), u(rng), 0.3 * u(rng));
      r.truth.push_back(X);
      for (int v = 0; v < 4; ++v)
        r.pixels[v].push_back(r.cameras[v].project(X) + Eigen::Vector2d(noise(rng), noise(rng)));
    }
    return r;
  }();
  return d;
}

std::vector<PointObservations> observations(int views) {
  const Data& d = data();
  std::vector<PointObservations> obs(kPoints);
  for (int k = 0; k < kPoints; ++k)
    for (int v = 0; v < views; ++v) {
      obs[k].views.push_back(v);
      obs[k].pixels.push_back(d.pixels[v][k]);
    }
  return obs;
}

cv::Mat opencvTriangulate() {
  const Data& d = data();
  cv::Mat pts4;
  std::vector<cv::Point2d> und[2];
  cv::Mat P[2];
  for (int v = 0; v < 2; ++v) {
    const Camera& c = d.cameras[v];
    cv::Mat K, dist = (cv::Mat_<double>(1, 5) << c.distortion().k1, c.distortion().k2, c.distortion().p1,
                       c.distortion().p2, c.distortion().k3);
    cv::eigen2cv(Eigen::Matrix3d(c.K()), K);
    std::vector<cv::Point2d> in;
    in.reserve(kPoints);
    for (const auto& p : d.pixels[v]) in.emplace_back(p.x(), p.y());
    // Normalised undistorted coordinates, and P = [R | t].
    cv::undistortPoints(in, und[v], K, dist);
    Eigen::Matrix<double, 3, 4> Rt;
    Rt.leftCols<3>() = c.camFromWorld().linear();
    Rt.col(3) = c.camFromWorld().translation();
    cv::eigen2cv(Rt, P[v]);
  }
  cv::triangulatePoints(P[0], P[1], und[0], und[1], pts4);
  return pts4;
}

double opencvSecondsPerRun() {
  static const double s = [] {
    opencvTriangulate();
    const std::clock_t t0 = std::clock();
    for (int i = 0; i < 10; ++i) benchmark::DoNotOptimize(opencvTriangulate());
    return static_cast<double>(std::clock() - t0) / CLOCKS_PER_SEC / 10;
  }();
  return s;
}

double rmsError(const std::vector<TriangulatedPoint>& r, bool dlt) {
  double ss = 0;
  for (size_t k = 0; k < r.size(); ++k)
    ss += ((dlt ? r[k].dlt_in_world : r[k].point_in_world) - data().truth[k]).squaredNorm();
  return std::sqrt(ss / r.size());
}

void BM_Ours(benchmark::State& state) {
  const int views = static_cast<int>(state.range(0));
  const bool refine = state.range(1) != 0;
  const auto obs = observations(views);
  TriangulationOptions opt;
  opt.refine = refine;
  opt.covariance = refine;
  opt.parallelism = Parallelism{1};
  std::vector<TriangulatedPoint> r;
  const std::clock_t t0 = std::clock();
  for (auto _ : state) {
    r = triangulatePoints(data().cameras, obs, opt);
    benchmark::DoNotOptimize(r);
  }
  const double per_run =
      static_cast<double>(std::clock() - t0) / CLOCKS_PER_SEC / static_cast<double>(state.iterations());
  state.SetItemsProcessed(state.iterations() * kPoints);
  state.counters["rms_error_mm"] = rmsError(r, !refine);
  std::string label =
      std::to_string(views) + " views, " + (refine ? "DLT + LM refinement + covariance" : "DLT only");
  if (views == 2) {
    char buf[64];
    std::snprintf(buf, sizeof buf, ", %.2fx OpenCV's time", per_run / opencvSecondsPerRun());
    label += buf;
  }
  state.SetLabel(label);
}
BENCHMARK(BM_Ours)->Args({2, 0})->Args({2, 1})->Args({4, 0})->Args({4, 1})->Unit(benchmark::kMillisecond);

void BM_OpenCvTriangulatePoints(benchmark::State& state) {
  cv::Mat r;
  for (auto _ : state) {
    r = opencvTriangulate();
    benchmark::DoNotOptimize(r);
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
  double ss = 0;
  for (int k = 0; k < kPoints; ++k) {
    const Eigen::Vector3d X(r.at<double>(0, k) / r.at<double>(3, k), r.at<double>(1, k) / r.at<double>(3, k),
                            r.at<double>(2, k) / r.at<double>(3, k));
    ss += (X - data().truth[static_cast<size_t>(k)]).squaredNorm();
  }
  state.counters["rms_error_mm"] = std::sqrt(ss / kPoints);
  state.SetLabel("2 views, undistortPoints + triangulatePoints (peer)");
}
BENCHMARK(BM_OpenCvTriangulatePoints)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
