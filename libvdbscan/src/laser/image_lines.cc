#include "vdbscan/laser/image_lines.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"

namespace vdbscan {
namespace image_lines_internal {

struct Gradients {
  cv::Mat gx, gy;  // CV_32F, grey levels per pixel
};

Gradients gradients(const cv::Mat& grey) {
  Gradients g;
  // Sobel's 3x3 kernel sums to 8x the central difference over its rows; 1/8 makes the units
  // grey levels per pixel.
  cv::Sobel(grey, g.gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
  cv::Sobel(grey, g.gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
  return g;
}

bool bilinear(const cv::Mat& m, double x, double y, double* v) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 1 || y0 < 1 || x0 + 2 >= m.cols || y0 + 2 >= m.rows) return false;
  const double fx = x - x0, fy = y - y0;
  const float* r0 = m.ptr<float>(y0);
  const float* r1 = m.ptr<float>(y0 + 1);
  *v = (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
  return true;
}

/// The edge point across the line at `q` (pixels) along unit normal `m`: maximum of
/// |grad . m| within +-band, parabolic to a fraction of the 0.25 px step.
bool edgePoint(const Gradients& g, const Eigen::Vector2d& q, const Eigen::Vector2d& m,
               const ImageLineOptions& o, Eigen::Vector2d* edge) {
  const double step = 0.25;
  const int n = static_cast<int>(std::ceil(o.band_px / step));
  std::vector<double> v(2 * n + 1, 0.0);
  int best = -1;
  for (int i = -n; i <= n; ++i) {
    const Eigen::Vector2d p = q + i * step * m;
    double gx, gy;
    if (!bilinear(g.gx, p.x(), p.y(), &gx) || !bilinear(g.gy, p.x(), p.y(), &gy)) return false;
    v[i + n] = std::abs(gx * m.x() + gy * m.y());
    if (best < 0 || v[i + n] > v[best]) best = i + n;
  }
  if (best <= 0 || best >= 2 * n || v[best] < o.min_gradient) return false;
  // The gradient must point across the line (else it is another edge crossing the band).
  {
    const Eigen::Vector2d p = q + (best - n) * step * m;
    double gx, gy;
    bilinear(g.gx, p.x(), p.y(), &gx);
    bilinear(g.gy, p.x(), p.y(), &gy);
    if (v[best] < 0.9 * std::hypot(gx, gy)) return false;
  }
  const double a = v[best - 1], b = v[best], c = v[best + 1];
  const double den = a - 2 * b + c;
  const double off = den < 0 ? std::clamp(0.5 * (a - c) / den, -0.5, 0.5) : 0.0;
  *edge = q + (best - n + off) * step * m;
  return true;
}

/// Normalised point -> distorted pixel.
Eigen::Vector2d toPixel(const Camera& cam, const Eigen::Vector2d& xn) {
  const Eigen::Vector2d d = cam.distortion().distort(xn);
  return Eigen::Vector2d(cam.fx() * d.x() + cam.skew() * d.y() + cam.cx(), cam.fy() * d.y() + cam.cy());
}

Eigen::Vector2d toNormalised(const Camera& cam, const Eigen::Vector2d& px) {
  const Eigen::Vector3d d = cam.pixelToCameraDirection(px);
  return Eigen::Vector2d(d.x() / d.z(), d.y() / d.z());
}

bool refineWithGradients(const Gradients& g, const Camera& cam, const Eigen::Vector2d& a_px,
                         const Eigen::Vector2d& b_px, const ImageLineOptions& o, ImageLine* out) {
  // The current line in normalised coordinates: a point and a unit direction.
  Eigen::Vector2d p0 = toNormalised(cam, a_px), p1 = toNormalised(cam, b_px);
  if ((p1 - p0).norm() < 1e-12) return false;
  Eigen::Vector2d base = p0, dir = (p1 - p0).normalized();
  // Sampling range along the line: far enough to cover the image (in normalised units).
  const double reach = 2.0 * std::hypot(cam.width(), cam.height()) / std::min(cam.fx(), cam.fy());
  const double tstep = 1.0 / cam.fx();  // about one pixel
  std::vector<Eigen::Vector2d> pts;     // normalised edge points of the kept run
  std::vector<double> ts;
  for (int pass = 0; pass < o.passes; ++pass) {
    std::vector<std::pair<double, Eigen::Vector2d>> found;
    for (double t = -reach; t <= reach; t += tstep) {
      const Eigen::Vector2d xn = base + t * dir;
      const Eigen::Vector2d q = toPixel(cam, xn);
      if (!cam.inImage(q)) continue;
      // The line's normal in the image here, from the image of a short normal step.
      const Eigen::Vector2d nn(-dir.y(), dir.x());
      Eigen::Vector2d m = toPixel(cam, xn + 1e-4 * nn) - q;
      if (m.norm() < 1e-12) continue;
      m.normalize();
      Eigen::Vector2d e;
      if (edgePoint(g, q, m, o, &e)) found.emplace_back(t, toNormalised(cam, e));
    }
    // The longest run with gaps of at most max_gap_px.
    const double gap = (o.max_gap_px + 1.0) * tstep;
    std::size_t best_begin = 0, best_end = 0;
    for (std::size_t i = 0; i < found.size();) {
      std::size_t j = i + 1;
      while (j < found.size() && found[j].first - found[j - 1].first <= gap + 1e-12) ++j;
      const double len = found[j - 1].first - found[i].first;
      if (best_end == best_begin || len > found[best_end - 1].first - found[best_begin].first) {
        best_begin = i;
        best_end = j;
      }
      i = j;
    }
    if (best_end <= best_begin) return false;
    pts.clear();
    ts.clear();
    for (std::size_t i = best_begin; i < best_end; ++i) {
      pts.push_back(found[i].second);
      ts.push_back(found[i].first);
    }
    if ((ts.back() - ts.front()) / tstep < o.min_length_px || pts.size() < 3) return false;
    // Total least squares with outliers beyond 3 robust sigmas (at least 0.02 px) dropped.
    for (int round = 0; round < 3; ++round) {
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      for (const auto& p : pts) mean += p;
      mean /= static_cast<double>(pts.size());
      Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
      for (const auto& p : pts) C += (p - mean) * (p - mean).transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
      base = mean;
      dir = es.eigenvectors().col(1);
      const Eigen::Vector2d nrm(-dir.y(), dir.x());
      std::vector<double> d;
      for (const auto& p : pts) d.push_back(std::abs(nrm.dot(p - base)));
      std::vector<double> s = d;
      std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
      const double sigma = std::max(1.4826 * s[s.size() / 2], 0.02 / cam.fx());
      std::vector<Eigen::Vector2d> keep;
      for (std::size_t i = 0; i < pts.size(); ++i)
        if (d[i] <= 3 * sigma) keep.push_back(pts[i]);
      if (keep.size() == pts.size() || keep.size() < 3) break;
      pts = keep;
    }
  }
  const Eigen::Vector2d nrm(-dir.y(), dir.x());
  out->line_normalised = Eigen::Vector3d(nrm.x(), nrm.y(), -nrm.dot(base));
  double lo = 1e300, hi = -1e300, ss = 0;
  for (const auto& p : pts) {
    const double t = dir.dot(p - base);
    lo = std::min(lo, t);
    hi = std::max(hi, t);
    ss += std::pow(nrm.dot(p - base), 2);
  }
  out->start_normalised = base + lo * dir;
  out->end_normalised = base + hi * dir;
  out->start_px = toPixel(cam, out->start_normalised);
  out->end_px = toPixel(cam, out->end_normalised);
  out->edge_points = static_cast<int>(pts.size());
  out->rms_px = std::sqrt(ss / pts.size()) * cam.fx();
  return out->lengthPx() >= o.min_length_px;
}

}  // namespace image_lines_internal

using namespace image_lines_internal;

void ImageLineOptions::validate() const {
  if (!(canny_low > 0 && canny_high >= canny_low))
    throw InputError("ImageLineOptions: need 0 < canny_low <= canny_high");
  if (hough_votes < 2) throw InputError("ImageLineOptions.hough_votes must be >= 2");
  if (!(hough_theta_deg > 0)) throw InputError("ImageLineOptions.hough_theta_deg must be > 0");
  if (max_candidates < 1) throw InputError("ImageLineOptions.max_candidates must be >= 1");
  if (!(band_px >= 1)) throw InputError("ImageLineOptions.band_px must be >= 1");
  if (!(min_gradient > 0)) throw InputError("ImageLineOptions.min_gradient must be > 0");
  if (!(min_length_px >= 2)) throw InputError("ImageLineOptions.min_length_px must be >= 2");
  if (!(max_gap_px >= 0)) throw InputError("ImageLineOptions.max_gap_px must be >= 0");
  if (passes < 1) throw InputError("ImageLineOptions.passes must be >= 1");
}

PlaneConstraint ImageLine::plane() const {
  PlaneConstraint c;
  c.normal_in_cam = line_normalised.normalized();
  return c;
}

bool refineImageLine(const cv::Mat& grey, const Camera& cam, const Eigen::Vector2d& a_px,
                     const Eigen::Vector2d& b_px, const ImageLineOptions& o, ImageLine* out) {
  o.validate();
  return refineWithGradients(gradients(grey), cam, a_px, b_px, o, out);
}

std::vector<ImageLine> detectImageLines(const cv::Mat& image, const Camera& cam, const ImageLineOptions& o) {
  o.validate();
  const cv::Mat grey = greyImage8(image, "detectImageLines");
  if (image.cols != cam.width() || image.rows != cam.height())
    throw InputError("detectImageLines: image is " + std::to_string(image.cols) + "x" +
                     std::to_string(image.rows) + " but the camera is " + std::to_string(cam.width()) + "x" +
                     std::to_string(cam.height()));
  cv::Mat edges;
  cv::Canny(grey, edges, o.canny_low, o.canny_high);
  std::vector<cv::Vec3f> hough;  // rho, theta, votes
  cv::HoughLines(edges, hough, 1.0, o.hough_theta_deg * M_PI / 180.0, o.hough_votes);
  const Gradients g = gradients(grey);
  std::vector<ImageLine> lines;
  int tried = 0;
  for (const auto& h : hough) {
    if (tried >= o.max_candidates) break;
    const double rho = h[0], th = h[1];
    // Skip a candidate that an accepted line already explains (within 2 px and 2 degrees).
    const Eigen::Vector2d n(std::cos(th), std::sin(th)), p = rho * n, d(-n.y(), n.x());
    bool dup = false;
    for (const auto& l : lines) {
      const Eigen::Vector2d ld = (l.end_px - l.start_px).normalized();
      const Eigen::Vector2d ln(-ld.y(), ld.x());
      if (std::abs(ld.dot(d)) > std::cos(2.0 * M_PI / 180.0) && std::abs(ln.dot(p - l.start_px)) < 2.0)
        dup = true;
    }
    if (dup) continue;
    ++tried;
    ImageLine line;
    if (refineWithGradients(g, cam, p - 100 * d, p + 100 * d, o, &line)) {
      bool same = false;
      for (auto& l : lines) {
        const Eigen::Vector3d a = l.line_normalised, b = line.line_normalised;
        const double ang = std::acos(std::min(1.0, std::abs(a.head<2>().dot(b.head<2>()))));
        const Eigen::Vector2d mid = 0.5 * (line.start_normalised + line.end_normalised);
        if (ang < 1.0 * M_PI / 180.0 && std::abs(a.head<2>().dot(mid) + a.z()) * cam.fx() < 2.0) same = true;
      }
      if (!same) lines.push_back(line);
    }
  }
  std::sort(lines.begin(), lines.end(),
            [](const ImageLine& a, const ImageLine& b) { return a.edge_points > b.edge_points; });
  return lines;
}

cv::Mat drawImageLines(const cv::Mat& image, const Camera& cam, const std::vector<ImageLine>& lines) {
  cv::Mat out;
  if (image.channels() == 1)
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  else
    out = image.clone();
  for (const auto& l : lines) {
    std::vector<cv::Point> poly;
    for (int i = 0; i <= 32; ++i) {
      const Eigen::Vector2d q =
          toPixel(cam, l.start_normalised + (l.end_normalised - l.start_normalised) * (i / 32.0));
      poly.emplace_back(cvRound(q.x() * 16), cvRound(q.y() * 16));
    }
    cv::polylines(out, poly, false, cv::Scalar(255, 96, 0), 1, cv::LINE_AA, 4);
  }
  return out;
}

}  // namespace vdbscan
