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

/// The views of a photo-consistency run: rays, item buffers and window sigmas, with the
/// checks of the inputs. Shared by generalized voxel colouring and space carving.
struct PhotoViews {
  std::vector<ViewRays> rays;
  openvdb::CoordBBox box;  ///< the seed's active bounding box: rays are marched inside it
  int radius = 0;          ///< the window of the within-view sigma (0: the voxel's own pixels)
};

Eigen::Vector3d rayDir(const ViewRays& r, const Camera& cam, int i, int j) {
  if (r.pinhole) return r.B * Eigen::Vector3d(i, j, 1.0);
  return r.Ainv_world_from_cam * cam.pixelToCameraDirection(Eigen::Vector2d(i, j));
}

/// The rays of `cam` in the index space of `xform`, over the pixels that can see `box` (its
/// projection grown by a pixel; the whole image when a corner is behind the camera or the lens
/// distorts), with an empty item buffer.
ViewRays viewRays(const Camera& cam, const openvdb::math::Transform& xform, const openvdb::CoordBBox& box) {
  const Eigen::Matrix4d A = indexToWorldMatrix(xform);
  const Eigen::Matrix3d Ainv = A.topLeftCorner<3, 3>().inverse();
  ViewRays r;
  r.origin = Ainv * (cam.center() - A.block<3, 1>(0, 3));
  const Eigen::Matrix3d world_from_cam = cam.camFromWorld().linear().transpose();
  r.pinhole = cam.distortion().isZero();
  r.B = Ainv * world_from_cam * cam.K().inverse();
  r.Ainv_world_from_cam = Ainv * world_from_cam;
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
  return r;
}

PhotoViews preparePhotoViews(const openvdb::BoolGrid& seed, const std::vector<cv::Mat>& images,
                             const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                             const PhotoConsistencyOptions& options) {
  options.validate();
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
  PhotoViews pv;
  pv.box = seed.evalActiveVoxelBoundingBox();
  const openvdb::CoordBBox& box = pv.box;
  if (box.empty() || seed.activeVoxelCount() == 0)
    throw InputError("photo-consistency: the seed solid is empty");

  // Rays per view, in index space.
  pv.rays.resize(nv);
  for (std::size_t v = 0; v < nv; ++v) pv.rays[v] = viewRays(cameras[v], seed.transform(), box);
  // The texture's own variation around every pixel (Adaptive, Chroma): the window sigmas.
  pv.radius = options.test == PhotoTest::StdDev ? 0 : options.adaptive_radius;
  const int radius = pv.radius;
  if (radius > 0) {
    parallelFor(0, static_cast<std::int64_t>(nv), options.parallelism, {}, [&](std::int64_t v) {
      ViewRays& r = pv.rays[v];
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
  return pv;
}

/// Marches again the pixels of the views `which` (all when empty) whose item-buffer voxel is
/// active in `carved` (every pixel when `carved` is null) against `solid`. Returns the rays
/// marched.
std::uint64_t updateItemBuffers(PhotoViews& pv, const CameraSet& cameras, const openvdb::BoolTree& solid,
                                const openvdb::BoolTree* carved, const std::vector<int>& which,
                                const Parallelism& par) {
  const std::size_t n = which.empty() ? pv.rays.size() : which.size();
  std::vector<std::uint64_t> marched(n, 0);
  parallelFor(0, static_cast<std::int64_t>(n), par, {}, [&](std::int64_t k) {
    const int vi = which.empty() ? int(k) : which[k];
    ViewRays& r = pv.rays[vi];
    const Camera& cam = cameras[vi];
    BoolAccessor acc(solid);
    std::unique_ptr<BoolAccessor> cacc;
    if (carved) cacc = std::make_unique<BoolAccessor>(*carved);
    std::uint64_t count = 0;
    for (int j = 0; j < r.h; ++j) {
      for (int i = 0; i < r.w; ++i) {
        std::uint64_t& item = r.item[std::size_t(j) * r.w + i];
        if (carved && (item == kNone || !cacc->isValueOn(unpackKey(item)))) continue;
        item = march(acc, r.origin, rayDir(r, cam, r.i0 + i, r.j0 + j), pv.box);
        ++count;
      }
    }
    marched[k] = count;
  });
  std::uint64_t total = 0;
  for (auto m : marched) total += m;
  return total;
}

/// vis(V), one view at a time: `addPixel` adds the object pixel (i, j) of the rectangle of
/// view v to the statistics of its item-buffer voxel; `closeView` folds the view's per-voxel
/// sums into the totals (views, within-view sigma). The order pixels are added in is the
/// caller's (pixel order in both methods, so sums do not depend on threads).
struct StatsBuilder {
  Stats& stats;
  const PhotoViews& pv;
  const std::vector<cv::Mat>& images;
  std::vector<std::uint32_t> touched;

  void addPixel(int v, int i, int j) {
    const ViewRays& r = pv.rays[v];
    const std::uint64_t key = r.item[std::size_t(j) * r.w + i];
    auto [it, fresh] = stats.index.try_emplace(key, static_cast<std::uint32_t>(stats.voxels.size()));
    if (fresh) stats.voxels.emplace_back();
    VoxelStats& e = stats.voxels[it->second];
    if (e.cur_view != v) {
      e.cur_view = v;
      touched.push_back(it->second);
    }
    const cv::Vec3b& bgr = images[v].ptr<cv::Vec3b>(r.j0 + j)[r.i0 + i];
    const double rgb[3] = {double(bgr[2]), double(bgr[1]), double(bgr[0])};
    ++e.cn;
    if (pv.radius > 0) e.cw += r.window_sigma.at<float>(j, i);
    for (int c = 0; c < 3; ++c) {
      e.cs[c] += rgb[c];
      e.csq[c] += rgb[c] * rgb[c];
    }
    const double total = rgb[0] + rgb[1] + rgb[2];
    if (total >= 15) {
      ++e.ccn;
      if (pv.radius > 0) e.ccw += r.window_chroma_sigma.at<float>(j, i);
      for (int c = 0; c < 3; ++c) {
        const double q = 255.0 * rgb[c] / total;
        e.ccs[c] += q;
        e.ccsq[c] += q * q;
      }
    }
  }

  void closeView() {
    for (std::uint32_t idx : touched) {
      VoxelStats& e = stats.voxels[idx];
      ++e.views;
      e.n += e.cn;
      if (pv.radius > 0) {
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
    touched.clear();
  }

  /// Every object pixel of view v that sees a voxel.
  void addView(int v, const cv::Mat& mask) {
    const ViewRays& r = pv.rays[v];
    for (int j = 0; j < r.h; ++j) {
      const std::uint8_t* mrow = mask.ptr<std::uint8_t>(r.j0 + j);
      for (int i = 0; i < r.w; ++i) {
        if (r.item[std::size_t(j) * r.w + i] == kNone || !mrow[r.i0 + i]) continue;
        addPixel(v, i, j);
      }
    }
    closeView();
  }
};

/// The surface voxels of the statistics seen by at least min_views views: what a pass may carve.
openvdb::BoolTree::Ptr focusOf(const Stats& stats, int min_views) {
  auto focus = std::make_shared<openvdb::BoolTree>(false);
  openvdb::tree::ValueAccessor<openvdb::BoolTree> facc(*focus);
  for (const auto& [key, idx] : stats.index) {
    if (stats.voxels[idx].views >= min_views) facc.setValueOn(unpackKey(key), true);
  }
  return focus;
}

/// One traversal of the engine inside `solid` (its seed) over `index_box`, asking the
/// photo-consistency evidence of `stats` about the voxels of `focus`. Returns the carved voxels;
/// `kept` (when given) receives the engine's result over `index_box`.
openvdb::BoolTree::Ptr carveInconsistent(const Stats& stats, const PhotoConsistencyOptions& options,
                                         const openvdb::BoolGrid& seed, const openvdb::BoolTree::Ptr& solid,
                                         const openvdb::BoolTree::Ptr& focus,
                                         const openvdb::CoordBBox& index_box, std::uint64_t* voxel_tests,
                                         openvdb::BoolTree::Ptr* kept_tree = nullptr) {
  CarveOptions co;
  co.voxel_test = VoxelTest::Centre;
  co.min_views = 0;
  co.parallelism = options.parallelism;
  PhotoConsistencyEvidence evidence(stats, options);
  CarveVolume volume;
  volume.transform = seed.transform().copy();
  volume.index_box = index_box;
  volume.seed = solid;
  volume.focus = focus;
  CarveSummary cs;
  openvdb::BoolGrid::Ptr kept = carve({&evidence}, volume, co, &cs, nullptr);
  *voxel_tests += cs.voxel_view_tests;
  // Only focus voxels can be carved: those the engine did not keep.
  auto carved = std::make_shared<openvdb::BoolTree>(*focus);
  carved->topologyDifference(kept->tree());
  carved->prune();
  if (kept_tree) *kept_tree = kept->treePtr();
  return carved;
}

/// The surface after carving: the carved voxels leave it, their remaining 6-neighbours join it.
void updateSurface(openvdb::BoolTree& surface, const openvdb::BoolTree& carved,
                   const openvdb::BoolTree& solid) {
  openvdb::BoolTree exposed(carved);
  openvdb::tools::dilateActiveValues(exposed, 1, openvdb::tools::NN_FACE, openvdb::tools::IGNORE_TILES);
  exposed.topologyIntersection(solid);
  surface.topologyDifference(carved);
  surface.topologyUnion(exposed);
  surface.prune();
}

/// After the last pass: drops the fragments (min_component), colours the kept surface voxels
/// from `stats` (those of the final solid), fills the summary's totals.
PhotoCarving finishPhoto(const openvdb::BoolGrid& seed, openvdb::BoolTree::Ptr solid,
                         openvdb::BoolTree& surface, const Stats& stats,
                         const PhotoConsistencyOptions& options, PhotoConsistencySummary& s,
                         Clock::time_point t_start) {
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
      surface.topologyDifference(*dropped);
      surface.prune();
    }
  }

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
  s.surface_voxels = surface.activeVoxelCount();
  s.colored_voxels = color->activeVoxelCount();
  s.visibility_s = s.stats_s = s.carve_s = 0;
  for (const auto& p : s.passes) {
    s.visibility_s += p.visibility_s;
    s.stats_s += p.stats_s;
    s.carve_s += p.carve_s;
  }
  s.seconds = since(t_start);
  return PhotoCarving{grid, color};
}

void notifyPass(const PhotoConsistencyOptions& options, const PhotoPass& rec,
                const openvdb::BoolTree::Ptr& solid, const openvdb::BoolGrid& seed) {
  if (!options.after_pass) return;
  auto g = openvdb::BoolGrid::create(solid);
  g->setTransform(seed.transform().copy());
  options.after_pass(rec, *g);
}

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
  s << method << ": " << passes.size() << (method == "space-carving" ? " sweeps (" : " passes (")
    << toString(termination) << "), carved " << carved_voxels << " of " << seed_voxels << " voxels";
  if (dropped_components > 0)
    s << " (of which " << dropped_voxels << " in " << dropped_components << " detached fragment(s))";
  s << ", " << surface_voxels << " surface voxels, " << seconds << " s";
  return s.str();
}

std::string PhotoConsistencySummary::fullReport() const {
  std::ostringstream s;
  const bool sweeps = method == "space-carving";
  s << briefReport() << "\n pass" << (sweeps ? " sweep planes" : "")
    << "    surface     tested     carved   marched  visib_s  stats_s  carve_s\n";
  for (const auto& p : passes) {
    char line[200];
    char sweep[32] = "";
    if (sweeps) std::snprintf(sweep, sizeof sweep, " %5s %6d", p.sweep.c_str(), p.planes);
    std::snprintf(line, sizeof line, "%5d%s %10llu %10llu %10llu %9llu %8.3f %8.3f %8.3f\n", p.pass, sweep,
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
    if (!p.sweep.empty()) {
      table.back()["sweep"] = p.sweep;
      table.back()["planes"] = p.planes;
    }
  }
  return {{"method", method},
          {"termination", toString(termination)},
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
  const auto t_start = Clock::now();
  PhotoViews pv = preparePhotoViews(seed, images, masks, cameras, options);
  const std::size_t nv = cameras.size();
  const Parallelism& par = options.parallelism;

  // The working solid (its own copy: the seed is never modified) and its surface.
  auto solid = std::make_shared<openvdb::BoolTree>(seed.tree());
  openvdb::BoolTree::Ptr surface = surfaceVoxels(*solid);

  PhotoConsistencySummary s;
  s.method = "gvc";
  s.seed_voxels = solid->activeVoxelCount();
  s.termination = Termination::IterationLimit;
  s.message = "stopped after max_passes = " + std::to_string(options.max_passes) + " passes";

  auto t0 = Clock::now();
  std::uint64_t marched = updateItemBuffers(pv, cameras, *solid, nullptr, {}, par);
  double visibility_s = since(t0);

  Stats stats;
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
    StatsBuilder builder{stats, pv, images, {}};
    for (std::size_t v = 0; v < nv; ++v) builder.addView(int(v), masks[v]);
    // The focus: surface voxels seen by enough views (the only ones a pass may carve).
    openvdb::BoolTree::Ptr focus = focusOf(stats, options.min_views);
    rec.tested = focus->activeVoxelCount();
    rec.stats_s = since(t0);

    if (rec.tested == 0) {
      rec.seconds = since(t_pass);
      s.passes.push_back(rec);
      notifyPass(options, rec, solid, seed);
      s.termination = Termination::Converged;
      s.message = "no surface voxel is seen by min_views views";
      break;
    }

    // The engine's traversal, inside the current solid, on the focus.
    t0 = Clock::now();
    openvdb::BoolTree::Ptr next_tree;
    openvdb::BoolTree::Ptr carved =
        carveInconsistent(stats, options, seed, solid, focus, pv.box, &s.voxels_tested, &next_tree);
    rec.carved = carved->activeVoxelCount();
    rec.carve_s = since(t0);

    solid = next_tree;
    if (rec.carved > 0) {
      updateSurface(*surface, *carved, *solid);
      // Visibility for the next pass.
      t0 = Clock::now();
      marched = updateItemBuffers(pv, cameras, *solid, options.incremental ? carved.get() : nullptr, {}, par);
      visibility_s = since(t0);
    }
    rec.seconds = since(t_pass);
    s.passes.push_back(rec);
    notifyPass(options, rec, solid, seed);
    if (rec.carved == 0) {
      s.termination = Termination::Converged;
      s.message = "a pass carved nothing";
      break;
    }
  }

  // Colours from the last statistics, which are those of the final solid when the loop
  // converged (a voxel carved in the last pass is skipped by finishPhoto).
  PhotoCarving out = finishPhoto(seed, solid, *surface, stats, options, s, t_start);
  if (summary) *summary = std::move(s);
  return out;
}

namespace {

/// One of the six sweep directions: along index axis `axis`, towards increasing (sign +1) or
/// decreasing (-1) coordinates.
struct Sweep {
  int axis;
  int sign;
  const char* name;
};
constexpr Sweep kSweeps[6] = {{0, 1, "+x"},  {0, -1, "-x"}, {1, 1, "+y"},
                              {1, -1, "-y"}, {2, 1, "+z"},  {2, -1, "-z"}};

}  // namespace

PhotoCarving spaceCarving(const openvdb::BoolGrid& seed, const std::vector<cv::Mat>& images,
                          const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                          const PhotoConsistencyOptions& options, PhotoConsistencySummary* summary,
                          Progress* progress) {
  const auto t_start = Clock::now();
  PhotoViews pv = preparePhotoViews(seed, images, masks, cameras, options);
  const int nv = static_cast<int>(cameras.size());
  const Parallelism& par = options.parallelism;
  const openvdb::CoordBBox& box = pv.box;

  auto solid = std::make_shared<openvdb::BoolTree>(seed.tree());
  openvdb::BoolTree::Ptr surface = surfaceVoxels(*solid);

  PhotoConsistencySummary s;
  s.method = "space-carving";
  s.seed_voxels = solid->activeVoxelCount();
  s.termination = Termination::IterationLimit;
  s.message = "stopped after max_passes = " + std::to_string(options.max_passes) + " sweeps";

  auto t0 = Clock::now();
  std::uint64_t marched = updateItemBuffers(pv, cameras, *solid, nullptr, {}, par);
  double visibility_s = since(t0);

  Stats stats;
  int idle = 0;  // consecutive sweeps that carved nothing
  for (int pass = 1; pass <= options.max_passes; ++pass) {
    const Sweep sw = kSweeps[(pass - 1) % 6];
    const int a = sw.axis;
    const int lo = box.min()[a], hi = box.max()[a], planes = hi - lo + 1;
    const auto t_pass = Clock::now();
    PhotoPass rec;
    rec.pass = pass;
    rec.sweep = sw.name;
    rec.surface_voxels = surface->activeVoxelCount();
    rec.visibility_s = visibility_s;  // the first sweep: the item buffers built from scratch
    rec.pixels_marched = marched;
    visibility_s = 0;
    marched = 0;

    // Plane k of the sweep is index coordinate lo + k (sign +1) or hi - k (sign -1). A camera
    // is in front of plane k when its centre lies strictly before the plane's slab of voxels:
    // every ray from it into the slab moves along the sweep, so it sees the slab's voxels
    // through planes already decided and nothing beyond the plane can hide them from it
    // (Kutulakos & Seitz). Such a camera stays in front for the rest of the sweep.
    auto planeOf = [&](std::uint64_t item) {
      const int q = unpackKey(item)[a];
      return sw.sign > 0 ? q - lo : hi - q;
    };
    auto inFront = [&](int v, int k) {
      const double o = pv.rays[v].origin[a];
      return sw.sign > 0 ? o < lo + k - 0.5 : o > hi - k + 0.5;
    };
    // Per view in front: its object pixels bucketed by the plane of their item-buffer voxel
    // (planes still to come only).
    std::vector<std::vector<std::vector<std::uint32_t>>> bucket(nv);
    std::vector<int> active;
    std::vector<char> is_active(nv, 0);
    auto sweep_carved = std::make_shared<openvdb::BoolTree>(false);
    auto fillBuckets = [&](int v, int k) {
      const ViewRays& r = pv.rays[v];
      bucket[v].assign(planes, {});
      for (int j = 0; j < r.h; ++j) {
        const std::uint8_t* mrow = masks[v].ptr<std::uint8_t>(r.j0 + j);
        for (int i = 0; i < r.w; ++i) {
          const std::uint32_t pix = std::uint32_t(j) * r.w + i;
          if (r.item[pix] == kNone || !mrow[r.i0 + i]) continue;
          const int kq = planeOf(r.item[pix]);
          if (kq >= k) bucket[v][kq].push_back(pix);
        }
      }
    };

    for (int k = 0; k < planes; ++k) {
      reportOrThrow(progress, std::min(0.99, (pass - 1 + k / double(planes)) / double(pass + 10)));
      // Cameras that come in front of this plane: their item buffers are brought up to date
      // with what this sweep carved so far (deferred until now), then bucketed.
      std::vector<int> joining;
      for (int v = 0; v < nv; ++v) {
        if (!is_active[v] && inFront(v, k)) joining.push_back(v);
      }
      if (!joining.empty()) {
        t0 = Clock::now();
        if (!sweep_carved->empty())
          rec.pixels_marched += updateItemBuffers(pv, cameras, *solid, sweep_carved.get(), joining, par);
        for (int v : joining) {
          fillBuckets(v, k);
          is_active[v] = 1;
        }
        active.insert(active.end(), joining.begin(), joining.end());
        std::sort(active.begin(), active.end());
        rec.visibility_s += since(t0);
      }
      if (static_cast<int>(active.size()) < options.min_views) continue;
      // The plane is tested again while it carves: a carved voxel exposes its neighbours in
      // the plane to the cameras in front.
      for (;;) {
        t0 = Clock::now();
        stats.index.clear();
        stats.voxels.clear();
        StatsBuilder builder{stats, pv, images, {}};
        for (int v : active) {
          std::vector<std::uint32_t>& list = bucket[v][k];
          std::sort(list.begin(), list.end());
          list.erase(std::unique(list.begin(), list.end()), list.end());
          const ViewRays& r = pv.rays[v];
          list.erase(std::remove_if(list.begin(), list.end(),
                                    [&](std::uint32_t pix) {
                                      return r.item[pix] == kNone || planeOf(r.item[pix]) != k;
                                    }),
                     list.end());
          for (std::uint32_t pix : list) builder.addPixel(v, int(pix % r.w), int(pix / r.w));
          builder.closeView();
        }
        openvdb::BoolTree::Ptr focus = focusOf(stats, options.min_views);
        const std::uint64_t tested = focus->activeVoxelCount();
        rec.stats_s += since(t0);
        if (tested == 0) break;
        rec.tested += tested;
        ++rec.planes;
        t0 = Clock::now();
        // The engine's volume: the plane's slab, cut to the bounding box of its tested voxels
        // (all on the plane; the rest of the slab is kept whole, so need not be visited).
        openvdb::CoordBBox slab;
        focus->evalActiveVoxelBoundingBox(slab);
        openvdb::BoolTree::Ptr carved =
            carveInconsistent(stats, options, seed, solid, focus, slab, &s.voxels_tested);
        const std::uint64_t n = carved->activeVoxelCount();
        rec.carve_s += since(t0);
        if (n == 0) break;
        rec.carved += n;
        solid->topologyDifference(*carved);
        sweep_carved->topologyUnion(*carved);
        // Visibility of the cameras in front: the pixels that saw a carved voxel (all in this
        // plane's buckets) are marched again; their new voxel lies on this plane or beyond.
        t0 = Clock::now();
        if (options.incremental) {
          std::vector<std::uint64_t> count(active.size(), 0);
          parallelFor(0, static_cast<std::int64_t>(active.size()), par, {}, [&](std::int64_t ai) {
            const int v = active[ai];
            ViewRays& r = pv.rays[v];
            BoolAccessor acc(*solid);
            BoolAccessor ca(*carved);
            const std::vector<std::uint32_t> list = bucket[v][k];
            for (std::uint32_t pix : list) {
              if (!ca.isValueOn(unpackKey(r.item[pix]))) continue;
              r.item[pix] = march(acc, r.origin,
                                  rayDir(r, cameras[v], r.i0 + int(pix % r.w), r.j0 + int(pix / r.w)), box);
              ++count[ai];
              if (r.item[pix] != kNone) {
                const int kq = planeOf(r.item[pix]);
                if (kq >= k) bucket[v][kq].push_back(pix);
              }
            }
          });
          for (auto c : count) rec.pixels_marched += c;
        } else {
          // The reference: every pixel of the cameras in front marched again, buckets rebuilt.
          rec.pixels_marched += updateItemBuffers(pv, cameras, *solid, nullptr, active, par);
          for (int v : active) fillBuckets(v, k);
        }
        rec.visibility_s += since(t0);
      }
    }
    // The cameras never in front of a plane of this sweep (and the background pixels of the
    // others) see the solid as it is now.
    t0 = Clock::now();
    if (rec.carved > 0) {
      rec.pixels_marched +=
          updateItemBuffers(pv, cameras, *solid, options.incremental ? sweep_carved.get() : nullptr, {}, par);
      sweep_carved->prune();
      updateSurface(*surface, *sweep_carved, *solid);
    }
    rec.visibility_s += since(t0);
    solid->prune();
    rec.seconds = since(t_pass);
    s.passes.push_back(rec);
    notifyPass(options, rec, solid, seed);
    idle = rec.carved > 0 ? 0 : idle + 1;
    if (idle == 6) {
      s.termination = Termination::Converged;
      s.message = "six sweeps in a row carved nothing";
      break;
    }
  }

  // Colours: every view's pixels on the final solid (the item buffers are up to date).
  t0 = Clock::now();
  stats.index.clear();
  stats.voxels.clear();
  StatsBuilder builder{stats, pv, images, {}};
  for (int v = 0; v < nv; ++v) builder.addView(v, masks[v]);
  if (!s.passes.empty()) s.passes.back().stats_s += since(t0);
  PhotoCarving out = finishPhoto(seed, solid, *surface, stats, options, s, t_start);
  if (summary) *summary = std::move(s);
  return out;
}

}  // namespace vdbscan

namespace vdbscan {

openvdb::Vec3SGrid::Ptr surfaceColors(const openvdb::BoolGrid& solid, const std::vector<cv::Mat>& images,
                                      const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                                      const Parallelism& parallelism) {
  const auto t_start = Clock::now();
  PhotoConsistencyOptions options;
  options.min_component = 0;  // colour what is there, drop nothing
  options.parallelism = parallelism;
  PhotoViews pv = preparePhotoViews(solid, images, masks, cameras, options);
  auto tree = std::make_shared<openvdb::BoolTree>(solid.tree());
  openvdb::BoolTree::Ptr surface = surfaceVoxels(*tree);
  updateItemBuffers(pv, cameras, *tree, nullptr, {}, parallelism);
  Stats stats;
  StatsBuilder builder{stats, pv, images, {}};
  for (std::size_t v = 0; v < cameras.size(); ++v) builder.addView(int(v), masks[v]);
  PhotoConsistencySummary s;
  s.seed_voxels = tree->activeVoxelCount();
  return finishPhoto(solid, tree, *surface, stats, options, s, t_start).color;
}

ColorRendering renderSolidColors(const openvdb::BoolGrid& solid, const openvdb::Vec3SGrid& color,
                                 const Camera& camera, const Parallelism& parallelism) {
  if (!solid.transform().isLinear())
    throw InputError("renderSolidColors: the solid has a non-linear transform");
  ColorRendering out;
  out.bgr = cv::Mat(camera.height(), camera.width(), CV_8UC3, cv::Scalar(0, 0, 0));
  out.hit = cv::Mat(camera.height(), camera.width(), CV_8UC1, cv::Scalar(0));
  out.colored = cv::Mat(camera.height(), camera.width(), CV_8UC1, cv::Scalar(0));
  const openvdb::CoordBBox box = solid.evalActiveVoxelBoundingBox();
  if (box.empty()) return out;
  const ViewRays r = viewRays(camera, solid.transform(), box);
  // The colour grid's index space must be the solid's (a colour grid of another transform would
  // colour the wrong voxels).
  const Eigen::Matrix4d a = indexToWorldMatrix(solid.transform()), b = indexToWorldMatrix(color.transform());
  if (!a.isApprox(b, 1e-9))
    throw InputError("renderSolidColors: the colour grid has another transform than the solid");
  parallelFor(0, r.h, parallelism, {}, [&](std::int64_t j) {
    BoolAccessor acc(solid.tree());
    openvdb::Vec3SGrid::ConstAccessor cacc = color.getConstAccessor();
    for (int i = 0; i < r.w; ++i) {
      const std::uint64_t item = march(acc, r.origin, rayDir(r, camera, r.i0 + i, r.j0 + int(j)), box);
      if (item == kNone) continue;
      const int u = r.i0 + i, w = r.j0 + int(j);
      out.hit.at<std::uint8_t>(w, u) = 255;
      const openvdb::Coord c = unpackKey(item);
      openvdb::Vec3s rgb(0, 0, 0);
      int n = 0;
      if (cacc.isValueOn(c)) {
        rgb = cacc.getValue(c);
        n = 1;
      } else {
        for (int dz = -1; dz <= 1; ++dz)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const openvdb::Coord q = c.offsetBy(dx, dy, dz);
              if (!cacc.isValueOn(q)) continue;
              rgb += cacc.getValue(q);
              ++n;
            }
        if (n > 0) rgb /= float(n);
      }
      if (n == 0) continue;
      out.colored.at<std::uint8_t>(w, u) = 255;
      auto to8 = [](float x) { return cv::saturate_cast<std::uint8_t>(std::lround(255.0f * x)); };
      out.bgr.at<cv::Vec3b>(w, u) = cv::Vec3b(to8(rgb[2]), to8(rgb[1]), to8(rgb[0]));
    }
  });
  return out;
}

}  // namespace vdbscan
