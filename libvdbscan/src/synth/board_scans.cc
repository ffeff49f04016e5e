#include "vdbscan/synth/board_scans.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/io/opencv_calibration.h"
#include "vdbscan/synth/chessboard.h"

namespace vdbscan {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct Box {
  Eigen::Vector3d lo, hi;
};

/// Entry distance of the ray o + s d into the box, or +inf.
double hitBox(const Box& b, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double t0 = 0, t1 = 1e300;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (o[a] < b.lo[a] || o[a] > b.hi[a]) return 1e300;
      continue;
    }
    double s0 = (b.lo[a] - o[a]) / d[a], s1 = (b.hi[a] - o[a]) / d[a];
    if (s0 > s1) std::swap(s0, s1);
    t0 = std::max(t0, s0);
    t1 = std::min(t1, s1);
    if (t0 > t1) return 1e300;
  }
  return t0 > 0 ? t0 : 1e300;
}

/// Exit distance of a ray from inside the box (the room's walls).
double exitBox(const Box& b, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double t = 1e300;
  for (int a = 0; a < 3; ++a) {
    if (d[a] > 1e-15) t = std::min(t, (b.hi[a] - o[a]) / d[a]);
    if (d[a] < -1e-15) t = std::min(t, (b.lo[a] - o[a]) / d[a]);
  }
  return t;
}

Eigen::Vector3d perpendicular(const Eigen::Vector3d& v) {
  const Eigen::Vector3d a = std::abs(v.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return v.cross(a).normalized();
}

}  // namespace

Camera BoardScanOptions::defaultCamera() {
  Eigen::Matrix3d K;
  K << 900, 0, 511.5, 0, 900, 383.5, 0, 0, 1;
  return Camera(K, Eigen::Isometry3d::Identity(), 1024, 768);
}

Eigen::Isometry3d BoardScanOptions::defaultCamFromLaser() {
  Eigen::Matrix3d axes;
  axes.col(0) = Eigen::Vector3d(0, 0, 1);   // laser x: forward
  axes.col(1) = Eigen::Vector3d(-1, 0, 0);  // laser y: left
  axes.col(2) = Eigen::Vector3d(0, -1, 0);  // laser z: up
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(4 * kDeg, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix() * axes;
  T.translation() = Eigen::Vector3d(120, -80, 30);
  return T;
}

void BoardScanOptions::validate() const {
  board.validate();
  if (!(border_squares >= 0)) throw InputError("BoardScanOptions.border_squares must be >= 0");
  if (poses < 1) throw InputError("BoardScanOptions.poses must be >= 1");
  if (!(range_noise >= 0)) throw InputError("BoardScanOptions.range_noise must be >= 0");
  if (!(min_distance > 0 && max_distance >= min_distance))
    throw InputError("BoardScanOptions: need 0 < min_distance <= max_distance");
  if (!(min_tilt_deg >= 0 && max_tilt_deg >= min_tilt_deg && max_tilt_deg < 80))
    throw InputError("BoardScanOptions: need 0 <= min_tilt_deg <= max_tilt_deg < 80");
  if (rays < 2) throw InputError("BoardScanOptions.rays must be >= 2");
  if (!(window_diagonals > 0)) throw InputError("BoardScanOptions.window_diagonals must be > 0");
}

BoardScans simulateBoardScans(const BoardScanOptions& o) {
  o.validate();
  const BoardSpec& b = o.board;
  BoardScans set;
  set.camera = o.camera;
  set.cam_from_laser = o.cam_from_laser;
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);

  const double m = (1.0 + o.border_squares) * b.square;
  const double x0 = -m, x1 = (b.cols - 1) * b.square + m, y0 = -m, y1 = (b.rows - 1) * b.square + m;
  const Eigen::Vector3d grid_centre((b.cols - 1) * b.square / 2, (b.rows - 1) * b.square / 2, 0);
  const double diagonal = std::hypot(x1 - x0, y1 - y0);
  const std::vector<Eigen::Vector3d> plate = {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
  const Eigen::Vector3d laser_origin = o.cam_from_laser.translation();

  const Box room{{-1500, -1200, -500}, {1500, 900, 3000}};
  const std::vector<Box> boxes = {{{-700, 500, 1100}, {-350, 900, 1500}},
                                  {{300, 300, 1700}, {700, 900, 2100}}};

  ChessboardRenderOptions photo = simulatedPhotoOptions();
  photo.border_squares = o.border_squares;
  const ChessboardRenderer renderer(b, o.camera, photo);

  for (int k = 0; k < o.poses; ++k) {
    Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
    for (int attempt = 0;; ++attempt) {
      if (attempt > 1000) throw InputError("BoardScanOptions: no board pose fits in the image");
      const double dist = o.min_distance + (o.max_distance - o.min_distance) * uni(rng);
      const Eigen::Vector3d c =
          dist * Eigen::Vector3d(0.3 * (uni(rng) - 0.5), 0.3 * (uni(rng) - 0.5), 1.0).normalized();
      const Eigen::Vector3d v = c.normalized();
      const Eigen::Vector3d e1 = perpendicular(v), e2 = v.cross(e1);
      const double phi = 2 * M_PI * uni(rng);
      const double tilt = (o.min_tilt_deg + (o.max_tilt_deg - o.min_tilt_deg) * uni(rng)) * kDeg;
      const Eigen::Vector3d z =
          o.parallel ? Eigen::Vector3d(Eigen::AngleAxisd(o.min_tilt_deg * kDeg, Eigen::Vector3d::UnitX()) *
                                       Eigen::Vector3d::UnitZ())
                     : Eigen::Vector3d(Eigen::AngleAxisd(tilt, std::cos(phi) * e1 + std::sin(phi) * e2) * v);
      Eigen::Vector3d x = (Eigen::Vector3d::UnitX() - z * z.x()).normalized();
      x = Eigen::AngleAxisd((uni(rng) - 0.5) * 40 * kDeg, z) * x;
      Eigen::Matrix3d R;
      R.col(0) = x;
      R.col(1) = z.cross(x);
      R.col(2) = z;
      cam_from_board.linear() = R;
      cam_from_board.translation() = c - R * grid_centre;
      bool ok = (cam_from_board.inverse() * laser_origin).z() < -100;
      for (const auto& q : plate) {
        Eigen::Vector2d px;
        ok = ok && o.camera.project(cam_from_board * q, &px) && px.x() > 10 && px.y() > 10 &&
             px.x() < o.camera.width() - 11 && px.y() < o.camera.height() - 11;
      }
      if (ok) break;
    }
    set.cam_from_board.push_back(cam_from_board);
    const Eigen::Isometry3d board_from_cam = cam_from_board.inverse();

    // The scan window around the board centre, seen from the scanner.
    const Eigen::Vector3d centre_in_laser = o.cam_from_laser.inverse() * (cam_from_board * grid_centre);
    const Eigen::Vector3d w = centre_in_laser.normalized(), u = perpendicular(w), vv = w.cross(u);
    const double half = std::atan(o.window_diagonals * diagonal / 2 / centre_in_laser.norm());
    std::vector<Eigen::Vector3d> pts;
    std::vector<int> on_board;
    for (int i = 0; i < o.rays; ++i)
      for (int j = 0; j < o.rays; ++j) {
        const double a = -half + 2 * half * (i + 0.5) / o.rays, bb = -half + 2 * half * (j + 0.5) / o.rays;
        const Eigen::Vector3d dir = (w + std::tan(a) * u + std::tan(bb) * vv).normalized();
        const Eigen::Vector3d d = o.cam_from_laser.linear() * dir;
        double s = 1e300;
        bool board_hit = false;
        if (o.clutter) {
          s = exitBox(room, laser_origin, d);
          for (const Box& box : boxes) s = std::min(s, hitBox(box, laser_origin, d));
        }
        const Eigen::Vector3d ob = board_from_cam * laser_origin, db = board_from_cam.linear() * d;
        if (std::abs(db.z()) > 1e-12) {
          const double t = -ob.z() / db.z();
          const Eigen::Vector3d q = ob + t * db;
          if (t > 0 && t < s && q.x() >= x0 && q.x() <= x1 && q.y() >= y0 && q.y() <= y1) {
            s = t;
            board_hit = true;
          }
        }
        if (!(s < 1e299)) continue;
        const double r = s + o.range_noise * gauss(rng);
        if (board_hit) on_board.push_back(static_cast<int>(pts.size()));
        pts.push_back(r * dir);
      }
    set.scans.push_back(std::move(pts));
    set.board_points.push_back(std::move(on_board));
    set.images.push_back(renderer.render(cam_from_board, o.seed * 1000u + static_cast<std::uint32_t>(k)));
  }
  return set;
}

std::pair<std::vector<std::string>, std::vector<std::string>> writeBoardScans(const BoardScans& set,
                                                                              const BoardScanOptions& options,
                                                                              const std::string& dir) {
  namespace fs = std::filesystem;
  fs::create_directories(dir);
  std::vector<std::string> scans, images;
  nlohmann::json truth;
  auto rows = [](const Eigen::Matrix4d& M) {
    nlohmann::json j = nlohmann::json::array();
    for (int r = 0; r < 4; ++r) j.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
    return j;
  };
  truth["cam_from_laser"] = rows(set.cam_from_laser.matrix());
  truth["cam_from_board"] = nlohmann::json::array();
  for (std::size_t k = 0; k < set.scans.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "scan_%02zu.xyz", k);
    scans.push_back((fs::path(dir) / name).string());
    writePointFile(scans.back(), set.scans[k]);
    std::snprintf(name, sizeof(name), "image_%02zu.png", k);
    images.push_back((fs::path(dir) / name).string());
    writeImage(images.back(), set.images[k]);
    truth["cam_from_board"].push_back(rows(set.cam_from_board[k].matrix()));
  }
  OpenCvCalibration cal;
  cal.camera = set.camera;
  cal.board_width = options.board.cols;
  cal.board_height = options.board.rows;
  cal.square_size = options.board.square;
  writeOpenCvCalibration((fs::path(dir) / "intrinsics.yml").string(), cal);
  truth["board"] = std::to_string(options.board.cols) + "x" + std::to_string(options.board.rows);
  truth["square"] = options.board.square;
  truth["range_noise"] = options.range_noise;
  truth["seed"] = options.seed;
  truth["units"] = "mm";
  writeTextAtomically((fs::path(dir) / "truth.json").string(), truth.dump(2) + "\n");
  return {scans, images};
}

}  // namespace vdbscan
