// The sparse hierarchical carving engine: one traversal for every kind of evidence
// (docs/carving-engine.md).
//
// The working volume is split into coarse blocks of 128^3 voxels (OpenVDB's level-1 internal
// node size), which are classified against every view of every evidence and then halved
// (64, 32, 16, 8 = the leaf, and further 4, 2 inside a leaf) until a block is Empty (dropped),
// Full in every view (kept as an active tile or a filled block) or a single voxel (decided by
// the per-voxel rule). Views that said Full for a block are not asked again for its children;
// the view that carved last is asked first. Cost grows with the surface, not the volume.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/carve/evidence.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"

namespace vdbscan {

/// Where to carve: an index-space box of voxels and the index -> world transform, optionally
/// restricted to an existing solid (the seed).
struct CarveVolume {
  openvdb::math::Transform::Ptr transform;  ///< index -> world; linear
  openvdb::CoordBBox index_box;             ///< inclusive voxel bounds (non-empty)
  /// Optional seed solid, in the same index space: only its active voxels may be kept. Blocks
  /// that hold no seed voxel are dropped without asking any view, so carving a seed costs
  /// what its surface costs; the result is always a subset of the seed. This is how carving
  /// goes on from an earlier result (a hull refined by more evidence, a scan added to a fused
  /// model). Null: the whole box.
  openvdb::BoolTree::ConstPtr seed;
  /// Optional focus, in the same index space: only its active voxels may be carved. A block
  /// that holds no focus voxel is kept whole without asking any view (then cut to the seed),
  /// so an evidence that judges a few voxels of a large solid (photo-consistency: the surface
  /// voxels) costs what those voxels cost; a block the focus covers in part is never dropped
  /// whole (an Empty verdict sends it down to its parts). Null: every voxel may be carved.
  openvdb::BoolTree::ConstPtr focus;

  /// An N_x x N_y x N_z partition of the world box [min, max]: voxel (i, j, k) is centred at
  /// min + (i + 0.5) (max - min) / N, index box [0, N - 1]. Voxels are anisotropic when the box
  /// is not cubic and `resolution` is the same on every axis. InputError when the box is
  /// empty or a resolution is < 1.
  static CarveVolume fromBoxResolution(const openvdb::Vec3d& world_min, const openvdb::Vec3d& world_max,
                                       const openvdb::Coord& resolution);
  /// Cubic voxels of `voxel_size` world units covering [min, max] (the box is grown to a whole
  /// number of voxels, centred). InputError on a bad size or box.
  static CarveVolume fromBoxVoxelSize(const openvdb::Vec3d& world_min, const openvdb::Vec3d& world_max,
                                      double voxel_size);
  /// The volume of an existing solid: its transform, its active voxels' bounding box, and the
  /// solid itself as the seed (shared, not copied). InputError when the solid has no active
  /// voxel or a non-linear transform.
  static CarveVolume fromSolid(const openvdb::BoolGrid& solid);
};

struct CarveOptions {
  /// Point set a voxel stands for (see VoxelTest). Footprint is the conservative default.
  VoxelTest voxel_test = VoxelTest::Footprint;
  /// A kept voxel must be *seen* (fully observed, e.g. projected inside the image) by at least
  /// this many views; 0 keeps voxels that no view observes (the classic dense rule).
  int min_views = 0;
  /// Edge (voxels) of the first blocks; a power of two in [2, 4096]. 128 = OpenVDB's level-1
  /// node, so Full blocks of that size become single tiles.
  int start_block = 128;
  /// Blocks of this edge or smaller are decided voxel by voxel; a power of two in
  /// [1, start_block]. 1 keeps splitting down to 2^3 blocks (DESIGN.md: 8^3 leaves straddling
  /// the surface are still mostly decidable as 4^3 and 2^3 blocks).
  int voxel_block = 1;
  /// Ask the views in decreasing Evidence::carvePrior() order, the last carver first.
  bool order_views = true;
  /// Threads; Parallelism{1} gives the identical grid.
  Parallelism parallelism{};

  /// Throws InputError naming the bad field and its value.
  void validate() const;
};

struct CarveSummary {
  struct Level {
    int block = 0;              ///< block edge in voxels (1 = single voxels)
    std::uint64_t visited = 0;  ///< blocks (or voxels) classified at this level
    std::uint64_t empty = 0;    ///< dropped
    std::uint64_t full = 0;     ///< kept whole
    std::uint64_t split = 0;    ///< descended (at voxel level: kept as undecided)
  };
  std::vector<Level> levels;           ///< coarse to fine; the last one is single voxels
  std::uint64_t box_view_tests = 0;    ///< classifyBox calls
  std::uint64_t voxel_view_tests = 0;  ///< classifyVoxel calls
  std::uint64_t voxels_tested = 0;     ///< voxels decided one by one
  std::uint64_t outside_seed = 0;      ///< blocks (and voxels) dropped because the seed has none there
  std::uint64_t outside_focus = 0;     ///< blocks (and voxels) kept because the focus has none there
  std::uint64_t kept_voxels = 0;       ///< active voxels of the result (tiles counted in full)
  std::uint64_t volume_voxels = 0;     ///< voxels of the working volume
  int views = 0;                       ///< views of all evidences together
  int tasks = 0;                       ///< parallel tasks
  double bind_s = 0, carve_s = 0, merge_s = 0;  ///< wall time per stage, seconds

  /// One line: kept voxels, tests, time.
  std::string briefReport() const;
  /// Several lines: the per-level table too.
  std::string fullReport() const;
  /// kept_voxels, volume_voxels, views, tasks, box_view_tests, voxel_view_tests,
  /// voxels_tested, outside_seed, levels (block, visited, empty, full, split), bind_s, carve_s, merge_s.
  nlohmann::json toJson() const;
};

/// Carves `volume` with the intersection of all `evidences` (each bound to the volume's
/// transform first) and returns a BoolGrid whose active voxels (value true) are the space
/// that may be occupied; named "solid", with the volume's transform. Throws InputError when
/// the options are invalid, there are no views or the volume is empty; Cancelled when
/// `progress` asks.
openvdb::BoolGrid::Ptr carve(const std::vector<Evidence*>& evidences, const CarveVolume& volume,
                             const CarveOptions& options = {}, CarveSummary* summary = nullptr,
                             Progress* progress = nullptr);

}  // namespace vdbscan
