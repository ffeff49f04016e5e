// Rays through a sparse grid, stopping at the first active voxel (docs/range-scans.md, "Ray
// marching"): the one visibility query over the workspace's trees (view planning marches the
// fusion solid with it).
//
// Voxel (i, j, k) is the cube of edge 1 centred on its index point (OpenVDB's cell-centred
// convention). The march is the Amanatides–Woo voxel walk ("A Fast Voxel Traversal Algorithm
// for Ray Tracing", 1987) with every boundary time computed in closed form from the ray's
// origin (never accumulated), ties between axes broken towards the lower axis. The
// hierarchical mode crosses the largest empty aligned block around the current voxel (of 8^3,
// 16^3, 32^3, 64^3 or 128^3 voxels, holding no active voxel or tile) in one step, computing
// from the same closed forms the voxel the walk would be in when it leaves the block, so both
// modes visit the same voxels where it matters and return the same first hit, bit for bit,
// including rays that graze tiles and node borders. Which blocks are empty is read from bit
// sets over the bounds, one per block size, that the constructor fills from the tree's leaves
// and active tiles (a bit per 8^3 block: 32 KB for 512^3 bounds, the coarser ones 1/8 of the
// finer each), so a step across empty space costs a few bit tests, not a descent of the tree.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace vdbscan {

/// How the march crosses space.
enum class MarchMode : std::uint8_t {
  Hierarchical,  ///< empty nodes and inactive tiles in one step (the default)
  VoxelWalk      ///< every voxel (the reference)
};

/// The first active voxel along a ray.
struct MarchHit {
  bool hit = false;
  openvdb::Coord voxel{0};  ///< index space; meaningful when hit
  double t = 0;             ///< where the ray enters that voxel, in the ray's parameter
  std::int64_t cells = 0;   ///< cells visited (voxels and skipped nodes): the cost
};

/// Marches rays through `grid` (active = blocks the ray) inside an index box. The grid is
/// held by pointer and must outlive the marcher; march() is const and thread-safe (one
/// accessor per call).
class RayMarcher {
 public:
  /// `bounds`: the voxels the march may visit (index space, inclusive); empty (the default) =
  /// the grid's active voxel bounding box. The grid's transform must be linear.
  explicit RayMarcher(openvdb::BoolGrid::ConstPtr grid, const openvdb::CoordBBox& bounds = {});

  /// Ray `origin + t * direction` in world units, t in [0, max_distance]: `direction` is
  /// normalised first, so t is a distance in world units. Starts in the voxel holding the
  /// origin (or where the ray enters the bounds); the first active voxel at t <= max_distance.
  MarchHit marchWorld(const openvdb::Vec3d& origin, const openvdb::Vec3d& direction, double max_distance,
                      MarchMode mode = MarchMode::Hierarchical) const;

  /// The same in index space, t in [t0, t1] of `origin + t * direction` (not normalised).
  MarchHit marchIndex(const openvdb::Vec3d& origin, const openvdb::Vec3d& direction, double t0, double t1,
                      MarchMode mode = MarchMode::Hierarchical) const;

  const openvdb::CoordBBox& bounds() const { return bounds_; }
  const openvdb::BoolGrid& grid() const { return *grid_; }

 private:
  /// One bit per block of 2^log2 voxels (aligned like the tree's nodes) over the bounds: set
  /// when the block holds an active voxel or lies in an active tile.
  struct Occupancy {
    int log2 = 0;
    openvdb::Coord lo{0}, dims{0};  // the first block (index >> log2) and the block counts
    std::vector<std::uint64_t> bits;
    void build(const openvdb::BoolTree& tree, const openvdb::CoordBBox& bounds, int log2);
    void mark(const openvdb::CoordBBox& voxels);
    bool occupied(const openvdb::Coord& v) const {
      const std::int64_t i =
          (std::int64_t((v[2] >> log2) - lo[2]) * dims[1] + ((v[1] >> log2) - lo[1])) * dims[0] +
          ((v[0] >> log2) - lo[0]);
      return (bits[std::size_t(i) >> 6] >> (i & 63)) & 1;
    }
  };
  openvdb::BoolGrid::ConstPtr grid_;
  openvdb::CoordBBox bounds_;
  std::vector<Occupancy> levels_;  // blocks of 128^3, 64^3, ..., 8^3 voxels: coarse to fine
};

}  // namespace vdbscan
