// Classic marching cubes (Lorensen & Cline 1987) with the face-mean disambiguation of
// Wilhelms & Van Gelder (1990), the reconstruction of the CT accuracy paper; kept beside the
// project's dual marching cubes (mesh/dual_marching_cubes.h) for comparison.
//
// Algorithm. One vertex on every grid edge whose two samples are on different sides of the
// iso value, at the linear interpolation of the two samples (computed from the lower sample
// first, so both cells sharing the edge agree). In every cell the iso-contour on each of the
// six faces is one or two segments between those edge vertices; a face with its four corners
// alternating in and out (ambiguous) joins its inside corners when the mean of its four
// samples is inside (>= iso with inside above), else separates them. The mean is summed in
// one fixed order of the face's corners, so the two cells sharing a face decide alike. The
// segments of a cell, oriented with the inside on one fixed side, chain into closed loops,
// each triangulated as a fan from its first vertex. Hence every mesh edge on a cell face is
// shared by exactly the two cells of that face with opposite directions: the surface is
// closed and oriented, and every vertex is a disc (combinatorially manifold). Interior
// (body) ambiguities are not resolved beyond what the faces decide, as in Wilhelms & Van
// Gelder's face-only variant. Vertices at a sample exactly equal to the iso value sit on that
// sample; the faces meeting there may then have zero area.
//
// Conventions (as the dual mesher's): sample (i,j,k) at index point (i,j,k); world vertices
// via the grid's transform; faces counter-clockwise seen from outside; inside = value >= iso
// with inside_above, value <= iso without. Every value counts, active or not, and the
// background must be outside: cells are visited over the active voxels' box grown by one
// sample of background, so material reaching the edge of the stored data is closed.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

struct MarchingCubesOptions {
  double iso = 0.0;          ///< iso value, the grid's value units
  bool inside_above = true;  ///< true: inside where value >= iso (CT); false: value <= iso
  /// Threads; slabs of cells in parallel, the mesh is the same for any count.
  Parallelism parallelism;
  /// Throws InputError for a non-finite iso value.
  void validate() const;
};

struct MarchingCubesSummary {
  std::size_t cells = 0;            ///< cells with a sign change
  std::size_t ambiguous_faces = 0;  ///< ambiguous cell faces (each counted by both cells)
  std::size_t vertices = 0;
  std::size_t triangles = 0;
  double seconds = 0.0;
  std::string briefReport() const;
  /// cells, ambiguous_faces, vertices, triangles, seconds.
  nlohmann::json toJson() const;
};

/// Triangle mesh of the iso-surface of `grid`. Throws InputError when the grid's background
/// is inside (the surface could not close) or the options are invalid; Cancelled via
/// `progress` (checked once per slab).
Mesh marchingCubes(const openvdb::FloatGrid& grid, const MarchingCubesOptions& options,
                   MarchingCubesSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
