// Files of the laser–camera calibration: laser scans (Hokuyo range logs, .xyz and PLY point
// files) and camera intrinsics in the Caltech (Bouguet) toolbox's text form.
//
// Units: whatever the file holds (mm for the Hokuyo logs of the TAPAS data); the laser frame
// of a 2-D scan has the scan plane z = 0 and the beam angle from +x towards +y.
// Errors: IoError when a file cannot be read, InputError naming the file and line when its
// content is not what the format says.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// The profile of one 2-D scan: beams (angle, range) in the scan plane (laser frame z = 0, angle
/// from +x towards +y, point r (cos theta, sin theta, 0)); a range of 0 is no return.
struct RangeProfile {
  std::string name;            ///< for messages ("000_hokuyo")
  std::vector<double> angles;  ///< radians, increasing
  std::vector<double> ranges;  ///< same length; 0 = no return
  int size() const { return static_cast<int>(ranges.size()); }
  /// r (cos theta, sin theta, 0) of beam i.
  Eigen::Vector3d point(int i) const;
  /// The point at a fractional beam index (angle and range interpolated linearly).
  Eigen::Vector3d pointAt(double index) const;
};

/// A Hokuyo range log: one range per line (blank lines ignored), beam i at angle
/// first_angle_deg + i * step_deg. The TAPAS logs hold 721 ranges in mm, 0 to 180 degrees in
/// 0.25 degree steps; 0 is no return.
RangeProfile readHokuyoLog(const std::string& path, double first_angle_deg = 0.0, double step_deg = 0.25);

/// Points of a 3-D scan: `.xyz` (x y z per line, further columns ignored, `#` comments) or
/// `.ply` (the vertices; faces, if any, are ignored).
std::vector<Eigen::Vector3d> readPointFile(const std::string& path);

/// Writes `points` as an `.xyz` file readPointFile() reads back (one "x y z" line per point,
/// 9 significant digits, so a round trip is exact to 1e-9 relative), atomically
/// (core/atomic_file.h). InputError for another extension than `.xyz`.
void writePointFile(const std::string& path, const std::vector<Eigen::Vector3d>& points);

/// One scan as the command line takes it: a Hokuyo `.log` (profile and its points) or a point
/// file (points only). InputError for another extension.
struct LaserScan {
  std::string path, name;               ///< name: base name without extension
  std::optional<RangeProfile> profile;  ///< for 2-D range logs
  std::vector<Eigen::Vector3d> points_in_laser;
};
LaserScan readLaserScan(const std::string& path);

/// Intrinsics from the Caltech camera calibration toolbox's text (as TAPAS' camera_intrinsics.txt):
///   K = [ fx 0 cx; 0 fy cy; 0 0 1 ];   kc = [ k1 ; k2 ; p1 ; p2 ; k3 ]';
/// (kc in OpenCV's order; fewer than five terms are padded with zeros). The image size is not
/// in the file: pass it. The pixel origin of the toolbox is (0,0) at the centre of the
/// top-left pixel only after its one-based offset is removed: `one_based` subtracts 1 from cx
/// and cy (the toolbox's own files are one-based; files exported for OpenCV are not).
Camera readBouguetIntrinsics(const std::string& path, int width, int height, bool one_based = false);

}  // namespace vdbscan
