// CT volume -> threshold -> isosurface: the histogram, every threshold method, and the project
// mesher (dual marching cubes, inside = value >= threshold) in one entry point.
//
// The density grid is the one readVolume() (io/volume_io.h) makes: samples at or below its background value
// were not stored and read as that background. The threshold must therefore lie above the
// background (else the dropped air would be inside); material touching the edge of the
// volume is closed against the background, so the surface is always closed.
#pragma once

#include <openvdb/openvdb.h>

#include <nlohmann/json.hpp>
#include <string>
#include <utility>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/termination.h"
#include "vdbscan/ct/padding.h"
#include "vdbscan/ct/threshold.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/mesh/dual_marching_cubes.h"
#include "vdbscan/mesh/marching_cubes.h"

namespace vdbscan {

/// Which isosurface extractor: the project's dual marching cubes (quads, sharp features
/// optional) or the CT paper's classic marching cubes (triangles, face-mean disambiguation).
enum class CtMesher { DualMarchingCubes, MarchingCubes };

/// "dmc", "mc".
template <>
struct EnumNames<CtMesher> {
  static constexpr const char* what = "mesher";
  static constexpr std::pair<CtMesher, const char*> table[] = {{CtMesher::DualMarchingCubes, "dmc"},
                                                               {CtMesher::MarchingCubes, "mc"}};
};

struct CtSurfaceOptions {
  CtMesher mesher = CtMesher::DualMarchingCubes;
  ThresholdOptions threshold;   ///< method (default Otsu), manual value, reference volume
  HistogramOptions histogram;   ///< bins (default automatic); its parallelism is overridden
  bool sharp_features = false;  ///< QEF vertex placement (MesherOptions::sharp_features); dmc only
  bool triangles = false;       ///< triangles instead of quads (marching cubes: always triangles)
  bool normals = true;          ///< per-vertex normals from the density gradient; dmc only
  /// Volume-preserving method as the CT paper defines it: the threshold whose *mesh* encloses
  /// the reference volume. The histogram's voxel count (volumePreservingThreshold) is the
  /// first guess; the threshold is then refined by safeguarded secant steps on the enclosed
  /// volume of the mesh (each step one meshing) until it is within `vpm_tolerance` of the
  /// reference. Needed because the voxel count is not the mesh's volume (it counts whole
  /// samples, in steps of a face's area for faces parallel to the lattice; the mesh
  /// interpolates across blurred edges): 0.4 % apart on the simulated test part. false: keep
  /// the voxel-count threshold.
  bool refine_vpm = true;
  double vpm_tolerance = 1e-5;  ///< relative volume error at which the refinement stops
  int vpm_max_steps = 12;       ///< meshings at most in the refinement
  /// Find a scanner's padding among the samples (ct/padding.h) and leave it out of the
  /// histogram, so that the thresholds see air and material; the padding is below the
  /// threshold, so the surface is the same. false when the caller set the background itself.
  bool detect_padding = true;
  PaddingOptions padding;   ///< its parallelism is overridden by `parallelism`
  Parallelism parallelism;  ///< threads for the histogram and the mesher; 1 = serial, same result

  /// Throws InputError naming the bad field.
  void validate() const;
};

struct CtSurfaceSummary {
  PaddingReport padding;       ///< what padding detection found (found = false when not run)
  Histogram histogram;         ///< of the samples the thresholds see (without the padding)
  ThresholdReport thresholds;  ///< every method's value and the one used
  CtMesher mesher_used = CtMesher::DualMarchingCubes;
  MesherSummary mesher;                 ///< dual marching cubes run (the last one when vpm is refined)
  MarchingCubesSummary marching_cubes;  ///< classic marching cubes run, when that mesher is used
  MeshTopology topology;
  double enclosed_volume = 0.0;  ///< world units^3
  double surface_area = 0.0;     ///< world units^2
  double seconds_histogram = 0.0;
  double seconds_mesh = 0.0;
  /// Refined vpm: the voxel-count threshold it started from, and the meshings it took (0 when
  /// not refined).
  double vpm_count_threshold = 0.0;
  int vpm_steps = 0;
  /// How the vpm refinement stopped: Converged within vpm_tolerance, or IterationLimit after
  /// vpm_max_steps meshings (the last threshold is kept). Converged when there is no refinement.
  Termination termination = Termination::Converged;
  std::string message;  ///< the refinement's relative volume error and meshings ("" when none)

  /// Two lines: thresholds, then mesh counts and topology; the padding line first when found.
  std::string briefReport() const;
  /// The `summary` of `vdbscan ct --json`: histogram {bins, low, high, bin_width, samples, min,
  /// max, background_peak, material_peak}, thresholds {otsu, mpm, iso50, vpm when set},
  /// threshold_method, threshold, voxels_above, voxel_volume_above; with a refined vpm
  /// vpm_voxel_count_threshold, vpm_meshings, termination, message; mesh {mesher, quads,
  /// triangles, closed, manifold, oriented, components, genus, enclosed_volume, area}; seconds
  /// {histogram, mesh}; padding (PaddingReport::toJson()).
  nlohmann::json toJson() const;
};

/// Histogram of `density`, thresholds, then the isosurface at the chosen threshold. Throws
/// InputError when the options are invalid, the grid is empty, the threshold is at or below
/// the grid's background value (name and both values in the message) or above every sample
/// (no surface); Cancelled via `progress`. With the volume-preserving method and refine_vpm,
/// thresholds.volume_preserving and thresholds.threshold hold the refined value.
Mesh extractCtSurface(const openvdb::FloatGrid& density, const CtSurfaceOptions& options = {},
                      CtSurfaceSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
