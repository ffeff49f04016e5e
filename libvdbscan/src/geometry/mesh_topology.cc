#include "vdbscan/geometry/mesh_topology.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace mesh_topology_internal {

/// Union-find with path halving and union by index (the smaller root wins), so the result
/// does not depend on the order of unions.
class DisjointSets {
 public:
  explicit DisjointSets(std::size_t n) : parent_(n) {
    std::iota(parent_.begin(), parent_.end(), std::uint32_t{0});
  }
  std::uint32_t find(std::uint32_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent_[a] = b;
  }

 private:
  std::vector<std::uint32_t> parent_;
};

/// Corners of all faces in one index space: triangle t's corners are 3t..3t+2, quad q's are
/// 3T+4q..3T+4q+3. A corner also names the half-edge that leaves it.
struct Corners {
  const Mesh& mesh;
  std::size_t tri_corners;

  explicit Corners(const Mesh& m) : mesh(m), tri_corners(3 * m.triangles.size()) {}
  std::size_t size() const { return tri_corners + 4 * mesh.quads.size(); }
  int vertex(std::size_t c) const {
    if (c < tri_corners) return mesh.triangles[c / 3][static_cast<int>(c % 3)];
    const std::size_t d = c - tri_corners;
    return mesh.quads[d / 4][static_cast<int>(d % 4)];
  }
  std::size_t next(std::size_t c) const {
    if (c < tri_corners) return c - c % 3 + (c % 3 + 1) % 3;
    const std::size_t d = c - tri_corners;
    return tri_corners + d - d % 4 + (d % 4 + 1) % 4;
  }
  /// Face index in the same combined order (triangles first).
  std::size_t face(std::size_t c) const {
    return c < tri_corners ? c / 3 : mesh.triangles.size() + (c - tri_corners) / 4;
  }
};

bool degenerateTriangle(const Eigen::Vector3i& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }

bool degenerateQuad(const Eigen::Vector4i& q) {
  return q[0] == q[1] || q[0] == q[2] || q[0] == q[3] || q[1] == q[2] || q[1] == q[3] || q[2] == q[3];
}

}  // namespace mesh_topology_internal

using namespace mesh_topology_internal;

MeshTopology analyzeTopology(const Mesh& mesh) {
  mesh.validate("analyzeTopology");
  MeshTopology topo;
  const std::size_t n_vertices = mesh.vertices.size();
  const Corners corners(mesh);
  const std::size_t n_corners = corners.size();
  if (n_corners >= std::numeric_limits<std::uint32_t>::max() ||
      n_vertices >= std::numeric_limits<std::uint32_t>::max()) {
    throw InputError("analyzeTopology: mesh too large (" + std::to_string(mesh.faceCount()) + " faces)");
  }

  // Which faces take part: degenerate ones are set aside once, here.
  std::vector<char> live_face(mesh.faceCount(), 1);
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    if (degenerateTriangle(mesh.triangles[i])) live_face[i] = 0;
  }
  for (std::size_t i = 0; i < mesh.quads.size(); ++i) {
    if (degenerateQuad(mesh.quads[i])) live_face[mesh.triangles.size() + i] = 0;
  }
  for (char live : live_face) {
    if (live) ++topo.face_count;
  }
  topo.degenerate_faces = mesh.faceCount() - topo.face_count;

  // Bucket each half-edge under its smaller vertex (a counting sort): every undirected edge
  // then lives in one short bucket, found without hashing or a global sort.
  std::vector<std::uint32_t> offset(n_vertices + 1, 0);
  for (std::size_t c = 0; c < n_corners; ++c) {
    if (!live_face[corners.face(c)]) continue;
    const int a = corners.vertex(c), b = corners.vertex(corners.next(c));
    ++offset[std::min(a, b) + 1];
  }
  for (std::size_t v = 0; v < n_vertices; ++v) offset[v + 1] += offset[v];
  struct Entry {
    std::int32_t other;    // the larger vertex of the edge
    std::uint32_t corner;  // half-edge leaving this corner
  };
  std::vector<Entry> entries(offset[n_vertices]);
  {
    std::vector<std::uint32_t> fill(offset.begin(), offset.end() - 1);
    for (std::size_t c = 0; c < n_corners; ++c) {
      if (!live_face[corners.face(c)]) continue;
      const int a = corners.vertex(c), b = corners.vertex(corners.next(c));
      entries[fill[std::min(a, b)]++] = {std::max(a, b), static_cast<std::uint32_t>(c)};
    }
  }

  DisjointSets fans(n_corners);
  std::vector<char> on_nonmanifold_edge(n_vertices, 0);
  auto corner_at = [&](std::uint32_t c, int v) -> std::uint32_t {
    return corners.vertex(c) == v ? c : static_cast<std::uint32_t>(corners.next(c));
  };
  for (std::size_t lo = 0; lo < n_vertices; ++lo) {
    Entry* begin = entries.data() + offset[lo];
    Entry* end = entries.data() + offset[lo + 1];
    std::sort(begin, end, [](const Entry& x, const Entry& y) {
      return x.other != y.other ? x.other < y.other : x.corner < y.corner;
    });
    const int v_lo = static_cast<int>(lo);
    for (Entry* g = begin; g != end;) {
      Entry* h = g;
      while (h != end && h->other == g->other) ++h;
      const std::size_t faces_on_edge = static_cast<std::size_t>(h - g);
      const int v_hi = g->other;
      ++topo.edge_count;
      if (faces_on_edge == 1) {
        ++topo.boundary_edges;
      } else if (faces_on_edge > 2) {
        ++topo.nonmanifold_edges;
        on_nonmanifold_edge[v_lo] = on_nonmanifold_edge[v_hi] = 1;
      } else {
        const bool forward0 = corners.vertex(g[0].corner) == v_lo;
        const bool forward1 = corners.vertex(g[1].corner) == v_lo;
        if (forward0 == forward1) ++topo.misoriented_edges;
        // The two faces are neighbours in the fans of both end points.
        fans.unite(corner_at(g[0].corner, v_lo), corner_at(g[1].corner, v_lo));
        fans.unite(corner_at(g[0].corner, v_hi), corner_at(g[1].corner, v_hi));
      }
      g = h;
    }
  }

  // A vertex is a disc or half-disc exactly when its corners form one fan and none of its
  // edges is shared by more than two faces.
  std::vector<std::uint8_t> fan_count(n_vertices, 0);
  DisjointSets parts(n_vertices);
  for (std::size_t c = 0; c < n_corners; ++c) {
    if (!live_face[corners.face(c)]) continue;
    const int v = corners.vertex(c);
    if (fans.find(static_cast<std::uint32_t>(c)) == c && fan_count[v] < 2) ++fan_count[v];
    parts.unite(static_cast<std::uint32_t>(v), static_cast<std::uint32_t>(corners.vertex(corners.next(c))));
  }
  for (std::size_t v = 0; v < n_vertices; ++v) {
    if (fan_count[v] == 0) continue;  // unused
    ++topo.vertex_count;
    if (fan_count[v] > 1 || on_nonmanifold_edge[v]) ++topo.nonmanifold_vertices;
    if (parts.find(static_cast<std::uint32_t>(v)) == v) ++topo.components;
  }

  topo.closed = topo.face_count > 0 && topo.boundary_edges == 0;
  topo.manifold = topo.nonmanifold_edges == 0 && topo.nonmanifold_vertices == 0;
  topo.oriented = topo.misoriented_edges == 0;
  topo.euler_characteristic = static_cast<long>(topo.vertex_count) - static_cast<long>(topo.edge_count) +
                              static_cast<long>(topo.face_count);
  if (topo.closed && topo.manifold && topo.oriented) {
    // Each closed orientable component contributes 2 - 2g to the Euler characteristic.
    topo.genus = static_cast<int>(static_cast<long>(topo.components) - topo.euler_characteristic / 2);
  }
  return topo;
}

namespace {

template <typename F>
void forEachTriangle(const Mesh& mesh, F&& f) {
  for (const auto& t : mesh.triangles) f(t);
  for (const auto& q : mesh.quads) {
    const auto pair = splitQuad(mesh.vertices, q);
    f(pair[0]);
    f(pair[1]);
  }
}

}  // namespace

std::vector<int> faceComponents(const Mesh& mesh, std::size_t* count) {
  mesh_topology_internal::DisjointSets sets(mesh.vertices.size());
  auto unite_face = [&](const auto& f, int n) {
    for (int k = 1; k < n; ++k)
      sets.unite(static_cast<std::uint32_t>(f[0]), static_cast<std::uint32_t>(f[k]));
  };
  for (const auto& t : mesh.triangles) unite_face(t, 3);
  for (const auto& q : mesh.quads) unite_face(q, 4);
  std::vector<int> label_of_root(mesh.vertices.size(), -1);
  std::vector<int> out;
  out.reserve(mesh.faceCount());
  int next = 0;
  auto label = [&](int v) {
    int& l = label_of_root[sets.find(static_cast<std::uint32_t>(v))];
    if (l < 0) l = next++;
    return l;
  };
  for (const auto& t : mesh.triangles) out.push_back(label(t[0]));
  for (const auto& q : mesh.quads) out.push_back(label(q[0]));
  if (count) *count = static_cast<std::size_t>(next);
  return out;
}

double surfaceArea(const Mesh& mesh) {
  mesh.validate("surfaceArea");
  double twice = 0;
  forEachTriangle(mesh, [&](const Eigen::Vector3i& t) {
    const auto& a = mesh.vertices[t[0]];
    twice += (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a).norm();
  });
  return 0.5 * twice;
}

double enclosedVolume(const Mesh& mesh) {
  mesh.validate("enclosedVolume");
  if (mesh.vertices.empty()) return 0;
  // Relative to the centre of the bounds, so that a mesh far from the origin does not lose
  // digits to cancellation between large tetrahedra.
  const Eigen::Vector3d o = mesh.bounds().center();
  double six = 0;
  forEachTriangle(mesh, [&](const Eigen::Vector3i& t) {
    const Eigen::Vector3d a = mesh.vertices[t[0]] - o;
    const Eigen::Vector3d b = mesh.vertices[t[1]] - o;
    const Eigen::Vector3d c = mesh.vertices[t[2]] - o;
    six += a.dot(b.cross(c));
  });
  return six / 6.0;
}

namespace {

std::uint64_t mix(std::uint64_t x) {  // splitmix64 finaliser
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::uint64_t hash3(std::uint64_t a, std::uint64_t b, std::uint64_t c) { return mix(a ^ mix(b ^ mix(c))); }

std::uint64_t doubleBits(double x) {
  if (x == 0) x = 0;  // -0 and +0 are the same position
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

std::int64_t cellIndex(double x) {
  const double c = std::floor(x);
  const double limit = 9.0e18;  // keeps the conversion defined for absurd coordinates
  return static_cast<std::int64_t>(std::clamp(c, -limit, limit));
}

/// Open-addressing hash table of int ids (-1 = empty slot) with linear probing; the caller
/// supplies the hash and equality of ids, so keys live in the caller's arrays. Grows to keep
/// the load under one half.
class IdTable {
 public:
  explicit IdTable(std::size_t expected) {
    std::size_t cap = 16;
    while (cap < 2 * expected) cap *= 2;
    slots_.assign(cap, -1);
  }
  /// The slot holding an id `same` accepts, or the empty slot where it would go.
  template <typename Same>
  std::size_t find(std::uint64_t hash, Same&& same) const {
    const std::size_t mask = slots_.size() - 1;
    std::size_t h = static_cast<std::size_t>(hash) & mask;
    while (slots_[h] >= 0 && !same(slots_[h])) h = (h + 1) & mask;
    return h;
  }
  int& at(std::size_t slot) { return slots_[slot]; }
  /// Call after filling an empty slot; `hash_of(id)` re-hashes when the table grows.
  template <typename HashOf>
  void added(HashOf&& hash_of) {
    if (++used_ * 2 <= slots_.size()) return;
    std::vector<int> old(slots_.size() * 2, -1);
    old.swap(slots_);
    const std::size_t mask = slots_.size() - 1;
    for (int id : old) {
      if (id < 0) continue;
      std::size_t h = static_cast<std::size_t>(hash_of(id)) & mask;
      while (slots_[h] >= 0) h = (h + 1) & mask;
      slots_[h] = id;
    }
  }

 private:
  std::vector<int> slots_;
  std::size_t used_ = 0;
};

}  // namespace

Mesh weldVertices(const Mesh& mesh, double tolerance) {
  if (!(tolerance >= 0) || !std::isfinite(tolerance)) {
    throw InputError("weldVertices: tolerance must be finite and >= 0, got " + std::to_string(tolerance));
  }
  mesh.validate("weldVertices");
  const std::size_t n = mesh.vertices.size();
  std::vector<int> remap(n);
  std::vector<int> kept;  // old index of each kept vertex
  kept.reserve(n);

  if (tolerance == 0) {
    auto hash_of_point = [](const Eigen::Vector3d& p) {
      return hash3(doubleBits(p[0]), doubleBits(p[1]), doubleBits(p[2]));
    };
    auto same_point = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      return doubleBits(a[0]) == doubleBits(b[0]) && doubleBits(a[1]) == doubleBits(b[1]) &&
             doubleBits(a[2]) == doubleBits(b[2]);
    };
    // STL soups repeat each position about six times, so n / 4 distinct is a fair first guess.
    IdTable table(n / 4);
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d& p = mesh.vertices[i];
      const std::size_t slot =
          table.find(hash_of_point(p), [&](int k) { return same_point(mesh.vertices[kept[k]], p); });
      int id = table.at(slot);
      if (id < 0) {
        id = table.at(slot) = static_cast<int>(kept.size());
        kept.push_back(static_cast<int>(i));
        table.added([&](int k) { return hash_of_point(mesh.vertices[kept[k]]); });
      }
      remap[i] = id;
    }
  } else {
    // Cells twice the tolerance wide: a partner within the tolerance lies in the vertex's own
    // cell or, per axis, in the one neighbour on the side of the cell the vertex is in, so
    // 8 cells are searched instead of 27. Each cell keeps a list of its kept vertices.
    const double cell = 2 * tolerance;
    const double tol2 = tolerance * tolerance;
    std::vector<std::array<std::int64_t, 3>> kept_cell;
    std::vector<int> next_in_cell;
    auto hash_of_cell = [](const std::array<std::int64_t, 3>& c) {
      return hash3(static_cast<std::uint64_t>(c[0]), static_cast<std::uint64_t>(c[1]),
                   static_cast<std::uint64_t>(c[2]));
    };
    IdTable heads(n / 2);
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d& p = mesh.vertices[i];
      std::array<std::int64_t, 3> home, side;
      for (int a = 0; a < 3; ++a) {
        const double u = p[a] / cell;
        home[a] = cellIndex(u);
        side[a] = u - std::floor(u) < 0.5 ? home[a] - 1 : home[a] + 1;
      }
      int best = -1;
      std::size_t home_slot = 0;
      for (int corner = 0; corner < 8; ++corner) {
        const std::array<std::int64_t, 3> c = {corner & 1 ? side[0] : home[0], corner & 2 ? side[1] : home[1],
                                               corner & 4 ? side[2] : home[2]};
        const std::size_t slot = heads.find(hash_of_cell(c), [&](int k) { return kept_cell[k] == c; });
        if (corner == 0) home_slot = slot;
        for (int k = heads.at(slot); k >= 0; k = next_in_cell[k]) {
          if ((best < 0 || k < best) && (mesh.vertices[kept[k]] - p).squaredNorm() <= tol2) {
            best = k;
          }
        }
      }
      if (best < 0) {
        best = static_cast<int>(kept.size());
        kept.push_back(static_cast<int>(i));
        kept_cell.push_back(home);
        const int head = heads.at(home_slot);
        next_in_cell.push_back(head);
        heads.at(home_slot) = best;
        if (head < 0) heads.added([&](int k) { return hash_of_cell(kept_cell[k]); });
      }
      remap[i] = best;
    }
  }

  Mesh out;
  out.vertices.reserve(kept.size());
  for (int k : kept) out.vertices.push_back(mesh.vertices[k]);
  if (mesh.hasNormals()) {
    for (int k : kept) out.normals.push_back(mesh.normals[k]);
  }
  if (mesh.hasColors()) {
    for (int k : kept) out.colors.push_back(mesh.colors[k]);
  }
  const bool labelled = mesh.hasLabels();
  std::vector<Eigen::Vector3i> quad_triangles;
  std::vector<std::int32_t> quad_triangle_labels;
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    const Eigen::Vector3i r(remap[t[0]], remap[t[1]], remap[t[2]]);
    if (degenerateTriangle(r)) continue;
    out.triangles.push_back(r);
    if (labelled) out.triangle_labels.push_back(mesh.triangle_labels[i]);
  }
  for (std::size_t i = 0; i < mesh.quads.size(); ++i) {
    const auto& q = mesh.quads[i];
    const Eigen::Vector4i r(remap[q[0]], remap[q[1]], remap[q[2]], remap[q[3]]);
    const std::int32_t label = labelled ? mesh.quad_labels[i] : 0;
    if (!degenerateQuad(r)) {
      out.quads.push_back(r);
      if (labelled) out.quad_labels.push_back(label);
      continue;
    }
    // One collapsed side leaves a proper triangle; anything else has no area left or folds.
    for (int k = 0; k < 4; ++k) {
      if (r[k] != r[(k + 1) % 4]) continue;
      const Eigen::Vector3i t(r[(k + 1) % 4], r[(k + 2) % 4], r[(k + 3) % 4]);
      if (!degenerateTriangle(t)) {
        quad_triangles.push_back(t);
        quad_triangle_labels.push_back(label);
      }
      break;
    }
  }
  out.triangles.insert(out.triangles.end(), quad_triangles.begin(), quad_triangles.end());
  if (labelled) {
    out.triangle_labels.insert(out.triangle_labels.end(), quad_triangle_labels.begin(),
                               quad_triangle_labels.end());
  }
  return out;
}

std::string MeshTopology::briefReport() const {
  std::ostringstream s;
  s << (closed ? "closed" : "OPEN (" + std::to_string(boundary_edges) + " boundary edges)") << ", "
    << (manifold ? "manifold" : "NOT manifold") << ", " << (oriented ? "oriented" : "NOT oriented") << ", "
    << components << " component(s), Euler characteristic " << euler_characteristic;
  if (genus >= 0) s << ", genus " << genus;
  return s.str();
}

nlohmann::json meshFactsJson(std::size_t vertices, std::size_t triangles, std::size_t quads,
                             const MeshTopology& t) {
  return {{"vertices", vertices},
          {"triangles", triangles},
          {"quads", quads},
          {"closed", t.closed},
          {"manifold", t.manifold},
          {"oriented", t.oriented},
          {"boundary_edges", t.boundary_edges},
          {"nonmanifold_edges", t.nonmanifold_edges},
          {"nonmanifold_vertices", t.nonmanifold_vertices},
          {"components", t.components},
          {"euler_characteristic", t.euler_characteristic},
          {"genus", t.genus}};
}

}  // namespace vdbscan
