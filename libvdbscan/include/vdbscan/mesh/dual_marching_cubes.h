// Dual marching cubes over the sparse tree: the one mesher of every pipeline (DESIGN.md,
// "One mesher"). Algorithm, references and the exact guarantee: docs/mesher.md.
//
// In short: every cell (2x2x2 samples) whose corners are not all on one side of the iso value
// gets one vertex per marching-cubes patch (Nielson 2004); every grid edge whose two samples
// are on different sides gets one face joining the vertices of the four cells around it.
// Ambiguous cell faces are resolved by the asymptotic decider, computed identically by the
// two cells that share the face; a patch never has a tunnel; the one configuration where
// one-vertex-per-patch would join two vertices by a doubled edge (two neighbouring cells each
// with one patch holding both segments of their common face) gets one extra vertex on that
// face. The result is a closed, oriented, edge- and vertex-manifold polygon mesh (a
// combinatorial guarantee, docs/mesher.md).
//
// Conventions
// - Index space: sample (i,j,k) of a grid sits at index point (i,j,k); cell (i,j,k) spans
//   [i, i+1] x [j, j+1] x [k, k+1]. Mesh vertices are returned in world units (the grid's
//   transform applied), faces counter-clockwise seen from outside.
// - Inside: with `inside_above == false` (level sets, distances) a sample is inside when
//   value <= iso; with `inside_above == true` (CT density, occupancy) when value >= iso. A
//   sample exactly at the iso value is therefore always inside. This one rule is used for
//   corners, for the face decider and for every tile.
// - Every value of the tree counts, active or not (a level set's inactive interior tiles are
//   inside). The background (value of unstored space) must be outside: material that reaches
//   the edge of the stored data is closed against it.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// How the values of a colour grid are scaled.
enum class ColorRange {
  Auto,  ///< 0..255 when any component of the grid exceeds 1.0, else 0..1
  Unit,  ///< components in 0..1
  Byte,  ///< components in 0..255
};

/// Options of the dual marching cubes mesher. Defaults mesh a level set (inside below 0) to
/// quads with normals, using all cores.
struct MesherOptions {
  /// Iso value, in the grid's value units.
  double iso = 0.0;
  /// false: inside where value <= iso (signed distances, level sets). true: inside where
  /// value >= iso (CT density, occupancy fractions).
  bool inside_above = false;
  /// Emit triangles (each quad split along its shorter diagonal) instead of quads.
  bool triangles = false;
  /// Place each dual vertex at the least-squares point of tangent planes (a QEF, Ju et al.
  /// 2002), clamped to its cell, instead of at the centroid of its edge crossings. The planes
  /// are those of the crossings within one cell around it, weighted by how well the gradients
  /// at their two samples agree (docs/mesher.md). Keeps machined edges and corners sharp;
  /// about 2.5x slower.
  bool sharp_features = false;
  /// QEF only: singular values below this fraction of the largest are dropped (the
  /// directions the tangent planes do not constrain stay at the centroid). In (0, 1).
  double qef_singular_cutoff = 0.1;
  /// Per-vertex unit normals from the grid gradient (central differences, trilinearly
  /// interpolated), pointing outside.
  bool normals = true;
  /// Scaling of the colour grid values (when a colour grid is given).
  ColorRange color_range = ColorRange::Auto;
  /// Threads; `threads == 1` gives exactly the same mesh as any other count.
  Parallelism parallelism;

  /// Throws InputError naming the bad field.
  void validate() const;
};

/// What one meshing run did.
struct MesherSummary {
  std::size_t blocks_visited = 0;   ///< 8^3 blocks of cells examined
  std::size_t blocks_meshed = 0;    ///< of which held at least one sign change
  std::size_t cells = 0;            ///< cells with a sign change
  std::size_t ambiguous_faces = 0;  ///< ambiguous cell faces seen (each counted by both cells)
  std::size_t patch_vertices = 0;   ///< one per marching-cubes patch
  std::size_t split_vertices = 0;   ///< extra vertices of the doubled-edge configuration
  std::size_t quads = 0;
  std::size_t triangles = 0;
  double seconds = 0;  ///< wall time of the whole run

  /// One line: counts and time.
  std::string briefReport() const;
  /// blocks_visited, blocks_meshed, cells, ambiguous_faces, patch_vertices, split_vertices,
  /// quads, triangles, seconds.
  nlohmann::json toJson() const;
};

/// One slab of a volume meshed on its own, for streaming and distributed meshing
/// (docs/scaling.md): the slab owns the cells whose minimum corner z lies in
/// [z_begin, z_end), and the faces whose highest cell (of the four around the face's grid
/// edge) it owns. Bounds are multiples of 8, so ownership follows the mesher's 8^3 blocks; the
/// first slab of a volume starts at the lowest int and the last ends at the highest, so that
/// every cell is owned by exactly one slab whatever the slab size.
struct MeshSlab {
  int z_begin = std::numeric_limits<int>::min();  ///< first owned cell layer (index z)
  int z_end = std::numeric_limits<int>::max();    ///< one past the last owned cell layer
  std::int64_t vertex_base = 0;                   ///< global number of the slab's first vertex
  /// Slices of samples the grid must hold below z_begin and from z_end on (the slab's
  /// overlap): the cells of the block layer below are recomputed for the faces across the
  /// seam, and their normals and QEF read two samples beyond.
  static constexpr int kSamplesBelow = 10;
  static constexpr int kSamplesAbove = 3;
  /// Throws InputError when a bound that is not the open end is not a multiple of 8 or the
  /// range is empty.
  void validate() const;
};

/// What consecutive slabs pass on: the global number of the first vertex of each 8^3 block
/// of the top block layer of a slab (origin z = z_end - 8) that holds vertices, sorted by
/// origin. The next slab's faces across the seam refer to those vertices.
struct MeshSeam {
  std::vector<std::pair<openvdb::Coord, std::int64_t>> blocks;
};

/// The configurable mesher: options plus optional attribute grids. Reusable; const calls
/// are thread-safe.
class DualMarchingCubes {
 public:
  explicit DualMarchingCubes(const MesherOptions& options = {});

  /// Per-vertex colours sampled (trilinearly, in world space) from `colors`, scaled according
  /// to MesherOptions::color_range. nullptr removes it.
  void setColorGrid(openvdb::Vec3SGrid::ConstPtr colors);
  /// Per-face labels: a face is dual to a grid edge with one inside and one outside sample;
  /// its label is the label grid's value at the inside sample (same world point). nullptr
  /// removes it.
  void setLabelGrid(openvdb::Int32Grid::ConstPtr labels);

  const MesherOptions& options() const { return options_; }

  /// Meshes `grid` (FloatGrid or DoubleGrid). Throws InputError when the options are invalid,
  /// the transform is not linear, or the background is inside; Cancelled via `progress`.
  template <typename GridT>
  Mesh mesh(const GridT& grid, MesherSummary* summary = nullptr, Progress* progress = nullptr) const;

  /// Meshes the part of `grid` that `slab` owns. `grid` holds the volume's samples of slices
  /// slab.z_begin - MeshSlab::kSamplesBelow .. slab.z_end + MeshSlab::kSamplesAbove - 1 (the
  /// others may be missing). The returned mesh holds the vertices of the owned cells, globally
  /// numbered from slab.vertex_base, in block order; its faces use global numbers, those below
  /// vertex_base being the vertices `below` (the previous slab's seam) points at. `above`
  /// receives this slab's seam. Concatenating the slabs of a volume in order gives the
  /// vertices and faces of mesh() of the whole volume (the same faces with the same vertex
  /// cycles; vertices and faces in another order). Labels and colours as in mesh(). Throws as
  /// mesh() does, and InputError for an invalid slab.
  template <typename GridT>
  Mesh meshSlab(const GridT& grid, const MeshSlab& slab, const MeshSeam& below, MeshSeam* above,
                MesherSummary* summary = nullptr, Progress* progress = nullptr) const;

 private:
  template <typename GridT>
  Mesh meshImpl(const GridT& grid, const MeshSlab* slab, const MeshSeam* below, MeshSeam* above,
                MesherSummary* summary, Progress* progress) const;

  MesherOptions options_;
  openvdb::Vec3SGrid::ConstPtr colors_;
  openvdb::Int32Grid::ConstPtr labels_;
};

/// The common case: meshes a scalar grid with `options`.
Mesh meshGrid(const openvdb::FloatGrid& grid, const MesherOptions& options = {},
              MesherSummary* summary = nullptr, Progress* progress = nullptr);
Mesh meshGrid(const openvdb::DoubleGrid& grid, const MesherOptions& options = {},
              MesherSummary* summary = nullptr, Progress* progress = nullptr);

/// Meshes the active voxels and tiles of a mask as a 0/1 field at iso 0.5 (inside above), so
/// every crossing lies half-way between an active and an inactive sample: the exact boundary
/// between the two classes, with no smoothing that would erode thin parts. `options.iso` and
/// `options.inside_above` are ignored; `sharp_features` is honoured.
Mesh meshMask(const openvdb::BoolGrid& mask, const MesherOptions& options = {},
              MesherSummary* summary = nullptr, Progress* progress = nullptr);
Mesh meshMask(const openvdb::MaskGrid& mask, const MesherOptions& options = {},
              MesherSummary* summary = nullptr, Progress* progress = nullptr);

/// Builds a sparse grid from a dense x-fastest array of `dims` samples (sample (i,j,k) at
/// data[i + dims.x * (j + dims.y * k)], index (i,j,k)) for meshing with `options` (its iso,
/// inside_above and parallelism are used): an 8^3 block becomes a leaf when it, or one of its
/// 26 neighbours, is not uniformly on one side of the iso value; other uniformly inside blocks
/// become active 8^3 tiles holding one of their inside values; the rest stays background
/// (`background`, which must be outside; samples beyond the array are background). The
/// corners of every sign-changing cell then lie in leaves, so the cells, the faces and the
/// centroid vertex positions equal those of the full dense copy exactly; normals and QEF
/// positions read up to three samples further and can differ where such a read falls into a
/// tile. Only valid for meshing at this iso value and side. Throws InputError for null data,
/// empty dims, an inside background or invalid options.
openvdb::FloatGrid::Ptr denseToSparseForMeshing(const float* data, const openvdb::Coord& dims,
                                                float background, const MesherOptions& options = {});

}  // namespace vdbscan
