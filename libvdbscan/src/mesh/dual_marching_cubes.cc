// Dual marching cubes over the sparse tree. See the header for the contract and
// docs/mesher.md for the algorithm and the proof of the manifold guarantee.
//
// Work is split into 8^3 blocks of cells aligned with the leaf nodes. Pass 1 (parallel over
// blocks) classifies the cells of a block, builds their patches from a case table and places
// one vertex per patch (plus the rare split vertex). Vertex indices become global by a prefix
// sum over the blocks in sorted order. Pass 2 (parallel over blocks) emits one polygon per
// sign-changing grid edge owned by a cell of the block. Each block writes only its own output
// slot and outputs are concatenated in block order, so the mesh does not depend on the thread
// count.
#include "vdbscan/mesh/dual_marching_cubes.h"

#include <openvdb/tools/Interpolation.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_sort.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <type_traits>
#include <vector>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace dmc_internal {

using openvdb::Coord;
using openvdb::Vec3d;

constexpr std::uint8_t kNone = 0xFF;
constexpr int kBlock = 8;         // cells per block side (= leaf side)
constexpr int kMargin = 2;        // samples read before the block on each axis
constexpr int kPad = kBlock + 5;  // samples per side: block -2 .. block +10
constexpr int kPad2 = kPad * kPad;

// Corner c of a cell has offset (c & 1, (c >> 1) & 1, (c >> 2) & 1). Edge ids: axis * 4 +
// the offsets of the two other axes in increasing axis order (lower axis bit 0). Face ids:
// 2 * axis + side.
inline int edgeId(int axis, int base_corner) {
  const int lo = axis == 0 ? 1 : 0;
  const int hi = axis == 2 ? 1 : 2;
  return axis * 4 + ((base_corner >> lo) & 1) + (((base_corner >> hi) & 1) << 1);
}
inline int edgeAxis(int edge) { return edge / 4; }
inline int edgeBaseCorner(int edge) {
  const int axis = edge / 4, bits = edge % 4;
  const int lo = axis == 0 ? 1 : 0;
  const int hi = axis == 2 ? 1 : 2;
  return ((bits & 1) << lo) | (((bits >> 1) & 1) << hi);
}

// The four corners of face f in cyclic order (0,0) (1,0) (1,1) (0,1) over the face's axes
// u = axis+1, v = axis+2 (mod 3). This order depends only on global directions, so the two
// cells sharing a face see the same cyclic sequence of the same samples.
struct FaceGeometry {
  int corners[6][4];
  int edges[6][4];  // edges[f][k] joins corners[f][k] and corners[f][k+1]
  FaceGeometry() {
    for (int f = 0; f < 6; ++f) {
      const int a = f / 2, s = f % 2, u = (a + 1) % 3, v = (a + 2) % 3;
      const int du[4] = {0, 1, 1, 0}, dv[4] = {0, 0, 1, 1};
      for (int k = 0; k < 4; ++k) corners[f][k] = (s << a) | (du[k] << u) | (dv[k] << v);
      for (int k = 0; k < 4; ++k) {
        const int c0 = corners[f][k], c1 = corners[f][(k + 1) % 4];
        const int diff = c0 ^ c1;
        const int axis = diff == 1 ? 0 : diff == 2 ? 1 : 2;
        edges[f][k] = edgeId(axis, std::min(c0, c1));
      }
    }
  }
};
const FaceGeometry& faceGeometry() {
  static const FaceGeometry g;
  return g;
}

// One marching-cubes configuration with its face resolutions: which patch each crossing
// edge belongs to. Patches are the cycles of segments on the cube's surface (no tunnels),
// so every patch is a disc bounded by one cycle.
struct CaseEntry {
  std::uint8_t edge_patch[12];
  std::uint8_t num_patches = 0;
  std::uint8_t ambiguous = 0;     // bit f: face f has four crossings
  std::uint8_t same_patch = 0;    // bit f: ambiguous face whose two segments share a patch
  std::uint8_t split_edge[6][2];  // the segment that gets the split vertex, per face
};

class CaseTable {
 public:
  CaseTable() : entries_(256 * 64) {
    const FaceGeometry& fg = faceGeometry();
    for (int config = 0; config < 256; ++config) {
      for (int res = 0; res < 64; ++res) build(fg, config, res, entries_[config * 64 + res]);
    }
  }
  const CaseEntry& operator()(int config, int res) const { return entries_[config * 64 + res]; }
  static std::uint8_t ambiguousMask(int config) {
    static const std::array<std::uint8_t, 256> masks = [] {
      std::array<std::uint8_t, 256> m{};
      for (int c = 0; c < 256; ++c) m[std::size_t(c)] = computeAmbiguousMask(c);
      return m;
    }();
    return masks[std::size_t(config)];
  }
  static std::uint8_t computeAmbiguousMask(int config) {
    const FaceGeometry& fg = faceGeometry();
    std::uint8_t mask = 0;
    for (int f = 0; f < 6; ++f) {
      bool in[4];
      for (int k = 0; k < 4; ++k) in[k] = (config >> fg.corners[f][k]) & 1;
      if (in[0] == in[2] && in[1] == in[3] && in[0] != in[1]) mask |= std::uint8_t(1u << f);
    }
    return mask;
  }

 private:
  static void build(const FaceGeometry& fg, int config, int res, CaseEntry& e) {
    std::fill(std::begin(e.edge_patch), std::end(e.edge_patch), kNone);
    for (auto& s : e.split_edge) s[0] = s[1] = kNone;
    // Two segment neighbours per crossing edge.
    int link[12][2];
    int nlink[12] = {0};
    std::vector<std::array<int, 2>> ambiguous_segments[6];
    auto addSegment = [&](int f, int e0, int e1) {
      link[e0][nlink[e0]++] = e1;
      link[e1][nlink[e1]++] = e0;
      (void)f;
    };
    e.ambiguous = computeAmbiguousMask(config);
    for (int f = 0; f < 6; ++f) {
      bool in[4];
      for (int k = 0; k < 4; ++k) in[k] = (config >> fg.corners[f][k]) & 1;
      if ((e.ambiguous >> f) & 1) {
        const bool joined = (res >> f) & 1;  // inside corners joined across the face
        // Segments cut off the corners of the class that is not joined.
        const bool cut_inside = !joined;
        int first_cut = -1;
        for (int k = 0; k < 4; ++k) {
          if (in[k] != cut_inside) continue;
          const int e0 = fg.edges[f][(k + 3) % 4], e1 = fg.edges[f][k];
          addSegment(f, e0, e1);
          if (first_cut < 0) {
            first_cut = k;
            e.split_edge[f][0] = std::uint8_t(e0);
            e.split_edge[f][1] = std::uint8_t(e1);
          }
          ambiguous_segments[f].push_back({e0, e1});
        }
      } else {
        int crossing[2], n = 0;
        for (int k = 0; k < 4; ++k) {
          if (in[k] != in[(k + 1) % 4]) crossing[n++] = fg.edges[f][k];
        }
        if (n == 2) addSegment(f, crossing[0], crossing[1]);
      }
    }
    // Trace the cycles.
    int patch = 0;
    for (int start = 0; start < 12; ++start) {
      if (nlink[start] == 0 || e.edge_patch[start] != kNone) continue;
      int prev = -1, cur = start;
      while (e.edge_patch[cur] == kNone) {
        e.edge_patch[cur] = std::uint8_t(patch);
        const int next = link[cur][0] != prev ? link[cur][0] : link[cur][1];
        prev = cur;
        cur = next;
      }
      ++patch;
    }
    e.num_patches = std::uint8_t(patch);
    for (int f = 0; f < 6; ++f) {
      if (ambiguous_segments[f].size() == 2 &&
          e.edge_patch[ambiguous_segments[f][0][0]] == e.edge_patch[ambiguous_segments[f][1][0]]) {
        e.same_patch |= std::uint8_t(1u << f);
      }
    }
  }
  std::vector<CaseEntry> entries_;
};

const CaseTable& caseTable() {
  static const CaseTable table;
  return table;
}

struct CellRecord {
  std::uint16_t local;           // x + 8 (y + 8 z) within the block
  std::uint16_t entry;           // config * 64 + resolution
  std::int32_t first_vertex;     // block-local, then global after the prefix sum
  std::int32_t split_vertex[3];  // vertex on the +axis face (doubled-edge fix), or -1
};

struct BlockOutput {
  std::vector<CellRecord> cells;
  std::vector<std::int16_t> cell_index;  // 512 entries, -1 when no record
  std::vector<Vec3d> positions;          // index space
  std::vector<Vec3d> gradients;          // index space, of g (outward)
  std::int64_t vertex_offset = 0;
  std::vector<Eigen::Vector3d> world;  // slab meshing: world positions of a block below the slab
  std::size_t ambiguous_faces = 0;
  std::size_t split_vertices = 0;
  // Pass 2.
  std::vector<Eigen::Vector4i> quads;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<std::int32_t> quad_labels;
  std::vector<std::int32_t> triangle_labels;
};

// Samples of a block's neighbourhood, as g = value - iso (or iso - value), so that inside is
// always g <= 0 and g grows towards the outside. Stored z fastest, as in OpenVDB's leaves, so
// that filling it copies contiguous runs.
constexpr int kStepX = kPad2, kStepY = kPad, kStepZ = 1;

struct Samples {
  double g[kPad * kPad * kPad];
  std::uint8_t in[kPad * kPad * kPad];  // g <= 0; set for the block's 9^3 cell corners only
  /// Marching-cubes configuration of cell (x,y,z): bit c set when corner c is inside.
  int config(int x, int y, int z) const {
    const int i = index(x, y, z);
    return in[i] | (in[i + kStepX] << 1) | (in[i + kStepY] << 2) | (in[i + kStepX + kStepY] << 3) |
           (in[i + kStepZ] << 4) | (in[i + kStepX + kStepZ] << 5) | (in[i + kStepY + kStepZ] << 6) |
           (in[i + kStepX + kStepY + kStepZ] << 7);
  }
  static int index(int x, int y, int z) {
    return kStepX * (x + kMargin) + kStepY * (y + kMargin) + kStepZ * (z + kMargin);
  }
  double at(int x, int y, int z) const { return g[index(x, y, z)]; }
  Vec3d gradient(int x, int y, int z) const {
    const int i = index(x, y, z);
    return Vec3d(0.5 * (g[i + kStepX] - g[i - kStepX]), 0.5 * (g[i + kStepY] - g[i - kStepY]),
                 0.5 * (g[i + kStepZ] - g[i - kStepZ]));
  }
};

/// Fills s.g for the samples origin-margin .. origin+8+margin of the block at `origin` (block
/// coordinates -margin .. 8+margin; margin <= kMargin): one run per (x, y) from each of the
/// up to 27 leaves (or tiles) it touches.
template <typename TreeT>
void fetchSamples(openvdb::tree::ValueAccessor<const TreeT>& acc, const Coord& origin, int margin, double iso,
                  double sign, Samples& out) {
  using LeafT = typename TreeT::LeafNodeType;
  const Coord lo = origin.offsetBy(-margin), hi = origin.offsetBy(kBlock + margin);
  const int b_lo = margin > 0 ? -1 : 0;
  for (int bx = b_lo; bx <= 1; ++bx) {
    for (int by = b_lo; by <= 1; ++by) {
      for (int bz = b_lo; bz <= 1; ++bz) {
        const Coord leaf_origin = origin + Coord(bx * kBlock, by * kBlock, bz * kBlock);
        const Coord a = Coord::maxComponent(lo, leaf_origin);
        const Coord b = Coord::minComponent(hi, leaf_origin.offsetBy(kBlock - 1));
        const int nz = b.z() - a.z() + 1;
        const LeafT* leaf = acc.probeConstLeaf(leaf_origin);
        if (leaf) {
          const auto* data = leaf->buffer().data();
          for (int x = a.x(); x <= b.x(); ++x)
            for (int y = a.y(); y <= b.y(); ++y) {
              const auto* src = data + (((x & 7) << 6) | ((y & 7) << 3) | (a.z() & 7));
              double* dst = out.g + Samples::index(x - origin.x(), y - origin.y(), a.z() - origin.z());
              for (int k = 0; k < nz; ++k) dst[k] = sign * (static_cast<double>(src[k]) - iso);
            }
        } else {
          const double gv = sign * (static_cast<double>(acc.getValue(leaf_origin)) - iso);
          for (int x = a.x(); x <= b.x(); ++x)
            for (int y = a.y(); y <= b.y(); ++y) {
              double* dst = out.g + Samples::index(x - origin.x(), y - origin.y(), a.z() - origin.z());
              std::fill(dst, dst + nz, gv);
            }
        }
      }
    }
  }
}

// Configuration and face resolution of the cell at (x,y,z) of the block (x,y,z may be 8,
// one cell beyond the block, for the neighbour check).
inline int cellConfig(const Samples& s, int x, int y, int z, double corner_g[8]) {
  int config = 0;
  for (int c = 0; c < 8; ++c) {
    corner_g[c] = s.at(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1));
    if (corner_g[c] <= 0) config |= 1 << c;
  }
  return config;
}

// Asymptotic decider: the inside corners of an ambiguous face are joined when the bilinear
// interpolant at the face's saddle point is inside (<= 0). With the inside diagonal (p, r)
// and the outside one (q, s) that is g_p g_r >= g_q g_s. Both cells evaluate exactly the same
// two products of the same doubles, so they always agree.
inline int cellResolution(int config, const double corner_g[8]) {
  const std::uint8_t amb = CaseTable::ambiguousMask(config);
  if (!amb) return 0;
  const FaceGeometry& fg = faceGeometry();
  int res = 0;
  for (int f = 0; f < 6; ++f) {
    if (!((amb >> f) & 1)) continue;
    const int* c = fg.corners[f];
    const bool in02 = (config >> c[0]) & 1;
    const double p02 = corner_g[c[0]] * corner_g[c[2]];
    const double p13 = corner_g[c[1]] * corner_g[c[3]];
    const bool joined = in02 ? p02 >= p13 : p13 >= p02;
    if (joined) res |= 1 << f;
  }
  return res;
}

struct PatchPoint {
  Vec3d p;  // cell-local
  Vec3d n;  // gradient of g at p (index space, not normalised)
};

inline Vec3d cornerOffset(int c) { return Vec3d(c & 1, (c >> 1) & 1, (c >> 2) & 1); }

inline PatchPoint edgeCrossing(const Samples& s, int x, int y, int z, int edge, const double corner_g[8],
                               bool with_normal = true) {
  const int axis = edgeAxis(edge), c0 = edgeBaseCorner(edge), c1 = c0 | (1 << axis);
  const double g0 = corner_g[c0], g1 = corner_g[c1];
  const double t = g0 / (g0 - g1);
  PatchPoint pt;
  pt.p = cornerOffset(c0);
  pt.p[axis] += t;
  if (!with_normal) return pt;
  const Vec3d n0 = s.gradient(x + (c0 & 1), y + ((c0 >> 1) & 1), z + ((c0 >> 2) & 1));
  const Vec3d n1 = s.gradient(x + (c1 & 1), y + ((c1 >> 1) & 1), z + ((c1 >> 2) & 1));
  pt.n = n0 + (n1 - n0) * t;
  return pt;
}

// Gradient of g at a cell-local point: trilinear blend of the corner central differences.
inline Vec3d gradientAt(const Samples& s, int x, int y, int z, const Vec3d& p) {
  Vec3d out(0.0);
  for (int c = 0; c < 8; ++c) {
    const double wx = (c & 1) ? p[0] : 1 - p[0];
    const double wy = ((c >> 1) & 1) ? p[1] : 1 - p[1];
    const double wz = ((c >> 2) & 1) ? p[2] : 1 - p[2];
    out += s.gradient(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1)) * (wx * wy * wz);
  }
  return out;
}

// Tangent planes for the QEF of a patch: the crossings of every sign-changing edge within one
// cell of the patch's cell (4^3 samples), each weighted by how much the gradients at its two
// samples agree (central differences that straddle an edge or corner of the shape disagree,
// and their planes are rounded) and by how much it faces the patch's own mean normal (planes
// of another sheet of the surface are left out).
int neighbourhoodPlanes(const Samples& s, int x, int y, int z, const Vec3d& mean_normal, PatchPoint* out,
                        double* weight, int capacity) {
  int n = 0;
  for (int a = 0; a < 3; ++a) {
    const int step = a == 0 ? kStepX : a == 1 ? kStepY : kStepZ;
    for (int k = -1; k <= 2; ++k)
      for (int j = -1; j <= 2; ++j)
        for (int i = -1; i <= 2; ++i) {
          int q[3] = {i, j, k};
          if (q[a] == 2) continue;
          const int i0 = Samples::index(x + q[0], y + q[1], z + q[2]);
          const double g0 = s.g[i0], g1 = s.g[i0 + step];
          if ((g0 <= 0) == (g1 <= 0) || n == capacity) continue;
          const double t = g0 / (g0 - g1);
          const Vec3d n0 = s.gradient(x + q[0], y + q[1], z + q[2]);
          int q1[3] = {q[0], q[1], q[2]};
          q1[a] += 1;
          const Vec3d n1 = s.gradient(x + q1[0], y + q1[1], z + q1[2]);
          const double l0 = n0.length(), l1 = n1.length();
          if (!(l0 > 0 && l1 > 0)) continue;
          const double agree = std::max(0.0, n0.dot(n1) / (l0 * l1));
          Vec3d nn = n0 + (n1 - n0) * t;
          const double len = nn.length();
          if (!(len > 0)) continue;
          nn /= len;
          const double facing = std::max(0.0, nn.dot(mean_normal));
          double w = agree * agree;  // agree^32: only nearly linear neighbourhoods count fully
          w *= w;
          w *= w;
          w *= w;
          w *= w;
          w *= facing * facing;
          if (!(w > 1e-6)) continue;
          PatchPoint pt;
          pt.p = Vec3d(q[0], q[1], q[2]);
          pt.p[a] += t;
          pt.n = nn;
          out[n] = pt;
          weight[n] = w;
          ++n;
        }
  }
  return n;
}

Vec3d placeVertex(const Samples& s, int x, int y, int z, const PatchPoint* pts, int n, bool sharp,
                  double cutoff) {
  Vec3d c(0.0);
  for (int i = 0; i < n; ++i) c += pts[i].p;
  c *= 1.0 / n;
  if (!sharp) return c;
  Vec3d mean_normal(0.0);
  for (int i = 0; i < n; ++i) {
    const double len = pts[i].n.length();
    if (len > 0) mean_normal += pts[i].n / len;
  }
  const double mlen = mean_normal.length();
  if (!(mlen > 0)) return c;
  mean_normal /= mlen;
  PatchPoint planes[144];
  double weights[144];
  const int np = neighbourhoodPlanes(s, x, y, z, mean_normal, planes, weights, 144);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int used = 0;
  for (int i = 0; i < np; ++i) {
    const Eigen::Vector3d nn(planes[i].n[0], planes[i].n[1], planes[i].n[2]);
    const Eigen::Vector3d d(planes[i].p[0] - c[0], planes[i].p[1] - c[1], planes[i].p[2] - c[2]);
    A += weights[i] * nn * nn.transpose();
    b += weights[i] * nn * nn.dot(d);
    ++used;
  }
  if (used == 0) return c;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A);
  const Eigen::Vector3d& lambda = eig.eigenvalues();
  const double lmax = lambda.maxCoeff();
  if (!(lmax > 0)) return c;
  Eigen::Vector3d delta = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    // Singular values of the normal stack are sqrt(lambda).
    if (lambda[k] > cutoff * cutoff * lmax) {
      const Eigen::Vector3d v = eig.eigenvectors().col(k);
      delta += v * (v.dot(b) / lambda[k]);
    }
  }
  Vec3d placed(c[0] + delta[0], c[1] + delta[1], c[2] + delta[2]);
  for (int k = 0; k < 3; ++k) placed[k] = std::clamp(placed[k], 0.0, 1.0);
  return placed;
}

// Blocks of cells to visit: every cell with a sign change has an inside corner, which lies
// either in a leaf (the cell is in that leaf's block or one of its seven lower neighbours) or
// in an inside tile (the cell straddles the tile's boundary: one of its shell blocks).
// Samples at or below (inside_above: at or above) the iso value are inside. Equivalent to
// sign * (value - iso) <= 0 (a difference of doubles is zero only when they are equal). For
// float samples the comparison is made in float against the nearest float on the inside side
// of iso, which gives the same answer for every float and lets the compiler vectorise it.
template <typename ValueT>
inline int countInside(const ValueT* data, int n, double iso, bool inside_above) {
  int count = 0;
  if constexpr (std::is_same_v<ValueT, float>) {
    float bound = static_cast<float>(iso);
    if (inside_above && static_cast<double>(bound) < iso) bound = std::nextafter(bound, HUGE_VALF);
    if (!inside_above && static_cast<double>(bound) > iso) bound = std::nextafter(bound, -HUGE_VALF);
    if (inside_above) {
      for (int i = 0; i < n; ++i) count += data[i] >= bound;
    } else {
      for (int i = 0; i < n; ++i) count += data[i] <= bound;
    }
  } else {
    for (int i = 0; i < n; ++i) {
      const double v = static_cast<double>(data[i]);
      count += inside_above ? v >= iso : v <= iso;
    }
  }
  return count;
}

template <typename TreeT>
std::vector<Coord> candidateBlocks(const TreeT& tree, double iso, double sign, const Parallelism& par) {
  using LeafT = typename TreeT::LeafNodeType;
  const bool inside_above = sign < 0;
  std::vector<const LeafT*> leaves;
  leaves.reserve(tree.leafCount());
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
  // Per leaf, the blocks whose cells can reach an inside sample of it (parallel over leaves,
  // each thread into its own list; sorted below, so the thread count does not matter).
  using Blocks = std::vector<Coord>;
  tbb::enumerable_thread_specific<Blocks> per_thread;
  parallelForChunks(
      0, static_cast<std::int64_t>(leaves.size()), 64, par, {}, [&](std::int64_t lo, std::int64_t hi) {
        Blocks& found = per_thread.local();
        for (std::size_t li = std::size_t(lo); li != std::size_t(hi); ++li) {
          const auto* data = leaves[li]->buffer().data();
          if (countInside(data, kBlock * kBlock * kBlock, iso, inside_above) == 0) continue;
          // The lower neighbour block along an axis only has cells reaching into this leaf
          // through its face at local coordinate 0 on that axis: add it only when an inside
          // sample is there. Leaf offsets are x-major: offset = x << 6 | y << 3 | z.
          // reach[c]: an inside sample on the lower faces of all the axes in c.
          auto inside = [&](int offset) { return sign * (static_cast<double>(data[offset]) - iso) <= 0; };
          bool reach[8] = {true, false, false, false, false, false, false, false};
          reach[1] = countInside(data, kBlock * kBlock, iso, inside_above) > 0;  // x = 0: offsets 0..63
          for (int u = 0; u < kBlock; ++u)
            for (int v = 0; v < kBlock; ++v) {
              reach[2] |= inside((u << 6) | v);         // y = 0: (x, z) = (u, v)
              reach[4] |= inside((u << 6) | (v << 3));  // z = 0: (x, y) = (u, v)
            }
          for (int v = 0; v < kBlock; ++v) {  // the lines where two faces meet, and their corner
            reach[3] |= inside(v);            // x = 0, y = 0: z = v
            reach[5] |= inside(v << 3);       // x = 0, z = 0: y = v
            reach[6] |= inside(v << 6);       // y = 0, z = 0: x = v
          }
          reach[7] = inside(0);
          const Coord o = leaves[li]->origin();
          for (int c = 0; c < 8; ++c) {
            if (reach[c])
              found.push_back(o - Coord((c & 1) * kBlock, ((c >> 1) & 1) * kBlock, ((c >> 2) & 1) * kBlock));
          }
        }
      });
  Blocks blocks;
  for (const Blocks& b : per_thread) blocks.insert(blocks.end(), b.begin(), b.end());
  using IterT = typename TreeT::ValueAllCIter;
  IterT it = tree.cbeginValueAll();
  it.setMaxDepth(IterT::LEAF_DEPTH - 1);
  auto floor8 = [](int v) {
    return v >= 0 ? (v / kBlock) * kBlock : -(((-v) + kBlock - 1) / kBlock) * kBlock;
  };
  for (; it; ++it) {
    if (!(sign * (static_cast<double>(*it) - iso) <= 0)) continue;
    openvdb::CoordBBox bb;
    it.getBoundingBox(bb);
    std::vector<std::pair<int, bool>> axes[3];
    for (int a = 0; a < 3; ++a) {
      for (int b = floor8(bb.min()[a] - 1); b <= floor8(bb.max()[a]); b += kBlock) {
        axes[a].push_back({b, b >= bb.min()[a] && b + kBlock <= bb.max()[a]});
      }
    }
    std::vector<int> z_shell;
    for (const auto& z : axes[2]) {
      if (!z.second) z_shell.push_back(z.first);
    }
    for (const auto& x : axes[0]) {
      for (const auto& y : axes[1]) {
        if (x.second && y.second) {
          for (int z : z_shell) blocks.emplace_back(x.first, y.first, z);
        } else {
          for (const auto& z : axes[2]) blocks.emplace_back(x.first, y.first, z.first);
        }
      }
    }
  }
  runWithThreads(par, [&] { tbb::parallel_sort(blocks.begin(), blocks.end()); });
  blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
  return blocks;
}

}  // namespace dmc_internal

void MesherOptions::validate() const {
  if (!std::isfinite(iso)) throw InputError("mesher: iso must be finite");
  if (!(qef_singular_cutoff > 0 && qef_singular_cutoff < 1)) {
    throw InputError("mesher: qef_singular_cutoff must be in (0, 1), got " +
                     std::to_string(qef_singular_cutoff));
  }
}

nlohmann::json MesherSummary::toJson() const {
  return {{"blocks_visited", blocks_visited},
          {"blocks_meshed", blocks_meshed},
          {"cells", cells},
          {"ambiguous_faces", ambiguous_faces},
          {"patch_vertices", patch_vertices},
          {"split_vertices", split_vertices},
          {"quads", quads},
          {"triangles", triangles},
          {"seconds", seconds}};
}

std::string MesherSummary::briefReport() const {
  std::ostringstream os;
  os << cells << " cells, " << (patch_vertices + split_vertices) << " vertices (" << split_vertices
     << " split), " << quads << " quads, " << triangles << " triangles, " << blocks_meshed << "/"
     << blocks_visited << " blocks, " << seconds << " s";
  return os.str();
}

DualMarchingCubes::DualMarchingCubes(const MesherOptions& options) : options_(options) {
  options_.validate();
}

void DualMarchingCubes::setColorGrid(openvdb::Vec3SGrid::ConstPtr colors) { colors_ = std::move(colors); }
void DualMarchingCubes::setLabelGrid(openvdb::Int32Grid::ConstPtr labels) { labels_ = std::move(labels); }

void MeshSlab::validate() const {
  constexpr int kLow = std::numeric_limits<int>::min(), kHigh = std::numeric_limits<int>::max();
  if ((z_begin != kLow && z_begin % dmc_internal::kBlock != 0) ||
      (z_end != kHigh && z_end % dmc_internal::kBlock != 0)) {
    throw InputError("mesher: slab bounds " + std::to_string(z_begin) + " .. " + std::to_string(z_end) +
                     " must be multiples of 8");
  }
  if (z_end <= z_begin) throw InputError("mesher: empty slab");
  if (vertex_base < 0) throw InputError("mesher: negative slab vertex base");
}

template <typename GridT>
Mesh DualMarchingCubes::mesh(const GridT& grid, MesherSummary* summary, Progress* progress) const {
  return meshImpl(grid, nullptr, nullptr, nullptr, summary, progress);
}

template <typename GridT>
Mesh DualMarchingCubes::meshSlab(const GridT& grid, const MeshSlab& slab, const MeshSeam& below,
                                 MeshSeam* above, MesherSummary* summary, Progress* progress) const {
  slab.validate();
  return meshImpl(grid, &slab, &below, above, summary, progress);
}

template <typename GridT>
Mesh DualMarchingCubes::meshImpl(const GridT& grid, const MeshSlab* slab, const MeshSeam* below,
                                 MeshSeam* above, MesherSummary* summary, Progress* progress) const {
  using namespace dmc_internal;
  using TreeT = typename GridT::TreeType;
  const auto t_start = std::chrono::steady_clock::now();
  options_.validate();
  const openvdb::math::Transform& xform = grid.transform();
  if (!xform.isLinear()) throw InputError("mesher: grid '" + grid.getName() + "' has a non-linear transform");
  const double iso = options_.iso;
  const double sign = options_.inside_above ? -1.0 : 1.0;
  const TreeT& tree = grid.tree();
  if (sign * (static_cast<double>(tree.background()) - iso) <= 0) {
    std::ostringstream os;
    os << "mesher: the background value " << tree.background() << " of grid '" << grid.getName()
       << "' is inside at iso " << iso << " (" << (options_.inside_above ? "inside above" : "inside below")
       << "); the space outside the stored data must be outside";
    throw InputError(os.str());
  }
  const CaseTable& table = caseTable();
  const bool sharp = options_.sharp_features;
  const bool with_normals = options_.normals;
  const double cutoff = options_.qef_singular_cutoff;

  Mesh mesh;
  MesherSummary sum;
  const Parallelism& par = options_.parallelism;
  {
    ProgressStage stage(progress, "meshing");
    // A slab keeps its own blocks and the block layer below it, whose cells the faces across
    // the seam join (their vertices are the previous slab's, numbered by `below`).
    const std::int64_t z_lo = slab ? std::int64_t(slab->z_begin) : 0;
    const std::int64_t z_hi = slab ? std::int64_t(slab->z_end) : 0;
    const std::vector<Coord> blocks = [&] {
      std::vector<Coord> all = candidateBlocks(tree, iso, sign, par);
      if (!slab) return all;
      std::vector<Coord> kept;
      for (const Coord& b : all) {
        if (b.z() >= z_lo - kBlock && b.z() < z_hi) kept.push_back(b);
      }
      return kept;
    }();
    auto ownedBlock = [&](const Coord& o) { return !slab || o.z() >= z_lo; };
    const std::size_t nblocks = blocks.size();
    const auto nb = static_cast<std::int64_t>(nblocks);
    std::vector<BlockOutput> out(nblocks);

    // Pass 1: cells, patches, vertices.
    // Samples needed around a block: the neighbour cell's corners (doubled-edge check) and the
    // central differences of the normals reach one sample beyond the block, the QEF's 4^3
    // neighbourhood of gradients two.
    const int margin = sharp ? 2 : 1;
    parallelForChunks(0, nb, 4, par, {progress, 0.0, 0.5}, [&](std::int64_t b_lo, std::int64_t b_hi) {
      openvdb::tree::ValueAccessor<const TreeT> acc(tree);
      Samples s;
      for (std::size_t bi = std::size_t(b_lo); bi != std::size_t(b_hi); ++bi) {
        const Coord origin = blocks[bi];
        fetchSamples(acc, origin, margin, iso, sign, s);
        BlockOutput& bo = out[bi];
        // Classify the 9^3 corners of the block's cells.
        int n_in = 0;
        for (int x = 0; x <= kBlock; ++x)
          for (int y = 0; y <= kBlock; ++y) {
            const int i0 = Samples::index(x, y, 0);
            for (int z = 0; z <= kBlock; ++z) {
              const std::uint8_t inside = s.g[i0 + z] <= 0;
              s.in[i0 + z] = inside;
              n_in += inside;
            }
          }
        if (n_in > 0 && n_in < (kBlock + 1) * (kBlock + 1) * (kBlock + 1)) {
          // The cells with a sign change, in the samples' (z-fastest) order; then room for
          // their records.
          std::uint16_t surface[kBlock * kBlock * kBlock];
          int n_surface = 0;
          for (int x = 0; x < kBlock; ++x)
            for (int y = 0; y < kBlock; ++y)
              for (int z = 0; z < kBlock; ++z) {
                const int quick = s.config(x, y, z);
                if (quick != 0 && quick != 255)
                  surface[n_surface++] = std::uint16_t(x + kBlock * (y + kBlock * z));
              }
          bo.cell_index.assign(kBlock * kBlock * kBlock, -1);
          bo.cells.reserve(std::size_t(n_surface));
          bo.positions.reserve(std::size_t(n_surface) + 4);
          if (with_normals) bo.gradients.reserve(std::size_t(n_surface) + 4);
          for (int si = 0; si < n_surface; ++si) {
            const int x = surface[si] % kBlock, y = (surface[si] / kBlock) % kBlock,
                      z = surface[si] / (kBlock * kBlock);
            double cg[8];
            const int config = cellConfig(s, x, y, z, cg);
            const int res = cellResolution(config, cg);
            const CaseEntry& e = table(config, res);
            CellRecord rec;
            rec.local = std::uint16_t(x + kBlock * (y + kBlock * z));
            rec.entry = std::uint16_t(config * 64 + res);
            rec.first_vertex = std::int32_t(bo.positions.size());
            rec.split_vertex[0] = rec.split_vertex[1] = rec.split_vertex[2] = -1;
            bo.ambiguous_faces += std::size_t(__builtin_popcount(e.ambiguous));
            PatchPoint pts[12];
            for (int p = 0; p < e.num_patches; ++p) {
              int n = 0;
              for (int edge = 0; edge < 12; ++edge) {
                if (e.edge_patch[edge] == p) pts[n++] = edgeCrossing(s, x, y, z, edge, cg, sharp);
              }
              const Vec3d local = placeVertex(s, x, y, z, pts, n, sharp, cutoff);
              bo.positions.push_back(Vec3d(origin.x() + x, origin.y() + y, origin.z() + z) + local);
              if (with_normals) bo.gradients.push_back(gradientAt(s, x, y, z, local));
            }
            // Doubled-edge fix on the +axis faces: both this cell and its neighbour hold
            // both segments of the shared face in one patch.
            for (int a = 0; a < 3; ++a) {
              const int f = 2 * a + 1;
              if (!((e.same_patch >> f) & 1)) continue;
              const int nx = x + (a == 0), ny = y + (a == 1), nz = z + (a == 2);
              double ng[8];
              const int nconfig = cellConfig(s, nx, ny, nz, ng);
              const CaseEntry& ne = table(nconfig, cellResolution(nconfig, ng));
              if (!((ne.same_patch >> (2 * a)) & 1)) continue;
              const PatchPoint p0 = edgeCrossing(s, x, y, z, e.split_edge[f][0], cg, false);
              const PatchPoint p1 = edgeCrossing(s, x, y, z, e.split_edge[f][1], cg, false);
              const Vec3d local = (p0.p + p1.p) * 0.5;
              rec.split_vertex[a] = std::int32_t(bo.positions.size());
              bo.positions.push_back(Vec3d(origin.x() + x, origin.y() + y, origin.z() + z) + local);
              if (with_normals) bo.gradients.push_back(gradientAt(s, x, y, z, local));
              ++bo.split_vertices;
            }
            bo.cell_index[rec.local] = std::int16_t(bo.cells.size());
            bo.cells.push_back(rec);
          }
        }
      }
    });

    // Global vertex numbering in block order (a slab: from its vertex base; the blocks below
    // it keep the numbers the previous slab gave them).
    const std::int64_t vertex_base = slab ? slab->vertex_base : 0;
    std::int64_t nverts = 0;
    for (std::size_t bi = 0; bi < nblocks; ++bi) {
      if (!ownedBlock(blocks[bi])) {
        if (out[bi].positions.empty()) continue;
        const auto& seam = below->blocks;
        auto it = std::lower_bound(
            seam.begin(), seam.end(), blocks[bi],
            [](const std::pair<Coord, std::int64_t>& e, const Coord& c) { return e.first < c; });
        if (it == seam.end() || it->first != blocks[bi]) {
          throw Error("mesher: slab seam does not hold the block below the slab at z " +
                      std::to_string(blocks[bi].z()) + " (slabs meshed out of order?)");
        }
        out[bi].vertex_offset = it->second;
        continue;
      }
      out[bi].vertex_offset = vertex_base + nverts;
      nverts += std::int64_t(out[bi].positions.size());
      sum.split_vertices += out[bi].split_vertices;
      sum.ambiguous_faces += out[bi].ambiguous_faces;
      sum.cells += out[bi].cells.size();
      if (!out[bi].cells.empty()) ++sum.blocks_meshed;
    }
    if (vertex_base + nverts > std::numeric_limits<std::int32_t>::max()) {
      throw Error("mesher: more than 2^31 vertices; split the grid into bricks");
    }
    if (above) {
      above->blocks.clear();
      for (std::size_t bi = 0; bi < nblocks; ++bi) {
        if (ownedBlock(blocks[bi]) && std::int64_t(blocks[bi].z()) == z_hi - kBlock &&
            !out[bi].positions.empty())
          above->blocks.emplace_back(blocks[bi], out[bi].vertex_offset);
      }
    }
    sum.blocks_visited = std::size_t(
        std::count_if(blocks.begin(), blocks.end(), [&](const Coord& o) { return ownedBlock(o); }));
    sum.patch_vertices = std::size_t(nverts) - sum.split_vertices;
    mesh.vertices.resize(std::size_t(nverts));
    if (options_.normals) mesh.normals.resize(std::size_t(nverts));
    const bool with_colors = bool(colors_);
    if (with_colors) mesh.colors.resize(std::size_t(nverts));
    double color_scale = 255.0;
    if (with_colors) {
      ColorRange range = options_.color_range;
      if (range == ColorRange::Auto) {
        float maxc = 0;
        for (auto it = colors_->cbeginValueOn(); it; ++it) {
          const auto v = *it;
          maxc = std::max({maxc, v[0], v[1], v[2]});
        }
        range = maxc > 1.0f ? ColorRange::Byte : ColorRange::Unit;
      }
      color_scale = range == ColorRange::Byte ? 1.0 : 255.0;
    }
    parallelForChunks(0, nb, 16, par, {}, [&](std::int64_t b_lo, std::int64_t b_hi) {
      std::unique_ptr<openvdb::Vec3SGrid::ConstAccessor> cacc;
      if (with_colors) cacc.reset(new openvdb::Vec3SGrid::ConstAccessor(colors_->getConstAccessor()));
      for (std::size_t bi = std::size_t(b_lo); bi != std::size_t(b_hi); ++bi) {
        BlockOutput& bo = out[bi];
        const bool owned = ownedBlock(blocks[bi]);
        if (!owned) {
          // Below the slab: only its positions, for the triangle split of the seam's faces.
          bo.world.reserve(bo.positions.size());
          for (const Vec3d& p : bo.positions) {
            const Vec3d w = xform.indexToWorld(p);
            bo.world.emplace_back(w[0], w[1], w[2]);
          }
        }
        for (std::size_t i = 0; i < bo.positions.size() && owned; ++i) {
          const std::size_t vi = std::size_t(bo.vertex_offset - vertex_base) + i;
          const Vec3d w = xform.indexToWorld(bo.positions[i]);
          mesh.vertices[vi] = Eigen::Vector3d(w[0], w[1], w[2]);
          if (options_.normals) {
            Vec3d n = xform.baseMap()->applyIJT(bo.gradients[i]);
            const double len = n.length();
            n = len > 0 ? n / len : Vec3d(0.0);
            mesh.normals[vi] = Eigen::Vector3f(float(n[0]), float(n[1]), float(n[2]));
          }
          if (with_colors) {
            const Vec3d ci = colors_->transform().worldToIndex(w);
            const openvdb::Vec3s c = openvdb::tools::BoxSampler::sample(*cacc, ci);
            Color col;
            for (int k = 0; k < 3; ++k) {
              col[k] = std::uint8_t(std::clamp(std::lround(double(c[k]) * color_scale), 0L, 255L));
            }
            mesh.colors[vi] = col;
          }
        }
        for (auto& rec : bo.cells) {
          rec.first_vertex += std::int32_t(bo.vertex_offset);
          for (auto& sv : rec.split_vertex) {
            if (sv >= 0) sv += std::int32_t(bo.vertex_offset);
          }
        }
        std::vector<Vec3d>().swap(bo.positions);
        std::vector<Vec3d>().swap(bo.gradients);
      }
    });

    // Pass 2: one polygon per sign-changing edge, owned by the cell at its (-u, -v) side.
    auto findBlock = [&](const Coord& o) -> const BlockOutput* {
      auto it = std::lower_bound(blocks.begin(), blocks.end(), o);
      if (it == blocks.end() || *it != o) return nullptr;
      return &out[std::size_t(it - blocks.begin())];
    };
    const bool tris = options_.triangles;
    const bool with_labels = bool(labels_);
    // Position of a vertex by its global number: this slab's, or one of the blocks below it.
    std::vector<std::pair<std::int64_t, const BlockOutput*>> below_blocks;
    for (std::size_t bi = 0; bi < nblocks; ++bi) {
      if (!ownedBlock(blocks[bi]) && !out[bi].world.empty())
        below_blocks.emplace_back(out[bi].vertex_offset, &out[bi]);
    }
    std::sort(below_blocks.begin(), below_blocks.end());
    auto vertexAt = [&](std::int32_t v) -> const Eigen::Vector3d& {
      if (std::int64_t(v) >= vertex_base) return mesh.vertices[std::size_t(v - vertex_base)];
      auto it = std::upper_bound(below_blocks.begin(), below_blocks.end(), std::int64_t(v),
                                 [](std::int64_t x, const auto& e) { return x < e.first; });
      if (it == below_blocks.begin()) throw Error("mesher: internal error: seam vertex not found");
      --it;
      const auto& w = it->second->world;
      if (std::int64_t(v) - it->first >= std::int64_t(w.size()))
        throw Error("mesher: internal error: seam vertex not found");
      return w[std::size_t(v - it->first)];
    };
    parallelForChunks(0, nb, 4, par, {progress, 0.5, 1.0}, [&](std::int64_t b_lo, std::int64_t b_hi) {
      std::unique_ptr<openvdb::Int32Grid::ConstAccessor> lacc;
      if (with_labels) lacc.reset(new openvdb::Int32Grid::ConstAccessor(labels_->getConstAccessor()));
      for (std::size_t bi = std::size_t(b_lo); bi != std::size_t(b_hi); ++bi) {
        BlockOutput& bo = out[bi];
        if (bo.cells.empty()) continue;
        const Coord origin = blocks[bi];
        const BlockOutput* nb[8];
        for (int c = 0; c < 8; ++c) {
          nb[c] = c == 0 ? &bo
                         : findBlock(origin + Coord((c & 1) * kBlock, ((c >> 1) & 1) * kBlock,
                                                    ((c >> 2) & 1) * kBlock));
        }
        auto cellAt = [&](int x, int y, int z) -> const CellRecord* {
          const int c = (x >= kBlock) | ((y >= kBlock) << 1) | ((z >= kBlock) << 2);
          const BlockOutput* b = nb[c];
          if (!b || b->cell_index.empty()) return nullptr;
          const int li = (x % kBlock) + kBlock * ((y % kBlock) + kBlock * (z % kBlock));
          const int idx = b->cell_index[std::size_t(li)];
          return idx < 0 ? nullptr : &b->cells[std::size_t(idx)];
        };
        std::int32_t poly[8];
        for (const CellRecord& rec : bo.cells) {
          const int x = rec.local % kBlock, y = (rec.local / kBlock) % kBlock,
                    z = rec.local / (kBlock * kBlock);
          const CaseEntry& e = table(rec.entry / 64, rec.entry % 64);
          const int config = rec.entry / 64;
          for (int a = 0; a < 3; ++a) {
            const int u = (a + 1) % 3, v = (a + 2) % 3;
            const int base = (1 << u) | (1 << v);
            const int edge0 = edgeId(a, base);
            if (e.edge_patch[edge0] == kNone) continue;
            if (slab) {
              // The face belongs to the slab of its highest cell: z + 1 unless the edge is along z.
              const std::int64_t top = std::int64_t(origin.z()) + z + (a == 2 ? 0 : 1);
              if (top < z_lo || top >= z_hi) continue;
            }
            // The four cells around the edge, counter-clockwise about +a.
            const int du[4] = {0, 1, 1, 0}, dv[4] = {0, 0, 1, 1};
            const CellRecord* cells[4];
            int edges[4];
            for (int k = 0; k < 4; ++k) {
              int off[3] = {x, y, z};
              off[u] += du[k];
              off[v] += dv[k];
              cells[k] = k == 0 ? &rec : cellAt(off[0], off[1], off[2]);
              edges[k] = edgeId(a, ((1 - du[k]) << u) | ((1 - dv[k]) << v));
              if (!cells[k]) throw Error("mesher: internal error: missing neighbour cell");
            }
            int n = 0;
            for (int k = 0; k < 4; ++k) {
              const CellRecord* ck = cells[k];
              const CaseEntry& ek = table(ck->entry / 64, ck->entry % 64);
              poly[n++] = ck->first_vertex + ek.edge_patch[edges[k]];
              // Split vertex on the face between cell k and cell k+1, if this edge is an edge of
              // the split segment. The lower cell of the pair along the face normal holds it.
              const int k1 = (k + 1) % 4;
              const int lower = (k == 0 || k == 3) ? 0 : (k == 1 ? 1 : 3);
              const int axis = (k == 0 || k == 2) ? u : v;
              const CellRecord* lc = cells[lower];
              (void)k1;
              if (lc->split_vertex[axis] >= 0) {
                const CaseEntry& el = table(lc->entry / 64, lc->entry % 64);
                const int f = 2 * axis + 1;
                if (el.split_edge[f][0] == edges[lower] || el.split_edge[f][1] == edges[lower]) {
                  poly[n++] = lc->split_vertex[axis];
                }
              }
            }
            const bool p_inside = (config >> base) & 1;
            if (!p_inside) std::reverse(poly, poly + n);
            std::int32_t label = 0;
            if (with_labels) {
              Coord in_voxel(origin.x() + x + ((base >> 0) & 1), origin.y() + y + ((base >> 1) & 1),
                             origin.z() + z + ((base >> 2) & 1));
              if (!p_inside) in_voxel[a] += 1;
              const Vec3d w = xform.indexToWorld(in_voxel);
              label = lacc->getValue(labels_->transform().worldToIndexNodeCentered(w));
            }
            if (n == 4) {
              if (tris) {
                const double d02 = (vertexAt(poly[0]) - vertexAt(poly[2])).squaredNorm();
                const double d13 = (vertexAt(poly[1]) - vertexAt(poly[3])).squaredNorm();
                if (d02 <= d13) {
                  bo.triangles.emplace_back(poly[0], poly[1], poly[2]);
                  bo.triangles.emplace_back(poly[0], poly[2], poly[3]);
                } else {
                  bo.triangles.emplace_back(poly[0], poly[1], poly[3]);
                  bo.triangles.emplace_back(poly[1], poly[2], poly[3]);
                }
                if (with_labels) bo.triangle_labels.insert(bo.triangle_labels.end(), 2, label);
              } else {
                bo.quads.emplace_back(poly[0], poly[1], poly[2], poly[3]);
                if (with_labels) bo.quad_labels.push_back(label);
              }
              continue;
            }
            // A polygon with split vertices: fan from the first split vertex (its diagonals
            // are new edges that no other face can hold, docs/mesher.md).
            int start = 0;
            for (int k = 0; k < n; ++k) {
              const std::int32_t vk = poly[k];
              bool is_split = true;
              for (int j = 0; j < 4; ++j) {
                const CaseEntry& ej = table(cells[j]->entry / 64, cells[j]->entry % 64);
                if (vk == cells[j]->first_vertex + ej.edge_patch[edges[j]]) is_split = false;
              }
              if (is_split) {
                start = k;
                break;
              }
            }
            std::int32_t ring[8];
            for (int k = 0; k < n; ++k) ring[k] = poly[(start + k) % n];
            if (tris) {
              for (int k = 1; k + 1 < n; ++k) {
                bo.triangles.emplace_back(ring[0], ring[k], ring[k + 1]);
                if (with_labels) bo.triangle_labels.push_back(label);
              }
            } else {
              int k = 1;
              for (; k + 2 < n; k += 2) {
                bo.quads.emplace_back(ring[0], ring[k], ring[k + 1], ring[k + 2]);
                if (with_labels) bo.quad_labels.push_back(label);
              }
              if (k + 1 < n) {
                bo.triangles.emplace_back(ring[0], ring[k], ring[k + 1]);
                if (with_labels) bo.triangle_labels.push_back(label);
              }
            }
          }
        }
      }
    });

    std::size_t nq = 0, nt = 0;
    for (const auto& bo : out) {
      nq += bo.quads.size();
      nt += bo.triangles.size();
    }
    mesh.quads.reserve(nq);
    mesh.triangles.reserve(nt);
    if (with_labels) {
      mesh.quad_labels.reserve(nq);
      mesh.triangle_labels.reserve(nt);
    }
    for (const auto& bo : out) {
      mesh.quads.insert(mesh.quads.end(), bo.quads.begin(), bo.quads.end());
      mesh.triangles.insert(mesh.triangles.end(), bo.triangles.begin(), bo.triangles.end());
      if (with_labels) {
        mesh.quad_labels.insert(mesh.quad_labels.end(), bo.quad_labels.begin(), bo.quad_labels.end());
        mesh.triangle_labels.insert(mesh.triangle_labels.end(), bo.triangle_labels.begin(),
                                    bo.triangle_labels.end());
      }
    }
    sum.quads = nq;
    sum.triangles = nt;
  }
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (summary) *summary = sum;
  return mesh;
}

template Mesh DualMarchingCubes::mesh<openvdb::FloatGrid>(const openvdb::FloatGrid&, MesherSummary*,
                                                          Progress*) const;
template Mesh DualMarchingCubes::mesh<openvdb::DoubleGrid>(const openvdb::DoubleGrid&, MesherSummary*,
                                                           Progress*) const;
template Mesh DualMarchingCubes::meshSlab<openvdb::FloatGrid>(const openvdb::FloatGrid&, const MeshSlab&,
                                                              const MeshSeam&, MeshSeam*, MesherSummary*,
                                                              Progress*) const;
template Mesh DualMarchingCubes::meshSlab<openvdb::DoubleGrid>(const openvdb::DoubleGrid&, const MeshSlab&,
                                                               const MeshSeam&, MeshSeam*, MesherSummary*,
                                                               Progress*) const;

Mesh meshGrid(const openvdb::FloatGrid& grid, const MesherOptions& options, MesherSummary* summary,
              Progress* progress) {
  return DualMarchingCubes(options).mesh(grid, summary, progress);
}
Mesh meshGrid(const openvdb::DoubleGrid& grid, const MesherOptions& options, MesherSummary* summary,
              Progress* progress) {
  return DualMarchingCubes(options).mesh(grid, summary, progress);
}

namespace {
template <typename MaskGridT>
Mesh meshMaskImpl(const MaskGridT& mask, const MesherOptions& options, MesherSummary* summary,
                  Progress* progress) {
  openvdb::FloatGrid field(
      openvdb::FloatTree::Ptr(new openvdb::FloatTree(mask.tree(), 0.0f, 1.0f, openvdb::TopologyCopy())));
  field.setTransform(mask.transform().copy());
  field.setName(mask.getName());
  MesherOptions o = options;
  o.iso = 0.5;
  o.inside_above = true;
  return DualMarchingCubes(o).mesh(field, summary, progress);
}
}  // namespace

Mesh meshMask(const openvdb::BoolGrid& mask, const MesherOptions& options, MesherSummary* summary,
              Progress* progress) {
  return meshMaskImpl(mask, options, summary, progress);
}
Mesh meshMask(const openvdb::MaskGrid& mask, const MesherOptions& options, MesherSummary* summary,
              Progress* progress) {
  return meshMaskImpl(mask, options, summary, progress);
}

openvdb::FloatGrid::Ptr denseToSparseForMeshing(const float* data, const openvdb::Coord& dims,
                                                float background, const MesherOptions& options) {
  using openvdb::Coord;
  options.validate();
  const double iso = options.iso;
  const bool inside_above = options.inside_above;
  const Parallelism& parallelism = options.parallelism;
  if (!data) throw InputError("denseToSparseForMeshing: null data");
  if (dims.x() <= 0 || dims.y() <= 0 || dims.z() <= 0)
    throw InputError("denseToSparseForMeshing: empty dimensions");
  const double sign = inside_above ? -1.0 : 1.0;
  if (sign * (double(background) - iso) <= 0)
    throw InputError("denseToSparseForMeshing: the background value is inside");
  const int nbx = (dims.x() + 7) / 8, nby = (dims.y() + 7) / 8, nbz = (dims.z() + 7) / 8;
  const std::size_t nb = std::size_t(nbx) * nby * nbz;
  // Per block: 0 all outside, 1 all inside, 2 mixed. Samples beyond the array are background.
  std::vector<std::uint8_t> cls(nb);
  std::vector<float> inside_value(nb, background);
  auto grid = openvdb::FloatGrid::create(background);
  // Blocks are independent: chunks of 64 keep the loop's bookkeeping negligible.
  constexpr std::int64_t kChunk = 64;
  const auto nblocks = static_cast<std::int64_t>(nb);
  parallelForChunks(0, nblocks, kChunk, parallelism, {}, [&](std::int64_t b_lo, std::int64_t b_hi) {
    for (std::size_t b = std::size_t(b_lo); b != std::size_t(b_hi); ++b) {
      const int bx = int(b % nbx), by = int((b / nbx) % nby), bz = int(b / (std::size_t(nbx) * nby));
      const int x1 = std::min(dims.x(), bx * 8 + 8), y1 = std::min(dims.y(), by * 8 + 8),
                z1 = std::min(dims.z(), bz * 8 + 8);
      const int nx = x1 - bx * 8;
      int n_in = 0;
      for (int z = bz * 8; z < z1; ++z)
        for (int y = by * 8; y < y1; ++y) {
          n_in += dmc_internal::countInside(data + (std::size_t(z) * dims.y() + y) * dims.x() + bx * 8, nx,
                                            iso, inside_above);
        }
      const bool partial = nx < 8 || y1 - by * 8 < 8 || z1 - bz * 8 < 8;  // partly background
      const bool any_in = n_in > 0, any_out = partial || n_in < nx * (y1 - by * 8) * (z1 - bz * 8);
      if (any_in && !any_out)
        inside_value[b] = data[(std::size_t(bz * 8) * dims.y() + by * 8) * dims.x() + bx * 8];
      cls[b] = any_in && any_out ? 2 : (any_in ? 1 : 0);
    }
  });
  // A block becomes a leaf when it or any of its 26 neighbours differs from it, so every
  // sample the mesher reads (corners of sign-changing cells and their central differences,
  // at most two samples away) is the array's own value.
  std::vector<std::uint8_t> make_leaf(nb, 0);
  parallelForChunks(0, nblocks, kChunk, parallelism, {}, [&](std::int64_t b_lo, std::int64_t b_hi) {
    for (std::size_t b = std::size_t(b_lo); b != std::size_t(b_hi); ++b) {
      const int bx = int(b % nbx), by = int((b / nbx) % nby), bz = int(b / (std::size_t(nbx) * nby));
      bool leaf = cls[b] == 2;
      for (int dz = -1; dz <= 1 && !leaf; ++dz)
        for (int dy = -1; dy <= 1 && !leaf; ++dy)
          for (int dx = -1; dx <= 1 && !leaf; ++dx) {
            const int x = bx + dx, y = by + dy, z = bz + dz;
            std::uint8_t c = 0;  // beyond the array: background, outside
            if (x >= 0 && y >= 0 && z >= 0 && x < nbx && y < nby && z < nbz) {
              c = cls[std::size_t(x) + nbx * (std::size_t(y) + std::size_t(nby) * z)];
            }
            if (c != cls[b]) leaf = true;
          }
      make_leaf[b] = leaf;
    }
  });
  std::vector<openvdb::FloatTree::LeafNodeType*> leaves(nb, nullptr);
  parallelForChunks(0, nblocks, kChunk, parallelism, {}, [&](std::int64_t b_lo, std::int64_t b_hi) {
    for (std::size_t b = std::size_t(b_lo); b != std::size_t(b_hi); ++b) {
      if (!make_leaf[b]) continue;
      const int bx = int(b % nbx), by = int((b / nbx) % nby), bz = int(b / (std::size_t(nbx) * nby));
      auto* leaf = new openvdb::FloatTree::LeafNodeType(Coord(bx * 8, by * 8, bz * 8), background, true);
      float* values = leaf->buffer().data();
      const int x1 = std::min(dims.x(), bx * 8 + 8), y1 = std::min(dims.y(), by * 8 + 8),
                z1 = std::min(dims.z(), bz * 8 + 8);
      // Samples beyond the array stay inactive background.
      const bool partial = x1 - bx * 8 < 8 || y1 - by * 8 < 8 || z1 - bz * 8 < 8;
      if (partial) leaf->setValuesOff();
      for (int z = bz * 8; z < z1; ++z)
        for (int y = by * 8; y < y1; ++y) {
          const float* row = data + (std::size_t(z) * dims.y() + y) * dims.x();
          for (int x = bx * 8; x < x1; ++x) {
            const openvdb::Index offset = openvdb::Index(((x & 7) << 6) | ((y & 7) << 3) | (z & 7));
            values[offset] = row[x];
            if (partial) leaf->setValueOn(offset);
          }
        }
      leaves[b] = leaf;
    }
  });
  auto& tree = grid->tree();
  for (std::size_t b = 0; b < nb; ++b) {
    if (leaves[b]) {
      tree.addLeaf(leaves[b]);
    } else if (cls[b] == 1) {
      const int bx = int(b % nbx), by = int((b / nbx) % nby), bz = int(b / (std::size_t(nbx) * nby));
      tree.addTile(1, Coord(bx * 8, by * 8, bz * 8), inside_value[b], true);
    }
  }
  return grid;
}

}  // namespace vdbscan
