#include "vdbscan/multiview/view_pairs.h"

#include <ceres/ceres.h>
#include <ceres/dynamic_autodiff_cost_function.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/multiview/marks.h"
#include "vdbscan/multiview/triangulation.h"

namespace vdbscan {

namespace {

constexpr double kTwoPi = 2 * M_PI;

double wrapToPi(double a) {
  a = std::fmod(a + M_PI, kTwoPi);
  if (a < 0) a += kTwoPi;
  return a - M_PI;
}

/// Undistorted "ideal" pixel: K times the normalised direction, where a circle's image is an
/// exact ellipse and epipolar lines are straight.
Eigen::Vector2d idealPixel(const Camera& cam, const Eigen::Vector2d& pixel) {
  const Eigen::Vector3d x = cam.K() * cam.pixelToCameraDirection(pixel);
  return x.head<2>() / x.z();
}

Eigen::Vector3d worldDirection(const Camera& cam, const Eigen::Vector2d& ideal) {
  const Eigen::Vector3d d = cam.K().inverse() * Eigen::Vector3d(ideal.x(), ideal.y(), 1);
  return cam.camFromWorld().linear().transpose() * d;
}

/// Intersections of the line l (l0 x + l1 y + l2 = 0) with a conic; false when none.
bool intersectLineConic(const Eigen::Vector3d& l, const Ellipse& e, Eigen::Vector2d* p1,
                        Eigen::Vector2d* p2) {
  const double n2 = l.x() * l.x() + l.y() * l.y();
  if (n2 <= 0) return false;
  const Eigen::Vector2d normal(l.x(), l.y());
  const Eigen::Vector2d d(-l.y() / std::sqrt(n2), l.x() / std::sqrt(n2));
  // Foot of the ellipse centre on the line, for good conditioning.
  const Eigen::Vector2d p0 = e.center - normal * (normal.dot(e.center) + l.z()) / n2;
  const auto& c = e.conic;
  auto Q = [&](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {  // bilinear form of the quadratic part
    return c[0] * u.x() * v.x() + 0.5 * c[1] * (u.x() * v.y() + u.y() * v.x()) + c[2] * u.y() * v.y();
  };
  const double A = Q(d, d);
  const double B = 2 * Q(p0, d) + c[3] * d.x() + c[4] * d.y();
  const double C = Q(p0, p0) + c[3] * p0.x() + c[4] * p0.y() + c[5];
  const double disc = B * B - 4 * A * C;
  if (A == 0 || disc < 0) return false;
  const double s = std::sqrt(disc);
  *p1 = p0 + d * ((-B - s) / (2 * A));
  *p2 = p0 + d * ((-B + s) / (2 * A));
  return true;
}

Eigen::Vector2d conicTangent(const Ellipse& e, const Eigen::Vector2d& p) {
  const auto& c = e.conic;
  const Eigen::Vector2d g(2 * c[0] * p.x() + c[1] * p.y() + c[3], c[1] * p.x() + 2 * c[2] * p.y() + c[4]);
  return Eigen::Vector2d(-g.y(), g.x()).normalized();
}

double lineAngleDeg(const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
  const double c = std::abs(u.normalized().dot(v.normalized()));
  return std::acos(std::min(1.0, c)) * 180.0 / M_PI;
}

}  // namespace

Circle3d fitCircle3d(const std::vector<Eigen::Vector3d>& pts) {
  Circle3d out;
  out.points = static_cast<int>(pts.size());
  if (pts.size() < 4) return out;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  const Eigen::Vector3d n = eig.eigenvectors().col(0);
  const Eigen::Vector3d e1 = eig.eigenvectors().col(2), e2 = n.cross(e1);
  std::vector<Eigen::Vector2d> uv;
  uv.reserve(pts.size());
  for (const auto& p : pts) uv.emplace_back((p - mean).dot(e1), (p - mean).dot(e2));
  // Kasa: u^2 + v^2 = 2 a u + 2 b v + c.
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (const auto& q : uv) {
    const Eigen::Vector3d row(2 * q.x(), 2 * q.y(), 1);
    AtA += row * row.transpose();
    Atb += row * q.squaredNorm();
  }
  if (std::abs(AtA.determinant()) < 1e-300) return out;
  const Eigen::Vector3d k = AtA.ldlt().solve(Atb);
  Eigen::Vector3d x(k[0], k[1], std::sqrt(std::max(0.0, k[2] + k[0] * k[0] + k[1] * k[1])));
  // Gauss-Newton on the geometric distance (Kasa is biased towards small circles on arcs).
  for (int it = 0; it < 20; ++it) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    for (const auto& q : uv) {
      const Eigen::Vector2d d = q - x.head<2>();
      const double dn = d.norm();
      if (dn <= 0) continue;
      const Eigen::Vector3d J(-d.x() / dn, -d.y() / dn, -1);
      JtJ += J * J.transpose();
      Jtr += J * (dn - x[2]);
    }
    const Eigen::Vector3d step = -JtJ.ldlt().solve(Jtr);
    if (!step.allFinite()) break;
    x += step;
    if (step.norm() < 1e-12 * (1 + x[2])) break;
  }
  double ss = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double in_plane = (uv[i] - x.head<2>()).norm() - x[2];
    const double out_plane = (pts[i] - mean).dot(n);
    ss += in_plane * in_plane + out_plane * out_plane;
  }
  out.center_in_world = mean + x[0] * e1 + x[1] * e2;
  out.normal_in_world = n;
  out.radius = x[2];
  out.rms = std::sqrt(ss / static_cast<double>(pts.size()));
  out.ok = std::isfinite(out.radius) && out.radius > 0 && out.center_in_world.allFinite();
  return out;
}

double commonArcLength(const AzimuthArc& a, const AzimuthArc& b) {
  double bs = std::fmod(b.start - a.start, kTwoPi);
  if (bs < 0) bs += kTwoPi;
  double total = 0;
  for (int k = -1; k <= 1; ++k) {
    const double lo = bs + k * kTwoPi, hi = lo + b.length;
    total += std::max(0.0, std::min(a.length, hi) - std::max(0.0, lo));
  }
  return std::min(total, std::min(a.length, b.length));
}

AzimuthArc arcOfAzimuths(std::vector<double> az) {
  AzimuthArc arc;
  if (az.empty()) return arc;
  for (double& a : az) a = wrapToPi(a);
  std::sort(az.begin(), az.end());
  double best_gap = az.front() + kTwoPi - az.back();
  size_t after = 0;  // index of the first azimuth after the largest gap
  for (size_t i = 1; i < az.size(); ++i) {
    const double gap = az[i] - az[i - 1];
    if (gap > best_gap) best_gap = gap, after = i;
  }
  arc.start = az[after];
  arc.length = kTwoPi - best_gap;
  return arc;
}

void CurvePairOptions::validate() const {
  if (!(max_gap_px > 0)) throw InputError("CurvePairOptions::max_gap_px must be > 0");
  if (!(min_crossing_deg >= 0 && min_crossing_deg < 90))
    throw InputError("CurvePairOptions::min_crossing_deg must be in [0, 90)");
  if (local_points < 2) throw InputError("CurvePairOptions::local_points must be >= 2");
}

namespace {

/// Triangulated edge points of the pair (a, b).
std::vector<Eigen::Vector3d> matchCurvePair(const Camera& ca, const std::vector<Eigen::Vector2d>& ia,
                                            const Ellipse& ea, const Camera& cb,
                                            const std::vector<Eigen::Vector2d>& ib, const Ellipse& eb,
                                            const CurvePairOptions& options) {
  const Eigen::Isometry3d b_from_a = cb.camFromWorld() * ca.worldFromCam();
  const Eigen::Vector3d t = b_from_a.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  const Eigen::Matrix3d F = cb.K().inverse().transpose() * tx * b_from_a.linear() * ca.K().inverse();
  const Eigen::Vector3d baseline = cb.center() - ca.center();
  const std::vector<const Camera*> cams{&ca, &cb};
  std::vector<Eigen::Vector3d> out;
  std::vector<std::pair<double, size_t>> near(ib.size());
  for (const Eigen::Vector2d& p : ia) {
    const Eigen::Vector3d lb = F * Eigen::Vector3d(p.x(), p.y(), 1);
    Eigen::Vector2d q1, q2, r1, r2;
    if (!intersectLineConic(lb, eb, &q1, &q2)) continue;
    const Eigen::Vector3d la = F.transpose() * Eigen::Vector3d(q1.x(), q1.y(), 1);
    if (!intersectLineConic(la, ea, &r1, &r2)) continue;
    const Eigen::Vector2d partner = (r1 - p).norm() > (r2 - p).norm() ? r1 : r2;
    // Ordering constraint on the epipolar plane.
    const Eigen::Vector3d dp = worldDirection(ca, p), dpp = worldDirection(ca, partner);
    const Eigen::Vector3d n = baseline.cross(dp);
    const double sa = dp.cross(dpp).dot(n);
    const double sb = worldDirection(cb, q1).cross(worldDirection(cb, q2)).dot(n);
    const Eigen::Vector2d q = (sa > 0) == (sb > 0) ? q1 : q2;
    const Eigen::Vector2d ldir(-lb.y(), lb.x());
    if (lineAngleDeg(ldir, conicTangent(eb, q)) < options.min_crossing_deg) continue;
    const Eigen::Vector2d ladir(-la.y(), la.x());
    if (lineAngleDeg(ladir, conicTangent(ea, p)) < options.min_crossing_deg) continue;
    // b's visible edge near q.
    for (size_t j = 0; j < ib.size(); ++j) near[j] = {(ib[j] - q).squaredNorm(), j};
    const size_t k = std::min(ib.size(), static_cast<size_t>(options.local_points));
    if (k < 2) continue;
    std::partial_sort(near.begin(), near.begin() + static_cast<long>(k), near.end());
    if (near[0].first > options.max_gap_px * options.max_gap_px) continue;
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    for (size_t j = 0; j < k; ++j) m += ib[near[j].second];
    m /= static_cast<double>(k);
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    for (size_t j = 0; j < k; ++j) S += (ib[near[j].second] - m) * (ib[near[j].second] - m).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
    const Eigen::Vector2d dir = eig.eigenvectors().col(1);
    // Intersection of the epipolar line with the local edge line m + s dir.
    const double den = lb.x() * dir.x() + lb.y() * dir.y();
    if (std::abs(den) < 1e-12 * lb.head<2>().norm()) continue;
    const double s = -(lb.x() * m.x() + lb.y() * m.y() + lb.z()) / den;
    const Eigen::Vector2d qb = m + s * dir;
    if ((qb - q).norm() > options.max_gap_px) continue;
    const Eigen::Vector3d X =
        triangulateDLTFromDirections(cams, {ca.K().inverse() * Eigen::Vector3d(p.x(), p.y(), 1),
                                            cb.K().inverse() * Eigen::Vector3d(qb.x(), qb.y(), 1)});
    if (X.allFinite()) out.push_back(X);
  }
  return out;
}

/// Refits without the points further than 4 robust sigmas from the first fit.
Circle3d robustCircle(std::vector<Eigen::Vector3d> pts) {
  Circle3d c = fitCircle3d(pts);
  if (!c.ok) return c;
  std::vector<double> res;
  auto dist = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d d = p - c.center_in_world;
    const double h = d.dot(c.normal_in_world);
    const double r = (d - h * c.normal_in_world).norm() - c.radius;
    return std::hypot(h, r);
  };
  for (const auto& p : pts) res.push_back(dist(p));
  std::vector<double> sorted = res;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  const double limit = 4 * 1.4826 * sorted[sorted.size() / 2] + 1e-12;
  std::vector<Eigen::Vector3d> kept;
  for (size_t i = 0; i < pts.size(); ++i)
    if (res[i] <= limit) kept.push_back(pts[i]);
  return kept.size() == pts.size() ? c : fitCircle3d(kept);
}

/// Sampson distances (ideal pixels) of one view's edge points to the image of the circle
/// (centre c, normal n0 tilted by a e1 + b e2, radius r): one cost per view, so that the
/// circle's image conic is built once per evaluation.
struct CircleViewCost {
  CircleViewCost(const Camera& cam, std::vector<Eigen::Vector2d> ideal, const Eigen::Vector3d& n0)
      : R_(cam.camFromWorld().linear()),
        t_(cam.camFromWorld().translation()),
        K_(cam.K()),
        p_(std::move(ideal)),
        n0_(n0) {
    e1_ = n0.unitOrthogonal();
    e2_ = n0.cross(e1_);
  }
  template <typename T>
  bool operator()(T const* const* params, T* residual) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    using M3 = Eigen::Matrix<T, 3, 3>;
    const T* c = params[0];
    const T* tilt = params[1];
    const T* r = params[2];
    V3 n = n0_.cast<T>() + tilt[0] * e1_.cast<T>() + tilt[1] * e2_.cast<T>();
    n /= n.norm();
    V3 u = e1_.cast<T>() - n.dot(e1_.cast<T>()) * n;
    u /= u.norm();
    const V3 v = n.cross(u);
    M3 H;
    H.col(0) = R_.cast<T>() * (u * r[0]);
    H.col(1) = R_.cast<T>() * (v * r[0]);
    H.col(2) = R_.cast<T>() * V3(c[0], c[1], c[2]) + t_.cast<T>();
    H = K_.cast<T>() * H;
    const M3 Hi = H.inverse();
    M3 Q = M3::Identity();
    Q(2, 2) = T(-1);
    const M3 C = Hi.transpose() * Q * Hi;
    for (size_t i = 0; i < p_.size(); ++i) {
      const V3 x(T(p_[i].x()), T(p_[i].y()), T(1));
      const V3 Cx = C * x;
      residual[i] = x.dot(Cx) / ceres::sqrt(T(4) * (Cx[0] * Cx[0] + Cx[1] * Cx[1]));
    }
    return true;
  }
  Eigen::Matrix3d R_;
  Eigen::Vector3d t_;
  Eigen::Matrix3d K_;
  std::vector<Eigen::Vector2d> p_;
  Eigen::Vector3d n0_, e1_, e2_;
};

/// Refines a circle on the image distances of the given edge points (ideal pixels) of the
/// given views: the maximum-likelihood circle for Gaussian edge noise.
Circle3d refineCircle(const Circle3d& init, const CameraSet& cameras,
                      const std::vector<std::pair<size_t, std::vector<Eigen::Vector2d>>>& points) {
  if (!init.ok) return init;
  double c[3] = {init.center_in_world.x(), init.center_in_world.y(), init.center_in_world.z()};
  double tilt[2] = {0, 0};
  double r = init.radius;
  ceres::Problem problem;
  int n = 0;
  for (const auto& [v, pts] : points) {
    if (pts.empty()) continue;
    auto* cost = new ceres::DynamicAutoDiffCostFunction<CircleViewCost, 6>(
        new CircleViewCost(cameras[v], pts, init.normal_in_world));
    cost->AddParameterBlock(3);
    cost->AddParameterBlock(2);
    cost->AddParameterBlock(1);
    cost->SetNumResiduals(static_cast<int>(pts.size()));
    problem.AddResidualBlock(cost, nullptr, c, tilt, &r);
    n += static_cast<int>(pts.size());
  }
  if (n < 6) return init;
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 20;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  Circle3d out = init;
  const Eigen::Vector3d e1 = init.normal_in_world.unitOrthogonal(), e2 = init.normal_in_world.cross(e1);
  out.normal_in_world = (init.normal_in_world + tilt[0] * e1 + tilt[1] * e2).normalized();
  out.center_in_world = Eigen::Vector3d(c[0], c[1], c[2]);
  out.radius = r;
  out.ok = summary.IsSolutionUsable() && out.center_in_world.allFinite() && r > 0;
  return out;
}

std::string degrees(double rad) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f deg", rad * 180 / M_PI);
  return buf;
}

}  // namespace

CurveFeatureResult measureCircularEdge(const CameraSet& cameras,
                                       const std::vector<std::vector<Eigen::Vector2d>>& edge_points,
                                       const CurvePairOptions& options) {
  options.validate();
  if (cameras.size() != edge_points.size())
    throw InputError("measureCircularEdge: " + std::to_string(cameras.size()) + " cameras for " +
                     std::to_string(edge_points.size()) + " edge point lists");
  const size_t nv = cameras.size();
  std::vector<std::vector<Eigen::Vector2d>> ideal(nv);
  std::vector<Ellipse> ellipses(nv);
  int seen = 0;
  for (size_t v = 0; v < nv; ++v) {
    for (const auto& p : edge_points[v]) ideal[v].push_back(idealPixel(cameras[v], p));
    if (ideal[v].size() >= 5) ellipses[v] = fitEllipse(ideal[v]);
    if (ellipses[v].ok) ++seen;
  }
  if (seen < 2)
    throw InputError(
        "measureCircularEdge: the edge is seen (5 or more points on an ellipse) in fewer than 2 views");
  CurveFeatureResult result;
  std::vector<Eigen::Vector3d> all;
  std::vector<std::vector<Eigen::Vector3d>> pair_points;
  for (size_t a = 0; a < nv; ++a)
    for (size_t b = a + 1; b < nv; ++b) {
      CurvePair pair;
      pair.a = static_cast<int>(a);
      pair.b = static_cast<int>(b);
      std::vector<Eigen::Vector3d> pts;
      if (ellipses[a].ok && ellipses[b].ok) {
        pts = matchCurvePair(cameras[a], ideal[a], ellipses[a], cameras[b], ideal[b], ellipses[b], options);
        pair.matched = static_cast<int>(pts.size());
        all.insert(all.end(), pts.begin(), pts.end());
      }
      result.pairs.push_back(pair);
      pair_points.push_back(std::move(pts));
    }
  // The all-view circle: fitted to every pair's triangulated edge points, then refined on the
  // image distances of every view's edge points.
  std::vector<std::pair<size_t, std::vector<Eigen::Vector2d>>> every;
  for (size_t v = 0; v < nv; ++v)
    if (ellipses[v].ok) every.emplace_back(v, ideal[v]);
  result.all_views = refineCircle(robustCircle(all), cameras, every);
  result.visible.assign(nv, AzimuthArc{});
  if (!result.all_views.ok) {
    result.reason = "no pair of views gives a circle";
    return result;
  }
  // Orient the normal towards the cameras so that azimuths turn the same way for every view.
  Circle3d& c = result.all_views;
  if ((cameras[0].center() - c.center_in_world).dot(c.normal_in_world) < 0)
    c.normal_in_world = -c.normal_in_world;
  const Eigen::Vector3d n = c.normal_in_world;
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  std::vector<std::vector<double>> azimuths(nv);
  for (size_t v = 0; v < nv; ++v) {
    for (const auto& p : ideal[v]) {
      const Eigen::Vector3d d = worldDirection(cameras[v], p);
      const double den = d.dot(n);
      const double s = std::abs(den) < 1e-12 ? 0 : (c.center_in_world - cameras[v].center()).dot(n) / den;
      const Eigen::Vector3d x = cameras[v].center() + s * d - c.center_in_world;
      azimuths[v].push_back(std::atan2(x.dot(e2), x.dot(e1)));
    }
    result.visible[v] = arcOfAzimuths(azimuths[v]);
  }
  auto inArc = [](const AzimuthArc& arc, double az) {
    double d = std::fmod(az - arc.start, kTwoPi);
    if (d < 0) d += kTwoPi;
    return d <= arc.length;
  };
  for (size_t i = 0; i < result.pairs.size(); ++i) {
    CurvePair& pair = result.pairs[i];
    const size_t a = static_cast<size_t>(pair.a), b = static_cast<size_t>(pair.b);
    pair.common_arc_rad = commonArcLength(result.visible[a], result.visible[b]);
    // The pair's estimate uses the common edge only, as in the paper: the triangulated
    // matches give the first circle, refined on the two views' edge points that lie on the
    // common arc (both views' arcs).
    std::vector<std::pair<size_t, std::vector<Eigen::Vector2d>>> common;
    for (size_t v : {a, b}) {
      const size_t w = v == a ? b : a;
      std::vector<Eigen::Vector2d> pts;
      for (size_t k = 0; k < ideal[v].size(); ++k)
        if (inArc(result.visible[w], azimuths[v][k])) pts.push_back(ideal[v][k]);
      common.emplace_back(v, std::move(pts));
    }
    pair.circle = refineCircle(robustCircle(pair_points[i]), cameras, common);
  }
  std::vector<size_t> order;
  for (size_t i = 0; i < result.pairs.size(); ++i)
    if (result.pairs[i].circle.ok) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](size_t i, size_t j) {
    return result.pairs[i].common_arc_rad > result.pairs[j].common_arc_rad;
  });
  if (order.empty()) {
    result.reason = "no pair of views gives a circle";
    return result;
  }
  result.selected = static_cast<int>(order[0]);
  const CurvePair& best = result.pairs[order[0]];
  std::ostringstream s;
  s << "views " << best.a << "+" << best.b << ": largest common visible arc, "
    << degrees(best.common_arc_rad);
  if (order.size() > 1) {
    const CurvePair& next = result.pairs[order[1]];
    s << " (next: " << next.a << "+" << next.b << ", " << degrees(next.common_arc_rad) << ")";
  }
  result.reason = s.str();
  return result;
}

PointPairChoice choosePointPair(const CameraSet& cameras, const std::vector<std::vector<int>>& views_of_point,
                                const std::vector<Eigen::Vector3d>& point_in_world) {
  if (views_of_point.size() != point_in_world.size())
    throw InputError("choosePointPair: " + std::to_string(views_of_point.size()) + " view lists for " +
                     std::to_string(point_in_world.size()) + " points");
  const int nv = static_cast<int>(cameras.size());
  PointPairChoice choice;
  for (int a = 0; a < nv; ++a)
    for (int b = a + 1; b < nv; ++b) {
      PointPair pp;
      pp.a = a;
      pp.b = b;
      double angle_sum = 0;
      for (size_t k = 0; k < views_of_point.size(); ++k) {
        const auto& vs = views_of_point[k];
        if (std::find(vs.begin(), vs.end(), a) == vs.end() || std::find(vs.begin(), vs.end(), b) == vs.end())
          continue;
        const Eigen::Vector3d da =
            (point_in_world[k] - cameras[static_cast<size_t>(a)].center()).normalized();
        const Eigen::Vector3d db =
            (point_in_world[k] - cameras[static_cast<size_t>(b)].center()).normalized();
        const double angle = std::atan2(da.cross(db).norm(), da.dot(db));
        ++pp.common;
        pp.score += std::sin(angle);
        angle_sum += angle;
      }
      if (pp.common == 0) continue;
      pp.mean_angle_deg = angle_sum / pp.common * 180 / M_PI;
      choice.pairs.push_back(pp);
    }
  std::stable_sort(choice.pairs.begin(), choice.pairs.end(),
                   [](const PointPair& x, const PointPair& y) { return x.score > y.score; });
  if (choice.pairs.empty()) {
    choice.reason = "no point is seen in two views";
    return choice;
  }
  const PointPair& b = choice.pairs.front();
  char buf[256];
  std::snprintf(
      buf, sizeof buf,
      "views %d+%d: %d common points, score %.2f (sum of sin of triangulation angle), mean angle %.1f deg",
      b.a, b.b, b.common, b.score, b.mean_angle_deg);
  choice.reason = buf;
  if (choice.pairs.size() > 1) {
    const PointPair& n = choice.pairs[1];
    std::snprintf(buf, sizeof buf, " (next: %d+%d, %d points, score %.2f)", n.a, n.b, n.common, n.score);
    choice.reason += buf;
  }
  return choice;
}

nlohmann::json PointPairChoice::toJson() const {
  nlohmann::json list = nlohmann::json::array();
  for (const PointPair& pp : pairs)
    list.push_back({{"views", {pp.a, pp.b}},
                    {"common", pp.common},
                    {"score", pp.score},
                    {"mean_angle_deg", pp.mean_angle_deg}});
  nlohmann::json j = {{"pairs", list}, {"reason", reason}};
  if (best()) j["selected"] = {best()->a, best()->b};
  return j;
}

}  // namespace vdbscan
