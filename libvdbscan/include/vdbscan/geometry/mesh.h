// The Mesh type every pipeline produces and reads: shared vertices, triangles and/or quads,
// optional per-vertex normals and colours, optional per-face integer labels (e.g. the range
// pipeline's imaged / occlusion tags). Faces are ordered counter-clockwise seen from outside.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace vdbscan {

using Color = std::array<std::uint8_t, 3>;  ///< RGB, 0..255

struct Mesh {
  std::vector<Eigen::Vector3d> vertices;      ///< world units
  std::vector<Eigen::Vector3f> normals;       ///< empty, or one unit normal per vertex
  std::vector<Color> colors;                  ///< empty, or one per vertex
  std::vector<Eigen::Vector3i> triangles;     ///< vertex indices
  std::vector<Eigen::Vector4i> quads;         ///< vertex indices, planar-ish, in order around
  std::vector<std::int32_t> triangle_labels;  ///< empty, or one per triangle
  std::vector<std::int32_t> quad_labels;      ///< empty, or one per quad

  std::size_t faceCount() const { return triangles.size() + quads.size(); }
  bool empty() const { return vertices.empty(); }
  bool hasNormals() const { return !normals.empty(); }
  bool hasColors() const { return !colors.empty(); }
  bool hasLabels() const { return !triangle_labels.empty() || !quad_labels.empty(); }

  /// Splits every quad into two triangles along its shorter diagonal; labels follow.
  void triangulate();
  /// Appends `other`, re-indexing its faces. Attributes present in only one side are filled
  /// with defaults (normal 0, colour grey 128, label 0).
  void append(const Mesh& other);
  /// Applies `world_from_mesh` to vertices. Normals get the inverse transpose of its linear
  /// part, renormalised: its rotation for a rigid transform, and still perpendicular to the
  /// surface under scaling or shear. A mirroring transform (negative determinant) also reverses
  /// every face so that faces stay counter-clockwise seen from outside.
  void transform(const Eigen::Affine3d& world_from_mesh);
  /// Axis-aligned bounds; empty box for an empty mesh.
  Eigen::AlignedBox3d bounds() const;
  /// Throws InputError (with `what` as the source name) when an index is out of range or an
  /// attribute array has the wrong length.
  /// Labels, when present, must cover every face: triangle_labels.size() == triangles.size()
  /// and quad_labels.size() == quads.size().
  void validate(const std::string& what = "mesh") const;
};

/// The two triangles Mesh::triangulate() makes of `quad`: split along its shorter diagonal
/// (ties go to the 0-2 diagonal), both keeping the quad's orientation. Indices must be valid
/// for `vertices`.
std::array<Eigen::Vector3i, 2> splitQuad(const std::vector<Eigen::Vector3d>& vertices,
                                         const Eigen::Vector4i& quad);

}  // namespace vdbscan
