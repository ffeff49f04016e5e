#include "vdbscan/carve/carving_engine.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"

namespace vdbscan {

namespace {

bool isPowerOfTwo(int v) { return v > 0 && (v & (v - 1)) == 0; }

int log2i(int v) {
  int l = 0;
  while ((1 << l) < v) ++l;
  return l;
}

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// One (evidence, view) pair of the flattened view list.
struct FlatView {
  Evidence* evidence;
  int view;
};

/// How much of a block the seed solid covers.
enum class Cover { None, Some, All };

using SeedTree = openvdb::BoolTree;
using SeedAccessor = openvdb::tree::ValueAccessor<const SeedTree>;

/// Edge in voxels of what holds a value at accessor depth `depth`: -1 the root's background
/// (unbounded), 0 a root tile (a level-2 node's extent), 1 a tile of a level-2 node (a level-1
/// node's extent), 2 a tile of a level-1 node (a leaf's extent), 3 a leaf voxel.
int tileEdgeAtDepth(int depth) {
  using Node2 = SeedTree::RootNodeType::ChildNodeType;
  using Node1 = Node2::ChildNodeType;
  static_assert(SeedTree::DEPTH == 4, "written for OpenVDB's standard four-level tree");
  switch (depth) {
    case -1:
      return 1 << 30;
    case 0:
      return int(Node2::DIM);
    case 1:
      return int(Node1::DIM);
    case 2:
      return int(SeedTree::LeafNodeType::DIM);
    default:
      return 1;
  }
}

/// How much of `box` (inside the aligned block of edge `block`, a power of two) the seed covers.
/// A tile or leaf voxel holding the box's first voxel that is at least as large as the block
/// covers it uniformly; otherwise the block is split into its octants (inside one leaf, the
/// voxels are read directly). Stops as soon as both covered and uncovered voxels are seen.
Cover seedCover(SeedAccessor& acc, const openvdb::CoordBBox& box, int block) {
  if (tileEdgeAtDepth(acc.getValueDepth(box.min())) >= block) {
    return acc.isValueOn(box.min()) ? Cover::All : Cover::None;
  }
  if (block <= int(SeedTree::LeafNodeType::DIM)) {
    const auto* leaf = acc.probeConstLeaf(box.min());
    if (!leaf) return acc.isValueOn(box.min()) ? Cover::All : Cover::None;
    bool on = false, off = false;
    for (auto it = box.begin(); it; ++it) {
      (leaf->isValueOn(*it) ? on : off) = true;
      if (on && off) return Cover::Some;
    }
    return on ? Cover::All : Cover::None;
  }
  const int half = block / 2;
  const openvdb::Coord origin(box.min().x() & ~(block - 1), box.min().y() & ~(block - 1),
                              box.min().z() & ~(block - 1));
  bool on = false, off = false;
  for (int c = 0; c < 8; ++c) {
    const openvdb::Coord lo = origin.offsetBy((c & 1) * half, ((c >> 1) & 1) * half, ((c >> 2) & 1) * half);
    openvdb::CoordBBox child(lo, lo.offsetBy(half - 1));
    child.intersect(box);
    if (child.empty()) continue;
    const Cover k = seedCover(acc, child, half);
    if (k != Cover::None) on = true;
    if (k != Cover::All) off = true;
    if (on && off) return Cover::Some;
  }
  return on ? Cover::All : Cover::None;
}

/// What every task reads.
struct Shared {
  std::vector<FlatView> views;
  CarveOptions options;
  openvdb::CoordBBox volume;
  const SeedTree* seed = nullptr;   ///< only its active voxels may be kept
  const SeedTree* focus = nullptr;  ///< only its active voxels may be carved
  int levels = 0;                   ///< number of block sizes, start_block .. 1
  int levelOf(int block) const { return log2i(options.start_block) - log2i(block); }
};

/// A block still to be decided, with the views that have not settled it yet.
struct PendingBlock {
  openvdb::CoordBBox box;
  int block = 0;  ///< aligned edge in voxels (box may be clipped by the volume)
  int seen = 0;   ///< views that saw the parent block whole and said Full
  std::vector<std::uint16_t> views;
};

/// The traversal state of one task: its own tree, accessor, counters, evidence scratch and
/// the last view that carved (asked first: neighbouring blocks tend to be carved by the same
/// view).
class Worker {
 public:
  explicit Worker(const Shared& shared) : shared_(shared), tree_(new openvdb::BoolTree(false)), acc_(*tree_) {
    if (shared.seed) seed_acc_.reset(new SeedAccessor(*shared.seed));
    if (shared.focus) focus_acc_.reset(new SeedAccessor(*shared.focus));
    levels_.resize(shared.levels);
    for (int l = 0; l < shared.levels; ++l) levels_[l].block = shared.options.start_block >> l;
    // One scratch per evidence (views of one evidence share it).
    for (const auto& fv : shared.views) {
      auto it = std::find(evidences_.begin(), evidences_.end(), fv.evidence);
      if (it == evidences_.end()) {
        evidences_.push_back(fv.evidence);
        states_.push_back(fv.evidence->makeState());
      }
    }
    for (const auto& fv : shared.views) {
      const auto idx = std::find(evidences_.begin(), evidences_.end(), fv.evidence) - evidences_.begin();
      view_state_.push_back(states_[idx].get());
    }
    const int depth = shared.levels + 1;
    buffers_.assign(depth, std::vector<std::uint16_t>(shared.views.size()));
    results_.assign(depth, std::vector<Classification>(shared.views.size()));
  }

  openvdb::BoolTree::Ptr tree() const { return tree_; }

  /// Classifies `box` against `views`; on Split writes the views to pass down in `out`.
  /// `seen` is updated with the views that saw the box whole and said Full.
  Verdict classify(const openvdb::CoordBBox& box, int depth, const std::uint16_t* views, int n, int& seen,
                   std::uint16_t* out, int& nout) {
    auto& res = results_[depth];
    const bool voxel = box.volume() == 1;
    auto test = [&](int i) {
      const FlatView& fv = shared_.views[views[i]];
      if (voxel) {
        ++voxel_view_tests_;
        return fv.evidence->classifyVoxel(fv.view, box.min(), view_state_[views[i]]);
      }
      ++box_view_tests_;
      return fv.evidence->classifyBox(fv.view, box, view_state_[views[i]]);
    };
    int first = -1;
    if (shared_.options.order_views && last_carver_ >= 0) {
      for (int i = 0; i < n; ++i) {
        if (views[i] == last_carver_) {
          first = i;
          break;
        }
      }
      if (first >= 0) {
        res[first] = test(first);
        if (res[first].verdict == Verdict::Empty) return Verdict::Empty;
      }
    }
    for (int i = 0; i < n; ++i) {
      if (i == first) continue;
      res[i] = test(i);
      if (res[i].verdict == Verdict::Empty) {
        last_carver_ = views[i];
        return Verdict::Empty;
      }
    }
    const int min_views = shared_.options.min_views;
    int nsplit = 0;
    nout = 0;
    for (int i = 0; i < n; ++i) {
      const Classification& c = res[i];
      if (c.verdict == Verdict::Full && c.seen) {
        ++seen;
      } else if (c.verdict == Verdict::Split) {
        ++nsplit;
        out[nout++] = views[i];
      } else if (min_views > 0) {
        // Full but not seen whole: a smaller block may be seen whole, which counts.
        out[nout++] = views[i];
      }
    }
    if (voxel) {
      // A single voxel: views that could not decide keep it, but only views that saw it count.
      if (seen < min_views) return Verdict::Empty;
      return nsplit == 0 ? Verdict::Full : Verdict::Split;
    }
    if (seen + nout < min_views) return Verdict::Empty;  // can never be seen often enough
    if (nsplit == 0 && seen >= min_views) return Verdict::Full;
    return Verdict::Split;
  }

  /// Decides `box` (aligned edge `block`) and everything below it.
  void visit(const openvdb::CoordBBox& box, int block, const std::uint16_t* views, int n, int seen) {
    const Cover focus = focusCover(box, block);
    if (focus == Cover::None) return;
    if (outsideSeed(box, block)) return;
    const int depth = shared_.levelOf(block);
    auto& level = levels_[depth];
    ++level.visited;
    std::uint16_t* out = buffers_[depth].data();
    int nout = 0;
    const Verdict v = classify(box, depth, views, n, seen, out, nout);
    if (v == Verdict::Empty && focus == Cover::Some) {
      // Only the focus may be carved: decide the parts, asking every view again.
      ++level.split;
      if (block <= shared_.options.voxel_block) {
        decideVoxels(box, views, n, seen);
      } else {
        forEachChild(box, block, [&](const openvdb::CoordBBox& child, int child_block) {
          visit(child, child_block, views, n, seen);
        });
      }
      return;
    }
    if (v == Verdict::Empty) {
      ++level.empty;
      return;
    }
    if (v == Verdict::Full) {
      ++level.full;
      fill(box);
      return;
    }
    ++level.split;
    if (block == 1) {
      // A single voxel nobody decided (e.g. it straddles a camera plane): keep it.
      fill(box);
      return;
    }
    if (block <= shared_.options.voxel_block) {
      decideVoxels(box, out, nout, seen);
      return;
    }
    forEachChild(box, block, [&](const openvdb::CoordBBox& child, int child_block) {
      visit(child, child_block, out, nout, seen);
    });
  }

  /// The per-voxel rule over every voxel of `box` (used when voxel_block > 1).
  void decideVoxels(const openvdb::CoordBBox& box, const std::uint16_t* views, int n, int seen) {
    for (auto it = box.begin(); it; ++it) {
      visit(openvdb::CoordBBox(*it, *it), 1, views, n, seen);
    }
  }

  template <typename F>
  void forEachChild(const openvdb::CoordBBox& box, int block, F&& f) const {
    const int half = block / 2;
    // The aligned parent origin: box.min() rounded down to the block grid.
    const openvdb::Coord origin(box.min().x() & ~(block - 1), box.min().y() & ~(block - 1),
                                box.min().z() & ~(block - 1));
    for (int dx = 0; dx < 2; ++dx) {
      for (int dy = 0; dy < 2; ++dy) {
        for (int dz = 0; dz < 2; ++dz) {
          const openvdb::Coord lo = origin.offsetBy(dx * half, dy * half, dz * half);
          openvdb::CoordBBox child(lo, lo.offsetBy(half - 1));
          child.intersect(box);
          if (!child.empty()) f(child, half);
        }
      }
    }
  }

  void fill(const openvdb::CoordBBox& box) {
    if (box.volume() <= 64) {
      for (auto it = box.begin(); it; ++it) acc_.setValueOn(*it, true);
    } else {
      tree_->sparseFill(box, true, true);
      acc_.clear();
    }
  }

  /// Classifies one pending block without descending; returns its Split children.
  void expand(const PendingBlock& p, std::vector<PendingBlock>& next) {
    const Cover focus = focusCover(p.box, p.block);
    if (focus == Cover::None) return;
    if (outsideSeed(p.box, p.block)) return;
    const int depth = shared_.levelOf(p.block);
    auto& level = levels_[depth];
    ++level.visited;
    std::uint16_t* out = buffers_[depth].data();
    int nout = 0;
    int seen = p.seen;
    const Verdict v =
        classify(p.box, depth, p.views.data(), static_cast<int>(p.views.size()), seen, out, nout);
    if (v == Verdict::Empty && focus == Cover::Some) {
      ++level.split;
      forEachChild(p.box, p.block, [&](const openvdb::CoordBBox& child, int child_block) {
        next.push_back(PendingBlock{child, child_block, p.seen, p.views});
      });
      return;
    }
    if (v == Verdict::Empty) {
      ++level.empty;
      return;
    }
    if (v == Verdict::Full) {
      ++level.full;
      fill(p.box);
      return;
    }
    ++level.split;
    forEachChild(p.box, p.block, [&](const openvdb::CoordBBox& child, int child_block) {
      next.push_back(PendingBlock{child, child_block, seen, std::vector<std::uint16_t>(out, out + nout)});
    });
  }

  void run(const PendingBlock& p) {
    visit(p.box, p.block, p.views.data(), static_cast<int>(p.views.size()), p.seen);
  }

  /// True (and counted) when the seed holds no voxel of `box`: no view needs to be asked. A
  /// block the seed covers in part is carved as usual; the result is cut to the seed at the end.
  bool outsideSeed(const openvdb::CoordBBox& box, int block) {
    if (!seed_acc_ || seedCover(*seed_acc_, box, block) != Cover::None) return false;
    ++outside_seed_;
    return true;
  }

  /// How much of `box` the focus covers (All without a focus). None: nothing in it may be
  /// carved, so it is filled whole (and counted; the final cut to the seed removes what the
  /// seed does not hold). Some: an Empty verdict for the box may not be applied to all of it.
  Cover focusCover(const openvdb::CoordBBox& box, int block) {
    if (!focus_acc_) return Cover::All;
    const Cover c = seedCover(*focus_acc_, box, block);
    if (c == Cover::None) {
      ++outside_focus_;
      fill(box);
    }
    return c;
  }

  /// Adds `other`'s voxels and counters (the trees cover disjoint blocks).
  void join(Worker& other) {
    tree_->merge(*other.tree_, openvdb::MERGE_ACTIVE_STATES);
    acc_.clear();
    for (std::size_t l = 0; l < levels_.size(); ++l) {
      levels_[l].visited += other.levels_[l].visited;
      levels_[l].empty += other.levels_[l].empty;
      levels_[l].full += other.levels_[l].full;
      levels_[l].split += other.levels_[l].split;
    }
    box_view_tests_ += other.box_view_tests_;
    voxel_view_tests_ += other.voxel_view_tests_;
    outside_seed_ += other.outside_seed_;
    outside_focus_ += other.outside_focus_;
  }

  const std::vector<CarveSummary::Level>& levels() const { return levels_; }
  std::uint64_t boxViewTests() const { return box_view_tests_; }
  std::uint64_t voxelViewTests() const { return voxel_view_tests_; }
  std::uint64_t outsideSeed() const { return outside_seed_; }
  std::uint64_t outsideFocus() const { return outside_focus_; }

 private:
  const Shared& shared_;
  openvdb::BoolTree::Ptr tree_;
  openvdb::tree::ValueAccessor<openvdb::BoolTree> acc_;
  std::vector<Evidence*> evidences_;
  std::vector<std::unique_ptr<EvidenceState>> states_;
  std::vector<EvidenceState*> view_state_;
  std::vector<std::vector<std::uint16_t>> buffers_;   // per depth: views passed down
  std::vector<std::vector<Classification>> results_;  // per depth: scratch verdicts
  std::vector<CarveSummary::Level> levels_;
  std::uint64_t box_view_tests_ = 0, voxel_view_tests_ = 0, outside_seed_ = 0, outside_focus_ = 0;
  std::unique_ptr<SeedAccessor> seed_acc_, focus_acc_;
  int last_carver_ = -1;
};

/// TBB reduction body: each body owns a Worker (its own tree); join merges the trees.
struct CarveBody {
  const Shared& shared;
  const std::vector<PendingBlock>& tasks;
  std::atomic<std::size_t>& done;
  Progress* progress;
  std::unique_ptr<Worker> worker;

  CarveBody(const Shared& s, const std::vector<PendingBlock>& t, std::atomic<std::size_t>& d, Progress* p)
      : shared(s), tasks(t), done(d), progress(p), worker(new Worker(s)) {}
  CarveBody(CarveBody& other, tbb::split)
      : shared(other.shared),
        tasks(other.tasks),
        done(other.done),
        progress(other.progress),
        worker(new Worker(other.shared)) {}

  void operator()(const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      worker->run(tasks[i]);
      const std::size_t d = ++done;
      reportOrThrow(progress, static_cast<double>(d) / static_cast<double>(tasks.size()));
    }
  }
  void join(CarveBody& other) { worker->join(*other.worker); }
};

}  // namespace

CarveVolume CarveVolume::fromBoxResolution(const openvdb::Vec3d& world_min, const openvdb::Vec3d& world_max,
                                           const openvdb::Coord& resolution) {
  openvdb::Vec3d spacing;
  for (int a = 0; a < 3; ++a) {
    if (!(world_max[a] > world_min[a])) {
      throw InputError("carve: working box is empty on axis " + std::to_string(a) + " (min " +
                       std::to_string(world_min[a]) + ", max " + std::to_string(world_max[a]) + ")");
    }
    if (resolution[a] < 1) throw InputError("carve: resolution must be >= 1 on every axis");
    spacing[a] = (world_max[a] - world_min[a]) / resolution[a];
  }
  checkVoxelSpacing(spacing, "carve");
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  m.setToScale(spacing);
  m.setTranslation(world_min + 0.5 * spacing);
  CarveVolume v;
  v.transform = openvdb::math::Transform::createLinearTransform(m);
  v.index_box = openvdb::CoordBBox(openvdb::Coord(0), resolution - openvdb::Coord(1));
  return v;
}

CarveVolume CarveVolume::fromBoxVoxelSize(const openvdb::Vec3d& world_min, const openvdb::Vec3d& world_max,
                                          double voxel_size) {
  if (!(voxel_size > 0) || !std::isfinite(voxel_size)) {
    throw InputError("carve: voxel size must be > 0, got " + std::to_string(voxel_size));
  }
  checkVoxelSpacing(openvdb::Vec3d(voxel_size), "carve");
  openvdb::Coord n;
  openvdb::Vec3d lo;
  for (int a = 0; a < 3; ++a) {
    if (!(world_max[a] > world_min[a])) {
      throw InputError("carve: working box is empty on axis " + std::to_string(a));
    }
    const double cells = std::ceil((world_max[a] - world_min[a]) / voxel_size - 1e-9);
    if (cells > (1 << 20))
      throw InputError("carve: more than 2^20 voxels along an axis; voxel size too small");
    n[a] = std::max(1, static_cast<int>(cells));
    lo[a] = 0.5 * (world_min[a] + world_max[a]) - 0.5 * n[a] * voxel_size;
  }
  CarveVolume v;
  v.transform = openvdb::math::Transform::createLinearTransform(voxel_size);
  v.transform->postTranslate(lo + openvdb::Vec3d(0.5 * voxel_size));
  v.index_box = openvdb::CoordBBox(openvdb::Coord(0), n - openvdb::Coord(1));
  return v;
}

CarveVolume CarveVolume::fromSolid(const openvdb::BoolGrid& solid) {
  if (!solid.transform().isLinear())
    throw InputError("carve: the solid '" + solid.getName() + "' has a non-linear transform");
  const openvdb::CoordBBox box = solid.evalActiveVoxelBoundingBox();
  if (box.empty() || solid.activeVoxelCount() == 0)
    throw InputError("carve: the solid '" + solid.getName() + "' has no active voxel to carve from");
  CarveVolume v;
  v.transform = solid.transform().copy();
  v.index_box = box;
  v.seed = solid.treePtr();
  return v;
}

void CarveOptions::validate() const {
  if (min_views < 0) throw InputError("carve: min_views must be >= 0, got " + std::to_string(min_views));
  if (!isPowerOfTwo(start_block) || start_block < 2 || start_block > 4096) {
    throw InputError("carve: start_block must be a power of two in [2, 4096], got " +
                     std::to_string(start_block));
  }
  if (!isPowerOfTwo(voxel_block) || voxel_block > start_block) {
    throw InputError("carve: voxel_block must be a power of two in [1, start_block], got " +
                     std::to_string(voxel_block));
  }
}

std::string CarveSummary::briefReport() const {
  std::ostringstream s;
  s << "kept " << kept_voxels << " of " << volume_voxels << " voxels; " << views << " views; "
    << box_view_tests << " box tests, " << voxel_view_tests << " voxel tests (" << voxels_tested
    << " voxels); " << carve_s + merge_s + bind_s << " s";
  return s.str();
}

std::string CarveSummary::fullReport() const {
  std::ostringstream s;
  s << briefReport() << "\n";
  s << "block    visited      empty       full      split\n";
  for (const auto& l : levels) {
    char line[128];
    std::snprintf(line, sizeof line, "%5d %10llu %10llu %10llu %10llu\n", l.block,
                  static_cast<unsigned long long>(l.visited), static_cast<unsigned long long>(l.empty),
                  static_cast<unsigned long long>(l.full), static_cast<unsigned long long>(l.split));
    s << line;
  }
  s << "tasks " << tasks << "; bind " << bind_s << " s, carve " << carve_s << " s, merge " << merge_s << " s";
  return s.str();
}

nlohmann::json CarveSummary::toJson() const {
  nlohmann::json table = nlohmann::json::array();
  for (const auto& l : levels) {
    table.push_back({{"block", l.block},
                     {"visited", l.visited},
                     {"empty", l.empty},
                     {"full", l.full},
                     {"split", l.split}});
  }
  return {{"kept_voxels", kept_voxels},
          {"volume_voxels", volume_voxels},
          {"views", views},
          {"tasks", tasks},
          {"box_view_tests", box_view_tests},
          {"voxel_view_tests", voxel_view_tests},
          {"voxels_tested", voxels_tested},
          {"outside_seed", outside_seed},
          {"outside_focus", outside_focus},
          {"levels", table},
          {"bind_s", bind_s},
          {"carve_s", carve_s},
          {"merge_s", merge_s}};
}

openvdb::BoolGrid::Ptr carve(const std::vector<Evidence*>& evidences, const CarveVolume& volume,
                             const CarveOptions& options, CarveSummary* summary, Progress* progress) {
  options.validate();
  const Parallelism& parallelism = options.parallelism;
  if (!volume.transform || !volume.transform->isLinear())
    throw InputError("carve: the volume needs a linear transform");
  if (volume.index_box.empty()) throw InputError("carve: the working volume is empty");

  const auto t0 = std::chrono::steady_clock::now();
  Shared shared;
  shared.options = options;
  shared.volume = volume.index_box;
  shared.seed = volume.seed.get();
  shared.focus = volume.focus.get();
  shared.levels = log2i(options.start_block) + 1;
  EvidenceFrame frame;
  frame.index_to_world = volume.transform;
  frame.voxel_test = options.voxel_test;
  std::vector<double> priors;
  for (Evidence* e : evidences) {
    if (!e) throw InputError("carve: null evidence");
    e->bind(frame);
    for (int v = 0; v < e->viewCount(); ++v) {
      shared.views.push_back(FlatView{e, v});
      priors.push_back(e->carvePrior(v));
    }
  }
  if (shared.views.empty()) throw InputError("carve: no views to carve with (zero views in every evidence)");
  if (shared.views.size() > 65535) throw InputError("carve: more than 65535 views");
  // The most likely carver first: the order is a pure function of the priors, so serial and
  // parallel runs see the same order.
  std::vector<std::uint16_t> order(shared.views.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint16_t>(i);
  if (options.order_views) {
    std::stable_sort(order.begin(), order.end(),
                     [&](std::uint16_t a, std::uint16_t b) { return priors[a] > priors[b]; });
  }
  const double bind_s = secondsSince(t0);

  ProgressStage stage(progress, "carving");
  const auto t1 = std::chrono::steady_clock::now();
  std::vector<PendingBlock> pending;
  const int sb = options.start_block;
  auto floorDiv = [](int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
  const openvdb::Coord& lo = volume.index_box.min();
  const openvdb::Coord& hi = volume.index_box.max();
  for (int bx = floorDiv(lo.x(), sb); bx <= floorDiv(hi.x(), sb); ++bx) {
    for (int by = floorDiv(lo.y(), sb); by <= floorDiv(hi.y(), sb); ++by) {
      for (int bz = floorDiv(lo.z(), sb); bz <= floorDiv(hi.z(), sb); ++bz) {
        const openvdb::Coord o(bx * sb, by * sb, bz * sb);
        openvdb::CoordBBox box(o, o.offsetBy(sb - 1));
        box.intersect(volume.index_box);
        if (!box.empty()) pending.push_back(PendingBlock{box, sb, 0, order});
      }
    }
  }

  // Serial breadth-first descent until there are enough blocks for the threads to share;
  // what it decides goes into the first worker's tree.
  Worker top(shared);
  const std::size_t enough = 64;
  const int min_task_block = std::max(16, options.voxel_block * 2);
  while (!pending.empty() && pending.size() < enough && pending.front().block > min_task_block) {
    std::vector<PendingBlock> next;
    for (const auto& p : pending) top.expand(p, next);
    pending.swap(next);
    reportOrThrow(progress, 0.0);
  }

  std::atomic<std::size_t> done{0};
  CarveBody body(shared, pending, done, progress);
  runWithThreads(parallelism, [&] {
    if (parallelism.serial()) {
      body(tbb::blocked_range<std::size_t>(0, pending.size()));
    } else {
      tbb::parallel_reduce(tbb::blocked_range<std::size_t>(0, pending.size(), 1), body);
    }
  });
  const double carve_s = secondsSince(t1);

  const auto t2 = std::chrono::steady_clock::now();
  top.join(*body.worker);
  // Blocks the seed covers in part were filled whole: keep only the seed's voxels (the box
  // bounds them too: a seed may extend beyond the working box).
  if (volume.seed) {
    top.tree()->topologyIntersection(*volume.seed);
    top.tree()->clipUnallocatedNodes();
    top.tree()->prune();
  }
  auto grid = openvdb::BoolGrid::create(top.tree());
  grid->setTransform(volume.transform->copy());
  grid->setName("solid");
  grid->setGridClass(openvdb::GRID_UNKNOWN);
  const double merge_s = secondsSince(t2);

  if (summary) {
    *summary = CarveSummary{};
    summary->levels = top.levels();
    summary->box_view_tests = top.boxViewTests();
    summary->voxel_view_tests = top.voxelViewTests();
    summary->voxels_tested = summary->levels.back().visited;
    summary->outside_seed = top.outsideSeed();
    summary->outside_focus = top.outsideFocus();
    summary->kept_voxels = grid->activeVoxelCount();
    summary->volume_voxels = volume.index_box.volume();
    summary->views = static_cast<int>(shared.views.size());
    summary->tasks = static_cast<int>(pending.size());
    summary->bind_s = bind_s;
    summary->carve_s = carve_s;
    summary->merge_s = merge_s;
  }
  return grid;
}

}  // namespace vdbscan
