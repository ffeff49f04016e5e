#include "vdbscan/inspect/icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/inspect/closest_point.h"

namespace vdbscan {

// ---------------------------------------------------------------------------------------------
// Targets

struct IcpTarget::Impl {
  virtual ~Impl() = default;
  virtual void nearest(const Eigen::Vector3d& p, Eigen::Vector3d* q, Eigen::Vector3d* n, double* d2,
                       int* hint, double max_distance) const = 0;
  virtual bool hasNormals() const = 0;
  virtual void moments(Eigen::Vector3d* c, Eigen::Matrix3d* cov) const = 0;
  virtual Eigen::AlignedBox3d bounds() const = 0;
  virtual IcpTarget sampled(std::size_t n) const = 0;
};

namespace {

struct MeshTargetImpl final : IcpTarget::Impl {
  explicit MeshTargetImpl(const Mesh& mesh) : tree(mesh) {
    normals.resize(tree.triangles().size());
    for (std::size_t t = 0; t < normals.size(); ++t) normals[t] = tree.triangleNormal(static_cast<int>(t));
  }
  void nearest(const Eigen::Vector3d& p, Eigen::Vector3d* q, Eigen::Vector3d* n, double* d2, int* hint,
               double max_distance) const override {
    ClosestHit hit;
    if (hint && *hint >= 0) {
      const auto& t = tree.triangles()[*hint];
      const auto& v = tree.vertices();
      const Eigen::Vector3d h = closestPointOnTriangle(p, v[t[0]], v[t[1]], v[t[2]]);
      // The hint's own distance bounds the search (a hair more, for rounding); if nothing is
      // found within it, the hint itself is the answer.
      const double bound = (h - p).norm();
      if (bound <= max_distance) {
        hit = tree.closest(p, bound * (1 + 1e-12) + 1e-300);
        if (!hit.found()) {
          hit.point = h;
          hit.triangle = *hint;
          hit.distance = bound;
        }
      } else {
        hit = tree.closest(p, max_distance);
      }
    } else {
      hit = tree.closest(p, max_distance);
    }
    if (hint) *hint = hit.triangle;
    if (!hit.found()) {
      *q = *n = Eigen::Vector3d::Zero();
      *d2 = std::numeric_limits<double>::infinity();
      return;
    }
    *q = hit.point;
    *n = normals[hit.triangle];
    *d2 = hit.distance * hit.distance;
  }
  bool hasNormals() const override { return true; }
  void moments(Eigen::Vector3d* c, Eigen::Matrix3d* cov) const override {
    // Exact surface moments of the triangles: int x dA = A (a+b+c)/3 and
    // int x x^T dA = A/12 (a a^T + b b^T + c c^T + s s^T) with s = a+b+c.
    double area = 0;
    Eigen::Vector3d first = Eigen::Vector3d::Zero();
    Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
    const auto& v = tree.vertices();
    for (const auto& t : tree.triangles()) {
      const Eigen::Vector3d &a = v[t[0]], &b = v[t[1]], &cc = v[t[2]];
      const double A = 0.5 * (b - a).cross(cc - a).norm();
      const Eigen::Vector3d s = a + b + cc;
      area += A;
      first += A * s / 3.0;
      second += A / 12.0 * (a * a.transpose() + b * b.transpose() + cc * cc.transpose() + s * s.transpose());
    }
    if (!(area > 0)) throw InputError("ICP target: the mesh has zero area");
    *c = first / area;
    *cov = second / area - (*c) * c->transpose();
  }
  Eigen::AlignedBox3d bounds() const override {
    Eigen::AlignedBox3d box;
    for (const auto& t : tree.triangles())
      for (int k = 0; k < 3; ++k) box.extend(tree.vertices()[t[k]]);
    return box;
  }
  // n points drawn uniformly by area (samplePointsOnSurface, a fixed seed), each with its
  // triangle's normal.
  IcpTarget sampled(std::size_t n) const override {
    Mesh mesh;
    mesh.vertices = tree.vertices();
    mesh.triangles = tree.triangles();
    std::vector<Eigen::Vector3d> points, point_normals;
    samplePointsOnSurface(mesh, n, 1, &points, &point_normals);
    return IcpTarget::fromPoints(std::move(points), std::move(point_normals));
  }
  TriangleTree tree;
  std::vector<Eigen::Vector3d> normals;
};

struct CloudAdaptor {
  const std::vector<Eigen::Vector3d>* pts;
  std::size_t kdtree_get_point_count() const { return pts->size(); }
  double kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*pts)[i][static_cast<int>(dim)]; }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, CloudAdaptor>,
                                                   CloudAdaptor, 3, std::uint32_t>;

struct CloudTargetImpl final : IcpTarget::Impl {
  CloudTargetImpl(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& n)
      : CloudTargetImpl(p, n, mortonOrder(p)) {}
  CloudTargetImpl(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& n,
                  const std::vector<std::uint32_t>& order)
      : points(permuted(p, order)),
        normals(permuted(n, order)),
        adaptor{&points},
        index(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {
    index.buildIndex();
  }
  // `values` in the given order (the Morton order of the points; hints index the sorted arrays).
  static std::vector<Eigen::Vector3d> permuted(const std::vector<Eigen::Vector3d>& values,
                                               const std::vector<std::uint32_t>& order) {
    if (values.empty()) return {};
    std::vector<Eigen::Vector3d> out;
    out.reserve(values.size());
    for (std::uint32_t i : order) out.push_back(values[i]);
    return out;
  }
  void nearest(const Eigen::Vector3d& p, Eigen::Vector3d* q, Eigen::Vector3d* n, double* d2, int* hint,
               double max_distance) const override {
    constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
    std::uint32_t i = kNone;
    double dist2 = 0;
    nanoflann::KNNResultSet<double, std::uint32_t> result(1);
    result.init(&i, &dist2);
    // Seed the result with the reach, or the hint when it is nearer: the search then only
    // visits cells closer than that.
    dist2 = max_distance * max_distance;
    if (hint && *hint >= 0) {
      const double h2 = (points[*hint] - p).squaredNorm();
      if (h2 <= dist2) {
        i = static_cast<std::uint32_t>(*hint);
        dist2 = h2;
      }
    }
    index.findNeighbors(result, p.data(), nanoflann::SearchParams(0, 0, false));
    if (hint) *hint = i == kNone ? -1 : static_cast<int>(i);
    if (i == kNone) {
      *q = *n = Eigen::Vector3d::Zero();
      *d2 = std::numeric_limits<double>::infinity();
      return;
    }
    *q = points[i];
    *n = normals.empty() ? Eigen::Vector3d::Zero() : normals[i];
    *d2 = dist2;
  }
  bool hasNormals() const override { return !normals.empty(); }
  void moments(Eigen::Vector3d* c, Eigen::Matrix3d* cov) const override { pointMoments(points, c, cov); }
  Eigen::AlignedBox3d bounds() const override {
    Eigen::AlignedBox3d box;
    for (const auto& p : points) box.extend(p);
    return box;
  }
  // Every (size / n)-th point of the Morton order, which spreads them over the cloud.
  IcpTarget sampled(std::size_t n) const override {
    if (n == 0 || points.size() <= n) return IcpTarget::fromPoints(points, normals);
    std::vector<Eigen::Vector3d> p, q;
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = k * points.size() / n;
      p.push_back(points[i]);
      if (!normals.empty()) q.push_back(normals[i]);
    }
    return IcpTarget::fromPoints(std::move(p), std::move(q));
  }
  std::vector<Eigen::Vector3d> points, normals;
  CloudAdaptor adaptor;
  KdTree index;
};

}  // namespace

IcpTarget::IcpTarget(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
IcpTarget::~IcpTarget() = default;
IcpTarget::IcpTarget(IcpTarget&&) noexcept = default;
IcpTarget& IcpTarget::operator=(IcpTarget&&) noexcept = default;

IcpTarget IcpTarget::fromMesh(const Mesh& mesh) { return IcpTarget(std::make_unique<MeshTargetImpl>(mesh)); }

IcpTarget IcpTarget::fromPoints(std::vector<Eigen::Vector3d> points, std::vector<Eigen::Vector3d> normals) {
  if (points.empty()) throw InputError("ICP target: no points");
  if (!normals.empty() && normals.size() != points.size()) {
    throw InputError("ICP target: " + std::to_string(normals.size()) + " normals for " +
                     std::to_string(points.size()) + " points");
  }
  for (const auto& p : points) {
    if (!p.allFinite()) throw InputError("ICP target: a point is not finite");
  }
  return IcpTarget(std::make_unique<CloudTargetImpl>(std::move(points), std::move(normals)));
}

void IcpTarget::nearest(const Eigen::Vector3d& p, Eigen::Vector3d* point, Eigen::Vector3d* normal,
                        double* distance2, int* hint, double max_distance) const {
  impl_->nearest(p, point, normal, distance2, hint, max_distance);
}
bool IcpTarget::hasNormals() const { return impl_->hasNormals(); }
IcpTarget IcpTarget::sampled(std::size_t n) const { return impl_->sampled(n); }
void IcpTarget::moments(Eigen::Vector3d* centroid, Eigen::Matrix3d* covariance) const {
  impl_->moments(centroid, covariance);
}
Eigen::AlignedBox3d IcpTarget::bounds() const { return impl_->bounds(); }

// ---------------------------------------------------------------------------------------------
// Options

void IcpOptions::validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    throw InputError("ICP option " + field + " " + why);
  };
  if (!(lmeds_k > 0) || !std::isfinite(lmeds_k)) bad("lmeds_k", "must be a positive number");
  if (!(trim_fraction > 0 && trim_fraction <= 1)) bad("trim_fraction", "must be in (0, 1]");
  if (!(max_distance >= 0) || !std::isfinite(max_distance))
    bad("max_distance", "must be >= 0 (0 = no limit)");
  if (max_iterations <= 0) bad("max_iterations", "must be positive");
  if (!(translation_tolerance >= 0) || !std::isfinite(translation_tolerance))
    bad("translation_tolerance", "must be >= 0");
  if (!(rotation_tolerance_deg >= 0) || !std::isfinite(rotation_tolerance_deg))
    bad("rotation_tolerance_deg", "must be >= 0");
  if (coarse != CoarseAlignment::None && initial)
    bad("initial", "cannot be combined with coarse = " + toString(coarse));
  if (initial) {
    const Eigen::Matrix3d L = initial->linear();
    const double det = L.determinant();
    if (!initial->matrix().allFinite() || !(det > 0))
      bad("initial", "must be a finite transform with positive determinant");
    const double s = std::cbrt(det);
    const Eigen::Matrix3d R = L / s;
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6) {
      bad("initial", "must be a rotation, translation and uniform scale (its 3x3 part is not s R)");
    }
  }
}

void pointMoments(const std::vector<Eigen::Vector3d>& points, Eigen::Vector3d* centroid,
                  Eigen::Matrix3d* covariance) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points) c += p;
  c /= std::max<std::size_t>(1, points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - c) * (p - c).transpose();
  cov /= std::max<std::size_t>(1, points.size());
  *centroid = c;
  *covariance = cov;
}

std::string IcpSummary::briefReport() const {
  std::ostringstream s;
  s.precision(4);
  s << "ICP: " << iterations << " iterations (" << toString(termination) << "), RMS " << initial_rms << " -> "
    << final_rms_distance << " (plane residual " << final_rms << "), " << inliers << " of " << source_points
    << " pairs kept";
  if (scale != 1.0) s << ", scale " << scale;
  return s.str();
}

nlohmann::json IcpSummary::toJson() const {
  return {{"termination", toString(termination)},
          {"message", message},
          {"iterations", iterations},
          {"source_points", source_points},
          {"inliers", inliers},
          {"rejection_distance", rejection_distance},
          {"initial_rms", initial_rms},
          {"final_rms", final_rms},
          {"final_rms_distance", final_rms_distance},
          {"scale", scale},
          {"rotation_deg", rotationAngleDeg(target_from_source.linear())},
          {"target_from_source", matrixJson(target_from_source)},
          {"coarse_candidate", coarse_candidate},
          {"coarse_candidates", coarse_candidates},
          {"coarse_score", coarse_score},
          {"seconds", seconds}};
}

// ---------------------------------------------------------------------------------------------
// The iteration

namespace {

constexpr std::size_t kChunk = 4096;
// Target points the coarse starts are matched against (IcpTarget::sampled).
constexpr std::size_t kCoarseSamples = 10000;

struct Pair {
  Eigen::Vector3d x, q, n;  ///< transformed source point, target point, target normal
  double d2 = 0;
  int hint = -1;  ///< the target index matched last time
  bool keep = false;
};

/// f(chunk, begin, end) for the chunks of kChunk items of [0, n): the chunk layout, and so
/// every per-chunk sum, is the same for any thread count.
template <typename F>
void forChunks(std::size_t n, const Parallelism& par, F&& f) {
  parallelForChunks(0, static_cast<std::int64_t>(n), kChunk, par, {}, [&](std::int64_t b, std::int64_t e) {
    f(static_cast<std::size_t>(b) / kChunk, static_cast<std::size_t>(b), static_cast<std::size_t>(e));
  });
}

class Icp {
 public:
  // The source points are kept in Morton order: consecutive queries then hit the same tree
  // nodes, and the pairs are written and summed in memory order.
  Icp(const std::vector<Eigen::Vector3d>& src, const IcpTarget& target, const IcpOptions& o)
      : src_(inMortonOrder(src)), target_(target), o_(o), pairs_(src.size()) {}

  // Correspondences of every source point under T, then the rejection. Returns the number kept.
  std::size_t match(const Eigen::Affine3d& T) {
    const double reach = o_.max_distance > 0 ? o_.max_distance : std::numeric_limits<double>::infinity();
    const double cap2 = reach * reach;
    forChunks(src_.size(), o_.parallelism, [&](std::size_t, std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        Pair& p = pairs_[i];
        p.x = T * src_[i];
        target_.nearest(p.x, &p.q, &p.n, &p.d2, &p.hint, reach);
        p.keep = p.d2 <= cap2;
      }
    });
    std::vector<double> d;
    if (o_.rejection != IcpRejection::None) {
      d.reserve(pairs_.size());
      for (const Pair& p : pairs_)
        if (p.keep) d.push_back(p.d2);
    }
    double limit2 = std::numeric_limits<double>::infinity();
    if (!d.empty()) {
      if (o_.rejection == IcpRejection::LeastMedian) {
        auto mid = d.begin() + d.size() / 2;
        std::nth_element(d.begin(), mid, d.end());
        const double sigma = 1.4826 * std::sqrt(*mid);
        limit2 = std::pow(o_.lmeds_k * sigma, 2);
      } else {
        const std::size_t keep =
            std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(o_.trim_fraction * d.size())));
        auto kth = d.begin() + (keep - 1);
        std::nth_element(d.begin(), kth, d.end());
        limit2 = *kth;
      }
    }
    rejection_distance_ = std::sqrt(limit2);
    std::size_t kept = 0;
    sum_d2_ = 0;
    for (Pair& p : pairs_) {
      p.keep = p.keep && p.d2 <= limit2;
      if (o_.metric == IcpMetric::PointToPlane && p.n.squaredNorm() == 0) p.keep = false;
      if (p.keep) {
        ++kept;
        sum_d2_ += p.d2;
      }
    }
    kept_ = kept;
    return kept;
  }

  double rmsDistance() const { return kept_ ? std::sqrt(sum_d2_ / kept_) : 0.0; }
  double rmsPlane() const {
    double s = 0;
    for (const Pair& p : pairs_)
      if (p.keep) s += std::pow((p.x - p.q).dot(p.n), 2);
    return kept_ ? std::sqrt(s / kept_) : 0.0;
  }
  double rejectionDistance() const { return rejection_distance_; }
  std::size_t kept() const { return kept_; }

  // The step that best maps the kept x onto their targets; applied on the left of T.
  Eigen::Affine3d step() const {
    // Chunked sums in a fixed order: the same result for any thread count.
    const std::size_t chunks = (pairs_.size() + kChunk - 1) / kChunk;
    std::vector<Eigen::Vector3d> csum(chunks, Eigen::Vector3d::Zero());
    std::vector<std::size_t> ccount(chunks, 0);
    forChunks(pairs_.size(), o_.parallelism, [&](std::size_t c, std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i)
        if (pairs_[i].keep) {
          csum[c] += pairs_[i].x;
          ++ccount[c];
        }
    });
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    std::size_t n = 0;
    for (std::size_t c = 0; c < chunks; ++c) {
      centroid += csum[c];
      n += ccount[c];
    }
    centroid /= static_cast<double>(n);
    return o_.metric == IcpMetric::PointToPoint ? stepPointToPoint(centroid, chunks)
                                                : stepPointToPlane(centroid, chunks);
  }

 private:
  Eigen::Affine3d stepPointToPoint(const Eigen::Vector3d& cx, std::size_t chunks) const {
    std::vector<Eigen::Vector3d> qsum(chunks, Eigen::Vector3d::Zero());
    forChunks(pairs_.size(), o_.parallelism, [&](std::size_t c, std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i)
        if (pairs_[i].keep) qsum[c] += pairs_[i].q;
    });
    Eigen::Vector3d cq = Eigen::Vector3d::Zero();
    for (const auto& s : qsum) cq += s;
    cq /= static_cast<double>(kept_);
    std::vector<Eigen::Matrix3d> csum(chunks, Eigen::Matrix3d::Zero());
    std::vector<double> cvar(chunks, 0.0);
    forChunks(pairs_.size(), o_.parallelism, [&](std::size_t c, std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i)
        if (pairs_[i].keep) {
          const Eigen::Vector3d a = pairs_[i].x - cx;
          csum[c] += (pairs_[i].q - cq) * a.transpose();
          cvar[c] += a.squaredNorm();
        }
    });
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    double var = 0;
    for (std::size_t c = 0; c < chunks; ++c) {
      H += csum[c];
      var += cvar[c];
    }
    // Umeyama: R = U S V^T with S fixing the determinant; scale = trace(D S) / var(x).
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Vector3d S(1, 1, (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1);
    const Eigen::Matrix3d R = svd.matrixU() * S.asDiagonal() * svd.matrixV().transpose();
    const double s = o_.estimate_scale && var > 0 ? svd.singularValues().dot(S) / var : 1.0;
    Eigen::Affine3d D = Eigen::Affine3d::Identity();
    D.linear() = s * R;
    D.translation() = cq - s * R * cx;
    return D;
  }

  Eigen::Affine3d stepPointToPlane(const Eigen::Vector3d& c, std::size_t chunks) const {
    using Mat7 = Eigen::Matrix<double, 7, 7>;
    using Vec7 = Eigen::Matrix<double, 7, 1>;
    const int k = o_.estimate_scale ? 7 : 6;
    std::vector<Mat7> cA(chunks, Mat7::Zero());
    std::vector<Vec7> cb(chunks, Vec7::Zero());
    forChunks(pairs_.size(), o_.parallelism, [&](std::size_t ci, std::size_t b, std::size_t e) {
      Mat7 A = Mat7::Zero();
      Vec7 rhs = Vec7::Zero();
      for (std::size_t i = b; i < e; ++i) {
        const Pair& p = pairs_[i];
        if (!p.keep) continue;
        // Residual of x' = y + w x y + ds y + c + t against the plane (q, n), y = x - c.
        const Eigen::Vector3d y = p.x - c;
        Vec7 J;
        J.head<3>() = y.cross(p.n);
        J.segment<3>(3) = p.n;
        J[6] = y.dot(p.n);
        const double r = (p.x - p.q).dot(p.n);
        A.selfadjointView<Eigen::Upper>().rankUpdate(J);
        rhs -= J * r;
      }
      cA[ci] = A;
      cb[ci] = rhs;
    });
    Mat7 A = Mat7::Zero();
    Vec7 rhs = Vec7::Zero();
    for (std::size_t ci = 0; ci < chunks; ++ci) {
      A += cA[ci];
      rhs += cb[ci];
    }
    A = A.selfadjointView<Eigen::Upper>();
    Vec7 x = Vec7::Zero();
    x.head(k) = A.topLeftCorner(k, k).ldlt().solve(rhs.head(k));
    if (!x.allFinite())
      throw InputError("ICP: the point-to-plane system is singular (planar or degenerate target?)");
    const Eigen::Vector3d w = x.head<3>();
    const double angle = w.norm();
    const Eigen::Matrix3d R =
        angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    const double s = o_.estimate_scale ? 1.0 + x[6] : 1.0;
    Eigen::Affine3d D = Eigen::Affine3d::Identity();
    D.linear() = s * R;
    D.translation() = c + x.segment<3>(3) - s * R * c;
    return D;
  }

  static std::vector<Eigen::Vector3d> inMortonOrder(const std::vector<Eigen::Vector3d>& pts) {
    std::vector<Eigen::Vector3d> out;
    out.reserve(pts.size());
    for (std::uint32_t i : mortonOrder(pts)) out.push_back(pts[i]);
    return out;
  }

  const std::vector<Eigen::Vector3d> src_;
  const IcpTarget& target_;
  const IcpOptions& o_;
  std::vector<Pair> pairs_;
  std::size_t kept_ = 0;
  double sum_d2_ = 0;
  double rejection_distance_ = 0;
};

struct RunResult {
  Eigen::Affine3d T;
  int iterations = 0;
  Termination termination = Termination::IterationLimit;
  double initial_rms = 0;
  double last_moved = 0, last_rotation_deg = 0;  ///< the last step's size
};

void requirePairs(std::size_t kept, bool scale) {
  const std::size_t need = scale ? 7 : 6;
  if (kept < need) {
    throw InputError("ICP: only " + std::to_string(kept) + " correspondences kept (need " +
                     std::to_string(need) + "); the start is too far off or max_distance too small");
  }
}

RunResult runIcp(Icp& icp, Eigen::Affine3d T, const IcpOptions& o, int max_iterations, double ttol,
                 Progress* progress, double progress_lo, double progress_hi) {
  RunResult r;
  const double rtol = o.rotation_tolerance_deg;
  for (int it = 0; it < max_iterations; ++it) {
    requirePairs(icp.match(T), o.estimate_scale);
    if (it == 0) r.initial_rms = icp.rmsDistance();
    const Eigen::Affine3d D = icp.step();
    // The source centroid's displacement, the rotation and the scale change of this step.
    const Eigen::Vector3d c = T * Eigen::Vector3d::Zero();
    const double moved = (D * c - c).norm();
    const double scale_change = std::abs(std::cbrt(D.linear().determinant()) - 1.0);
    const double turned = rotationAngleDeg(D.linear());
    T = D * T;
    r.iterations = it + 1;
    r.last_moved = moved;
    r.last_rotation_deg = turned;
    reportOrThrow(progress, progress_lo + (progress_hi - progress_lo) * (it + 1) / max_iterations);
    if (moved < ttol && turned < rtol && scale_change < 1e-9) {
      r.termination = Termination::Converged;
      break;
    }
  }
  r.T = T;
  return r;
}

// The moment frames of both sides: centroids, right-handed eigenvector bases (columns, by
// increasing eigenvalue), eigenvalues, and the scale that matches their spreads.
struct MomentFrames {
  Eigen::Vector3d cs, ct, ls, lt;
  Eigen::Matrix3d Es, Et;
  double scale = 1;
};

MomentFrames momentFrames(const std::vector<Eigen::Vector3d>& src, const IcpTarget& target, bool scale) {
  MomentFrames f;
  Eigen::Matrix3d Cs, Ct;
  pointMoments(src, &f.cs, &Cs);
  target.moments(&f.ct, &Ct);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Cs), et(Ct);
  f.Es = es.eigenvectors();
  f.Et = et.eigenvectors();
  f.ls = es.eigenvalues();
  f.lt = et.eigenvalues();
  if (f.Es.determinant() < 0) f.Es.col(0) *= -1;
  if (f.Et.determinant() < 0) f.Et.col(0) *= -1;
  f.scale = scale && Cs.trace() > 0 ? std::sqrt(Ct.trace() / Cs.trace()) : 1.0;
  return f;
}

// target_from_source mapping the source moment frame through G (a rotation of the frame's
// coordinates) onto the target's.
Eigen::Affine3d frameStart(const MomentFrames& f, const Eigen::Matrix3d& G) {
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  const Eigen::Matrix3d R = f.Et * G * f.Es.transpose();
  T.linear() = f.scale * R;
  T.translation() = f.ct - f.scale * R * f.cs;
  return T;
}

// The 4 proper rotations taking the source's principal axes onto the target's, and a scale.
std::vector<Eigen::Affine3d> momentCandidates(const MomentFrames& f) {
  std::vector<Eigen::Affine3d> out;
  for (const Eigen::Vector3d& sign : {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, -1, -1),
                                      Eigen::Vector3d(-1, 1, -1), Eigen::Vector3d(-1, -1, 1)}) {
    out.push_back(frameStart(f, sign.asDiagonal()));
  }
  return out;
}

// The 24 proper rotations of the cube (signed permutation matrices of determinant +1); the
// first 4 are the diagonal ones, the moment candidates.
std::vector<Eigen::Matrix3d> cubeGroup() {
  std::vector<Eigen::Matrix3d> out;
  const int perms[6][3] = {{0, 1, 2}, {1, 2, 0}, {2, 0, 1}, {0, 2, 1}, {2, 1, 0}, {1, 0, 2}};
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d G = Eigen::Matrix3d::Zero();
      for (int r = 0; r < 3; ++r) G(r, p[r]) = (signs >> r) & 1 ? -1 : 1;
      if (G.determinant() > 0) out.push_back(G);
    }
  return out;
}

// Axes (in the source moment frame) about which the moments leave the rotation undetermined:
// the third axis when two eigenvalues of either side are within `close` of each other, every
// axis when all three are.
std::vector<int> looseAxes(const MomentFrames& f, double close) {
  auto near = [&](const Eigen::Vector3d& l, int a, int b) {
    return std::abs(l[a] - l[b]) <= close * std::max({std::abs(l[a]), std::abs(l[b]), 1e-300});
  };
  std::vector<int> axes;
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    if (near(f.ls, a, b) || near(f.lt, a, b)) axes.push_back(k);
  }
  if (axes.size() >= 2) axes = {0, 1, 2};
  return axes;
}

// Mean of the smallest 80 % of the squared distances of `pts` under T, each at most reach^2
// (the search goes no farther): the same score for every start whatever the rejection rule,
// enough to see a mismatch and robust to 20 % outliers.
double trimmedScore(const std::vector<Eigen::Vector3d>& pts, const IcpTarget& target,
                    const Eigen::Affine3d& T, double reach, const Parallelism& par) {
  std::vector<double> d(pts.size());
  parallelForChunks(0, static_cast<std::int64_t>(pts.size()), 256, par, {},
                    [&](std::int64_t b, std::int64_t e) {
                      int hint = -1;
                      for (std::int64_t i = b; i < e; ++i) {
                        Eigen::Vector3d q, n;
                        target.nearest(T * pts[i], &q, &n, &d[i], &hint, reach);
                        d[i] = std::min(d[i], reach * reach);
                      }
                    });
  const std::size_t keep = std::max<std::size_t>(1, pts.size() * 4 / 5);
  std::nth_element(d.begin(), d.begin() + (keep - 1), d.end());
  double sum = 0;
  for (std::size_t i = 0; i < keep; ++i) sum += d[i];
  return sum / keep;
}

std::vector<Eigen::Vector3d> strideSubset(const std::vector<Eigen::Vector3d>& pts, std::size_t max_points) {
  if (max_points == 0 || pts.size() <= max_points) return pts;
  std::vector<Eigen::Vector3d> out;
  out.reserve(max_points);
  for (std::size_t k = 0; k < max_points; ++k) out.push_back(pts[k * pts.size() / max_points]);
  return out;
}

}  // namespace

Eigen::Affine3d alignIcp(const std::vector<Eigen::Vector3d>& source_points, const IcpTarget& target,
                         const IcpOptions& options, IcpSummary* summary, Progress* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  if (source_points.size() < 6) {
    throw InputError("ICP: " + std::to_string(source_points.size()) + " source points (need at least 6)");
  }
  for (const auto& p : source_points) {
    if (!p.allFinite()) throw InputError("ICP: a source point is not finite");
  }
  if (options.metric == IcpMetric::PointToPlane && !target.hasNormals()) {
    throw InputError("ICP: point-to-plane needs target normals (give them, or use point-to-point)");
  }
  ProgressStage stage(progress, "registration");
  const std::vector<Eigen::Vector3d> src = strideSubset(source_points, options.max_points);
  const double diag = target.bounds().diagonal().norm();
  const double ttol = options.translation_tolerance > 0 ? options.translation_tolerance : 1e-9 * diag;

  IcpSummary s;
  Eigen::Affine3d start = options.initial.value_or(Eigen::Affine3d::Identity());
  if (options.coarse != CoarseAlignment::None) {
    const std::vector<Eigen::Vector3d> few = strideSubset(src, 2000);
    // The short runs keep the moments' scale: free, a wrong candidate could shrink onto
    // part of the target and win.
    IcpOptions short_run = options;
    short_run.estimate_scale = false;
    // A wrong start puts the points far from the target, where an exact closest-point query
    // visits every triangle within that distance. The short runs and the scores therefore
    // match against a sample of the target's surface; the final run below uses the target.
    const IcpTarget coarse_target = target.sampled(kCoarseSamples);
    const double reach =
        options.max_distance > 0 ? options.max_distance : std::numeric_limits<double>::infinity();
    Icp icp(few, coarse_target, short_run);
    const MomentFrames frames = momentFrames(src, target, options.estimate_scale);
    std::vector<Eigen::Affine3d> candidates;
    if (options.coarse == CoarseAlignment::Moments) {
      candidates = momentCandidates(frames);
    } else {
      const std::vector<Eigen::Matrix3d> group = cubeGroup();
      for (const auto& G : group) candidates.push_back(frameStart(frames, G));
      // Finer starts about the axes the moments do not fix, prescreened without a run.
      const std::vector<int> axes = looseAxes(frames, 0.2);
      if (!axes.empty()) {
        const std::vector<Eigen::Vector3d> screen = strideSubset(src, 500);
        std::vector<std::pair<double, Eigen::Affine3d>> extra;
        for (int axis : axes)
          for (int step = 1; step < 6; ++step) {  // 15..75 degrees; the group has the multiples of 90
            const Eigen::Matrix3d Z =
                Eigen::AngleAxisd(step * M_PI / 12, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
            for (const auto& G : group) {
              const Eigen::Affine3d T = frameStart(frames, G * Z);
              extra.emplace_back(trimmedScore(screen, coarse_target, T, reach, options.parallelism), T);
            }
          }
        const std::size_t best = std::min<std::size_t>(8, extra.size());
        std::partial_sort(extra.begin(), extra.begin() + best, extra.end(),
                          [](const auto& a, const auto& b) { return a.first < b.first; });
        for (std::size_t k = 0; k < best; ++k) candidates.push_back(extra[k].second);
      }
    }
    double best = std::numeric_limits<double>::infinity();
    const double share = 0.2 / static_cast<double>(candidates.size());
    for (std::size_t k = 0; k < candidates.size(); ++k) {
      Eigen::Affine3d T = candidates[k];
      try {
        T = runIcp(icp, T, short_run, 8, ttol, progress, share * k, share * (k + 1)).T;
      } catch (const InputError&) {
        continue;  // this candidate lost every pair: it is not the answer
      }
      const double score = trimmedScore(few, coarse_target, T, reach, options.parallelism);
      if (score < best) {
        best = score;
        start = T;
        s.coarse_candidate = static_cast<int>(k);
      }
    }
    s.coarse_candidates = static_cast<int>(candidates.size());
    if (s.coarse_candidate < 0) throw InputError("ICP: no coarse start kept enough correspondences");
    s.coarse_score = std::sqrt(best);
  }

  Icp icp(src, target, options);
  RunResult r = runIcp(icp, start, options, options.max_iterations, ttol, progress, 0.2, 1.0);
  requirePairs(icp.match(r.T), options.estimate_scale);
  s.target_from_source = r.T;
  s.scale = std::cbrt(r.T.linear().determinant());
  s.iterations = r.iterations;
  s.termination = r.termination;
  {
    std::ostringstream m;
    m.precision(3);
    m << (r.termination == Termination::Converged ? "converged: " : "iteration limit: ") << r.iterations
      << " iterations, the last step moved the source centroid by " << r.last_moved << " and turned it by "
      << r.last_rotation_deg << " deg (tolerances " << ttol << " and " << options.rotation_tolerance_deg
      << ")";
    s.message = m.str();
  }
  s.source_points = src.size();
  s.inliers = icp.kept();
  s.rejection_distance = icp.rejectionDistance();
  s.initial_rms = r.initial_rms;
  s.final_rms_distance = icp.rmsDistance();
  s.final_rms = options.metric == IcpMetric::PointToPlane ? icp.rmsPlane() : s.final_rms_distance;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = s;
  return r.T;
}

}  // namespace vdbscan
