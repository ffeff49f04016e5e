#include "vdbscan/carve/visual_hull.h"

#include <openvdb/tools/LevelSetUtil.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "vdbscan/carve/silhouette_evidence.h"
#include "vdbscan/carve/support_plane.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/grid_transform.h"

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

CarveVolume volumeFor(const Eigen::AlignedBox3d& box, int resolution, double voxel_size) {
  const openvdb::Vec3d lo(box.min().x(), box.min().y(), box.min().z());
  const openvdb::Vec3d hi(box.max().x(), box.max().y(), box.max().z());
  if (voxel_size > 0) return CarveVolume::fromBoxVoxelSize(lo, hi, voxel_size);
  return CarveVolume::fromBoxVoxelSize(lo, hi, box.sizes().maxCoeff() / resolution);
}

/// The world box of the voxels' cubes of `b` (inclusive index bounds) grown by `pad_voxels`.
Eigen::AlignedBox3d worldBoxOf(const openvdb::math::Transform& xf, const openvdb::CoordBBox& b,
                               double pad_voxels) {
  Eigen::AlignedBox3d box;
  const double p = 0.5 + pad_voxels;
  for (int c = 0; c < 8; ++c) {
    const openvdb::Vec3d idx((c & 1) ? b.max().x() + p : b.min().x() - p,
                             (c & 2) ? b.max().y() + p : b.min().y() - p,
                             (c & 4) ? b.max().z() + p : b.min().z() - p);
    const openvdb::Vec3d w = xf.indexToWorld(idx);
    box.extend(Eigen::Vector3d(w[0], w[1], w[2]));
  }
  return box;
}

/// A cube around the camera centres (four times their spread on each side): where to start
/// looking when the frusta have no common part (an object that leaves some images).
Eigen::AlignedBox3d cameraCube(const CameraSet& cameras) {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& c : cameras) centre += c.center();
  centre /= static_cast<double>(cameras.size());
  double spread = 0;
  for (const auto& c : cameras) spread = std::max(spread, (c.center() - centre).norm());
  const Eigen::Vector3d h = Eigen::Vector3d::Constant(4 * spread);
  return Eigen::AlignedBox3d(centre - h, centre + h);
}

/// Which sides (axis a: 2a low, 2a + 1 high) of `volume` the voxels `kept` reach.
std::array<bool, 6> sidesTouched(const openvdb::CoordBBox& kept, const openvdb::CoordBBox& volume) {
  std::array<bool, 6> t{};
  if (kept.empty()) return t;
  for (int a = 0; a < 3; ++a) {
    t[2 * a] = kept.min()[a] <= volume.min()[a];
    t[2 * a + 1] = kept.max()[a] >= volume.max()[a];
  }
  return t;
}

bool any(const std::array<bool, 6>& t) { return std::find(t.begin(), t.end(), true) != t.end(); }

/// `box` with the touched sides pushed out by `fraction` of its extent.
Eigen::AlignedBox3d pushOut(Eigen::AlignedBox3d box, const std::array<bool, 6>& sides, double fraction) {
  const Eigen::Vector3d d = fraction * box.sizes();
  for (int a = 0; a < 3; ++a) {
    if (sides[2 * a]) box.min()[a] -= d[a];
    if (sides[2 * a + 1]) box.max()[a] += d[a];
  }
  return box;
}

std::string sideNames(const std::array<bool, 6>& sides) {
  static const char* names[6] = {"-x", "+x", "-y", "+y", "-z", "+z"};
  std::string out;
  for (int k = 0; k < 6; ++k) {
    if (!sides[k]) continue;
    if (!out.empty()) out += ", ";
    out += names[k];
  }
  return out;
}

/// The working-volume search (VisualHullOptions::box): coarse conservative hulls, each cut to
/// the voxels at least `min_views` views can see, until the box holds them with a coarse voxel
/// to spare on every side and stops shrinking. `passes` receives the hulls carved, `clipped`
/// whether the last one still touched its box.
Eigen::AlignedBox3d searchWorkingBox(SilhouetteEvidence& evidence, const std::vector<Evidence*>& evidences,
                                     const CameraSet& cameras, const VisualHullOptions& options,
                                     int min_views, int* passes, bool* clipped, Progress* progress) {
  Eigen::AlignedBox3d box;
  if (cameras.size() < 2)
    throw InputError("working box: the frusta of fewer than 2 cameras do not bound a volume; give a box");
  try {
    box = frustumIntersectionBox(cameras);
    const Eigen::Vector3d grow = box.sizes() * options.frustum_growth;
    box.min() -= grow;
    box.max() += grow;
  } catch (const InputError&) {
    box = cameraCube(cameras);
    if (!(box.sizes().minCoeff() > 0)) throw;
  }
  const int views = evidence.viewCount();
  constexpr int kMaxPasses = 16;
  for (int pass = 1; pass <= kMaxPasses; ++pass) {
    *passes = pass;
    CarveOptions coarse;
    coarse.voxel_test = VoxelTest::Footprint;
    coarse.parallelism = options.parallelism;
    const CarveVolume cv = volumeFor(box, options.coarse_resolution, 0);
    const openvdb::BoolGrid::Ptr g = carve(evidences, cv, coarse, nullptr, progress);
    // The coarse voxels enough views can see (any part of their cube in the image).
    openvdb::BoolTree voxels(g->tree());
    voxels.voxelizeActiveTiles();
    std::vector<openvdb::Coord> active;
    active.reserve(static_cast<std::size_t>(voxels.activeVoxelCount()));
    for (auto it = voxels.cbeginValueOn(); it; ++it) active.push_back(it.getCoord());
    std::vector<std::uint8_t> enough(active.size(), 0);
    parallelForChunks(0, static_cast<std::int64_t>(active.size()), 4096, options.parallelism, {progress},
                      [&](std::int64_t lo, std::int64_t hi) {
                        for (std::int64_t i = lo; i < hi; ++i) {
                          const openvdb::CoordBBox one(active[i], active[i]);
                          int seen = 0;
                          for (int v = 0; v < views && seen < min_views; ++v)
                            seen += evidence.reachesImage(v, one);
                          enough[i] = seen >= std::max(1, min_views);
                        }
                      });
    openvdb::CoordBBox kept;
    for (std::size_t i = 0; i < active.size(); ++i)
      if (enough[i]) kept.expand(active[i]);
    if (kept.empty()) {
      throw InputError("visual hull: no part of the silhouettes' cones is seen by at least " +
                       std::to_string(std::max(1, min_views)) + " of the " + std::to_string(views) +
                       " views; check the masks and the cameras, or give a working box");
    }
    const std::array<bool, 6> touched = sidesTouched(kept, cv.index_box);
    Eigen::AlignedBox3d next = worldBoxOf(*cv.transform, kept, 1.0);
    for (int a = 0; a < 3; ++a) {
      if (touched[2 * a]) next.min()[a] = box.min()[a] - 0.5 * box.sizes()[a];
      if (touched[2 * a + 1]) next.max()[a] = box.max()[a] + 0.5 * box.sizes()[a];
    }
    *clipped = any(touched);
    const bool settled = (next.sizes().array() >= 0.8 * box.sizes().array()).all();
    if (!*clipped && settled) return next;
    box = next;
  }
  return box;
}

struct StrayPieces {
  int kept = 0, dropped = 0;
  std::uint64_t dropped_voxels = 0;  ///< in the grid carved
  double dropped_volume = 0;         ///< world units^3
  int most_views = 0;                ///< of a dropped piece
  int best_views = 0;                ///< of the best-seen piece
};

/// Drops the face-connected pieces of `grid` seen by fewer than `fraction` x the views that
/// see the best-seen piece (VisualHullOptions::stray_view_fraction). A view sees a piece when
/// the centre of one of its voxels projects into the image, in front of the camera.
StrayPieces dropStrayPieces(openvdb::BoolGrid& grid, const CameraSet& cameras, double fraction,
                            const Parallelism& parallelism, Progress* progress) {
  StrayPieces out;
  if (grid.activeVoxelCount() == 0) return out;
  std::vector<openvdb::BoolTree::Ptr> pieces;
  openvdb::tools::extractActiveVoxelSegmentMasks(grid.tree(), pieces);  // largest first
  out.kept = static_cast<int>(pieces.size());
  if (pieces.size() < 2 || fraction <= 0) return out;
  // seen[v][p]: view v sees piece p. Each view walks a piece's active values until one is in
  // its image (no copy of the voxels: the first values of the object settle most views). A
  // tile counts as seen when the rectangle of its corner voxels' pixels meets the image (it
  // may then hold no voxel centre in the image: the safe side, which keeps the piece).
  const openvdb::math::Transform& xf = grid.transform();
  auto toPixel = [&xf](const Camera& cam, const openvdb::Coord& c, Eigen::Vector2d* px) {
    const openvdb::Vec3d w = xf.indexToWorld(c);
    return cam.project(Eigen::Vector3d(w[0], w[1], w[2]), px);
  };
  auto sees = [&](const Camera& cam, const openvdb::BoolTree& piece) {
    for (auto it = piece.cbeginValueOn(); it; ++it) {
      Eigen::Vector2d px;
      if (it.isVoxelValue()) {
        if (toPixel(cam, it.getCoord(), &px) && cam.inImage(px)) return true;
        continue;
      }
      const openvdb::CoordBBox b = it.getBoundingBox();
      Eigen::AlignedBox2d rect;
      int front = 0;
      for (int c = 0; c < 8; ++c) {
        const openvdb::Coord k((c & 1) ? b.max().x() : b.min().x(), (c & 2) ? b.max().y() : b.min().y(),
                               (c & 4) ? b.max().z() : b.min().z());
        if (toPixel(cam, k, &px)) {
          ++front;
          rect.extend(px);
        }
      }
      if (front == 0) continue;    // wholly behind the camera
      if (front < 8) return true;  // straddles the camera plane: part of it may be anywhere in view
      const Eigen::AlignedBox2d image(Eigen::Vector2d(-0.5, -0.5),
                                      Eigen::Vector2d(cam.width() - 0.5, cam.height() - 0.5));
      if (rect.intersects(image)) return true;
    }
    return false;
  };
  std::vector<std::vector<std::uint8_t>> seen(cameras.size(), std::vector<std::uint8_t>(pieces.size(), 0));
  parallelFor(0, static_cast<std::int64_t>(cameras.size()), parallelism, {progress}, [&](std::int64_t v) {
    for (std::size_t p = 0; p < pieces.size(); ++p) seen[v][p] = sees(cameras[v], *pieces[p]);
  });
  std::vector<int> views(pieces.size(), 0);
  for (const auto& row : seen)
    for (std::size_t p = 0; p < pieces.size(); ++p) views[p] += row[p];
  out.best_views = *std::max_element(views.begin(), views.end());
  openvdb::BoolTree dropped(false);
  for (std::size_t p = 0; p < pieces.size(); ++p) {
    if (views[p] >= fraction * out.best_views) continue;
    dropped.topologyUnion(*pieces[p]);
    ++out.dropped;
    out.most_views = std::max(out.most_views, views[p]);
  }
  if (out.dropped > 0) {
    out.dropped_voxels = static_cast<std::uint64_t>(dropped.activeVoxelCount());
    const openvdb::Vec3d vs = xf.voxelSize();
    out.dropped_volume = static_cast<double>(out.dropped_voxels) * vs[0] * vs[1] * vs[2];
    grid.tree().topologyDifference(dropped);
    grid.tree().prune();
    out.kept -= out.dropped;
  }
  return out;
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
  if (!(min_view_fraction >= 0 && min_view_fraction <= 1)) {
    fail("min view fraction must be in [0, 1], got " + std::to_string(min_view_fraction));
  }
  if (!(stray_view_fraction >= 0 && stray_view_fraction <= 1)) {
    fail("stray view fraction must be in [0, 1], got " + std::to_string(stray_view_fraction));
  }
  if (max_box_growths < 0) fail("max box growths must be >= 0, got " + std::to_string(max_box_growths));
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
  if (stray_pieces > 0) {
    line << "; dropped " << stray_pieces << " stray piece(s) of volume " << stray_volume
         << " seen by at most " << stray_most_views << " of the " << views
         << " views (the object: " << best_piece_views << ")";
  }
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
            {"min_views", min_views},
            {"box_passes", box_passes},
            {"box_growths", box_growths},
            {"touches_box", touches_box},
            {"pieces", pieces},
            {"stray_pieces", stray_pieces},
            {"stray_volume", stray_volume},
            {"stray_most_views", stray_most_views},
            {"best_piece_views", best_piece_views},
            {"warnings", warnings},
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
  const int min_views = std::max(options.carve.min_views,
                                 static_cast<int>(std::ceil(options.min_view_fraction * views - 1e-9)));
  std::vector<std::string> warnings;

  // The support plane (when given) carves beside the silhouettes, in the box search too.
  std::vector<Evidence*> evidences{&evidence};
  std::unique_ptr<SupportPlaneEvidence> support;
  if (options.support_plane) {
    support = std::make_unique<SupportPlaneEvidence>(*options.support_plane);
    evidences.push_back(support.get());
  }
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
  int passes = 0;
  if (box.isEmpty()) {
    source = "cameras";
    bool clipped = false;
    // The search keeps what half the views can see: the far continuations of single
    // silhouette cones, which only a few neighbouring views see, do not inflate the box. A part
    // of the object fewer views see makes the hull touch the box, which then grows (below).
    const int box_views = std::max(min_views, (views + 1) / 2);
    box = searchWorkingBox(evidence, evidences, cameras, options, box_views, &passes, &clipped, progress);
    if (clipped) {
      warnings.push_back(
          "the working-box search did not settle: the coarse hull still reached the box after " +
          std::to_string(passes) + " passes; the object may extend beyond it (give --box)");
    }
  }

  CarveOptions co = options.carve;
  co.min_views = min_views;
  co.parallelism = options.parallelism;
  // Every carve of the hull drops the pieces the views do not agree on, before the box is
  // checked: a stray piece must neither grow the box nor take the resolution from the object.
  StrayPieces strays;
  auto carveHull = [&](const CarveVolume& vol, CarveSummary* sum, StrayPieces* st) {
    openvdb::BoolGrid::Ptr g = carve(evidences, vol, co, sum, progress);
    *st = dropStrayPieces(*g, cameras, options.stray_view_fraction, options.parallelism, progress);
    return g;
  };
  CarveSummary cs;
  CarveVolume volume = volumeFor(box, options.resolution, options.voxel_size);
  openvdb::BoolGrid::Ptr grid = carveHull(volume, &cs, &strays);
  // A hull that reaches a side of its box may have been cut there: push an automatic box's
  // touched sides out and carve again; report a given box.
  int growths = 0;
  std::array<bool, 6> touched = sidesTouched(grid->evalActiveVoxelBoundingBox(), volume.index_box);
  while (any(touched) && source == "cameras" && growths < options.max_box_growths) {
    ++growths;
    box = pushOut(box, touched, 0.5);
    // Keep the voxel size of the first carve: the box grows, the resolution follows.
    const double voxel = volume.transform->voxelSize()[0];
    volume = volumeFor(box, options.resolution, voxel);
    grid = carveHull(volume, &cs, &strays);
    touched = sidesTouched(grid->evalActiveVoxelBoundingBox(), volume.index_box);
  }
  // The search box is padded by a coarse voxel or two: when the resolution sets the voxel
  // size, carve once more in the hull's own bounding box (two voxels to spare), so that the
  // resolution is spent on the object. Kept only if that hull stays clear of its box.
  if (!any(touched) && source == "cameras" && options.voxel_size == 0 && grid->activeVoxelCount() > 0) {
    const Eigen::AlignedBox3d tight = worldBoxOf(*volume.transform, grid->evalActiveVoxelBoundingBox(), 2.0);
    if (tight.sizes().maxCoeff() < 0.97 * box.sizes().maxCoeff()) {
      const CarveVolume v2 = volumeFor(tight, options.resolution, 0);
      CarveSummary cs2;
      StrayPieces st2;
      openvdb::BoolGrid::Ptr g2 = carveHull(v2, &cs2, &st2);
      if (!any(sidesTouched(g2->evalActiveVoxelBoundingBox(), v2.index_box))) {
        box = tight;
        volume = v2;
        grid = g2;
        cs = cs2;
        // The pieces dropped in the larger box stay reported (the tight box holds a subset of
        // them, at most).
        strays.kept = st2.kept;
        strays.dropped = std::max(strays.dropped, st2.dropped);
        strays.dropped_volume = std::max(strays.dropped_volume, st2.dropped_volume);
        strays.most_views = std::max(strays.most_views, st2.most_views);
      }
    }
  }
  if (any(touched)) {
    warnings.push_back("the hull touches the " + source + " working box on its " + sideNames(touched) +
                       " side(s): the object may be cut off there" +
                       (source == "given" ? std::string(" (give a larger --box)")
                                          : " after " + std::to_string(growths) + " growth(s)"));
  }

  if (summary) {
    summary->box = box;
    summary->box_source = source;
    summary->voxel_size = volume.transform->voxelSize();
    summary->resolution = volume.index_box.dim();
    summary->views = views;
    summary->min_views = min_views;
    summary->box_passes = passes;
    summary->box_growths = growths;
    summary->touches_box = any(touched);
    summary->pieces = strays.kept;
    summary->stray_pieces = strays.dropped;
    summary->stray_volume = strays.dropped_volume;
    summary->stray_most_views = strays.most_views;
    summary->best_piece_views = strays.best_views;
    summary->warnings = warnings;
    // The engine counted what it carved; the stray pieces are gone from the grid since.
    cs.kept_voxels = static_cast<std::uint64_t>(grid->activeVoxelCount());
    summary->carve = cs;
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
  const Eigen::Matrix4d A = indexToWorldMatrix(solid.transform());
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
