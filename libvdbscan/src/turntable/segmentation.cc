#include "vdbscan/turntable/segmentation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {

/// Largest of the colour channels (dark-backdrop brightness); the image itself when grey.
cv::Mat maxChannel(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  std::vector<cv::Mat> ch;
  cv::split(image, ch);
  cv::Mat m = cv::max(ch[0], ch[1]);
  return cv::max(m, ch[2]);
}

cv::Mat grey(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat g;
  cv::cvtColor(image, g, cv::COLOR_BGR2GRAY);
  return g;
}

cv::Mat disc(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

/// Everything the border cannot reach without crossing `walls` (non-zero) becomes 255.
cv::Mat fillEnclosed(const cv::Mat& walls) {
  cv::Mat padded;
  cv::copyMakeBorder(walls, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat reach = padded.clone();
  cv::floodFill(reach, cv::Point(0, 0), cv::Scalar(128), nullptr, cv::Scalar(0), cv::Scalar(0), 4);
  cv::Mat inside = reach != 128;
  return inside(cv::Rect(1, 1, walls.cols, walls.rows)).clone();
}

cv::Mat largestComponent(const cv::Mat& mask) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  if (n <= 2) return mask;
  int best = 1;
  for (int l = 2; l < n; ++l) {
    if (stats.at<int>(l, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = l;
  }
  return labels == best;
}

}  // namespace

void SegmentOptions::validate() const {
  auto fail = [](const std::string& m) { throw InputError("segment: " + m); };
  if (!(threshold >= 0 && threshold < 1))
    fail("threshold must be in [0, 1), got " + std::to_string(threshold));
  if (dilate_px < 0 || erode_px < 0 || dilate_px > 500 || erode_px > 500) {
    fail("dilate/erode radii must be in [0, 500] px, got " + std::to_string(dilate_px) + " / " +
         std::to_string(erode_px));
  }
  if (!(edge_threshold > 0)) fail("edge threshold must be > 0, got " + std::to_string(edge_threshold));
  if (edge_close_px < 0 || edge_close_px > 500) {
    fail("edge closing radius must be in [0, 500] px, got " + std::to_string(edge_close_px));
  }
  if (!(difference_threshold >= 0 && difference_threshold < 1)) {
    fail("difference threshold must be in [0, 1), got " + std::to_string(difference_threshold));
  }
  for (int c : key_bgr) {
    if (c < 0 || c > 255) fail("key colour channels must be in 0..255, got " + std::to_string(c));
  }
  if (!(key_distance > 0)) fail("key distance must be > 0, got " + std::to_string(key_distance));
  if (method == SegmentMethod::Background && background.empty())
    fail("the background method needs a background plate");
}

std::string SegmentSummary::briefReport() const {
  std::ostringstream s;
  s << foreground_fraction.size() << " images";
  if (!foreground_fraction.empty()) {
    const auto [lo, hi] = std::minmax_element(foreground_fraction.begin(), foreground_fraction.end());
    s << ", foreground " << 100.0 * *lo << "-" << 100.0 * *hi << " %";
  }
  s << ", " << seconds << " s";
  return s.str();
}

nlohmann::json SegmentSummary::toJson() const {
  return {{"foreground_fraction", foreground_fraction}, {"thresholds", thresholds}, {"seconds", seconds}};
}

cv::Mat dilateErode(const cv::Mat& mask, int dilate_px, int erode_px) {
  cv::Mat out = mask.clone();
  if (dilate_px > 0) cv::dilate(out, out, disc(dilate_px));
  if (erode_px > 0) cv::erode(out, out, disc(erode_px));
  return out;
}

double foregroundFraction(const cv::Mat& mask) {
  if (mask.empty()) return 0.0;
  return static_cast<double>(cv::countNonZero(mask)) / (static_cast<double>(mask.rows) * mask.cols);
}

cv::Mat segmentImage(const cv::Mat& image, const SegmentOptions& options, double* threshold_used) {
  options.validate();
  if (image.empty()) throw InputError("segment: empty image");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    throw InputError("segment: the image must be 8-bit grey or BGR, got " + std::to_string(image.channels()) +
                     " channel(s) of depth code " + std::to_string(image.depth()));
  }
  cv::Mat raw;
  double used = 0;
  switch (options.method) {
    case SegmentMethod::Threshold: {
      // > threshold on the 0..1 scale: 0.19 * 255 = 48.45, so 49 and up.
      const double t = std::floor(options.threshold * 255.0);
      raw = maxChannel(image) > t;
      used = options.threshold;
      break;
    }
    case SegmentMethod::Otsu: {
      const double t = cv::threshold(maxChannel(image), raw, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
      used = t / 255.0;
      break;
    }
    case SegmentMethod::Edges: {
      cv::Mat g = grey(image), gx, gy, mag;
      cv::Sobel(g, gx, CV_32F, 1, 0, 3);
      cv::Sobel(g, gy, CV_32F, 0, 1, 3);
      cv::magnitude(gx, gy, mag);
      cv::Mat edges = mag > options.edge_threshold * 8.0;  // 3x3 Sobel weighs a unit step by 8
      if (options.edge_close_px > 0)
        cv::morphologyEx(edges, edges, cv::MORPH_CLOSE, disc(options.edge_close_px));
      raw = fillEnclosed(edges);
      // A 3x3 Sobel responds one pixel on both sides of a step: take back the outer pixel.
      cv::erode(raw, raw, disc(1));
      used = options.edge_threshold / 255.0;
      break;
    }
    case SegmentMethod::Background: {
      const cv::Mat& bg = options.background;
      if (bg.size() != image.size() || bg.type() != image.type()) {
        throw InputError("segment: the background plate is " + std::to_string(bg.cols) + "x" +
                         std::to_string(bg.rows) + " of type " + std::to_string(bg.type()) + ", the image " +
                         std::to_string(image.cols) + "x" + std::to_string(image.rows) + " of type " +
                         std::to_string(image.type()));
      }
      cv::Mat diff;
      cv::absdiff(image, bg, diff);
      raw = maxChannel(diff) > std::floor(options.difference_threshold * 255.0);
      used = options.difference_threshold;
      break;
    }
    case SegmentMethod::ColorKey: {
      cv::Mat f;
      image.convertTo(f, CV_32F);
      if (f.channels() == 1) cv::cvtColor(f, f, cv::COLOR_GRAY2BGR);
      const cv::Scalar key(options.key_bgr[0], options.key_bgr[1], options.key_bgr[2]);
      cv::Mat d = f - key;
      d = d.mul(d);
      std::vector<cv::Mat> ch;
      cv::split(d, ch);
      cv::Mat dist2 = ch[0] + ch[1] + ch[2];
      const double t = options.key_distance * 255.0;
      raw = dist2 > t * t;
      used = options.key_distance;
      break;
    }
  }
  cv::Mat mask = dilateErode(raw, options.dilate_px, options.erode_px);
  if (options.largest_component) mask = largestComponent(mask);
  if (threshold_used) *threshold_used = used;
  return mask;
}

std::vector<cv::Mat> segmentImages(const std::vector<cv::Mat>& images, const SegmentOptions& options,
                                   SegmentSummary* summary, Progress* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  std::vector<cv::Mat> masks(images.size());
  std::vector<double> thresholds(images.size(), 0.0);
  ProgressStage stage(progress, "segmenting");
  parallelFor(0, static_cast<std::int64_t>(images.size()), options.parallelism, {progress},
              [&](std::int64_t i) { masks[i] = segmentImage(images[i], options, &thresholds[i]); });
  if (summary) {
    summary->foreground_fraction.clear();
    for (const auto& m : masks) summary->foreground_fraction.push_back(foregroundFraction(m));
    summary->thresholds = thresholds;
    summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return masks;
}

}  // namespace vdbscan
