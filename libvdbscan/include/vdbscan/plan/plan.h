// Next-best-view planning over a fused workspace (docs/range-scans.md, "Planning"; Reed & Allen,
// "3-D Modeling from Range Imagery: An Incremental Method with a Planning Component", 1999).
//
// Targets are the occlusion-tagged faces of the fusion's tagged mesh (fusion/fusion.h: its tags,
// never re-derived here), clustered into patches by a grid of `cluster_voxels` cells and by the
// dominant axis of their normal; each patch has an area, an area-weighted centroid and normal.
// A candidate sensor position sees a patch when
//   - imaging: its distance to the patch is in [standoff_min, standoff_max], the angle between
//     the patch normal and the direction to the sensor is at most `breakdown_deg`, and the patch
//     is within the sensor's field of view (a cone of `fov_deg` around its axis, which points at
//     the centre of the working box);
//   - occlusion: the ray from the patch (lifted 0.75 voxel off the surface) to the sensor is not
//     blocked by the workspace (geometry/ray_march.h; the solid blocks, Unknown space optionally
//     transparent);
//   - placement: the sensor is on the placement (a sphere, a turntable ring with elevation
//     limits, or a user list) and not inside the solid.
// Cost model: rays are marched once per patch over a latitude-longitude table of directions
// (`direction_bins` x 2 `direction_bins` cells, only those within the breakdown angle); a
// candidate reads the cell of its direction. Rays: patches x front-facing cells, independent of
// the number of candidates; scoring: candidates x patches lookups.
// Views are ranked greedily: each next view maximises the area of the patches no earlier ranked
// view sees (its predicted gain), or with PlanScore::Density that area weighted by the sample
// density the view would give each patch. A patch no admissible candidate sees is unreachable
// and is listed by name and area.
#pragma once

#include <openvdb/openvdb.h>

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/fusion/fusion.h"

namespace vdbscan {

/// What Unknown space does to a visibility ray.
enum class UnknownSpace : std::uint8_t {
  Blocks,      ///< the whole solid blocks (conservative: unseen space may hold matter)
  Transparent  ///< only Occupied voxels (holding a range return) block
};

/// Where the sensor may be placed.
enum class Placement : std::uint8_t {
  Sphere,  ///< `candidates` positions on a sphere of `radius` around the box centre (Fibonacci)
  Ring,    ///< a turntable ring: `candidates` azimuths on each of `ring_levels` elevations
  Poses,   ///< the user's `positions`
  Mask     ///< the centres of the active voxels of `placement_mask` (a grid of allowed positions)
};

/// What a view is ranked by.
enum class PlanScore : std::uint8_t {
  Area,    ///< the area of the patches it sees
  Density  ///< that area weighted by sampleDensityWeight (expected samples, not just area)
};

template <>
struct EnumNames<PlanScore> {
  static constexpr const char* what = "plan score";
  static constexpr std::pair<PlanScore, const char*> table[] = {{PlanScore::Area, "area"},
                                                                {PlanScore::Density, "density"}};
};

template <>
struct EnumNames<UnknownSpace> {
  static constexpr const char* what = "unknown-space rule";
  static constexpr std::pair<UnknownSpace, const char*> table[] = {
      {UnknownSpace::Blocks, "blocks"}, {UnknownSpace::Transparent, "transparent"}};
};

template <>
struct EnumNames<Placement> {
  static constexpr const char* what = "placement";
  static constexpr std::pair<Placement, const char*> table[] = {{Placement::Sphere, "sphere"},
                                                                {Placement::Ring, "ring"},
                                                                {Placement::Poses, "poses"},
                                                                {Placement::Mask, "mask"}};
};

struct PlanTarget;

struct PlanOptions {
  /// Imaging constraints. Standoff in world units; standoff_max 0 = no upper limit.
  double standoff_min = 0;
  double standoff_max = 0;
  double breakdown_deg = 70;  ///< largest angle between patch normal and view ray, (0, 90)
  double fov_deg = 40;        ///< full angle of the sensor's viewing cone, (0, 180)
  UnknownSpace unknown = UnknownSpace::Blocks;
  /// Placement. Elevations in degrees above the box centre's horizontal plane (world z up).
  Placement placement = Placement::Sphere;
  int candidates = 256;  ///< sphere points, or azimuths per ring level; >= 1
  /// Distance of sphere and ring positions from the box centre, world units; 0 = the distance
  /// at which the box's bounding sphere fills the field of view.
  double radius = 0;
  double elevation_min_deg = -90, elevation_max_deg = 90;
  int ring_levels = 1;                     ///< ring elevations, evenly in [min, max] (1: their mean)
  std::vector<Eigen::Vector3d> positions;  ///< Placement::Poses, world units
  /// Placement::Mask: the allowed sensor positions as the active voxels of a grid (its own
  /// transform, world units), e.g. the reachable space of an arm; at most 1,000,000 voxels.
  openvdb::BoolGrid::ConstPtr placement_mask;
  /// The plan volume (Reed & Allen): the visible target area from every position of a cubic
  /// grid of this many cells per side over the placement region (the cube that holds the
  /// candidates and the working box), sensor aimed at the box centre under the same
  /// constraints; PlanResult::plan_volume. 0 = not computed; else 2..512.
  int plan_volume_cells = 0;
  /// Also one plan volume per named target ("target_007": the positions that see that patch,
  /// value its scored area), PlanResult::target_plan_volumes; needs plan_volume_cells > 0.
  std::vector<std::string> plan_volume_targets;
  PlanScore score = PlanScore::Area;
  /// Targets: cluster cell edge in voxels (> 0); direction table resolution (>= 4).
  double cluster_voxels = 4;
  int direction_bins = 32;
  int views = 5;  ///< ranked views to return, >= 1
  /// Optional: patches for which it returns true are left out of the plan (counted in
  /// PlanSummary::skipped), e.g. those an earlier scan of the acquisition loop already read
  /// without resolving them (the surface there is too sparse or grazing to be tagged imaged).
  std::function<bool(const PlanTarget&)> skip_target;
  Parallelism parallelism;
  /// Throws InputError naming the bad field.
  void validate() const;
  nlohmann::json toJson() const;
};

/// A clustered occlusion patch.
struct PlanTarget {
  std::string name;  ///< "target_000"...
  double area = 0;   ///< world units^2
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit, outward (towards free space)
  int faces = 0;
  int seen_by = 0;  ///< admissible candidates that see it
};

/// A ranked view.
struct PlannedView {
  int rank = 0;       ///< 1 = best
  int candidate = 0;  ///< index into the candidates
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d look_at = Eigen::Vector3d::Zero();
  double predicted_gain = 0;  ///< area of the patches it sees that no better-ranked view sees
  double score = 0;           ///< what it was ranked by: predicted_gain, or its density-weighted value
  double visible_area = 0;    ///< area of all patches it sees
  std::vector<int> targets;   ///< indices of the patches it sees
};

struct PlanResult {
  std::vector<PlanTarget> targets;
  std::vector<PlannedView> views;
  std::vector<int> unreachable;  ///< indices of the patches no admissible candidate sees
  std::vector<Eigen::Vector3d> candidates;
  std::vector<bool> admissible;                       ///< per candidate: placement constraints hold
  Eigen::Vector3d look_at = Eigen::Vector3d::Zero();  ///< every sensor's aim: the box centre
  double radius = 0;                                  ///< of the sphere and ring, as used
  /// PlanOptions::plan_volume_cells > 0: a float grid "plan_volume", value = visible target
  /// area (world units^2) from a sensor at the voxel centre; active where it sees any target
  /// and is outside the solid. Its own transform (cubic voxels over the placement region).
  openvdb::FloatGrid::Ptr plan_volume;
  /// PlanOptions::plan_volume_targets, in that order: grids "plan_volume_<target name>" on the
  /// plan volume's transform, active where a sensor sees that target, value its scored area.
  std::vector<openvdb::FloatGrid::Ptr> target_plan_volumes;
  /// The views.json document: ranked views, gains, targets, unreachable targets.
  nlohmann::json toJson() const;
};

struct PlanSummary {
  std::size_t targets = 0, skipped = 0, unreachable = 0, candidates = 0, admissible = 0;
  double target_area = 0, unreachable_area = 0, planned_gain = 0;  ///< world units^2
  std::uint64_t rays = 0, lookups = 0;
  double seconds = 0, march_seconds = 0, score_seconds = 0;
  std::string briefReport() const;
  nlohmann::json toJson() const;
};

/// The blocking grid of the visibility rays: the solid (UnknownSpace::Blocks) or its Occupied
/// voxels (Transparent), with the solid's transform.
openvdb::BoolGrid::Ptr blockingGrid(const openvdb::BoolGrid& solid, const openvdb::Int32Grid& labels,
                                    UnknownSpace unknown);

/// The sample-density weight of a patch seen from `position`: the samples a pinhole sensor puts
/// on it per unit area, relative to a head-on view from `reference_distance`:
/// cos(angle between normal and view ray) * (reference_distance / distance)^2.
double sampleDensityWeight(const PlanTarget& target, const Eigen::Vector3d& position,
                           double reference_distance);

/// The automatic placement radius: the distance at which a sphere of `half_diagonal` fills a
/// viewing cone of full angle `fov_deg`.
double placementRadius(double half_diagonal, double fov_deg);

/// The imaging constraints of a sensor at `position` aimed at `look_at` for one patch
/// (standoff, breakdown angle, field of view; not occlusion). Returns false when one fails,
/// else the unit direction from the patch to the sensor in `direction` (nullable).
bool withinImagingConstraints(const PlanTarget& target, const Eigen::Vector3d& position,
                              const Eigen::Vector3d& look_at, const PlanOptions& options,
                              Eigen::Vector3d* direction = nullptr);

/// The occlusion-tagged faces of `tagged` (labels = SurfaceTag) clustered into patches, sorted
/// by cell. `cell` is the cluster edge in world units.
std::vector<PlanTarget> occlusionTargets(const Mesh& tagged, double cell);

/// Plans views of `workspace` (solid, labels and the tagged mesh; an empty mesh is made from
/// the solid and labels by meshTaggedSolid, faces of Occupied voxels imaged). InputError for
/// invalid options or a workspace without solid or labels; Cancelled when `progress` asks.
PlanResult planViews(const FusionResult& workspace, const PlanOptions& options = {},
                     PlanSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
