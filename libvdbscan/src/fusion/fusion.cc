#include "vdbscan/fusion/fusion.h"

#include <openvdb/tools/Composite.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <vector>

#include "vdbscan/carve/carving_engine.h"
#include "vdbscan/core/error.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {

namespace {

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Whether a reading counts as a return that marks its voxel (within max_range).
bool isReturn(float d, const RangeEvidenceOptions& o) {
  return d > 0 && (o.max_range <= 0 || d <= o.max_range);
}

/// Marks the voxel of every return of `scan` inside `box` in `hits`.
void addHits(const DepthImage& scan, const RangeEvidenceOptions& o, const openvdb::math::Transform& xform,
             const openvdb::CoordBBox& box, openvdb::BoolTree& hits) {
  openvdb::tree::ValueAccessor<openvdb::BoolTree> acc(hits);
  for (int j = 0; j < scan.height(); ++j) {
    for (int i = 0; i < scan.width(); ++i) {
      const float d = scan.at(i, j);
      if (!isReturn(d, o)) continue;
      const Eigen::Vector3d p = scan.point(i, j, d);
      const openvdb::Coord c = xform.worldToIndexCellCentered(openvdb::Vec3d(p.x(), p.y(), p.z()));
      if (box.isInside(c)) acc.setValueOn(c, true);
    }
  }
}

/// The transform the voxel of a return is found with: `x`'s voxel size and origin rounded to
/// single precision. Every copy of a transform (the carved grid's, the one addScans starts
/// from) moves its voxel size by an ulp or two, so a return lying on a voxel face (the city's
/// walls lie on voxel boundaries) fell on one side in a run and on the other when the same scans
/// were appended to its workspace; the rounded numbers are the same for all copies.
openvdb::math::Transform::Ptr hitTransform(const openvdb::math::Transform& x) {
  auto t = openvdb::math::Transform::createLinearTransform(static_cast<float>(x.voxelSize()[0]));
  const openvdb::Vec3d o = x.indexToWorld(openvdb::Vec3d(0.0));
  t->postTranslate(
      openvdb::Vec3d(static_cast<float>(o[0]), static_cast<float>(o[1]), static_cast<float>(o[2])));
  return t;
}

openvdb::Int32Grid::Ptr buildLabels(const openvdb::BoolGrid& solid, const openvdb::BoolTree& hits,
                                    const openvdb::CoordBBox& box) {
  using openvdb::Int32Grid;
  auto labels = Int32Grid::create(static_cast<std::int32_t>(SpaceLabel::Unknown));
  labels->setTransform(solid.transform().copy());
  labels->setName("labels");
  labels->tree().fill(box, static_cast<std::int32_t>(SpaceLabel::Free), true);
  auto unknown = Int32Grid::create(static_cast<std::int32_t>(SpaceLabel::Unknown));
  unknown->setTree(std::make_shared<openvdb::Int32Tree>(
      solid.tree(), static_cast<std::int32_t>(SpaceLabel::Unknown),
      static_cast<std::int32_t>(SpaceLabel::Unknown), openvdb::TopologyCopy()));
  openvdb::tools::compReplace(*labels, *unknown);
  auto acc = labels->getAccessor();
  openvdb::tree::ValueAccessor<const openvdb::BoolTree> sacc(solid.tree());
  for (auto it = hits.cbeginValueOn(); it; ++it) {
    if (sacc.isValueOn(it.getCoord()))
      acc.setValue(it.getCoord(), static_cast<std::int32_t>(SpaceLabel::Occupied));
  }
  labels->tree().prune();
  return labels;
}

/// The working volume and the state carried from scan to scan.
struct Run {
  openvdb::math::Transform::Ptr transform;
  openvdb::CoordBBox box;
  openvdb::BoolGrid::Ptr solid;  ///< null before the first scan: the whole box
  openvdb::BoolTree::Ptr hits;
  openvdb::Int32Grid::ConstPtr earlier;  ///< labels of an earlier run (addScans), else null
  openvdb::FloatGrid::Ptr tsdf, weight;  ///< with FusionOptions::tsdf
};

void newTsdf(Run& run) {
  run.tsdf = openvdb::FloatGrid::create(1.0f);
  run.tsdf->setName("tsdf");
  run.tsdf->setTransform(run.transform->copy());
  run.weight = openvdb::FloatGrid::create(0.0f);
  run.weight->setName("tsdf_weight");
  run.weight->setTransform(run.transform->copy());
}

FusionResult runScans(Run run, const std::vector<DepthImage>& scans, const FusionOptions& options,
                      FusionSummary* summary, Progress* progress, Clock::time_point t0) {
  FusionSummary s;
  const openvdb::Vec3d vs = run.transform->voxelSize();
  s.voxel_size = vs[0];
  s.box_min = run.transform->indexToWorld(run.box.min().asVec3d() - openvdb::Vec3d(0.5));
  s.box_max = run.transform->indexToWorld(run.box.max().asVec3d() + openvdb::Vec3d(0.5));
  s.volume_voxels = run.box.volume();
  CarveOptions co;
  co.parallelism = options.parallelism;
  std::uint64_t kept = run.solid ? run.solid->activeVoxelCount() : run.box.volume();
  FusionResult result;
  const double tolerance = options.tag_tolerance * vs[0];
  std::vector<const DepthImage*> seen;
  const openvdb::math::Transform::Ptr hit_xform = hitTransform(*run.transform);
  for (const DepthImage& scan : scans) {
    seen.push_back(&scan);
    const auto ts = Clock::now();
    FusionScanReport r;
    r.name = scan.name;
    r.returns = scan.returns();
    if (kept > 0) {
      RangeEvidence evidence({scan}, options.range);
      CarveVolume volume;
      volume.transform = run.transform;
      volume.index_box = run.box;
      if (run.solid) volume.seed = run.solid->treePtr();
      run.solid = carve({&evidence}, volume, co, nullptr, progress);
    }
    addHits(scan, options.range, *hit_xform, run.box, *run.hits);
    if (run.tsdf)
      integrateTsdf(scan, options.range, options.tsdf_truncation * vs[0], *hit_xform, run.box,
                    run.tsdf->tree(), run.weight->tree(), options.parallelism);
    const std::uint64_t now = run.solid ? run.solid->activeVoxelCount() : run.box.volume();
    r.voxels_carved = kept - now;
    r.kept_voxels = kept = now;
    r.seconds = secondsSince(ts);
    if (options.mesh && options.per_scan_areas && &scan != &scans.back()) {
      const Mesh m = meshTaggedSolid(*run.solid, seen, tolerance, options.range, run.earlier,
                                     options.parallelism, progress, run.tsdf.get(), run.weight.get());
      r.imaged_area = taggedArea(m, SurfaceTag::Imaged);
      r.occlusion_area = taggedArea(m, SurfaceTag::Occlusion);
    }
    s.scans.push_back(r);
  }
  run.solid->setName("solid");
  result.solid = run.solid;
  result.tsdf = run.tsdf;
  result.tsdf_weight = run.weight;
  result.labels = buildLabels(*run.solid, *run.hits, run.box);
  for (auto it = result.labels->cbeginValueOn(); it; ++it) {
    const std::uint64_t n = it.getVoxelCount();
    switch (static_cast<SpaceLabel>(*it)) {
      case SpaceLabel::Free:
        s.free_voxels += n;
        break;
      case SpaceLabel::Occupied:
        s.occupied_voxels += n;
        break;
      default:
        s.unknown_voxels += n;
        break;
    }
  }
  if (options.mesh) {
    result.mesh = meshTaggedSolid(*result.solid, seen, tolerance, options.range, run.earlier,
                                  options.parallelism, progress, run.tsdf.get(), run.weight.get());
    s.imaged_area = taggedArea(result.mesh, SurfaceTag::Imaged);
    s.occlusion_area = taggedArea(result.mesh, SurfaceTag::Occlusion);
    s.faces = result.mesh.faceCount();
    if (options.per_scan_areas && !s.scans.empty()) {
      s.scans.back().imaged_area = s.imaged_area;
      s.scans.back().occlusion_area = s.occlusion_area;
    }
  }
  s.seconds = secondsSince(t0);
  if (summary) *summary = std::move(s);
  return result;
}

}  // namespace

void FusionOptions::validate() const {
  if (!(voxel_size >= 0) || !std::isfinite(voxel_size))
    throw InputError("fusion: voxel_size must be >= 0 (0 = from resolution), got " +
                     std::to_string(voxel_size));
  if (resolution < 8 || resolution > 4096)
    throw InputError("fusion: resolution must be in 8..4096, got " + std::to_string(resolution));
  if (!(padding >= 0) || !std::isfinite(padding))
    throw InputError("fusion: padding must be >= 0 voxels, got " + std::to_string(padding));
  if (!(tsdf_truncation >= 1) || !std::isfinite(tsdf_truncation))
    throw InputError("fusion: tsdf_truncation must be >= 1 voxel, got " + std::to_string(tsdf_truncation));
  if (!(tag_tolerance > 0) || !std::isfinite(tag_tolerance))
    throw InputError("fusion: tag_tolerance must be > 0 voxels, got " + std::to_string(tag_tolerance));
  const bool given = box_min[0] <= box_max[0] && box_min[1] <= box_max[1] && box_min[2] <= box_max[2];
  if (given) {
    for (int a = 0; a < 3; ++a) {
      if (!(box_max[a] > box_min[a]))
        throw InputError("fusion: the working box is flat on axis " + std::to_string(a));
    }
  }
  range.validate();
}

nlohmann::json FusionOptions::toJson() const {
  nlohmann::json j;
  j["voxel_size"] = voxel_size;
  j["resolution"] = resolution;
  j["box"] = {box_min[0], box_min[1], box_min[2], box_max[0], box_max[1], box_max[2]};
  j["padding_voxels"] = padding;
  j["tag_tolerance_voxels"] = tag_tolerance;
  j["no_return"] = toString(range.no_return);
  j["max_range"] = range.max_range;
  j["surface_margin"] = range.surface_margin;
  j["tsdf"] = tsdf;
  j["tsdf_truncation_voxels"] = tsdf_truncation;
  j["threads"] = parallelism.threads;
  return j;
}

std::string FusionSummary::briefReport() const {
  std::ostringstream ss;
  ss << "fused " << scans.size() << " scan(s) at voxel " << voxel_size << ": " << free_voxels << " free, "
     << occupied_voxels << " occupied, " << unknown_voxels << " unknown voxels; surface " << imaged_area
     << " imaged, " << occlusion_area << " occlusion (units^2); " << seconds << " s";
  return ss.str();
}

nlohmann::json FusionSummary::toJson() const {
  nlohmann::json j;
  j["voxel_size"] = voxel_size;
  j["box"] = {box_min[0], box_min[1], box_min[2], box_max[0], box_max[1], box_max[2]};
  j["volume_voxels"] = volume_voxels;
  j["free_voxels"] = free_voxels;
  j["occupied_voxels"] = occupied_voxels;
  j["unknown_voxels"] = unknown_voxels;
  j["imaged_area"] = imaged_area;
  j["occlusion_area"] = occlusion_area;
  j["faces"] = faces;
  j["seconds"] = seconds;
  j["scans"] = nlohmann::json::array();
  for (const auto& r : scans) {
    j["scans"].push_back({{"name", r.name},
                          {"seconds", r.seconds},
                          {"returns", r.returns},
                          {"voxels_carved", r.voxels_carved},
                          {"kept_voxels", r.kept_voxels},
                          {"imaged_area", r.imaged_area},
                          {"occlusion_area", r.occlusion_area}});
  }
  return j;
}

FusionResult fuseScans(const std::vector<DepthImage>& scans, const FusionOptions& options,
                       FusionSummary* summary, Progress* progress) {
  const auto t0 = Clock::now();
  options.validate();
  if (scans.empty()) throw InputError("fusion: no scans");
  for (const auto& s : scans) s.validate();
  openvdb::Vec3d lo = options.box_min, hi = options.box_max;
  const bool given = lo[0] <= hi[0] && lo[1] <= hi[1] && lo[2] <= hi[2];
  if (!given) {
    lo = openvdb::Vec3d(1e300);
    hi = openvdb::Vec3d(-1e300);
    for (const auto& s : scans) {
      for (int j = 0; j < s.height(); ++j) {
        for (int i = 0; i < s.width(); ++i) {
          const float d = s.at(i, j);
          if (!isReturn(d, options.range)) continue;
          const Eigen::Vector3d p = s.point(i, j, d);
          for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
          }
        }
      }
    }
    if (lo[0] > hi[0]) throw InputError("fusion: no scan has a return (nothing to bound the working box)");
  }
  double voxel = options.voxel_size;
  if (voxel == 0) {
    const double side = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
    if (!(side > 0)) throw InputError("fusion: the returns span no volume; give a voxel size or a box");
    voxel = side / options.resolution;
  }
  if (!given) {
    lo -= openvdb::Vec3d(options.padding * voxel);
    hi += openvdb::Vec3d(options.padding * voxel);
  }
  const CarveVolume base = CarveVolume::fromBoxVoxelSize(lo, hi, voxel);
  Run run{base.transform, base.index_box, nullptr, std::make_shared<openvdb::BoolTree>(false),
          nullptr,        nullptr,        nullptr};
  if (options.tsdf) newTsdf(run);
  return runScans(std::move(run), scans, options, summary, progress, t0);
}

FusionResult addScans(const FusionResult& previous, const std::vector<DepthImage>& scans,
                      const FusionOptions& options, FusionSummary* summary, Progress* progress) {
  const auto t0 = Clock::now();
  options.validate();
  if (!previous.solid || !previous.labels)
    throw InputError("fusion: adding scans needs the earlier solid and labels");
  if (scans.empty()) throw InputError("fusion: no scans");
  for (const auto& s : scans) s.validate();
  if (!previous.solid->transform().isLinear() || previous.solid->transform() != previous.labels->transform())
    throw InputError("fusion: the solid and the labels differ in transform");
  Run run;
  run.transform = previous.solid->transform().copy();
  run.box = previous.labels->evalActiveVoxelBoundingBox();
  if (run.box.empty()) throw InputError("fusion: the labels grid has no working volume (no active voxel)");
  run.solid = previous.solid->deepCopy();
  run.hits = std::make_shared<openvdb::BoolTree>(false);
  run.earlier = previous.labels;
  if (bool(previous.tsdf) != bool(previous.tsdf_weight))
    throw InputError("fusion: an earlier TSDF needs both its grids, 'tsdf' and 'tsdf_weight'");
  if (options.tsdf) {
    if (previous.tsdf) {
      if (previous.tsdf->transform() != previous.solid->transform() ||
          previous.tsdf_weight->transform() != previous.solid->transform())
        throw InputError("fusion: the TSDF grids and the solid differ in transform");
      run.tsdf = previous.tsdf->deepCopy();
      run.weight = previous.tsdf_weight->deepCopy();
    } else {
      newTsdf(run);
    }
  }
  for (auto it = previous.labels->tree().cbeginValueOn(); it; ++it) {
    if (*it != static_cast<std::int32_t>(SpaceLabel::Occupied)) continue;
    if (it.isVoxelValue()) {
      run.hits->setValueOn(it.getCoord(), true);
    } else {
      run.hits->fill(it.getBoundingBox(), true, true);
    }
  }
  return runScans(std::move(run), scans, options, summary, progress, t0);
}

Mesh meshTaggedSolid(const openvdb::BoolGrid& solid, const std::vector<const DepthImage*>& scans,
                     double tolerance, const RangeEvidenceOptions& range,
                     openvdb::Int32Grid::ConstPtr earlier, const Parallelism& parallelism, Progress* progress,
                     const openvdb::FloatGrid* tsdf, const openvdb::FloatGrid* tsdf_weight) {
  if (!(tolerance > 0)) throw InputError("fusion: the tag tolerance must be > 0");
  const openvdb::FloatGrid::Ptr field = surfaceField(solid, tsdf, tsdf_weight);
  MesherOptions mo;
  mo.iso = 0.5;
  mo.inside_above = true;
  mo.parallelism = parallelism;
  DualMarchingCubes mesher(mo);
  if (earlier) mesher.setLabelGrid(earlier);
  Mesh mesh = mesher.mesh(*field, nullptr, progress);
  const double tol2 = tolerance * tolerance;
  // Line scans project per profile (rangeViews); other scans as they are. A line scan's
  // profiles are searched in blocks of 16 consecutive ones, skipped when no profile of the
  // block can have its slab within the tolerance of the point: for every profile r of the block
  // |y_r(x) - y_first(x)| <= slope |x - x0| + offset (y_r: the signed distance to r's plane).
  struct Span {
    std::size_t first = 0, end = 0;
    bool line = false;
    double slope = 0, offset = 0, reach = 0;
    Eigen::Vector3d x0 = Eigen::Vector3d::Zero();
  };
  std::vector<DepthImage> profiles;
  std::vector<const DepthImage*> views;
  std::vector<Span> spans;
  std::size_t line_profiles = 0;
  for (const DepthImage* s : scans) line_profiles += s->model == RangeModel::Line ? s->height() : 0;
  profiles.reserve(line_profiles);  // stable addresses for `views`
  for (const DepthImage* s : scans) {
    if (s->model != RangeModel::Line) {
      spans.push_back(Span{views.size(), views.size() + 1});
      views.push_back(s);
      continue;
    }
    const std::size_t base = profiles.size();
    for (DepthImage& v : rangeViews(*s)) profiles.push_back(std::move(v));
    Eigen::Vector3d x0 = Eigen::Vector3d::Zero();
    for (std::size_t r = base; r < profiles.size(); ++r) x0 += profiles[r].camera.center() / s->height();
    for (std::size_t b = base; b < profiles.size(); b += 16) {
      Span sp{views.size(), views.size(), true};
      sp.x0 = x0;
      sp.reach = (tolerance + 0.5 * s->fan.pitch) * (1 + 1e-9) + 1e-12;
      const Eigen::Isometry3d& f = profiles[b].camera.camFromWorld();
      for (std::size_t r = b; r < std::min(b + 16, profiles.size()); ++r) {
        const Eigen::Isometry3d& q = profiles[r].camera.camFromWorld();
        const Eigen::Vector3d d = q.linear().row(1).transpose() - f.linear().row(1).transpose();
        sp.slope = std::max(sp.slope, d.norm() * (1 + 1e-9));
        sp.offset =
            std::max(sp.offset, std::abs(d.dot(x0) + q.translation().y() - f.translation().y()) * (1 + 1e-9));
        views.push_back(&profiles[r]);
      }
      sp.end = views.size();
      spans.push_back(sp);
    }
  }
  std::vector<RangeFootprint> footprints;
  footprints.reserve(views.size());
  for (const DepthImage* s : views) footprints.emplace_back(*s);
  // Whether a reading of some scan is a point within the tolerance of `c`: every pixel whose
  // reading can be such a point projects into the footprint of the cube of half-side
  // `tolerance` around `c` (in camera axes), so only that rectangle is searched (at grazing
  // views and where a voxel spans several pixels the nearest reading is not at the pixel of
  // `c` itself).
  auto seenBy = [&](const Eigen::Vector3d& c) {
    for (const Span& sp : spans) {
      if (sp.line) {
        const Eigen::Isometry3d& f = views[sp.first]->camera.camFromWorld();
        if (std::abs(f.linear().row(1).dot(c) + f.translation().y()) - sp.slope * (c - sp.x0).norm() -
                sp.offset >
            sp.reach)
          continue;
      }
      for (std::size_t k = sp.first; k < sp.end; ++k) {
        const DepthImage& s = *views[k];
        const Eigen::Isometry3d& sensor_from_world = s.camera.camFromWorld();
        // A profile of a line scan: only points within its slab (and the tolerance) can match.
        if (sp.line && std::abs(sensor_from_world.linear().row(1).dot(c) +
                                sensor_from_world.translation().y()) > tolerance + 0.5 * s.fan.pitch)
          continue;
        const Eigen::Vector3d cc = sensor_from_world * c;
        Eigen::Vector3d corners[8];
        for (int q = 0; q < 8; ++q)
          corners[q] = cc + tolerance * Eigen::Vector3d(q & 1 ? 1 : -1, q & 2 ? 1 : -1, q & 4 ? 1 : -1);
        const RangeBox b = footprints[k].box(corners);
        if (b.place != RangeBox::Place::InView) continue;
        const PixelRect& r = b.rect;
        if (r.empty()) continue;
        for (int j = std::max(r.j0 - 1, 0); j <= std::min(r.j1 + 1, s.height() - 1); ++j) {
          for (int i = std::max(r.i0 - 1, 0); i <= std::min(r.i1 + 1, s.width() - 1); ++i) {
            const float d = s.at(i, j);
            if (!isReturn(d, range) || d < b.near || d > b.far) continue;
            if ((s.point(i, j, d) - c).squaredNorm() <= tol2) return true;
          }
        }
      }
    }
    return false;
  };
  const auto occupied = static_cast<std::int32_t>(SpaceLabel::Occupied);
  auto tag = [&](bool earlier_occupied, const Eigen::Vector3d& c) {
    return static_cast<std::int32_t>(earlier_occupied || seenBy(c) ? SurfaceTag::Imaged
                                                                   : SurfaceTag::Occlusion);
  };
  const bool have_earlier = earlier != nullptr;
  mesh.triangle_labels.resize(mesh.triangles.size(), 0);
  mesh.quad_labels.resize(mesh.quads.size(), 0);
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const auto& t = mesh.triangles[f];
    const Eigen::Vector3d c = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3.0;
    mesh.triangle_labels[f] = tag(have_earlier && mesh.triangle_labels[f] == occupied, c);
  }
  for (std::size_t f = 0; f < mesh.quads.size(); ++f) {
    const auto& q = mesh.quads[f];
    const Eigen::Vector3d c =
        0.25 * (mesh.vertices[q[0]] + mesh.vertices[q[1]] + mesh.vertices[q[2]] + mesh.vertices[q[3]]);
    mesh.quad_labels[f] = tag(have_earlier && mesh.quad_labels[f] == occupied, c);
  }
  return mesh;
}

openvdb::FloatGrid::Ptr surfaceField(const openvdb::BoolGrid& solid, const openvdb::FloatGrid* tsdf,
                                     const openvdb::FloatGrid* tsdf_weight) {
  if (bool(tsdf) != bool(tsdf_weight)) throw InputError("fusion: a TSDF needs both its grids");
  auto field = openvdb::FloatGrid::create(0.0f);
  field->setTree(std::make_shared<openvdb::FloatTree>(solid.tree(), 0.0f, 1.0f, openvdb::TopologyCopy()));
  field->setTransform(solid.transform().copy());
  if (!tsdf) return field;
  field->tree().voxelizeActiveTiles();
  auto facc = field->getAccessor();
  auto tacc = tsdf->getConstAccessor();
  for (auto it = tsdf_weight->tree().cbeginValueOn(); it; ++it) {
    if (!(*it > 0) || !it.isVoxelValue()) continue;
    const openvdb::Coord c = it.getCoord();
    if (facc.isValueOn(c)) facc.setValue(c, 0.5f - 0.5f * tacc.getValue(c));
  }
  return field;
}

namespace {

/// integrateTsdf for one Pinhole or Stripe image.
void integrateView(const DepthImage& scan, const RangeEvidenceOptions& range, double truncation,
                   const openvdb::math::Transform& xform, const openvdb::CoordBBox& box,
                   openvdb::FloatTree& tsdf, openvdb::FloatTree& weight, const Parallelism& parallelism) {
  const double voxel = xform.voxelSize()[0];
  // The band: the voxels along each return's ray within the truncation of the reading (steps
  // of 0.4 voxel in camera z, at most ~0.55 voxel in space for fields of view below 90 degrees).
  // Rows in chunks of 8, each into its own tree, united in chunk order afterwards.
  const int rows = 8;
  std::vector<openvdb::BoolTree> parts(static_cast<std::size_t>((scan.height() + rows - 1) / rows),
                                       openvdb::BoolTree(false));
  const double step = 0.4 * voxel;
  const int n = static_cast<int>(std::ceil(2 * truncation / step));
  parallelForChunks(
      0, static_cast<std::int64_t>(parts.size()), 1, parallelism, {}, [&](std::int64_t lo, std::int64_t hi) {
        for (std::int64_t part = lo; part < hi; ++part) {
          openvdb::tree::ValueAccessor<openvdb::BoolTree> acc(parts[part]);
          const int j1 = std::min(scan.height(), static_cast<int>(part + 1) * rows);
          for (int j = static_cast<int>(part) * rows; j < j1; ++j) {
            for (int i = 0; i < scan.width(); ++i) {
              const float d = scan.at(i, j);
              if (!isReturn(d, range)) continue;
              const Eigen::Vector3d a = scan.point(i, j, 1.0);
              const Eigen::Vector3d o = scan.point(i, j, 0.0);
              for (int k = 0; k <= n; ++k) {
                const double z = d - truncation + k * (2 * truncation / n);
                if (z <= 0) continue;
                const Eigen::Vector3d p = o + z * (a - o);
                const openvdb::Coord c = xform.worldToIndexCellCentered(openvdb::Vec3d(p.x(), p.y(), p.z()));
                if (box.isInside(c)) acc.setValueOn(c, true);
              }
            }
          }
        }
      });
  openvdb::BoolTree band(false);
  for (const auto& part : parts) band.topologyUnion(part);
  tsdf.topologyUnion(band);
  weight.topologyUnion(band);
  std::vector<const openvdb::BoolTree::LeafNodeType*> leaves;
  leaves.reserve(band.leafCount());
  for (auto it = band.cbeginLeaf(); it; ++it) leaves.push_back(it.getLeaf());
  const float trunc = static_cast<float>(truncation);
  auto depthAt = [&](const Eigen::Vector2d& px, float* out) {
    const int i0 = static_cast<int>(std::floor(px.x())), j0 = static_cast<int>(std::floor(px.y()));
    if (i0 >= 0 && j0 >= 0 && i0 + 1 < scan.width() && j0 + 1 < scan.height()) {
      const float d00 = scan.at(i0, j0), d10 = scan.at(i0 + 1, j0), d01 = scan.at(i0, j0 + 1),
                  d11 = scan.at(i0 + 1, j0 + 1);
      if (isReturn(d00, range) && isReturn(d10, range) && isReturn(d01, range) && isReturn(d11, range) &&
          std::max({d00, d10, d01, d11}) - std::min({d00, d10, d01, d11}) <= trunc) {
        const float fx = static_cast<float>(px.x() - i0), fy = static_cast<float>(px.y() - j0);
        *out = (1 - fy) * ((1 - fx) * d00 + fx * d10) + fy * ((1 - fx) * d01 + fx * d11);
        return true;
      }
    }
    const int i = static_cast<int>(std::floor(px.x() + 0.5)), j = static_cast<int>(std::floor(px.y() + 0.5));
    if (i < 0 || j < 0 || i >= scan.width() || j >= scan.height()) return false;
    const float d = scan.at(i, j);
    if (!isReturn(d, range)) return false;
    *out = d;
    return true;
  };
  parallelForChunks(0, static_cast<std::int64_t>(leaves.size()), 64, parallelism, {},
                    [&](std::int64_t lo, std::int64_t hi) {
                      for (std::int64_t l = lo; l < hi; ++l) {
                        const auto* b = leaves[l];
                        auto* tl = tsdf.probeLeaf(b->origin());
                        auto* wl = weight.probeLeaf(b->origin());
                        if (!tl || !wl) continue;
                        for (auto v = b->cbeginValueOn(); v; ++v) {
                          const openvdb::Coord c = v.getCoord();
                          const openvdb::Vec3d w = xform.indexToWorld(c);
                          const Eigen::Vector3d pw(w[0], w[1], w[2]);
                          Eigen::Vector2d px;
                          double z = 0;
                          if (!scan.project(pw, &px, &z)) continue;
                          float d = 0;
                          if (!depthAt(px, &d)) continue;
                          const float sdf = d - static_cast<float>(z);
                          if (sdf < -trunc) continue;
                          const float t = std::min(1.0f, sdf / trunc);
                          const openvdb::Index n = v.pos();
                          const float w0 = wl->getValue(n);
                          tl->setValueOnly(n, (tl->getValue(n) * w0 + t) / (w0 + 1));
                          wl->setValueOnly(n, w0 + 1);
                        }
                      }
                    });
}

}  // namespace

void integrateTsdf(const DepthImage& scan, const RangeEvidenceOptions& range, double truncation,
                   const openvdb::math::Transform& xform, const openvdb::CoordBBox& box,
                   openvdb::FloatTree& tsdf, openvdb::FloatTree& weight, const Parallelism& parallelism) {
  if (!(truncation > 0)) throw InputError("fusion: the TSDF truncation must be > 0");
  if (scan.model != RangeModel::Line) {
    integrateView(scan, range, truncation, xform, box, tsdf, weight, parallelism);
    return;
  }
  for (const DepthImage& profile : rangeViews(scan))
    integrateView(profile, range, truncation, xform, box, tsdf, weight, parallelism);
}

double taggedArea(const Mesh& mesh, SurfaceTag tag) {
  const auto want = static_cast<std::int32_t>(tag);
  double area = 0;
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    if (f >= mesh.triangle_labels.size() || mesh.triangle_labels[f] != want) continue;
    const auto& t = mesh.triangles[f];
    area +=
        0.5 *
        (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
  }
  for (std::size_t f = 0; f < mesh.quads.size(); ++f) {
    if (f >= mesh.quad_labels.size() || mesh.quad_labels[f] != want) continue;
    for (const auto& t : splitQuad(mesh.vertices, mesh.quads[f])) {
      area +=
          0.5 *
          (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
    }
  }
  return area;
}

}  // namespace vdbscan
