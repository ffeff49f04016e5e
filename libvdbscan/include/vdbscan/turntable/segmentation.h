// Silhouettes from photographs: foreground / background segmentation (docs/turntable.md).
//
// Every method produces a CV_8UC1 mask (255 = object, 0 = background), then applies the same
// clean-up: dilate by `dilate_px`, then erode by `erode_px`, with elliptical (disc) kernels of
// 2r + 1 pixels -- the Middlebury recipe's "dilate 10 px, erode 7 px" is the 21x21 / 15x15
// pair. Images are 8-bit BGR (OpenCV's order, as readImage() returns them) or grey.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"

namespace vdbscan {

enum class SegmentMethod {
  Threshold,   ///< max colour channel > threshold (dark backdrop), the Middlebury recipe
  Otsu,        ///< max colour channel against Otsu's threshold of its histogram
  Edges,       ///< Sobel gradient magnitude, closed, holes flood-filled (Azevedo et al.)
  Background,  ///< largest channel difference from a background plate > threshold
  ColorKey     ///< colour distance from a key colour (blue / green / black backdrop) > threshold
};

/// "threshold", "otsu", "edges", "background", "colorkey" (toString, parseEnum).
template <>
struct EnumNames<SegmentMethod> {
  static constexpr const char* what = "segmentation method";
  static constexpr std::pair<SegmentMethod, const char*> table[] = {{SegmentMethod::Threshold, "threshold"},
                                                                    {SegmentMethod::Otsu, "otsu"},
                                                                    {SegmentMethod::Edges, "edges"},
                                                                    {SegmentMethod::Background, "background"},
                                                                    {SegmentMethod::ColorKey, "colorkey"}};
};

struct SegmentOptions {
  SegmentMethod method = SegmentMethod::Threshold;
  /// Threshold: foreground where max(B, G, R) / 255 > threshold (0.19 = the Middlebury recipe,
  /// i.e. >= 49 of 255). In [0, 1).
  double threshold = 0.19;
  /// Clean-up radii in pixels (>= 0): dilate first (fills dark gaps inside the object), then
  /// erode (takes back most of the growth). 10 / 7 = the Middlebury recipe.
  int dilate_px = 10;
  int erode_px = 7;
  /// Edges: foreground edge where the Sobel gradient magnitude of the grey image, in grey
  /// levels per pixel (3x3 Sobel / 8), exceeds this. > 0.
  double edge_threshold = 12.0;
  /// Edges: radius (px) of the closing that joins the edge fragments before the flood fill.
  int edge_close_px = 3;
  /// Background: the plate (same size, BGR or grey like the images); foreground where the
  /// largest absolute channel difference / 255 exceeds `difference_threshold`.
  cv::Mat background;
  double difference_threshold = 0.1;
  /// Colour key: backdrop colour as B, G, R (0..255) and the Euclidean distance / 255 beyond
  /// which a pixel is foreground (e.g. {0, 0, 0} for a black backdrop). With `estimate_key`
  /// (the default) the key is estimated per image as the dominant colour of its border
  /// (borderColor) and `key_bgr` is not used; set it false to use `key_bgr` as given.
  std::array<int, 3> key_bgr = {255, 0, 0};
  bool estimate_key = true;
  /// A mask whose foreground fraction lies outside [min_foreground, max_foreground] is
  /// implausible (a backdrop taken for the object, or the other way round): checkSegmentation
  /// names such views, and fails when they are the majority.
  double min_foreground = 0.005;
  double max_foreground = 0.9;
  double key_distance = 0.35;
  /// Keep only the largest connected object region (drops specks). Off for the recipe.
  bool largest_component = false;
  /// Threads of segmentImages (over images).
  Parallelism parallelism;

  /// Throws InputError naming the bad field and its value ("segment: ...").
  void validate() const;
};

struct SegmentSummary {
  std::vector<double> foreground_fraction;  ///< per image, in [0, 1]
  std::vector<double> thresholds;           ///< per image: the threshold used (Otsu's, in [0, 1])
  /// Per image: the dominant colour of its border, B, G, R (what the backdrop looks like); for
  /// colorkey with an estimated key, the key used.
  std::vector<std::array<int, 3>> border_bgr;
  bool key_estimated = false;  ///< colorkey: the keys are the border colours
  /// Images whose foreground fraction is outside the plausible range (indices).
  std::vector<int> implausible;
  double seconds = 0;  ///< wall time

  /// "15 images, foreground 12.3-24.5 %, 0.4 s".
  std::string briefReport() const;
  /// foreground_fraction, thresholds, border_rgb (arrays, one entry per image),
  /// key_estimated, implausible, seconds.
  nlohmann::json toJson() const;
};

/// Segments one image. InputError when the options are invalid, the image is empty or not
/// 8-bit with 1 or 3 channels, or the background plate's size/type differs from the image's.
cv::Mat segmentImage(const cv::Mat& image, const SegmentOptions& options = {},
                     double* threshold_used = nullptr);

/// Segments every image (in parallel over images); one mask per image, in order. Errors as
/// segmentImage; Cancelled when `progress` asks.
std::vector<cv::Mat> segmentImages(const std::vector<cv::Mat>& images, const SegmentOptions& options = {},
                                   SegmentSummary* summary = nullptr, Progress* progress = nullptr);

/// The dominant colour (B, G, R) of an image's border: the pixels of a band a fiftieth of the
/// smaller side wide (at least 2 px) are binned by colour (16 levels per channel), and the
/// per-channel median of the pixels of the fullest 3x3x3 block of bins is returned. Robust to an object that
/// covers part of the border. Grey images give three equal channels. InputError on an empty image.
std::array<int, 3> borderColor(const cv::Mat& image);

/// The plausibility check of a segmentation: warnings naming the images whose foreground
/// fraction is outside [options.min_foreground, options.max_foreground], with the likely cause
/// (a backdrop that is not dark for `threshold`, a wrong key for `colorkey`). Throws InputError
/// (same text) when they are more than half of the images: the masks would carve nonsense.
/// `names` label the images (indices when empty).
std::vector<std::string> checkSegmentation(const SegmentSummary& summary, const SegmentOptions& options,
                                           const std::vector<std::string>& names = {});

/// Dilates by `dilate_px` then erodes by `erode_px` with elliptical kernels of 2r + 1 pixels.
cv::Mat dilateErode(const cv::Mat& mask, int dilate_px, int erode_px);

/// Fraction of non-zero pixels of a mask.
double foregroundFraction(const cv::Mat& mask);

}  // namespace vdbscan
