// The visual hull (Laurentini 1994): masks + cameras -> the "solid" grid, carved by the
// sparse engine (carve/carving_engine.h) with silhouette evidence; the working
// volume given or found from the cameras; and the reprojection of a solid into the views,
// which the IoU checks and the reconstruct report use (docs/turntable.md).
#pragma once

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

struct VisualHullOptions {
  /// Voxels along the longest axis of the working box (cubic voxels); used when voxel_size
  /// is 0. >= 1.
  int resolution = 128;
  /// Voxel edge in world units (cubic voxels); > 0 overrides `resolution`.
  double voxel_size = 0;
  /// Working box in world units; empty (the default) = found from the silhouettes and the
  /// cameras (docs/turntable.md, "The working volume"): starting from the bounding box of the
  /// intersection of the view frusta grown by `frustum_growth` (or, when the frusta have no
  /// common part, a cube around the cameras), a coarse conservative hull (`coarse_resolution`,
  /// footprint test) is carved, its voxels that fewer than half the views (or the minimum
  /// below, when larger) can see are dropped, and the box becomes their bounding box padded by one coarse
  /// voxel; a side the kept voxels touch is pushed out instead, and the search repeats until the box holds
  /// them with room to spare and stops shrinking. Every voxel that the silhouettes cannot
  /// exclude and that enough views see is inside it (so the hull does not touch it).
  Eigen::AlignedBox3d box;
  double frustum_growth = 0.25;  ///< fraction of the frustum box's extent added on each side
  int coarse_resolution = 64;    ///< >= 4
  /// A kept voxel must be seen by at least ceil(min_view_fraction x views) views (the carving
  /// rule's `min_views` when that is larger): space only some views see is not constrained by
  /// the others and would stay as stray pieces (on the Middlebury dino, a quarter leaves
  /// strays 7 cm out). In [0, 1]; 0 = the classic rule (no minimum).
  double min_view_fraction = 0.5;
  /// Pieces of the hull (its face-connected components) that the views do not agree on are
  /// dropped: a piece seen (a voxel centre inside the image, in front of the camera) by fewer
  /// than stray_view_fraction x the views that see the best-seen piece. These are the far
  /// continuations of silhouette cones beyond the object, which only the few views facing
  /// them see, inside each of their silhouettes (8 views in a ring leave 8 such pieces around
  /// a sphere, each seen by 4 views, the sphere by all 8). A part of the object seen by most views
  /// stays, also when it leaves some images. In [0, 1]; 0 keeps every piece.
  double stray_view_fraction = 0.75;
  /// When the hull touches an automatic working box, the touching sides are pushed out by half
  /// the box's extent and the hull is carved again, at most this many times (>= 0). A given box
  /// is never changed: touching it is reported.
  int max_box_growths = 3;
  /// Engine options (voxel test, min views...). Voxel-centre test by default: the classic
  /// visual hull, which reprojects onto the masks to within a pixel; Footprint is the
  /// conservative choice (never carves a voxel any part of which projects onto an object
  /// pixel) but grows the hull by about a voxel footprint plus a pixel. Its `parallelism` is
  /// not used: the one below applies to every carving run of the hull.
  CarveOptions carve{VoxelTest::Centre};
  /// The support plane (carve/support_plane.h): everything where signedDistance < 0 is empty.
  /// None (the default): no plane.
  std::optional<Plane> support_plane;
  /// Threads of the working-box search and the carving; Parallelism{1} gives the identical grid.
  Parallelism parallelism;

  /// Throws InputError naming the bad field and its value ("visual hull: ...").
  void validate() const;
};

struct VisualHullSummary {
  CarveSummary carve;
  Eigen::AlignedBox3d box;    ///< working box used, world units
  std::string box_source;     ///< "given" or "cameras"
  openvdb::Vec3d voxel_size;  ///< world units per axis
  openvdb::Coord resolution;  ///< voxels per axis
  int views = 0;
  int min_views = 0;         ///< views that must see a kept voxel (the effective minimum)
  int box_passes = 0;        ///< coarse hulls carved to find the working box (0 when given)
  int box_growths = 0;       ///< times the hull touched the automatic box and was carved again
  bool touches_box = false;  ///< the final hull reaches a side of the working box (may be cut)
  int pieces = 0;            ///< face-connected components of the hull kept
  /// Pieces dropped by stray_view_fraction, in any carve of the hull (also those that a
  /// later, tighter box no longer holds), and their volume, world units^3.
  int stray_pieces = 0;
  double stray_volume = 0;
  int stray_most_views = 0;           ///< the most views any dropped piece is seen by
  int best_piece_views = 0;           ///< views that see the best-seen piece
  std::vector<std::string> warnings;  ///< what a user must know to trust the hull
  double volume = 0;                  ///< kept voxels x voxel volume, world units^3
  double seconds = 0;                 ///< wall time including the working-box search

  /// "hull of 15 views: 533882 voxels kept of 2097152 (128x128x128, voxel 0.0005), 0.02 s", and
  /// "; dropped 8 stray piece(s) of volume 1.2e-06 seen by at most 4 of the 8 views (the
  /// object: 8)" when there are.
  std::string briefReport() const;
  /// The engine's figures (CarveSummary::toJson) and views, resolution, voxel_size, volume,
  /// box (min and max corners), box_source, min_views, box_passes, box_growths, touches_box,
  /// pieces, stray_pieces, stray_volume, stray_most_views, best_piece_views, warnings, seconds.
  nlohmann::json toJson() const;
};

/// Carves the visual hull of `masks` (CV_8UC1, non-zero = object, one per camera, of the
/// camera's image size): a BoolGrid named "solid" (active = may be occupied) with the working
/// volume's transform; the caller registers it where it keeps its grids. InputError on zero
/// views, mismatched counts or sizes, empty masks, invalid options, or a working box that the
/// cameras do not bound (e.g. a single view without a box); Cancelled when `progress` asks.
openvdb::BoolGrid::Ptr visualHull(const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                                  const VisualHullOptions& options = {}, VisualHullSummary* summary = nullptr,
                                  Progress* progress = nullptr);

/// The bounding box (world) of the intersection of the cameras' viewing frusta, closed by a
/// cube around the camera centres (four times their spread) when the frusta alone are
/// unbounded. InputError when the frusta do not intersect or there are fewer than 2 cameras.
Eigen::AlignedBox3d frustumIntersectionBox(const CameraSet& cameras);

/// How a solid is drawn into a view.
enum class ReprojectMode {
  Footprint,  ///< a pixel is set when its centre's ray hits an active voxel's cube (exact)
  Centre      ///< a pixel is set when an active voxel's centre rounds to it
};

template <>
struct EnumNames<ReprojectMode> {
  static constexpr const char* what = "reprojection mode";
  static constexpr std::pair<ReprojectMode, const char*> table[] = {{ReprojectMode::Footprint, "footprint"},
                                                                    {ReprojectMode::Centre, "centre"}};
};

struct ReprojectOptions {
  ReprojectMode mode = ReprojectMode::Footprint;
  Parallelism parallelism;  ///< threads, over views
  void validate() const {}  ///< every value is valid
};

/// One mask per camera (CV_8UC1, 255 = covered) of the solid's active voxels (tiles
/// included) seen through the camera. Only voxels with an inactive 6-neighbour are drawn
/// in Footprint mode (they cover the solid's outline). Parallel over views; Cancelled when
/// `progress` asks (checked between views).
std::vector<cv::Mat> reprojectSolid(const openvdb::BoolGrid& solid, const CameraSet& cameras,
                                    const ReprojectOptions& options = {}, Progress* progress = nullptr);

/// Intersection over union of the non-zero pixels of two masks of the same size (1 when both
/// are empty). InputError on a size mismatch.
double maskIoU(const cv::Mat& a, const cv::Mat& b);

}  // namespace vdbscan
