#include "vdbscan/synth/line_scene.h"

#include <cmath>
#include <string>

#include "vdbscan/core/error.h"

namespace vdbscan {

LineSceneOptions::LineSceneOptions() {
  // Laser 120 mm left of and 40 mm below the camera, turned 4 degrees about an oblique axis;
  // its scan plane (laser z = 0) is the camera's x-z plane, tilted 5 degrees down.
  Eigen::Matrix3d base;
  base << 1, 0, 0,  //
      0, 0, -1,     //
      0, 1, 0;      // laser x -> camera x, laser y -> camera z (forward), laser z -> camera -y
  const Eigen::Matrix3d tilt =
      Eigen::AngleAxisd(5.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d wobble =
      Eigen::AngleAxisd(4.0 * M_PI / 180.0, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  cam_from_laser.linear() = wobble * tilt * base;
  cam_from_laser.translation() = Eigen::Vector3d(-120.0, 40.0, 15.0);
}

void LineSceneOptions::validate() const {
  if (lines < 1) throw InputError("LineSceneOptions.lines must be >= 1");
  if (!(image_noise_px >= 0)) throw InputError("LineSceneOptions.image_noise_px must be >= 0");
  if (!(range_noise >= 0)) throw InputError("LineSceneOptions.range_noise must be >= 0");
  if (!(focal_px > 0)) throw InputError("LineSceneOptions.focal_px must be > 0");
  if (width < 2 || height < 2) throw InputError("LineSceneOptions: width and height must be >= 2");
}

LineScene simulateLineScene(const LineSceneOptions& o, std::mt19937& rng) {
  o.validate();
  LineScene scene;
  scene.cam_from_laser = o.cam_from_laser;
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Eigen::Matrix3d R = o.cam_from_laser.rotation();
  const Eigen::Vector3d lz = R.col(2);  // laser z (scan-plane normal) in the camera frame
  auto project = [&](const Eigen::Vector3d& X) {
    return Eigen::Vector2d(o.focal_px * X.x() / X.z() + 0.5 * (o.width - 1),
                           o.focal_px * X.y() / X.z() + 0.5 * (o.height - 1));
  };
  auto inside = [&](const Eigen::Vector2d& u) {
    return u.x() >= 0 && u.y() >= 0 && u.x() <= o.width - 1 && u.y() <= o.height - 1;
  };
  const Eigen::Vector3d parallel_dir = (lz + 0.3 * R.col(0)).normalized();
  int guard = 0;
  while (static_cast<int>(scene.constraints.size()) < o.lines) {
    if (++guard > 1000 * o.lines) throw InputError("simulateLineScene: cannot place the lines in the view");
    // A point of the scan plane, 1 to 3 m ahead of the laser, within the laser's 60 degree fan
    // towards the camera's view.
    const double range = 1000.0 + 2000.0 * uni(rng);
    const double angle = (60.0 + 60.0 * uni(rng)) * M_PI / 180.0;
    const Eigen::Vector3d p_laser(range * std::cos(angle), range * std::sin(angle), 0.0);
    const Eigen::Vector3d X = o.cam_from_laser * p_laser;
    if (X.z() < 500.0 || !inside(project(X))) continue;
    // A direction well out of the scan plane (at least 30 degrees), else the crossing is ill defined.
    Eigen::Vector3d d;
    if (o.parallel) {
      d = parallel_dir;
    } else {
      d = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
      if (std::abs(d.dot(lz)) < 0.5) continue;
    }
    const Eigen::Vector3d A = X - 250.0 * d, B = X + 250.0 * d;
    if (A.z() < 300.0 || B.z() < 300.0) continue;
    Eigen::Vector2d a = project(A), b = project(B);
    if (!inside(a) || !inside(b) || (a - b).norm() < 40.0) continue;
    a += o.image_noise_px * Eigen::Vector2d(gauss(rng), gauss(rng));
    b += o.image_noise_px * Eigen::Vector2d(gauss(rng), gauss(rng));
    const Eigen::Vector2d c(0.5 * (o.width - 1), 0.5 * (o.height - 1));
    PlaneConstraint pc = planeThroughCameraCenter((a - c) / o.focal_px, (b - c) / o.focal_px);
    const Eigen::Vector3d p_noisy = p_laser * (1.0 + o.range_noise * gauss(rng) / range);
    pc.points_in_laser.push_back(p_noisy);
    pc.label = "line " + std::to_string(scene.constraints.size());
    scene.constraints.push_back(std::move(pc));
    scene.image_segments.emplace_back(a, b);
  }
  return scene;
}

}  // namespace vdbscan
