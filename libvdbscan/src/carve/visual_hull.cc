#include "vdbscan/carve/visual_hull.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "index_frame.h"
#include "vdbscan/carve/silhouette_evidence.h"
#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {

using Polygon = std::vector<Eigen::Vector3d>;

/// Clips a convex polyhedron (its faces) by the half-space plane.signedDistance(x) >= 0.
std::vector<Polygon> clipPolyhedron(const std::vector<Polygon>& faces, const Plane& plane) {
  std::vector<Polygon> out;
  Polygon cap;
  for (const Polygon& f : faces) {
    Polygon g;
    for (std::size_t i = 0; i < f.size(); ++i) {
      const Eigen::Vector3d& a = f[i];
      const Eigen::Vector3d& b = f[(i + 1) % f.size()];
      const double da = plane.signedDistance(a), db = plane.signedDistance(b);
      if (da >= 0) g.push_back(a);
      if ((da >= 0) != (db >= 0)) {
        const Eigen::Vector3d x = a + (b - a) * (da / (da - db));
        g.push_back(x);
        cap.push_back(x);
      }
    }
    if (g.size() >= 3) out.push_back(std::move(g));
  }
  if (cap.size() >= 3) {
    // Order the cap's points by angle around their centroid, in the plane.
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : cap) c += p;
    c /= static_cast<double>(cap.size());
    const Eigen::Vector3d n = plane.normal;
    const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    std::sort(cap.begin(), cap.end(), [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      return std::atan2((a - c).dot(e2), (a - c).dot(e1)) < std::atan2((b - c).dot(e2), (b - c).dot(e1));
    });
    out.push_back(std::move(cap));
  }
  return out;
}

Eigen::AlignedBox3d gridWorldBox(const openvdb::BoolGrid& grid, double pad_voxels) {
  const openvdb::CoordBBox b = grid.evalActiveVoxelBoundingBox();
  Eigen::AlignedBox3d box;
  const double p = 0.5 + pad_voxels;
  for (int c = 0; c < 8; ++c) {
    const openvdb::Vec3d idx((c & 1) ? b.max().x() + p : b.min().x() - p,
                             (c & 2) ? b.max().y() + p : b.min().y() - p,
                             (c & 4) ? b.max().z() + p : b.min().z() - p);
    const openvdb::Vec3d w = grid.transform().indexToWorld(idx);
    box.extend(Eigen::Vector3d(w[0], w[1], w[2]));
  }
  return box;
}

CarveVolume volumeFor(const Eigen::AlignedBox3d& box, int resolution, double voxel_size) {
  const openvdb::Vec3d lo(box.min().x(), box.min().y(), box.min().z());
  const openvdb::Vec3d hi(box.max().x(), box.max().y(), box.max().z());
  if (voxel_size > 0) return CarveVolume::fromBoxVoxelSize(lo, hi, voxel_size);
  return CarveVolume::fromBoxVoxelSize(lo, hi, box.sizes().maxCoeff() / resolution);
}

}  // namespace

void VisualHullOptions::validate() const {
  auto fail = [](const std::string& m) { throw InputError("visual hull: " + m); };
  if (voxel_size < 0 || !std::isfinite(voxel_size)) {
    fail("voxel size must be >= 0 (0 = use the resolution), got " + std::to_string(voxel_size));
  }
  if (voxel_size == 0 && (resolution < 1 || resolution > 16384)) {
    fail("resolution must be in [1, 16384], got " + std::to_string(resolution));
  }
  if (!box.isEmpty() && !(box.sizes().minCoeff() > 0)) {
    fail("the working box must have a positive extent on every axis");
  }
  if (!(frustum_growth >= 0)) fail("frustum growth must be >= 0, got " + std::to_string(frustum_growth));
  if (coarse_resolution < 4 || coarse_resolution > 1024) {
    fail("coarse resolution must be in [4, 1024], got " + std::to_string(coarse_resolution));
  }
  try {
    carve.validate();
  } catch (const InputError& e) {
    fail(e.what());
  }
}

std::string VisualHullSummary::briefReport() const {
  std::ostringstream line;
  line << "hull of " << views << " views: " << carve.kept_voxels << " voxels kept of " << carve.volume_voxels
       << " (" << resolution[0] << "x" << resolution[1] << "x" << resolution[2] << ", voxel " << voxel_size[0]
       << "), " << seconds << " s";
  return line.str();
}

nlohmann::json VisualHullSummary::toJson() const {
  nlohmann::json j = carve.toJson();
  j.update({{"views", views},
            {"resolution", {resolution[0], resolution[1], resolution[2]}},
            {"voxel_size", {voxel_size[0], voxel_size[1], voxel_size[2]}},
            {"volume", volume},
            {"box",
             {{box.min().x(), box.min().y(), box.min().z()}, {box.max().x(), box.max().y(), box.max().z()}}},
            {"box_source", box_source},
            {"seconds", seconds}});
  return j;
}

Eigen::AlignedBox3d frustumIntersectionBox(const CameraSet& cameras) {
  if (cameras.size() < 2)
    throw InputError("working box: the frusta of fewer than 2 cameras do not bound a volume; give a box");
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& c : cameras) centre += c.center();
  centre /= static_cast<double>(cameras.size());
  double spread = 0;
  for (const auto& c : cameras) spread = std::max(spread, (c.center() - centre).norm());
  if (!(spread > 0)) throw InputError("working box: all cameras share one centre; give a box");
  const double h = 4 * spread;
  // The closing cube, as six faces.
  std::vector<Polygon> faces;
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      Polygon f;
      const double s1[4] = {-1, 1, 1, -1}, s2[4] = {-1, -1, 1, 1};
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector3d p = centre;
        p[axis] += side ? h : -h;
        p[a1] += s1[k] * h;
        p[a2] += s2[k] * h;
        f.push_back(p);
      }
      faces.push_back(f);
    }
  }
  for (const auto& cam : cameras) {
    for (const Plane& pl : cam.frustumPlanes()) {
      faces = clipPolyhedron(faces, pl);
      if (faces.empty()) throw InputError("working box: the cameras' viewing frusta do not intersect");
    }
  }
  Eigen::AlignedBox3d box;
  for (const auto& f : faces)
    for (const auto& p : f) box.extend(p);
  if (box.isEmpty() || !(box.sizes().minCoeff() > 0))
    throw InputError("working box: the cameras' viewing frusta do not intersect");
  return box;
}

openvdb::BoolGrid::Ptr visualHull(const std::vector<cv::Mat>& masks, const CameraSet& cameras,
                                  const VisualHullOptions& options, VisualHullSummary* summary,
                                  Progress* progress) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  SilhouetteEvidence evidence(masks, cameras);
  const int views = evidence.viewCount();
  // Lenient options gave absurd hulls without a word (issue #23 row 14).
  if (options.carve.min_views > views) {
    throw InputError("visual hull: min_views (--min-views) " + std::to_string(options.carve.min_views) +
                     " is more than the " + std::to_string(views) + " views; no voxel could be kept");
  }
  if (!options.box.isEmpty() && cameras.size() >= 2) {
    Eigen::AlignedBox3d seen;
    try {
      seen = frustumIntersectionBox(cameras);
    } catch (const InputError&) {
      // Cameras that do not bound a volume: the given box is all there is.
    }
    if (!seen.isEmpty()) {
      const double ratio = options.box.diagonal().norm() / seen.diagonal().norm();
      if (!options.box.intersects(seen)) {
        throw InputError(
            "visual hull: the working box (--box) lies outside the cameras' common field of view");
      }
      if (!(ratio <= 1e3)) {
        std::ostringstream os;
        os << "visual hull: the working box (--box) is " << std::setprecision(3) << ratio
           << " times the size of the cameras' common field of view; its voxels would be larger than the "
              "object";
        throw InputError(os.str());
      }
    }
  }

  Eigen::AlignedBox3d box = options.box;
  std::string source = "given";
  if (box.isEmpty()) {
    source = "cameras";
    Eigen::AlignedBox3d f = frustumIntersectionBox(cameras);
    const Eigen::Vector3d grow = f.sizes() * options.frustum_growth;
    f.min() -= grow;
    f.max() += grow;
    CarveOptions coarse;
    coarse.voxel_test = VoxelTest::Footprint;
    coarse.min_views = (views + 1) / 2;
    coarse.parallelism = options.parallelism;
    const CarveVolume cv = volumeFor(f, options.coarse_resolution, 0);
    auto g = carve({&evidence}, cv, coarse, nullptr, progress);
    if (g->activeVoxelCount() == 0) {
      throw InputError(
          "visual hull: the silhouettes' cones have no common part inside the cameras' common field of view");
    }
    box = gridWorldBox(*g, 1.0);
  }

  const CarveVolume volume = volumeFor(box, options.resolution, options.voxel_size);
  CarveOptions co = options.carve;
  co.parallelism = options.parallelism;
  CarveSummary cs;
  auto grid = carve({&evidence}, volume, co, &cs, progress);

  if (summary) {
    summary->carve = cs;
    summary->box = box;
    summary->box_source = source;
    summary->voxel_size = volume.transform->voxelSize();
    summary->resolution = volume.index_box.dim();
    summary->views = views;
    const openvdb::Vec3d vs = summary->voxel_size;
    summary->volume = static_cast<double>(cs.kept_voxels) * vs[0] * vs[1] * vs[2];
    summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return grid;
}

std::vector<cv::Mat> reprojectSolid(const openvdb::BoolGrid& solid, const CameraSet& cameras,
                                    const ReprojectOptions& options, Progress* progress) {
  options.validate();
  const ReprojectMode mode = options.mode;
  const Eigen::Matrix4d A = carve_internal::indexToWorldMatrix(solid.transform());
  const Eigen::Matrix3d Ainv = A.topLeftCorner<3, 3>().inverse();
  // The voxels to draw, as index coordinates.
  openvdb::BoolTree voxels(solid.tree());
  voxels.voxelizeActiveTiles();
  std::vector<openvdb::Coord> draw;
  {
    openvdb::tree::ValueAccessor<const openvdb::BoolTree> acc(voxels);
    for (auto it = voxels.cbeginValueOn(); it; ++it) {
      const openvdb::Coord c = it.getCoord();
      if (mode == ReprojectMode::Centre) {
        draw.push_back(c);
        continue;
      }
      bool boundary = false;
      for (int a = 0; a < 3 && !boundary; ++a) {
        for (int s = -1; s <= 1; s += 2) {
          openvdb::Coord n = c;
          n[a] += s;
          if (!acc.isValueOn(n)) {
            boundary = true;
            break;
          }
        }
      }
      if (boundary) draw.push_back(c);
    }
  }
  std::vector<cv::Mat> out(cameras.size());
  parallelFor(
      0, static_cast<std::int64_t>(cameras.size()), options.parallelism, {progress}, [&](std::int64_t v) {
        const Camera& cam = cameras[v];
        cv::Mat m(cam.height(), cam.width(), CV_8UC1, cv::Scalar(0));
        auto toWorld = [&](double x, double y, double z) {
          return (A.topLeftCorner<3, 3>() * Eigen::Vector3d(x, y, z) + A.block<3, 1>(0, 3)).eval();
        };
        if (mode == ReprojectMode::Centre) {
          for (const auto& c : draw) {
            Eigen::Vector2d px;
            if (!cam.project(toWorld(c.x(), c.y(), c.z()), &px)) continue;
            const double i = std::floor(px.x() + 0.5), j = std::floor(px.y() + 0.5);
            if (i >= 0 && i < cam.width() && j >= 0 && j < cam.height())
              m.at<std::uint8_t>(int(j), int(i)) = 255;
          }
          out[v] = m;
          return;
        }
        // Rays in index space: origin and, per pixel, direction.
        const Eigen::Vector3d o = Ainv * (cam.center() - A.block<3, 1>(0, 3));
        const Eigen::Matrix3d world_from_cam = cam.camFromWorld().linear().transpose();
        const bool pinhole = cam.distortion().isZero();
        const Eigen::Matrix3d B = Ainv * world_from_cam * cam.K().inverse();
        for (const auto& c : draw) {
          double u0 = 1e300, u1 = -1e300, w0 = 1e300, w1 = -1e300;
          bool front = true;
          for (int k = 0; k < 8 && front; ++k) {
            Eigen::Vector2d px;
            front = cam.project(toWorld(c.x() + ((k & 1) ? 0.5 : -0.5), c.y() + ((k & 2) ? 0.5 : -0.5),
                                        c.z() + ((k & 4) ? 0.5 : -0.5)),
                                &px);
            if (!front) break;
            u0 = std::min(u0, px.x());
            u1 = std::max(u1, px.x());
            w0 = std::min(w0, px.y());
            w1 = std::max(w1, px.y());
          }
          if (!front) continue;
          const int i0 = std::max(0, static_cast<int>(std::ceil(std::max(u0, -1.0))));
          const int i1 = std::min(cam.width() - 1, static_cast<int>(std::floor(std::min(u1, 1e9))));
          const int j0 = std::max(0, static_cast<int>(std::ceil(std::max(w0, -1.0))));
          const int j1 = std::min(cam.height() - 1, static_cast<int>(std::floor(std::min(w1, 1e9))));
          const Eigen::Vector3d lo(c.x() - 0.5, c.y() - 0.5, c.z() - 0.5),
              hi(c.x() + 0.5, c.y() + 0.5, c.z() + 0.5);
          for (int j = j0; j <= j1; ++j) {
            std::uint8_t* row = m.ptr<std::uint8_t>(j);
            for (int i = i0; i <= i1; ++i) {
              if (row[i]) continue;
              const Eigen::Vector3d d =
                  pinhole
                      ? (B * Eigen::Vector3d(i, j, 1.0)).eval()
                      : (Ainv * world_from_cam * cam.pixelToCameraDirection(Eigen::Vector2d(i, j))).eval();
              // Slab test of the ray o + t d (t > 0) against the voxel's cube.
              double tmin = 0, tmax = 1e300;
              bool hit = true;
              for (int a = 0; a < 3 && hit; ++a) {
                if (std::abs(d[a]) < 1e-300) {
                  hit = o[a] >= lo[a] && o[a] <= hi[a];
                  continue;
                }
                double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
                if (ta > tb) std::swap(ta, tb);
                tmin = std::max(tmin, ta);
                tmax = std::min(tmax, tb);
                hit = tmin <= tmax;
              }
              if (hit) row[i] = 255;
            }
          }
        }
        out[v] = m;
      });
  return out;
}

double maskIoU(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size()) {
    throw InputError("mask IoU: sizes differ (" + std::to_string(a.cols) + "x" + std::to_string(a.rows) +
                     " vs " + std::to_string(b.cols) + "x" + std::to_string(b.rows) + ")");
  }
  cv::Mat ua = a != 0, ub = b != 0;
  const double inter = cv::countNonZero(ua & ub), uni = cv::countNonZero(ua | ub);
  return uni == 0 ? 1.0 : inter / uni;
}

}  // namespace vdbscan
