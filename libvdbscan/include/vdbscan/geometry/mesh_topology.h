// Topology and integral checks of a Mesh: is it closed, manifold, consistently oriented, of
// which genus; its area and enclosed volume; welding of coincident vertices.
//
// Faces are triangles and quads; a quad counts as one face with its four edges (it is not
// split). Only vertices used by a face are counted. Faces that repeat a vertex index
// (degenerate) are counted in `degenerate_faces` and otherwise left out of every count.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>

#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// What analyzeTopology() found.
struct MeshTopology {
  std::size_t vertex_count = 0;       ///< vertices used by at least one (non-degenerate) face
  std::size_t edge_count = 0;         ///< distinct undirected edges
  std::size_t face_count = 0;         ///< non-degenerate triangles + quads
  std::size_t degenerate_faces = 0;   ///< faces with a repeated vertex index (ignored)
  std::size_t boundary_edges = 0;     ///< edges with exactly one face
  std::size_t nonmanifold_edges = 0;  ///< edges with more than two faces
  /// Vertices whose fan of faces is not one disc or one half-disc: a bow-tie (two fans meeting
  /// at one vertex), or a vertex on a non-manifold edge.
  std::size_t nonmanifold_vertices = 0;
  /// Edges with exactly two faces that traverse it in the same direction (one face flipped).
  std::size_t misoriented_edges = 0;
  std::size_t components = 0;     ///< connected components (faces connected through vertices)
  bool closed = false;            ///< at least one face and no boundary edge
  bool manifold = false;          ///< no non-manifold edge and no non-manifold vertex
  bool oriented = false;          ///< no misoriented edge
  long euler_characteristic = 0;  ///< V - E + F
  /// Sum of the genera of the components, components - euler_characteristic / 2; valid when
  /// closed, manifold and oriented, -1 otherwise.
  int genus = -1;

  /// "closed, manifold, oriented, 1 component(s), Euler characteristic 0, genus 1", with the
  /// boundary-edge count when open.
  std::string briefReport() const;
};

/// The figures every report gives about a mesh (the `mesh` of the --json reports): vertices,
/// triangles, quads (counts of the mesh), closed, manifold, oriented, boundary_edges,
/// nonmanifold_edges, nonmanifold_vertices, components, euler_characteristic, genus (of its
/// topology; genus -1 when undefined).
nlohmann::json meshFactsJson(std::size_t vertices, std::size_t triangles, std::size_t quads,
                             const MeshTopology& topology);
inline nlohmann::json meshFactsJson(const Mesh& mesh, const MeshTopology& topology) {
  return meshFactsJson(mesh.vertices.size(), mesh.triangles.size(), mesh.quads.size(), topology);
}

/// Counts the mesh's topology in O(faces) time and memory (edges are bucketed by their smaller
/// vertex index, so no comparison sort and no general-purpose hash table). Throws InputError
/// when the mesh is invalid (see Mesh::validate).
MeshTopology analyzeTopology(const Mesh& mesh);

/// The connected component of every face (faces connected through shared vertices), triangles
/// first, then quads: labels 0..count-1 numbered in the order of each component's first face.
/// `count` (optional) receives the number of components. The mesh must be valid.
std::vector<int> faceComponents(const Mesh& mesh, std::size_t* count = nullptr);

/// Sum of face areas, in squared world units; quads are split as Mesh::triangulate() would.
double surfaceArea(const Mesh& mesh);

/// Signed volume enclosed by the faces (divergence theorem), in cubed world units: positive
/// when a closed mesh's faces are counter-clockwise seen from outside. Meaningless for an open
/// mesh (it then depends on the origin; here the centre of the bounds is used).
double enclosedVolume(const Mesh& mesh);

/// Merges vertices closer than `tolerance` (world units; 0 merges exactly equal positions only,
/// as STL files need). Vertices are visited in order; each joins the first kept vertex within
/// `tolerance` of it, otherwise it is kept; kept vertices keep their own normal and colour and
/// their order. Faces are re-indexed; a triangle that collapses is dropped, a quad with one
/// collapsed edge becomes a triangle, other collapsed quads are dropped; labels follow their
/// faces. Throws InputError when `tolerance` is negative or not finite, or the mesh is invalid.
Mesh weldVertices(const Mesh& mesh, double tolerance);

}  // namespace vdbscan
