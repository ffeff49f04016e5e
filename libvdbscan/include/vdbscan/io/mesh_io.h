// Mesh files: PLY, OBJ, STL and OFF, chosen by the file's extension (case-insensitive).
// docs/formats.md lists what each format keeps and loses.
//
// Errors: a file that cannot be opened, read or written raises IoError; content that cannot be
// used raises InputError naming the file and the line (text formats) or the byte offset and
// element (binary formats) and the problem. Readers check every index and every byte count, so
// no input, however truncated or corrupted, reads out of bounds.
#pragma once

#include <string>

#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// Reads a mesh by extension:
/// - `.ply`: ASCII, binary little- or big-endian. Vertex x y z (any numeric type), optional
///   nx ny nz, optional red green blue (uchar, or float/double in 0..1); faces from the
///   `vertex_indices` (or `vertex_index`) list: 3 -> triangle, 4 -> quad, more -> fan of
///   triangles; an optional integer face property `label`. Other elements and properties are
///   skipped.
/// - `.obj`: `v x y z [r g b]`, `vn`, `f` with `v`, `v/t`, `v//n`, `v/t/n` corners and negative
///   (relative) indices; polygons of more than 4 corners become fans. Per-corner normals become
///   per-vertex normals (first corner wins) when every corner has one.
/// - `.stl`: binary or ASCII (told apart by the binary size formula, not by the word "solid");
///   vertices are welded where positions are exactly equal (weldVertices with tolerance 0).
/// - `.off`: OFF, COFF, NOFF, CNOFF; faces of 3, 4, or more (fanned) vertices.
/// Throws IoError (missing or unreadable file) or InputError (unknown extension, malformed
/// content, index out of range, non-finite coordinate).
Mesh readMesh(const std::string& path);

/// Parses the bytes of a mesh file already in memory, as readMesh() would read the file `name`
/// (its extension chooses the format; error messages name it). Throws InputError.
Mesh parseMesh(const std::string& bytes, const std::string& name);

/// How writeMesh() stores a mesh.
struct MeshWriteOptions {
  /// PLY: vertices as double instead of float (float is what most tools expect). OBJ: 17
  /// significant digits instead of 9 (both round-trip exactly to their precision). STL is
  /// always float.
  bool double_precision = false;
  bool normals = true;  ///< write vertex normals when the mesh has them (PLY, OBJ)
  bool colors = true;   ///< write vertex colours when the mesh has them (PLY, OBJ)
  bool labels = true;   ///< write per-face labels when the mesh has them (PLY only)
};

/// Writes `mesh` by extension, atomically (a temporary file renamed over `path`):
/// - `.ply`: binary little-endian; triangles then quads in one `face` element with a uchar
///   count and int indices; normals as float, colours as uchar, `label` as int.
/// - `.obj`: `v x y z [r g b]` (colour in 0..1), `vn`, `f` (1-based; `f a//a ...` with normals).
/// - `.stl`: binary; quads triangulated as Mesh::triangulate() does; per-facet normals from the
///   geometry.
/// Throws InputError for an unknown extension or an invalid mesh (Mesh::validate), IoError
/// when the file cannot be written.
void writeMesh(const std::string& path, const Mesh& mesh, const MeshWriteOptions& options = {});

}  // namespace vdbscan
