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
// With FusionOptions::tsdf a weighted truncated signed distance (projective, along the pixel
// rays, as KinectFusion / VDBFusion) is integrated from the same scans in the same workspace,
// and the mesh is made from it where it is defined inside the solid (its zero crossing: a
// sub-voxel surface) and from the solid elsewhere; the solid stays the authority for what is
// empty (a carved voxel is outside whatever the TSDF says), and the mesh stays closed.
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
  /// Integrate a TSDF and mesh the imaged surfaces from it (see the file comment).
  bool tsdf = false;
  /// Truncation of the TSDF, voxels (>= 1): distances are clamped to +-truncation and a voxel
  /// farther than that behind a reading is not updated by it.
  double tsdf_truncation = 3;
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
  /// With FusionOptions::tsdf: "tsdf" (distance / truncation in [-1, 1], positive in front of
  /// the surface, background 1) and "tsdf_weight" (readings averaged into it; 0 = undefined).
  openvdb::FloatGrid::Ptr tsdf, tsdf_weight;
};

/// Fuses `scans` into a new working volume (see the file comment). InputError for invalid
/// options, no scans, a malformed scan (DepthImage::validate names it) or no return at all
/// with an automatic box; Cancelled when `progress` asks.
FusionResult fuseScans(const std::vector<DepthImage>& scans, const FusionOptions& options = {},
                       FusionSummary* summary = nullptr, Progress* progress = nullptr);

/// Adds `scans` to an earlier result (`previous.solid` and `previous.labels`, e.g. read back
/// from a workspace): carving goes on inside the solid, in the working volume of the labels;
/// earlier Occupied voxels stay Occupied while they stay in the solid. The voxel size and box
/// options are ignored. With FusionOptions::tsdf the scans are integrated into
/// `previous.tsdf` / `tsdf_weight` when given (both or neither), else into a new TSDF.
FusionResult addScans(const FusionResult& previous, const std::vector<DepthImage>& scans,
                      const FusionOptions& options = {}, FusionSummary* summary = nullptr,
                      Progress* progress = nullptr);

/// The solid's boundary by dual marching cubes (the solid as a 0/1 field at iso 0.5, closed
/// against the background), quads, each face tagged as in the file comment by the readings of
/// `scans` (within `tolerance` world units, up to `range`'s max_range) and by the Occupied
/// voxels of `earlier` (nullable: the labels of an earlier run). With `tsdf` and
/// `tsdf_weight` (both or neither) the field is surfaceField's.
Mesh meshTaggedSolid(const openvdb::BoolGrid& solid, const std::vector<const DepthImage*>& scans,
                     double tolerance, const RangeEvidenceOptions& range = {},
                     openvdb::Int32Grid::ConstPtr earlier = nullptr, const Parallelism& parallelism = {},
                     Progress* progress = nullptr, const openvdb::FloatGrid* tsdf = nullptr,
                     const openvdb::FloatGrid* tsdf_weight = nullptr);

/// The field the mesh is made from (iso 0.5, inside above): 1 on the solid's voxels, 0 off it
/// (the background), and 0.5 - 0.5 * tsdf on the solid's voxels where the weight is > 0.
openvdb::FloatGrid::Ptr surfaceField(const openvdb::BoolGrid& solid, const openvdb::FloatGrid* tsdf = nullptr,
                                     const openvdb::FloatGrid* tsdf_weight = nullptr);

/// Integrates one scan into a TSDF (`tsdf` background 1, `weight` background 0, both in the
/// index space of `xform`): every voxel of `box` within `truncation` (world units) of a return
/// along its ray gets the projective distance d(pixel) - z (camera z; d bilinear in the four
/// nearest readings when they lie within the truncation of each other, else the nearest),
/// divided by the truncation and clamped to 1, averaged in with weight 1 unless it is farther
/// than the truncation behind the reading. Voxels are updated independently: the result does
/// not depend on the thread count.
void integrateTsdf(const DepthImage& scan, const RangeEvidenceOptions& range, double truncation,
                   const openvdb::math::Transform& xform, const openvdb::CoordBBox& box,
                   openvdb::FloatTree& tsdf, openvdb::FloatTree& weight, const Parallelism& parallelism = {});

/// Area of the faces tagged `tag`, world units^2.
double taggedArea(const Mesh& mesh, SurfaceTag tag);

}  // namespace vdbscan
