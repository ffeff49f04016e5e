#include "vdbscan/plan/acquire.h"

#include <chrono>
#include <cmath>
#include <random>
#include <sstream>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {

constexpr double kPi = 3.14159265358979323846;

Camera aimedCamera(const Eigen::Vector3d& position, const Eigen::Vector3d& look_at, const AcquireOptions& o) {
  Eigen::Matrix3d K;
  K << o.focal_px, 0, 0.5 * (o.width - 1), 0, o.focal_px, 0.5 * (o.height - 1), 0, 0, 1;
  const Eigen::Vector3d axis = (look_at - position).normalized();
  const Eigen::Vector3d up = std::abs(axis.z()) > 0.999 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
  return Camera::lookAt(position, look_at, up, K, o.width, o.height);
}

// Whether `scan` reads the patch: inside the image and the reading at its pixel is not in front
// of it (the sensor sees the patch, or through it: also no return when no return means free).
bool reads(const DepthImage& scan, const Eigen::Vector3d& point, double tolerance, bool no_return_free) {
  Eigen::Vector2d px;
  if (!scan.camera.project(point, &px)) return false;
  const int i = static_cast<int>(std::lround(px.x())), j = static_cast<int>(std::lround(px.y()));
  if (i < 0 || j < 0 || i >= scan.width() || j >= scan.height()) return false;
  const double r = scan.at(i, j);
  const double z = (scan.camera.camFromWorld() * point).z();
  if (r == 0) return no_return_free;
  return r >= z - tolerance;
}

}  // namespace

void AcquireOptions::validate() const {
  if (views < 1) throw InputError("acquire: views must be >= 1, got " + std::to_string(views));
  if (!(stop_occlusion_area >= 0) || !std::isfinite(stop_occlusion_area))
    throw InputError("acquire: stop_occlusion_area must be >= 0");
  if (!(ring_elevation_deg > -90 && ring_elevation_deg < 90))
    throw InputError("acquire: ring_elevation_deg must be in (-90, 90)");
  if (width < 8 || height < 8) throw InputError("acquire: the sensor image must be at least 8 x 8 pixels");
  if (!(focal_px > 0) || !std::isfinite(focal_px)) throw InputError("acquire: focal_px must be > 0");
  if (!(truth_tolerance > 0)) throw InputError("acquire: truth_tolerance must be > 0 voxels");
  for (int a = 0; a < 3; ++a) {
    if (!(fusion.box_min[a] < fusion.box_max[a]))
      throw InputError("acquire: the fusion working box must be given (box_min < box_max)");
  }
  fusion.validate();
  PlanOptions p = plan;
  if (p.placement == Placement::Poses && p.positions.empty()) p.placement = Placement::Sphere;
  p.validate();
}

std::string AcquireSummary::briefReport() const {
  std::ostringstream ss;
  ss << policy << " acquisition: " << steps.size() << " view(s), stopped by " << stopped;
  if (!steps.empty()) {
    ss << "; occlusion area " << steps.back().occlusion_area;
    if (steps.back().imaged_fraction >= 0) ss << ", imaged fraction " << steps.back().imaged_fraction;
  }
  ss << "; " << seconds << " s";
  return ss.str();
}

nlohmann::json AcquireSummary::toJson() const {
  nlohmann::json j;
  j["policy"] = policy;
  j["stopped"] = stopped;
  j["seconds"] = seconds;
  j["steps"] = nlohmann::json::array();
  for (const auto& s : steps) {
    j["steps"].push_back({{"view", s.view},
                          {"position", {s.position.x(), s.position.y(), s.position.z()}},
                          {"predicted_gain", s.predicted_gain},
                          {"measured_gain", s.measured_gain},
                          {"imaged_area", s.imaged_area},
                          {"occlusion_area", s.occlusion_area},
                          {"imaged_fraction", s.imaged_fraction},
                          {"seconds", s.seconds}});
  }
  return j;
}

std::string AcquireSummary::coverageCsv() const {
  std::ostringstream ss;
  ss.precision(10);
  ss << "views,imaged_fraction,occlusion_area,imaged_area,predicted_gain,measured_gain\n";
  for (const auto& s : steps) {
    ss << s.view + 1 << ',' << s.imaged_fraction << ',' << s.occlusion_area << ',' << s.imaged_area << ','
       << s.predicted_gain << ',' << s.measured_gain << '\n';
  }
  return ss.str();
}

double imagedFraction(const std::vector<Eigen::Vector3d>& points, const std::vector<DepthImage>& scans,
                      double tolerance) {
  if (points.empty()) return 0;
  std::size_t seen = 0;
  for (const auto& p : points) {
    for (const auto& s : scans) {
      Eigen::Vector2d px;
      if (!s.camera.project(p, &px)) continue;
      const int i = static_cast<int>(std::lround(px.x())), j = static_cast<int>(std::lround(px.y()));
      if (i < 0 || j < 0 || i >= s.width() || j >= s.height()) continue;
      const double r = s.at(i, j);
      if (r > 0 && std::abs(r - (s.camera.camFromWorld() * p).z()) <= tolerance) {
        ++seen;
        break;
      }
    }
  }
  return double(seen) / double(points.size());
}

AcquireResult acquire(const RangeSensorFn& sensor, const AcquireOptions& options, AcquireSummary* summary,
                      Progress* progress) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  FusionOptions fo = options.fusion;
  fo.parallelism = options.parallelism;
  fo.per_scan_areas = false;
  PlanOptions po = options.plan;
  po.parallelism = options.parallelism;
  const Eigen::Vector3d lo(fo.box_min[0], fo.box_min[1], fo.box_min[2]);
  const Eigen::Vector3d hi(fo.box_max[0], fo.box_max[1], fo.box_max[2]);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = po.radius > 0 ? po.radius : placementRadius(0.5 * (hi - lo).norm(), po.fov_deg);
  const double e0 = options.ring_elevation_deg * kPi / 180;
  auto ringPosition = [&](int k, int n) {
    const double a = 2 * kPi * k / n;
    return Eigen::Vector3d(centre + radius * Eigen::Vector3d(std::cos(e0) * std::cos(a),
                                                             std::cos(e0) * std::sin(a), std::sin(e0)));
  };
  std::mt19937 rng(options.seed);
  std::normal_distribution<double> gauss(0, 1);
  const double emin = po.elevation_min_deg * kPi / 180, emax = po.elevation_max_deg * kPi / 180;

  AcquireSummary s;
  s.policy = toString(options.policy);
  s.stopped = "view-budget";
  AcquireResult out;
  ProgressStage stage(progress, "acquiring views");
  for (int v = 0; v < options.views; ++v) {
    const auto ts = std::chrono::steady_clock::now();
    AcquireStep step;
    step.view = v;
    PlanResult before;
    Eigen::Vector3d look_at = centre;
    if (v == 0) {
      step.position = ringPosition(0, 1);
    } else {
      PlanOptions eval = po;
      eval.views = 1;
      // Patches an earlier scan already read stay unresolved by another look: plan for the rest.
      const double voxel = out.workspace.solid->transform().voxelSize()[0];
      const bool free = fo.range.no_return == NoReturn::Free;
      eval.skip_target = [&](const PlanTarget& t) {
        const Eigen::Vector3d p = t.centroid + 0.75 * voxel * t.normal;
        for (const auto& sc : out.scans) {
          const Eigen::Vector3d c = sc.camera.worldFromCam().translation();
          if (withinImagingConstraints(t, c, c + sc.camera.worldFromCam().linear().col(2), po) &&
              reads(sc, p, voxel, free))
            return true;
        }
        return false;
      };
      if (options.policy == ViewPolicy::Planned) {
        before = planViews(out.workspace, eval);
        if (before.views.empty()) {
          s.stopped = "no-view-gains";
          break;
        }
        step.position = before.views[0].position;
      } else {
        if (options.policy == ViewPolicy::Ring) {
          step.position = ringPosition(v, options.views);
        } else {
          // Uniform on the sphere within the elevation limits, outside the solid.
          auto acc = out.workspace.solid->getConstAccessor();
          for (int tries = 0; tries < 1000; ++tries) {
            Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
            d.normalize();
            const double e = std::asin(std::clamp(d.z(), -1.0, 1.0));
            if (e < emin || e > emax) continue;
            step.position = centre + radius * d;
            const openvdb::Coord ijk = out.workspace.solid->transform().worldToIndexNodeCentered(
                openvdb::Vec3d(step.position.x(), step.position.y(), step.position.z()));
            if (!acc.isValueOn(ijk)) break;
          }
        }
        eval.placement = Placement::Poses;
        eval.positions = {step.position};
        before = planViews(out.workspace, eval);
      }
      look_at = before.look_at;
      step.predicted_gain = before.views.empty() ? 0.0 : before.views[0].visible_area;
    }
    DepthImage scan = sensor(aimedCamera(step.position, look_at, options));
    if (scan.name.empty()) scan.name = "view_" + std::to_string(v);
    scan.validate();
    if (v > 0) {
      const double voxel = out.workspace.solid->transform().voxelSize()[0];
      step.measured_gain = 0;
      for (const auto& t : before.targets) {
        if (!withinImagingConstraints(t, step.position, look_at, po)) continue;
        if (reads(scan, t.centroid + 0.75 * voxel * t.normal, voxel, fo.range.no_return == NoReturn::Free))
          step.measured_gain += t.area;
      }
    }
    out.scans.push_back(scan);
    FusionSummary fs;
    out.workspace = v == 0 ? fuseScans(out.scans, fo, &fs) : addScans(out.workspace, {scan}, fo, &fs);
    step.imaged_area = fs.imaged_area;
    step.occlusion_area = fs.occlusion_area;
    if (!options.truth_points.empty()) {
      step.imaged_fraction =
          imagedFraction(options.truth_points, out.scans,
                         options.truth_tolerance * out.workspace.solid->transform().voxelSize()[0]);
    }
    step.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    s.steps.push_back(step);
    stage.update(double(v + 1) / options.views);
    if (step.occlusion_area <= options.stop_occlusion_area) {
      s.stopped = "occlusion-threshold";
      break;
    }
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = s;
  return out;
}

}  // namespace vdbscan
