// Photo-consistency on the carving engine (docs/carving-engine.md, "Photo-consistency"):
// generalized voxel colouring (Culbertson, Malzbender & Slabaugh 1999; the turntable paper's
// Table 1) starting from a solid (the visual hull), which it only ever carves.
//
// Each pass:
//   1. item buffers: per view and pixel, the surface voxel of the current solid that the
//      pixel's ray meets first (the ray through the pixel centre, pixel = floor(u + 0.5), as
//      the hull's footprints; voxel cubes of index space). Built from scratch once, then
//      updated incrementally: the solid only shrinks, so only pixels whose voxel was carved
//      are marched again (the from-scratch rebuild is kept as the reference);
//   2. vis(V): the photograph pixels that see each surface voxel, object pixels of the masks
//      only (background never counts as colour evidence);
//   3. the carving engine, seeded with the solid and focused on the surface voxels seen by at
//      least `min_views` views, asks a PhotoConsistencyEvidence per voxel: inconsistent ones
//      are carved (one traversal, the engine's);
//   4. the surface set is updated: carved voxels leave it, their solid 6-neighbours join it.
// Passes repeat until a pass carves nothing (Termination::Converged) or `max_passes`.
// Within a pass the item buffers are those of the pass's start (the pseudo-code's), so a
// pass's verdicts do not depend on the order voxels are visited: any thread count gives the
// identical solid and colours.
#pragma once

#include <openvdb/openvdb.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/termination.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

/// The consistency test of a surface voxel's pixels.
enum class PhotoTest : std::uint8_t {
  /// The papers' test: the RGB standard deviation of all its pixels, sqrt of the mean of the
  /// three channel variances (0..255 units), at most `threshold`.
  StdDev,
  /// Adaptive (Slabaugh et al.): at most threshold + adaptive_gain x the mean over its views of
  /// the standard deviation within each view, so a voxel whose footprint straddles texture in
  /// every view is not carved for that texture alone.
  Adaptive,
  /// Brightness-invariant and adaptive: the standard deviation of the pixels' chromaticity
  /// (r, g, b) / (r + g + b), scaled by 255, at most threshold + adaptive_gain x the mean
  /// within-view chromaticity standard deviation. On a turntable the light stays with the
  /// camera while the object turns, so a Lambertian point changes brightness from view to view
  /// but not chromaticity (under white light). Pixels darker than r + g + b < 15 are not used.
  Chroma
};

template <>
struct EnumNames<PhotoTest> {
  static constexpr const char* what = "photo-consistency test";
  static constexpr std::pair<PhotoTest, const char*> table[] = {
      {PhotoTest::StdDev, "stddev"}, {PhotoTest::Adaptive, "adaptive"}, {PhotoTest::Chroma, "chroma"}};
};

/// One pass of the loop (space carving: one plane sweep).
struct PhotoPass {
  int pass = 0;                      ///< 1-based
  std::string sweep;                 ///< space carving: the direction, "+x" .. "-z" (GVC: empty)
  int planes = 0;                    ///< space carving: planes tested (tests repeated while a plane carves)
  std::uint64_t surface_voxels = 0;  ///< of the solid at the pass's start
  std::uint64_t tested = 0;          ///< surface voxels seen by >= min_views views (the focus)
  std::uint64_t carved = 0;          ///< removed by this pass
  /// Item-buffer rays marched: GVC before the pass, space carving during the sweep (the
  /// first pass of either also counts the from-scratch build).
  std::uint64_t pixels_marched = 0;
  double visibility_s = 0;  ///< item buffers (the rays above)
  double stats_s = 0;       ///< vis(V) colour statistics
  double carve_s = 0;       ///< the engine's traversal
  double seconds = 0;       ///< the whole pass
};

struct PhotoConsistencyOptions {
  /// Chroma by default: under the turntable's light (which stays with the camera) and a
  /// textured object, StdDev carves into the object (docs/turntable.md, "Photo-consistency").
  PhotoTest test = PhotoTest::Chroma;
  /// Standard deviation, 0..255 units (RGB, or the chromaticity times 255), in (0, 255]. The
  /// default suits Chroma; StdDev needs more (the papers use 20..60 with fixed light).
  double threshold = 8;
  /// Adaptive and Chroma: weight of the mean within-view standard deviation, in [0, 10].
  double adaptive_gain = 1.0;
  /// Adaptive and Chroma: the within-view standard deviation is that of the texture around
  /// the voxel's pixels, over object pixels in a (2 adaptive_radius + 1)^2 window around each
  /// (averaged over its pixels), so a voxel beside a colour edge is protected in every view
  /// even where its own few pixels fall on one side of the edge; 0 = its own pixels only.
  /// Pixels, in [0, 16].
  int adaptive_radius = 2;
  /// A voxel seen (by at least one object pixel) in fewer views is never carved by colour; >= 2.
  int min_views = 2;
  /// After the last pass, pieces of the solid (6-connected) with fewer voxels than this
  /// fraction of the largest piece are dropped: fragments left floating where too few views
  /// see them to carve them. In [0, 1); 0 keeps every piece.
  double min_component = 0.01;
  /// Upper bound of passes, >= 1 (Termination::IterationLimit when reached).
  int max_passes = 500;
  /// Incremental item buffers (true) or rebuilt from scratch every pass (the reference; both
  /// give the identical result, the rebuild costs the whole visibility every pass).
  bool incremental = true;
  /// Threads (item buffers over views, the engine's traversal); any count gives the same solid.
  Parallelism parallelism;
  /// Called after every pass with its record and the solid after it (tests compare passes).
  std::function<void(const PhotoPass&, const openvdb::BoolGrid&)> after_pass;

  /// Throws InputError naming the field and the value.
  void validate() const;
};

struct PhotoConsistencySummary {
  std::string method = "gvc";  ///< "gvc" or "space-carving"
  Termination termination = Termination::Converged;
  std::string message;
  std::vector<PhotoPass> passes;
  std::uint64_t seed_voxels = 0;                             ///< active voxels of the seed
  std::uint64_t kept_voxels = 0;                             ///< of the result
  std::uint64_t carved_voxels = 0;                           ///< seed - result
  std::uint64_t surface_voxels = 0;                          ///< of the result
  std::uint64_t colored_voxels = 0;                          ///< surface voxels of the result with a colour
  std::uint64_t voxels_tested = 0;                           ///< consistency tests over all passes
  std::uint64_t dropped_components = 0, dropped_voxels = 0;  ///< by min_component
  double visibility_s = 0, stats_s = 0, carve_s = 0, seconds = 0;

  /// "gvc: 3 passes (converged), carved 1234 of 56789 voxels, 0.8 s" ("space-carving: 12
  /// sweeps ...").
  std::string briefReport() const;
  /// The line above and the per-pass table.
  std::string fullReport() const;
  /// method, termination, message, seed/kept/carved/surface/colored voxels, voxels_tested,
  /// dropped_components, dropped_voxels,
  /// passes (pass, surface_voxels, tested, carved, pixels_marched, visibility_s, stats_s,
  /// carve_s, seconds; space carving also sweep and planes), visibility_s, stats_s, carve_s, seconds,
  /// voxels_tested_per_s.
  nlohmann::json toJson() const;
};

struct PhotoCarving {
  openvdb::BoolGrid::Ptr solid;  ///< "solid": the seed minus what was carved
  /// "color": RGB in [0, 1] (the photographs' 8-bit values / 255, not linearised) per surface voxel of the
  /// result that some object pixel sees (the mean of its pixels); the solid's transform.
  openvdb::Vec3SGrid::Ptr color;
};

/// Generalized voxel colouring of `seed` (its transform maps index to the cameras' world).
/// `images`: 8-bit BGR, `masks`: CV_8UC1 (non-zero = object), one of each per camera, each of
/// its camera's size. InputError on invalid options, mismatched counts, an image that is not
/// 3-channel 8-bit ("view NAME has no colour image"), a size that differs from the camera's,
/// an empty seed or a non-linear transform; Cancelled (checked between and inside passes) when
/// `progress` asks.
PhotoCarving generalizedVoxelColoring(const openvdb::BoolGrid& seed, const std::vector<cv::Mat>& images,
                                      const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                                      const PhotoConsistencyOptions& options = {},
                                      PhotoConsistencySummary* summary = nullptr,
                                      Progress* progress = nullptr);

/// Space carving (Kutulakos & Seitz 2000, the plane-sweep algorithm with multiple sweeps) of
/// `seed` on the same machinery: planes of voxels are swept along the six index-axis
/// directions (+x, -x, +y, -y, +z, -z, repeated), and on each plane the surface voxels of the
/// current solid are tested with the pixels of the cameras *in front of* the plane only (whose
/// centre lies strictly before the plane's slab of voxels in the sweep's direction, so the
/// planes already swept are the only ones that can hide a plane's voxels from them). The
/// cameras' item buffers are those of the current solid, updated incrementally after every
/// plane that carves (`incremental = false`: rebuilt from scratch, the reference); each plane
/// is one traversal of the carving engine (its slab, the solid as seed, the plane's tested
/// voxels as focus), repeated while it carves. Stops when six sweeps in a row carve nothing
/// (Termination::Converged) or after `max_passes` sweeps. Same options (the test, threshold,
/// min_views among the cameras in front), inputs, errors, colours and fragment filter as
/// generalizedVoxelColoring; the colours are the mean of every view's pixels on the final
/// solid. The summary's passes are the sweeps.
PhotoCarving spaceCarving(const openvdb::BoolGrid& seed, const std::vector<cv::Mat>& images,
                          const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                          const PhotoConsistencyOptions& options = {},
                          PhotoConsistencySummary* summary = nullptr, Progress* progress = nullptr);

/// The colour grid of `solid` without carving it (e.g. of a visual hull, to compare with the
/// photo-consistent results): every surface voxel that some object pixel sees (the first hit
/// of its ray, the item buffers of generalizedVoxelColoring) gets the mean RGB (0..1) of those
/// pixels. Same input checks as generalizedVoxelColoring.
openvdb::Vec3SGrid::Ptr surfaceColors(const openvdb::BoolGrid& solid, const std::vector<cv::Mat>& images,
                                      const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                                      const Parallelism& parallelism = {});

/// A coloured solid seen by a camera (e.g. a view left out of the reconstruction).
struct ColorRendering {
  cv::Mat bgr;      ///< CV_8UC3, the camera's size: the colour seen (0 where none)
  cv::Mat hit;      ///< CV_8UC1: 255 where the pixel's ray meets the solid (its silhouette)
  cv::Mat colored;  ///< CV_8UC1: 255 where a colour was found
};

/// Per pixel of `camera` (ray through the pixel centre, the item-buffer convention), the first
/// voxel of `solid` met, and its colour in `color` or else the mean of the coloured voxels of
/// its 3x3x3 neighbourhood (a surface voxel no other view saw). InputError when the colour
/// grid's transform differs from the solid's or the solid's is not linear.
ColorRendering renderSolidColors(const openvdb::BoolGrid& solid, const openvdb::Vec3SGrid& color,
                                 const Camera& camera, const Parallelism& parallelism = {});

/// The surface voxels of `solid`: its active voxels (tiles included) with an inactive
/// 6-neighbour, as leaf voxels.
openvdb::BoolTree::Ptr surfaceVoxels(const openvdb::BoolTree& solid);

}  // namespace vdbscan
