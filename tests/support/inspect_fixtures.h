// The inspection fixtures shared by the tests (tests/inspect, tests/cli, tests/geometry) and
// the benchmarks (benchmarks/bench_inspect.cc): the CT accuracy paper's test part as a CAD
// model in mm, and reconstructions of it whose deviations are known exactly. Header-only, so
// that the benchmarks use it without the test support library (and a test that uses only
// boxFacesAt and rigidMotion needs no simulator).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/rigid.h"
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

// The any-pose ICP cases of tests/inspect/test_icp.cc and of benchmarks/bench_inspect.cc's
// 50-pose acceptance (BM_IcpFromAnyPose50).
// An irregular tetrahedron: no symmetry, distinct principal axes, so its pose is unique.
inline Mesh icpPart() {
  Mesh m;
  m.vertices = {{0, 0, 0}, {60, 0, 0}, {10, 45, 0}, {15, 12, 35}};
  m.triangles = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {2, 0, 3}};
  return m;
}

// Source: the part refined to 1.5-voxel edges, in the source frame (truth^-1 applied, so that
// target_from_source = truth), 10 % of the vertices replaced by outliers up to 10 voxels off
// the surface, and every vertex within 8 voxels of one point of a face removed (the hole).
inline std::vector<Eigen::Vector3d> damagedSource(const Eigen::Affine3d& truth, unsigned seed) {
  const Mesh fine = refineMesh(icpPart(), 1.5);
  const Eigen::Vector3d hole_center(20, 15, 0);  // on the bottom face z = 0
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-10, 10);
  std::vector<Eigen::Vector3d> out;
  std::size_t i = 0;
  for (const auto& v : fine.vertices) {
    if ((v - hole_center).norm() < 8) continue;
    Eigen::Vector3d p = v;
    if (i++ % 10 == 0) p += Eigen::Vector3d(u(rng), u(rng), u(rng));  // outlier
    out.push_back(truth.inverse() * p);
  }
  return out;
}

// A rotation uniform over SO(3) (a normalised Gaussian quaternion) and a translation of up to
// `reach` per axis.
inline Eigen::Affine3d randomPose(std::mt19937& rng, double reach) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(-reach, reach);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return T;
}

// The pose error of a registration of the box-shaped part, up to the part's symmetry: a box
// centred on the origin is the same after a half turn about any of its axes, so any of these 4
// poses measures the same deviations. Returns the smallest rotation error (degrees) and that
// pose's translation error.
inline std::pair<double, double> errorUpToBoxSymmetry(const Eigen::Affine3d& err) {
  std::pair<double, double> best{1e9, 1e9};
  for (const Eigen::Vector3d& d : {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, -1, -1),
                                   Eigen::Vector3d(-1, 1, -1), Eigen::Vector3d(-1, -1, 1)}) {
    Eigen::Affine3d S = Eigen::Affine3d::Identity();
    S.linear() = d.asDiagonal();
    const Eigen::Affine3d e = S * err;
    const double deg = rotationAngleDeg(e.linear());
    if (deg < best.first) best = {deg, e.translation().norm()};
  }
  return best;
}

}  // namespace vdbscan::test
