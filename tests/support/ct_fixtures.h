// Shared CT fixtures of the tests and the benchmarks (header-only, so that benchmarks/ can
// include it too): the CT accuracy paper's scanner and its test part placed off the sample
// lattice.
#pragma once

#include <Eigen/Geometry>

#include "vdbscan/geometry/mesh.h"
#include "vdbscan/synth/ct_phantom.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan::test {

enum class CtUnits { Metres, Millimetres };

/// The paper's scanner (GE CE1200, the reference parameters of its table): 0.205 mm pixels,
/// 1.5 mm slice thickness, 1 mm between slices, and an in-plane point spread of a Gaussian of
/// sigma 0.3 mm (FWHM 0.71 mm, MTF 10 % at 11 lp/cm: a medical scanner's sharp kernel, the
/// scale of the paper's edge erosion), 2 mm of air around the part. The values (air,
/// material, noise), the tilt and the sub-sampling stay the library's defaults: set them.
inline CtPhantomOptions paperScanner(CtUnits units = CtUnits::Metres) {
  CtPhantomOptions o;
  if (units == CtUnits::Metres) {
    o.spacing = openvdb::Vec3d(0.205e-3, 0.205e-3, 1.0e-3);
    o.slice_thickness = 1.5e-3;
    o.blur_sigma = 0.3e-3;
    o.margin = 2.0e-3;
  } else {
    o.spacing = openvdb::Vec3d(0.205, 0.205, 1.0);
    o.slice_thickness = 1.5;
    o.blur_sigma = 0.3;
    o.margin = 2.0;
  }
  return o;
}

/// The paper's test part (the `test-part` scene, 0.01 x 0.04 x 0.09 m, centred at the origin)
/// moved by `shift` so that no face lies on a sample or sub-sample position, as a real part
/// would not.
inline Mesh shiftedTestPart(const Eigen::Vector3d& shift) {
  Mesh m = makeScene("test-part");
  m.transform(Eigen::Affine3d(Eigen::Translation3d(shift)));
  return m;
}

}  // namespace vdbscan::test
