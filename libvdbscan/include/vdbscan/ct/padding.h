// Padding of a CT volume: the value a scanner stores where it reconstructed nothing (outside
// its circular field of view, typically -1000 to -3024 HU, or -2000 in raw int16 files), found
// without being told. A padded volume read with no background keeps the padding as samples: a
// third peak far below air that takes the place of air in every global threshold (ISO-50 then
// meshes the field-of-view cylinder half-way between padding and air).
//
// Rule (docs/ct.md, "Padding"): the lowest sample value is padding when
// - it is one value exactly, held by at least `min_fraction` of the samples;
// - a gap of at least `min_gap` of the value range separates it from the next value;
// - the other samples are a CT's, not a label or mask volume's: they take at least
//   `min_other_bins` distinct bins of the histogram.
// Where the padding lies is reported, not required: the share of the padding samples outside
// the circle inscribed in each slice (the field of view of a scanner, centred on the slices'
// extent); near 1 for a real scanner's padding.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/ct/threshold.h"

namespace vdbscan {

struct PaddingOptions {
  double min_fraction = 0.05;  ///< share of the counted samples at the padding value; in (0, 1]
  double min_gap = 0.05;       ///< gap to the next value, share of (max - padding); in (0, 1]
  int min_other_bins = 64;     ///< distinct histogram bins the other samples occupy; >= 2
  Parallelism parallelism;     ///< the pass over the grid; any thread count, same report
  /// Throws InputError naming the bad field.
  void validate() const;
};

struct PaddingReport {
  bool found = false;
  double value = 0.0;         ///< the padding value (value units), when found
  std::uint64_t samples = 0;  ///< active samples at exactly that value
  double fraction = 0.0;      ///< of the histogram's samples
  double next_value = 0.0;    ///< lower edge of the next occupied histogram bin
  double outside_fov = 0.0;   ///< share of the padding samples outside the inscribed circle
  std::string message;        ///< why it is or is not padding, with the numbers
  /// One line: "padding -2000: 21.4 % of the samples, 99.9 % outside the field of view" or the
  /// reason none was found.
  std::string briefReport() const;
  /// {found, value, samples, fraction, next_value, outside_fov, message}.
  nlohmann::json toJson() const;
};

/// Applies the rule above to the active samples of `grid`, whose histogram `h` is
/// (computeHistogram of the same grid). Throws InputError for invalid options; Cancelled.
PaddingReport detectPadding(const openvdb::FloatGrid& grid, const Histogram& h,
                            const PaddingOptions& options = {}, Progress* progress = nullptr);

/// What the rule needs to know of the samples beyond their histogram, for a candidate padding
/// value `pad`: how many samples equal it exactly, how many of those lie outside the circle
/// inscribed in the slices (centred on the active samples' bounding box in x and y, radius half
/// its smaller extent in world units), and the lowest sample value above it.
struct PaddingCounts {
  std::uint64_t exact = 0;
  std::uint64_t outside = 0;
  double next = 0.0;
};

/// detectPadding() with the samples counted by `count` (called once, only when the histogram
/// admits padding at its lowest value): one rule for a grid in memory and for streamed slices
/// (ct/ct_stream.h). Throws InputError for invalid options.
PaddingReport detectPadding(const Histogram& h, const PaddingOptions& options,
                            const std::function<PaddingCounts(float pad)>& count);

/// The histogram of the samples that are not padding: the padding bins emptied, `total`
/// lowered and `min_value` raised to the next value. `h` unchanged when `padding.found` is
/// false.
Histogram histogramWithoutPadding(const Histogram& h, const PaddingReport& padding);

/// In place: every active sample <= `value` becomes inactive and the grid's background becomes
/// `value` (what readVolume does with VolumeReadOptions::background = value), so that the
/// padding costs no memory and reads as background. Returns the samples made inactive.
std::uint64_t sparsifyPadding(openvdb::FloatGrid& grid, double value, const Parallelism& parallelism = {});

}  // namespace vdbscan
