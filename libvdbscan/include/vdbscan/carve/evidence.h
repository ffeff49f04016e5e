// The evidence interface of the carving engine (DESIGN.md, "One carving engine, many kinds of
// evidence"; docs/carving-engine.md).
//
// Every kind of evidence -- silhouettes now; range-image solids, photo-consistency and
// next-view planning later -- is a set of *views*. Each view classifies an index-space box of
// voxels as Empty (this view proves every voxel of the box free), Full (this view has nothing
// against any voxel of the box) or Split (undecided: some voxels may be free). The engine
// combines views by intersection: any Empty carves; a box is kept whole only when every view
// says Full. A view must be conservative: Empty only when it holds for every voxel of the box
// under the same rule the view applies to single voxels, so the hierarchy never carves a voxel
// that the per-voxel rule would keep.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <string>
#include <utility>

#include "vdbscan/core/enum_names.h"

namespace vdbscan {

/// The answer of one view about one box or voxel.
enum class Verdict : std::uint8_t {
  Empty,  ///< every voxel of the box is free as far as this view knows: carve it
  Full,   ///< no voxel of the box is carved by this view
  Split   ///< undecided: ask again on smaller boxes (at voxel level: keep)
};

/// Which point set stands for a voxel.
enum class VoxelTest : std::uint8_t {
  /// A voxel is its centre point only: it is kept by a view when the centre projects onto
  /// foreground (the classic dense visual-hull rule; used by the exactness test).
  Centre,
  /// A voxel is its whole cube: it is carved by a view only when its whole footprint is
  /// background (conservative: the hull always contains the object's voxels).
  Footprint
};

template <>
struct EnumNames<VoxelTest> {
  static constexpr const char* what = "voxel test";
  static constexpr std::pair<VoxelTest, const char*> table[] = {{VoxelTest::Centre, "centre"},
                                                                {VoxelTest::Footprint, "footprint"}};
};

/// A classification plus whether the view actually observed the whole box. `seen` is what
/// CarveOptions::min_views counts: e.g. a silhouette says Full, seen = false for a box that
/// projects outside its image (the image proves nothing there).
struct Classification {
  Verdict verdict = Verdict::Split;
  bool seen = false;
};

/// Scratch an evidence may keep per engine task (one per thread, never shared); e.g. a
/// visibility buffer for photo-consistency. The engine creates it with Evidence::makeState().
class EvidenceState {
 public:
  virtual ~EvidenceState() = default;
};

/// How the engine's index space maps to the world, given to Evidence::bind().
struct EvidenceFrame {
  /// index -> world (world units of the cameras); linear, possibly anisotropic.
  openvdb::math::Transform::ConstPtr index_to_world;
  VoxelTest voxel_test = VoxelTest::Footprint;
};

/// A set of views that can prove space empty. Implementations must be thread-safe for
/// concurrent classify calls after bind() (use EvidenceState for mutable scratch).
class Evidence {
 public:
  virtual ~Evidence() = default;

  /// Short name for summaries ("silhouettes").
  virtual std::string name() const = 0;
  /// Number of views (>= 1 for a usable evidence).
  virtual int viewCount() const = 0;
  /// Name of a view (image base name), for reports.
  virtual std::string viewName(int view) const { return std::to_string(view); }
  /// A prior in [0, 1] of how much of the volume view `view` is likely to carve; the engine
  /// asks views with a higher prior first (e.g. a silhouette's background fraction).
  virtual double carvePrior(int view) const {
    (void)view;
    return 0.0;
  }

  /// Called once, serially, before any classify call of a carving run.
  virtual void bind(const EvidenceFrame& frame) = 0;
  /// Per-task scratch (nullptr when the evidence needs none).
  virtual std::unique_ptr<EvidenceState> makeState() const { return nullptr; }

  /// Classifies the voxels of `box` (inclusive index-space bounds) for one view.
  virtual Classification classifyBox(int view, const openvdb::CoordBBox& box, EvidenceState* state) const = 0;
  /// Classifies one voxel for one view: Empty carves it; Full or Split keep it.
  virtual Classification classifyVoxel(int view, const openvdb::Coord& ijk, EvidenceState* state) const = 0;
};

}  // namespace vdbscan
