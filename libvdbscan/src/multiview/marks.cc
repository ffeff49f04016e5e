#include "vdbscan/multiview/marks.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/multiview/triangulation.h"

namespace vdbscan {

namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

Ellipse ellipseFromConic(const Vector6d& conic) {
  Ellipse e;
  e.conic = conic / conic.norm();
  const double a = e.conic[0], b = e.conic[1], c = e.conic[2], d = e.conic[3], f_e = e.conic[4],
               f = e.conic[5];
  Eigen::Matrix2d A;
  A << a, b / 2, b / 2, c;
  if (4 * a * c - b * b <= 0) return e;
  e.center = -A.inverse() * Eigen::Vector2d(d / 2, f_e / 2);
  const double f0 = f + (d * e.center.x() + f_e * e.center.y()) / 2;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(A);
  const double l0 = eig.eigenvalues()[0], l1 = eig.eigenvalues()[1];  // l0 <= l1
  if (-f0 / l0 <= 0 || -f0 / l1 <= 0) return e;
  e.semi_major = std::sqrt(-f0 / l0);
  e.semi_minor = std::sqrt(-f0 / l1);
  const Eigen::Vector2d axis = eig.eigenvectors().col(0);
  e.angle_rad = std::atan2(axis.y(), axis.x());
  e.ok = std::isfinite(e.semi_major) && std::isfinite(e.center.x());
  return e;
}

double bilinear(const cv::Mat& img, double x, double y) {
  // img is CV_32F; clamped at the border.
  x = std::clamp(x, 0.0, img.cols - 1.001);
  y = std::clamp(y, 0.0, img.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const float* r0 = img.ptr<float>(y0);
  const float* r1 = img.ptr<float>(y0 + 1);
  return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

std::vector<Eigen::Vector2d> edgePointsOnFloat(const cv::Mat& f, const std::vector<cv::Point>& boundary,
                                               double level) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(boundary.size());
  for (const cv::Point& p : boundary) {
    const double x = p.x, y = p.y;
    const double gx = bilinear(f, x + 1, y) - bilinear(f, x - 1, y);
    const double gy = bilinear(f, x, y + 1) - bilinear(f, x, y - 1);
    const double gn = std::hypot(gx, gy);
    if (gn < 1e-9) continue;
    const double ux = gx / gn, uy = gy / gn;
    // Search outward and inward from the boundary pixel for the crossing nearest to it.
    double best_t = 1e9;
    double prev_v = bilinear(f, x - 2 * ux, y - 2 * uy) - level;
    for (int k = 1; k <= 16; ++k) {
      const double t = -2 + 0.25 * k;
      const double v = bilinear(f, x + t * ux, y + t * uy) - level;
      if ((prev_v <= 0 && v > 0) || (prev_v >= 0 && v < 0)) {
        const double tc = t - 0.25 * v / (v - prev_v);
        if (std::abs(tc) < std::abs(best_t)) best_t = tc;
      }
      prev_v = v;
    }
    if (best_t < 1e8) out.emplace_back(x + best_t * ux, y + best_t * uy);
  }
  return out;
}

}  // namespace

double conicDistance(const Vector6d& c, const Eigen::Vector2d& p) {
  const double x = p.x(), y = p.y();
  const double v = c[0] * x * x + c[1] * x * y + c[2] * y * y + c[3] * x + c[4] * y + c[5];
  const double gx = 2 * c[0] * x + c[1] * y + c[3], gy = c[1] * x + 2 * c[2] * y + c[4];
  const double g = std::hypot(gx, gy);
  return g > 0 ? std::abs(v) / g : std::abs(v);
}

Ellipse fitEllipse(const std::vector<Eigen::Vector2d>& points) {
  Ellipse bad;
  const size_t n = points.size();
  if (n < 5) return bad;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(n);
  double s = 0;
  for (const auto& p : points) s += (p - mean).squaredNorm();
  s = std::sqrt(s / static_cast<double>(n));
  if (s <= 0) return bad;
  Eigen::Matrix3d S1 = Eigen::Matrix3d::Zero(), S2 = Eigen::Matrix3d::Zero(), S3 = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector2d q = (p - mean) / s;
    const Eigen::Vector3d d1(q.x() * q.x(), q.x() * q.y(), q.y() * q.y()), d2(q.x(), q.y(), 1);
    S1 += d1 * d1.transpose();
    S2 += d1 * d2.transpose();
    S3 += d2 * d2.transpose();
  }
  if (std::abs(S3.determinant()) < 1e-12) return bad;
  const Eigen::Matrix3d T = -S3.inverse() * S2.transpose();
  const Eigen::Matrix3d M = S1 + S2 * T;
  Eigen::Matrix3d Mc;
  Mc.row(0) = M.row(2) / 2;
  Mc.row(1) = -M.row(1);
  Mc.row(2) = M.row(0) / 2;
  Eigen::EigenSolver<Eigen::Matrix3d> eig(Mc);
  int pick = -1;
  double best = 0;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d v = eig.eigenvectors().col(k).real();
    const double cond = 4 * v[0] * v[2] - v[1] * v[1];
    if (cond > best) best = cond, pick = k;
  }
  if (pick < 0) return bad;
  const Eigen::Vector3d a1 = eig.eigenvectors().col(pick).real();
  const Eigen::Vector3d a2 = T * a1;
  Eigen::Matrix3d Cn;
  Cn << a1[0], a1[1] / 2, a2[0] / 2, a1[1] / 2, a1[2], a2[1] / 2, a2[0] / 2, a2[1] / 2, a2[2];
  Eigen::Matrix3d N;
  N << 1 / s, 0, -mean.x() / s, 0, 1 / s, -mean.y() / s, 0, 0, 1;
  const Eigen::Matrix3d C = N.transpose() * Cn * N;
  Vector6d conic;
  conic << C(0, 0), 2 * C(0, 1), C(1, 1), 2 * C(0, 2), 2 * C(1, 2), C(2, 2);
  Ellipse e = ellipseFromConic(conic);
  if (!e.ok) return e;
  double ss = 0;
  for (const auto& p : points) ss += std::pow(conicDistance(e.conic, p), 2);
  e.rms_px = std::sqrt(ss / static_cast<double>(n));
  return e;
}

Ellipse projectedCircle(const Camera& camera, const Eigen::Vector3d& center, const Eigen::Vector3d& normal,
                        double radius) {
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  const Eigen::Matrix3d R = camera.camFromWorld().linear();
  Eigen::Matrix3d H;
  H.col(0) = R * (u * radius);
  H.col(1) = R * (v * radius);
  H.col(2) = R * center + camera.camFromWorld().translation();
  H = camera.K() * H;
  const Eigen::Matrix3d Hi = H.inverse();
  const Eigen::Matrix3d C = Hi.transpose() * Eigen::Vector3d(1, 1, -1).asDiagonal() * Hi;
  Vector6d conic;
  conic << C(0, 0), 2 * C(0, 1), C(1, 1), 2 * C(0, 2), 2 * C(1, 2), C(2, 2);
  return ellipseFromConic(conic);
}

void MarkDetectionOptions::validate() const {
  if (!(min_area_px > 0)) throw InputError("MarkDetectionOptions::min_area_px must be > 0");
  if (!(max_area_px > min_area_px))
    throw InputError("MarkDetectionOptions::max_area_px must be > min_area_px");
  if (!(max_axis_ratio >= 1)) throw InputError("MarkDetectionOptions::max_axis_ratio must be >= 1");
  if (!(max_fit_rms_px > 0)) throw InputError("MarkDetectionOptions::max_fit_rms_px must be > 0");
  if (min_edge_points < 5) throw InputError("MarkDetectionOptions::min_edge_points must be >= 5");
}

std::vector<Eigen::Vector2d> subpixelEdgePoints(const cv::Mat& grey, const std::vector<cv::Point>& boundary,
                                                double level) {
  cv::Mat f;
  grey.convertTo(f, CV_32F);
  return edgePointsOnFloat(f, boundary, level);
}

std::vector<Mark> detectMarks(const cv::Mat& image, const cv::Rect& region_in,
                              const MarkDetectionOptions& options) {
  options.validate();
  const cv::Mat grey = greyImage8(image, "detectMarks");
  const cv::Rect whole(0, 0, grey.cols, grey.rows);
  const cv::Rect region = (region_in.width > 0 && region_in.height > 0) ? (region_in & whole) : whole;
  if (region.width < 3 || region.height < 3) return {};
  const cv::Mat roi = grey(region);
  cv::Mat binary;
  cv::threshold(
      roi, binary, 0, 255,
      (options.polarity == MarkPolarity::Dark ? cv::THRESH_BINARY_INV : cv::THRESH_BINARY) | cv::THRESH_OTSU);
  // Smoothing for the edge search: a symmetric blur moves a curved edge's mid-level contour
  // uniformly, which changes a mark's size, not its centre.
  cv::Mat smooth;
  roi.convertTo(smooth, CV_32F);
  cv::GaussianBlur(smooth, smooth, cv::Size(0, 0), 0.8);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::vector<Mark> marks;
  for (const auto& contour : contours) {
    const cv::Rect box = cv::boundingRect(contour);
    if (box.x <= 0 || box.y <= 0 || box.x + box.width >= region.width || box.y + box.height >= region.height)
      continue;
    const double area = cv::contourArea(contour) + 0.5 * static_cast<double>(contour.size());
    if (area < options.min_area_px || area > options.max_area_px) continue;
    // Grey levels: inside the blob (eroded) and a ring outside it.
    const cv::Rect big =
        cv::Rect(box.x - 4, box.y - 4, box.width + 8, box.height + 8) & cv::Rect(0, 0, roi.cols, roi.rows);
    cv::Mat mask = cv::Mat::zeros(big.size(), CV_8U);
    std::vector<std::vector<cv::Point>> one{contour};
    cv::drawContours(mask, one, 0, cv::Scalar(255), cv::FILLED, cv::LINE_8, cv::noArray(), 0, -big.tl());
    cv::Mat inner, outer, ring;
    cv::erode(mask, inner, cv::Mat(), cv::Point(-1, -1), 1);
    if (cv::countNonZero(inner) == 0) inner = mask;
    cv::dilate(mask, outer, cv::Mat(), cv::Point(-1, -1), 3);
    cv::dilate(mask, ring, cv::Mat(), cv::Point(-1, -1), 1);
    ring = outer & ~ring;
    if (cv::countNonZero(ring) == 0) continue;
    const double in_level = cv::mean(roi(big), inner)[0];
    const double out_level = cv::mean(roi(big), ring)[0];
    const double level = 0.5 * (in_level + out_level);
    std::vector<Eigen::Vector2d> edge = edgePointsOnFloat(smooth, contour, level);
    if (static_cast<int>(edge.size()) < options.min_edge_points) continue;
    for (auto& p : edge) p += Eigen::Vector2d(region.x, region.y);  // whole-image pixels
    const Ellipse e = fitEllipse(edge);
    if (!e.ok || e.rms_px > options.max_fit_rms_px || e.semi_major > options.max_axis_ratio * e.semi_minor)
      continue;
    Mark m;
    m.ellipse = e;
    m.area_px = area;
    m.edge_points = static_cast<int>(edge.size());
    m.contrast = std::abs(out_level - in_level);
    marks.push_back(m);
  }
  std::sort(marks.begin(), marks.end(), [](const Mark& a, const Mark& b) {
    if (std::abs(a.ellipse.center.y() - b.ellipse.center.y()) > 0.5)
      return a.ellipse.center.y() < b.ellipse.center.y();
    return a.ellipse.center.x() < b.ellipse.center.x();
  });
  return marks;
}

void MatchOptions::validate() const {
  if (!(max_epipolar_px > 0)) throw InputError("MatchOptions::max_epipolar_px must be > 0");
}

std::string MatchSummary::briefReport() const {
  std::ostringstream s;
  s << tracks << " tracks from " << pair_matches << " pairwise matches (" << resolved_by_third
    << " resolved by a third view, " << ambiguous << " ambiguous, " << conflicts
    << " conflicting tracks dropped)";
  return s.str();
}

nlohmann::json MatchSummary::toJson() const {
  return {{"tracks", tracks},
          {"pair_matches", pair_matches},
          {"resolved_by_third_view", resolved_by_third},
          {"ambiguous", ambiguous},
          {"conflicts", conflicts}};
}

double epipolarDistancePx(const Camera& a, const Eigen::Vector2d& pa, const Camera& b,
                          const Eigen::Vector2d& pb) {
  const Eigen::Isometry3d b_from_a = b.camFromWorld() * a.worldFromCam();
  const Eigen::Vector3d t = b_from_a.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  const Eigen::Vector3d line = tx * b_from_a.linear() * a.pixelToCameraDirection(pa);
  const Eigen::Vector3d xb = b.pixelToCameraDirection(pb);
  const double n = std::hypot(line.x(), line.y());
  if (n <= 0) return std::numeric_limits<double>::infinity();
  return std::abs(line.dot(xb)) / n * std::sqrt(b.fx() * b.fy());
}

std::vector<MarkTrack> matchAcrossViews(const CameraSet& cameras,
                                        const std::vector<std::vector<Eigen::Vector2d>>& points,
                                        const MatchOptions& options, MatchSummary* summary) {
  options.validate();
  if (cameras.size() != points.size())
    throw InputError("matchAcrossViews: " + std::to_string(cameras.size()) + " cameras for " +
                     std::to_string(points.size()) + " point lists");
  MatchSummary sum;
  const int nv = static_cast<int>(cameras.size());
  std::vector<int> offset(static_cast<size_t>(nv) + 1, 0);
  for (int v = 0; v < nv; ++v) offset[v + 1] = offset[v] + static_cast<int>(points[v].size());
  std::vector<int> parent(static_cast<size_t>(offset[nv]));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  // Number of other views with a point where the pair's triangulated point projects.
  auto support = [&](int a, int i, int b, int j) {
    const std::vector<const Camera*> cams{&cameras[a], &cameras[b]};
    const Eigen::Vector3d X = triangulateDLT(cams, {points[a][i], points[b][j]});
    int n = 0;
    for (int c = 0; c < nv; ++c) {
      if (c == a || c == b) continue;
      Eigen::Vector2d px;
      if (!cameras[c].project(X, &px)) continue;
      for (const auto& q : points[c])
        if ((q - px).norm() <= options.max_epipolar_px) {
          ++n;
          break;
        }
    }
    return n;
  };
  for (int a = 0; a < nv; ++a)
    for (int b = a + 1; b < nv; ++b) {
      const size_t na = points[a].size(), nb = points[b].size();
      std::vector<std::vector<int>> cand_ab(na), cand_ba(nb);
      for (size_t i = 0; i < na; ++i)
        for (size_t j = 0; j < nb; ++j) {
          const double d1 = epipolarDistancePx(cameras[a], points[a][i], cameras[b], points[b][j]);
          const double d2 = epipolarDistancePx(cameras[b], points[b][j], cameras[a], points[a][i]);
          if (std::max(d1, d2) <= options.max_epipolar_px) {
            cand_ab[i].push_back(static_cast<int>(j));
            cand_ba[j].push_back(static_cast<int>(i));
          }
        }
      auto join = [&](int i, int j) {
        parent[find(offset[a] + i)] = find(offset[b] + j);
        ++sum.pair_matches;
      };
      for (size_t i = 0; i < na; ++i) {
        const auto& c = cand_ab[i];
        if (c.empty()) continue;
        if (c.size() == 1 && cand_ba[static_cast<size_t>(c[0])].size() == 1) {
          join(static_cast<int>(i), c[0]);
          continue;
        }
        // Ambiguous: take the candidate that the other views support best, when its support
        // beats every other candidate of i and every rival of i for that candidate.
        int best_j = -1, best_s = 0, second = 0;
        for (int j : c) {
          const int sj = support(a, static_cast<int>(i), b, j);
          if (sj > best_s)
            second = best_s, best_s = sj, best_j = j;
          else
            second = std::max(second, sj);
        }
        if (best_j >= 0 && best_s > second) {
          bool beaten = false;
          for (int i2 : cand_ba[static_cast<size_t>(best_j)])
            if (i2 != static_cast<int>(i) && support(a, i2, b, best_j) >= best_s) beaten = true;
          if (!beaten) {
            join(static_cast<int>(i), best_j);
            ++sum.resolved_by_third;
            continue;
          }
        }
        ++sum.ambiguous;
      }
    }
  std::map<int, std::vector<std::pair<int, int>>> groups;
  for (int v = 0; v < nv; ++v)
    for (int m = 0; m < static_cast<int>(points[v].size()); ++m)
      groups[find(offset[v] + m)].push_back({v, m});
  std::vector<MarkTrack> tracks;
  for (auto& [root, members] : groups) {
    (void)root;
    if (members.size() < 2) continue;
    bool conflict = false;
    for (size_t k = 1; k < members.size(); ++k)
      if (members[k].first == members[k - 1].first) conflict = true;
    if (conflict) {
      ++sum.conflicts;
      continue;
    }
    MarkTrack t;
    for (const auto& [v, m] : members) {
      t.views.push_back(v);
      t.marks.push_back(m);
    }
    tracks.push_back(std::move(t));
  }
  sum.tracks = static_cast<int>(tracks.size());
  if (summary) *summary = sum;
  return tracks;
}

}  // namespace vdbscan
