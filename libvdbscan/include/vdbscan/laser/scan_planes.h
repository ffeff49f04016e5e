// Planes in a 3-D laser scan (an unordered point file): sequential RANSAC with locally sampled
// triples, each plane kept as its largest connected patch and refitted by total least squares.
// Used by laser_board.h to find the board in point-file scans without a guess.
//
// Units: the scan's (mm for the simulated scans, whatever the file holds otherwise); `distance`
// and `cell` are in the same unit. Planes are n . x + offset = 0 with |n| = 1 and the normal
// pointing towards the scanner origin (offset >= 0).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace vdbscan {

struct ScanPlaneOptions {
  /// Points within this distance of a plane are its inliers (about 3 range-noise sigmas), > 0.
  double distance = 10.0;
  /// Side of the cells that decide connectivity and the neighbourhood of the sampled triples
  /// (triples are drawn from the 3x3x3 cells around a random point), > 0. A plane is the largest
  /// set of its inliers connected through face-, edge- or corner-adjacent cells.
  double cell = 30.0;
  int min_points = 50;      ///< a patch with fewer points ends the search, >= 3
  int max_planes = 24;      ///< planes to extract at most, >= 1
  int samples = 300;        ///< RANSAC triples per plane, >= 1
  int score_points = 4000;  ///< inliers of a triple are counted on this many remaining points, >= 100
  std::uint32_t seed = 1;   ///< the result is deterministic for a given seed
  void validate() const;    ///< InputError naming the bad field
};

struct ScanPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit, towards the scanner origin
  double offset = 0;                                  ///< n . x + offset = 0, >= 0
  std::vector<int> points;                            ///< indices into the scan's points
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  /// Extent of the patch along its two in-plane principal axes (largest first), and the
  /// point-to-plane RMS of its points.
  double extent_major = 0, extent_minor = 0;
  double rms = 0;
};

/// The planar patches of `points`, largest first as extracted (each point in at most one).
/// Stops after options.max_planes, or when the best triple's largest connected patch has fewer
/// than options.min_points points. Collinear triples are skipped; a scan whose points are all
/// in one plane (a 2-D scanner's) gives that one plane.
std::vector<ScanPlane> findScanPlanes(const std::vector<Eigen::Vector3d>& points,
                                      const ScanPlaneOptions& options = {});

}  // namespace vdbscan
