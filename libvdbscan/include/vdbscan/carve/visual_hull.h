// The visual hull (Laurentini 1994): masks + cameras -> a workspace with the "solid" grid,
// carved by the sparse engine (carve/carving_engine.h) with silhouette evidence; the working
// volume given or found from the cameras; and the reprojection of a solid into the views,
// which the IoU checks and the reconstruct report use (docs/turntable.md).
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

struct VisualHullOptions {
  /// Voxels along the longest axis of the working box (cubic voxels); used when voxel_size
  /// is 0. >= 1.
  int resolution = 128;
  /// Voxel edge in world units (cubic voxels); > 0 overrides `resolution`.
  double voxel_size = 0;
  /// Working box in world units; empty (the default) = found from the cameras: the bounding
  /// box of the intersection of the view frusta, grown by `frustum_growth`, narrowed to the
  /// bounding box of a coarse hull (`coarse_resolution`, voxels seen by at least half the
  /// views), padded by one coarse voxel.
  Eigen::AlignedBox3d box;
  double frustum_growth = 0.25;  ///< fraction of the frustum box's extent added on each side
  int coarse_resolution = 64;    ///< >= 4
  /// Engine options (voxel test, min views...). Voxel-centre test by default: the classic
  /// visual hull, which reprojects onto the masks to within a pixel; Footprint is the
  /// conservative choice (never carves a voxel any part of which projects onto an object
  /// pixel) but grows the hull by about a voxel footprint plus a pixel.
  CarveOptions carve{VoxelTest::Centre};

  bool validate(std::string* why = nullptr) const;
};

struct VisualHullSummary {
  CarveSummary carve;
  Eigen::AlignedBox3d box;       ///< working box used, world units
  std::string box_source;        ///< "given" or "cameras"
  openvdb::Vec3d voxel_size;     ///< world units per axis
  openvdb::Coord resolution;     ///< voxels per axis
  int views = 0;
  double volume = 0;             ///< kept voxels x voxel volume, world units^3
  double seconds = 0;            ///< wall time including the working-box search
};

/// Carves the visual hull of `masks` (CV_8UC1, non-zero = object, one per camera, of the
/// camera's image size) into a new workspace: grid "solid" (BoolGrid, active = may be
/// occupied), the working volume's transform, metadata "provenance". InputError on zero
/// views, mismatched counts or sizes, empty masks, invalid options, or a working box that
/// the cameras do not bound (e.g. a single view without a box). Parallelism{1} gives the
/// identical grid.
Workspace visualHull(const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                     const VisualHullOptions& options = {}, VisualHullSummary* summary = nullptr,
                     const Parallelism& parallelism = {}, Progress* progress = nullptr);

/// The bounding box (world) of the intersection of the cameras' viewing frusta, closed by a
/// cube around the camera centres (four times their spread) when the frusta alone are
/// unbounded. InputError when the frusta do not intersect or there are fewer than 2 cameras.
Eigen::AlignedBox3d frustumIntersectionBox(const CameraSet& cameras);

/// How a solid is drawn into a view.
enum class ReprojectMode {
  Footprint,  ///< a pixel is set when its centre's ray hits an active voxel's cube (exact)
  Centre      ///< a pixel is set when an active voxel's centre rounds to it
};

/// One mask per camera (CV_8UC1, 255 = covered) of the solid's active voxels (tiles
/// included) seen through the camera. Only voxels with an inactive 6-neighbour are drawn
/// in Footprint mode (they cover the solid's outline). Parallel over views.
std::vector<cv::Mat> reprojectSolid(const openvdb::BoolGrid& solid, const CameraSet& cameras,
                                    ReprojectMode mode = ReprojectMode::Footprint,
                                    const Parallelism& parallelism = {});

/// Intersection over union of the non-zero pixels of two masks of the same size (1 when both
/// are empty). InputError on a size mismatch.
double maskIoU(const cv::Mat& a, const cv::Mat& b);

}  // namespace vdbscan
