#include "vdbscan/laser/laser_board.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "vdbscan/calib/zhang.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/laser/scan_planes.h"

namespace vdbscan {
namespace laser_board_internal {

/// Board frame point -> outline test in board coordinates (z ignored).
bool insideOutline(const BoardSpec& b, double margin_squares, const Eigen::Vector3d& q_board) {
  const double m = margin_squares * b.square;
  return q_board.x() >= -m && q_board.x() <= (b.cols - 1) * b.square + m && q_board.y() >= -m &&
         q_board.y() <= (b.rows - 1) * b.square + m;
}

std::vector<Eigen::Vector3d> outlineInBoard(const BoardSpec& b, double margin_squares) {
  const double m = margin_squares * b.square, X = (b.cols - 1) * b.square + m,
               Y = (b.rows - 1) * b.square + m;
  return {{-m, -m, 0}, {X, -m, 0}, {X, Y, 0}, {-m, Y, 0}};
}

/// Whether `analysis` has a segment on the same line as `s` (direction within 2 degrees,
/// distance from the scanner within 30 mm, overlapping): the static background.
bool lineFoundIn(const ProfileSegment& s, const ProfileAnalysis& analysis) {
  const double d = s.point.x() * s.direction.y() - s.point.y() * s.direction.x();
  for (const ProfileSegment& t : analysis.segments) {
    const double c = std::abs(s.direction.dot(t.direction));
    if (c < std::cos(2.0 * M_PI / 180.0)) continue;
    const double sign = s.direction.dot(t.direction) > 0 ? 1.0 : -1.0;
    const double e = sign * (t.point.x() * t.direction.y() - t.point.y() * t.direction.x());
    if (std::abs(e - d) > 30.0) continue;
    const double a0 = s.direction.dot(s.start_point), a1 = s.direction.dot(s.end_point);
    const double b0 = s.direction.dot(t.start_point), b1 = s.direction.dot(t.end_point);
    if (std::max(std::min(a0, a1), std::min(b0, b1)) < std::min(std::max(a0, a1), std::max(b0, b1)))
      return true;
  }
  return false;
}

/// A board candidate of one point-file scan: a planar patch of the board's size.
struct Candidate {
  Eigen::Vector3d normal, centroid;  ///< laser frame, normal towards the scanner
  double offset = 0;
  const ScanPlane* patch = nullptr;
};

/// The patches that could be the board: no larger than the selection outline (the grid grown
/// by the margin and two more squares) allows, at least two squares long, flat to the noise.
std::vector<Candidate> boardCandidates(const std::vector<ScanPlane>& planes, const BoardSpec& b,
                                       const BoardLaserOptions& o) {
  const double grow = 2 * (o.outline_margin_squares + 2.0) * b.square;
  const double W = (b.cols - 1) * b.square + grow, H = (b.rows - 1) * b.square + grow;
  std::vector<Candidate> out;
  for (const ScanPlane& p : planes) {
    if (p.extent_major > 1.25 * std::hypot(W, H) || p.extent_minor > 1.25 * std::max(W, H) ||
        p.extent_major < 2 * b.square || p.rms > o.plane_distance)
      continue;
    out.push_back({p.normal, p.centroid, p.offset, &p});
    if (out.size() == 8) break;  // the largest eight (planes come largest first)
  }
  return out;
}

/// Rotation R minimising sum |R a_i - b_i|^2 (Kabsch), proper.
Eigen::Matrix3d kabsch(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  Eigen::Matrix3d Hm = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < a.size(); ++i) Hm += a[i] * b[i].transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(Hm, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixV() * D * svd.matrixU().transpose();
}

/// The board patch per view (index into cands[k], or -1) that makes cam_from_laser consistent
/// over the most views: every triple of views and candidates gives a hypothesis (rotation from
/// the three normals, translation from the three offsets), scored by the views it explains;
/// ties by the smaller normalised misfit. The winner is refitted on all its views and
/// rescored. Returns the number of views assigned (0 when no hypothesis explains 3).
int assignBoardPlanes(const std::vector<std::vector<Candidate>>& cands,
                      const std::vector<BoardLaserView>& views, const BoardSpec& board,
                      const BoardLaserOptions& o, std::vector<int>* chosen) {
  const std::size_t V = cands.size();
  std::vector<Eigen::Vector3d> nc(V);
  std::vector<double> dc(V, 0);
  std::vector<int> usable;
  for (std::size_t k = 0; k < V; ++k) {
    if (cands[k].empty()) continue;
    nc[k] = -views[k].plane.normal_in_cam;  // towards the camera, as the candidates' normals
    dc[k] = -views[k].plane.offset;
    usable.push_back(static_cast<int>(k));
  }
  const double tol = o.plane_match_angle_deg * M_PI / 180.0, dist = o.inlier_distance;
  const double margin = o.outline_margin_squares + 2.0;
  // Views explained by (R, t), their candidates and the summed normalised misfit.
  auto score = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t, std::vector<int>* pick) {
    int count = 0;
    double cost = 0;
    pick->assign(V, -1);
    for (int k : usable) {
      double best = 1e300;
      for (std::size_t i = 0; i < cands[k].size(); ++i) {
        const Candidate& c = cands[k][i];
        const double ang = std::acos(std::clamp((R * c.normal).dot(nc[k]), -1.0, 1.0));
        const double off = c.offset - nc[k].dot(t) - dc[k];
        if (ang > tol || std::abs(off) > dist) continue;
        const Eigen::Vector3d q = views[k].cam_from_board.inverse() * (R * c.centroid + t);
        if (!insideOutline(board, margin, q)) continue;
        const double e = (ang / tol) * (ang / tol) + (off / dist) * (off / dist);
        if (e < best) {
          best = e;
          (*pick)[k] = static_cast<int>(i);
        }
      }
      if ((*pick)[k] >= 0) {
        ++count;
        cost += best;
      }
    }
    return std::make_pair(count, cost);
  };
  auto fit = [&](const std::vector<int>& pick, Eigen::Matrix3d* R, Eigen::Vector3d* t) {
    std::vector<Eigen::Vector3d> a, b;
    Eigen::Matrix3d NtN = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Ntr = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < V; ++k) {
      if (pick[k] < 0) continue;
      a.push_back(cands[k][pick[k]].normal);
      b.push_back(nc[k]);
      NtN += nc[k] * nc[k].transpose();
      Ntr += nc[k] * (cands[k][pick[k]].offset - dc[k]);
    }
    *R = kabsch(a, b);
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(NtN);
    // The translation needs three independent board normals (smallest singular value of the
    // stacked unit normals above 0.1, squared here).
    if (svd.singularValues()(2) < 0.01 * std::max<double>(1.0, a.size() / 3.0)) return false;
    *t = NtN.ldlt().solve(Ntr);
    return true;
  };
  int best_count = 0;
  double best_cost = 1e300;
  std::vector<int> best_pick, pick(V, -1), trial;
  for (std::size_t x = 0; x < usable.size(); ++x)
    for (std::size_t y = x + 1; y < usable.size(); ++y)
      for (std::size_t z = y + 1; z < usable.size(); ++z) {
        const int a = usable[x], b = usable[y], c = usable[z];
        for (std::size_t i = 0; i < cands[a].size(); ++i)
          for (std::size_t j = 0; j < cands[b].size(); ++j)
            for (std::size_t l = 0; l < cands[c].size(); ++l) {
              std::fill(pick.begin(), pick.end(), -1);
              pick[a] = static_cast<int>(i);
              pick[b] = static_cast<int>(j);
              pick[c] = static_cast<int>(l);
              Eigen::Matrix3d R;
              Eigen::Vector3d t;
              if (!fit(pick, &R, &t)) continue;
              const auto [count, cost] = score(R, t, &trial);
              if (count > best_count || (count == best_count && cost < best_cost)) {
                best_count = count;
                best_cost = cost;
                best_pick = trial;
              }
            }
      }
  if (best_count < 3) return 0;
  // Refit on every view of the winner, rescore once.
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  if (fit(best_pick, &R, &t)) {
    const auto [count, cost] = score(R, t, &trial);
    (void)cost;
    if (count >= best_count) best_pick = trial;
  }
  *chosen = best_pick;
  return static_cast<int>(std::count_if(best_pick.begin(), best_pick.end(), [](int i) { return i >= 0; }));
}

}  // namespace laser_board_internal

using namespace laser_board_internal;

void BoardLaserOptions::validate() const {
  board.validate();
  detection.validate();
  profile.validate();
  calibration.validate();
  if (!(outline_margin_squares >= 0))
    throw InputError("BoardLaserOptions.outline_margin_squares must be >= 0");
  if (!(inlier_distance > 0)) throw InputError("BoardLaserOptions.inlier_distance must be > 0");
  if (rounds < 1) throw InputError("BoardLaserOptions.rounds must be >= 1");
  if (!(plane_distance > 0)) throw InputError("BoardLaserOptions.plane_distance must be > 0");
  if (!(plane_match_angle_deg > 0 && plane_match_angle_deg < 90))
    throw InputError("BoardLaserOptions.plane_match_angle_deg must be in (0, 90)");
}

bool insideConvexPolygon(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  int sign = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[(i + 1) % poly.size()];
    const double c = (b - a).x() * (p - a).y() - (b - a).y() * (p - a).x();
    const int s = c > 0 ? 1 : (c < 0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

BoardLaserResult calibrateWithBoard(const std::vector<LaserScan>& scans,
                                    const std::vector<std::string>& images, const Camera& intrinsics,
                                    const BoardLaserOptions& options, Progress* progress) {
  options.validate();
  if (scans.size() != images.size())
    throw InputError(std::to_string(scans.size()) + " scans but " + std::to_string(images.size()) +
                     " images: scan k goes with image k");
  const bool have_guess = options.calibration.use_initial_guess;
  const LaserScan* first_point_file = nullptr;
  for (const auto& s : scans)
    if (!s.profile && !first_point_file) first_point_file = &s;
  const BoardSpec& board = options.board;

  BoardLaserResult result;
  DetectionOptions detection = options.detection;
  detection.parallelism = options.parallelism;
  const std::vector<BoardDetection> detections = detectBoards(images, board, detection, progress);
  const std::vector<ViewCalibration> poses = estimateBoardPoses(detections, board, intrinsics, false);
  std::vector<ProfileAnalysis> analyses;
  for (const auto& s : scans)
    analyses.push_back(s.profile ? analyseProfile(*s.profile, options.profile) : ProfileAnalysis{});

  result.views.resize(scans.size());
  for (std::size_t k = 0; k < scans.size(); ++k) {
    BoardLaserView& v = result.views[k];
    v.image = images[k];
    v.scan = scans[k].path;
    if (!detections[k].found) {
      v.failure = "no board in the image (" + detections[k].failure + ")";
      continue;
    }
    v.board_found = true;
    v.cam_from_board = poses[k].cam_from_board;
    v.board_rms_px = poses[k].rms_px;
    v.plane.label = scans[k].name + " / " + detections[k].name;
    v.plane.normal_in_cam = v.cam_from_board.rotation().col(2);
    v.plane.offset = -v.plane.normal_in_cam.dot(v.cam_from_board.translation());
    for (const auto& q : outlineInBoard(board, options.outline_margin_squares))
      v.outline_px.push_back(intrinsics.project(v.cam_from_board * q));
    if (have_guess || !scans[k].profile) continue;  // the guess or the plane assignment
    // First guess of the board's beams: the board moves between poses and the room does
    // not, so the board is the straight segment with the most beams among those whose line
    // is not found in most of the other scans.
    const ProfileSegment* best = nullptr;
    for (const ProfileSegment& s : analyses[k].segments) {
      if (s.length() < 2.0 * board.square || s.inliers < 2 * options.profile.min_segment_points) continue;
      int seen = 0;
      for (std::size_t j = 0; j < scans.size(); ++j)
        if (j != k && lineFoundIn(s, analyses[j])) ++seen;
      if (2 * seen >= static_cast<int>(scans.size()) - 1) continue;
      if (!best || s.inliers > best->inliers) best = &s;
    }
    if (!best) {
      v.failure = "no straight segment in the scan that moves with the board";
      v.board_found = false;
      continue;
    }
    v.beams = best->beams;
  }

  auto collect = [&]() {
    std::vector<PlaneConstraint> cs;
    for (auto& v : result.views) {
      if (!v.board_found || v.beams.size() < 2) continue;
      v.plane.points_in_laser.clear();
      const LaserScan& s = scans[&v - result.views.data()];
      for (int i : v.beams)
        v.plane.points_in_laser.push_back(s.profile ? s.profile->point(i) : s.points_in_laser[i]);
      cs.push_back(v.plane);
    }
    return cs;
  };

  // Point-file scans: planar patches in each (in parallel), then the assignment of patches to
  // views that makes the transform consistent.
  bool assigned = false;
  if (first_point_file) {
    std::vector<std::vector<ScanPlane>> planes(scans.size());
    ScanPlaneOptions popt;
    popt.distance = options.plane_distance;
    popt.cell = board.square;
    parallelFor(0, static_cast<std::int64_t>(scans.size()), options.parallelism, LoopProgress{},
                [&](std::int64_t k) {
                  if (!scans[k].profile && result.views[k].board_found)
                    planes[k] = findScanPlanes(scans[k].points_in_laser, popt);
                });
    std::vector<std::vector<Candidate>> cands(scans.size());
    for (std::size_t k = 0; k < scans.size(); ++k) cands[k] = boardCandidates(planes[k], board, options);
    std::vector<int> chosen;
    result.assigned_views = assignBoardPlanes(cands, result.views, board, options, &chosen);
    int point_views = 0;
    for (std::size_t k = 0; k < scans.size(); ++k)
      if (!scans[k].profile && result.views[k].board_found) ++point_views;
    if (result.assigned_views >= 3) {
      assigned = true;
      for (std::size_t k = 0; k < scans.size(); ++k)
        if (chosen[k] >= 0) result.views[k].beams = cands[k][chosen[k]].patch->points;
      result.board_points_from = "board planes assigned in " + std::to_string(result.assigned_views) +
                                 " of " + std::to_string(point_views) + " point-file scans";
    } else if (!have_guess) {
      throw InputError(first_point_file->path +
                       ": no board plane found consistently over the point-file scans (" +
                       std::to_string(result.assigned_views) + " of " + std::to_string(point_views) +
                       " views agree, at least 3 needed); give an initial guess");
    }
  }
  if (!assigned) result.board_points_from = have_guess ? "guess" : "profile segments";

  LaserCalibrationOptions copt = options.calibration;
  std::vector<PlaneConstraint> cs;
  if (have_guess && !assigned) {
    // Select by the guess from the start.
    result.summary.cam_from_laser = copt.initial_cam_from_laser;
  } else {
    copt.use_initial_guess = false;  // the closed form on the segments' or patches' points
    cs = collect();
    if (cs.size() < 3)
      throw InputError("board constraint: " + std::to_string(cs.size()) + " usable views, at least 3 needed");
    calibrateLaserCamera(cs, copt, &result.summary, progress);
  }
  for (int round = 0; round < options.rounds; ++round) {
    const Eigen::Isometry3d T = result.summary.cam_from_laser;
    for (std::size_t k = 0; k < scans.size(); ++k) {
      BoardLaserView& v = result.views[k];
      if (!v.board_found) continue;
      v.beams.clear();
      const Eigen::Isometry3d board_from_laser = v.cam_from_board.inverse() * T;
      // Beams of a profile, or the points of a point file (`beams` then indexes those).
      const LaserScan& scan = scans[k];
      const int n = scan.profile ? scan.profile->size() : static_cast<int>(scan.points_in_laser.size());
      for (int i = 0; i < n; ++i) {
        if (scan.profile && (scan.profile->ranges[i] < options.profile.min_range ||
                             scan.profile->ranges[i] > options.profile.max_range))
          continue;
        const Eigen::Vector3d q =
            board_from_laser * (scan.profile ? scan.profile->point(i) : scan.points_in_laser[i]);
        // A generous outline for the selection (the board itself is larger than its squares).
        if (std::abs(q.z()) < options.inlier_distance &&
            insideOutline(board, options.outline_margin_squares + 2.0, q))
          v.beams.push_back(i);
      }
    }
    cs = collect();
    if (cs.size() < 3)
      throw InputError("board constraint: " + std::to_string(cs.size()) +
                       " views with laser points on the board, at least 3 needed");
    copt.use_initial_guess = true;
    copt.initial_cam_from_laser = T;
    calibrateLaserCamera(cs, copt, &result.summary, progress);
    if (assigned)
      result.summary.initialisation = "board planes assigned, closed form, then reselected";
    else if (!have_guess)
      result.summary.initialisation = "closed form, then reselected";
  }

  // The check: the board's laser points, projected with the estimate, inside the outline.
  int total = 0, inside = 0;
  std::size_t c = 0;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    BoardLaserView& v = result.views[k];
    if (!v.board_found || v.plane.points_in_laser.empty()) continue;
    ++result.used_views;
    v.projected_inside = 0;
    double ss = 0;
    for (const auto& p : v.plane.points_in_laser) {
      Eigen::Vector2d px;
      const Eigen::Vector3d X = result.summary.cam_from_laser * p;
      if (intrinsics.project(X, &px) && insideConvexPolygon(v.outline_px, px)) ++v.projected_inside;
      const double r = v.plane.normal_in_cam.dot(X) + v.plane.offset;
      ss += r * r;
    }
    v.rms = std::sqrt(ss / v.plane.points_in_laser.size());
    total += static_cast<int>(v.plane.points_in_laser.size());
    inside += v.projected_inside;
    ++c;
  }
  result.fraction_inside = total > 0 ? static_cast<double>(inside) / total : 0.0;
  return result;
}

namespace {

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), f, a, b, c);
  return buf;
}

}  // namespace

std::string BoardLaserResult::checkFailure() const {
  if (!checkFailed()) return {};
  char line[200];
  std::snprintf(line, sizeof line,
                "only %.1f %% of the board's laser points project inside the board outline (at least %.0f %% "
                "expected): the transform is wrong",
                100 * fraction_inside, 100 * kMinFractionInside);
  return line;
}

std::string BoardLaserResult::briefReport() const {
  const LaserCalibrationSummary& s = summary;
  const Eigen::Isometry3d& T = s.cam_from_laser;
  const Eigen::AngleAxisd aa(T.rotation());
  std::string out = std::to_string(used_views) + " of " + std::to_string(views.size()) + " views used, " +
                    std::to_string(s.constraints) + " laser points on the boards; RMS " +
                    fmt("%.2f -> %.2f (max %.2f)", s.initial_rms, s.final_rms, s.max_abs_residual) + ", " +
                    std::to_string(s.iterations) + " iterations, " + toString(s.termination);
  out += "\n  cam_from_laser: rotation " + fmt("%.3f deg", rotationAngleDeg(T.rotation())) + " about " +
         fmt("(%.4f, %.4f, %.4f)", aa.axis().x(), aa.axis().y(), aa.axis().z()) + ", translation " +
         fmt("(%.1f, %.1f, %.1f)", T.translation().x(), T.translation().y(), T.translation().z());
  out += "\n  sigma: rotation " + fmt("%.3f deg", s.rotation_sigma_deg) + ", translation " +
         fmt("%.1f", s.translation_sigma) + "; rcond " + fmt("%.3g", s.rcond);
  if (s.degenerate) out += "\n  DEGENERATE: " + s.degeneracy;
  if (!board_points_from.empty() && board_points_from != "profile segments")
    out += "\n  board points from " + board_points_from;
  out += "\n  " + fmt("%.1f %%", 100 * fraction_inside) +
         " of the board's laser points project inside the board outline";
  for (const auto& v : views)
    if (!v.failure.empty()) out += "\n  " + v.image + ": " + v.failure;
  return out;
}

nlohmann::json BoardLaserResult::toJson() const {
  nlohmann::json j = summary.toJson();
  j["used_views"] = used_views;
  j["fraction_inside"] = fraction_inside;
  j["board_points_from"] = board_points_from;
  j["assigned_views"] = assigned_views;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& v : views) {
    nlohmann::json jv = {
        {"image", v.image}, {"scan", v.scan}, {"used", v.board_found && !v.plane.points_in_laser.empty()}};
    if (!v.failure.empty()) jv["failure"] = v.failure;
    if (v.board_found) {
      jv["board_rms_px"] = v.board_rms_px;
      jv["board_distance"] = std::abs(v.plane.offset);
      jv["laser_points"] = v.plane.points_in_laser.size();
      jv["projected_inside"] = v.projected_inside;
      jv["rms"] = v.rms;
    }
    list.push_back(jv);
  }
  j["views"] = list;
  return j;
}

cv::Mat drawBoardLaserOverlay(const BoardLaserResult& result, const std::vector<LaserScan>& scans,
                              const Camera& intrinsics, int index) {
  const BoardLaserView& v = result.views.at(index);
  cv::Mat img = readImage(v.image, cv::IMREAD_COLOR);
  auto pt = [](const Eigen::Vector2d& p) { return cv::Point(cvRound(p.x() * 16), cvRound(p.y() * 16)); };
  if (v.outline_px.size() == 4)
    for (int i = 0; i < 4; ++i)
      cv::line(img, pt(v.outline_px[i]), pt(v.outline_px[(i + 1) % 4]), cv::Scalar(0, 200, 0), 2, cv::LINE_AA,
               4);
  const LaserScan& s = scans.at(index);
  std::vector<char> on_board(s.profile ? s.profile->size() : s.points_in_laser.size(), 0);
  for (int i : v.beams)
    if (i < static_cast<int>(on_board.size())) on_board[i] = 1;
  const auto& T = result.summary.cam_from_laser;
  auto draw = [&](const Eigen::Vector3d& p, bool board) {
    Eigen::Vector2d px;
    if (intrinsics.project(T * p, &px) && intrinsics.inImage(px))
      cv::circle(img, pt(px), 2 * 16, board ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 220, 255), -1,
                 cv::LINE_AA, 4);
  };
  if (s.profile) {
    for (int i = 0; i < s.profile->size(); ++i)
      if (s.profile->ranges[i] > 0) draw(s.profile->point(i), on_board[i]);
  } else {
    for (std::size_t i = 0; i < s.points_in_laser.size(); ++i) draw(s.points_in_laser[i], on_board[i]);
  }
  return img;
}

}  // namespace vdbscan
