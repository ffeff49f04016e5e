// The range profile of a 2-D laser scanner: break points and straight segments.
//
// A profile is a list of beams (angle, range) in the scanner's plane. Frames and units: the
// laser frame has the scan plane z = 0 and beam angle theta measured from +x towards +y, so
// the point of a beam is r (cos theta, sin theta, 0); ranges in the unit of the input (mm
// for Hokuyo logs), angles in radians; a range of 0 (or outside [min_range, max_range]) is no
// return.
//
// Break points (Sorg's "spot detection"): the curvature of the polar curve r(theta),
//   k = (r^2 + 2 r'^2 - r r'') / (r^2 + r'^2)^(3/2),
// is 0 on a straight wall and peaks where the profile turns a corner; r' and r'' come from a
// local quadratic fit over 2 h + 1 beams (a Savitzky–Golay derivative, which the range noise
// needs), the peaks of |k| r (dimensionless: 1 on a circle about the scanner) above a
// threshold are break points, and each is refined to a fraction of a beam by a parabola
// through the peak and its two neighbours. The peak of a wide window is biased towards the
// wider-looking face (tens of mm at h = 16), so when straight segments are found on both
// sides, the break point is finally moved to where their lines meet (its parabolic position
// is kept in peak_in_laser). A range jump between neighbouring beams (an
// occluding edge, where k is small because r' is huge) is a break point too, at the end of the
// nearer side. Between break points, straight segments are fitted by total least squares
// with outliers (beyond 3 robust sigmas) dropped and the fit repeated.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/io/laser_io.h"

namespace vdbscan {

struct ProfileOptions {
  double min_range = 20;   ///< shorter returns are ignored (laser units)
  double max_range = 3e4;  ///< longer too (the UTM-30LX's 30 m)
  /// Half window h of the derivative fit, beams. Larger is smoother: the curvature noise falls
  /// as h^-2.5 while a corner's peak falls as h^-1. 16 suits the UTM-30LX (about 10 mm noise,
  /// 0.25 degree steps) at 0.5 to 3 m: at h = 8 its noise alone makes peaks above 9 (measured
  /// on the simulated scans of tests/laser/test_laser_profile.cc).
  int half_window = 16;
  /// Threshold on |k| r at a peak (dimensionless). A straight wall gives 0; a 90 degree corner
  /// about pi/2 / (2 h dtheta), 11 at h = 16 and 0.25 degree steps.
  double min_curvature = 7.0;
  /// Neighbouring beams whose ranges differ by more than jump_abs + jump_rel * r are on
  /// different surfaces.
  double jump_abs = 60;
  double jump_rel = 0.05;
  /// Segments: fewest beams, and the residual (laser units) beyond which a beam is no longer
  /// on the segment's line when the segment is grown or checked.
  int min_segment_points = 10;
  void validate() const;  ///< InputError naming the bad field
};

struct BreakPoint {
  double index = 0;  ///< fractional beam index after the parabolic refinement
  /// The break point: the meeting point of the segments either side when both exist
  /// (from_lines), else the parabolic peak.
  Eigen::Vector3d point_in_laser = Eigen::Vector3d::Zero();
  Eigen::Vector3d peak_in_laser = Eigen::Vector3d::Zero();  ///< the profile at `index`
  bool from_lines = false;
  double curvature = 0;  ///< |k| r at the peak (0 for a jump)
  bool jump = false;     ///< a range discontinuity rather than a corner
};

struct ProfileSegment {
  int first = 0, last = 0;  ///< beam indices, inclusive (inliers lie between)
  int inliers = 0;
  /// The fitted line: a point on it and its unit direction, laser frame (z = 0).
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
  double rms = 0;  ///< RMS distance of the inliers to the line
  /// Inlier beam indices.
  std::vector<int> beams;
  /// Ends: the first and last inliers projected onto the line.
  Eigen::Vector3d start_point = Eigen::Vector3d::Zero(), end_point = Eigen::Vector3d::Zero();
  double length() const { return (end_point - start_point).norm(); }
};

struct ProfileAnalysis {
  std::vector<double> curvature;  ///< |k| r per beam (0 where it is undefined)
  std::vector<BreakPoint> breaks;
  std::vector<ProfileSegment> segments;
};

/// Break points and segments of one profile. InputError when angles and ranges differ in
/// length or the angles do not increase.
ProfileAnalysis analyseProfile(const RangeProfile& profile, const ProfileOptions& options = {});

/// A top view of the profile, `size_px` square, 8-bit BGR: the scanner (white cross) at the
/// bottom centre, +y up, the returns (grey dots; `highlight` beams in red), the segments
/// (green), corner break points (magenta circles) and jumps (cyan circles), a 1 m grid. The
/// scale fits the returns within `max_range` (laser units).
cv::Mat drawProfile(const RangeProfile& profile, const ProfileAnalysis& analysis,
                    const std::vector<int>& highlight = {}, int size_px = 600, double max_range = 4000);

/// The corner where two segments' lines meet (laser frame); false when they are parallel.
bool intersectSegments(const ProfileSegment& a, const ProfileSegment& b, Eigen::Vector3d* corner);

}  // namespace vdbscan
