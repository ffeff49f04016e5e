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
  for (const DepthImage& scan : images) {
    scan.validate();
    if (scan.model != RangeModel::Line) {
      views_.push_back(makeView(scan, options, false));
      continue;
    }
    const std::vector<DepthImage> rows = rangeViews(scan);
    View line{scan.name,
              scan.sensorFromWorld(0),
              RangeFootprint(rows.front(), true),
              {},
              0.0,
              {},
              0.5 * scan.fan.pitch,
              {}};
    for (const DepthImage& img : rows) {
      line.profiles.push_back(makeView(img, options, true));
      line.prior += line.profiles.back().prior / scan.height();
      line.x0_world += img.camera.center() / scan.height();
    }
    views_.push_back(std::move(line));
  }
}

RangeEvidence::View RangeEvidence::makeView(const DepthImage& img, const RangeEvidenceOptions& options,
                                            bool profile) const {
  View v{img.name, img.sensorFromWorld(0), RangeFootprint(img, profile), {}, 0.0, {}, 0.0, {}};
  const int W = img.width(), H = img.height();
  Level base;
  base.width = W;
  base.height = H;
  base.lo.resize(static_cast<std::size_t>(W) * H);
  const float margin = static_cast<float>(options.surface_margin);
  const float range =
      options.max_range > 0 ? static_cast<float>(options.max_range) : std::numeric_limits<float>::infinity();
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
  return v;
}

void RangeEvidence::bind(const EvidenceFrame& frame) {
  if (!frame.index_to_world) throw InputError("range evidence: bind() without a transform");
  const Eigen::Matrix4d world_from_index = indexToWorldMatrix(*frame.index_to_world);
  for (View& v : views_) {
    v.cam_from_index = (v.cam_from_world.matrix() * world_from_index).topRows<3>();
    for (View& p : v.profiles) p.cam_from_index = (p.cam_from_world.matrix() * world_from_index).topRows<3>();
    if (v.profiles.empty()) continue;
    const Eigen::Vector4d x0 = world_from_index.inverse() * v.x0_world.homogeneous();
    v.x0_index = x0.head<3>();
    v.plane_norm = v.profiles.front().cam_from_index.row(1).head<3>().norm();
    v.blocks.clear();
    constexpr std::size_t kBlock = 16;
    for (std::size_t b = 0; b < v.profiles.size(); b += kBlock) {
      View::Block blk;
      blk.first = b;
      blk.end = std::min(b + kBlock, v.profiles.size());
      const Eigen::Matrix<double, 1, 4> y0 = v.profiles[b].cam_from_index.row(1);
      for (std::size_t r = b; r < blk.end; ++r) {
        const Eigen::Matrix<double, 1, 4> d = v.profiles[r].cam_from_index.row(1) - y0;
        blk.slope = std::max(blk.slope, d.head<3>().norm());
        blk.offset = std::max(blk.offset, std::abs(d.dot(x0.transpose())));
      }
      // Rounding: the bound is used to skip, so err on the side of not skipping.
      blk.slope = blk.slope * (1 + 1e-9) + 1e-12;
      blk.offset = blk.offset * (1 + 1e-9) + 1e-9;
      v.blocks.push_back(blk);
    }
  }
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
  return v.profiles.empty() ? classifyView(v, box) : classifyLine(v, box);
}

Classification RangeEvidence::classifyLine(const View& v, const openvdb::CoordBBox& box) const {
  const double off = voxel_test_ == VoxelTest::Centre ? 0.0 : 0.5;
  const Eigen::Vector3d size(box.max().x() - box.min().x() + 2 * off, box.max().y() - box.min().y() + 2 * off,
                             box.max().z() - box.min().z() + 2 * off);
  const Eigen::Vector4d centre(box.min().x() - off + 0.5 * size.x(), box.min().y() - off + 0.5 * size.y(),
                               box.min().z() - off + 0.5 * size.z(), 1.0);
  const double h = v.half_thickness;
  // An affine function of index space over the box: its value at the centre and half its spread.
  auto centreAndSpread = [&](const Eigen::Matrix<double, 1, 4>& f) {
    return std::make_pair(
        f.dot(centre.transpose()),
        0.5 * (std::abs(f(0)) * size.x() + std::abs(f(1)) * size.y() + std::abs(f(2)) * size.z()));
  };
  auto plane = [&](std::size_t r) -> Eigen::Matrix<double, 1, 4> {
    return v.profiles[r].cam_from_index.row(1);
  };
  // The profiles whose slab (|y| <= h about the plane y = 0 of their frame) reaches the box,
  // in runs of consecutive profiles.
  const std::size_t n = v.profiles.size();
  std::vector<char> touch(n, 0);
  bool any = false;
  const double spread = 0.5 * v.plane_norm * size.norm() * (1 + 1e-9);  // >= every profile's
  const double from_x0 = (centre.head<3>() - v.x0_index).norm();
  for (const View::Block& blk : v.blocks) {
    if (std::abs(plane(blk.first).dot(centre.transpose())) - blk.slope * from_x0 - blk.offset - spread > h)
      continue;  // no profile of the block reaches the box
    for (std::size_t r = blk.first; r < blk.end; ++r) {
      const auto [y, e] = centreAndSpread(plane(r));
      touch[r] = std::abs(y) - e <= h;
      any = any || touch[r];
    }
  }
  if (!any) return {Verdict::Full, false};  // no profile reads any point of the box
  // Every point of the box lies within h of some profile plane when, for some run a .. b, the
  // signed distances s_r over the box of the profiles a-1 .. b+1 fall monotonically in steps
  // of at most 2h, from >= -h to <= h: a point's first s_r <= h is then > -h. (A turntable's
  // profiles 180 degrees apart share their plane: one run per side.)
  auto runCovers = [&](std::size_t a, std::size_t b) {
    const std::size_t A = a > 0 ? a - 1 : a, B = std::min(b + 1, n - 1);
    if (A == B) return false;
    const double sign = centreAndSpread(plane(A)).first >= centreAndSpread(plane(B)).first ? 1.0 : -1.0;
    const auto [ya, ea] = centreAndSpread(sign * plane(A));
    const auto [yb, eb] = centreAndSpread(sign * plane(B));
    if (ya - ea < -h || yb + eb > h) return false;
    for (std::size_t r = A; r < B; ++r) {
      const auto [d, e] = centreAndSpread(sign * (plane(r) - plane(r + 1)));
      if (d - e < 0 || d + e > 2 * h) return false;
    }
    return true;
  };
  // Each run is one side of the turntable (one sweep of the sensor past the box): the box is
  // Empty when a run covers it and each of its profiles says Empty (each point then lies in
  // front of the readings of a profile whose slab holds it), Full when every profile that
  // reaches it says Full.
  bool all_full = true, seen = true;
  for (std::size_t r = 0; r < n;) {
    if (!touch[r]) {
      ++r;
      continue;
    }
    std::size_t e = r;
    while (e + 1 < n && touch[e + 1]) ++e;
    bool run_empty = true;
    for (std::size_t q = r; q <= e; ++q) {
      const Classification c = classifyView(v.profiles[q], box);
      run_empty = run_empty && c.verdict == Verdict::Empty;
      if (c.verdict != Verdict::Full) all_full = false;
      seen = seen && c.seen;
      if (!run_empty && !all_full) break;
    }
    if (run_empty && runCovers(r, e)) return {Verdict::Empty, true};
    r = e + 1;
  }
  if (all_full) return {Verdict::Full, false};  // points in no slab are not observed: not `seen`
  return {Verdict::Split, false};
}

Classification RangeEvidence::classifyView(const View& v, const openvdb::CoordBBox& box) const {
  const double off = voxel_test_ == VoxelTest::Centre ? 0.0 : 0.5;
  const Eigen::Vector3d base =
      v.cam_from_index * Eigen::Vector4d(box.min().x() - off, box.min().y() - off, box.min().z() - off, 1.0);
  const Eigen::Vector3d ex = v.cam_from_index.col(0) * (box.max().x() - box.min().x() + 2 * off);
  const Eigen::Vector3d ey = v.cam_from_index.col(1) * (box.max().y() - box.min().y() + 2 * off);
  const Eigen::Vector3d ez = v.cam_from_index.col(2) * (box.max().z() - box.min().z() + 2 * off);
  Eigen::Vector3d c[8];
  for (int k = 0; k < 8; ++k) {
    c[k] = base;
    if (k & 1) c[k] += ex;
    if (k & 2) c[k] += ey;
    if (k & 4) c[k] += ez;
  }
  const RangeBox b = v.footprint.box(c);
  if (b.place == RangeBox::Place::Behind) return {Verdict::Full, false};      // not observed
  if (b.place == RangeBox::Place::Straddles) return {Verdict::Split, false};  // the sensor plane
  const PixelRect& r = b.rect;
  if (r.empty()) return {Verdict::Full, false};  // misses the image
  const auto [lo, hi] = query(v, r);
  if (!r.clipped && b.far < lo) return {Verdict::Empty, true};
  if (b.near >= hi) return {Verdict::Full, !r.clipped};
  return {Verdict::Split, false};
}

Classification RangeEvidence::classifyVoxel(int view, const openvdb::Coord& ijk, EvidenceState* state) const {
  return classifyBox(view, openvdb::CoordBBox(ijk, ijk), state);
}

}  // namespace vdbscan
