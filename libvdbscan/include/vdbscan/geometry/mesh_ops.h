// Helpers over a Mesh's faces: its triangle list, the one edge and vertex adjacency, vertex
// normals (area- and angle-weighted), dihedral-angle sums, conforming refinement and uniform
// sampling of the surface.
//
// Quads are split as Mesh::triangulate() does (splitQuad): every helper here works on the
// triangle list "the mesh's triangles, then two per quad", and triangle indices count in that
// order. Frames and units: the mesh's own (world units); angles in degrees.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// The mesh's triangles followed by the two of each quad (splitQuad). Indices are not checked
/// (call Mesh::validate first).
std::vector<Eigen::Vector3i> triangleList(const Mesh& mesh);

/// Unit normal of the triangle (a, b, c), (b - a) x (c - a) normalised; zero when degenerate.
Eigen::Vector3d triangleUnitNormal(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c);

/// Who touches whom in a triangle list: its undirected edges with the triangles on each, the
/// edges of each triangle and the triangles around each vertex, all in compressed rows built
/// by counting sorts in O(triangles + vertices) time and memory (no hashing, no comparison
/// sort). Edges with equal ends (a degenerate triangle's) are not edges.
struct MeshAdjacency {
  std::vector<Eigen::Vector3i> triangles;  ///< the triangle list described (triangleList)
  std::size_t vertex_count = 0;

  /// Undirected edges (lo, hi) with lo < hi, sorted by lo then hi.
  std::vector<std::array<std::int32_t, 2>> edges;
  /// The triangles on edge e are edge_faces[edge_face_begin[e] .. edge_face_begin[e + 1]),
  /// ascending; two for an interior edge of a manifold, one on a boundary, more when
  /// non-manifold.
  std::vector<std::uint32_t> edge_face_begin;
  std::vector<std::int32_t> edge_faces;
  /// Per triangle t, the edge index of its side (t[k], t[k+1 mod 3]) for k = 0, 1, 2; -1 where
  /// both ends are the same vertex.
  std::vector<Eigen::Vector3i> triangle_edges;
  /// The triangles around vertex v are vertex_faces[vertex_face_begin[v] ..
  /// vertex_face_begin[v + 1]), ascending, each once.
  std::vector<std::uint32_t> vertex_face_begin;
  std::vector<std::int32_t> vertex_faces;

  std::size_t edgeCount() const { return edges.size(); }
  std::size_t facesOnEdge(std::size_t e) const { return edge_face_begin[e + 1] - edge_face_begin[e]; }
  std::size_t facesAroundVertex(std::size_t v) const {
    return vertex_face_begin[v + 1] - vertex_face_begin[v];
  }
};

/// The adjacency of the mesh's triangle list (quads split). Throws InputError when the mesh is
/// invalid (Mesh::validate) or has 2^31 or more vertices or triangles.
MeshAdjacency meshAdjacency(const Mesh& mesh);

/// Per-vertex unit normals from the face normals weighted by face area ((b-a) x (c-a)
/// summed). Quads count as the triangles (q0, q1, q2) and (q0, q2, q3). Zero for unused
/// vertices. Indices are not checked.
std::vector<Eigen::Vector3f> faceAveragedNormals(const Mesh& mesh);

/// Unit vertex normals, face normals weighted by the face's angle at the vertex (Thürmer &
/// Wüthrich 1998): independent of how the faces are cut into triangles, so a crease vertex's
/// normal bisects the crease. Quads split (splitQuad). Zero for unused vertices. Indices are
/// not checked.
std::vector<Eigen::Vector3d> angleWeightedNormals(const Mesh& mesh);

/// Per vertex the sum over its edges of |angle between the normals of the edge's two faces|,
/// degrees; edges with other than two faces (boundary, non-manifold) count 0. Quads are split
/// (splitQuad). The curvature measure of the CT accuracy paper: 0 on a plane, 180 on a 90°
/// crease of a conforming triangulation, 270 at a box corner. Throws InputError for an invalid
/// mesh.
std::vector<double> dihedralAngleSums(const Mesh& mesh);

/// Splits every edge longer than `max_edge` (world units) at its midpoint, repeatedly, until
/// none is (a conforming refinement: 1, 2 or 3 split edges per triangle make 2, 3 or 4
/// triangles). New vertices lie on the old faces, so the surface is unchanged; it only gains
/// dense, evenly spread vertices. Quads are split first (splitQuad); normals, colours and
/// labels are dropped. Throws InputError when max_edge is not a positive finite length, the
/// mesh is invalid or the result would exceed 50 million triangles.
Mesh refineMesh(const Mesh& mesh, double max_edge);

/// `count` points drawn uniformly (by area) on the mesh's faces (quads split), with the unit
/// normal of the face each lies on, from a std::mt19937 seeded with `seed`: the same points
/// for the same arguments on every standard library that implements the distributions alike
/// (independent samples of a surface for tests and benchmarks). Appends to `points` (and
/// `normals` when given). Throws InputError for an invalid mesh or one of zero area.
void samplePointsOnSurface(const Mesh& mesh, std::size_t count, std::uint32_t seed,
                           std::vector<Eigen::Vector3d>* points,
                           std::vector<Eigen::Vector3d>* normals = nullptr);

}  // namespace vdbscan
