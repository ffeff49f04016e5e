#include "vdbscan/fusion/range_evidence.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/grid_transform.h"

namespace vdbscan {

void RangeEvidenceOptions::validate() const {
  if (!(max_range >= 0) || !std::isfinite(max_range))
    throw InputError("range evidence: max_range must be >= 0 (0 = no limit), got " +
                     std::to_string(max_range));
  if (!(surface_margin >= 0) || !std::isfinite(surface_margin))
    throw InputError("range evidence: surface_margin must be >= 0, got " + std::to_string(surface_margin));
  if (no_return == NoReturn::Free && max_range <= 0)
    throw InputError("range evidence: no_return = free needs a max_range > 0 (how far is free?)");
}

RangeEvidence::RangeEvidence(const std::vector<DepthImage>& images, const RangeEvidenceOptions& options) {
  options.validate();
  if (images.empty()) throw InputError("range evidence: no depth images");
  views_.reserve(images.size());
  for (const DepthImage& img : images) {
    img.validate();
    View v{img.name, img.camera.camFromWorld(), DepthFootprint(img.camera), {}, 0.0, {}};
    const int W = img.width(), H = img.height();
    Level base;
    base.width = W;
    base.height = H;
    base.lo.resize(static_cast<std::size_t>(W) * H);
    const float margin = static_cast<float>(options.surface_margin);
    const float range = options.max_range > 0 ? static_cast<float>(options.max_range)
                                              : std::numeric_limits<float>::infinity();
    const float none = options.no_return == NoReturn::Free ? range : 0.0f;
    std::size_t positive = 0;
    for (std::size_t k = 0; k < base.lo.size(); ++k) {
      const float d = img.depth[k];
      const float f = d > 0 ? std::max(0.0f, std::min(d, range) - (d <= range ? margin : 0.0f)) : none;
      base.lo[k] = f;
      positive += f > 0;
    }
    base.hi = base.lo;
    v.prior = static_cast<double>(positive) / static_cast<double>(base.lo.size());
    v.levels.push_back(std::move(base));
    while (v.levels.back().width > 1 || v.levels.back().height > 1) {
      const Level& p = v.levels.back();
      Level q;
      q.width = (p.width + 1) / 2;
      q.height = (p.height + 1) / 2;
      q.lo.assign(static_cast<std::size_t>(q.width) * q.height, std::numeric_limits<float>::infinity());
      q.hi.assign(q.lo.size(), -std::numeric_limits<float>::infinity());
      for (int j = 0; j < p.height; ++j) {
        for (int i = 0; i < p.width; ++i) {
          const std::size_t a = static_cast<std::size_t>(j) * p.width + i;
          const std::size_t b = static_cast<std::size_t>(j / 2) * q.width + i / 2;
          q.lo[b] = std::min(q.lo[b], p.lo[a]);
          q.hi[b] = std::max(q.hi[b], p.hi[a]);
        }
      }
      v.levels.push_back(std::move(q));
    }
    views_.push_back(std::move(v));
  }
}

void RangeEvidence::bind(const EvidenceFrame& frame) {
  if (!frame.index_to_world) throw InputError("range evidence: bind() without a transform");
  const Eigen::Matrix4d world_from_index = indexToWorldMatrix(*frame.index_to_world);
  for (View& v : views_) v.cam_from_index = (v.cam_from_world.matrix() * world_from_index).topRows<3>();
  voxel_test_ = frame.voxel_test;
}

std::pair<float, float> RangeEvidence::query(const View& v, const PixelRect& r) const {
  const int w = r.i1 - r.i0 + 1, h = r.j1 - r.j0 + 1;
  int level = 0;
  if (w * h > 16) {
    const int span = std::max(w, h);
    while ((span >> (level + 1)) >= 2) ++level;  // blocks of 2^level: the span covers 2..5 of them
  }
  const Level& L = v.levels[level];
  float lo = std::numeric_limits<float>::infinity(), hi = -std::numeric_limits<float>::infinity();
  for (int j = r.j0 >> level; j <= r.j1 >> level; ++j) {
    const std::size_t row = static_cast<std::size_t>(j) * L.width;
    for (int i = r.i0 >> level; i <= r.i1 >> level; ++i) {
      lo = std::min(lo, L.lo[row + i]);
      hi = std::max(hi, L.hi[row + i]);
    }
  }
  return {lo, hi};
}

std::pair<float, float> RangeEvidence::freeDepthRange(int view, int i0, int j0, int i1, int j1) const {
  const Level& base = views_[view].levels[0];
  PixelRect r{std::max(i0, 0), std::max(j0, 0), std::min(i1, base.width - 1), std::min(j1, base.height - 1),
              false};
  if (r.empty()) return {0.0f, 0.0f};
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (int j = r.j0; j <= r.j1; ++j) {
    for (int i = r.i0; i <= r.i1; ++i) {
      lo = std::min(lo, base.lo[static_cast<std::size_t>(j) * base.width + i]);
      hi = std::max(hi, base.hi[static_cast<std::size_t>(j) * base.width + i]);
    }
  }
  return {lo, hi};
}

Classification RangeEvidence::classifyBox(int view, const openvdb::CoordBBox& box, EvidenceState*) const {
  const View& v = views_[view];
  const double off = voxel_test_ == VoxelTest::Centre ? 0.0 : 0.5;
  const Eigen::Vector3d base =
      v.cam_from_index * Eigen::Vector4d(box.min().x() - off, box.min().y() - off, box.min().z() - off, 1.0);
  const Eigen::Vector3d ex = v.cam_from_index.col(0) * (box.max().x() - box.min().x() + 2 * off);
  const Eigen::Vector3d ey = v.cam_from_index.col(1) * (box.max().y() - box.min().y() + 2 * off);
  const Eigen::Vector3d ez = v.cam_from_index.col(2) * (box.max().z() - box.min().z() + 2 * off);
  Eigen::Vector3d c[8];
  double zmin = 1e300, zmax = -1e300;
  for (int k = 0; k < 8; ++k) {
    c[k] = base;
    if (k & 1) c[k] += ex;
    if (k & 2) c[k] += ey;
    if (k & 4) c[k] += ez;
    zmin = std::min(zmin, c[k].z());
    zmax = std::max(zmax, c[k].z());
  }
  if (zmax <= 0) return {Verdict::Full, false};   // wholly behind the camera: not observed
  if (zmin <= 0) return {Verdict::Split, false};  // straddles the camera plane
  const PixelRect r = v.footprint.rect(c, 8);
  if (r.empty()) return {Verdict::Full, false};  // misses the image
  const auto [lo, hi] = query(v, r);
  if (!r.clipped && zmax < lo) return {Verdict::Empty, true};
  if (zmin >= hi) return {Verdict::Full, !r.clipped};
  return {Verdict::Split, false};
}

Classification RangeEvidence::classifyVoxel(int view, const openvdb::Coord& ijk, EvidenceState* state) const {
  return classifyBox(view, openvdb::CoordBBox(ijk, ijk), state);
}

}  // namespace vdbscan
