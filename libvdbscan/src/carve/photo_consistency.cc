#include "vdbscan/carve/photo_consistency.h"

#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/Morphology.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <unordered_map>

#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/carve/evidence.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/grid_transform.h"

namespace vdbscan {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

constexpr std::uint64_t kNone = std::numeric_limits<std::uint64_t>::max();
constexpr int kKeyBias = 1 << 20;

std::uint64_t packKey(const openvdb::Coord& c) {
  return (std::uint64_t(c.x() + kKeyBias) << 42) | (std::uint64_t(c.y() + kKeyBias) << 21) |
         std::uint64_t(c.z() + kKeyBias);
}
openvdb::Coord unpackKey(std::uint64_t k) {
  const std::uint64_t m = (1u << 21) - 1;
  return openvdb::Coord(int((k >> 42) & m) - kKeyBias, int((k >> 21) & m) - kKeyBias, int(k & m) - kKeyBias);
}

using BoolAccessor = openvdb::tree::ValueAccessor<const openvdb::BoolTree>;

/// Edge (voxels) of the uniform region around a voxel whose value sits at accessor depth
/// `depth` (-1 the root background: a level-2 node's extent is uniform).
int uniformEdge(int depth) {
  using Tree = openvdb::BoolTree;
  using Node2 = Tree::RootNodeType::ChildNodeType;
  using Node1 = Node2::ChildNodeType;
  switch (depth) {
    case -1:
    case 0:
      return int(Node2::DIM);
    case 1:
      return int(Node1::DIM);
    case 2:
      return int(Tree::LeafNodeType::DIM);
    default:
      return 1;
  }
}

/// One view's rays in index space and its item buffer over a pixel rectangle.
struct ViewRays {
  Eigen::Vector3d origin;  ///< camera centre, index space
  Eigen::Matrix3d B;       ///< pixel (i, j, 1) -> ray direction, index space (pinhole)
  bool pinhole = true;
  Eigen::Matrix3d Ainv_world_from_cam;  ///< for the distorted path
  int i0 = 0, j0 = 0, w = 0, h = 0;     ///< the rectangle that can see the seed
  std::vector<std::uint64_t> item;      ///< w x h, packed voxel or kNone
  /// w x h: the RGB and chromaticity standard deviation of the object pixels in the
  /// (2 radius + 1)^2 window around each pixel (the texture's own variation there).
  cv::Mat window_sigma, window_chroma_sigma;
};

/// The standard deviation (sqrt of the mean channel variance) of the `weight`ed pixels of
/// `values` (CV_32FC3) in the (2 radius + 1)^2 window around each pixel, CV_32FC1.
cv::Mat windowSigma(const cv::Mat& values, const cv::Mat& weight, int radius) {
  const cv::Size k(2 * radius + 1, 2 * radius + 1);
  cv::Mat w3, wv, wvv, n, sum, sq;
  cv::merge(std::vector<cv::Mat>{weight, weight, weight}, w3);
  wv = values.mul(w3);
  wvv = wv.mul(values);
  cv::boxFilter(weight, n, CV_32F, k, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::boxFilter(wv, sum, CV_32F, k, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::boxFilter(wvv, sq, CV_32F, k, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::Mat out(values.size(), CV_32FC1, cv::Scalar(0));
  for (int j = 0; j < values.rows; ++j) {
    const float* np = n.ptr<float>(j);
    const cv::Vec3f* sp = sum.ptr<cv::Vec3f>(j);
    const cv::Vec3f* qp = sq.ptr<cv::Vec3f>(j);
    float* op = out.ptr<float>(j);
    for (int i = 0; i < values.cols; ++i) {
      if (np[i] < 0.5f) continue;
      double var = 0;
      for (int c = 0; c < 3; ++c) {
        const double m = sp[i][c] / np[i];
        var += std::max(0.0, qp[i][c] / np[i] - m * m);
      }
      op[i] = static_cast<float>(std::sqrt(var / 3.0));
    }
  }
  return out;
}

/// The first active voxel of `solid` met by the ray o + t d (t > 0) inside the index box
/// [lo - 1/2, hi + 1/2]: a 3-D DDA (Amanatides & Woo) over voxel cubes, which skips the uniform
/// inactive regions of the tree (empty leaves and nodes) in one step. A function of the ray and
/// the tree only, so the incremental update and the rebuild agree exactly.
std::uint64_t march(BoolAccessor& acc, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                    const openvdb::CoordBBox& box) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double lo = box.min()[a] - 0.5, hi = box.max()[a] + 0.5;
    if (d[a] == 0) {
      if (o[a] < lo || o[a] > hi) return kNone;
      continue;
    }
    double ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return kNone;
  }
  int step[3];
  double tdelta[3], tmax[3];
  openvdb::Coord c;
  auto start = [&](double t, const openvdb::Coord* forced, int forced_axis) {
    for (int a = 0; a < 3; ++a) {
      if (forced && a == forced_axis) {
        c[a] = (*forced)[a];
      } else {
        const double p = o[a] + t * d[a];
        c[a] = std::clamp(static_cast<int>(std::floor(p + 0.5)), box.min()[a], box.max()[a]);
        if (forced) c[a] = std::clamp(c[a], forced[1][a], forced[2][a]);
      }
      step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
      tdelta[a] = step[a] ? 1.0 / std::abs(d[a]) : std::numeric_limits<double>::infinity();
      tmax[a] = step[a] ? (c[a] + 0.5 * step[a] - o[a]) / d[a] : std::numeric_limits<double>::infinity();
    }
  };
  start(t0, nullptr, -1);
  double t = t0;
  while (t <= t1 && box.isInside(c)) {
    const int depth = acc.getValueDepth(c);
    if (acc.isValueOn(c)) return packKey(c);
    const int edge = uniformEdge(depth);
    if (edge > 1) {
      // Leave the aligned empty node in one step: through the face the ray exits by.
      const openvdb::Coord nlo(c.x() & ~(edge - 1), c.y() & ~(edge - 1), c.z() & ~(edge - 1));
      const openvdb::Coord nhi = nlo.offsetBy(edge - 1);
      double texit = std::numeric_limits<double>::infinity();
      int axis = -1;
      for (int a = 0; a < 3; ++a) {
        if (!step[a]) continue;
        const double bound = step[a] > 0 ? nhi[a] + 0.5 : nlo[a] - 0.5;
        const double ta = (bound - o[a]) / d[a];
        if (ta < texit) {
          texit = ta;
          axis = a;
        }
      }
      if (axis < 0) return kNone;
      openvdb::Coord next[3];
      next[0][axis] = step[axis] > 0 ? nhi[axis] + 1 : nlo[axis] - 1;
      next[1] = nlo;
      next[2] = nhi;
      next[1][axis] = next[2][axis] = next[0][axis];
      t = std::max(t, texit);
      start(t, next, axis);
      continue;
    }
    int a = 0;
    if (tmax[1] < tmax[a]) a = 1;
    if (tmax[2] < tmax[a]) a = 2;
    t = tmax[a];
    c[a] += step[a];
    tmax[a] += tdelta[a];
  }
  return kNone;
}

/// Colour statistics of one surface voxel over its pixels (vis(V)).
struct VoxelStats {
  std::uint32_t n = 0;
  int views = 0;
  double sum[3] = {0, 0, 0}, sq[3] = {0, 0, 0};
  double view_sigma = 0;       ///< sum over views of the within-view standard deviation
  std::uint32_t chroma_n = 0;  ///< pixels bright enough for chromaticity
  double chroma_sum[3] = {0, 0, 0}, chroma_sq[3] = {0, 0, 0};  ///< of 255 (r, g, b) / (r + g + b)
  double view_chroma_sigma = 0;  ///< sum over views of the within-view chromaticity sigma
  std::uint32_t ccn = 0;         ///< the view being accumulated: chromaticity
  double cw = 0, ccw = 0;        ///< the view being accumulated: sums of window sigmas
  double ccs[3] = {0, 0, 0}, ccsq[3] = {0, 0, 0};
  // The view being accumulated.
  int cur_view = -1;
  std::uint32_t cn = 0;
  double cs[3] = {0, 0, 0}, csq[3] = {0, 0, 0};
};

double sigmaOf(std::uint32_t n, const double* s, const double* q) {
  if (n == 0) return 0;
  double var = 0;
  for (int c = 0; c < 3; ++c) {
    const double m = s[c] / n;
    var += std::max(0.0, q[c] / n - m * m);
  }
  return std::sqrt(var / 3.0);
}

struct Stats {
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  std::vector<VoxelStats> voxels;
  const VoxelStats* find(std::uint64_t key) const {
    const auto it = index.find(key);
    return it == index.end() ? nullptr : &voxels[it->second];
  }
};

/// The engine's view of the statistics: one "view" (the test is over all cameras at once).
class PhotoConsistencyEvidence : public Evidence {
 public:
  PhotoConsistencyEvidence(const Stats& stats, const PhotoConsistencyOptions& options)
      : stats_(stats), options_(options) {}
  std::string name() const override { return "photo-consistency"; }
  int viewCount() const override { return 1; }
  void bind(const EvidenceFrame&) override {}
  Classification classifyBox(int, const openvdb::CoordBBox&, EvidenceState*) const override {
    return {Verdict::Split, true};  // the focus only lets through boxes holding candidates
  }
  Classification classifyVoxel(int, const openvdb::Coord& ijk, EvidenceState*) const override {
    const VoxelStats* s = stats_.find(packKey(ijk));
    if (!s || s->views < options_.min_views) return {Verdict::Full, true};
    if (options_.test == PhotoTest::Chroma) {
      const double sigma = sigmaOf(s->chroma_n, s->chroma_sum, s->chroma_sq);
      const double bound = options_.threshold + options_.adaptive_gain * s->view_chroma_sigma / s->views;
      return {s->chroma_n >= 2 && sigma > bound ? Verdict::Empty : Verdict::Full, true};
    }
    const double sigma = sigmaOf(s->n, s->sum, s->sq);
    double bound = options_.threshold;
    if (options_.test == PhotoTest::Adaptive) bound += options_.adaptive_gain * s->view_sigma / s->views;
    return {sigma > bound ? Verdict::Empty : Verdict::Full, true};
  }

 private:
  const Stats& stats_;
  const PhotoConsistencyOptions& options_;
};

}  // namespace

void PhotoConsistencyOptions::validate() const {
  auto fail = [](const std::string& m) { throw InputError("photo-consistency: " + m); };
  if (!(threshold > 0 && threshold <= 255))
    fail("threshold must be in (0, 255] (RGB standard deviation), got " + std::to_string(threshold));
  if (!(adaptive_gain >= 0 && adaptive_gain <= 10))
    fail("adaptive gain must be in [0, 10], got " + std::to_string(adaptive_gain));
  if (adaptive_radius < 0 || adaptive_radius > 16)
    fail("adaptive radius must be in 0..16 pixels, got " + std::to_string(adaptive_radius));
  if (!(min_component >= 0 && min_component < 1))
    fail("min_component must be in [0, 1), got " + std::to_string(min_component));
  if (min_views < 2) fail("min_views must be >= 2, got " + std::to_string(min_views));
  if (max_passes < 1) fail("max_passes must be >= 1, got " + std::to_string(max_passes));
}

std::string PhotoConsistencySummary::briefReport() const {
  std::ostringstream s;
  s << "gvc: " << passes.size() << " passes (" << toString(termination) << "), carved " << carved_voxels
    << " of " << seed_voxels << " voxels";
  if (dropped_components > 0)
    s << " (of which " << dropped_voxels << " in " << dropped_components << " detached fragment(s))";
  s << ", " << surface_voxels << " surface voxels, " << seconds << " s";
  return s.str();
}

std::string PhotoConsistencySummary::fullReport() const {
  std::ostringstream s;
  s << briefReport() << "\n pass    surface     tested     carved   marched  visib_s  stats_s  carve_s\n";
  for (const auto& p : passes) {
    char line[160];
    std::snprintf(line, sizeof line, "%5d %10llu %10llu %10llu %9llu %8.3f %8.3f %8.3f\n", p.pass,
                  static_cast<unsigned long long>(p.surface_voxels),
                  static_cast<unsigned long long>(p.tested), static_cast<unsigned long long>(p.carved),
                  static_cast<unsigned long long>(p.pixels_marched), p.visibility_s, p.stats_s, p.carve_s);
    s << line;
  }
  return s.str();
}

nlohmann::json PhotoConsistencySummary::toJson() const {
  nlohmann::json table = nlohmann::json::array();
  for (const auto& p : passes) {
    table.push_back({{"pass", p.pass},
                     {"surface_voxels", p.surface_voxels},
                     {"tested", p.tested},
                     {"carved", p.carved},
                     {"pixels_marched", p.pixels_marched},
                     {"visibility_s", p.visibility_s},
                     {"stats_s", p.stats_s},
                     {"carve_s", p.carve_s},
                     {"seconds", p.seconds}});
  }
  return {{"termination", toString(termination)},
          {"message", message},
          {"seed_voxels", seed_voxels},
          {"kept_voxels", kept_voxels},
          {"carved_voxels", carved_voxels},
          {"surface_voxels", surface_voxels},
          {"colored_voxels", colored_voxels},
          {"voxels_tested", voxels_tested},
          {"dropped_components", dropped_components},
          {"dropped_voxels", dropped_voxels},
          {"passes", table},
          {"visibility_s", visibility_s},
          {"stats_s", stats_s},
          {"carve_s", carve_s},
          {"seconds", seconds},
          {"voxels_tested_per_s", carve_s > 0 ? double(voxels_tested) / carve_s : 0.0}};
}

openvdb::BoolTree::Ptr surfaceVoxels(const openvdb::BoolTree& solid) {
  auto all = std::make_shared<openvdb::BoolTree>(solid);
  all->voxelizeActiveTiles();
  openvdb::BoolTree inner(*all);
  openvdb::tools::erodeActiveValues(inner, 1, openvdb::tools::NN_FACE, openvdb::tools::IGNORE_TILES);
  all->topologyDifference(inner);
  all->prune();
  return all;
}

PhotoCarving generalizedVoxelColoring(const openvdb::BoolGrid& seed, const std::vector<cv::Mat>& images,
                                      const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                                      const PhotoConsistencyOptions& options,
                                      PhotoConsistencySummary* summary, Progress* progress) {
  options.validate();
  const auto t_start = Clock::now();
  const std::size_t nv = cameras.size();
  if (nv == 0) throw InputError("photo-consistency: no views");
  if (images.size() != nv || masks.size() != nv) {
    throw InputError("photo-consistency: " + std::to_string(nv) + " cameras but " +
                     std::to_string(images.size()) + " colour images and " + std::to_string(masks.size()) +
                     " masks");
  }
  for (std::size_t v = 0; v < nv; ++v) {
    const Camera& cam = cameras[v];
    if (images[v].empty() || images[v].type() != CV_8UC3) {
      throw InputError("photo-consistency: view " + cam.name() +
                       " has no colour image (8-bit, 3 channels); photo-consistency needs the photographs");
    }
    if (images[v].cols != cam.width() || images[v].rows != cam.height()) {
      throw InputError("photo-consistency: the colour image of view " + cam.name() + " is " +
                       std::to_string(images[v].cols) + "x" + std::to_string(images[v].rows) +
                       " but its camera is " + std::to_string(cam.width()) + "x" +
                       std::to_string(cam.height()));
    }
    if (masks[v].type() != CV_8UC1 || masks[v].size() != images[v].size()) {
      throw InputError("photo-consistency: the mask of view " + cam.name() +
                       " is not 8-bit single-channel of its image's size");
    }
  }
  if (!seed.transform().isLinear())
    throw InputError("photo-consistency: the seed has a non-linear transform");
  const openvdb::CoordBBox box = seed.evalActiveVoxelBoundingBox();
  if (box.empty() || seed.activeVoxelCount() == 0)
    throw InputError("photo-consistency: the seed solid is empty");
  const Parallelism& par = options.parallelism;

  // Rays per view, in index space.
  const Eigen::Matrix4d A = indexToWorldMatrix(seed.transform());
  const Eigen::Matrix3d Ainv = A.topLeftCorner<3, 3>().inverse();
  std::vector<ViewRays> rays(nv);
  for (std::size_t v = 0; v < nv; ++v) {
    const Camera& cam = cameras[v];
    ViewRays& r = rays[v];
    r.origin = Ainv * (cam.center() - A.block<3, 1>(0, 3));
    const Eigen::Matrix3d world_from_cam = cam.camFromWorld().linear().transpose();
    r.pinhole = cam.distortion().isZero();
    r.B = Ainv * world_from_cam * cam.K().inverse();
    r.Ainv_world_from_cam = Ainv * world_from_cam;
    // The pixels that can see the seed: its box's projection, grown by a pixel.
    double u0 = 1e300, u1 = -1e300, w0 = 1e300, w1 = -1e300;
    bool all_front = true;
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector4d idx((k & 1) ? box.max().x() + 0.5 : box.min().x() - 0.5,
                                (k & 2) ? box.max().y() + 0.5 : box.min().y() - 0.5,
                                (k & 4) ? box.max().z() + 0.5 : box.min().z() - 0.5, 1.0);
      Eigen::Vector2d px;
      if (!cam.project((A * idx).head<3>(), &px)) {
        all_front = false;
        break;
      }
      u0 = std::min(u0, px.x());
      u1 = std::max(u1, px.x());
      w0 = std::min(w0, px.y());
      w1 = std::max(w1, px.y());
    }
    if (!all_front || !r.pinhole) {
      u0 = w0 = 0;
      u1 = cam.width() - 1;
      w1 = cam.height() - 1;
    }
    r.i0 = std::clamp(static_cast<int>(std::floor(u0)) - 1, 0, cam.width() - 1);
    r.j0 = std::clamp(static_cast<int>(std::floor(w0)) - 1, 0, cam.height() - 1);
    const int i1 = std::clamp(static_cast<int>(std::ceil(u1)) + 1, 0, cam.width() - 1);
    const int j1 = std::clamp(static_cast<int>(std::ceil(w1)) + 1, 0, cam.height() - 1);
    r.w = i1 - r.i0 + 1;
    r.h = j1 - r.j0 + 1;
    r.item.assign(std::size_t(r.w) * r.h, kNone);
  }
  // The texture's own variation around every pixel (Adaptive, Chroma): the window sigmas.
  const int radius = options.test == PhotoTest::StdDev ? 0 : options.adaptive_radius;
  if (radius > 0) {
    parallelFor(0, static_cast<std::int64_t>(nv), par, {}, [&](std::int64_t v) {
      ViewRays& r = rays[v];
      const cv::Rect rect(r.i0, r.j0, r.w, r.h);
      cv::Mat rgb, weight, chroma(r.h, r.w, CV_32FC3), chroma_weight(r.h, r.w, CV_32FC1);
      images[v](rect).convertTo(rgb, CV_32FC3);
      cv::cvtColor(rgb, rgb, cv::COLOR_BGR2RGB);
      masks[v](rect).convertTo(weight, CV_32FC1);
      weight = cv::min(weight, 1.0f);
      for (int j = 0; j < r.h; ++j) {
        for (int i = 0; i < r.w; ++i) {
          const cv::Vec3f& c = rgb.at<cv::Vec3f>(j, i);
          const float total = c[0] + c[1] + c[2];
          const bool bright = weight.at<float>(j, i) > 0 && total >= 15;
          chroma_weight.at<float>(j, i) = bright ? 1.0f : 0.0f;
          chroma.at<cv::Vec3f>(j, i) = bright ? c * (255.0f / total) : cv::Vec3f(0, 0, 0);
        }
      }
      r.window_sigma = windowSigma(rgb, weight, radius);
      r.window_chroma_sigma = windowSigma(chroma, chroma_weight, radius);
    });
  }
  auto rayDir = [&](const ViewRays& r, const Camera& cam, int i, int j) -> Eigen::Vector3d {
    if (r.pinhole) return r.B * Eigen::Vector3d(i, j, 1.0);
    return r.Ainv_world_from_cam * cam.pixelToCameraDirection(Eigen::Vector2d(i, j));
  };

  // The working solid (its own copy: the seed is never modified) and its surface.
  auto solid = std::make_shared<openvdb::BoolTree>(seed.tree());
  openvdb::BoolTree::Ptr surface = surfaceVoxels(*solid);

  PhotoConsistencySummary s;
  s.seed_voxels = solid->activeVoxelCount();
  s.termination = Termination::IterationLimit;
  s.message = "stopped after max_passes = " + std::to_string(options.max_passes) + " passes";

  // Item buffers: `remarch(v, carved)` marches the pixels of view v whose voxel is in `carved`
  // (every pixel when carved is null). Returns the rays marched.
  auto updateItemBuffers = [&](const openvdb::BoolTree* carved) {
    std::vector<std::uint64_t> marched(nv, 0);
    parallelFor(0, static_cast<std::int64_t>(nv), par, {}, [&](std::int64_t vi) {
      ViewRays& r = rays[vi];
      const Camera& cam = cameras[vi];
      BoolAccessor acc(*solid);
      std::unique_ptr<BoolAccessor> cacc;
      if (carved) cacc = std::make_unique<BoolAccessor>(*carved);
      std::uint64_t count = 0;
      for (int j = 0; j < r.h; ++j) {
        for (int i = 0; i < r.w; ++i) {
          std::uint64_t& item = r.item[std::size_t(j) * r.w + i];
          if (carved && (item == kNone || !cacc->isValueOn(unpackKey(item)))) continue;
          item = march(acc, r.origin, rayDir(r, cam, r.i0 + i, r.j0 + j), box);
          ++count;
        }
      }
      marched[vi] = count;
    });
    std::uint64_t total = 0;
    for (auto m : marched) total += m;
    return total;
  };

  auto t0 = Clock::now();
  std::uint64_t marched = updateItemBuffers(nullptr);
  double visibility_s = since(t0);

  Stats stats;
  const CarveOptions carve_options = [&] {
    CarveOptions co;
    co.voxel_test = VoxelTest::Centre;
    co.min_views = 0;
    co.parallelism = par;
    return co;
  }();
  for (int pass = 1; pass <= options.max_passes; ++pass) {
    reportOrThrow(progress, std::min(0.99, pass / double(pass + 10)));
    const auto t_pass = Clock::now();
    PhotoPass rec;
    rec.pass = pass;
    rec.surface_voxels = surface->activeVoxelCount();
    rec.visibility_s = visibility_s;
    rec.pixels_marched = marched;

    // vis(V): the object pixels each surface voxel is the first hit of, view by view.
    t0 = Clock::now();
    stats.index.clear();
    stats.voxels.clear();
    std::vector<std::uint32_t> touched;
    for (std::size_t v = 0; v < nv; ++v) {
      const ViewRays& r = rays[v];
      touched.clear();
      for (int j = 0; j < r.h; ++j) {
        const std::uint8_t* mrow = masks[v].ptr<std::uint8_t>(r.j0 + j);
        const cv::Vec3b* irow = images[v].ptr<cv::Vec3b>(r.j0 + j);
        for (int i = 0; i < r.w; ++i) {
          const std::uint64_t key = r.item[std::size_t(j) * r.w + i];
          if (key == kNone || !mrow[r.i0 + i]) continue;
          auto [it, fresh] = stats.index.try_emplace(key, static_cast<std::uint32_t>(stats.voxels.size()));
          if (fresh) stats.voxels.emplace_back();
          VoxelStats& e = stats.voxels[it->second];
          if (e.cur_view != int(v)) {
            e.cur_view = int(v);
            touched.push_back(it->second);
          }
          const cv::Vec3b& bgr = irow[r.i0 + i];
          const double rgb[3] = {double(bgr[2]), double(bgr[1]), double(bgr[0])};
          ++e.cn;
          if (radius > 0) e.cw += r.window_sigma.at<float>(j, i);
          for (int c = 0; c < 3; ++c) {
            e.cs[c] += rgb[c];
            e.csq[c] += rgb[c] * rgb[c];
          }
          const double total = rgb[0] + rgb[1] + rgb[2];
          if (total >= 15) {
            ++e.ccn;
            if (radius > 0) e.ccw += r.window_chroma_sigma.at<float>(j, i);
            for (int c = 0; c < 3; ++c) {
              const double q = 255.0 * rgb[c] / total;
              e.ccs[c] += q;
              e.ccsq[c] += q * q;
            }
          }
        }
      }
      for (std::uint32_t idx : touched) {
        VoxelStats& e = stats.voxels[idx];
        ++e.views;
        e.n += e.cn;
        if (radius > 0) {
          e.view_sigma += e.cw / e.cn;
          e.view_chroma_sigma += e.ccn ? e.ccw / e.ccn : 0.0;
        } else {
          e.view_sigma += sigmaOf(e.cn, e.cs, e.csq);
          e.view_chroma_sigma += sigmaOf(e.ccn, e.ccs, e.ccsq);
        }
        e.cw = e.ccw = 0;
        e.chroma_n += e.ccn;
        for (int c = 0; c < 3; ++c) {
          e.sum[c] += e.cs[c];
          e.sq[c] += e.csq[c];
          e.chroma_sum[c] += e.ccs[c];
          e.chroma_sq[c] += e.ccsq[c];
          e.cs[c] = e.csq[c] = e.ccs[c] = e.ccsq[c] = 0;
        }
        e.cn = e.ccn = 0;
      }
    }
    // The focus: surface voxels seen by enough views (the only ones a pass may carve).
    auto focus = std::make_shared<openvdb::BoolTree>(false);
    {
      openvdb::tree::ValueAccessor<openvdb::BoolTree> facc(*focus);
      for (const auto& [key, idx] : stats.index) {
        if (stats.voxels[idx].views >= options.min_views) facc.setValueOn(unpackKey(key), true);
      }
    }
    rec.tested = focus->activeVoxelCount();
    rec.stats_s = since(t0);

    if (rec.tested == 0) {
      rec.seconds = since(t_pass);
      s.passes.push_back(rec);
      if (options.after_pass) {
        auto g = openvdb::BoolGrid::create(solid);
        g->setTransform(seed.transform().copy());
        options.after_pass(rec, *g);
      }
      s.termination = Termination::Converged;
      s.message = "no surface voxel is seen by min_views views";
      break;
    }

    // The engine's traversal, inside the current solid, on the focus.
    t0 = Clock::now();
    PhotoConsistencyEvidence evidence(stats, options);
    CarveVolume volume;
    volume.transform = seed.transform().copy();
    volume.index_box = box;
    volume.seed = solid;
    volume.focus = focus;
    CarveSummary cs;
    openvdb::BoolGrid::Ptr next = carve({&evidence}, volume, carve_options, &cs, nullptr);
    openvdb::BoolTree::Ptr next_tree = next->treePtr();
    auto carved = std::make_shared<openvdb::BoolTree>(*solid);
    carved->topologyDifference(*next_tree);
    carved->prune();
    rec.carved = carved->activeVoxelCount();
    rec.carve_s = since(t0);
    s.voxels_tested += cs.voxel_view_tests;

    solid = next_tree;
    // Surface: the carved voxels leave it, their remaining 6-neighbours join it.
    if (rec.carved > 0) {
      openvdb::BoolTree exposed(*carved);
      openvdb::tools::dilateActiveValues(exposed, 1, openvdb::tools::NN_FACE, openvdb::tools::IGNORE_TILES);
      exposed.topologyIntersection(*solid);
      surface->topologyDifference(*carved);
      surface->topologyUnion(exposed);
      surface->prune();
      // Visibility for the next pass.
      t0 = Clock::now();
      marched = updateItemBuffers(options.incremental ? carved.get() : nullptr);
      visibility_s = since(t0);
    }
    rec.seconds = since(t_pass);
    s.passes.push_back(rec);
    if (options.after_pass) {
      auto g = openvdb::BoolGrid::create(solid);
      g->setTransform(seed.transform().copy());
      options.after_pass(rec, *g);
    }
    if (rec.carved == 0) {
      s.termination = Termination::Converged;
      s.message = "a pass carved nothing";
      break;
    }
  }

  // Fragments: pieces of the solid far smaller than its largest, left floating where too few
  // views see them to carve them (the remains of the hull's cap over a hole).
  if (options.min_component > 0 && solid->activeVoxelCount() > 0) {
    std::vector<openvdb::BoolTree::Ptr> pieces;
    openvdb::tools::extractActiveVoxelSegmentMasks(*solid, pieces);  // largest first
    const double largest = pieces.empty() ? 0.0 : double(pieces.front()->activeVoxelCount());
    auto dropped = std::make_shared<openvdb::BoolTree>(false);
    for (std::size_t k = 1; k < pieces.size(); ++k) {
      if (double(pieces[k]->activeVoxelCount()) < options.min_component * largest) {
        dropped->topologyUnion(*pieces[k]);
        ++s.dropped_components;
      }
    }
    s.dropped_voxels = dropped->activeVoxelCount();
    if (s.dropped_voxels > 0) {
      solid->topologyDifference(*dropped);
      solid->prune();
      surface->topologyDifference(*dropped);
      surface->prune();
    }
  }

  // Colours of the kept surface voxels: the mean of their pixels (from the last statistics,
  // which are those of the final solid when the loop converged; recomputed otherwise).
  auto color = openvdb::Vec3SGrid::create(openvdb::Vec3s(0, 0, 0));
  {
    openvdb::tree::ValueAccessor<openvdb::Vec3STree> cacc(color->tree());
    BoolAccessor sacc(*solid);
    for (const auto& [key, idx] : stats.index) {
      const openvdb::Coord c = unpackKey(key);
      if (!sacc.isValueOn(c)) continue;
      const VoxelStats& e = stats.voxels[idx];
      if (e.n == 0) continue;
      cacc.setValue(c, openvdb::Vec3s(float(e.sum[0] / e.n / 255.0), float(e.sum[1] / e.n / 255.0),
                                      float(e.sum[2] / e.n / 255.0)));
    }
  }
  color->setTransform(seed.transform().copy());
  color->setName("color");
  color->setGridClass(openvdb::GRID_UNKNOWN);

  auto grid = openvdb::BoolGrid::create(solid);
  grid->setTransform(seed.transform().copy());
  grid->setName("solid");

  s.kept_voxels = solid->activeVoxelCount();
  s.carved_voxels = s.seed_voxels - s.kept_voxels;
  s.surface_voxels = surface->activeVoxelCount();
  s.colored_voxels = color->activeVoxelCount();
  for (const auto& p : s.passes) {
    s.visibility_s += p.visibility_s;
    s.stats_s += p.stats_s;
    s.carve_s += p.carve_s;
  }
  s.seconds = since(t_start);
  if (summary) *summary = std::move(s);
  return PhotoCarving{grid, color};
}

}  // namespace vdbscan
