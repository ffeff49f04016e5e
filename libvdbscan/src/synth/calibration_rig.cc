#include "vdbscan/synth/calibration_rig.h"

#include <cmath>
#include <string>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {

constexpr double kDeg = M_PI / 180.0;

Camera makeIntrinsics(double fx, double fy, double cx, double cy, double k1, double k2, int width,
                      int height) {
  Eigen::Matrix3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  Distortion d;
  d.k1 = k1;
  d.k2 = k2;
  return Camera(K, Eigen::Isometry3d::Identity(), width, height, d);
}

Camera withoutPose(const Camera& c) {
  return Camera(c.K(), Eigen::Isometry3d::Identity(), c.width(), c.height(), c.distortion());
}

// The centre of the inner corners in the board frame (the point the poses are placed by).
Eigen::Vector3d innerCentre(const BoardSpec& board) {
  return Eigen::Vector3d((board.cols - 1) * board.square / 2, (board.rows - 1) * board.square / 2, 0);
}

// A board centred at `centre` (camera frame) with rotation R (camera from board).
Eigen::Isometry3d placeBoard(const Eigen::Matrix3d& R, const Eigen::Vector3d& centre,
                             const BoardSpec& board) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = centre - R * innerCentre(board);
  return T;
}

// Tilt the board normal by `tilt` towards direction `dir` (radians in the image plane) and
// turn it by `spin` about its normal; the board faces the camera (its z away from it).
Eigen::Matrix3d tiltedRotation(double tilt, double dir, double spin) {
  return (Eigen::AngleAxisd(tilt * std::cos(dir), Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(tilt * std::sin(dir), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(spin, Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

void requireInside(const Camera& camera, const Eigen::Isometry3d& pose, const BoardSpec& board,
                   double margin_px, double border_squares, const std::string& what) {
  if (!boardInsideImage(camera, pose, board, margin_px, border_squares))
    throw InputError(what + ": the board is not wholly inside the " + std::to_string(camera.width()) + "x" +
                     std::to_string(camera.height()) + " image (margin " + std::to_string(margin_px) +
                     " px); move it further away or tilt it less");
}

}  // namespace

Camera TurntableCaptureSpec::defaultCamera() {
  return makeIntrinsics(1400, 1396, 1285.3, 956.2, -0.12, 0.09, 2560, 1920);
}

void TurntableCaptureSpec::validate() const {
  if (!(distance > 0)) throw InputError("TurntableCaptureSpec.distance must be > 0");
  if (!(elevation_deg > 0 && elevation_deg < 90))
    throw InputError("TurntableCaptureSpec.elevation_deg must be in (0, 90)");
  if (positions < 1) throw InputError("TurntableCaptureSpec.positions must be >= 1");
  if (tilted_views < 0) throw InputError("TurntableCaptureSpec.tilted_views must be >= 0");
  if (!(tilt_deg >= 0 && tilt_deg < 80)) throw InputError("TurntableCaptureSpec.tilt_deg must be in [0, 80)");
  if (!(tilted_distance > 0)) throw InputError("TurntableCaptureSpec.tilted_distance must be > 0");
  if (!(tilted_shift >= 0)) throw InputError("TurntableCaptureSpec.tilted_shift must be >= 0");
  if (!(border_squares >= 0)) throw InputError("TurntableCaptureSpec.border_squares must be >= 0");
}

TurntableCapture makeTurntableCapture(const TurntableCaptureSpec& spec, const BoardSpec& board,
                                      double margin_px) {
  spec.validate();
  board.validate();
  TurntableCapture c;
  c.camera = withoutPose(spec.camera);
  c.positions = spec.positions;
  const double elev = spec.elevation_deg * kDeg;
  const Eigen::Vector3d eye(0, -spec.distance * std::cos(elev), spec.distance * std::sin(elev));
  c.cam_from_table = Camera::lookAt(eye, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), c.camera.K(),
                                    c.camera.width(), c.camera.height())
                         .camFromWorld();
  // The board lies face up on the table: its z axis points down into the table, away from
  // the camera; its centre is board_offset from the axis.
  Eigen::Isometry3d centre = Eigen::Isometry3d::Identity();
  centre.translation() = -innerCentre(board);
  Eigen::Isometry3d face_up = Eigen::Isometry3d::Identity();
  face_up.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  face_up.translation() = Eigen::Vector3d(spec.board_offset, 0, 0);
  for (int i = 0; i < spec.positions; ++i) {
    const double angle = i * 2 * M_PI / spec.positions;
    Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
    turn.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Isometry3d pose = c.cam_from_table * turn * face_up * centre;
    requireInside(c.camera, pose, board, margin_px, spec.border_squares,
                  "turntable position " + std::to_string(i));
    c.cam_from_board.push_back(pose);
    c.angles_rad.push_back(angle);
  }
  for (int k = 0; k < spec.tilted_views; ++k) {
    // Tilt directions go round the circle; the in-plane turn varies so that the board's rows
    // are not always parallel to the image rows; the shift takes the board towards its far
    // (tilted away) side, alternating full and half, so the views cover the image's edges.
    const double dir = (k + 0.5) * 2 * M_PI / spec.tilted_views;
    const double spin = (k % 4) * M_PI / 4 - M_PI / 8;
    const double shift = spec.tilted_shift * (k % 2 ? 0.5 : 1.0);
    const Eigen::Matrix3d R = tiltedRotation(spec.tilt_deg * kDeg, dir, spin);
    const Eigen::Vector3d direction(-shift * std::sin(dir), shift * std::cos(dir), spec.tilted_distance);
    auto at = [&](double scale) { return placeBoard(R, scale * direction, board); };
    requireInside(c.camera, at(1.0), board, margin_px, spec.border_squares,
                  "tilted view " + std::to_string(k));
    if (spec.fill_image) {
      // As a user fills the frame: bring the board closer along its line of sight until it
      // touches the margin (bisection on the distance; 1/256 of it is close enough).
      double inside = 1.0, outside = 0.05;
      for (int it = 0; it < 8; ++it) {
        const double mid = 0.5 * (inside + outside);
        (boardInsideImage(c.camera, at(mid), board, margin_px, spec.border_squares) ? inside : outside) = mid;
      }
      c.cam_from_board.push_back(at(inside));
    } else {
      c.cam_from_board.push_back(at(1.0));
    }
  }
  return c;
}

Camera StereoRigSpec::defaultLeft() {
  return makeIntrinsics(1800, 1800 * 0.998, 645.3, 478.2, -0.12, 0.05, 1280, 960);
}
Camera StereoRigSpec::defaultRight() {
  return makeIntrinsics(1750, 1750 * 0.998, 630.1, 490.4, -0.10, 0.05, 1280, 960);
}
Eigen::Isometry3d StereoRigSpec::defaultRightFromLeft() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(8 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(-120, 2, 5);
  return T;
}

void StereoRigSpec::validate() const {
  if (pairs < 1) throw InputError("StereoRigSpec.pairs must be >= 1");
  if (!(board_centre_in_left.z() > 0)) throw InputError("StereoRigSpec.board_centre_in_left must have z > 0");
  if (!(tilt_deg >= 0 && tilt_deg < 80)) throw InputError("StereoRigSpec.tilt_deg must be in [0, 80)");
  if (!(border_squares >= 0)) throw InputError("StereoRigSpec.border_squares must be >= 0");
}

StereoRig makeStereoRig(const StereoRigSpec& spec, const BoardSpec& board, double margin_px) {
  spec.validate();
  board.validate();
  StereoRig rig;
  rig.left = withoutPose(spec.left);
  rig.right = withoutPose(spec.right);
  rig.right_from_left = spec.right_from_left;
  for (int i = 0; i < spec.pairs; ++i) {
    const double dir = i * 2 * M_PI / spec.pairs;
    const Eigen::Isometry3d pose =
        placeBoard(tiltedRotation(spec.tilt_deg * kDeg, dir, 0.3 * i), spec.board_centre_in_left, board);
    const std::string pair = "stereo pair " + std::to_string(i);
    requireInside(rig.left, pose, board, margin_px, spec.border_squares, pair + " (left)");
    requireInside(rig.right, rig.right_from_left * pose, board, margin_px, spec.border_squares,
                  pair + " (right)");
    rig.left_from_board.push_back(pose);
  }
  return rig;
}

std::vector<cv::Mat> renderTurntableCapture(const TurntableCapture& capture, const BoardSpec& board,
                                            const ChessboardRenderOptions& options,
                                            std::uint32_t first_seed) {
  const ChessboardRenderer renderer(board, capture.camera, options);
  std::vector<cv::Mat> images;
  for (std::size_t i = 0; i < capture.cam_from_board.size(); ++i)
    images.push_back(renderer.render(capture.cam_from_board[i], first_seed + static_cast<std::uint32_t>(i)));
  return images;
}

StereoImages renderStereoRig(const StereoRig& rig, const BoardSpec& board,
                             const ChessboardRenderOptions& options) {
  const ChessboardRenderer left(board, rig.left, options), right(board, rig.right, options);
  StereoImages images;
  for (std::size_t i = 0; i < rig.left_from_board.size(); ++i) {
    const Eigen::Isometry3d& T = rig.left_from_board[i];
    images.left.push_back(left.render(T, 1 + static_cast<std::uint32_t>(i)));
    images.right.push_back(right.render(rig.right_from_left * T, 100 + static_cast<std::uint32_t>(i)));
  }
  return images;
}

bool boardInsideImage(const Camera& camera, const Eigen::Isometry3d& cam_from_board, const BoardSpec& board,
                      double margin_px, double border_squares) {
  // The printed outline, sampled along its edges: with lens distortion the edges are curves.
  const double s = board.square, m = border_squares * s;
  const double x0 = -s - m, x1 = board.cols * s + m, y0 = -s - m, y1 = board.rows * s + m;
  Camera cam = camera;
  cam.setCamFromWorld(cam_from_board);
  constexpr int kSamples = 16;
  for (int e = 0; e < 4; ++e)
    for (int k = 0; k <= kSamples; ++k) {
      const double t = static_cast<double>(k) / kSamples;
      const Eigen::Vector3d p = e == 0   ? Eigen::Vector3d(x0 + t * (x1 - x0), y0, 0)
                                : e == 1 ? Eigen::Vector3d(x0 + t * (x1 - x0), y1, 0)
                                : e == 2 ? Eigen::Vector3d(x0, y0 + t * (y1 - y0), 0)
                                         : Eigen::Vector3d(x1, y0 + t * (y1 - y0), 0);
      if (!((cam_from_board * p).z() > 0)) return false;
      const Eigen::Vector2d px = cam.project(p);
      if (!(px.x() >= margin_px && px.x() <= camera.width() - 1 - margin_px && px.y() >= margin_px &&
            px.y() <= camera.height() - 1 - margin_px))
        return false;
    }
  return true;
}

}  // namespace vdbscan
