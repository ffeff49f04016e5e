#include "vdbscan/mesh/marching_cubes.h"

#include <openvdb/tools/Dense.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace marching_cubes_internal {

// Cell corners: c = dx + 2 dy + 4 dz. Edges as corner pairs (lower corner first).
constexpr int kEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                               {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

struct Tables {
  int edge_of[8][8];
  /// Faces: corners in cyclic order, the edge from corner m to m + 1, the corners in
  /// ascending id (the fixed summation order of the face mean), outward normal.
  struct Face {
    int corner[4];
    int edge[4];
    int sorted[4];
    int axis;
    int sign;
  } face[6];
  Tables() {
    for (auto& row : edge_of)
      for (int& e : row) e = -1;
    for (int e = 0; e < 12; ++e) {
      edge_of[kEdges[e][0]][kEdges[e][1]] = e;
      edge_of[kEdges[e][1]][kEdges[e][0]] = e;
    }
    int f = 0;
    for (int a = 0; a < 3; ++a) {
      const int u = (a + 1) % 3, v = (a + 2) % 3;
      for (int s = 0; s < 2; ++s, ++f) {
        const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        Face& F = face[f];
        F.axis = a;
        F.sign = s ? 1 : -1;
        for (int m = 0; m < 4; ++m) F.corner[m] = (s << a) | (uv[m][0] << u) | (uv[m][1] << v);
        for (int m = 0; m < 4; ++m) F.edge[m] = edge_of[F.corner[m]][F.corner[(m + 1) % 4]];
        for (int m = 0; m < 4; ++m) F.sorted[m] = F.corner[m];
        std::sort(F.sorted, F.sorted + 4);
      }
    }
  }
};

const Tables& tables() {
  static const Tables t;
  return t;
}

inline std::array<double, 3> cornerPos(int c) {
  return {double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)};
}

inline std::array<double, 3> edgeMid(int e) {
  const auto a = cornerPos(kEdges[e][0]), b = cornerPos(kEdges[e][1]);
  return {0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])};
}

/// Adds the segment between cell edges ea and eb of face F, oriented so that (b - a) x n
/// points to `ref` (a point on the inside side, cell-local coordinates).
inline void addSegment(const Tables::Face& F, int face, int ea, int eb, const std::array<double, 3>& ref,
                       int* next, int* face_of) {
  const auto A = edgeMid(ea), B = edgeMid(eb);
  double n[3] = {0, 0, 0};
  n[F.axis] = F.sign;
  const double d[3] = {B[0] - A[0], B[1] - A[1], B[2] - A[2]};
  const double c[3] = {d[1] * n[2] - d[2] * n[1], d[2] * n[0] - d[0] * n[2], d[0] * n[1] - d[1] * n[0]};
  const double side = c[0] * (ref[0] - A[0]) + c[1] * (ref[1] - A[1]) + c[2] * (ref[2] - A[2]);
  if (side < 0) std::swap(ea, eb);
  if (next[ea] != -1) throw std::logic_error("marching cubes: an edge vertex starts two segments");
  next[ea] = eb;
  face_of[ea] = face;
}

/// One z-plane of samples over the padded box, values negated when inside is below.
struct Plane {
  std::vector<float> w;
};

}  // namespace marching_cubes_internal

using namespace marching_cubes_internal;

void MarchingCubesOptions::validate() const {
  if (!std::isfinite(iso)) throw InputError("marching cubes iso value must be finite");
}

nlohmann::json MarchingCubesSummary::toJson() const {
  return {{"cells", cells},
          {"ambiguous_faces", ambiguous_faces},
          {"vertices", vertices},
          {"triangles", triangles},
          {"seconds", seconds}};
}

std::string MarchingCubesSummary::briefReport() const {
  std::ostringstream os;
  os << cells << " cells, " << ambiguous_faces << " ambiguous faces, " << vertices << " vertices, "
     << triangles << " triangles, " << seconds << " s";
  return os.str();
}

Mesh marchingCubes(const openvdb::FloatGrid& grid, const MarchingCubesOptions& options,
                   MarchingCubesSummary* summary, Progress* progress) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const double sgn = options.inside_above ? 1.0 : -1.0;
  const double iso = sgn * options.iso;
  if (sgn * double(grid.background()) >= iso) {
    std::ostringstream os;
    os << "marching cubes: the background " << grid.background() << " of grid '" << grid.getName()
       << "' is inside at iso " << options.iso << " (the surface could not close)";
    throw InputError(os.str());
  }
  Mesh mesh;
  MarchingCubesSummary local;
  MarchingCubesSummary& S = summary ? *summary : local;
  S = MarchingCubesSummary{};
  const openvdb::CoordBBox active = grid.evalActiveVoxelBoundingBox();
  if (active.empty()) {
    S.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return mesh;
  }
  const openvdb::Coord lo = active.min().offsetBy(-1), hi = active.max().offsetBy(1);
  const int nx = hi.x() - lo.x() + 1, ny = hi.y() - lo.y() + 1;
  const int slabs = hi.z() - lo.z();  // slab s between planes lo.z + s and lo.z + s + 1
  const Tables& T = tables();

  // Planes k0 .. k0 + count - 1 of the padded box, leaf by leaf (tools::copyToDense), into
  // planes[0 .. count).
  auto readPlanes = [&](int k0, int count, Plane* planes) {
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(openvdb::CoordBBox(
        openvdb::Coord(lo.x(), lo.y(), k0), openvdb::Coord(hi.x(), hi.y(), k0 + count - 1)));
    openvdb::tools::copyToDense(grid.tree(), dense, /*serial=*/true);
    const std::size_t n = std::size_t(nx) * ny;
    for (int m = 0; m < count; ++m) {
      planes[m].w.resize(n);
      const float* src = dense.data() + n * std::size_t(m);
      for (std::size_t q = 0; q < n; ++q) planes[m].w[q] = float(sgn * src[q]);
    }
  };
  auto in = [iso](float w) { return double(w) >= iso; };

  // Pass 1: vertices owned by each slab (x and y edges of its lower plane, its z edges).
  std::vector<std::size_t> count(std::size_t(slabs) + 1, 0);
  // Plane buffers of each thread, reused from slab to slab (every slab overwrites them).
  tbb::enumerable_thread_specific<std::array<Plane, 3>> plane_buffers;
  parallelForChunks(0, slabs, 1, options.parallelism, {}, [&](std::int64_t s_lo, std::int64_t s_hi) {
    Plane* pl = plane_buffers.local().data();
    const Plane& p0 = pl[0];
    const Plane& p1 = pl[1];
    for (int s = int(s_lo); s != int(s_hi); ++s) {
      readPlanes(lo.z() + s, 2, pl);
      std::size_t n = 0;
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const std::size_t c = std::size_t(j) * nx + i;
          const bool a = in(p0.w[c]);
          if (i + 1 < nx && a != in(p0.w[c + 1])) ++n;
          if (j + 1 < ny && a != in(p0.w[c + nx])) ++n;
          if (a != in(p1.w[c])) ++n;
        }
      count[std::size_t(s) + 1] = n;
    }
  });
  std::vector<std::size_t> base(count.size(), 0);
  // base[s] = vertices before slab s; the top plane has no crossings (all background).
  for (std::size_t s = 1; s < count.size(); ++s) base[s] = base[s - 1] + count[s];
  const std::size_t total = base.back();
  mesh.vertices.resize(total);

  // Pass 2: per slab, the vertex ids of its two planes and its z edges, the owned vertex
  // positions, and the triangles of its cells.
  std::vector<std::vector<Eigen::Vector3i>> tris{std::size_t(slabs)};
  // Loops holding both segments of one ambiguous face get a vertex of their own (their fan
  // from a loop vertex could put a diagonal on that face, where the neighbouring cell may put
  // the same one). Indexed -(local + 1) until the slabs are joined.
  std::vector<std::vector<Eigen::Vector3d>> extra{std::size_t(slabs)};
  std::vector<std::size_t> cells(std::size_t(slabs), 0), ambiguous(std::size_t(slabs), 0);
  const auto& xf = grid.transform();
  struct VertexIds {
    std::vector<int> x0, y0, z0, x1, y1;
  };
  tbb::enumerable_thread_specific<VertexIds> id_buffers;
  parallelForChunks(0, slabs, 1, options.parallelism, {progress}, [&](std::int64_t s_lo, std::int64_t s_hi) {
    Plane* pl = plane_buffers.local().data();
    const Plane& p0 = pl[0];
    const Plane& p1 = pl[1];
    const Plane& p2 = pl[2];
    VertexIds& ids = id_buffers.local();
    std::vector<int>&x0 = ids.x0, &y0 = ids.y0, &z0 = ids.z0, &x1 = ids.x1, &y1 = ids.y1;
    for (int s = int(s_lo); s != int(s_hi); ++s) {
      const int k = lo.z() + s;
      const bool last = s + 1 == slabs;
      readPlanes(k, last ? 2 : 3, pl);
      const std::size_t npl = std::size_t(nx) * ny;
      x0.assign(npl, -1);
      y0.assign(npl, -1);
      z0.assign(npl, -1);
      x1.assign(npl, -1);
      y1.assign(npl, -1);
      auto place = [&](int i, int j, int kk, int axis, float wa, float wb) {
        const double t = (iso - double(wa)) / (double(wb) - double(wa));
        openvdb::Vec3d p(lo.x() + i, lo.y() + j, kk);
        p[axis] += t;
        const openvdb::Vec3d w = xf.indexToWorld(p);
        return Eigen::Vector3d(w[0], w[1], w[2]);
      };
      // Ids in the order pass 1 counted them: per sample (row-major) x, y, then z edge.
      auto assign = [&](const Plane& a, const Plane* b, std::size_t id, std::vector<int>& xs,
                        std::vector<int>& ys, std::vector<int>* zs, int kk, bool write) {
        for (int j = 0; j < ny; ++j)
          for (int i = 0; i < nx; ++i) {
            const std::size_t c = std::size_t(j) * nx + i;
            const bool ia = in(a.w[c]);
            if (i + 1 < nx && ia != in(a.w[c + 1])) {
              if (write) mesh.vertices[id] = place(i, j, kk, 0, a.w[c], a.w[c + 1]);
              xs[c] = int(id++);
            }
            if (j + 1 < ny && ia != in(a.w[c + nx])) {
              if (write) mesh.vertices[id] = place(i, j, kk, 1, a.w[c], a.w[c + nx]);
              ys[c] = int(id++);
            }
            if (b && ia != in(b->w[c])) {
              if (zs) {
                if (write) mesh.vertices[id] = place(i, j, kk, 2, a.w[c], b->w[c]);
                (*zs)[c] = int(id);
              }
              ++id;
            }
          }
      };
      assign(p0, &p1, base[s], x0, y0, &z0, k, true);
      if (!last) assign(p1, &p2, base[s + 1], x1, y1, nullptr, k + 1, false);

      std::vector<Eigen::Vector3i>& out = tris[std::size_t(s)];
      for (int j = 0; j + 1 < ny; ++j)
        for (int i = 0; i + 1 < nx; ++i) {
          float w[8];
          int mask = 0;
          for (int c = 0; c < 8; ++c) {
            const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
            w[c] = (dz ? p1 : p0).w[std::size_t(j + dy) * nx + (i + dx)];
            if (in(w[c])) mask |= 1 << c;
          }
          if (mask == 0 || mask == 255) continue;
          ++cells[std::size_t(s)];
          int next[12], face_of[12];
          for (int& e : next) e = -1;
          for (int fi = 0; fi < 6; ++fi) {
            const auto& F = T.face[fi];
            int crossing[4], nc = 0;
            for (int m = 0; m < 4; ++m) {
              if (((mask >> F.corner[m]) & 1) != ((mask >> F.corner[(m + 1) % 4]) & 1)) crossing[nc++] = m;
            }
            if (nc == 0) continue;
            if (nc == 2) {
              std::array<double, 3> ref{0, 0, 0};
              int ninside = 0;
              for (int m = 0; m < 4; ++m) {
                if ((mask >> F.corner[m]) & 1) {
                  const auto p = cornerPos(F.corner[m]);
                  for (int q = 0; q < 3; ++q) ref[q] += p[q];
                  ++ninside;
                }
              }
              for (double& v : ref) v /= ninside;
              addSegment(F, fi, F.edge[crossing[0]], F.edge[crossing[1]], ref, next, face_of);
              continue;
            }
            // Ambiguous: the face mean, summed in ascending corner order, decides.
            ++ambiguous[std::size_t(s)];
            const double sum = ((double(w[F.sorted[0]]) + double(w[F.sorted[1]])) + double(w[F.sorted[2]])) +
                               double(w[F.sorted[3]]);
            const bool centre_inside = sum >= 4.0 * iso;
            std::array<double, 3> centre{0, 0, 0};
            for (int m = 0; m < 4; ++m) {
              const auto p = cornerPos(F.corner[m]);
              for (int q = 0; q < 3; ++q) centre[q] += 0.25 * p[q];
            }
            for (int m = 0; m < 4; ++m) {
              const bool corner_in = (mask >> F.corner[m]) & 1;
              // Cut off the corners on the other side from the centre.
              if (corner_in == centre_inside) continue;
              const int e_before = F.edge[(m + 3) % 4], e_after = F.edge[m];
              addSegment(F, fi, e_before, e_after, corner_in ? cornerPos(F.corner[m]) : centre, next,
                         face_of);
            }
          }
          auto vertexOf = [&](int e) {
            const int c0 = kEdges[e][0];
            const int dx = c0 & 1, dy = (c0 >> 1) & 1, dz = (c0 >> 2) & 1;
            const std::size_t c = std::size_t(j + dy) * nx + (i + dx);
            const int axis = e < 4 ? 0 : e < 8 ? 1 : 2;
            if (axis == 2) return z0[c];
            if (axis == 0) return dz ? x1[c] : x0[c];
            return dz ? y1[c] : y0[c];
          };
          bool seen[12] = {false};
          int loop[12];
          for (int e = 0; e < 12; ++e) {
            if (next[e] < 0 || seen[e]) continue;
            int n = 0, faces_seen = 0, loop_edges[12];
            bool twice = false;
            for (int q = e; !seen[q]; q = next[q]) {
              if (next[q] < 0) throw std::logic_error("marching cubes: open loop in a cell");
              seen[q] = true;
              if (faces_seen & (1 << face_of[q])) twice = true;
              faces_seen |= 1 << face_of[q];
              loop_edges[n] = q;
              loop[n++] = vertexOf(q);
            }
            if (!twice) {
              for (int m = 1; m + 1 < n; ++m) out.emplace_back(loop[0], loop[m], loop[m + 1]);
              continue;
            }
            Eigen::Vector3d c = Eigen::Vector3d::Zero();
            for (int m = 0; m < n; ++m) {
              // The vertex as place() computes it (the upper plane's are written by the next slab).
              const int e0 = kEdges[loop_edges[m]][0], e1 = kEdges[loop_edges[m]][1];
              const int axis = loop_edges[m] < 4 ? 0 : loop_edges[m] < 8 ? 1 : 2;
              c += place(i + (e0 & 1), j + ((e0 >> 1) & 1), k + ((e0 >> 2) & 1), axis, w[e0], w[e1]);
            }
            auto& ex = extra[std::size_t(s)];
            const int centre_id = -int(ex.size()) - 1;
            ex.push_back(c / n);
            for (int m = 0; m < n; ++m) out.emplace_back(centre_id, loop[m], loop[(m + 1) % n]);
          }
        }
    }
  });
  std::size_t nt = 0;
  for (const auto& t : tris) nt += t.size();
  mesh.triangles.reserve(nt);
  for (std::size_t sl = 0; sl < tris.size(); ++sl) {
    const int offset = int(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), extra[sl].begin(), extra[sl].end());
    for (Eigen::Vector3i t : tris[sl]) {
      for (int q = 0; q < 3; ++q) {
        if (t[q] < 0) t[q] = offset + (-t[q] - 1);
      }
      mesh.triangles.push_back(t);
    }
  }
  for (std::size_t s = 0; s < cells.size(); ++s) {
    S.cells += cells[s];
    S.ambiguous_faces += ambiguous[s];
  }
  S.vertices = mesh.vertices.size();
  S.triangles = mesh.triangles.size();
  S.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return mesh;
}

}  // namespace vdbscan
