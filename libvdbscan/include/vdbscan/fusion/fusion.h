// Occlusion-labelled fusion of range images on the carving engine (docs/range-scans.md; Reed &
// Allen, "3-D Modeling from Range Imagery: An Incremental Method with a Planning Component",
// 1999).
//
// The model starts as the working volume and is intersected with each scan's solid (the
// imaged surface swept away from the sensor: RangeEvidence) by the carving engine, one scan at
// a time, each carving inside the previous result (CarveVolume::seed): nothing any scan has not
// proved empty is ever carved, and a scan added twice changes nothing. Then
//   - labels: per voxel of the working volume Free (carved), Occupied (in the solid and
//     holding a range return of some scan) or Unknown (the rest of the solid: occluded or
//     unseen);
//   - surface tags: the solid's boundary meshed by dual marching cubes, each face tagged
//     Imaged when a reading of some scan, at one of the 3 x 3 pixels around the projection of
//     the face's centroid, is a point within `tag_tolerance` voxels of that centroid (a
//     sensor saw the surface there: an imaged face is never farther than that from a
//     measured point), Occlusion otherwise (it bounds space no sensor has seen). Scans of an
//     earlier run (addScans) count through their Occupied voxels: a face whose solid voxel is
//     Occupied by them is Imaged.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/fusion/range_evidence.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/range_sensor.h"

namespace vdbscan {

/// Values of the labels grid (Int32Grid "labels"); its background (outside the working
/// volume) is Unknown, every voxel of the working volume is active.
enum class SpaceLabel : std::int32_t { Unknown = 0, Free = 1, Occupied = 2 };
/// Face labels of the fused mesh (PLY face property `label`).
enum class SurfaceTag : std::int32_t { Occlusion = 0, Imaged = 1 };

template <>
struct EnumNames<SurfaceTag> {
  static constexpr const char* what = "surface tag";
  static constexpr std::pair<SurfaceTag, const char*> table[] = {{SurfaceTag::Occlusion, "occlusion"},
                                                                 {SurfaceTag::Imaged, "imaged"}};
};

struct FusionOptions {
  /// Edge of the cubic voxels, world units; 0 = the working box's longest side / resolution.
  double voxel_size = 0;
  /// Voxels along the longest side of the working box when voxel_size = 0; 8..4096.
  int resolution = 128;
  /// Working box, world units; when empty (min > max on an axis, the default) the bounds of
  /// every return of every scan, grown by `padding` voxels on each side.
  openvdb::Vec3d box_min{1.0}, box_max{-1.0};
  double padding = 2;  ///< voxels, >= 0
  /// A face is Imaged when a reading lies within this many voxels of its centroid; > 0.
  double tag_tolerance = 1.0;
  RangeEvidenceOptions range;
  /// Mesh the result (tagged) and, with per_scan_areas, after each scan for its areas.
  bool mesh = true;
  bool per_scan_areas = true;
  Parallelism parallelism;
  /// Throws InputError naming the bad field.
  void validate() const;
  nlohmann::json toJson() const;
};

/// What adding one scan did.
struct FusionScanReport {
  std::string name;
  double seconds = 0;               ///< carving (and labelling) time of this scan
  std::size_t returns = 0;          ///< pixels with a reading
  std::uint64_t voxels_carved = 0;  ///< removed from the solid by this scan
  std::uint64_t kept_voxels = 0;    ///< solid after it
  double imaged_area = -1;          ///< of the fused surface after it, world units^2 (-1: not meshed)
  double occlusion_area = -1;
};

struct FusionSummary {
  std::vector<FusionScanReport> scans;
  double voxel_size = 0;
  openvdb::Vec3d box_min{0.0}, box_max{0.0};  ///< working box as used, world units
  std::uint64_t volume_voxels = 0;            ///< of the working volume
  std::uint64_t free_voxels = 0, occupied_voxels = 0, unknown_voxels = 0;
  double imaged_area = 0, occlusion_area = 0;  ///< of the final mesh, world units^2
  std::size_t faces = 0;
  double seconds = 0;
  std::string briefReport() const;
  nlohmann::json toJson() const;
};

struct FusionResult {
  openvdb::BoolGrid::Ptr solid;    ///< "solid": active = may be occupied
  openvdb::Int32Grid::Ptr labels;  ///< "labels": SpaceLabel per voxel of the working volume
  Mesh mesh;                       ///< the tagged surface (FusionOptions::mesh), labels = SurfaceTag
};

/// Fuses `scans` into a new working volume (see the file comment). InputError for invalid
/// options, no scans, a malformed scan (DepthImage::validate names it) or no return at all
/// with an automatic box; Cancelled when `progress` asks.
FusionResult fuseScans(const std::vector<DepthImage>& scans, const FusionOptions& options = {},
                       FusionSummary* summary = nullptr, Progress* progress = nullptr);

/// Adds `scans` to an earlier result (`previous.solid` and `previous.labels`, e.g. read back
/// from a workspace): carving goes on inside the solid, in the working volume of the labels;
/// earlier Occupied voxels stay Occupied while they stay in the solid. The voxel size and box
/// options are ignored.
FusionResult addScans(const FusionResult& previous, const std::vector<DepthImage>& scans,
                      const FusionOptions& options = {}, FusionSummary* summary = nullptr,
                      Progress* progress = nullptr);

/// The solid's boundary by dual marching cubes (the solid as a 0/1 field at iso 0.5, closed
/// against the background), quads, each face tagged as in the file comment by the readings of
/// `scans` (within `tolerance` world units, up to `range`'s max_range) and by the Occupied
/// voxels of `earlier` (nullable: the labels of an earlier run).
Mesh meshTaggedSolid(const openvdb::BoolGrid& solid, const std::vector<const DepthImage*>& scans,
                     double tolerance, const RangeEvidenceOptions& range = {},
                     openvdb::Int32Grid::ConstPtr earlier = nullptr, const Parallelism& parallelism = {},
                     Progress* progress = nullptr);

/// Area of the faces tagged `tag`, world units^2.
double taggedArea(const Mesh& mesh, SurfaceTag tag);

}  // namespace vdbscan
