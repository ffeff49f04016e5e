// The inspection fixtures shared by the tests (tests/inspect, tests/cli, tests/geometry) and
// the benchmarks (benchmarks/bench_inspect.cc): the CT accuracy paper's test part as a CAD
// model in mm, and reconstructions of it whose deviations are known exactly. Header-only, so
// that the benchmarks use it without the test support library (and a test that uses only
// boxFacesAt and rigidMotion needs no simulator).
#pragma once

#include <Eigen/Geometry>
#include <cmath>

#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan::test {

/// The paper's aluminium block as CAD: the `test-part` scene x 1000, a 10 x 40 x 90 mm box
/// centred on the origin (12 triangles), in mm.
inline Mesh cadPart() {
  SceneOptions so;
  so.scale = 1000;
  return makeScene("test-part", so);
}

/// The CAD part refined to edges of at most `edge` mm, every vertex then moved by `offset` mm
/// along each axis away from the centre (v += offset * sign(v)): the box grown (offset > 0) or
/// eroded (offset < 0) by |offset| on every side. Eroded, a CAD face vertex is |offset| from
/// it, an edge vertex |offset| sqrt 2 and a corner |offset| sqrt 3: the erosion pattern of a
/// CT reconstruction, exactly.
inline Mesh offsetPart(double edge, double offset) {
  Mesh m = refineMesh(cadPart(), edge);
  for (auto& v : m.vertices) v += offset * v.cwiseSign();
  return m;
}

/// How many faces of the box of half sizes `half` centred on the origin `v` lies on (to 1e-9):
/// 1 on a face, 2 on an edge, 3 at a corner, 0 elsewhere.
inline int boxFacesAt(const Eigen::Vector3d& v, const Eigen::Vector3d& half = Eigen::Vector3d(5, 20, 45)) {
  int n = 0;
  for (int k = 0; k < 3; ++k) n += std::abs(std::abs(v[k]) - half[k]) < 1e-9;
  return n;
}

/// A rotation by `degrees` about `axis` (normalised here), then the translation `t`.
inline Eigen::Affine3d rigidMotion(double degrees, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  T.linear() = Eigen::AngleAxisd(degrees * M_PI / 180, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

}  // namespace vdbscan::test
