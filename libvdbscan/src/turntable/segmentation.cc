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
  if (!(min_foreground >= 0 && min_foreground < max_foreground && max_foreground <= 1)) {
    fail("the plausible foreground range must satisfy 0 <= min < max <= 1, got " +
         std::to_string(min_foreground) + " .. " + std::to_string(max_foreground));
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
  nlohmann::json border = nlohmann::json::array();
  for (const auto& c : border_bgr) border.push_back({c[2], c[1], c[0]});
  return {{"foreground_fraction", foreground_fraction},
          {"thresholds", thresholds},
          {"border_rgb", border},
          {"key_estimated", key_estimated},
          {"implausible", implausible},
          {"seconds", seconds}};
}

std::array<int, 3> borderColor(const cv::Mat& image) {
  if (image.empty()) throw InputError("border colour: empty image");
  cv::Mat bgr;
  if (image.channels() == 1) {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  } else {
    bgr = image;
  }
  const int band = std::max(2, std::min(image.cols, image.rows) / 50);
  std::vector<cv::Vec3b> pixels;
  for (int y = 0; y < bgr.rows; ++y) {
    const cv::Vec3b* row = bgr.ptr<cv::Vec3b>(y);
    const bool edge_row = y < band || y >= bgr.rows - band;
    for (int x = 0; x < bgr.cols; ++x) {
      if (edge_row || x < band || x >= bgr.cols - band) pixels.push_back(row[x]);
    }
  }
  // The fullest 3x3x3 neighbourhood of 16^3 colour bins (so that sensor noise spreading the
  // backdrop over neighbouring bins does not split its vote), then the median of its pixels
  // per channel.
  auto level = [](const cv::Vec3b& p, int c) { return p[c] >> 4; };
  auto bin = [](int b, int g, int r) { return b << 8 | g << 4 | r; };
  std::vector<int> count(4096, 0);
  for (const auto& p : pixels) ++count[bin(level(p, 0), level(p, 1), level(p, 2))];
  int best = 0, best_sum = -1;
  for (int b = 0; b < 16; ++b)
    for (int g = 0; g < 16; ++g)
      for (int r = 0; r < 16; ++r) {
        if (count[bin(b, g, r)] == 0) continue;
        int sum = 0;
        for (int db = std::max(0, b - 1); db <= std::min(15, b + 1); ++db)
          for (int dg = std::max(0, g - 1); dg <= std::min(15, g + 1); ++dg)
            for (int dr = std::max(0, r - 1); dr <= std::min(15, r + 1); ++dr) sum += count[bin(db, dg, dr)];
        if (sum > best_sum) {
          best_sum = sum;
          best = bin(b, g, r);
        }
      }
  const int centre[3] = {best >> 8, (best >> 4) & 15, best & 15};
  std::array<std::vector<int>, 3> channel;
  for (const auto& p : pixels) {
    bool near = true;
    for (int c = 0; c < 3; ++c) near = near && std::abs(level(p, c) - centre[c]) <= 1;
    if (!near) continue;
    for (int c = 0; c < 3; ++c) channel[c].push_back(p[c]);
  }
  std::array<int, 3> out{};
  for (int c = 0; c < 3; ++c) {
    auto& v = channel[c];
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    out[c] = v[v.size() / 2];
  }
  return out;
}

std::vector<std::string> checkSegmentation(const SegmentSummary& summary, const SegmentOptions& options,
                                           const std::vector<std::string>& names) {
  std::vector<std::string> warnings;
  if (summary.implausible.empty()) return warnings;
  std::ostringstream views;
  views.precision(3);
  bool too_much = false;
  for (std::size_t k = 0; k < summary.implausible.size(); ++k) {
    const int i = summary.implausible[k];
    const double f = summary.foreground_fraction[i];
    too_much = too_much || f > options.max_foreground;
    views << (k ? ", " : "") << (i < static_cast<int>(names.size()) ? names[i] : std::to_string(i)) << " ("
          << 100.0 * f << " %)";
  }
  std::ostringstream msg;
  msg << "segment: implausible foreground in " << summary.implausible.size() << " of "
      << summary.foreground_fraction.size() << " images (outside " << 100.0 * options.min_foreground << "-"
      << 100.0 * options.max_foreground << " %): " << views.str();
  const int i0 = summary.implausible.front();
  if (i0 < static_cast<int>(summary.border_bgr.size())) {
    const auto& c = summary.border_bgr[i0];
    msg << "; the border of the first is mostly " << c[2] << "," << c[1] << "," << c[0] << " (R,G,B)";
    if (options.method == SegmentMethod::Threshold && too_much) {
      msg << ", a backdrop that is not dark: use --segment colorkey (the key is estimated from the border) "
             "or a higher --threshold";
    } else if (options.method == SegmentMethod::ColorKey) {
      msg << "; give the backdrop colour with --key R,G,B or change --key-distance";
    }
  }
  if (summary.implausible.size() * 2 > summary.foreground_fraction.size()) throw InputError(msg.str());
  warnings.push_back(msg.str());
  return warnings;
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

namespace {

cv::Mat segmentWithKey(const cv::Mat& image, const SegmentOptions& options, double* threshold_used,
                       std::array<int, 3>* border);

}  // namespace

cv::Mat segmentImage(const cv::Mat& image, const SegmentOptions& options, double* threshold_used) {
  return segmentWithKey(image, options, threshold_used, nullptr);
}

namespace {

/// segmentImage, also giving the image's border colour (the estimated key for colorkey).
cv::Mat segmentWithKey(const cv::Mat& image, const SegmentOptions& options, double* threshold_used,
                       std::array<int, 3>* border) {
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
      const std::array<int, 3> k = options.estimate_key ? borderColor(image) : options.key_bgr;
      const cv::Scalar key(k[0], k[1], k[2]);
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
  if (border) *border = borderColor(image);
  return mask;
}

}  // namespace

std::vector<cv::Mat> segmentImages(const std::vector<cv::Mat>& images, const SegmentOptions& options,
                                   SegmentSummary* summary, Progress* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  std::vector<cv::Mat> masks(images.size());
  std::vector<double> thresholds(images.size(), 0.0);
  std::vector<std::array<int, 3>> borders(images.size());
  ProgressStage stage(progress, "segmenting");
  parallelFor(
      0, static_cast<std::int64_t>(images.size()), options.parallelism, {progress},
      [&](std::int64_t i) { masks[i] = segmentWithKey(images[i], options, &thresholds[i], &borders[i]); });
  if (summary) {
    summary->foreground_fraction.clear();
    summary->implausible.clear();
    for (const auto& m : masks) {
      const double f = foregroundFraction(m);
      if (f < options.min_foreground || f > options.max_foreground)
        summary->implausible.push_back(static_cast<int>(summary->foreground_fraction.size()));
      summary->foreground_fraction.push_back(f);
    }
    summary->thresholds = thresholds;
    summary->border_bgr = borders;
    summary->key_estimated = options.method == SegmentMethod::ColorKey && options.estimate_key;
    summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return masks;
}

}  // namespace vdbscan
