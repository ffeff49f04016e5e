#include "vdbscan/geometry/mesh_ops.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include "vdbscan/core/error.h"

namespace vdbscan {

std::vector<Eigen::Vector3i> triangleList(const Mesh& mesh) {
  std::vector<Eigen::Vector3i> tris;
  tris.reserve(mesh.triangles.size() + 2 * mesh.quads.size());
  tris = mesh.triangles;
  for (const auto& q : mesh.quads)
    for (const auto& t : splitQuad(mesh.vertices, q)) tris.push_back(t);
  return tris;
}

Eigen::Vector3d triangleUnitNormal(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c) {
  const Eigen::Vector3d n = (b - a).cross(c - a);
  const double len = n.norm();
  return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
}

namespace mesh_ops_internal {

Eigen::Vector3d unitNormal(const std::vector<Eigen::Vector3d>& v, const Eigen::Vector3i& t) {
  return triangleUnitNormal(v[t[0]], v[t[1]], v[t[2]]);
}

void checkSizes(std::size_t triangles, std::size_t vertices) {
  // Half-edge ids (3 per triangle) and offsets are 32-bit.
  if (vertices >= (std::size_t{1} << 31) || triangles >= std::numeric_limits<std::uint32_t>::max() / 3) {
    throw InputError("mesh adjacency: mesh too large (" + std::to_string(triangles) + " triangles, " +
                     std::to_string(vertices) + " vertices)");
  }
}

/// The edges of `a`'s triangles, their faces and each triangle's edges: the half-edges (3t + k
/// for side k of triangle t) sorted by (lo, hi) with two stable counting sorts, by hi then by lo,
/// so that the half-edges of one edge come out together and in triangle order.
void buildEdges(MeshAdjacency* a, bool with_faces) {
  const auto& tris = a->triangles;
  const std::size_t nv = a->vertex_count;
  auto ends = [&](std::uint32_t h) {
    const Eigen::Vector3i& t = tris[h / 3];
    const int k = static_cast<int>(h % 3);
    const int p = t[k], q = t[(k + 1) % 3];
    return std::array<std::int32_t, 2>{std::min(p, q), std::max(p, q)};
  };
  std::vector<std::uint32_t> live;
  live.reserve(3 * tris.size());
  for (std::uint32_t h = 0; h < 3 * tris.size(); ++h) {
    const auto e = ends(h);
    if (e[0] != e[1]) live.push_back(h);
  }
  std::vector<std::uint32_t> count(nv + 1), by_hi(live.size()), sorted(live.size());
  auto countingSort = [&](const std::vector<std::uint32_t>& in, std::vector<std::uint32_t>& out, int end) {
    std::fill(count.begin(), count.end(), 0u);
    for (std::uint32_t h : in) ++count[ends(h)[end] + 1];
    for (std::size_t v = 0; v < nv; ++v) count[v + 1] += count[v];
    for (std::uint32_t h : in) out[count[ends(h)[end]]++] = h;
  };
  countingSort(live, by_hi, 1);
  countingSort(by_hi, sorted, 0);

  a->edges.clear();
  a->edge_face_begin.clear();
  a->edge_faces.clear();
  a->triangle_edges.assign(tris.size(), Eigen::Vector3i::Constant(-1));
  if (with_faces) a->edge_faces.reserve(sorted.size());
  std::array<std::int32_t, 2> previous{-1, -1};
  for (std::uint32_t h : sorted) {
    const auto e = ends(h);
    if (e != previous) {
      a->edges.push_back(e);
      if (with_faces) a->edge_face_begin.push_back(static_cast<std::uint32_t>(a->edge_faces.size()));
      previous = e;
    }
    a->triangle_edges[h / 3][static_cast<int>(h % 3)] = static_cast<int>(a->edges.size() - 1);
    if (with_faces) a->edge_faces.push_back(static_cast<std::int32_t>(h / 3));
  }
  if (with_faces) a->edge_face_begin.push_back(static_cast<std::uint32_t>(a->edge_faces.size()));
}

void buildVertexFaces(MeshAdjacency* a) {
  const auto& tris = a->triangles;
  a->vertex_face_begin.assign(a->vertex_count + 1, 0u);
  // Each distinct corner of a triangle once, in triangle order (so each row comes out ascending).
  auto corners = [&](std::size_t f, auto&& visit) {
    const Eigen::Vector3i& t = tris[f];
    visit(t[0]);
    if (t[1] != t[0]) visit(t[1]);
    if (t[2] != t[0] && t[2] != t[1]) visit(t[2]);
  };
  for (std::size_t f = 0; f < tris.size(); ++f) corners(f, [&](int v) { ++a->vertex_face_begin[v + 1]; });
  for (std::size_t v = 0; v < a->vertex_count; ++v) a->vertex_face_begin[v + 1] += a->vertex_face_begin[v];
  a->vertex_faces.resize(a->vertex_face_begin.back());
  std::vector<std::uint32_t> fill(a->vertex_face_begin.begin(), a->vertex_face_begin.end() - 1);
  for (std::size_t f = 0; f < tris.size(); ++f) {
    corners(f, [&](int v) { a->vertex_faces[fill[v]++] = static_cast<std::int32_t>(f); });
  }
}

}  // namespace mesh_ops_internal

using namespace mesh_ops_internal;

MeshAdjacency meshAdjacency(const Mesh& mesh) {
  mesh.validate("mesh");
  MeshAdjacency a;
  a.triangles = triangleList(mesh);
  a.vertex_count = mesh.vertices.size();
  checkSizes(a.triangles.size(), a.vertex_count);
  buildEdges(&a, true);
  buildVertexFaces(&a);
  return a;
}

std::vector<Eigen::Vector3f> faceAveragedNormals(const Mesh& mesh) {
  std::vector<Eigen::Vector3d> acc(mesh.vertices.size(), Eigen::Vector3d::Zero());
  auto addTriangle = [&](int a, int b, int c) {
    const Eigen::Vector3d n =
        (mesh.vertices[b] - mesh.vertices[a]).cross(mesh.vertices[c] - mesh.vertices[a]);
    acc[a] += n;
    acc[b] += n;
    acc[c] += n;
  };
  for (const auto& t : mesh.triangles) addTriangle(t[0], t[1], t[2]);
  for (const auto& q : mesh.quads) {
    addTriangle(q[0], q[1], q[2]);
    addTriangle(q[0], q[2], q[3]);
  }
  std::vector<Eigen::Vector3f> out(acc.size());
  for (std::size_t i = 0; i < acc.size(); ++i) {
    const double len = acc[i].norm();
    out[i] = len > 0 ? Eigen::Vector3f((acc[i] / len).cast<float>()) : Eigen::Vector3f::Zero();
  }
  return out;
}

std::vector<Eigen::Vector3d> angleWeightedNormals(const Mesh& mesh) {
  std::vector<Eigen::Vector3d> n(mesh.vertices.size(), Eigen::Vector3d::Zero());
  for (const auto& t : triangleList(mesh)) {
    const Eigen::Vector3d fn = unitNormal(mesh.vertices, t);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& p = mesh.vertices[t[k]];
      const Eigen::Vector3d u = mesh.vertices[t[(k + 1) % 3]] - p, v = mesh.vertices[t[(k + 2) % 3]] - p;
      n[t[k]] += std::atan2(u.cross(v).norm(), u.dot(v)) * fn;
    }
  }
  for (auto& v : n) {
    const double len = v.norm();
    if (len > 0) v /= len;
  }
  return n;
}

std::vector<double> dihedralAngleSums(const Mesh& mesh) {
  mesh.validate("mesh");
  MeshAdjacency a;
  a.triangles = triangleList(mesh);
  a.vertex_count = mesh.vertices.size();
  checkSizes(a.triangles.size(), a.vertex_count);
  buildEdges(&a, true);  // the vertex rows are not needed here
  std::vector<Eigen::Vector3d> fn(a.triangles.size());
  for (std::size_t f = 0; f < a.triangles.size(); ++f) fn[f] = unitNormal(mesh.vertices, a.triangles[f]);
  std::vector<double> sum(mesh.vertices.size(), 0.0);
  for (std::size_t e = 0; e < a.edgeCount(); ++e) {
    if (a.facesOnEdge(e) != 2) continue;
    const Eigen::Vector3d& n0 = fn[a.edge_faces[a.edge_face_begin[e]]];
    const Eigen::Vector3d& n1 = fn[a.edge_faces[a.edge_face_begin[e] + 1]];
    const double c = std::clamp(n0.dot(n1), -1.0, 1.0);
    const double s = n0.cross(n1).norm();
    const double angle = std::atan2(s, c) * 180.0 / M_PI;
    sum[a.edges[e][0]] += angle;
    sum[a.edges[e][1]] += angle;
  }
  return sum;
}

Mesh refineMesh(const Mesh& mesh, double max_edge) {
  if (!(max_edge > 0) || !std::isfinite(max_edge))
    throw InputError("refineMesh: max_edge must be a positive length");
  mesh.validate("mesh");
  Mesh out;
  out.vertices = mesh.vertices;
  out.triangles = triangleList(mesh);
  const double max2 = max_edge * max_edge;
  constexpr std::size_t kMaxTriangles = 50'000'000;
  // Every triangle of the result has edges <= max_edge, hence an area <= sqrt(3)/4 max_edge^2:
  // the input's area over that is a lower bound on the count, known before any work (issue
  // #23: --samples 1e-9 refined for a minute and 3 GB before this check failed).
  {
    double area = 0;
    for (const auto& t : out.triangles) {
      area += 0.5 *
              (out.vertices[t[1]] - out.vertices[t[0]]).cross(out.vertices[t[2]] - out.vertices[t[0]]).norm();
    }
    const double at_least = area / (std::sqrt(3.0) / 4.0 * max2);
    if (!(at_least <= double(kMaxTriangles))) {
      std::ostringstream os;
      os << "refineMesh: edges of at most " << max_edge << " would need at least " << std::setprecision(3)
         << at_least << " triangles (the limit is " << kMaxTriangles << "); choose a larger spacing";
      throw InputError(os.str());
    }
  }
  MeshAdjacency a;
  for (;;) {
    a.triangles = std::move(out.triangles);
    a.vertex_count = out.vertices.size();
    checkSizes(a.triangles.size(), a.vertex_count);
    buildEdges(&a, false);
    // New vertices in the order their edges are first met, triangle by triangle.
    std::vector<int> mid(a.edgeCount(), -1);
    bool split = false;
    for (std::size_t f = 0; f < a.triangles.size(); ++f) {
      const Eigen::Vector3i& t = a.triangles[f];
      for (int k = 0; k < 3; ++k) {
        const int e = a.triangle_edges[f][k];
        if (e < 0 || mid[e] >= 0) continue;
        const int p = t[k], q = t[(k + 1) % 3];
        if ((out.vertices[p] - out.vertices[q]).squaredNorm() > max2) {
          mid[e] = static_cast<int>(out.vertices.size());
          out.vertices.push_back(0.5 * (out.vertices[p] + out.vertices[q]));
          split = true;
        }
      }
    }
    if (!split) {
      out.triangles = std::move(a.triangles);
      break;
    }
    std::vector<Eigen::Vector3i> next;
    next.reserve(a.triangles.size() * 3);
    for (std::size_t f = 0; f < a.triangles.size(); ++f) {
      const Eigen::Vector3i& t = a.triangles[f];
      int m[3];  // m[k]: midpoint of edge (t[k], t[k+1]) or -1
      int splits = 0;
      for (int k = 0; k < 3; ++k) {
        const int e = a.triangle_edges[f][k];
        m[k] = e < 0 ? -1 : mid[e];
        splits += m[k] >= 0;
      }
      if (splits == 0) {
        next.push_back(t);
      } else if (splits == 3) {
        next.emplace_back(t[0], m[0], m[2]);
        next.emplace_back(m[0], t[1], m[1]);
        next.emplace_back(m[2], m[1], t[2]);
        next.emplace_back(m[0], m[1], m[2]);
      } else if (splits == 1) {
        int k = 0;
        while (m[k] < 0) ++k;
        const int p = t[k], q = t[(k + 1) % 3], r = t[(k + 2) % 3];
        next.emplace_back(p, m[k], r);
        next.emplace_back(m[k], q, r);
      } else {
        int k = 0;  // the edge that is not split: (t[k], t[k+1]); the others are split
        while (m[k] >= 0) ++k;
        const int p = t[k], q = t[(k + 1) % 3], r = t[(k + 2) % 3];
        const int mqr = m[(k + 1) % 3], mrp = m[(k + 2) % 3];
        next.emplace_back(mrp, mqr, r);
        // Quad p, q, mqr, mrp: cut along its shorter diagonal.
        const double d_p = (out.vertices[p] - out.vertices[mqr]).squaredNorm();
        if (d_p <= (out.vertices[q] - out.vertices[mrp]).squaredNorm()) {
          next.emplace_back(p, q, mqr);
          next.emplace_back(p, mqr, mrp);
        } else {
          next.emplace_back(p, q, mrp);
          next.emplace_back(q, mqr, mrp);
        }
      }
    }
    if (next.size() > kMaxTriangles) {
      std::ostringstream os;
      os << "refineMesh: edges of at most " << max_edge << " would need more than " << kMaxTriangles
         << " triangles; choose a larger spacing";
      throw InputError(os.str());
    }
    out.triangles = std::move(next);
  }
  return out;
}

void samplePointsOnSurface(const Mesh& mesh, std::size_t count, std::uint32_t seed,
                           std::vector<Eigen::Vector3d>* points, std::vector<Eigen::Vector3d>* normals) {
  mesh.validate("mesh");
  const auto tris = triangleList(mesh);
  std::vector<double> area;
  area.reserve(tris.size());
  double total = 0;
  for (const auto& t : tris) {
    area.push_back(
        (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm());
    total += area.back();
  }
  if (!(total > 0)) throw InputError("samplePointsOnSurface: the mesh has no area");
  std::mt19937 rng(seed);
  std::discrete_distribution<std::size_t> face(area.begin(), area.end());
  std::uniform_real_distribution<double> u(0, 1);
  for (std::size_t k = 0; k < count; ++k) {
    const auto& t = tris[face(rng)];
    double a = u(rng), b = u(rng);
    if (a + b > 1) {  // fold the square onto the triangle: uniform by area
      a = 1 - a;
      b = 1 - b;
    }
    const Eigen::Vector3d &p0 = mesh.vertices[t[0]], &p1 = mesh.vertices[t[1]], &p2 = mesh.vertices[t[2]];
    points->push_back(p0 + a * (p1 - p0) + b * (p2 - p0));
    if (normals) normals->push_back(unitNormal(mesh.vertices, t));
  }
}

}  // namespace vdbscan
