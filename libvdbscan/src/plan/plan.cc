#include "vdbscan/plan/plan.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <sstream>
#include <tuple>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/ray_march.h"

namespace vdbscan {

namespace {

constexpr double kPi = 3.14159265358979323846;
double rad(double deg) { return deg * kPi / 180.0; }

// The latitude-longitude direction table: theta from +z in [0, pi), phi in [-pi, pi).
struct DirectionTable {
  int nt = 0, np = 0;
  int cell(const Eigen::Vector3d& u) const {
    const double theta = std::acos(std::clamp(u.z(), -1.0, 1.0));
    const double phi = std::atan2(u.y(), u.x());
    const int i = std::min(nt - 1, static_cast<int>(theta / kPi * nt));
    const int j = std::min(np - 1, std::max(0, static_cast<int>((phi + kPi) / (2 * kPi) * np)));
    return i * np + j;
  }
  Eigen::Vector3d centre(int c) const {
    const int i = c / np, j = c % np;
    const double theta = (i + 0.5) * kPi / nt, phi = -kPi + (j + 0.5) * 2 * kPi / np;
    return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
  }
};

Eigen::Vector3d toEigen(const openvdb::Vec3d& v) { return {v[0], v[1], v[2]}; }

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

void PlanOptions::validate() const {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!(standoff_min >= 0) || !finite(standoff_min))
    throw InputError("plan: standoff_min must be >= 0, got " + std::to_string(standoff_min));
  if (!(standoff_max >= 0) || !finite(standoff_max) || (standoff_max > 0 && standoff_max <= standoff_min))
    throw InputError("plan: standoff_max must be 0 (no limit) or > standoff_min, got " +
                     std::to_string(standoff_max));
  if (!(breakdown_deg > 0 && breakdown_deg < 90))
    throw InputError("plan: breakdown_deg must be in (0, 90), got " + std::to_string(breakdown_deg));
  if (!(fov_deg > 0 && fov_deg < 180))
    throw InputError("plan: fov_deg must be in (0, 180), got " + std::to_string(fov_deg));
  if (candidates < 1) throw InputError("plan: candidates must be >= 1, got " + std::to_string(candidates));
  if (!(radius >= 0) || !finite(radius))
    throw InputError("plan: radius must be >= 0, got " + std::to_string(radius));
  if (!(elevation_min_deg >= -90 && elevation_max_deg <= 90 && elevation_min_deg <= elevation_max_deg))
    throw InputError("plan: elevations must satisfy -90 <= elevation_min_deg <= elevation_max_deg <= 90");
  if (ring_levels < 1) throw InputError("plan: ring_levels must be >= 1, got " + std::to_string(ring_levels));
  if (placement == Placement::Poses && positions.empty())
    throw InputError("plan: placement 'poses' needs at least one position");
  if (placement == Placement::Mask && (!placement_mask || placement_mask->activeVoxelCount() == 0))
    throw InputError("plan: placement 'mask' needs a placement mask grid with active voxels");
  if (placement == Placement::Mask && placement_mask->activeVoxelCount() > 1000000)
    throw InputError("plan: the placement mask has " + std::to_string(placement_mask->activeVoxelCount()) +
                     " active voxels, more than 1,000,000 candidate positions; use a coarser mask");
  if (plan_volume_cells != 0 && (plan_volume_cells < 2 || plan_volume_cells > 512))
    throw InputError("plan: plan_volume_cells must be 0 (none) or in 2..512, got " +
                     std::to_string(plan_volume_cells));
  for (const auto& p : positions) {
    if (!p.allFinite()) throw InputError("plan: a position is not finite");
  }
  if (!(cluster_voxels > 0) || !finite(cluster_voxels))
    throw InputError("plan: cluster_voxels must be > 0, got " + std::to_string(cluster_voxels));
  if (direction_bins < 4 || direction_bins > 1024)
    throw InputError("plan: direction_bins must be in 4..1024, got " + std::to_string(direction_bins));
  if (views < 1) throw InputError("plan: views must be >= 1, got " + std::to_string(views));
  if (!plan_volume_targets.empty() && plan_volume_cells == 0)
    throw InputError("plan: plan_volume_targets needs plan_volume_cells > 0 (a plan volume)");
}

nlohmann::json PlanOptions::toJson() const {
  nlohmann::json j;
  j["standoff_min"] = standoff_min;
  j["standoff_max"] = standoff_max;
  j["breakdown_deg"] = breakdown_deg;
  j["fov_deg"] = fov_deg;
  j["unknown"] = toString(unknown);
  j["placement"] = toString(placement);
  j["candidates"] = candidates;
  j["radius"] = radius;
  j["elevation_deg"] = {elevation_min_deg, elevation_max_deg};
  j["ring_levels"] = ring_levels;
  j["positions"] = positions.size();
  j["cluster_voxels"] = cluster_voxels;
  j["direction_bins"] = direction_bins;
  j["views"] = views;
  j["plan_volume_cells"] = plan_volume_cells;
  j["plan_volume_targets"] = plan_volume_targets;
  j["score"] = toString(score);
  if (placement_mask) j["placement_mask_voxels"] = placement_mask->activeVoxelCount();
  return j;
}

nlohmann::json PlanResult::toJson() const {
  nlohmann::json j;
  j["views"] = nlohmann::json::array();
  for (const auto& v : views) {
    j["views"].push_back({{"rank", v.rank},
                          {"candidate", v.candidate},
                          {"position", vec(v.position)},
                          {"look_at", vec(v.look_at)},
                          {"predicted_gain", v.predicted_gain},
                          {"score", v.score},
                          {"visible_area", v.visible_area},
                          {"targets", v.targets.size()}});
  }
  j["targets"] = nlohmann::json::array();
  for (const auto& t : targets) {
    j["targets"].push_back({{"name", t.name},
                            {"area", t.area},
                            {"centroid", vec(t.centroid)},
                            {"normal", vec(t.normal)},
                            {"faces", t.faces},
                            {"seen_by", t.seen_by}});
  }
  j["unreachable"] = nlohmann::json::array();
  for (int u : unreachable) {
    j["unreachable"].push_back(
        {{"name", targets[u].name}, {"area", targets[u].area}, {"centroid", vec(targets[u].centroid)}});
  }
  return j;
}

std::string PlanSummary::briefReport() const {
  std::ostringstream ss;
  ss << "planned over " << targets << " occlusion patch(es) of area " << target_area << " with " << admissible
     << " of " << candidates << " candidate(s) admissible: gain " << planned_gain << "; " << unreachable
     << " unreachable patch(es) of area " << unreachable_area << " (units^2); " << rays << " rays, "
     << seconds << " s";
  return ss.str();
}

nlohmann::json PlanSummary::toJson() const {
  return {{"targets", targets},
          {"skipped", skipped},
          {"target_area", target_area},
          {"unreachable", unreachable},
          {"unreachable_area", unreachable_area},
          {"candidates", candidates},
          {"admissible", admissible},
          {"planned_gain", planned_gain},
          {"rays", rays},
          {"lookups", lookups},
          {"seconds", seconds},
          {"march_seconds", march_seconds},
          {"score_seconds", score_seconds}};
}

double sampleDensityWeight(const PlanTarget& target, const Eigen::Vector3d& position,
                           double reference_distance) {
  const Eigen::Vector3d w = position - target.centroid;
  const double d2 = w.squaredNorm();
  if (!(d2 > 0)) return 0;
  const double cos_angle = std::max(0.0, w.dot(target.normal) / std::sqrt(d2));
  return cos_angle * reference_distance * reference_distance / d2;
}

double placementRadius(double half_diagonal, double fov_deg) {
  return half_diagonal / std::sin(rad(0.5 * fov_deg));
}

bool withinImagingConstraints(const PlanTarget& target, const Eigen::Vector3d& position,
                              const Eigen::Vector3d& look_at, const PlanOptions& options,
                              Eigen::Vector3d* direction) {
  const Eigen::Vector3d w = position - target.centroid;
  const double dist = w.norm();
  if (!(dist > 0) || dist < options.standoff_min) return false;
  if (options.standoff_max > 0 && dist > options.standoff_max) return false;
  const Eigen::Vector3d u = w / dist;
  if (u.dot(target.normal) < std::cos(rad(options.breakdown_deg))) return false;
  const Eigen::Vector3d axis = look_at - position;
  if (!(axis.norm() > 0) || (-u).dot(axis.normalized()) < std::cos(rad(0.5 * options.fov_deg))) return false;
  if (direction) *direction = u;
  return true;
}

openvdb::BoolGrid::Ptr blockingGrid(const openvdb::BoolGrid& solid, const openvdb::Int32Grid& labels,
                                    UnknownSpace unknown) {
  openvdb::BoolGrid::Ptr out = solid.deepCopy();
  if (unknown == UnknownSpace::Blocks) return out;
  out->tree().voxelizeActiveTiles();
  auto acc = labels.getConstAccessor();
  for (auto it = out->tree().beginValueOn(); it; ++it) {
    if (acc.getValue(it.getCoord()) != static_cast<std::int32_t>(SpaceLabel::Occupied)) it.setValueOff();
  }
  out->tree().prune();
  return out;
}

std::vector<PlanTarget> occlusionTargets(const Mesh& tagged, double cell) {
  struct Acc {
    double area = 0;
    Eigen::Vector3d moment = Eigen::Vector3d::Zero(), area_vector = Eigen::Vector3d::Zero();
    int faces = 0;
  };
  std::map<std::tuple<int, int, int, int>, Acc> cells;  // ordered: deterministic names
  // A face's area and area vector as fusion's taggedArea counts it (quads split by splitQuad).
  auto add = [&](const std::vector<Eigen::Vector3i>& tris) {
    Eigen::Vector3d av = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
    double area = 0;
    for (const auto& tri : tris) {
      const Eigen::Vector3d &a = tagged.vertices[tri[0]], &b = tagged.vertices[tri[1]],
                            &c3 = tagged.vertices[tri[2]];
      const Eigen::Vector3d v = 0.5 * (b - a).cross(c3 - a);
      av += v;
      area += v.norm();
      moment += v.norm() * (a + b + c3) / 3.0;
    }
    if (!(area > 0)) return;
    const Eigen::Vector3d c = moment / area;
    int axis = 0;
    av.cwiseAbs().maxCoeff(&axis);
    const int dir = 2 * axis + (av[axis] < 0 ? 1 : 0);
    const auto key = std::make_tuple(static_cast<int>(std::floor(c.x() / cell)),
                                     static_cast<int>(std::floor(c.y() / cell)),
                                     static_cast<int>(std::floor(c.z() / cell)), dir);
    Acc& a = cells[key];
    a.area += area;
    a.moment += moment;
    a.area_vector += av;
    ++a.faces;
  };
  const int occl = static_cast<int>(SurfaceTag::Occlusion);
  for (std::size_t f = 0; f < tagged.quads.size(); ++f) {
    if (f >= tagged.quad_labels.size() || tagged.quad_labels[f] != occl) continue;
    const auto split = splitQuad(tagged.vertices, tagged.quads[f]);
    add({split[0], split[1]});
  }
  for (std::size_t f = 0; f < tagged.triangles.size(); ++f) {
    if (f >= tagged.triangle_labels.size() || tagged.triangle_labels[f] != occl) continue;
    add({tagged.triangles[f]});
  }
  std::vector<PlanTarget> out;
  for (const auto& [key, a] : cells) {
    PlanTarget t;
    char name[32];
    std::snprintf(name, sizeof name, "target_%03zu", out.size());
    t.name = name;
    t.area = a.area;
    t.centroid = a.moment / a.area;
    const int dir = std::get<3>(key);
    t.normal = a.area_vector.norm() > 1e-12 * a.area
                   ? a.area_vector.normalized()
                   : Eigen::Vector3d::Unit(dir / 2) * (dir % 2 ? -1.0 : 1.0);
    t.faces = a.faces;
    out.push_back(t);
  }
  return out;
}

PlanResult planViews(const FusionResult& workspace, const PlanOptions& options, PlanSummary* summary,
                     Progress* progress) {
  options.validate();
  if (!workspace.solid || !workspace.labels)
    throw InputError("plan: the workspace needs the grids 'solid' and 'labels'");
  const auto t_start = std::chrono::steady_clock::now();
  const openvdb::BoolGrid& solid = *workspace.solid;
  const double voxel = solid.transform().voxelSize()[0];
  const openvdb::CoordBBox ibox = workspace.labels->evalActiveVoxelBoundingBox();
  if (ibox.empty()) throw InputError("plan: the workspace's labels grid has no working volume");
  const Eigen::Vector3d box_lo =
      toEigen(solid.transform().indexToWorld(ibox.min().asVec3d() - openvdb::Vec3d(0.5)));
  const Eigen::Vector3d box_hi =
      toEigen(solid.transform().indexToWorld(ibox.max().asVec3d() + openvdb::Vec3d(0.5)));
  const Eigen::Vector3d centre = 0.5 * (box_lo + box_hi);
  const double half_diag = 0.5 * (box_hi - box_lo).norm();

  ProgressStage stage(progress, "planning views");
  PlanResult result;
  {
    Mesh made;
    const Mesh* tagged = &workspace.mesh;
    if (workspace.mesh.faceCount() == 0) {
      made = meshTaggedSolid(solid, {}, 0.5 * voxel, {}, workspace.labels, options.parallelism);
      tagged = &made;
    }
    result.targets = occlusionTargets(*tagged, options.cluster_voxels * voxel);
  }
  std::size_t skipped = 0;
  if (options.skip_target) {
    std::vector<PlanTarget> kept;
    for (auto& t : result.targets) {
      if (options.skip_target(t)) {
        ++skipped;
      } else {
        kept.push_back(std::move(t));
      }
    }
    result.targets = std::move(kept);
  }

  // Candidates and the placement constraints.
  const double radius = options.radius > 0 ? options.radius : placementRadius(half_diag, options.fov_deg);
  result.look_at = centre;
  result.radius = radius;
  auto onSphere = [&](double elevation, double azimuth) {
    return Eigen::Vector3d(centre + radius * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                                             std::cos(elevation) * std::sin(azimuth),
                                                             std::sin(elevation)));
  };
  const double emin = rad(options.elevation_min_deg), emax = rad(options.elevation_max_deg);
  if (options.placement == Placement::Sphere) {
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    for (int k = 0; k < options.candidates; ++k) {
      const double z = 1.0 - 2.0 * (k + 0.5) / options.candidates;
      const double elevation = std::asin(z);
      if (elevation < emin - 1e-12 || elevation > emax + 1e-12) continue;
      result.candidates.push_back(onSphere(elevation, golden * k));
    }
  } else if (options.placement == Placement::Ring) {
    for (int l = 0; l < options.ring_levels; ++l) {
      const double e = options.ring_levels == 1 ? 0.5 * (emin + emax)
                                                : emin + (emax - emin) * l / (options.ring_levels - 1);
      for (int k = 0; k < options.candidates; ++k)
        result.candidates.push_back(onSphere(e, 2 * kPi * k / options.candidates));
    }
  } else if (options.placement == Placement::Mask) {
    openvdb::BoolGrid::Ptr mask = options.placement_mask->deepCopy();
    mask->tree().voxelizeActiveTiles();
    for (auto it = mask->cbeginValueOn(); it; ++it)
      result.candidates.push_back(toEigen(mask->transform().indexToWorld(it.getCoord())));
  } else {
    result.candidates = options.positions;
  }
  const std::size_t nc = result.candidates.size();
  result.admissible.assign(nc, true);
  {
    auto acc = solid.getConstAccessor();
    for (std::size_t c = 0; c < nc; ++c) {
      const openvdb::Coord ijk = solid.transform().worldToIndexNodeCentered(
          openvdb::Vec3d(result.candidates[c].x(), result.candidates[c].y(), result.candidates[c].z()));
      if (acc.isValueOn(ijk)) result.admissible[c] = false;  // inside the solid
    }
  }

  // Visibility tables: one march per patch and front-facing direction cell.
  const openvdb::BoolGrid::Ptr blocking = blockingGrid(solid, *workspace.labels, options.unknown);
  const RayMarcher marcher(blocking, ibox);
  DirectionTable table{options.direction_bins, 2 * options.direction_bins};
  const int ncell = table.nt * table.np;
  std::vector<Eigen::Vector3d> cell_dirs(ncell);
  for (int c = 0; c < ncell; ++c) cell_dirs[c] = table.centre(c);
  const std::size_t nt = result.targets.size();
  std::vector<std::uint8_t> visible(nt * ncell, 0);
  std::vector<std::uint64_t> rays(nt, 0);
  const double cos_breakdown = std::cos(rad(options.breakdown_deg));
  const double reach = options.standoff_max > 0 ? options.standoff_max : radius + 2 * half_diag;
  const auto t_march = std::chrono::steady_clock::now();
  parallelForChunks(0, static_cast<std::int64_t>(nt), 4, options.parallelism, {progress, 0.0, 0.8},
                    [&](std::int64_t lo, std::int64_t hi) {
                      for (std::int64_t t = lo; t < hi; ++t) {
                        const PlanTarget& tg = result.targets[t];
                        const Eigen::Vector3d start = tg.centroid + 0.75 * voxel * tg.normal;
                        const openvdb::Vec3d o(start.x(), start.y(), start.z());
                        for (int c = 0; c < ncell; ++c) {
                          const Eigen::Vector3d& u = cell_dirs[c];
                          if (u.dot(tg.normal) < cos_breakdown) continue;
                          ++rays[t];
                          const MarchHit h =
                              marcher.marchWorld(o, openvdb::Vec3d(u.x(), u.y(), u.z()), reach);
                          visible[t * ncell + c] = h.hit ? 0 : 1;
                        }
                      }
                    });
  const auto t_score = std::chrono::steady_clock::now();

  // Scoring by lookup: which patches a sensor at `p` sees (imaging constraints, then the
  // direction's entry in the patch's visibility table).
  const auto seenFrom = [&](const Eigen::Vector3d& p, std::vector<int>* seen) {
    for (std::size_t t = 0; t < nt; ++t) {
      Eigen::Vector3d u;
      if (!withinImagingConstraints(result.targets[t], p, centre, options, &u)) continue;
      if (visible[t * ncell + table.cell(u)]) seen->push_back(static_cast<int>(t));
    }
  };
  // What a patch is worth to a sensor at `p`: its area, or with PlanScore::Density its area
  // times the samples per unit area relative to a head-on view from the placement radius.
  const auto worth = [&](int t, const Eigen::Vector3d& p) {
    const PlanTarget& tg = result.targets[t];
    return options.score == PlanScore::Density ? tg.area * sampleDensityWeight(tg, p, radius) : tg.area;
  };
  std::vector<int> volume_targets;
  for (const auto& name : options.plan_volume_targets) {
    const auto it = std::find_if(result.targets.begin(), result.targets.end(),
                                 [&](const PlanTarget& t) { return t.name == name; });
    if (it == result.targets.end())
      throw InputError("plan: plan_volume_targets: no target '" + name + "' (the plan has " +
                       std::to_string(result.targets.size()) + " targets, target_000 ...)");
    volume_targets.push_back(static_cast<int>(it - result.targets.begin()));
  }
  const double score_end = options.plan_volume_cells > 0 ? 0.9 : 1.0;
  std::vector<std::vector<int>> sees(nc);
  parallelForChunks(0, static_cast<std::int64_t>(nc), 16, options.parallelism, {progress, 0.8, score_end},
                    [&](std::int64_t lo, std::int64_t hi) {
                      for (std::int64_t c = lo; c < hi; ++c) {
                        if (result.admissible[c]) seenFrom(result.candidates[c], &sees[c]);
                      }
                    });

  // The plan volume: the same lookup at every cell centre of a cube over the candidates and
  // the working box; one z slice per task, each into its own tree.
  if (options.plan_volume_cells > 0) {
    Eigen::AlignedBox3d region(box_lo, box_hi);
    for (const auto& c : result.candidates) region.extend(c);
    const int n = options.plan_volume_cells;
    const double edge = 1.001 * region.sizes().maxCoeff() / n;
    const Eigen::Vector3d origin = region.center() - Eigen::Vector3d::Constant(0.5 * n * edge);
    openvdb::math::Transform::Ptr xf = openvdb::math::Transform::createLinearTransform(edge);
    xf->postTranslate(
        openvdb::Vec3d(origin.x() + 0.5 * edge, origin.y() + 0.5 * edge, origin.z() + 0.5 * edge));
    // Per z slice: the plan volume's tree, then one per requested target.
    const std::size_t grids = 1 + volume_targets.size();
    std::vector<std::vector<openvdb::FloatGrid::Ptr>> slices(static_cast<std::size_t>(n));
    parallelForChunks(0, n, 1, options.parallelism, {progress, score_end, 1.0},
                      [&](std::int64_t lo, std::int64_t hi) {
                        auto inside = solid.getConstAccessor();
                        std::vector<int> seen;
                        for (std::int64_t k = lo; k < hi; ++k) {
                          std::vector<openvdb::FloatGrid::Ptr>& slice = slices[static_cast<std::size_t>(k)];
                          std::vector<openvdb::FloatGrid::Accessor> acc;
                          for (std::size_t g = 0; g < grids; ++g) {
                            slice.push_back(openvdb::FloatGrid::create(0.0f));
                            acc.push_back(slice.back()->getAccessor());
                          }
                          for (int j = 0; j < n; ++j)
                            for (int i = 0; i < n; ++i) {
                              const openvdb::Coord ijk(i, j, static_cast<int>(k));
                              const openvdb::Vec3d w = xf->indexToWorld(ijk);
                              if (inside.isValueOn(solid.transform().worldToIndexNodeCentered(w))) continue;
                              seen.clear();
                              seenFrom(toEigen(w), &seen);
                              double value = 0;
                              for (int t : seen) value += worth(t, toEigen(w));
                              if (value > 0) acc[0].setValue(ijk, static_cast<float>(value));
                              for (std::size_t g = 1; g < grids; ++g) {
                                const int t = volume_targets[g - 1];
                                if (std::binary_search(seen.begin(), seen.end(), t))
                                  acc[g].setValue(ijk, static_cast<float>(worth(t, toEigen(w))));
                              }
                            }
                        }
                      });
    for (std::size_t g = 0; g < grids; ++g) {
      auto grid = openvdb::FloatGrid::create(0.0f);
      for (auto& sl : slices) grid->tree().merge(sl[g]->tree(), openvdb::MERGE_ACTIVE_STATES);
      grid->setTransform(xf);
      if (g == 0) {
        grid->setName("plan_volume");
        result.plan_volume = grid;
      } else {
        grid->setName("plan_volume_" + result.targets[volume_targets[g - 1]].name);
        result.target_plan_volumes.push_back(grid);
      }
    }
  }
  std::uint64_t admissible = 0;
  for (std::size_t c = 0; c < nc; ++c) {
    if (!result.admissible[c]) continue;
    ++admissible;
    for (int t : sees[c]) ++result.targets[t].seen_by;
  }
  for (std::size_t t = 0; t < nt; ++t) {
    if (result.targets[t].seen_by == 0) result.unreachable.push_back(static_cast<int>(t));
  }

  // Greedy ranking by the worth of the patches no better-ranked view sees; ties to the lower
  // candidate index.
  std::vector<bool> covered(nt, false);
  for (int rank = 1; rank <= options.views; ++rank) {
    int best = -1;
    double best_score = 0, best_gain = 0;
    for (std::size_t c = 0; c < nc; ++c) {
      double score = 0, gain = 0;
      for (int t : sees[c]) {
        if (covered[t]) continue;
        gain += result.targets[t].area;
        score += worth(t, result.candidates[c]);
      }
      if (score > best_score) {
        best_score = score;
        best_gain = gain;
        best = static_cast<int>(c);
      }
    }
    if (best < 0) break;
    PlannedView v;
    v.rank = rank;
    v.candidate = best;
    v.position = result.candidates[best];
    v.look_at = centre;
    v.predicted_gain = best_gain;
    v.score = best_score;
    v.targets = sees[best];
    for (int t : sees[best]) {
      v.visible_area += result.targets[t].area;
      covered[t] = true;
    }
    result.views.push_back(std::move(v));
  }

  if (summary) {
    PlanSummary s;
    s.targets = nt;
    s.skipped = skipped;
    s.candidates = nc;
    s.admissible = admissible;
    for (const auto& t : result.targets) s.target_area += t.area;
    s.unreachable = result.unreachable.size();
    for (int u : result.unreachable) s.unreachable_area += result.targets[u].area;
    for (const auto& v : result.views) s.planned_gain += v.predicted_gain;
    for (auto r : rays) s.rays += r;
    s.lookups = admissible * nt;
    const auto t_end = std::chrono::steady_clock::now();
    s.seconds = std::chrono::duration<double>(t_end - t_start).count();
    s.march_seconds = std::chrono::duration<double>(t_score - t_march).count();
    s.score_seconds = std::chrono::duration<double>(t_end - t_score).count();
    *summary = s;
  }
  return result;
}

}  // namespace vdbscan
