// Filters for CT density grids, as in the CT paper's parameter study: noise reduction (2-D
// median per slice, 3-D Perona-Malik anisotropic diffusion, Gaussian) and under-sampling
// (in-plane 512 -> 256, intensity 12 -> 8 bits).
//
// Conventions
// - Input: a density grid as readVolume() makes it (io/volume_io.h): samples <= the grid's
//   background are not stored and read as the background. A filter works on the box of the
//   active voxels (the scan), reading unstored samples as the background, and returns a new
//   grid with the same rule: results <= the background are not stored. Nothing outside that
//   box is created (the scan's field of view does not grow). Memory: two dense float copies
//   of the box (quantisation: a copy of the grid).
// - Slices are index planes k = const (the scan axis is index z); in-plane means index x, y.
// - Lengths (sigma) in world units; the spacing of each axis comes from the grid's transform,
//   so anisotropic slices are filtered isotropically in the world.
// - Every filter runs its slices or rows in parallel under `parallelism`; 1 thread gives the
//   same grid, bit for bit.
#pragma once

#include <openvdb/openvdb.h>

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"

namespace vdbscan {

/// The normalised discrete Gaussian of `sigma` samples, truncated at radius max(1,
/// ceil(4 sigma)) (2 r + 1 weights summing to 1); {1} when sigma <= 0. The one kernel of the
/// Gaussian filter below and of the CT phantom's point-spread blur (synth/ct_phantom.h).
std::vector<double> gaussianKernel(double sigma);

/// gaussianKernel(sigma) applied along an axis of `n` samples whose edge sample repeats: the
/// same weights for every offset shorter than `n`, and each tail beyond (every tap that lands
/// on the first or the last sample, whatever the position) folded into the tap at offset -n or
/// +n. The result equals the full kernel's on that axis, with at most 2n + 1 taps however
/// large sigma is (issue #23: sigma 1e6 on 32 samples took minutes). n >= 1.
std::vector<double> gaussianKernelOnAxis(double sigma, int n);

/// 2-D median of the (2 radius + 1)^2 window in each slice; at the edges of the box the window
/// holds only the samples inside it (for an even count the lower of the two middle values).
struct MedianFilterOptions {
  int radius = 1;  ///< window half-width, pixels (1 = 3 x 3); 1..16
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the field
};
openvdb::FloatGrid::Ptr medianFilterSlices(const openvdb::FloatGrid& density,
                                           const MedianFilterOptions& options = {},
                                           Progress* progress = nullptr);

/// Perona-Malik diffusion du/dt = div(g(|grad u|) grad u), explicit, on the 6-neighbourhood,
/// with g(d) = exp(-(d / kappa)^2) (edges stop diffusing) and no flux across the box's faces
/// (so the sum of the samples over the box is kept, up to float rounding). The conductance of
/// each voxel face uses the difference across it divided by the step along that axis and
/// times the smallest step: a difference of kappa between in-plane neighbours 1 pixel apart is
/// the edge scale. Each iteration: u += lambda * sum_faces g * (u_nb - u) * (h_min / h_axis)^2.
struct DiffusionOptions {
  int iterations = 10;   ///< 1..1000
  double kappa = 50.0;   ///< edge scale, value units per smallest voxel step; > 0
  double lambda = 0.15;  ///< step, (0, 1/6] (stability of the explicit scheme)
  Parallelism parallelism;
  void validate() const;
};
openvdb::FloatGrid::Ptr anisotropicDiffusion(const openvdb::FloatGrid& density,
                                             const DiffusionOptions& options = {},
                                             Progress* progress = nullptr);

/// Separable Gaussian of `sigma` world units (per axis sigma / spacing samples, truncated at 4
/// sigma, normalised); samples beyond the box repeat the box's edge sample.
struct GaussianFilterOptions {
  double sigma = 0.0;  ///< world units; >= 0 (0: no smoothing, a copy)
  Parallelism parallelism;
  void validate() const;
};
openvdb::FloatGrid::Ptr gaussianFilter(const openvdb::FloatGrid& density,
                                       const GaussianFilterOptions& options = {},
                                       Progress* progress = nullptr);

/// In-plane under-sampling: sample (I, J, k) of the result is the mean of the factor x factor
/// block of samples (factor I .. factor I + factor - 1, same for J, slice k) of index space,
/// unstored samples counting as the background; the result's transform has `factor` times the
/// in-plane step and its sample (I, J, k) at the centre of its block. 512 x 512 -> 256 x 256 is
/// factor 2. The slices are not changed.
struct DownsampleOptions {
  int factor = 2;  ///< in-plane block size, samples; 1..64 (1: a copy)
  Parallelism parallelism;
  void validate() const;
};
openvdb::FloatGrid::Ptr downsampleInPlane(const openvdb::FloatGrid& density,
                                          const DownsampleOptions& options = {},
                                          Progress* progress = nullptr);

/// Intensity under-sampling: values mapped onto 2^bits evenly spaced levels over [lo, hi]
/// (rounded to the nearest, clamped), in the original value units, so thresholds keep their
/// meaning. Default range: the grid's active min .. max. 12 -> 8 bits: bits = 8 over the
/// 12-bit range.
struct QuantizeOptions {
  int bits = 8;               ///< 1..24
  double lo = 0.0, hi = 0.0;  ///< value range; hi <= lo = the grid's min .. max
  Parallelism parallelism;
  void validate() const;
};
openvdb::FloatGrid::Ptr quantizeIntensity(const openvdb::FloatGrid& density,
                                          const QuantizeOptions& options = {}, Progress* progress = nullptr);

/// The CT paper's preprocessing as one chain, in its order: in-plane downsampling, intensity
/// quantisation, 2-D median, anisotropic diffusion, Gaussian. A step runs when it is set.
struct CtFilterOptions {
  std::optional<DownsampleOptions> downsample;
  std::optional<QuantizeOptions> quantize;
  std::optional<MedianFilterOptions> median;
  std::optional<DiffusionOptions> diffusion;
  std::optional<GaussianFilterOptions> gaussian;
  Parallelism parallelism;  ///< threads of every step (overrides the steps' own)

  /// True when no step is set.
  bool empty() const;
  /// Validates the steps that are set (InputError naming the field).
  void validate() const;
  /// The steps in order with their parameters: [{"downsample": 2}, {"bits": 8}, {"median": 1},
  /// {"diffusion": 10, "kappa": 50}, {"gaussian": 0.5}] (the "filters" of a --json report).
  nlohmann::json toJson() const;
};

/// Runs the steps of `options` in order on `density`; a deep copy when none is set. Throws
/// what the steps throw; Cancelled via `progress`.
openvdb::FloatGrid::Ptr filterCtVolume(const openvdb::FloatGrid& density, const CtFilterOptions& options,
                                       Progress* progress = nullptr);

}  // namespace vdbscan
