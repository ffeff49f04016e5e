// CT volume -> threshold -> isosurface: the histogram, every threshold method, and the project
// mesher (dual marching cubes, inside = value >= threshold) in one entry point.
//
// The density grid is the one readVolume() makes: samples at or below its background value
// were not stored and read as that background. The threshold must therefore lie above the
// background (else the dropped air would be inside); material touching the edge of the
// volume is closed against the background, so the surface is always closed.
#pragma once

#include <openvdb/openvdb.h>

#include <string>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/ct/threshold.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {

struct CtSurfaceOptions {
  ThresholdOptions threshold;   ///< method (default Otsu), manual value, reference volume
  HistogramOptions histogram;   ///< bins (default automatic); its parallelism is overridden
  bool sharp_features = false;  ///< QEF vertex placement (MesherOptions::sharp_features)
  bool triangles = false;       ///< triangles instead of quads
  bool normals = true;          ///< per-vertex normals from the density gradient
  Parallelism parallelism;      ///< threads for the histogram and the mesher; 1 = serial, same result

  /// Throws InputError naming the bad field.
  void validate() const;
};

struct CtSurfaceSummary {
  Histogram histogram;
  ThresholdReport thresholds;   ///< every method's value and the one used
  MesherSummary mesher;
  MeshTopology topology;
  double enclosed_volume = 0.0;  ///< world units^3
  double surface_area = 0.0;     ///< world units^2
  double seconds_histogram = 0.0;
  double seconds_mesh = 0.0;

  /// Two lines: thresholds, then mesh counts and topology.
  std::string briefReport() const;
};

/// Histogram of `density`, thresholds, then the isosurface at the chosen threshold. Throws
/// InputError when the options are invalid, the grid is empty, the threshold is at or below
/// the grid's background value (name and both values in the message) or above every sample
/// (no surface); Cancelled via `progress`.
Mesh extractCtSurface(const openvdb::FloatGrid& density, const CtSurfaceOptions& options = {},
                      CtSurfaceSummary* summary = nullptr, Progress* progress = nullptr);

}  // namespace vdbscan
