// The closed acquisition loop (docs/range-scans.md, "The acquisition loop"): scan, fuse, plan
// the next view, scan from it, fuse it in (addScans), until the occlusion area falls under a
// threshold or the view budget is spent. The sensor is a callback (the command line and the
// tests pass the range simulator; product code never links it), so the same loop drives a
// real scanner. The baselines run through the same loop: random admissible views on the
// placement sphere, and a uniform turntable ring.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/plan/plan.h"

namespace vdbscan {

/// How the loop picks each next view.
enum class ViewPolicy : std::uint8_t {
  Planned,  ///< the best view of planViews
  Random,   ///< a random admissible position on the plan's sphere (the baseline)
  Ring      ///< view k of a uniform ring of `views` azimuths at `ring_elevation_deg`
};

template <>
struct EnumNames<ViewPolicy> {
  static constexpr const char* what = "view policy";
  static constexpr std::pair<ViewPolicy, const char*> table[] = {
      {ViewPolicy::Planned, "planned"}, {ViewPolicy::Random, "random"}, {ViewPolicy::Ring, "ring"}};
};

/// Renders one range image from `camera` (pose and intrinsics chosen by the loop).
using RangeSensorFn = std::function<DepthImage(const Camera& camera)>;

struct AcquireOptions {
  int views = 8;                   ///< budget, the first view included; >= 1
  double stop_occlusion_area = 0;  ///< stop when the occlusion area is at most this (units^2)
  ViewPolicy policy = ViewPolicy::Planned;
  std::uint32_t seed = 1;          ///< Random: the positions' generator
  double ring_elevation_deg = 30;  ///< the first view and the Ring baseline, degrees
  int width = 320, height = 240;   ///< sensor image, pixels
  double focal_px = 300;           ///< sensor focal length, pixels
  /// Fusion of every scan; its working box must be given (box_min < box_max: the loop cannot
  /// grow it). Its parallelism is replaced by `parallelism`.
  FusionOptions fusion;
  /// Planning (and the sphere of the Random baseline: its radius and elevation limits). The
  /// loop plans with Unknown space transparent (only Occupied voxels block): on `city` and
  /// `bowl` its predicted gains are within 10 % of the measured ones (-9 % to +4 %), where the
  /// conservative Blocks rule predicts 8 to 13 % too little (docs/range-scans.md).
  PlanOptions plan = [] {
    PlanOptions p;
    p.unknown = UnknownSpace::Transparent;
    return p;
  }();
  /// Ground truth for the imaged fraction (optional): points on the true surface. A point is
  /// imaged when some scan reads it within `truth_tolerance` voxels.
  std::vector<Eigen::Vector3d> truth_points;
  double truth_tolerance = 1.0;
  Parallelism parallelism;
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// One view of the loop.
struct AcquireStep {
  int view = 0;  ///< 0-based
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  /// Occlusion-patch area of the workspace before this view that the plan predicts it sees
  /// (lookup), and that the scan measured: patches within the view's imaging constraints whose
  /// reading at the patch's pixel is not in front of the patch. -1 for the first view.
  double predicted_gain = -1, measured_gain = -1;
  double imaged_area = 0, occlusion_area = 0;  ///< of the fused surface after it
  double imaged_fraction = -1;                 ///< of truth_points after it (-1: none given)
  double seconds = 0;
};

struct AcquireSummary {
  std::vector<AcquireStep> steps;
  std::string policy;
  std::string stopped;  ///< "occlusion-threshold" or "view-budget" or "no-view-gains"
  double seconds = 0;
  std::string briefReport() const;
  nlohmann::json toJson() const;
  /// coverage.csv: view, imaged fraction, occlusion area, predicted and measured gain.
  std::string coverageCsv() const;
};

struct AcquireResult {
  FusionResult workspace;
  std::vector<DepthImage> scans;
};

/// The fraction of `points` that some scan reads within `tolerance` world units of the point's
/// camera z, at the pixel the point projects to.
double imagedFraction(const std::vector<Eigen::Vector3d>& points, const std::vector<DepthImage>& scans,
                      double tolerance);

/// Runs the loop (see the file comment) from the first view (azimuth 0 at ring_elevation_deg on
/// the plan's sphere). InputError for invalid options; Cancelled when `progress` asks.
AcquireResult acquire(const RangeSensorFn& sensor, const AcquireOptions& options = {},
                      AcquireSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
