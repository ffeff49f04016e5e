#include "vdbscan/ct/ct_surface.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "vdbscan/core/error.h"

namespace vdbscan {

void CtSurfaceOptions::validate() const {
  threshold.validate();
  histogram.validate();
  padding.validate();
  if (!(vpm_tolerance > 0.0) || !std::isfinite(vpm_tolerance)) {
    throw InputError("ct surface option vpm_tolerance must be positive");
  }
  if (vpm_max_steps < 1 || vpm_max_steps > 100) {
    throw InputError("ct surface option vpm_max_steps must be in 1..100");
  }
}

std::string CtSurfaceSummary::briefReport() const {
  const bool mc = mesher_used == CtMesher::MarchingCubes;
  std::ostringstream os;
  if (padding.found) os << padding.briefReport() << "\n";
  os << "thresholds: otsu " << thresholds.otsu << ", mpm " << thresholds.moment_preserving;
  if (thresholds.volume_preserving) os << ", vpm " << *thresholds.volume_preserving;
  os << ", iso50 " << thresholds.iso50 << " (peaks " << thresholds.peaks.background << " / "
     << thresholds.peaks.material << "); used " << toString(thresholds.method) << " " << thresholds.threshold
     << "\n"
     << "mesh (" << (mc ? "marching cubes" : "dual marching cubes") << "): " << (mc ? 0 : mesher.quads)
     << " quads, " << (mc ? marching_cubes.triangles : mesher.triangles) << " triangles; "
     << (topology.closed ? "closed" : "OPEN") << ", " << (topology.manifold ? "manifold" : "NON-MANIFOLD")
     << ", genus " << topology.genus << ", " << topology.components << " component(s); volume "
     << enclosed_volume << ", area " << surface_area;
  return os.str();
}

nlohmann::json CtSurfaceSummary::toJson() const {
  nlohmann::json j;
  j["padding"] = padding.toJson();
  j.update(vdbscan::toJson(histogram, thresholds));
  if (vpm_steps > 0) {
    j["vpm_voxel_count_threshold"] = vpm_count_threshold;
    j["vpm_meshings"] = vpm_steps;
    j["termination"] = toString(termination);
    j["message"] = message;
  }
  const bool mc = mesher_used == CtMesher::MarchingCubes;
  j["mesh"] = {{"mesher", toString(mesher_used)},
               {"quads", mc ? 0 : mesher.quads},
               {"triangles", mc ? marching_cubes.triangles : mesher.triangles},
               {"closed", topology.closed},
               {"manifold", topology.manifold},
               {"oriented", topology.oriented},
               {"components", topology.components},
               {"genus", topology.genus},
               {"enclosed_volume", enclosed_volume},
               {"area", surface_area}};
  j["seconds"] = {{"histogram", seconds_histogram}, {"mesh", seconds_mesh}};
  return j;
}

Mesh extractCtSurface(const openvdb::FloatGrid& density, const CtSurfaceOptions& options,
                      CtSurfaceSummary* summary, Progress* progress) {
  options.validate();
  CtSurfaceSummary local;
  CtSurfaceSummary& s = summary ? *summary : local;
  s = CtSurfaceSummary{};
  s.mesher_used = options.mesher;

  auto t0 = std::chrono::steady_clock::now();
  HistogramOptions ho = options.histogram;
  ho.parallelism = options.parallelism;
  s.histogram = computeHistogram(density, ho, progress);
  if (options.detect_padding) {
    PaddingOptions po = options.padding;
    po.parallelism = options.parallelism;
    s.padding = detectPadding(density, s.histogram, po, progress);
    s.histogram = histogramWithoutPadding(s.histogram, s.padding);
  }
  s.thresholds = selectThreshold(s.histogram, options.threshold);
  s.seconds_histogram = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const double t = s.thresholds.threshold;
  const double background = double(density.background());
  if (t <= background) {
    std::ostringstream os;
    os << "threshold " << t << " (" << toString(s.thresholds.method)
       << ") is at or below the background value " << background << " of grid '" << density.getName()
       << "': the samples dropped as background would be "
       << "inside; read the volume with a lower background value";
    throw InputError(os.str());
  }
  if (t > s.histogram.max_value) {
    std::ostringstream os;
    os << "threshold " << t << " (" << toString(s.thresholds.method) << ") is above every sample (max "
       << s.histogram.max_value << "): no surface";
    throw InputError(os.str());
  }

  MesherOptions mo;
  mo.iso = t;
  mo.inside_above = true;
  mo.triangles = options.triangles;
  mo.sharp_features = options.sharp_features;
  mo.normals = options.normals;
  mo.parallelism = options.parallelism;
  MarchingCubesOptions mco;
  mco.inside_above = true;
  mco.parallelism = options.parallelism;
  auto meshAt = [&](double iso) {
    if (options.mesher == CtMesher::MarchingCubes) {
      mco.iso = iso;
      return marchingCubes(density, mco, &s.marching_cubes, progress);
    }
    mo.iso = iso;
    return meshGrid(density, mo, &s.mesher, progress);
  };
  t0 = std::chrono::steady_clock::now();
  Mesh mesh = meshAt(t);
  const bool refine = options.refine_vpm && s.thresholds.method == ThresholdMethod::VolumePreserving;
  if (refine) {
    // The enclosed volume falls monotonically as the threshold rises. Keep a bracket
    // [lo, hi] once the reference is straddled; secant steps inside it, bisection when a
    // secant step leaves it (regula falsi with the Illinois safeguard would also do).
    const double reference = *options.threshold.reference_volume;
    s.vpm_count_threshold = t;
    double ta = t, va = enclosedVolume(mesh);
    s.vpm_steps = 1;
    double lo = s.histogram.min_value, hi = s.histogram.max_value;
    double vlo = NAN, vhi = NAN;  // volumes at the bracket ends, when evaluated
    auto record = [&](double tt, double vv) {
      if (vv > reference) {
        if (tt > lo) {
          lo = tt;
          vlo = vv;
        }
      } else if (tt < hi) {
        hi = tt;
        vhi = vv;
      }
    };
    record(ta, va);
    double tb = NAN, vb = NAN;
    while (std::abs(va / reference - 1.0) > options.vpm_tolerance && s.vpm_steps < options.vpm_max_steps) {
      double next;
      if (std::isnan(tb)) {
        // First step: one percent of the value range in the direction that helps.
        next = ta + (va > reference ? 1.0 : -1.0) * 0.01 * (s.histogram.max_value - s.histogram.min_value);
      } else {
        next = vb != va ? ta + (reference - va) * (tb - ta) / (vb - va) : 0.5 * (lo + hi);
      }
      if (!(next > lo && next < hi)) {
        next = (!std::isnan(vlo) && !std::isnan(vhi)) ? 0.5 * (lo + hi)
               : va > reference                       ? 0.5 * (ta + hi)
                                                      : 0.5 * (lo + ta);
      }
      next = std::max(next, std::nextafter(background, 1e300));
      Mesh trial = meshAt(next);
      ++s.vpm_steps;
      const double v = enclosedVolume(trial);
      record(next, v);
      tb = ta;
      vb = va;
      ta = next;
      va = v;
      mesh = std::move(trial);
    }
    const double error = va / reference - 1.0;
    s.termination =
        std::abs(error) <= options.vpm_tolerance ? Termination::Converged : Termination::IterationLimit;
    std::ostringstream why;
    why << "vpm: relative volume error " << error << " after " << s.vpm_steps << " meshings (tolerance "
        << options.vpm_tolerance
        << (s.termination == Termination::Converged ? ")" : ", meshing limit reached)");
    s.message = why.str();
    s.thresholds.volume_preserving = ta;
    s.thresholds.threshold = ta;
    s.thresholds.voxels_above = s.histogram.countAtOrAbove(ta);
    s.thresholds.volume_above = s.thresholds.voxels_above * s.histogram.voxel_volume;
  }
  s.seconds_mesh = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  s.topology = analyzeTopology(mesh);
  s.enclosed_volume = enclosedVolume(mesh);
  s.surface_area = surfaceArea(mesh);
  return mesh;
}

}  // namespace vdbscan
