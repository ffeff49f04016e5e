// Straight lines in a photograph, to sub-pixel accuracy and with lens distortion removed, for
// the laser–camera calibration (laser_camera.h: each image line back-projects to a plane
// through the camera centre).
//
// Steps: Canny edges and the standard Hough transform (OpenCV) give candidate lines; each is
// refined from the image gradient: along the line, every pixel step, the maximum of the
// gradient across the line is found within a band and placed to a fraction of a pixel by a
// parabola through the three samples at the peak; those edge points are undistorted
// (Camera::pixelToCameraDirection) and a straight line is fitted to them by total least
// squares in normalised camera coordinates, with points beyond 3 robust sigmas dropped. The
// fit is repeated with the band following the fitted line through the lens (so a line that
// distortion bends is still tracked). The segment's extent is the longest run of edge points
// with gaps of at most max_gap_px.
//
// Units and frames: pixels with the Camera convention ((0,0) the centre of the top-left
// pixel), distorted as in the image; "normalised" = undistorted x/z, y/z in the camera frame.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "vdbscan/geometry/camera.h"
#include "vdbscan/laser/laser_camera.h"

namespace vdbscan {

struct ImageLineOptions {
  double canny_low = 40, canny_high = 120;  ///< Canny hysteresis thresholds (grey levels)
  int hough_votes = 60;                     ///< fewest edge pixels on a Hough line
  double hough_theta_deg = 0.5;             ///< Hough angle step
  int max_candidates = 60;                  ///< strongest Hough lines refined
  double band_px = 3.0;                     ///< half width of the search band across the line
  double min_gradient = 10.0;               ///< grey levels per pixel at an edge point
  double min_length_px = 30.0;              ///< shortest segment kept
  double max_gap_px = 4.0;                  ///< longest gap inside a segment
  int passes = 3;                           ///< refinement passes
  void validate() const;                    ///< InputError naming the bad field
};

struct ImageLine {
  /// a x + b y + c = 0 for normalised (undistorted) points, a^2 + b^2 = 1.
  Eigen::Vector3d line_normalised = Eigen::Vector3d::Zero();
  /// The segment's ends, normalised and in (distorted) pixels.
  Eigen::Vector2d start_normalised = Eigen::Vector2d::Zero(), end_normalised = Eigen::Vector2d::Zero();
  Eigen::Vector2d start_px = Eigen::Vector2d::Zero(), end_px = Eigen::Vector2d::Zero();
  int edge_points = 0;
  double rms_px = 0;  ///< RMS distance of the edge points to the line, in pixels (normalised x fx)
  double lengthPx() const { return (end_px - start_px).norm(); }
  /// The plane through the camera centre and this line (no laser points yet).
  PlaneConstraint plane() const;
};

/// Lines in an 8-bit grey (or colour, converted) image taken by `camera` (its intrinsics and
/// distortion; the pose is not used). Ordered by number of edge points, most first;
/// duplicates (the same line found twice) removed.
std::vector<ImageLine> detectImageLines(const cv::Mat& image, const Camera& camera,
                                        const ImageLineOptions& options = {});

/// Refines one line given roughly (two pixel points on it, distorted image): the step the
/// detector runs on each Hough candidate. False when fewer than min_length_px of edge points
/// are found.
bool refineImageLine(const cv::Mat& grey, const Camera& camera, const Eigen::Vector2d& a_px,
                     const Eigen::Vector2d& b_px, const ImageLineOptions& options, ImageLine* line);

/// Draws the lines (segments in pixels; the bent image of each fitted line, sampled) on a copy
/// of `image` (8-bit BGR result).
cv::Mat drawImageLines(const cv::Mat& image, const Camera& camera, const std::vector<ImageLine>& lines);

}  // namespace vdbscan
