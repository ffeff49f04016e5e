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
#include <string>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

enum class VertexClass : std::uint8_t { Planar = 0, Curved = 1, Edge = 2, Corner = 3 };
constexpr int kVertexClassCount = 4;
const char* vertexClassName(VertexClass c);  ///< "planar", "curved", "edge", "corner"

/// Thresholds on a vertex's sum of absolute dihedral angles S (degrees). A vertex on a 90°
/// crease of a conforming triangulation has two crease edges (S = 180°), a box corner three
/// (S = 270°), a flat vertex S = 0, a finely tessellated smooth surface a few degrees per edge.
struct VertexClassOptions {
  double planar_max_deg = 2.0;   ///< S <= this: planar
  double edge_min_deg = 60.0;    ///< planar_max < S < this: curved; otherwise edge ...
  double corner_min_deg = 230.0; ///< ... unless S >= this: corner
  /// Throws InputError naming the bad field (each must be positive and they must increase).
  void validate() const;
};

/// Per vertex the sum over its edges of |angle between the normals of the edge's two faces|,
/// degrees; edges with other than two faces (boundary, non-manifold) count 0. Quads are split
/// as Mesh::triangulate() does. Throws InputError for an invalid mesh.
std::vector<double> dihedralAngleSums(const Mesh& mesh);

/// classify(S) for every vertex; `sums` (optional) receives dihedralAngleSums().
std::vector<VertexClass> classifyVertices(const Mesh& mesh, const VertexClassOptions& options = {},
                                          std::vector<double>* sums = nullptr);

/// Unit vertex normals, face normals weighted by the face's angle at the vertex (Thürmer &
/// Wüthrich 1998): independent of how the faces are cut into triangles, so a crease vertex's
/// normal bisects the crease. Zero for unused vertices.
std::vector<Eigen::Vector3d> angleWeightedNormals(const Mesh& mesh);

/// Splits every edge longer than `max_edge` (world units) at its midpoint, repeatedly, until
/// none is (a conforming refinement: 1, 2 or 3 split edges per triangle make 2, 3 or 4
/// triangles). New vertices lie on the old faces, so the surface is unchanged; it only gains
/// the dense, evenly spread vertices the deviation statistics are taken at. Quads are split
/// first; normals, colours and labels are dropped. Throws InputError when max_edge is not
/// positive or the result would exceed 50 million triangles.
Mesh refineMesh(const Mesh& mesh, double max_edge);

/// `count` points drawn uniformly (by area) on the mesh's faces (quads split), with the unit
/// normal of the face each lies on, from a std::mt19937 seeded with `seed`: the same points for
/// the same arguments on every platform's standard library that implements the distributions
/// alike (used for independent samples of a surface in tests and benchmarks). Throws
/// InputError for an invalid mesh or one of zero area.
void samplePointsOnSurface(const Mesh& mesh, std::size_t count, std::uint32_t seed,
                           std::vector<Eigen::Vector3d>* points, std::vector<Eigen::Vector3d>* normals = nullptr);

/// Statistics of signed distances, as the paper's tables: quantiles of the absolute distance
/// (nearest rank: the smallest value with at least p of the samples at or below it) and the
/// extreme signed values.
struct DeviationStats {
  std::size_t count = 0;
  double median = 0;        ///< 50 % of |d|
  double p80 = 0;           ///< 80 % of |d|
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
  void validate() const;
};

struct DeviationResult {
  Mesh cad;  ///< the CAD as measured (refined when sample_spacing > 0), normals set
  std::vector<double> signed_distance;  ///< per cad vertex; NaN where missing or unused
  std::vector<Eigen::Vector3d> closest_point;  ///< per cad vertex, on the reconstruction
  std::vector<VertexClass> classes;     ///< per cad vertex
  std::vector<double> dihedral_sum_deg; ///< per cad vertex
  DeviationStats overall;
  std::array<DeviationStats, kVertexClassCount> per_class;
  VertexClassOptions class_options;  ///< the thresholds the classes came from
  std::size_t missing = 0;  ///< used vertices beyond max_distance
  double seconds_tree = 0, seconds_queries = 0;
  /// Lines of the paper's table: overall and per class, median, 80 %, max +, max -.
  std::string briefReport() const;
};

/// Signed distances from every (used) CAD vertex to the reconstruction, classes and
/// statistics. Throws InputError for an invalid mesh, a reconstruction without faces or bad
/// options; Cancelled via `progress`.
DeviationResult measureDeviation(const Mesh& reconstruction, const Mesh& cad, const DeviationOptions& options = {},
                                 Progress* progress = nullptr);

/// Diverging colour of a signed deviation: blue (-range) through green (0) to red (+range),
/// clamped beyond; grey for NaN.
Color deviationColor(double d, double range);

}  // namespace vdbscan
