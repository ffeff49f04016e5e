#include "vdbscan/core/svg.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace vdbscan {

std::string xmlEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

namespace {

/// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `n` ticks over `range`.
double niceStep(double range, int n) {
  const double raw = range / n;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

std::string number(double v, int digits = 4) {
  std::ostringstream s;
  s.precision(digits);
  s << v;
  return s.str();
}

}  // namespace

std::string histogramChartSvg(const HistogramChart& chart) {
  const double W = std::max(chart.width, 100), H = std::max(chart.height, 80);
  const double left = 60, right = 20, top = chart.title.empty() ? 12 : 30, bottom = 50;
  const double pw = W - left - right, ph = H - top - bottom;
  const std::size_t nb = chart.counts.size();
  const double width = chart.bin_width > 0 ? chart.bin_width : 1.0;
  const double lo = chart.lo, hi = chart.lo + width * double(std::max<std::size_t>(nb, 1));
  // At most one bar per pixel of the plot.
  const std::size_t merge = std::max<std::size_t>(1, std::size_t(std::ceil(double(nb) / pw)));
  struct Bar {
    double v0, v1, count;
    std::size_t first;
  };
  std::vector<Bar> bars;
  for (std::size_t b = 0; b < nb; b += merge) {
    double c = 0;
    for (std::size_t q = b; q < std::min(nb, b + merge); ++q) c += std::max(0.0, chart.counts[q]);
    bars.push_back({lo + width * double(b), std::min(hi, lo + width * double(b + merge)), c, b});
  }
  double maxc = 1.0;
  for (const Bar& b : bars) maxc = std::max(maxc, b.count);
  const double ymax = chart.log_counts ? std::log10(maxc + 1.0) : maxc;
  auto X = [&](double v) { return left + pw * (v - lo) / (hi - lo); };
  auto Y = [&](double c) { return top + ph * (1.0 - (chart.log_counts ? std::log10(c + 1.0) : c) / ymax); };
  const double base = top + ph;

  std::ostringstream os;
  os.precision(6);
  os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
     << "\" viewBox=\"0 0 " << W << " " << H << "\" font-family=\"sans-serif\" font-size=\"11\">\n"
     << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  if (!chart.title.empty()) {
    os << "<text x=\"" << left << "\" y=\"18\" font-size=\"13\">" << xmlEscape(chart.title) << "</text>\n";
  }
  if (chart.bar_colors.empty()) {
    // One filled step outline.
    os << "<path fill=\"" << xmlEscape(chart.fill) << "\" stroke=\"#567\" stroke-width=\"0.5\" d=\"M" << X(lo)
       << "," << base;
    for (const Bar& b : bars)
      os << " L" << X(b.v0) << "," << Y(b.count) << " L" << X(b.v1) << "," << Y(b.count);
    os << " L" << X(hi) << "," << base << " Z\"/>\n";
  } else {
    for (const Bar& b : bars) {
      const std::string& colour = chart.bar_colors[std::min(b.first, chart.bar_colors.size() - 1)];
      const double y = Y(b.count);
      os << "<rect x=\"" << X(b.v0) << "\" y=\"" << y << "\" width=\"" << 0.92 * (X(b.v1) - X(b.v0))
         << "\" height=\"" << base - y << "\" fill=\"" << xmlEscape(colour) << "\"><title>" << number(b.v0)
         << " .. " << number(b.v1) << ": " << b.count << "</title></rect>\n";
    }
  }
  // Axes and ticks.
  os << "<line x1=\"" << left << "\" y1=\"" << base << "\" x2=\"" << left + pw << "\" y2=\"" << base
     << "\" stroke=\"black\"/>\n"
     << "<line x1=\"" << left << "\" y1=\"" << top << "\" x2=\"" << left << "\" y2=\"" << base
     << "\" stroke=\"black\"/>\n";
  const double step = niceStep(hi - lo, 8);
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) {
    const double shown = std::abs(v) < 1e-9 * step ? 0.0 : v;
    os << "<line x1=\"" << X(v) << "\" y1=\"" << base << "\" x2=\"" << X(v) << "\" y2=\"" << base + 4
       << "\" stroke=\"black\"/><text x=\"" << X(v) << "\" y=\"" << base + 16 << "\" text-anchor=\"middle\">"
       << shown << "</text>\n";
  }
  auto countTick = [&](double c, const std::string& label) {
    os << "<line x1=\"" << left - 4 << "\" y1=\"" << Y(c) << "\" x2=\"" << left << "\" y2=\"" << Y(c)
       << "\" stroke=\"black\"/><text x=\"" << left - 6 << "\" y=\"" << Y(c) + 4 << "\" text-anchor=\"end\">"
       << label << "</text>\n";
  };
  if (chart.log_counts) {
    for (int e = 0; std::pow(10.0, e) <= maxc; ++e) countTick(std::pow(10.0, e), "1e" + std::to_string(e));
  } else {
    countTick(0.0, "0");
    countTick(maxc, number(maxc, 10));
  }
  if (!chart.x_label.empty()) {
    os << "<text x=\"" << left + pw / 2 << "\" y=\"" << H - 12 << "\" text-anchor=\"middle\">"
       << xmlEscape(chart.x_label) << "</text>\n";
  }
  if (!chart.y_label.empty()) {
    os << "<text x=\"14\" y=\"" << top + ph / 2 << "\" transform=\"rotate(-90 14 " << top + ph / 2
       << ")\" text-anchor=\"middle\">" << xmlEscape(chart.y_label) << "</text>\n";
  }
  for (double m : chart.marks) {
    os << "<circle cx=\"" << X(m) << "\" cy=\"" << base + 1 << "\" r=\"3\" fill=\"#567\"/>\n";
  }
  int row = 0;
  for (const ChartLine& l : chart.lines) {
    const std::string colour = xmlEscape(l.color);
    os << "<line x1=\"" << X(l.x) << "\" y1=\"" << top << "\" x2=\"" << X(l.x) << "\" y2=\"" << base
       << "\" stroke=\"" << colour << "\" stroke-width=\"" << l.width << "\"/>";
    if (!l.label.empty()) {
      os << "<text x=\"" << X(l.x) + 3 << "\" y=\"" << top + 12 + 12 * row++ << "\" fill=\"" << colour
         << "\">" << xmlEscape(l.label) << "</text>";
    }
    os << "\n";
  }
  os << "</svg>\n";
  return os.str();
}

std::string lineChartSvg(const LineChart& chart) {
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  bool any = false;
  for (const auto& s : chart.series) {
    for (std::size_t k = 0; k < s.x.size() && k < s.y.size(); ++k) {
      if (!any) x0 = std::min(0.0, s.x[k]), x1 = s.x[k], y0 = std::min(0.0, s.y[k]), y1 = s.y[k];
      x0 = std::min(x0, s.x[k]), x1 = std::max(x1, s.x[k]), y0 = std::min(y0, s.y[k]),
      y1 = std::max(y1, s.y[k]);
      any = true;
    }
  }
  if (!(x1 > x0)) x1 = x0 + 1;
  if (!(y1 > y0)) y1 = y0 + 1;
  const double left = 70, right = 160, top = 40, bottom = 50;
  const double pw = chart.width - left - right, ph = chart.height - top - bottom;
  auto X = [&](double x) { return left + pw * (x - x0) / (x1 - x0); };
  auto Y = [&](double y) { return top + ph * (1 - (y - y0) / (y1 - y0)); };
  std::ostringstream os;
  os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << chart.width << "\" height=\"" << chart.height
     << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" "
        "fill=\"white\"/>\n";
  if (!chart.title.empty())
    os << "<text x=\"" << chart.width / 2 << "\" y=\"20\" text-anchor=\"middle\" font-size=\"14\">"
       << xmlEscape(chart.title) << "</text>\n";
  os << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\"" << ph
     << "\" fill=\"none\" stroke=\"black\"/>\n";
  for (int k = 0; k <= 4; ++k) {
    const double xv = x0 + (x1 - x0) * k / 4, yv = y0 + (y1 - y0) * k / 4;
    os << "<text x=\"" << X(xv) << "\" y=\"" << top + ph + 16 << "\" text-anchor=\"middle\">" << xv
       << "</text>\n";
    os << "<text x=\"" << left - 6 << "\" y=\"" << Y(yv) + 4 << "\" text-anchor=\"end\">" << yv
       << "</text>\n";
  }
  os << "<text x=\"" << left + pw / 2 << "\" y=\"" << chart.height - 10 << "\" text-anchor=\"middle\">"
     << xmlEscape(chart.x_label) << "</text>\n";
  os << "<text x=\"16\" y=\"" << top + ph / 2 << "\" text-anchor=\"middle\" transform=\"rotate(-90 16 "
     << top + ph / 2 << ")\">" << xmlEscape(chart.y_label) << "</text>\n";
  int row = 0;
  for (const auto& s : chart.series) {
    os << "<polyline fill=\"none\" stroke=\"" << xmlEscape(s.color) << "\" stroke-width=\"2\" points=\"";
    for (std::size_t k = 0; k < s.x.size() && k < s.y.size(); ++k) os << X(s.x[k]) << ',' << Y(s.y[k]) << ' ';
    os << "\"/>\n";
    const double ly = top + 16 + 18 * row++;
    os << "<line x1=\"" << left + pw + 10 << "\" y1=\"" << ly << "\" x2=\"" << left + pw + 30 << "\" y2=\""
       << ly << "\" stroke=\"" << xmlEscape(s.color) << "\" stroke-width=\"2\"/><text x=\"" << left + pw + 36
       << "\" y=\"" << ly + 4 << "\">" << xmlEscape(s.label) << "</text>\n";
  }
  os << "</svg>\n";
  return os.str();
}

}  // namespace vdbscan
