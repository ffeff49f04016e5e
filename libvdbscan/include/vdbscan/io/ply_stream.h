// Incremental binary PLY writer: a mesh written part by part (a streamed CT volume's slabs,
// docs/scaling.md), so that the whole mesh never has to be in memory. The layout is
// writeMesh()'s binary little-endian PLY (float or double x y z, optional float normals, faces
// as `list uchar int`), so readMesh() and other tools read it back as any other PLY.
//
// How: vertices go straight into the file after a header of fixed length; faces go to a
// temporary side file (`<file>.faces`) and are appended by finish(), which then writes the
// final header (with the counts) over the reserved one, padded with a comment line to the same
// length. Use it inside writeFileAtomically() (core/atomic_file.h) so that nothing
// half-written is ever visible under the final name.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

struct PlyStreamOptions {
  bool double_precision = false;  ///< x y z as double instead of float
  bool normals = true;            ///< write normals (every part must then have them)
};

class PlyStreamWriter {
 public:
  /// Creates `path` (truncated) and its side file. Throws IoError when either cannot be created.
  explicit PlyStreamWriter(const std::string& path, const PlyStreamOptions& options = {});
  /// Removes the side file; a writer destroyed without finish() leaves an incomplete `path`
  /// (the caller's temporary file, removed by writeFileAtomically).
  ~PlyStreamWriter();
  PlyStreamWriter(const PlyStreamWriter&) = delete;
  PlyStreamWriter& operator=(const PlyStreamWriter&) = delete;

  /// Appends `part`: its vertices get the numbers vertexCount() .. vertexCount() + n - 1; its
  /// faces use global vertex numbers and may refer to the vertices of earlier parts (not to
  /// later ones). Throws InputError for a face index outside 0 .. vertexCount() after the part
  /// or missing normals, IoError when a write fails.
  void addPart(const Mesh& part);
  /// Appends the faces, writes the counts. Throws IoError when a write fails.
  void finish();

  std::uint64_t vertexCount() const { return vertices_; }
  std::uint64_t faceCount() const { return faces_; }
  std::uint64_t triangleCount() const { return triangles_; }
  std::uint64_t quadCount() const { return quads_; }

 private:
  std::string header(std::uint64_t vertices, std::uint64_t faces) const;
  void write(std::FILE* f, const void* data, std::size_t n, const std::string& what);

  std::string path_, faces_path_;
  PlyStreamOptions options_;
  std::FILE* out_ = nullptr;
  std::FILE* faces_file_ = nullptr;
  std::size_t header_size_ = 0;
  std::uint64_t vertices_ = 0, faces_ = 0, triangles_ = 0, quads_ = 0;
  bool finished_ = false;
};

}  // namespace vdbscan
