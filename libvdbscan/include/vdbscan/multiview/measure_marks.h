// The mark-measurement pipeline of `vdbscan triangulate`: marks detected in every view (a view
// may be a region of a shared image), matched across views by the epipolar constraint,
// triangulated from all views and from the chosen pair of views, side by side.
//
// Frames and units: as io/camera_io.h's View (pixels of the whole image) and triangulation.h
// (world frame and units of the cameras).
#pragma once

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/multiview/marks.h"
#include "vdbscan/multiview/triangulation.h"
#include "vdbscan/multiview/view_pairs.h"

namespace vdbscan {

struct MarkMeasurementOptions {
  MarkDetectionOptions detection;
  MatchOptions matching;
  TriangulationOptions triangulation;
  /// Tracks whose all-view reprojection RMS exceeds this (px) are dropped as wrong matches.
  double max_rms_px = 1.0;
  /// Threads of every stage (detection per view, triangulation); triangulation.parallelism is
  /// not used. The result does not depend on it.
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the bad field
};

struct MeasuredMark {
  std::vector<int> views;               ///< increasing
  std::vector<Eigen::Vector2d> pixels;  ///< the mark's centre in each of them
  TriangulatedPoint all_views;          ///< from every view that sees it
  TriangulatedPoint best_pair;          ///< from the chosen pair, when it sees the mark in both
  bool in_best_pair = false;
};

struct MarkMeasurement {
  std::vector<View> views;               ///< the views measured, as given
  std::vector<std::vector<Mark>> marks;  ///< per view, as detected
  MatchSummary matching;
  PointPairChoice pair_choice;  ///< the pair of views for the two-view result
  std::vector<MeasuredMark> points;
  int dropped_rms = 0;  ///< tracks dropped by max_rms_px
  /// Marks per view, the matching, the points triangulated, the pair chosen; a few lines.
  std::string briefReport() const;
  /// views ({name, image, region [x, y, width, height], marks}), matching (with dropped_rms),
  /// pair_choice, points ({views, pixels, all_views, best_pair}: TriangulatedPoint::toJson),
  /// point_count, mean_sigma (mean over the points of sqrt(trace covariance), world units).
  nlohmann::json toJson() const;
};

/// `images[v]` is the (grey or colour, 8-bit) image view v is in; views sharing an image may
/// pass the same cv::Mat. Detection runs per view in parallel; results do not depend on the
/// thread count. InputError when the counts differ or an image's size is not its camera's.
MarkMeasurement measureMarks(const std::vector<View>& views, const std::vector<cv::Mat>& images,
                             const MarkMeasurementOptions& options = {}, Progress* progress = nullptr);

/// The same on a data-set folder opened with shared images (io/dataset.h: `Dataset::views`,
/// one view may be a region of an image several views share): each image is read once, grey.
/// What `vdbscan triangulate DATASET` measures.
MarkMeasurement measureMarks(const Dataset& dataset, const MarkMeasurementOptions& options = {},
                             Progress* progress = nullptr);

}  // namespace vdbscan
