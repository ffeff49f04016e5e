// Range scans on disk (docs/range-scans.md, "Inputs"): depth images (16-bit PNG with a scale,
// PFM and OpenEXR float), PLY point clouds with their sensor poses, and the folder layouts
// users already have for real depth sequences.
//
//   3DMatch / 7-Scenes   SCENE/camera-intrinsics.txt (3x3 K) and SCENE/seq-NN/ with
//                        frame-NNNNNN.depth.png (16-bit, millimetres by default) and
//                        frame-NNNNNN.pose.txt (4x4 camera-to-world); colour frames beside
//                        them are ignored. Sequences are read in name order; a folder holding
//                        frames directly (one sequence) works too. frame-NNNNNN.depth.pfm
//                        or frame-NNNNNN.depth.exr (float, world units) may stand for the PNG. vdbscan's
//                        extension: SCENE/camera-distortion.txt, k1 k2 p1 p2 k3 (OpenCV order).
//   TUM RGB-D            SEQ/depth/TIMESTAMP.png (16-bit, 1/5000 m), SEQ/groundtruth.txt
//                        ("timestamp tx ty tz qx qy qz qw", camera-to-world), each depth frame
//                        paired with the pose of the nearest timestamp (frames without one
//                        within max_time_difference are skipped, as TUM's associate.py does);
//                        intrinsics from SEQ/camera-intrinsics.txt when present, else TUM's
//                        default (fx = fy = 525, cx = 319.5, cy = 239.5).
//   PLY point clouds     FOLDER/cloud-NNNNNN.ply (vertex x y z, any numeric PLY type, in the
//                        sensor frame, or the world frame with RangeReadOptions::cloud_frame;
//                        other properties and faces ignored) with
//                        FOLDER/cloud-NNNNNN.pose.txt (4x4 sensor-to-world, as 3DMatch's
//                        poses; the sensor origin is its translation). Each cloud becomes one
//                        depth image of a virtual pinhole camera at the sensor origin
//                        (depthImageFromCloud).
//   stripe scans         FOLDER/stripe-scanner.txt ("columns first_angle_deg angle_step_deg
//                        pitch": the fan and the spacing of the stripe positions, world units),
//                        FOLDER/stripe-NNNNNN.range.pfm (rows = stripe positions, columns = fan
//                        angles; distance along the ray, world units; 0 or +inf = no return)
//                        with FOLDER/stripe-NNNNNN.pose.txt (4x4 sensor-to-world).
//   line scans           FOLDER/line-scanner.txt (the same four numbers, the last the profile
//                        thickness), FOLDER/line-NNNNNN.range.pfm (rows = profiles) with
//                        FOLDER/line-NNNNNN.poses.txt: one line per profile, 12 numbers, the
//                        3x4 profile-to-world [R | t] row by row (a turntable's or an arm's).
//
// Errors: InputError naming the file for a malformed one (not a 16-bit single-channel PNG, a
// size other than the first frame's, a pose that is not a rigid motion, a missing pose file,
// NaN or negative depth), IoError when a file cannot be read or written.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/geometry/range_sensor.h"

namespace vdbscan {

/// A 16-bit single-channel PNG as depth in world units: value / scale (scale 1000: millimetres
/// in the file, metres in the world); 0 stays "no return". Sets width and height.
std::vector<float> readDepthPng(const std::string& path, double scale, int* width, int* height);
/// Writes `depth` (width x height, world units) as a 16-bit PNG of round(depth * scale),
/// atomically. InputError when a reading does not fit in 16 bits at that scale.
void writeDepthPng(const std::string& path, const std::vector<float>& depth, int width, int height,
                   double scale);
/// A single-channel PFM ("Pf", either byte order, rows stored bottom to top) as depth in world
/// units; +infinity (the usual "no data") becomes 0 = no return. Sets width and height.
std::vector<float> readPfmDepth(const std::string& path, int* width, int* height);
/// Writes a single-channel little-endian PFM, atomically.
void writePfmDepth(const std::string& path, const std::vector<float>& depth, int width, int height);

/// A single-channel float OpenEXR image (half or float; OpenCV's reader, OpenEXR enabled for
/// this process: OPENCV_IO_ENABLE_OPENEXR=1 is set unless the environment sets it) as depth in
/// world units; +infinity and 0 are no return. Sets width and height. InputError naming the
/// file for an image that is not single-channel float, or when OpenCV cannot decode it.
std::vector<float> readExrDepth(const std::string& path, int* width, int* height);
/// Writes a single-channel 32-bit float OpenEXR, atomically.
void writeExrDepth(const std::string& path, const std::vector<float>& depth, int width, int height);

/// The frame of a PLY cloud's points.
enum class CloudFrame : std::uint8_t { Sensor, World };

template <>
struct EnumNames<CloudFrame> {
  static constexpr const char* what = "cloud frame";
  static constexpr std::pair<CloudFrame, const char*> table[] = {{CloudFrame::Sensor, "sensor"},
                                                                 {CloudFrame::World, "world"}};
};

struct RangeReadOptions {
  /// PNG values per world unit; 0 = the layout's (3DMatch 1000, TUM 5000).
  double depth_scale = 0;
  /// TUM: largest gap between a depth frame and its pose, seconds.
  double max_time_difference = 0.02;
  /// PLY clouds: the frame their points are in; World: each cloud is moved into its sensor's
  /// frame by the inverse of its pose first (the pose still gives the sensor origin).
  CloudFrame cloud_frame = CloudFrame::Sensor;
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// What readRangeScans() found.
struct RangeSequence {
  std::string layout;              ///< "3dmatch", "tum", "ply", "stripe" or "line"
  std::vector<DepthImage> scans;   ///< named by their depth file's path
  std::vector<std::string> files;  ///< every file read
  int skipped_without_pose = 0;    ///< TUM frames with no pose close enough
};

/// A point cloud seen from one sensor origin as the depth image of a virtual pinhole camera at
/// that origin: its optical axis is the mean direction of the points, its pixels are square in
/// the tangent plane with an edge of 1.25 times the median angular spacing of the points
/// (nearest neighbour in the tangent plane, over up to 4096 sampled points; capped so that
/// the image has at most 4096 pixels a side), and the image just covers the points. Each
/// pixel keeps the nearest return (smallest camera z) of the points in it; pixels without a
/// point are "no return". `points_in_sensor` are in the sensor frame, `world_from_sensor`
/// places the sensor. What is lost: the points' exact directions (a reading stands for its
/// whole pixel, as a depth camera's does) and the farther points sharing a pixel.
/// InputError naming `name` when the cloud is empty, a point is not finite or lies at the
/// origin, or the points spread more than 70 degrees from their mean direction (one pinhole
/// image cannot hold them: split the scan).
DepthImage depthImageFromCloud(const std::vector<Eigen::Vector3d>& points_in_sensor,
                               const Eigen::Isometry3d& world_from_sensor, const std::string& name);

/// The returns of a depth image as points in its camera frame (pixel centres, distortion
/// removed), the inverse of depthImageFromCloud up to its pixel grid.
std::vector<Eigen::Vector3d> cloudFromDepthImage(const DepthImage& image);

/// Writes `scans` in the PLY point-cloud layout: FOLDER/cloud-NNNNNN.ply (binary, float
/// x y z of the returns in the camera frame) and FOLDER/cloud-NNNNNN.pose.txt (4x4
/// camera-to-world), atomically. Returns the files written.
std::vector<std::string> writePlyCloudScene(const std::string& folder, const std::vector<DepthImage>& scans);

/// Reads a 3DMatch scene (or sequence) folder, a TUM sequence folder or a PLY point-cloud
/// folder (see the file comment).
RangeSequence readRangeScans(const std::string& folder, const RangeReadOptions& options = {});

/// Writes stripe or line scans (all of one model and one fan geometry) in their layout (see
/// the file comment), atomically. Returns the files written. InputError for depth-camera
/// scans or scans that differ in model or fan.
std::vector<std::string> writeFanScene(const std::string& folder, const std::vector<DepthImage>& scans);

/// Writes `scans` (one sequence, all with the same intrinsics) in the 3DMatch layout:
/// FOLDER/camera-intrinsics.txt, FOLDER/camera-distortion.txt when the lens is distorted, and
/// FOLDER/seq-01/frame-NNNNNN.depth.png (depth * depth_scale) with frame-NNNNNN.pose.txt.
/// Returns the files written. InputError when the scans differ in intrinsics.
std::vector<std::string> write3DMatchScene(const std::string& folder, const std::vector<DepthImage>& scans,
                                           double depth_scale = 1000);

}  // namespace vdbscan
