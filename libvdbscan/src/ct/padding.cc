#include "vdbscan/ct/padding.h"

#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/parallel_reduce.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <sstream>

#include "vdbscan/core/error.h"

namespace vdbscan {

void PaddingOptions::validate() const {
  if (!(min_fraction > 0 && min_fraction <= 1))
    throw InputError("padding option min_fraction must be in (0, 1]");
  if (!(min_gap > 0 && min_gap <= 1)) throw InputError("padding option min_gap must be in (0, 1]");
  if (min_other_bins < 2) throw InputError("padding option min_other_bins must be >= 2");
}

std::string PaddingReport::briefReport() const {
  std::ostringstream s;
  s.precision(4);
  if (!found) return "no padding: " + message;
  s << "padding " << value << ": " << 100 * fraction << " % of the samples, " << 100 * outside_fov
    << " % of them outside the field of view; left out (sparse), next value " << next_value;
  return s.str();
}

nlohmann::json PaddingReport::toJson() const {
  return {{"found", found},       {"value", value},           {"samples", samples},
          {"fraction", fraction}, {"next_value", next_value}, {"outside_fov", outside_fov},
          {"message", message}};
}

namespace {

using Tree = openvdb::FloatTree;
using LeafRange = openvdb::tree::LeafManager<const Tree>::LeafRange;

struct PassCounts {
  std::uint64_t exact = 0, outside = 0;
  double next = std::numeric_limits<double>::infinity();  // lowest value above the padding
  void join(const PassCounts& o) {
    exact += o.exact;
    outside += o.outside;
    next = std::min(next, o.next);
  }
};

}  // namespace

PaddingReport detectPadding(const Histogram& h, const PaddingOptions& options,
                            const std::function<PaddingCounts(float pad)>& count) {
  options.validate();
  PaddingReport r;
  std::ostringstream m;
  m.precision(4);
  if (h.total == 0 || h.counts.empty()) {
    r.message = "no samples";
    return r;
  }
  const double v0 = h.min_value;
  const std::size_t b0 = h.bin(v0);
  const std::uint64_t c0 = h.counts[b0];
  r.fraction = double(c0) / double(h.total);
  if (r.fraction < options.min_fraction) {
    m << "the lowest values hold " << 100 * r.fraction << " % of the samples (padding needs "
      << 100 * options.min_fraction << " %)";
    r.message = m.str();
    return r;
  }
  std::size_t b1 = b0 + 1;
  while (b1 < h.counts.size() && h.counts[b1] == 0) ++b1;
  int others = 0;
  for (std::size_t b = b1; b < h.counts.size(); ++b) others += h.counts[b] > 0;
  if (b1 >= h.counts.size() || others < options.min_other_bins) {
    m << "the other samples take " << others << " histogram bins (a CT's take at least "
      << options.min_other_bins << "; a label or mask volume is not padded)";
    r.message = m.str();
    return r;
  }
  const double range = h.max_value - v0;
  const double gap = h.edge(b1) - h.edge(b0 + 1);
  if (gap < options.min_gap * range) {
    m << "the lowest value " << v0 << " is " << gap << " from the next (padding needs "
      << 100 * options.min_gap << " % of the range, " << options.min_gap * range << ")";
    r.message = m.str();
    return r;
  }

  // Is the bottom bin one value, and where do its samples lie?
  const PaddingCounts counts = count(float(v0));
  r.next_value = counts.next;
  if (counts.exact != c0) {
    m << "the lowest histogram bin holds " << c0 << " samples but only " << counts.exact << " equal " << v0
      << " (a tail of low values, not one padding value)";
    r.message = m.str();
    return r;
  }
  r.found = true;
  r.value = v0;
  r.samples = c0;
  r.outside_fov = c0 ? double(counts.outside) / double(c0) : 0.0;
  m << "one value " << v0 << " holds " << 100 * r.fraction << " % of the samples, " << gap
    << " below the next value " << r.next_value << "; " << 100 * r.outside_fov
    << " % of them lie outside the circle inscribed in the slices";
  r.message = m.str();
  return r;
}

PaddingReport detectPadding(const openvdb::FloatGrid& grid, const Histogram& h, const PaddingOptions& options,
                            Progress* progress) {
  return detectPadding(h, options, [&](float pad) {
    // One pass over the grid's active values.
    ProgressStage stage(progress, "padding");
    const Tree& tree = grid.tree();
    const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
    const openvdb::Vec3d vs = grid.voxelSize();
    const double cx = 0.5 * (box.min().x() + box.max().x()), cy = 0.5 * (box.min().y() + box.max().y());
    const double radius = 0.5 * std::min(box.dim().x() * vs[0], box.dim().y() * vs[1]);
    auto outside = [&](const openvdb::Coord& c) {
      return std::hypot((c.x() - cx) * vs[0], (c.y() - cy) * vs[1]) > radius;
    };
    openvdb::tree::LeafManager<const Tree> leaves(tree);
    PassCounts counts = runWithThreads(options.parallelism, [&] {
      return tbb::parallel_reduce(
          leaves.leafRange(), PassCounts(),
          [&](const LeafRange& lr, PassCounts acc) {
            for (auto leaf = lr.begin(); leaf; ++leaf) {
              for (auto v = leaf->cbeginValueOn(); v; ++v) {
                if (*v == pad) {
                  ++acc.exact;
                  acc.outside += outside(v.getCoord());
                } else if (*v > pad) {
                  acc.next = std::min(acc.next, double(*v));
                }
              }
            }
            return acc;
          },
          [](PassCounts a, const PassCounts& b) {
            a.join(b);
            return a;
          });
    });
    {
      // Active tiles above the leaf level, counted at their first voxel.
      auto it = tree.cbeginValueOn();
      it.setMaxDepth(Tree::ValueOnCIter::LEAF_DEPTH - 1);
      for (; it; ++it) {
        if (it.getDepth() >= int(Tree::ValueOnCIter::LEAF_DEPTH)) continue;
        if (*it == pad) {
          counts.exact += it.getVoxelCount();
          if (outside(it.getCoord())) counts.outside += it.getVoxelCount();
        } else if (*it > pad) {
          counts.next = std::min(counts.next, double(*it));
        }
      }
    }
    stage.update(1.0);
    return PaddingCounts{counts.exact, counts.outside, counts.next};
  });
}

Histogram histogramWithoutPadding(const Histogram& h, const PaddingReport& padding) {
  if (!padding.found) return h;
  Histogram out = h;
  for (std::size_t b = 0; b <= h.bin(padding.value); ++b) {
    out.total -= out.counts[b];
    out.counts[b] = 0;
  }
  out.min_value = padding.next_value;
  return out;
}

std::uint64_t sparsifyPadding(openvdb::FloatGrid& grid, double value, const Parallelism& parallelism) {
  Tree& tree = grid.tree();
  const float pad = float(value);
  openvdb::tools::changeBackground(tree, pad);
  std::atomic<std::uint64_t> off{0};
  openvdb::tree::LeafManager<Tree> leaves(tree);
  runWithThreads(parallelism, [&] {
    leaves.foreach ([&](Tree::LeafNodeType& leaf, std::size_t) {
      std::uint64_t n = 0;
      for (auto v = leaf.beginValueOn(); v; ++v) {
        if (*v <= pad) {
          v.setValue(pad);
          v.setValueOff();
          ++n;
        }
      }
      off += n;
    });
  });
  auto it = tree.beginValueOn();
  it.setMaxDepth(Tree::ValueOnIter::LEAF_DEPTH - 1);
  for (; it; ++it) {
    if (it.getDepth() < int(Tree::ValueOnIter::LEAF_DEPTH) && *it <= pad) {
      off += it.getVoxelCount();
      it.setValue(pad);
      it.setValueOff();
    }
  }
  openvdb::tools::pruneInactive(tree);
  return off.load();
}

}  // namespace vdbscan
