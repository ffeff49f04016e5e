#include "vdbscan/geometry/ray_march.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"

namespace vdbscan {

namespace {

using Tree = openvdb::BoolTree;
using Root = Tree::RootNodeType;
constexpr int kLog2Upper = Root::ChildNodeType::ChildNodeType::TOTAL;  // 7: an internal child
constexpr int kLog2Leaf = Tree::LeafNodeType::TOTAL;                   // 3: a leaf

// The ray in "cell space": index space shifted by half a voxel, so voxel v covers [v, v + 1).
struct CellRay {
  double p[3], d[3], inv[3];
  int step[3];
  // Time at which the ray leaves voxel index `v` on axis `a` (infinite when parallel to it).
  double exitTime(int a, int v) const {
    if (step[a] == 0) return std::numeric_limits<double>::infinity();
    return (double(step[a] > 0 ? v + 1 : v) - p[a]) * inv[a];
  }
};

// Lowest axis among equal times: the walk's tie rule.
int firstAxis(const double t[3]) {
  int a = 0;
  if (t[1] < t[a]) a = 1;
  if (t[2] < t[a]) a = 2;
  return a;
}

// Whether the walk, stepping along axis `a` at time `T`, has already left voxel `v` on axis `b`.
bool leftBefore(const CellRay& r, int b, int v, double T, int a) {
  const double tb = r.exitTime(b, v);
  return tb < T || (tb == T && b < a);
}

}  // namespace

void RayMarcher::Occupancy::build(const openvdb::BoolTree& tree, const openvdb::CoordBBox& bounds, int l) {
  log2 = l;
  for (int a = 0; a < 3; ++a) {
    lo[a] = bounds.min()[a] >> log2;
    dims[a] = (bounds.max()[a] >> log2) - lo[a] + 1;
  }
  const std::uint64_t n = std::uint64_t(dims[0]) * std::uint64_t(dims[1]) * std::uint64_t(dims[2]);
  checkAllocation((n + 63) / 64 * 8, "ray march: the occupancy of " + std::to_string(n) + " blocks",
                  "plan over a smaller box");
  bits.assign(std::size_t((n + 63) / 64), 0);
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf)
    if (!leaf->isEmpty()) mark(leaf->getNodeBoundingBox());
  // Active tiles only (the leaf level is covered above).
  auto tile = tree.cbeginValueOn();
  tile.setMaxDepth(openvdb::BoolTree::ValueOnCIter::LEAF_DEPTH - 1);
  for (; tile; ++tile) mark(tile.getBoundingBox());
}

void RayMarcher::Occupancy::mark(const openvdb::CoordBBox& voxels) {
  openvdb::Coord b0, b1;
  for (int a = 0; a < 3; ++a) {
    b0[a] = std::max(voxels.min()[a] >> log2, lo[a]);
    b1[a] = std::min(voxels.max()[a] >> log2, lo[a] + dims[a] - 1);
    if (b0[a] > b1[a]) return;
  }
  for (int z = b0[2]; z <= b1[2]; ++z)
    for (int y = b0[1]; y <= b1[1]; ++y)
      for (int x = b0[0]; x <= b1[0]; ++x) {
        const std::int64_t i = (std::int64_t(z - lo[2]) * dims[1] + (y - lo[1])) * dims[0] + (x - lo[0]);
        bits[std::size_t(i) >> 6] |= std::uint64_t(1) << (i & 63);
      }
}

RayMarcher::RayMarcher(openvdb::BoolGrid::ConstPtr grid, const openvdb::CoordBBox& bounds)
    : grid_(std::move(grid)), bounds_(bounds) {
  if (!grid_) throw InputError("ray march: no grid");
  if (!grid_->transform().isLinear()) throw InputError("ray march: the grid's transform is not linear");
  if (bounds_.empty()) bounds_ = grid_->evalActiveVoxelBoundingBox();
  if (bounds_.empty()) return;
  for (int l = kLog2Upper; l >= kLog2Leaf; --l) levels_.emplace_back().build(grid_->tree(), bounds_, l);
}

MarchHit RayMarcher::marchWorld(const openvdb::Vec3d& origin, const openvdb::Vec3d& direction,
                                double max_distance, MarchMode mode) const {
  const double len = direction.length();
  if (!(len > 0) || !std::isfinite(len)) return {};
  const openvdb::Vec3d u = direction / len;
  const auto& xf = grid_->transform();
  const openvdb::Vec3d o = xf.worldToIndex(origin);
  const openvdb::Vec3d d = xf.worldToIndex(origin + u) - o;
  return marchIndex(o, d, 0.0, max_distance, mode);
}

MarchHit RayMarcher::marchIndex(const openvdb::Vec3d& origin, const openvdb::Vec3d& direction, double t0,
                                double t1, MarchMode mode) const {
  MarchHit out;
  if (bounds_.empty() || !(t1 >= t0)) return out;
  CellRay r;
  double tin = t0, tout = t1;
  for (int a = 0; a < 3; ++a) {
    r.p[a] = origin[a] + 0.5;
    r.d[a] = direction[a];
    const double lo = bounds_.min()[a], hi = double(bounds_.max()[a]) + 1.0;
    if (r.d[a] == 0.0) {
      r.step[a] = 0;
      r.inv[a] = 0;
      if (r.p[a] < lo || r.p[a] >= hi) return out;
      continue;
    }
    r.step[a] = r.d[a] > 0 ? 1 : -1;
    r.inv[a] = 1.0 / r.d[a];
    double ta = (lo - r.p[a]) * r.inv[a], tb = (hi - r.p[a]) * r.inv[a];
    if (ta > tb) std::swap(ta, tb);
    tin = std::max(tin, ta);
    tout = std::min(tout, tb);
  }
  if (!(tin <= tout)) return out;

  openvdb::Coord v;
  for (int a = 0; a < 3; ++a) {
    const double x = r.p[a] + tin * r.d[a];
    v[a] = std::clamp(static_cast<int>(std::floor(x)), bounds_.min()[a], bounds_.max()[a]);
  }
  double t = tin;
  // Unregistered (IsSafe = false): the tree is not modified while the marcher lives, and a
  // registered accessor costs a concurrent hash-map insert and erase per ray.
  openvdb::tree::ValueAccessor<const Tree, false> acc(grid_->tree());
  const bool skip = mode == MarchMode::Hierarchical;
  // The leaf the walk is in (voxel steps inside it read its mask without the accessor).
  const Tree::LeafNodeType* leaf = nullptr;
  openvdb::Coord leaf_origin(std::numeric_limits<openvdb::Int32>::max());
  constexpr int kLeafMask = ~((1 << kLog2Leaf) - 1);
  while (true) {
    ++out.cells;
    int log2 = 0;  // size of the empty cell to cross: 0 = one voxel
    if (!skip) {
      if (acc.isValueOn(v)) break;
    } else if (leaf && (v[0] & kLeafMask) == leaf_origin[0] && (v[1] & kLeafMask) == leaf_origin[1] &&
               (v[2] & kLeafMask) == leaf_origin[2]) {
      if (leaf->isValueOn(v)) break;
    } else if (!levels_.back().occupied(v)) {
      // The largest empty block around v (a block is empty when its parent is).
      for (const Occupancy& level : levels_)
        if (!level.occupied(v)) {
          log2 = level.log2;
          break;
        }
    } else if ((leaf = acc.probeConstLeaf(v)) != nullptr) {
      leaf_origin = leaf->origin();
      if (leaf->isValueOn(v)) break;
    } else {
      break;  // an occupied block without a leaf lies in an active tile
    }
    int a;
    double T;
    if (log2 == 0) {
      const double te[3] = {r.exitTime(0, v[0]), r.exitTime(1, v[1]), r.exitTime(2, v[2])};
      a = firstAxis(te);
      T = te[a];
      v[a] += r.step[a];
    } else {
      // Leave the node along the axis whose far face comes first; the other axes advance to
      // the voxel the walk would be in at that moment.
      const int mask = ~((1 << log2) - 1);
      int far[3];
      double te[3];
      for (int b = 0; b < 3; ++b) {
        const int o = v[b] & mask;
        far[b] = r.step[b] > 0 ? o + (1 << log2) - 1 : o;
        te[b] = r.exitTime(b, far[b]);
      }
      a = firstAxis(te);
      T = te[a];
      for (int b = 0; b < 3; ++b) {
        if (b == a || r.step[b] == 0) continue;
        // Estimate, kept between the current voxel and the node's far face, then corrected.
        int e = static_cast<int>(std::floor(r.p[b] + T * r.d[b]));
        e = r.step[b] > 0 ? std::clamp(e, v[b], far[b]) : std::clamp(e, far[b], v[b]);
        while (e != far[b] && leftBefore(r, b, e, T, a)) e += r.step[b];
        while (e != v[b] && !leftBefore(r, b, e - r.step[b], T, a)) e -= r.step[b];
        v[b] = e;
      }
      v[a] = far[a] + r.step[a];
    }
    t = T;
    if (t > tout || !bounds_.isInside(v)) return out;
  }
  out.hit = true;
  out.voxel = v;
  out.t = t;
  return out;
}

}  // namespace vdbscan
