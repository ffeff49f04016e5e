// Independent checks of mesh topology and measures for the mesher tests: a face-list
// manifold checker written without the mesher's tables, so that it can prove the guarantee.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <numeric>
#include <string>
#include <unordered_map>
#include <vector>

#include "vdbscan/geometry/mesh.h"

namespace vdbscan::test {

struct TopologyReport {
  bool closed = false;              ///< every edge has exactly two faces
  bool oriented = false;            ///< every directed edge occurs once (neighbours agree)
  bool vertex_manifold = false;     ///< the faces around every vertex form one disc (one cycle)
  bool no_degenerate = false;       ///< no face repeats a vertex; every vertex is used
  long long boundary_edges = 0;     ///< edges with one face
  long long nonmanifold_edges = 0;  ///< edges with three or more faces
  long long bad_vertices = 0;
  int components = 0;
  long long euler = 0;  ///< V - E + F
  int genus = -1;       ///< sum over components, when closed and manifold
  std::string problem;  ///< first problem found, for the failure message
  bool ok() const { return closed && oriented && vertex_manifold && no_degenerate; }
};

inline std::vector<std::vector<int>> facesOf(const Mesh& m) {
  std::vector<std::vector<int>> f;
  f.reserve(m.faceCount());
  for (const auto& t : m.triangles) f.push_back({t[0], t[1], t[2]});
  for (const auto& q : m.quads) f.push_back({q[0], q[1], q[2], q[3]});
  return f;
}

inline TopologyReport checkTopology(const Mesh& m) {
  TopologyReport r;
  const auto faces = facesOf(m);
  const long long nv = static_cast<long long>(m.vertices.size());
  std::map<std::pair<int, int>, int> directed;  // directed edge -> count
  std::vector<int> used(static_cast<std::size_t>(nv), 0);
  r.no_degenerate = true;
  for (const auto& f : faces) {
    for (std::size_t i = 0; i < f.size(); ++i) {
      if (f[i] < 0 || f[i] >= nv) {
        r.no_degenerate = false;
        r.problem = "index out of range";
        return r;
      }
      used[static_cast<std::size_t>(f[i])]++;
      for (std::size_t j = i + 1; j < f.size(); ++j) {
        if (f[i] == f[j]) {
          r.no_degenerate = false;
          if (r.problem.empty()) r.problem = "face repeats vertex " + std::to_string(f[i]);
        }
      }
      directed[{f[i], f[(i + 1) % f.size()]}]++;
    }
  }
  for (long long v = 0; v < nv; ++v) {
    if (!used[static_cast<std::size_t>(v)]) {
      r.no_degenerate = false;
      if (r.problem.empty()) r.problem = "unused vertex " + std::to_string(v);
    }
  }
  r.oriented = true;
  std::map<std::pair<int, int>, int> undirected;
  for (const auto& [e, c] : directed) {
    if (c != 1) {
      r.oriented = false;
      if (r.problem.empty()) r.problem = "directed edge repeated";
    }
    undirected[{std::min(e.first, e.second), std::max(e.first, e.second)}] += c;
  }
  for (const auto& [e, c] : undirected) {
    if (c == 1) r.boundary_edges++;
    if (c > 2) r.nonmanifold_edges++;
    if (c == 2 && !(directed.count({e.first, e.second}) && directed.count({e.second, e.first})))
      r.oriented = false;
  }
  r.closed = r.boundary_edges == 0 && r.nonmanifold_edges == 0;
  if (!r.closed && r.problem.empty()) {
    r.problem = std::to_string(r.boundary_edges) + " boundary and " + std::to_string(r.nonmanifold_edges) +
                " non-manifold edges";
  }
  // Vertex fans: walk around each vertex through the faces; one cycle must visit them all.
  std::vector<std::vector<std::pair<int, int>>> around(static_cast<std::size_t>(nv));  // (prev, next)
  for (const auto& f : faces) {
    const std::size_t n = f.size();
    for (std::size_t i = 0; i < n; ++i) {
      around[static_cast<std::size_t>(f[i])].push_back({f[(i + n - 1) % n], f[(i + 1) % n]});
    }
  }
  r.vertex_manifold = true;
  for (long long v = 0; v < nv; ++v) {
    const auto& fan = around[static_cast<std::size_t>(v)];
    if (fan.empty()) continue;
    std::unordered_map<int, int> by_prev;
    bool dup = false;
    for (std::size_t i = 0; i < fan.size(); ++i) {
      if (!by_prev.emplace(fan[i].first, static_cast<int>(i)).second) dup = true;
    }
    std::size_t steps = 0;
    int cur = 0;
    bool broken = dup;
    while (!broken) {
      ++steps;
      auto it = by_prev.find(fan[static_cast<std::size_t>(cur)].second);
      if (it == by_prev.end()) {
        broken = true;
        break;
      }
      cur = it->second;
      if (cur == 0) break;
      if (steps > fan.size()) broken = true;
    }
    if (broken || steps != fan.size()) {
      r.vertex_manifold = false;
      r.bad_vertices++;
      if (r.problem.empty()) r.problem = "vertex " + std::to_string(v) + " fan is not one disc";
    }
  }
  // Components and Euler characteristic.
  std::vector<int> parent(static_cast<std::size_t>(nv));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[static_cast<std::size_t>(x)] != x) {
      parent[static_cast<std::size_t>(x)] =
          parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(x)])];
      x = parent[static_cast<std::size_t>(x)];
    }
    return x;
  };
  for (const auto& f : faces) {
    for (std::size_t i = 1; i < f.size(); ++i) parent[static_cast<std::size_t>(find(f[i]))] = find(f[0]);
  }
  for (long long v = 0; v < nv; ++v) {
    if (used[static_cast<std::size_t>(v)] && find(static_cast<int>(v)) == v) r.components++;
  }
  r.euler = nv - static_cast<long long>(undirected.size()) + static_cast<long long>(faces.size());
  if (r.ok()) r.genus = static_cast<int>((2LL * r.components - r.euler) / 2);
  return r;
}

/// Sum of the areas of the faces (quads split into two triangles by a fan).
inline double surfaceAreaOf(const Mesh& m) {
  double a = 0;
  for (const auto& f : facesOf(m)) {
    const Eigen::Vector3d& p0 = m.vertices[static_cast<std::size_t>(f[0])];
    for (std::size_t i = 1; i + 1 < f.size(); ++i) {
      a += 0.5 * (m.vertices[static_cast<std::size_t>(f[i])] - p0)
                     .cross(m.vertices[static_cast<std::size_t>(f[i + 1])] - p0)
                     .norm();
    }
  }
  return a;
}

/// Signed enclosed volume (positive when faces are counter-clockwise seen from outside).
inline double enclosedVolumeOf(const Mesh& m) {
  double v = 0;
  for (const auto& f : facesOf(m)) {
    const Eigen::Vector3d& p0 = m.vertices[static_cast<std::size_t>(f[0])];
    for (std::size_t i = 1; i + 1 < f.size(); ++i) {
      v += p0.dot(m.vertices[static_cast<std::size_t>(f[i])].cross(
               m.vertices[static_cast<std::size_t>(f[i + 1])])) /
           6.0;
    }
  }
  return v;
}

/// A mesh in a canonical order, for comparing meshes "up to order": vertices (position, then
/// normal, then colour) sorted, faces renumbered, each face's cycle started at its smallest
/// vertex number and the faces sorted (triangles and quads apart). Two meshes with the same
/// vertices and the same faces (as cycles of vertices) give equal canonical meshes; vertices
/// that coincide in every attribute are merged first, so their order cannot matter.
inline Mesh canonicalMesh(const Mesh& m) {
  using Key = std::array<double, 9>;
  auto key = [&](std::size_t i) {
    Key k{};
    for (int a = 0; a < 3; ++a) k[std::size_t(a)] = m.vertices[i][a];
    if (m.hasNormals())
      for (int a = 0; a < 3; ++a) k[3 + std::size_t(a)] = m.normals[i][a];
    if (m.hasColors())
      for (int a = 0; a < 3; ++a) k[6 + std::size_t(a)] = m.colors[i][std::size_t(a)];
    return k;
  };
  std::vector<std::size_t> order(m.vertices.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::vector<Key> keys(m.vertices.size());
  for (std::size_t i = 0; i < keys.size(); ++i) keys[i] = key(i);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return keys[a] < keys[b]; });
  Mesh c;
  std::vector<int> renumber(m.vertices.size(), -1);
  for (std::size_t r = 0; r < order.size(); ++r) {
    const std::size_t i = order[r];
    if (r > 0 && keys[i] == keys[order[r - 1]]) {
      renumber[i] = int(c.vertices.size()) - 1;
      continue;
    }
    renumber[i] = int(c.vertices.size());
    c.vertices.push_back(m.vertices[i]);
    if (m.hasNormals()) c.normals.push_back(m.normals[i]);
    if (m.hasColors()) c.colors.push_back(m.colors[i]);
  }
  auto rotated = [](std::vector<int> f) {
    std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
    return f;
  };
  std::vector<std::vector<int>> tris, quads;
  for (const auto& t : m.triangles)
    tris.push_back(
        rotated({renumber[std::size_t(t[0])], renumber[std::size_t(t[1])], renumber[std::size_t(t[2])]}));
  for (const auto& q : m.quads)
    quads.push_back(rotated({renumber[std::size_t(q[0])], renumber[std::size_t(q[1])],
                             renumber[std::size_t(q[2])], renumber[std::size_t(q[3])]}));
  std::sort(tris.begin(), tris.end());
  std::sort(quads.begin(), quads.end());
  for (const auto& t : tris) c.triangles.emplace_back(t[0], t[1], t[2]);
  for (const auto& q : quads) c.quads.emplace_back(q[0], q[1], q[2], q[3]);
  return c;
}

/// Empty when `a` and `b` are the same mesh up to order (canonicalMesh), else the first
/// difference.
inline std::string compareUpToOrder(const Mesh& a, const Mesh& b) {
  const Mesh ca = canonicalMesh(a), cb = canonicalMesh(b);
  if (ca.vertices.size() != cb.vertices.size())
    return "vertices " + std::to_string(ca.vertices.size()) + " vs " + std::to_string(cb.vertices.size());
  if (ca.triangles.size() != cb.triangles.size())
    return "triangles " + std::to_string(ca.triangles.size()) + " vs " + std::to_string(cb.triangles.size());
  if (ca.quads.size() != cb.quads.size())
    return "quads " + std::to_string(ca.quads.size()) + " vs " + std::to_string(cb.quads.size());
  for (std::size_t i = 0; i < ca.vertices.size(); ++i) {
    if (ca.vertices[i] != cb.vertices[i]) return "vertex " + std::to_string(i) + " differs";
    if (ca.hasNormals() != cb.hasNormals() || (ca.hasNormals() && ca.normals[i] != cb.normals[i]))
      return "normal " + std::to_string(i) + " differs";
  }
  for (std::size_t i = 0; i < ca.triangles.size(); ++i)
    if (ca.triangles[i] != cb.triangles[i]) return "triangle " + std::to_string(i) + " differs";
  for (std::size_t i = 0; i < ca.quads.size(); ++i)
    if (ca.quads[i] != cb.quads[i]) return "quad " + std::to_string(i) + " differs";
  return "";
}

}  // namespace vdbscan::test
