// Choice of the pair of views to measure a feature with, after the peg-in-hole measurement
// paper (Kim and Cho, IROS 1999, sec. 5): when part of a feature is hidden differently in every
// view, measure it from the two views that share the most of it.
//
// Edge curves (a circular hole or mark whose edge is partly occluded): every view gives the
// visible edge points of the circle. For a pair (a, b), every visible point of a is matched to
// b along its epipolar line: the line meets b's fitted ellipse twice and the ordering
// constraint picks the intersection (both cameras see the circle from the same side of its
// plane, so the two points of one epipolar plane appear in the same order in both views); the
// match is kept only where b's edge is visible there (a visible edge point within
// `max_gap_px`), and then placed on b's local edge (a line through its nearest visible
// points). The matched pairs are triangulated and a 3-D circle is fitted: that is the pair's
// estimate. The all-view circle is fitted to every pair's points together. With it, each view's
// visible edge is mapped onto the circle's plane and its azimuth interval [psi_s, psi_e] found
// (the complement of the largest gap); the common range of a pair is the paper's eq. (6),
// psi_ab = min(psi_ae, psi_be) - max(psi_as, psi_bs), computed on the circle (wrap-around
// handled, an intersection in two pieces summed). The selected pair has the largest common
// range.
//
// Point sets (marks, board corners): the pair sharing the most points, each weighted by the sine
// of its triangulation angle in that pair (so near-parallel rays count for little).
//
// Units: pixels for observations (Camera convention, as detected, distortion removed inside);
// world units for points and radii; radians for angles unless the name says _deg.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// A circle in space.
struct Circle3d {
  Eigen::Vector3d center_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_in_world = Eigen::Vector3d::UnitZ();  ///< unit
  double radius = 0;
  double rms = 0;  ///< RMS 3-D distance of the fitted points to the circle, world units
  int points = 0;
  bool ok = false;
};

/// Fits a circle to 3-D points: plane by principal components, circle in the plane by the
/// algebraic (Kasa) fit refined by Gauss-Newton on the geometric distance. Needs >= 4 points.
Circle3d fitCircle3d(const std::vector<Eigen::Vector3d>& points_in_world);

/// An arc of azimuths on a circle: from `start` counter-clockwise (about the circle's normal) by
/// `length`; radians, start in [-pi, pi), length in [0, 2 pi].
struct AzimuthArc {
  double start = 0, length = 0;
};

/// Length of the common part of two arcs (radians): the paper's eq. (6) on a circle.
double commonArcLength(const AzimuthArc& a, const AzimuthArc& b);

/// The arc covered by a set of azimuths (radians): the complement of the largest gap between
/// neighbouring azimuths.
AzimuthArc arcOfAzimuths(std::vector<double> azimuths);

struct CurvePairOptions {
  /// A match in view b is kept when b has a visible edge point within this distance of the
  /// epipolar intersection (px): a little more than the edge point spacing and the noise.
  double max_gap_px = 2.0;
  /// Points where the epipolar line meets the edge at less than this angle are not matched:
  /// there depth is ill-determined (degrees).
  double min_crossing_deg = 15;
  /// Visible edge points used for b's local edge line.
  int local_points = 5;
  void validate() const;  ///< InputError naming the bad field
};

/// The result for one pair of views.
struct CurvePair {
  int a = 0, b = 0;
  int matched = 0;            ///< edge points of a matched in b
  Circle3d circle;            ///< the pair's estimate
  double common_arc_rad = 0;  ///< eq. (6) on the all-view circle
};

struct CurveFeatureResult {
  Circle3d all_views;               ///< circle through every pair's triangulated edge points
  std::vector<AzimuthArc> visible;  ///< per view, on the all-view circle (length 0 when unseen)
  std::vector<CurvePair> pairs;     ///< every pair a < b, in order (0,1), (0,2), ...
  int selected = -1;                ///< index into pairs, -1 when no pair gives a circle
  std::string reason;               ///< why the selected pair was chosen (for reports)
};

/// Measures one circular edge seen in several views. `edge_points[v]` are view v's visible
/// edge points (pixels; empty when the feature is not seen there). InputError when the sizes
/// differ or fewer than 2 views see the feature.
CurveFeatureResult measureCircularEdge(const CameraSet& cameras,
                                       const std::vector<std::vector<Eigen::Vector2d>>& edge_points,
                                       const CurvePairOptions& options = {});

/// Pair scores for a set of points seen in several views.
struct PointPair {
  int a = 0, b = 0;
  int common = 0;             ///< points seen in both
  double score = 0;           ///< sum over them of sin(triangulation angle in this pair)
  double mean_angle_deg = 0;  ///< mean triangulation angle of those points in this pair
};

struct PointPairChoice {
  std::vector<PointPair> pairs;  ///< every pair with a common point, best first
  std::string reason;
  const PointPair* best() const { return pairs.empty() ? nullptr : &pairs.front(); }
  /// pairs ({views, common, score, mean_angle_deg}), reason, selected (the best pair's views).
  nlohmann::json toJson() const;
};

/// `views_of_point[k]` lists the views that see point k (at `point_in_world[k]`).
PointPairChoice choosePointPair(const CameraSet& cameras, const std::vector<std::vector<int>>& views_of_point,
                                const std::vector<Eigen::Vector3d>& point_in_world);

}  // namespace vdbscan
