// SVG charts for reports and plots: the one histogram chart that the CT threshold plot
// (ct/threshold.h, histogramSvg) and the inspection report's deviation histogram
// (inspect/inspection.h) draw with.
#pragma once

#include <string>
#include <vector>

namespace vdbscan {

/// A vertical line across the plot at a value of the value axis (a threshold, a limit).
struct ChartLine {
  double x = 0.0;               ///< value units
  std::string label;            ///< drawn beside the top of the line ("" = none)
  std::string color = "black";  ///< any SVG colour
  double width = 1.0;           ///< stroke width, pixels
};

/// A histogram: bars over the value axis, counts up.
struct HistogramChart {
  /// Bin b covers [lo + b * bin_width, lo + (b + 1) * bin_width), value units; bin_width > 0.
  double lo = 0.0;
  double bin_width = 1.0;
  std::vector<double> counts;  ///< one per bin, >= 0
  /// One fill colour per bin: each bar is then its own rectangle with a tooltip (its range and
  /// count). Empty: the bars are one filled outline in `fill`.
  std::vector<std::string> bar_colors;
  std::string fill = "#9ab";
  /// Counts on a log scale, log10(count + 1) (CT histograms are dominated by air).
  bool log_counts = false;
  int width = 800;      ///< pixels
  int height = 400;     ///< pixels
  std::string title;    ///< above the plot ("" = none)
  std::string x_label;  ///< under the value axis
  std::string y_label;  ///< along the count axis
  std::vector<ChartLine> lines;
  /// Values marked by a dot on the value axis (e.g. histogram peaks).
  std::vector<double> marks;
};

/// `text` with & < > " ' replaced by their entities: safe as XML / HTML text and attribute
/// values.
std::string xmlEscape(const std::string& text);

/// The chart as the text of an SVG document (standalone file or inline in HTML; text is
/// escaped). Consecutive bins are summed so that there are at most as many bars as the plot is
/// wide in pixels. Value-axis ticks every 1, 2 or 5 times a power of ten (about 8); count-axis
/// ticks at powers of ten (log) or at 0 and the highest count (linear).
std::string histogramChartSvg(const HistogramChart& chart);

/// One polyline of a line chart.
struct ChartSeries {
  std::string label;  ///< in the legend
  std::vector<double> x, y;
  std::string color = "black";
};

/// A line chart (e.g. coverage against views): axes from 0 (or the data's minimum) to the
/// data's maximum, a legend of the series' labels.
struct LineChart {
  std::vector<ChartSeries> series;
  int width = 800, height = 400;  ///< pixels
  std::string title, x_label, y_label;
};

/// The chart as the text of an SVG document (text escaped).
std::string lineChartSvg(const LineChart& chart);

}  // namespace vdbscan
