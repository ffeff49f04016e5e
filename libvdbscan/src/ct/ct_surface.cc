#include "vdbscan/ct/ct_surface.h"

#include <chrono>
#include <sstream>

#include "vdbscan/core/error.h"

namespace vdbscan {

void CtSurfaceOptions::validate() const {
  threshold.validate();
  histogram.validate();
}

std::string CtSurfaceSummary::briefReport() const {
  std::ostringstream os;
  os << "thresholds: otsu " << thresholds.otsu << ", mpm " << thresholds.moment_preserving;
  if (thresholds.volume_preserving) os << ", vpm " << *thresholds.volume_preserving;
  os << ", iso50 " << thresholds.iso50 << " (peaks " << thresholds.peaks.background << " / "
     << thresholds.peaks.material << "); used " << thresholdMethodName(thresholds.method) << " "
     << thresholds.threshold << "\n"
     << "mesh: " << mesher.quads << " quads, " << mesher.triangles << " triangles; "
     << (topology.closed ? "closed" : "OPEN") << ", " << (topology.manifold ? "manifold" : "NON-MANIFOLD")
     << ", genus " << topology.genus << ", " << topology.components << " component(s); volume "
     << enclosed_volume << ", area " << surface_area;
  return os.str();
}

Mesh extractCtSurface(const openvdb::FloatGrid& density, const CtSurfaceOptions& options,
                      CtSurfaceSummary* summary, Progress* progress) {
  options.validate();
  CtSurfaceSummary local;
  CtSurfaceSummary& s = summary ? *summary : local;
  s = CtSurfaceSummary{};

  auto t0 = std::chrono::steady_clock::now();
  HistogramOptions ho = options.histogram;
  ho.parallelism = options.parallelism;
  s.histogram = computeHistogram(density, ho, progress);
  s.thresholds = selectThreshold(s.histogram, options.threshold);
  s.seconds_histogram = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const double t = s.thresholds.threshold;
  const double background = double(density.background());
  if (t <= background) {
    std::ostringstream os;
    os << "threshold " << t << " (" << thresholdMethodName(s.thresholds.method)
       << ") is at or below the background value " << background
       << " of grid '" << density.getName() << "': the samples dropped as background would be "
       << "inside; read the volume with a lower background value";
    throw InputError(os.str());
  }
  if (t > s.histogram.max_value) {
    std::ostringstream os;
    os << "threshold " << t << " (" << thresholdMethodName(s.thresholds.method)
       << ") is above every sample (max " << s.histogram.max_value << "): no surface";
    throw InputError(os.str());
  }

  MesherOptions mo;
  mo.iso = t;
  mo.inside_above = true;
  mo.triangles = options.triangles;
  mo.sharp_features = options.sharp_features;
  mo.normals = options.normals;
  mo.parallelism = options.parallelism;
  t0 = std::chrono::steady_clock::now();
  Mesh mesh = meshGrid(density, mo, &s.mesher, progress);
  s.seconds_mesh = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  s.topology = analyzeTopology(mesh);
  s.enclosed_volume = enclosedVolume(mesh);
  s.surface_area = surfaceArea(mesh);
  return mesh;
}

}  // namespace vdbscan
