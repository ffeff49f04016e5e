// Rigid (optionally uniformly scaled) registration of a point set to a target surface by the
// Iterative Closest Point method (Besl & McKay 1992), as the CT accuracy paper uses it: a
// robust ICP that drops far correspondences, similarly to least median of squares (Masuda &
// Yokoya 1995), after an optional coarse pre-alignment: by moments, or from any pose by a
// multi-start over the rotations of the moment frame scored by a trimmed residual.
//
// Frames: the source points are in the source frame, the target in the target frame; the
// result is `target_from_source` (x_target = s R x_source + t). Units: the target's world
// units for every distance and tolerance.
//
// Metrics (docs/inspection.md):
// - point-to-point: each step is the closed-form similarity of the matched pairs (Umeyama
//   1991; scale only with IcpOptions::estimate_scale);
// - point-to-plane (Chen & Medioni 1992): each step minimises the squared distances to the
//   tangent planes at the matched target points, linearised in the rotation about the
//   inliers' centroid (6 unknowns, 7 with scale), then re-orthonormalised exactly.
// Rejection, every iteration, on the point-to-point distance of each pair:
// - LeastMedian: keep pairs within `lmeds_k` robust standard deviations, sigma = 1.4826 x the
//   median distance (Rousseeuw & Leroy), so up to half the pairs may be outliers;
// - Trimmed: keep the `trim_fraction` closest pairs (Chetverikov et al. 2002);
// - None: keep every pair (within `max_distance` when set).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/termination.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

enum class IcpMetric { PointToPoint, PointToPlane };
enum class IcpRejection { None, Trimmed, LeastMedian };
enum class CoarseAlignment {
  None,     ///< start from IcpOptions::initial (identity when unset)
  Moments,  ///< centroids and principal axes, the 4 proper sign choices tried (see alignIcp)
  /// From any pose: the 24 rotations of the cube group about the moment frames, finer about an
  /// axis the moments leave undetermined, scored by a trimmed residual (see alignIcp)
  Global,
};

template <>
struct EnumNames<IcpMetric> {
  static constexpr const char* what = "ICP metric";
  static constexpr std::pair<IcpMetric, const char*> table[] = {{IcpMetric::PointToPlane, "point-to-plane"},
                                                                {IcpMetric::PointToPoint, "point-to-point"}};
};
template <>
struct EnumNames<IcpRejection> {
  static constexpr const char* what = "ICP rejection";
  static constexpr std::pair<IcpRejection, const char*> table[] = {
      {IcpRejection::LeastMedian, "lmeds"}, {IcpRejection::Trimmed, "trimmed"}, {IcpRejection::None, "none"}};
};
template <>
struct EnumNames<CoarseAlignment> {
  static constexpr const char* what = "coarse alignment";
  static constexpr std::pair<CoarseAlignment, const char*> table[] = {{CoarseAlignment::None, "none"},
                                                                      {CoarseAlignment::Moments, "moments"},
                                                                      {CoarseAlignment::Global, "global"}};
};

/// The surface points are registered to: a triangle mesh (exact closest points on its
/// triangles, inspect/closest_point.h; the normal is the triangle's) or a point cloud (nearest
/// point by a k-d tree, nanoflann; normals as given). Built once, queried by every iteration;
/// const queries are thread-safe.
class IcpTarget {
 public:
  /// Throws InputError when the mesh is invalid or has no faces.
  static IcpTarget fromMesh(const Mesh& mesh);
  /// `normals` empty (point-to-point only) or one unit normal per point. Throws InputError for
  /// no points or a normal count that does not match.
  static IcpTarget fromPoints(std::vector<Eigen::Vector3d> points, std::vector<Eigen::Vector3d> normals = {});
  ~IcpTarget();
  IcpTarget(IcpTarget&&) noexcept;
  IcpTarget& operator=(IcpTarget&&) noexcept;

  /// Nearest target point to `p`, its unit normal (zero when the target has none) and the
  /// squared distance. `hint` (optional, in/out): the triangle or point index of an earlier
  /// answer for a nearby query, or -1; its distance bounds the search, which makes the
  /// iterations after the first much cheaper. The answer is the nearest either way; for a mesh
  /// target it is the cold query's exactly, ties between equally near triangles included
  /// (tests/inspect/test_closest_point.cc); for a cloud, of equally near points possibly
  /// another. Receives the index of the answer. Only target points within `max_distance` are
  /// searched (a bounded search is much cheaper for a query far from the target); when there
  /// is none, `distance2` is +infinity, point and normal are zero and `hint` becomes -1.
  void nearest(const Eigen::Vector3d& p, Eigen::Vector3d* point, Eigen::Vector3d* normal, double* distance2,
               int* hint = nullptr, double max_distance = std::numeric_limits<double>::infinity()) const;
  bool hasNormals() const;
  /// A point-cloud target of about `n` points of this target's surface, with its normals: a
  /// mesh's spread in proportion to area (deterministic), a cloud's every k-th point (all of
  /// them when it has at most n). The coarse starts are scored against it: cheaper queries,
  /// close enough to rank starts.
  IcpTarget sampled(std::size_t n) const;
  /// Area-weighted (mesh) or point (cloud) centroid and covariance of the target surface.
  void moments(Eigen::Vector3d* centroid, Eigen::Matrix3d* covariance) const;
  Eigen::AlignedBox3d bounds() const;

  struct Impl;

 private:
  explicit IcpTarget(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct IcpOptions {
  IcpMetric metric = IcpMetric::PointToPlane;
  IcpRejection rejection = IcpRejection::LeastMedian;
  /// LeastMedian: pairs farther than lmeds_k * 1.4826 * median distance are dropped. > 0.
  double lmeds_k = 2.5;
  /// Trimmed: fraction of the pairs kept, the closest ones. In (0, 1].
  double trim_fraction = 0.9;
  /// Pairs farther than this are dropped before the rejection above; 0 = no limit. World units.
  double max_distance = 0;
  CoarseAlignment coarse = CoarseAlignment::None;
  /// Starting target_from_source when `coarse` is None (identity when unset); a rotation,
  /// translation and optional uniform scale. Setting it together with Moments or Global is an
  /// error.
  std::optional<Eigen::Affine3d> initial;
  /// Also estimate a uniform scale (data in other units, e.g. metres against millimetres).
  bool estimate_scale = false;
  int max_iterations = 100;  ///< > 0
  /// Converged when one step moves the source centroid less than this (world units; 0 = 1e-9
  /// of the target's bounding-box diagonal) and rotates by less than `rotation_tolerance_deg`
  /// (and changes the scale by less than 1e-9).
  double translation_tolerance = 0;
  double rotation_tolerance_deg = 1e-7;
  /// Register a deterministic stride subset of at most this many source points; 0 = all.
  std::size_t max_points = 0;
  Parallelism parallelism;  ///< correspondences in parallel; any thread count, same result

  /// Throws InputError naming the bad field.
  void validate() const;
};

struct IcpSummary {
  /// Converged: the last step moved less than the tolerances; IterationLimit: max_iterations
  /// steps were taken first.
  Termination termination = Termination::IterationLimit;
  std::string message;  ///< why it stopped, with the last step's size
  Eigen::Affine3d target_from_source = Eigen::Affine3d::Identity();
  double scale = 1.0;             ///< uniform scale inside target_from_source (1 without estimate_scale)
  int iterations = 0;             ///< steps of the final run (coarse candidates not counted)
  std::size_t source_points = 0;  ///< points registered (after max_points)
  std::size_t inliers = 0;        ///< pairs kept by the last rejection
  double rejection_distance = 0;  ///< the last rejection's distance limit (inf for None)
  double initial_rms = 0;         ///< RMS point-to-point distance of the kept pairs at the start
  /// At the result: RMS of the metric's residual (distance to the tangent plane for
  /// point-to-plane) and of the point-to-point distance, over the kept pairs.
  double final_rms = 0;
  double final_rms_distance = 0;
  /// Moments: which of the 4 sign choices won (0..3); Global: which of the candidates (0..23 the
  /// cube group, then the finer ones)
  int coarse_candidate = -1;
  int coarse_candidates = 0;  ///< Moments / Global: how many starts were tried
  double coarse_score = 0;    ///< the winner's trimmed RMS distance after its short run
  double seconds = 0;

  /// One line: iterations, termination, RMS before and after, inliers, scale.
  std::string briefReport() const;
  /// {termination, message, iterations, source_points, inliers, rejection_distance,
  /// initial_rms, final_rms, final_rms_distance, scale, rotation_deg (of target_from_source),
  /// target_from_source (4x4 rows), coarse_candidate, coarse_candidates, coarse_score, seconds}.
  nlohmann::json toJson() const;
};

/// Registers `source_points` (source frame) to `target`: coarse pre-alignment (Moments: for
/// each of the 4 proper rotations mapping the source's principal axes to the target's, a short
/// run of at most 8 iterations on at most 2000 points at the moments' scale; the one with the
/// lowest mean squared distance over its closest 80 % of pairs wins); Global: the same for each
/// of the 24 rotations of the cube group between the two moment frames, and, when two principal
/// moments of either side are within 20 % of each other (an axis the moments do not fix), also
/// for those composed with turns of 15 degrees about the well-defined axis (all three axes when
/// the moments are nearly isotropic), these extra starts prescreened by their trimmed residual
/// before the best 8 get a short run. Then ICP until converged or max_iterations. Returns target_from_source.
/// Throws InputError for invalid options, fewer than 6 source points, point-to-plane against a target without
/// normals, or when a step keeps too few pairs to fix a transform (the message says how many); Cancelled via
/// `progress`.
Eigen::Affine3d alignIcp(const std::vector<Eigen::Vector3d>& source_points, const IcpTarget& target,
                         const IcpOptions& options = {}, IcpSummary* summary = nullptr,
                         Progress* progress = nullptr);

/// Centroid and covariance of a point set (equal weights).
void pointMoments(const std::vector<Eigen::Vector3d>& points, Eigen::Vector3d* centroid,
                  Eigen::Matrix3d* covariance);

}  // namespace vdbscan
