#include "vdbscan/ct/threshold.h"

#include <openvdb/tree/LeafManager.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/core/svg.h"

namespace vdbscan {

void HistogramOptions::validate() const {
  if (bins < 0 || bins > (1 << 24)) {
    throw InputError("histogram bins must be in 0..16777216 (0 = automatic), got " + std::to_string(bins));
  }
}

std::size_t Histogram::bin(double value) const {
  if (counts.empty()) return 0;
  const double b = std::floor((value - lo) / width);
  if (!(b > 0)) return 0;
  return std::min(counts.size() - 1, std::size_t(b));
}

double Histogram::countAtOrAbove(double t) const {
  if (counts.empty() || t >= hi()) return 0.0;
  if (t <= lo) return double(total);
  const std::size_t b = bin(t);
  double n = 0.0;
  for (std::size_t i = b + 1; i < counts.size(); ++i) n += double(counts[i]);
  const double frac = std::clamp((edge(b + 1) - t) / width, 0.0, 1.0);
  return n + frac * double(counts[b]);
}

namespace {

using Tree = openvdb::FloatTree;
using LeafRange = openvdb::tree::LeafManager<const Tree>::LeafRange;

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  bool integers = true;
  bool finite = true;
  void add(float v) {
    if (!std::isfinite(v)) {
      finite = false;
      return;
    }
    lo = std::min(lo, double(v));
    hi = std::max(hi, double(v));
    if (integers && v != std::floor(v)) integers = false;
  }
  void join(const Range& o) {
    lo = std::min(lo, o.lo);
    hi = std::max(hi, o.hi);
    integers = integers && o.integers;
    finite = finite && o.finite;
  }
};

/// Visits the active tiles above the leaf level (value, voxel count).
template <typename F>
void forEachActiveTile(const Tree& tree, F&& f) {
  auto it = tree.cbeginValueOn();
  it.setMaxDepth(Tree::ValueOnCIter::LEAF_DEPTH - 1);
  for (; it; ++it) {
    if (it.getDepth() < int(Tree::ValueOnCIter::LEAF_DEPTH)) f(*it, it.getVoxelCount());
  }
}

}  // namespace

Histogram computeHistogram(const openvdb::FloatGrid& grid, const HistogramOptions& options,
                           Progress* progress) {
  options.validate();
  ProgressStage stage(progress, "histogram");
  const Tree& tree = grid.tree();
  openvdb::tree::LeafManager<const Tree> leaves(tree);

  Range range = runWithThreads(options.parallelism, [&] {
    return tbb::parallel_reduce(
        leaves.leafRange(), Range(),
        [&](const LeafRange& r, Range acc) {
          for (auto leaf = r.begin(); leaf; ++leaf) {
            for (auto v = leaf->cbeginValueOn(); v; ++v) acc.add(*v);
          }
          return acc;
        },
        [](Range a, const Range& b) {
          a.join(b);
          return a;
        });
  });
  forEachActiveTile(tree, [&](float v, openvdb::Index64) { range.add(v); });
  if (!range.finite) throw InputError("histogram: the grid holds a non-finite active value");
  if (!(range.lo <= range.hi)) throw InputError("histogram: the grid has no active voxel");
  stage.update(0.5);

  Histogram h;
  h.min_value = range.lo;
  h.max_value = range.hi;
  const openvdb::Vec3d vs = grid.voxelSize();
  h.voxel_volume = vs[0] * vs[1] * vs[2];
  std::size_t bins = std::size_t(options.bins);
  if (bins == 0 && range.integers && range.hi - range.lo < 65536.0) {
    bins = std::size_t(range.hi - range.lo) + 1;
    h.lo = range.lo - 0.5;
    h.width = 1.0;
  } else {
    if (bins == 0) bins = 1024;
    h.lo = range.lo;
    h.width = range.hi > range.lo ? (range.hi - range.lo) / double(bins) : 1.0;
  }
  h.counts.assign(bins, 0);

  using Counts = std::vector<std::uint64_t>;
  // The functional reduce copies the count vector once per range: ranges of 64 leaves keep
  // that small next to the counting.
  Counts counts = runWithThreads(options.parallelism, [&] {
    return tbb::parallel_reduce(
        leaves.leafRange(64), Counts(bins, 0),
        [&](const LeafRange& r, Counts acc) {
          for (auto leaf = r.begin(); leaf; ++leaf) {
            for (auto v = leaf->cbeginValueOn(); v; ++v) ++acc[h.bin(*v)];
          }
          return acc;
        },
        [](Counts a, const Counts& b) {
          for (std::size_t i = 0; i < a.size(); ++i) a[i] += b[i];
          return a;
        });
  });
  forEachActiveTile(tree, [&](float v, openvdb::Index64 n) { counts[h.bin(v)] += n; });
  h.counts = std::move(counts);
  for (auto c : h.counts) h.total += c;
  stage.update(1.0);
  return h;
}

double otsuThreshold(const Histogram& h) {
  const std::size_t n = h.counts.size();
  std::size_t occupied = 0;
  for (auto c : h.counts) occupied += c > 0;
  if (occupied < 2) throw InputError("Otsu threshold: the histogram has fewer than two occupied bins");
  double sum_all = 0.0;
  for (std::size_t b = 0; b < n; ++b) sum_all += double(h.counts[b]) * h.center(b);
  const double total = double(h.total);
  double w0 = 0.0, s0 = 0.0, best = -1.0;
  std::size_t first = 0, last = 0;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    w0 += double(h.counts[k]);
    s0 += double(h.counts[k]) * h.center(k);
    const double w1 = total - w0;
    if (w0 <= 0.0 || w1 <= 0.0) continue;
    const double m0 = s0 / w0, m1 = (sum_all - s0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best * (1.0 + 1e-12)) {
      best = between;
      first = last = k;
    } else if (between >= best * (1.0 - 1e-12)) {
      last = k;  // a plateau across empty bins: take its middle
    }
  }
  return 0.5 * (h.edge(first + 1) + h.edge(last + 1));
}

namespace {
/// The value below which a fraction `p` of the samples lies (uniform within bins).
double quantile(const Histogram& h, double p) {
  const double target = p * double(h.total);
  double below = 0.0;
  for (std::size_t b = 0; b < h.counts.size(); ++b) {
    const double c = double(h.counts[b]);
    if (below + c >= target && c > 0) return h.edge(b) + h.width * (target - below) / c;
    below += c;
  }
  return h.hi();
}
}  // namespace

double momentPreservingThreshold(const Histogram& h) {
  if (h.total == 0) throw InputError("moment-preserving threshold: empty histogram");
  // Moments about the mean, scaled, keep the cubic's coefficients well conditioned.
  double mean = 0.0;
  for (std::size_t b = 0; b < h.counts.size(); ++b) mean += double(h.counts[b]) * h.center(b);
  mean /= double(h.total);
  const double scale = std::max(h.max_value - h.min_value, 1e-30);
  double m1 = 0.0, m2 = 0.0, m3 = 0.0;
  for (std::size_t b = 0; b < h.counts.size(); ++b) {
    const double p = double(h.counts[b]) / double(h.total);
    const double x = (h.center(b) - mean) / scale;
    m1 += p * x;
    m2 += p * x * x;
    m3 += p * x * x * x;
  }
  // Tsai 1985: z0, z1 are the roots of z^2 + c1 z + c0 = 0 with
  // c0 = (m1 m3 - m2^2) / cd, c1 = (m1 m2 - m3) / cd, cd = m2 - m1^2 (m0 = 1).
  const double cd = m2 - m1 * m1;
  if (!(cd > 1e-18)) throw InputError("moment-preserving threshold: the histogram has a single value");
  const double c0 = (m1 * m3 - m2 * m2) / cd;
  const double c1 = (m1 * m2 - m3) / cd;
  const double disc = c1 * c1 - 4.0 * c0;
  if (!(disc > 0)) throw InputError("moment-preserving threshold: no two-level solution");
  const double z0 = 0.5 * (-c1 - std::sqrt(disc));
  const double z1 = 0.5 * (-c1 + std::sqrt(disc));
  const double p0 = (z1 - m1) / (z1 - z0);
  return quantile(h, std::clamp(p0, 0.0, 1.0));
}

double volumePreservingThreshold(const Histogram& h, double reference_volume) {
  if (!(reference_volume > 0) || !std::isfinite(reference_volume)) {
    throw InputError("volume-preserving threshold: the reference volume must be positive");
  }
  const double target = reference_volume / h.voxel_volume;
  if (target > double(h.total)) {
    std::ostringstream os;
    os << "volume-preserving threshold: reference volume " << reference_volume
       << " exceeds the volume of all active voxels (" << double(h.total) * h.voxel_volume << ")";
    throw InputError(os.str());
  }
  double above = 0.0;
  for (std::size_t b = h.counts.size(); b-- > 0;) {
    const double c = double(h.counts[b]);
    if (above + c >= target && c > 0) return h.edge(b + 1) - h.width * (target - above) / c;
    above += c;
  }
  return h.lo;
}

HistogramPeaks findPeaks(const Histogram& h) {
  const double t = otsuThreshold(h);
  const std::size_t n = h.counts.size();
  const double sigma = std::max(1.0, double(n) / 200.0);
  const int radius = int(std::ceil(3.0 * sigma));
  std::vector<double> kernel(2 * radius + 1);
  for (int d = -radius; d <= radius; ++d) kernel[d + radius] = std::exp(-0.5 * d * d / (sigma * sigma));
  std::vector<double> smooth(n, 0.0);
  for (std::size_t b = 0; b < n; ++b) {
    double s = 0.0, w = 0.0;
    for (int d = -radius; d <= radius; ++d) {
      const long i = long(b) + d;
      if (i < 0 || i >= long(n)) continue;
      s += kernel[d + radius] * double(h.counts[std::size_t(i)]);
      w += kernel[d + radius];
    }
    smooth[b] = s / w;
  }
  HistogramPeaks peaks;
  double best_lo = -1.0, best_hi = -1.0;
  for (std::size_t b = 0; b < n; ++b) {
    if (h.center(b) < t) {
      if (smooth[b] > best_lo) {
        best_lo = smooth[b];
        peaks.background = h.center(b);
      }
    } else if (smooth[b] > best_hi) {
      best_hi = smooth[b];
      peaks.material = h.center(b);
    }
  }
  return peaks;
}

double iso50Threshold(const Histogram& h) {
  const HistogramPeaks p = findPeaks(h);
  return 0.5 * (p.background + p.material);
}

void ThresholdOptions::setMethodOrValue(const std::string& text) {
  for (const auto& [m, name] : EnumNames<ThresholdMethod>::table) {
    if (m != ThresholdMethod::Manual && text == name) {
      method = m;
      return;
    }
  }
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0') {
    throw InputError("threshold '" + text + "': use otsu, mpm, vpm, iso50 or a number");
  }
  method = ThresholdMethod::Manual;
  manual = v;
}

void ThresholdOptions::validate() const {
  if (method == ThresholdMethod::VolumePreserving && !reference_volume) {
    throw InputError("the volume-preserving threshold needs a reference volume");
  }
  if (reference_volume && !(*reference_volume > 0 && std::isfinite(*reference_volume))) {
    throw InputError("the reference volume must be positive and finite");
  }
  if (method == ThresholdMethod::Manual && !std::isfinite(manual)) {
    throw InputError("the manual threshold must be finite");
  }
}

ThresholdReport selectThreshold(const Histogram& h, const ThresholdOptions& options) {
  options.validate();
  ThresholdReport r;
  r.otsu = otsuThreshold(h);
  r.moment_preserving = momentPreservingThreshold(h);
  r.peaks = findPeaks(h);
  r.iso50 = 0.5 * (r.peaks.background + r.peaks.material);
  if (options.reference_volume) r.volume_preserving = volumePreservingThreshold(h, *options.reference_volume);
  r.method = options.method;
  switch (options.method) {
    case ThresholdMethod::Otsu:
      r.threshold = r.otsu;
      break;
    case ThresholdMethod::MomentPreserving:
      r.threshold = r.moment_preserving;
      break;
    case ThresholdMethod::VolumePreserving:
      r.threshold = *r.volume_preserving;
      break;
    case ThresholdMethod::Iso50:
      r.threshold = r.iso50;
      break;
    case ThresholdMethod::Manual:
      r.threshold = options.manual;
      break;
  }
  r.voxels_above = h.countAtOrAbove(r.threshold);
  r.volume_above = r.voxels_above * h.voxel_volume;
  return r;
}

std::string histogramSvg(const Histogram& h, const ThresholdReport& report, const std::string& title) {
  HistogramChart chart;
  chart.lo = h.lo;
  chart.bin_width = h.width;
  chart.counts.assign(h.counts.begin(), h.counts.end());
  chart.log_counts = true;
  chart.title = title;
  std::ostringstream x_label;
  x_label << "value (" << h.total << " samples, " << h.counts.size() << " bins of " << h.width << ")";
  chart.x_label = x_label.str();
  chart.y_label = "count (log)";
  chart.marks = {report.peaks.background, report.peaks.material};
  struct Method {
    ThresholdMethod method;
    double value;
    const char* colour;
  };
  std::vector<Method> methods = {{ThresholdMethod::Otsu, report.otsu, "#d62728"},
                                 {ThresholdMethod::MomentPreserving, report.moment_preserving, "#2ca02c"},
                                 {ThresholdMethod::Iso50, report.iso50, "#9467bd"}};
  if (report.volume_preserving) {
    methods.push_back({ThresholdMethod::VolumePreserving, *report.volume_preserving, "#ff7f0e"});
  }
  if (report.method == ThresholdMethod::Manual)
    methods.push_back({ThresholdMethod::Manual, report.threshold, "black"});
  for (const Method& m : methods) {
    const bool used = m.method == report.method;
    std::ostringstream label;
    label << toString(m.method) << " " << m.value << (used ? " (used)" : "");
    chart.lines.push_back({m.value, label.str(), m.colour, used ? 2.5 : 1.0});
  }
  return histogramChartSvg(chart);
}

nlohmann::json toJson(const Histogram& h, const ThresholdReport& tr) {
  nlohmann::json j;
  j["histogram"] = {{"bins", h.counts.size()},
                    {"low", h.lo},
                    {"high", h.hi()},
                    {"bin_width", h.width},
                    {"samples", h.total},
                    {"min", h.min_value},
                    {"max", h.max_value},
                    {"background_peak", tr.peaks.background},
                    {"material_peak", tr.peaks.material}};
  j["thresholds"] = {{"otsu", tr.otsu}, {"mpm", tr.moment_preserving}, {"iso50", tr.iso50}};
  if (tr.volume_preserving) j["thresholds"]["vpm"] = *tr.volume_preserving;
  j["threshold_method"] = toString(tr.method);
  j["threshold"] = tr.threshold;
  j["voxels_above"] = tr.voxels_above;
  j["voxel_volume_above"] = tr.volume_above;
  return j;
}

}  // namespace vdbscan
