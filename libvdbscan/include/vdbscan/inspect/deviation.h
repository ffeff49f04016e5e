// Deviation of a reconstruction from its CAD model, as the CT accuracy paper measures it: for
// every CAD vertex, the distance to the closest point of the reconstruction's triangles,
// signed by the CAD vertex normal (positive: the reconstruction lies outside the CAD model);
// statistics overall and per vertex class (planar, curved, sharp edge, corner), the classes
// coming from the paper's curvature measure, the sum of the absolute dihedral angles of the
// edges around each vertex.
//
// Frames and units: both meshes in the CAD frame (register first, inspect/icp.h), in the CAD's
// world units; angles in degrees.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

enum class VertexClass : std::uint8_t { Planar = 0, Curved = 1, Edge = 2, Corner = 3 };
constexpr int kVertexClassCount = 4;

template <>
struct EnumNames<VertexClass> {
  static constexpr const char* what = "vertex class";
  static constexpr std::pair<VertexClass, const char*> table[] = {{VertexClass::Planar, "planar"},
                                                                  {VertexClass::Curved, "curved"},
                                                                  {VertexClass::Edge, "edge"},
                                                                  {VertexClass::Corner, "corner"}};
};

/// Thresholds on a vertex's sum of absolute dihedral angles S (degrees; dihedralAngleSums in
/// geometry/mesh_ops.h). A vertex on a 90° crease of a conforming triangulation has two crease
/// edges (S = 180°), a box corner three (S = 270°), a flat vertex S = 0, a finely tessellated
/// smooth surface a few degrees per edge.
struct VertexClassOptions {
  double planar_max_deg = 2.0;    ///< S <= this: planar
  double edge_min_deg = 60.0;     ///< planar_max < S < this: curved; otherwise edge ...
  double corner_min_deg = 230.0;  ///< ... unless S >= this: corner
  /// Throws InputError naming the bad field (each must be positive and they must increase).
  void validate() const;
};

/// The class of every vertex from its dihedral-angle sum; `sums` (optional) receives
/// dihedralAngleSums(). Throws InputError for bad options or an invalid mesh.
std::vector<VertexClass> classifyVertices(const Mesh& mesh, const VertexClassOptions& options = {},
                                          std::vector<double>* sums = nullptr);

/// Statistics of signed distances, as the paper's tables: quantiles of the absolute distance
/// (nearest rank: the smallest value with at least p of the samples at or below it) and the
/// extreme signed values.
struct DeviationStats {
  std::size_t count = 0;
  double median = 0;  ///< 50 % of |d|
  double p80 = 0;     ///< 80 % of |d|
  double max_abs = 0;
  double max_positive = 0;  ///< largest d (0 when none is positive)
  double max_negative = 0;  ///< smallest d (0 when none is negative)
  double mean = 0;          ///< mean signed d
  double rms = 0;
};
DeviationStats deviationStats(const std::vector<double>& signed_distances);

struct DeviationOptions {
  VertexClassOptions classes;
  /// Refine the CAD (refineMesh) so that no edge is longer than this before measuring: dense
  /// samples of the CAD surface. 0 = the CAD's own vertices.
  double sample_spacing = 0;
  /// Vertices with no reconstruction within this distance count as missing (not in the
  /// statistics, NaN deviation). World units; infinity = every vertex is measured.
  double max_distance = std::numeric_limits<double>::infinity();
  Parallelism parallelism;  ///< the closest-point queries; any thread count, same result
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// The per-vertex deviations: the product of measureDeviation.
struct DeviationResult {
  Mesh cad;  ///< the CAD as measured (refined when sample_spacing > 0), triangles, normals set
  std::vector<double> signed_distance;         ///< per cad vertex; NaN where missing or unused
  std::vector<Eigen::Vector3d> closest_point;  ///< per cad vertex, on the reconstruction
  std::vector<VertexClass> classes;            ///< per cad vertex
  std::vector<double> dihedral_sum_deg;        ///< per cad vertex
};

/// The statistics of a measurement: the figures of the paper's tables.
struct DeviationSummary {
  std::size_t cad_vertices = 0;  ///< vertices of the CAD as measured
  std::size_t missing = 0;       ///< used vertices with no reconstruction within max_distance
  DeviationStats overall;
  std::array<DeviationStats, kVertexClassCount> per_class;  ///< indexed by VertexClass
  VertexClassOptions class_options;                         ///< the thresholds the classes came from
  double seconds_tree = 0;     ///< building the reconstruction's closest-point tree
  double seconds_queries = 0;  ///< the closest-point queries
  double seconds = 0;          ///< the whole measurement
  /// Lines of the paper's table: overall and per class, median, 80 %, max +, max -.
  std::string briefReport() const;
  /// {cad_vertices, missing_vertices, overall, classes.{planar, curved, edge, corner} (each
  /// count, share of the measured vertices, median, p80, max_abs, max_positive, max_negative,
  /// mean, rms), class_thresholds_deg, timings_s.{tree, queries, total}}.
  nlohmann::json toJson() const;
};

/// Signed distances from every (used) CAD vertex to the reconstruction and the classes, with
/// their statistics in `summary`. Throws InputError for an invalid mesh, a reconstruction
/// without faces or bad options; Cancelled via `progress`.
DeviationResult measureDeviation(const Mesh& reconstruction, const Mesh& cad,
                                 const DeviationOptions& options = {}, DeviationSummary* summary = nullptr,
                                 Progress* progress = nullptr);

/// Diverging colour of a signed deviation: blue (-range) through green (0) to red (+range),
/// clamped beyond; grey for NaN.
Color deviationColor(double d, double range);

}  // namespace vdbscan
