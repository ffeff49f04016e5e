#include "vdbscan/laser/laser_profile.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "vdbscan/core/error.h"

namespace vdbscan {
namespace laser_profile_internal {

bool valid(const RangeProfile& p, const ProfileOptions& o, int i) {
  const double r = p.ranges[i];
  return r >= o.min_range && r <= o.max_range && std::isfinite(r);
}

bool jumpBetween(const RangeProfile& p, const ProfileOptions& o, int i, int j) {
  const double a = p.ranges[i], b = p.ranges[j];
  return std::abs(a - b) > o.jump_abs + o.jump_rel * std::min(a, b);
}

/// Total least squares line through `pts` (2-D, z = 0): point and unit direction; returns RMS.
double fitLine(const std::vector<Eigen::Vector3d>& pts, Eigen::Vector3d* point, Eigen::Vector3d* dir) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& q : pts) mean += q.head<2>();
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (const auto& q : pts) {
    const Eigen::Vector2d d = q.head<2>() - mean;
    C += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
  const Eigen::Vector2d u = es.eigenvectors().col(1);
  *point = Eigen::Vector3d(mean.x(), mean.y(), 0);
  *dir = Eigen::Vector3d(u.x(), u.y(), 0);
  return std::sqrt(std::max(0.0, es.eigenvalues()[0]) / pts.size());
}

double lineDistance(const Eigen::Vector3d& q, const Eigen::Vector3d& point, const Eigen::Vector3d& dir) {
  const Eigen::Vector3d d = q - point;
  return std::abs(d.x() * dir.y() - d.y() * dir.x());
}

/// Robust segment on beams [first, last]: fit, drop beyond 3 robust sigmas (MAD, at least
/// 1e-9 of the range so exact data keeps every beam), refit; three rounds.
bool fitSegment(const RangeProfile& p, const ProfileOptions& o, int first, int last, ProfileSegment* seg) {
  std::vector<int> beams;
  for (int i = first; i <= last; ++i)
    if (valid(p, o, i)) beams.push_back(i);
  for (int round = 0; round < 3; ++round) {
    if (static_cast<int>(beams.size()) < o.min_segment_points) return false;
    std::vector<Eigen::Vector3d> pts;
    for (int i : beams) pts.push_back(p.point(i));
    fitLine(pts, &seg->point, &seg->direction);
    std::vector<double> d;
    for (const auto& q : pts) d.push_back(lineDistance(q, seg->point, seg->direction));
    std::vector<double> sorted = d;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double sigma = std::max(1.4826 * sorted[sorted.size() / 2], 1e-9 * p.ranges[beams.front()]);
    std::vector<int> keep;
    for (std::size_t k = 0; k < beams.size(); ++k)
      if (d[k] <= 3.0 * sigma) keep.push_back(beams[k]);
    if (keep.size() == beams.size()) break;
    beams = keep;
  }
  if (static_cast<int>(beams.size()) < o.min_segment_points) return false;
  std::vector<Eigen::Vector3d> pts;
  for (int i : beams) pts.push_back(p.point(i));
  seg->rms = fitLine(pts, &seg->point, &seg->direction);
  seg->first = beams.front();
  seg->last = beams.back();
  seg->inliers = static_cast<int>(beams.size());
  seg->beams = beams;
  auto onLine = [&](const Eigen::Vector3d& q) {
    return seg->point + seg->direction * seg->direction.dot(q - seg->point);
  };
  seg->start_point = onLine(pts.front());
  seg->end_point = onLine(pts.back());
  return true;
}

}  // namespace laser_profile_internal

using namespace laser_profile_internal;

void ProfileOptions::validate() const {
  if (!(min_range >= 0 && max_range > min_range))
    throw InputError("ProfileOptions: need 0 <= min_range < max_range");
  if (half_window < 2) throw InputError("ProfileOptions.half_window must be >= 2");
  if (!(min_curvature > 0)) throw InputError("ProfileOptions.min_curvature must be > 0");
  if (!(jump_abs >= 0 && jump_rel >= 0))
    throw InputError("ProfileOptions.jump_abs and jump_rel must be >= 0");
  if (min_segment_points < 2) throw InputError("ProfileOptions.min_segment_points must be >= 2");
}

ProfileAnalysis analyseProfile(const RangeProfile& p, const ProfileOptions& o) {
  o.validate();
  if (p.angles.size() != p.ranges.size())
    throw InputError(p.name + ": " + std::to_string(p.angles.size()) + " angles but " +
                     std::to_string(p.ranges.size()) + " ranges");
  for (int i = 1; i < p.size(); ++i)
    if (!(p.angles[i] > p.angles[i - 1]))
      throw InputError(p.name + ": beam angles do not increase at beam " + std::to_string(i));
  const int n = p.size(), h = o.half_window;
  ProfileAnalysis a;
  a.curvature.assign(n, 0.0);

  // Jumps and gaps cut the profile into runs of one surface each.
  std::vector<char> cut_after(n, 0);  // a discontinuity between beam i and i + 1
  for (int i = 0; i + 1 < n; ++i)
    if (!valid(p, o, i) || !valid(p, o, i + 1) || jumpBetween(p, o, i, i + 1)) cut_after[i] = 1;

  // Curvature from a quadratic fit r(theta) ~ c0 + c1 u + c2 u^2 over 2 h + 1 beams of one run.
  for (int i = h; i + h < n; ++i) {
    bool ok = true;
    for (int j = i - h; j < i + h && ok; ++j) ok = !cut_after[j];
    if (!ok) continue;
    Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
    for (int j = i - h; j <= i + h; ++j) {
      const double u = p.angles[j] - p.angles[i];
      const Eigen::Vector3d row(1.0, u, u * u);
      AtA += row * row.transpose();
      Atb += row * p.ranges[j];
    }
    const Eigen::Vector3d c = AtA.ldlt().solve(Atb);
    const double r = c[0], r1 = c[1], r2 = 2.0 * c[2];
    const double k = (r * r + 2 * r1 * r1 - r * r2) / std::pow(r * r + r1 * r1, 1.5);
    a.curvature[i] = std::abs(k) * r;
  }

  // Corner break points: local maxima of |k| r over +-h above the threshold, refined by a parabola.
  std::vector<double> corners;
  for (int i = 1; i + 1 < n; ++i) {
    const double k = a.curvature[i];
    if (k < o.min_curvature) continue;
    bool peak = true;
    for (int j = std::max(0, i - h); j <= std::min(n - 1, i + h) && peak; ++j)
      peak = j == i || a.curvature[j] < k || (a.curvature[j] == k && j > i);
    if (!peak) continue;
    const double km = a.curvature[i - 1], kp = a.curvature[i + 1];
    const double den = km - 2 * k + kp;
    const double offset = den < 0 ? std::clamp(0.5 * (km - kp) / den, -0.5, 0.5) : 0.0;
    BreakPoint b;
    b.index = i + offset;
    b.point_in_laser = b.peak_in_laser = p.pointAt(b.index);
    b.curvature = k;
    a.breaks.push_back(b);
    corners.push_back(b.index);
  }
  // Jump break points: the end of the nearer side of a discontinuity between two returns.
  for (int i = 0; i + 1 < n; ++i) {
    if (!cut_after[i] || !valid(p, o, i) || !valid(p, o, i + 1)) continue;
    BreakPoint b;
    b.jump = true;
    b.index = p.ranges[i] < p.ranges[i + 1] ? i : i + 1;
    b.point_in_laser = b.peak_in_laser = p.point(static_cast<int>(b.index));
    a.breaks.push_back(b);
  }
  std::sort(a.breaks.begin(), a.breaks.end(),
            [](const BreakPoint& x, const BreakPoint& y) { return x.index < y.index; });

  // Segments between cuts and corners; the h / 2 beams nearest a corner belong to neither
  // side (the peak may be off the corner by several beams).
  const int gap = std::max(2, h / 2);
  int start = 0;
  std::size_t next_corner = 0;
  std::sort(corners.begin(), corners.end());
  for (int i = 0; i < n; ++i) {
    const bool corner_here = next_corner < corners.size() && std::lround(corners[next_corner]) == i;
    if (corner_here || cut_after[i] || i == n - 1) {
      const int last = corner_here ? i - gap : i;
      ProfileSegment seg;
      if (last - start + 1 >= o.min_segment_points && fitSegment(p, o, start, last, &seg))
        a.segments.push_back(seg);
      start = corner_here ? i + gap : i + 1;
      if (corner_here) ++next_corner;
    }
  }
  // Corners refined to the meeting point of the neighbouring segments, when that point is
  // within a window of the peak (else the segments belong to something else).
  for (BreakPoint& b : a.breaks) {
    if (b.jump) continue;
    const ProfileSegment* before = nullptr;
    const ProfileSegment* after = nullptr;
    for (const ProfileSegment& s : a.segments) {
      if (s.last < b.index && s.last >= b.index - 2 * gap) before = &s;
      if (s.first > b.index && s.first <= b.index + 2 * gap && !after) after = &s;
    }
    Eigen::Vector3d c;
    if (before && after && intersectSegments(*before, *after, &c) &&
        (c - b.peak_in_laser).norm() < 2.0 * h * (p.angles[1] - p.angles[0]) * b.peak_in_laser.norm()) {
      b.point_in_laser = c;
      b.from_lines = true;
    }
  }
  return a;
}

bool intersectSegments(const ProfileSegment& a, const ProfileSegment& b, Eigen::Vector3d* corner) {
  const double den = a.direction.x() * b.direction.y() - a.direction.y() * b.direction.x();
  if (std::abs(den) < 1e-9) return false;
  const Eigen::Vector3d d = b.point - a.point;
  const double s = (d.x() * b.direction.y() - d.y() * b.direction.x()) / den;
  *corner = a.point + s * a.direction;
  return true;
}

}  // namespace vdbscan

namespace vdbscan {

cv::Mat drawProfile(const RangeProfile& p, const ProfileAnalysis& a, const std::vector<int>& highlight,
                    int size_px, double max_range) {
  if (size_px < 16 || !(max_range > 0))
    throw InputError("drawProfile: size_px >= 16 and max_range > 0 needed");
  cv::Mat img(size_px, size_px, CV_8UC3, cv::Scalar(30, 30, 30));
  const double scale = 0.48 * size_px / max_range;  // pixels per laser unit
  auto px = [&](const Eigen::Vector3d& q) {
    return cv::Point(cvRound((0.5 * size_px + q.x() * scale) * 16),
                     cvRound((size_px - 8 - q.y() * scale) * 16));
  };
  for (double r = 1000; r <= max_range; r += 1000)
    cv::circle(img, px(Eigen::Vector3d::Zero()), cvRound(r * scale * 16), cv::Scalar(70, 70, 70), 1,
               cv::LINE_AA, 4);
  std::vector<char> hi(p.size(), 0);
  for (int i : highlight)
    if (i >= 0 && i < p.size()) hi[i] = 1;
  for (int i = 0; i < p.size(); ++i)
    if (p.ranges[i] > 0 && p.ranges[i] <= max_range)
      cv::circle(img, px(p.point(i)), 16, hi[i] ? cv::Scalar(0, 0, 255) : cv::Scalar(160, 160, 160), -1,
                 cv::LINE_AA, 4);
  for (const auto& s : a.segments)
    cv::line(img, px(s.start_point), px(s.end_point), cv::Scalar(0, 200, 0), 1, cv::LINE_AA, 4);
  for (const auto& b : a.breaks)
    cv::circle(img, px(b.point_in_laser), 5 * 16, b.jump ? cv::Scalar(255, 255, 0) : cv::Scalar(255, 0, 255),
               1, cv::LINE_AA, 4);
  const cv::Point o = px(Eigen::Vector3d::Zero());
  cv::line(img, o - cv::Point(6 * 16, 0), o + cv::Point(6 * 16, 0), cv::Scalar(255, 255, 255), 1, cv::LINE_AA,
           4);
  cv::line(img, o - cv::Point(0, 6 * 16), o + cv::Point(0, 6 * 16), cv::Scalar(255, 255, 255), 1, cv::LINE_AA,
           4);
  return img;
}

}  // namespace vdbscan
