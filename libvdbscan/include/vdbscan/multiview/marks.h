// Circular marks (dots, blobs) in images: detection with sub-pixel centres by an ellipse fit to
// sub-pixel edge points, and correspondences across calibrated views from the epipolar
// constraint, with ambiguity handling.
//
// Units and frames: pixels of the whole image (Camera convention, (0,0) the centre of the
// top-left pixel), also for a mark found inside a view's region. A circle's image is an ellipse
// only without distortion: the fit is done on the edge points as detected (distortion moves
// the centre of a mark of radius r by about r^2 times the distortion's second derivative,
// well below 0.01 px for marks of a few pixels on ordinary lenses). The ellipse centre is not
// the image of the circle's centre under perspective: the offset is about r^2 / Z^2 times the
// tilt (Heikkila 2000); for the 10-pixel marks of a typical target it is under 0.05 px.
//
// Edge points: the boundary pixels of the thresholded blob, each moved along the image
// gradient to where the bilinearly interpolated intensity crosses the midpoint between the
// mark's and the background's grey levels (linear interpolation between samples 0.25 px apart).
// Ellipse fit: the direct least-squares fit of Fitzgibbon, Pilu and Fisher (1999) in the
// numerically stable form of Halir and Flusser (1998), on coordinates centred and scaled.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// An ellipse in pixels.
struct Ellipse {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double semi_major = 0, semi_minor = 0;  ///< px
  double angle_rad = 0;                   ///< of the major axis from image +x, towards +y
  /// Conic coefficients (a b c d e f) of a x^2 + b x y + c y^2 + d x + e y + f = 0, unit norm.
  Eigen::Matrix<double, 6, 1> conic = Eigen::Matrix<double, 6, 1>::Zero();
  double rms_px = 0;  ///< RMS of the points' approximate geometric distances to the ellipse
  bool ok = false;    ///< false when the points do not determine an ellipse
};

/// Direct least-squares ellipse fit (at least 5 points, not all on a line).
Ellipse fitEllipse(const std::vector<Eigen::Vector2d>& points);

/// Approximate geometric distance of `p` to the conic (Sampson: |C(p)| / |grad C(p)|), px.
double conicDistance(const Eigen::Matrix<double, 6, 1>& conic, const Eigen::Vector2d& p);

/// The exact image of a circle (centre, unit normal, radius; world frame) in a camera without
/// distortion (distortion is ignored): an ellipse whose centre is NOT the projected circle
/// centre under perspective. Used as ground truth, and to correct a mark's centre.
Ellipse projectedCircle(const Camera& camera, const Eigen::Vector3d& center_in_world,
                        const Eigen::Vector3d& normal_in_world, double radius);

enum class MarkPolarity { Dark, Bright };

/// Names "dark" and "bright" (toString, parseEnum: core/enum_names.h).
template <>
struct EnumNames<MarkPolarity> {
  static constexpr const char* what = "polarity";
  static constexpr std::pair<MarkPolarity, const char*> table[] = {{MarkPolarity::Dark, "dark"},
                                                                   {MarkPolarity::Bright, "bright"}};
};

struct MarkDetectionOptions {
  MarkPolarity polarity = MarkPolarity::Dark;  ///< dark marks on a bright background, or the reverse
  double min_area_px = 12;                     ///< blob area limits, px^2
  double max_area_px = 40000;
  double max_axis_ratio = 5;     ///< semi-major / semi-minor: flatter blobs are not marks
  double max_fit_rms_px = 0.35;  ///< edge points further from the ellipse (RMS) mean "not an ellipse"
  int min_edge_points = 12;
  void validate() const;  ///< InputError naming the bad field
};

struct Mark {
  Ellipse ellipse;  ///< ellipse.center is the mark's sub-pixel centre
  double area_px = 0;
  int edge_points = 0;
  /// Contrast between background and mark (grey levels): the threshold was their midpoint.
  double contrast = 0;
};

/// Detects marks in an 8-bit grey image (colour images are converted), inside `region` only
/// (empty: the whole image). Blobs touching the region's border are skipped. Otsu's threshold on
/// the region separates marks from the background; each blob's edge is then placed at its own
/// local midpoint grey level. Sorted by y, then x.
std::vector<Mark> detectMarks(const cv::Mat& image, const cv::Rect& region = {},
                              const MarkDetectionOptions& options = {});

/// Sub-pixel edge points of the blob whose boundary pixels are `boundary` (pixels), at the
/// grey level `level`, in an 8-bit grey image; boundary pixels where no crossing is found within
/// 2 px along the gradient are dropped.
std::vector<Eigen::Vector2d> subpixelEdgePoints(const cv::Mat& grey, const std::vector<cv::Point>& boundary,
                                                double level);

struct MatchOptions {
  /// A mark is a candidate in the other view when it is at most this far from the epipolar line
  /// (px in the other view, measured on undistorted coordinates).
  double max_epipolar_px = 1.5;
  void validate() const;  ///< InputError naming the bad field
};

/// One mark seen in several views: `marks[k]` is the index of the mark in view `views[k]`.
struct MarkTrack {
  std::vector<int> views;
  std::vector<int> marks;
};

struct MatchSummary {
  int pair_matches = 0;       ///< unique pairwise matches accepted
  int resolved_by_third = 0;  ///< ambiguous pairwise candidates settled by a third view
  int ambiguous = 0;          ///< candidates left ambiguous (dropped)
  int conflicts = 0;          ///< tracks dropped because two marks of one view joined
  int tracks = 0;
  std::string briefReport() const;
  /// tracks, pair_matches, resolved_by_third_view, ambiguous, conflicts.
  nlohmann::json toJson() const;
};

/// Squared-distance-free epipolar distance (px in view b) of `pb` from the epipolar line of
/// `pa`; both pixels as detected (distortion removed inside).
double epipolarDistancePx(const Camera& a, const Eigen::Vector2d& pa, const Camera& b,
                          const Eigen::Vector2d& pb);

/// Correspondences of points (mark centres) across views. For every pair of views, a point's
/// candidates are the other view's points within max_epipolar_px of its epipolar line; a
/// pair is accepted when each is the other's only candidate. Otherwise (points along one
/// epipolar line) each candidate pair is triangulated and projected into the other views; its
/// support is the number of views with a point there (within max_epipolar_px). The candidate
/// with the highest support is accepted when that support is at least 1 and beats every other
/// candidate's and every rival's (another point competing for the same candidate), else the
/// point is dropped as ambiguous. Accepted pairs are
/// joined into tracks (connected components); a track holding two points of one view is a
/// conflict and dropped. Tracks have at least two views, views in increasing order.
std::vector<MarkTrack> matchAcrossViews(const CameraSet& cameras,
                                        const std::vector<std::vector<Eigen::Vector2d>>& points,
                                        const MatchOptions& options = {}, MatchSummary* summary = nullptr);

}  // namespace vdbscan
