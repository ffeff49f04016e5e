// The histogram chart: bars merged down to the plot width, escaped text, the log and linear
// count axes, threshold lines and marks.
#include <gtest/gtest.h>

#include <string>

#include "vdbscan/core/svg.h"

namespace vdbscan {
namespace {

std::size_t countOf(const std::string& text, const std::string& needle) {
  std::size_t n = 0;
  for (auto p = text.find(needle); p != std::string::npos; p = text.find(needle, p + 1)) ++n;
  return n;
}

TEST(Svg, HistogramChartColouredBarsAreMergedToThePlotWidth) {
  HistogramChart c;
  c.lo = -1.0;
  c.bin_width = 0.5;
  c.counts = {1, 2, 3, 4};
  c.bar_colors = {"#ff0000", "#00ff00", "#0000ff", "#000000"};
  c.width = 300;
  c.height = 200;
  c.x_label = "deviation (<mm>)";
  const std::string svg = histogramChartSvg(c);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_EQ(countOf(svg, "<rect x="), 4u);  // one bar per bin, each with its tooltip
  EXPECT_NE(svg.find("-1 .. -0.5: 1"), std::string::npos);
  EXPECT_NE(svg.find("deviation (&lt;mm&gt;)"), std::string::npos);
  EXPECT_EQ(svg.find("<mm>"), std::string::npos);
  EXPECT_NE(svg.find(">4<"), std::string::npos);  // linear axis: the highest count
  // 1000 bins on a 220-pixel plot: groups of 5, 200 bars, counts summed.
  c.counts.assign(1000, 1.0);
  c.bar_colors.assign(1000, "#123456");
  const std::string merged = histogramChartSvg(c);
  EXPECT_EQ(countOf(merged, "<rect x="), 200u);
  EXPECT_NE(merged.find(": 5</title>"), std::string::npos);
}

TEST(Svg, HistogramChartLogCountsLinesAndMarks) {
  HistogramChart c;
  c.lo = 0.0;
  c.bin_width = 1.0;
  c.counts = {12000, 30, 0, 5, 700};
  c.log_counts = true;
  c.title = "scan & \"head\"";
  c.lines = {{2.5, "otsu 2.5 (used)", "#d62728", 2.5}, {1.5, "", "green", 1.0}};
  c.marks = {0.5, 4.5};
  const std::string svg = histogramChartSvg(c);
  EXPECT_NE(svg.find("scan &amp; &quot;head&quot;"), std::string::npos);
  EXPECT_EQ(countOf(svg, "<path "), 1u);  // one outline, no per-bar rectangles
  EXPECT_EQ(countOf(svg, "<rect x="), 0u);
  for (const char* tick : {">1e0<", ">1e1<", ">1e2<", ">1e3<", ">1e4<"})
    EXPECT_NE(svg.find(tick), std::string::npos);
  EXPECT_EQ(svg.find(">1e5<"), std::string::npos);
  EXPECT_NE(svg.find("otsu 2.5 (used)"), std::string::npos);
  EXPECT_NE(svg.find("stroke-width=\"2.5\""), std::string::npos);
  EXPECT_EQ(countOf(svg, "<circle"), 2u);
  EXPECT_EQ(xmlEscape("a<b & 'c' \"d\">"), "a&lt;b &amp; &#39;c&#39; &quot;d&quot;&gt;");
  // An empty histogram still gives a valid document.
  EXPECT_NE(histogramChartSvg(HistogramChart{}).find("</svg>"), std::string::npos);
}

}  // namespace
}  // namespace vdbscan
