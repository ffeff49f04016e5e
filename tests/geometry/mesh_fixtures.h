// Meshes of known topology and geometry, built here so that the mesh tests depend on nothing
// but the Mesh type (used by tests/geometry and tests/io).
#pragma once

#include <cmath>
#include <map>
#include <utility>

#include "vdbscan/geometry/mesh.h"

namespace vdbscan::test {

/// Axis-aligned cube [0, side]^3 of 8 vertices and 6 outward counter-clockwise quads.
inline Mesh cubeMesh(double side = 1.0) {
  Mesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back(side * (i & 1), side * ((i >> 1) & 1), side * ((i >> 2) & 1));
  }
  m.quads = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  return m;
}

/// Icosahedron subdivided `levels` times (20 * 4^levels triangles), vertices on the sphere of
/// `radius` about `centre`, outward counter-clockwise, unit vertex normals.
inline Mesh icosphere(int levels, double radius = 1.0,
                      const Eigen::Vector3d& centre = Eigen::Vector3d::Zero()) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> p = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                    {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                    {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& v : p) v.normalize();
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      p.push_back((p[a] + p[b]).normalized());
      const int id = static_cast<int>(p.size()) - 1;
      midpoint.emplace(key, id);
      return id;
    };
    std::vector<Eigen::Vector3i> g;
    g.reserve(4 * f.size());
    for (const auto& tri : f) {
      const int ab = mid(tri[0], tri[1]), bc = mid(tri[1], tri[2]), ca = mid(tri[2], tri[0]);
      g.emplace_back(tri[0], ab, ca);
      g.emplace_back(tri[1], bc, ab);
      g.emplace_back(tri[2], ca, bc);
      g.emplace_back(ab, bc, ca);
    }
    f.swap(g);
  }
  Mesh m;
  for (const auto& v : p) {
    m.vertices.push_back(centre + radius * v);
    m.normals.push_back(v.cast<float>());
  }
  m.triangles = f;
  return m;
}

/// Torus about the z axis: a grid of nu x nv quads, major radius R, tube radius r, outward.
inline Mesh torusMesh(int nu, int nv, double R = 2.0, double r = 0.5) {
  Mesh m;
  const double pi = std::acos(-1.0);
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * pi * i / nu, v = 2 * pi * j / nv;
      m.vertices.emplace_back((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u),
                              r * std::sin(v));
    }
  }
  auto id = [&](int i, int j) { return (i % nu) * nv + (j % nv); };
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      m.quads.emplace_back(id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
    }
  }
  return m;
}

/// Connected sum of two tori (genus 2): one quad removed from each and the two square holes
/// joined by a tube of four quads, orientation kept consistent.
inline Mesh doubleTorus() {
  Mesh a = torusMesh(12, 8);
  Mesh b = torusMesh(12, 8);
  b.transform(Eigen::Affine3d(Eigen::Translation3d(6, 0, 0)));
  const Eigen::Vector4i qa = a.quads.front();
  const Eigen::Vector4i qb = b.quads.front();
  a.quads.erase(a.quads.begin());
  b.quads.erase(b.quads.begin());
  const int off = static_cast<int>(a.vertices.size());
  a.append(b);
  for (int i = 0; i < 4; ++i) {
    // Quad i runs along the removed face's edge a_i -> a_i+1 and along b_m -> b_m+1 with
    // m = 3 - i, so that neighbouring tube quads meet with opposite directions.
    const int m = (3 - i + 4) % 4;
    a.quads.emplace_back(qa[i], qa[(i + 1) % 4], off + qb[m], off + qb[(m + 1) % 4]);
  }
  return a;
}

/// Two closed cones (sides plus a cap each) touching at their shared apex, vertex 0: every
/// edge has two faces, but vertex 0's faces form two fans.
inline Mesh bowTie(int n = 8) {
  Mesh m;
  const double pi = std::acos(-1.0);
  m.vertices.emplace_back(0, 0, 0);
  for (int side = 0; side < 2; ++side) {
    const double z = side == 0 ? -1.0 : 1.0;
    const int centre = static_cast<int>(m.vertices.size());
    m.vertices.emplace_back(0, 0, z);
    const int ring = centre + 1;
    for (int i = 0; i < n; ++i) {
      m.vertices.emplace_back(std::cos(2 * pi * i / n), std::sin(2 * pi * i / n), z);
    }
    for (int i = 0; i < n; ++i) {
      const int r0 = ring + i, r1 = ring + (i + 1) % n;
      if (side == 0) {
        m.triangles.emplace_back(0, r0, r1);
        m.triangles.emplace_back(centre, r1, r0);
      } else {
        m.triangles.emplace_back(0, r1, r0);
        m.triangles.emplace_back(centre, r0, r1);
      }
    }
  }
  return m;
}

}  // namespace vdbscan::test
