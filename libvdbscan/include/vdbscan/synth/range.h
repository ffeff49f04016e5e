// Simulated range scans (simulation only): pinhole depth cameras on a ring around a scene,
// each image rendered by exact ray casting (synth/render.h, renderDepth), with optional noise
// and dropout, as DepthImage (geometry/range_sensor.h) ready for fusion or for writing in the
// 3DMatch layout (io/range_io.h); and the fan sensors at the same ring positions (laser stripe
// scanners swept linearly, line scanners with the object on a turntable), written in the
// stripe and line layouts.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/range_sensor.h"
#include "vdbscan/geometry/raycaster.h"
#include "vdbscan/synth/turntable.h"

namespace vdbscan {

/// The ring of depth cameras the range simulator uses by default: 8 views of 320 x 240 pixels,
/// focal 300 px, 30 degrees above the object centre (TurntableOptions for the geometry).
TurntableOptions defaultRangeRing();

struct RangeScanOptions {
  /// Where the cameras are (views, image size, focal, distance, elevation, up, distortion,
  /// object_scale; the colour fields are not used). Threads: ring.parallelism.
  TurntableOptions ring = defaultRangeRing();
  double noise_sigma = 0;  ///< Gaussian noise on each reading, world units (camera z), >= 0
  double dropout = 0;      ///< fraction of returns dropped to "no return", [0, 1)
  /// Hits beyond this camera z are no return; world units.
  double max_depth = std::numeric_limits<double>::infinity();
  std::uint32_t seed = 1;  ///< noise and dropout seed (per view: seed + view)
  /// The sensor model (simulateRangeScans). The fan sensors take their geometry from the ring:
  /// `ring.width` rays over the fan angle 2 atan(width / (2 focal)). Stripe: at each ring
  /// position, `ring.height` stripe positions `distance / focal` apart (the ring camera's pixel
  /// at the object centre) centred on the ring camera, the fan along the image rows. Line: a
  /// line scanner beside a turntable turning the object about `ring.up` through its centre,
  /// `line_profiles` profiles over `line_sweep_deg`, the fan vertical (through the axis), each
  /// profile standing for a slab as thick as the profiles' spacing at 1.5 times the object's
  /// bounding radius; scan v looks from the ring camera v's azimuth at an elevation running from
  /// +ring.elevation_deg (scan 0) to -ring.elevation_deg (the last), so that scans add views.
  RangeModel sensor = RangeModel::Pinhole;
  int line_profiles = 720;      ///< Line: profiles per scan, >= 2
  double line_sweep_deg = 360;  ///< Line: turntable sweep per scan, degrees, (0, 360]
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// One depth image per ring camera of the (scaled) scene, named like the cameras
/// ("view_000"...). Noise and dropout are drawn per pixel in row order, so any thread count
/// gives the same images. Throws InputError for invalid options or a camera inside the scene;
/// Cancelled when `progress` asks.
std::vector<DepthImage> simulateDepthScans(const Mesh& scene, const RangeScanOptions& options = {},
                                           Progress* progress = nullptr);

/// One range image per ring position for `options.sensor` (Pinhole: simulateDepthScans), named
/// "view_000"...; readings along the ray for the fan sensors (exact ray casting, the same noise
/// and dropout rule). Throws as simulateDepthScans.
std::vector<DepthImage> simulateRangeScans(const Mesh& scene, const RangeScanOptions& options = {},
                                           Progress* progress = nullptr);

/// One depth image of the scene in `caster` from `camera` (any pose: the acquisition loop's
/// sensor), with the noise and dropout of `options` drawn from seed + `view` as
/// simulateDepthScans does for its view `view`; `options.ring` gives only the threads.
DepthImage simulateDepthImage(const RayCaster& caster, const Camera& camera, const RangeScanOptions& options,
                              std::uint32_t view = 0);

}  // namespace vdbscan
