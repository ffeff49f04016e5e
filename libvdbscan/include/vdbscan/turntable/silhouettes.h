// The first step of every turntable command: the views of a data set to carve with, their
// cameras, and their silhouette masks (read from masks/ or segmented from the photographs).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/turntable/segmentation.h"

namespace vdbscan {

struct SilhouetteInputOptions {
  /// Use only the data set's listed good-silhouette views (Middlebury), else all views.
  bool good_views_only = true;
  /// Used when the data set has no masks.
  SegmentOptions segmentation;
  /// Also keep the photographs in memory (colouring needs them); they are read anyway when
  /// there are no masks.
  bool keep_images = false;
  /// Threads (of the segmentation; `segmentation.parallelism` is not used).
  Parallelism parallelism;

  /// Throws InputError naming the bad field (the segmentation's).
  void validate() const { segmentation.validate(); }
};

struct SilhouetteInputs {
  std::vector<int> views;                   ///< indices into the data set, in order
  CameraSet cameras;                        ///< one per view
  std::vector<cv::Mat> masks;               ///< CV_8UC1, non-zero = object, one per view
  std::vector<cv::Mat> images;              ///< BGR photographs, one per view, when kept or segmented
  std::string masks_source;                 ///< "files", or the segmentation method's name (toString)
  std::vector<double> foreground_fraction;  ///< per view
  /// When segmented: the segmentation's figures (border colours, estimated keys...).
  SegmentSummary segmentation;
  /// Views with an implausible foreground fraction (checkSegmentation), named.
  std::vector<std::string> warnings;
};

/// Reads (or segments) the masks of the chosen views. InputError when no view is left, the
/// files are unusable (see readMask, segmentImages) or a segmentation is implausible in most
/// views (checkSegmentation; masks read from files are only warned about); Cancelled via
/// `progress`.
SilhouetteInputs loadSilhouettes(const Dataset& dataset, const SilhouetteInputOptions& options = {},
                                 Progress* progress = nullptr);

}  // namespace vdbscan
