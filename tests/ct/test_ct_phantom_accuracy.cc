// The CT paper's acceptance on a simulated scan: its test part (aluminium block 1 x 4 x 9 cm)
// scanned like the paper (0.205 mm pixels, 1.5 mm slices every 1 mm), thresholded with the
// volume-preserving method and meshed: the mesh must enclose the part's volume within 0.1 %.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "support/test_support.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

/// The paper's scanner (GE CE1200, reference parameters of its table): 0.205 mm pixels, slice
/// thickness 1.5 mm, inter-slice distance 1 mm. The in-plane point-spread function is a
/// Gaussian of sigma 0.3 mm (FWHM 0.71 mm, MTF 10 % at 11 lp/cm): the resolution of a medical
/// scanner's sharp reconstruction kernel, and the scale of the paper's edge erosion (median
/// 0.34 mm). Aluminium 2.7 g/cm^3 at about 2000 HU against air at -1000; 12-bit-like noise of
/// 10 HU.
CtPhantomOptions paperScanner(double tilt_deg) {
  CtPhantomOptions o;
  o.spacing = openvdb::Vec3d(0.205e-3, 0.205e-3, 1.0e-3);
  o.slice_thickness = 1.5e-3;
  o.blur_sigma = 0.3e-3;
  o.tilt_deg = tilt_deg;
  o.background_value = -1000.0;
  o.material_value = 2000.0;
  o.noise_sigma = 10.0;
  o.parallelism.threads = 2;
  return o;
}

/// Distance of `p` (part frame) to the surface of the axis-aligned box of half-extents `h`
/// centred at `c`, and the distance to its nearest edge.
void boxDistances(const Eigen::Vector3d& p, const Eigen::Vector3d& c, const Eigen::Vector3d& h,
                  double* surface, double* edge) {
  const Eigen::Vector3d q = (p - c).cwiseAbs() - h;  // per axis: < 0 inside that slab
  const double outside = q.cwiseMax(0.0).norm();
  *surface = outside > 0 ? outside : -q.maxCoeff();
  // The two axes whose faces are nearest to p make the nearest edge.
  Eigen::Vector3d a = q.cwiseAbs();
  std::sort(a.data(), a.data() + 3);
  *edge = std::hypot(a[0], a[1]);
}

struct ScanResult {
  double count_error = 0, refined_error = 0;
  double median_all = 0, median_flat = 0;
  CtSurfaceSummary s;
};

ScanResult scanAndMesh(double tilt_deg) {
  // Off the lattice by a fraction of a voxel, as a real part would be.
  const Eigen::Vector3d shift(0.071e-3, -0.043e-3, 0.29e-3);
  Mesh part = makeScene("test-part");
  part.transform(Eigen::Affine3d(Eigen::Translation3d(shift)));
  const double reference = sceneInfo("test-part").volume;
  CtPhantomSummary ps;
  Workspace ws = makeCtPhantom(part, paperScanner(tilt_deg), &ps);
  const auto& density = *ws.get<openvdb::FloatGrid>("density");
  CtSurfaceOptions o;
  o.threshold.method = ThresholdMethod::VolumePreserving;
  o.threshold.reference_volume = reference;
  o.histogram.bins = 3000;  // 1 HU bins over the noisy -1000 .. 2000 range
  o.triangles = true;
  o.normals = false;
  o.parallelism.threads = 2;
  ScanResult r;
  o.refine_vpm = false;
  CtSurfaceSummary count;
  extractCtSurface(density, o, &count);
  r.count_error = count.enclosed_volume / reference - 1.0;
  o.refine_vpm = true;
  const Mesh mesh = extractCtSurface(density, o, &r.s);
  r.refined_error = r.s.enclosed_volume / reference - 1.0;
  // The paper's accuracy measures: distances of the reconstruction to the CAD surface, all
  // vertices and those on flat areas (here: farther than 2 mm from every edge).
  std::vector<double> all, flat;
  const Eigen::Isometry3d part_from_scan = ps.scan_from_part.inverse();
  for (const auto& v : mesh.vertices) {
    double d, e;
    boxDistances(part_from_scan * v, shift, Eigen::Vector3d(0.005, 0.02, 0.045), &d, &e);
    all.push_back(std::abs(d));
    if (e > 2e-3) flat.push_back(std::abs(d));
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  r.median_all = median(all);
  r.median_flat = median(flat);
  return r;
}

TEST(CtPhantomAccuracy, VolumePreservingMeshEnclosesTheReferenceVolume) {
  for (double tilt : {0.0, 45.0}) {
    const ScanResult r = scanAndMesh(tilt);
    std::printf("tilt %g: count vpm %.2f -> mesh volume error %+.4f %%; refined vpm %.2f (%d meshings) -> %+.5f %%; "
                "median distance all %.4f mm, flat %.4f mm; otsu %.1f, mpm %.1f\n",
                tilt, r.s.vpm_count_threshold, 100 * r.count_error, r.s.thresholds.threshold, r.s.vpm_steps,
                100 * r.refined_error, 1e3 * r.median_all, 1e3 * r.median_flat, r.s.thresholds.otsu,
                r.s.thresholds.moment_preserving);
    // The acceptance bound of the issue: 0.1 %. The paper defines vpm by the reconstructed
    // model's volume, which the refinement matches (tolerance 1e-5); the voxel-count first
    // guess is 0.4 % off here.
    EXPECT_LT(std::abs(r.refined_error), 1e-3) << "tilt " << tilt;
    EXPECT_LE(r.s.vpm_steps, 8);
    EXPECT_TRUE(r.s.topology.closed);
    EXPECT_TRUE(r.s.topology.manifold);
    EXPECT_EQ(r.s.topology.components, 1u);
    EXPECT_EQ(r.s.topology.genus, 0);
    // Independent of the volume: the flat faces come out where the CAD model has them. The
    // paper measures 0.03 mm median on flat areas of the real part; the simulated scan has no
    // beam hardening or scatter, so a tenth of a pixel (0.02 mm) bounds it, and the edges
    // (rounded by the 0.3 mm blur) keep the overall median under half a pixel.
    EXPECT_LT(r.median_flat, 0.02e-3) << "tilt " << tilt;
    EXPECT_LT(r.median_all, 0.1e-3) << "tilt " << tilt;
    // The threshold lies between the two levels.
    EXPECT_GT(r.s.thresholds.threshold, 0.0);
    EXPECT_LT(r.s.thresholds.threshold, 1000.0);
  }
}

}  // namespace
}  // namespace vdbscan
