// Histogram of a CT density grid and the classic global thresholds: Otsu (1979),
// moment-preserving (Tsai 1985), volume-preserving (a reference volume in world units^3),
// ISO-50 (half-way between the background and material peaks), manual.
//
// Conventions
// - The histogram counts the active voxels and active tiles of the grid (tiles weighted by
//   their voxel count): the inactive background (air dropped by the reader, padding) is not
//   part of it. Bin b covers [lo + b * width, lo + (b + 1) * width); the last bin includes hi.
// - A threshold t classifies material as value >= t, the mesher's rule with inside above.
//   Histogram methods return a bin edge (or a point inside a bin, interpolated as if the
//   samples were spread uniformly over it), so with integer-valued data and the automatic
//   one-bin-per-integer histogram the Otsu threshold lies half-way between two integers and
//   no sample equals it.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"

namespace vdbscan {

struct HistogramOptions {
  /// Number of bins. 0 = automatic: when every value is an integer and the range spans at
  /// most 65536 integers, one bin per integer (edges at k - 0.5); else 1024 bins over
  /// [min, max].
  int bins = 0;
  /// Threads; the counts are identical for any thread count.
  Parallelism parallelism;

  /// Throws InputError when bins is negative or above 2^24.
  void validate() const;
};

struct Histogram {
  double lo = 0.0;     ///< lower edge of bin 0, value units
  double width = 1.0;  ///< bin width, value units
  std::vector<std::uint64_t> counts;
  std::uint64_t total = 0;    ///< active voxels counted
  double min_value = 0.0;     ///< smallest active value
  double max_value = 0.0;     ///< largest active value
  double voxel_volume = 1.0;  ///< world units^3 per voxel (from the grid's transform)

  double hi() const { return lo + width * double(counts.size()); }
  double edge(std::size_t b) const { return lo + width * double(b); }
  double center(std::size_t b) const { return lo + width * (double(b) + 0.5); }
  /// Bin holding `value` (clamped to the range).
  std::size_t bin(double value) const;
  /// Active voxels with value >= t, interpolated within t's bin.
  double countAtOrAbove(double t) const;
};

/// Histogram of the active values of `grid`. Throws InputError when the grid has no active
/// value or holds a non-finite one, Cancelled via `progress`.
Histogram computeHistogram(const openvdb::FloatGrid& grid, const HistogramOptions& options = {},
                           Progress* progress = nullptr);

/// Otsu: the bin edge maximising the between-class variance of the two classes it splits.
/// Throws InputError when the histogram has fewer than two occupied bins.
double otsuThreshold(const Histogram& h);

/// Tsai's moment-preserving threshold: the two-level image (values z0 < z1, fractions p0,
/// 1 - p0) with the histogram's first three moments; the threshold is the p0-quantile.
/// Throws InputError when the moments admit no two-level solution (a one-valued histogram).
double momentPreservingThreshold(const Histogram& h);

/// The threshold t whose above-threshold voxel volume, countAtOrAbove(t) * voxel_volume,
/// equals `reference_volume` (world units^3). Throws InputError when the reference volume is
/// not positive or exceeds the volume of all active voxels.
double volumePreservingThreshold(const Histogram& h, double reference_volume);

/// The two peaks ISO-50 uses: the highest bin of the histogram (smoothed by a Gaussian of
/// max(1, bins / 200) bins) on each side of the Otsu threshold.
struct HistogramPeaks {
  double background = 0.0;  ///< centre of the lower peak's bin, value units
  double material = 0.0;    ///< centre of the upper peak's bin
};
HistogramPeaks findPeaks(const Histogram& h);

/// ISO-50: (background peak + material peak) / 2.
double iso50Threshold(const Histogram& h);

enum class ThresholdMethod { Otsu, MomentPreserving, VolumePreserving, Iso50, Manual };

/// "otsu", "mpm", "vpm", "iso50", "manual".
template <>
struct EnumNames<ThresholdMethod> {
  static constexpr const char* what = "threshold method";
  static constexpr std::pair<ThresholdMethod, const char*> table[] = {
      {ThresholdMethod::Otsu, "otsu"},
      {ThresholdMethod::MomentPreserving, "mpm"},
      {ThresholdMethod::VolumePreserving, "vpm"},
      {ThresholdMethod::Iso50, "iso50"},
      {ThresholdMethod::Manual, "manual"}};
};

/// Every method's value on one histogram; vpm only when a reference volume is given.
struct ThresholdReport {
  double otsu = 0.0;
  double moment_preserving = 0.0;
  std::optional<double> volume_preserving;
  double iso50 = 0.0;
  HistogramPeaks peaks;
  /// The chosen method and its threshold.
  ThresholdMethod method = ThresholdMethod::Otsu;
  double threshold = 0.0;
  /// Voxels at or above the chosen threshold, and their volume in world units^3.
  double voxels_above = 0.0;
  double volume_above = 0.0;
};

/// Options of selectThreshold().
struct ThresholdOptions {
  ThresholdMethod method = ThresholdMethod::Otsu;
  /// Manual threshold, value units (method Manual).
  double manual = 0.0;
  /// Reference volume in world units^3 (needed by VolumePreserving; reported when set).
  std::optional<double> reference_volume;

  /// Sets `method` (and `manual`) as the command line's --threshold gives it: the name of a
  /// method other than manual ("otsu", "mpm", "vpm", "iso50"), or a number, which selects
  /// Manual with that value. Throws InputError naming the text otherwise.
  void setMethodOrValue(const std::string& text);

  /// Throws InputError: VolumePreserving without a positive reference volume, a non-finite
  /// manual value.
  void validate() const;
};

/// Computes every method on `h` and picks the one asked for.
ThresholdReport selectThreshold(const Histogram& h, const ThresholdOptions& options);

/// The report's part on the histogram and the thresholds, one object shared by every CT report
/// (in memory and streamed): `histogram` {bins, low, high, bin_width, samples, min, max,
/// background_peak, material_peak}, `thresholds` {otsu, mpm, iso50, vpm when set},
/// `threshold_method`, `threshold`, `voxels_above`, `voxel_volume_above`.
nlohmann::json toJson(const Histogram& h, const ThresholdReport& report);

/// The histogram as an SVG plot (text of a standalone .svg file, 800 x 400 px): counts on a
/// log scale (CT histograms are dominated by air), one vertical line per threshold method of
/// `report` (otsu, mpm, vpm when set, iso50; manual when used) and the one used drawn thicker,
/// the two peaks marked, value axis with ticks: core/svg.h's histogram chart, whose bars merge
/// (sum) bins down to one per pixel.
std::string histogramSvg(const Histogram& h, const ThresholdReport& report, const std::string& title = "");

}  // namespace vdbscan
