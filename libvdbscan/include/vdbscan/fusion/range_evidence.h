// Range images as carving evidence (docs/range-scans.md; Reed & Allen, "3-D Modeling from
// Range Imagery", 1999): each range image's solid is the imaged surface swept away from the
// sensor, i.e. everything that is not provably in front of the measured surface.
//
// One view per depth image or stripe scan, one per profile of a line scan (rangeViews); the
// same rule for every sensor model, with its range (camera z for a depth camera, the distance
// from the sensor's y axis for a fan: geometry/range_sensor.h). Per pixel the *free depth* f is
// how far along the pixel's ray space is proven empty: the reading minus `surface_margin` for a return; for
// no return 0 (unknown, the default) or `max_range` (NoReturn::Free); pixels outside the image prove nothing
// (f = 0). A box of voxels (its whole cubes, VoxelTest::Footprint, or its voxel centres, VoxelTest::Centre)
// with range [zmin, zmax] and pixel footprint F (RangeFootprint) is
//   - Empty when it is in front of the camera, F lies inside the image and zmax < min_F f;
//   - Full when zmin >= max_F f (wholly behind every reading: the occluded volume), when it is
//     wholly behind the camera or when F misses the image;
//   - Split otherwise.
// A line scan is one view whose profiles (rows, each with its pose) share the box: a profile's
// readings stand for its slab, the points within half the profile thickness
// (FanGeometry::pitch) of its plane, and each profile whose slab reaches the box classifies
// the whole box as above. The box is Empty when every such profile says Empty and the slabs
// cover the box: over the box the signed distances to the profile planes from the profile
// before the first to the one after the last that reach it fall monotonically, in steps of at
// most the thickness, from >= -thickness/2 to <= thickness/2 (so every point has a plane within
// half the thickness, however dense the profiles are against the voxels). Full when every
// such profile says Full; Split otherwise.
// min_F and max_F come from a min/max pyramid of f over dyadic pixel blocks: a query reads at
// most 5 x 5 blocks of the level where F spans 2 to 4 blocks, exactly for footprints of at most
// 16 pixels. Dyadic blocks nest, so a sub-box never gets a looser verdict than its box, and
// the engine keeps exactly the voxels the per-voxel rule keeps.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/carve/evidence.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/geometry/range_sensor.h"

namespace vdbscan {

/// What a pixel without a return says.
enum class NoReturn : std::uint8_t {
  Unknown,  ///< nothing (the ray may have hit something dark, specular or out of range)
  Free      ///< free up to RangeEvidenceOptions::max_range (open sky, nothing in range)
};

template <>
struct EnumNames<NoReturn> {
  static constexpr const char* what = "no-return rule";
  static constexpr std::pair<NoReturn, const char*> table[] = {{NoReturn::Unknown, "unknown"},
                                                               {NoReturn::Free, "free"}};
};

struct RangeEvidenceOptions {
  NoReturn no_return = NoReturn::Unknown;
  /// Largest trusted reading (camera z, or distance along a fan's ray), world units; 0 = no limit. Longer
  /// readings only prove space free up to max_range (as OctoMap's maxrange). NoReturn::Free needs max_range >
  /// 0.
  double max_range = 0;
  /// Free space ends this far in front of each reading, world units (>= 0): room for noise.
  double surface_margin = 0;
  /// Throws InputError naming the bad field.
  void validate() const;
};

class RangeEvidence : public Evidence {
 public:
  /// One view per image, one per profile of a line scan (each validated: DepthImage::validate).
  /// InputError when there is none or the options are invalid.
  RangeEvidence(const std::vector<DepthImage>& images, const RangeEvidenceOptions& options = {});

  std::string name() const override { return "range"; }
  int viewCount() const override { return static_cast<int>(views_.size()); }
  std::string viewName(int view) const override { return views_[view].name; }
  /// Fraction of pixels with a free depth > 0.
  double carvePrior(int view) const override { return views_[view].prior; }

  void bind(const EvidenceFrame& frame) override;
  Classification classifyBox(int view, const openvdb::CoordBBox& box, EvidenceState* state) const override;
  Classification classifyVoxel(int view, const openvdb::Coord& ijk, EvidenceState* state) const override;

  /// min and max of the free depth of `view` over the pixel rectangle (clipped to the image;
  /// exact, by the pyramid): for tests.
  std::pair<float, float> freeDepthRange(int view, int i0, int j0, int i1, int j1) const;

 private:
  struct Level {
    int width = 0, height = 0;
    std::vector<float> lo, hi;
  };
  struct View {
    std::string name;
    Eigen::Isometry3d cam_from_world;
    RangeFootprint footprint;
    std::vector<Level> levels;  ///< levels[0]: the free depth itself (lo = hi)
    double prior = 0;
    Eigen::Matrix<double, 3, 4> cam_from_index = Eigen::Matrix<double, 3, 4>::Zero();
    double half_thickness = 0;   ///< a line scan's profile slab, world units
    std::vector<View> profiles;  ///< a line scan: one single-row view per profile
    /// A line scan's profiles in blocks of consecutive ones, to skip those no box near a point
    /// can touch: for x in index space, |y_r(x) - y_first(x)| <= slope |x - x0| + offset for
    /// every profile r of the block (bind()).
    struct Block {
      std::size_t first = 0, end = 0;
      double slope = 0, offset = 0;
    };
    std::vector<Block> blocks;
    Eigen::Vector3d x0_world = Eigen::Vector3d::Zero();  ///< the mean profile origin
    Eigen::Vector3d x0_index = Eigen::Vector3d::Zero();
    double plane_norm = 0;  ///< |gradient of y_r| in index space (the voxel size)
  };
  Classification classifyView(const View& v, const openvdb::CoordBBox& box) const;
  Classification classifyLine(const View& v, const openvdb::CoordBBox& box) const;
  std::pair<float, float> query(const View& v, const PixelRect& r) const;
  View makeView(const DepthImage& image, const RangeEvidenceOptions& options, bool profile) const;

  std::vector<View> views_;
  VoxelTest voxel_test_ = VoxelTest::Footprint;
};

}  // namespace vdbscan
