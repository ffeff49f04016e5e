#include "vdbscan/inspect/deviation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/inspect/closest_point.h"

namespace vdbscan {

void VertexClassOptions::validate() const {
  auto ok = [](double v) { return v > 0 && std::isfinite(v); };
  if (!ok(planar_max_deg))
    throw InputError("vertex class option planar_max_deg must be a positive number of degrees");
  if (!ok(edge_min_deg) || edge_min_deg <= planar_max_deg) {
    throw InputError("vertex class option edge_min_deg must be finite and above planar_max_deg");
  }
  if (!ok(corner_min_deg) || corner_min_deg <= edge_min_deg) {
    throw InputError("vertex class option corner_min_deg must be finite and above edge_min_deg");
  }
}

std::vector<VertexClass> classifyVertices(const Mesh& mesh, const VertexClassOptions& options,
                                          std::vector<double>* sums) {
  options.validate();
  std::vector<double> s = dihedralAngleSums(mesh);
  std::vector<VertexClass> out(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    out[i] = s[i] <= options.planar_max_deg  ? VertexClass::Planar
             : s[i] < options.edge_min_deg   ? VertexClass::Curved
             : s[i] < options.corner_min_deg ? VertexClass::Edge
                                             : VertexClass::Corner;
  }
  if (sums) *sums = std::move(s);
  return out;
}

DeviationStats deviationStats(const std::vector<double>& d) {
  DeviationStats s;
  std::vector<double> a;
  a.reserve(d.size());
  double sum = 0, sum2 = 0;
  for (double v : d) {
    if (std::isnan(v)) continue;
    a.push_back(std::abs(v));
    sum += v;
    sum2 += v * v;
    s.max_positive = std::max(s.max_positive, v);
    s.max_negative = std::min(s.max_negative, v);
  }
  s.count = a.size();
  if (a.empty()) return s;
  std::sort(a.begin(), a.end());
  auto rank = [&](double p) {
    return a[static_cast<std::size_t>(std::max(0.0, std::ceil(p * a.size()) - 1))];
  };
  s.median = rank(0.5);
  s.p80 = rank(0.8);
  s.max_abs = a.back();
  s.mean = sum / a.size();
  s.rms = std::sqrt(sum2 / a.size());
  return s;
}

void DeviationOptions::validate() const {
  classes.validate();
  if (!(sample_spacing >= 0) || !std::isfinite(sample_spacing)) {
    throw InputError("deviation option sample_spacing must be >= 0 (0 = the CAD's vertices)");
  }
  if (!(max_distance > 0))
    throw InputError("deviation option max_distance must be positive (infinity = no limit)");
}

std::string DeviationSummary::briefReport() const {
  std::ostringstream s;
  s.precision(4);
  s << "deviation (median, 80 %, max +, max -):";
  auto line = [&](const std::string& name, const DeviationStats& st) {
    s << "\n  " << name << ": " << st.count << " vertices, " << st.median << ", " << st.p80 << ", "
      << st.max_positive << ", " << st.max_negative;
  };
  line("overall", overall);
  for (int c = 0; c < kVertexClassCount; ++c) line(toString(static_cast<VertexClass>(c)), per_class[c]);
  if (missing) s << "\n  " << missing << " vertices with no reconstruction within reach";
  return s.str();
}

namespace {

nlohmann::json statsJson(const DeviationStats& s, std::size_t total) {
  return {{"count", s.count},
          {"share", total ? static_cast<double>(s.count) / total : 0.0},
          {"median", s.median},
          {"p80", s.p80},
          {"max_abs", s.max_abs},
          {"max_positive", s.max_positive},
          {"max_negative", s.max_negative},
          {"mean", s.mean},
          {"rms", s.rms}};
}

}  // namespace

nlohmann::json DeviationSummary::toJson() const {
  nlohmann::json j;
  j["cad_vertices"] = cad_vertices;
  j["missing_vertices"] = missing;
  j["overall"] = statsJson(overall, overall.count);
  for (int c = 0; c < kVertexClassCount; ++c) {
    j["classes"][toString(static_cast<VertexClass>(c))] = statsJson(per_class[c], overall.count);
  }
  j["class_thresholds_deg"] = {{"planar_max", class_options.planar_max_deg},
                               {"edge_min", class_options.edge_min_deg},
                               {"corner_min", class_options.corner_min_deg}};
  j["timings_s"] = {{"tree", seconds_tree}, {"queries", seconds_queries}, {"total", seconds}};
  return j;
}

DeviationResult measureDeviation(const Mesh& reconstruction, const Mesh& cad, const DeviationOptions& options,
                                 DeviationSummary* summary, Progress* progress) {
  const auto t_start = std::chrono::steady_clock::now();
  options.validate();
  cad.validate("CAD mesh");
  if (cad.faceCount() == 0) throw InputError("CAD mesh: no faces");
  DeviationResult r;
  DeviationSummary s;
  if (options.sample_spacing > 0) {
    r.cad = refineMesh(cad, options.sample_spacing);
  } else {
    r.cad.vertices = cad.vertices;
    r.cad.triangles = triangleList(cad);
  }
  r.classes = classifyVertices(r.cad, options.classes, &r.dihedral_sum_deg);
  s.class_options = options.classes;
  const auto normals = angleWeightedNormals(r.cad);
  r.cad.normals.resize(normals.size());
  for (std::size_t i = 0; i < normals.size(); ++i) r.cad.normals[i] = normals[i].cast<float>();

  const auto t0 = std::chrono::steady_clock::now();
  const TriangleTree tree(reconstruction, options.parallelism);
  const auto t1 = std::chrono::steady_clock::now();
  ClosestPointOptions query;
  query.max_distance = options.max_distance;
  query.parallelism = options.parallelism;
  const auto hits = tree.closestAll(r.cad.vertices, query, progress);
  const auto t2 = std::chrono::steady_clock::now();
  s.seconds_tree = std::chrono::duration<double>(t1 - t0).count();
  s.seconds_queries = std::chrono::duration<double>(t2 - t1).count();

  std::vector<char> used(r.cad.vertices.size(), 0);
  for (const auto& t : r.cad.triangles)
    for (int k = 0; k < 3; ++k) used[t[k]] = 1;
  const std::size_t n = r.cad.vertices.size();
  r.signed_distance.assign(n, std::nan(""));
  r.closest_point.assign(n, Eigen::Vector3d::Constant(std::nan("")));
  std::array<std::vector<double>, kVertexClassCount> by_class;
  for (std::size_t i = 0; i < n; ++i) {
    if (!used[i]) continue;
    if (!hits[i].found()) {
      ++s.missing;
      continue;
    }
    const Eigen::Vector3d delta = hits[i].point - r.cad.vertices[i];
    const double d = normals[i].dot(delta) < 0 ? -hits[i].distance : hits[i].distance;
    r.signed_distance[i] = d;
    r.closest_point[i] = hits[i].point;
    by_class[static_cast<int>(r.classes[i])].push_back(d);
  }
  s.cad_vertices = n;
  s.overall = deviationStats(r.signed_distance);
  for (int c = 0; c < kVertexClassCount; ++c) s.per_class[c] = deviationStats(by_class[c]);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (summary) *summary = s;
  return r;
}

Color deviationColor(double d, double range) {
  if (std::isnan(d)) return {128, 128, 128};
  const double t = range > 0 ? std::clamp(d / range, -1.0, 1.0) : 0.0;
  // Blue -> cyan -> green -> yellow -> red, piecewise linear in t.
  static const double stops[5][3] = {{0, 0, 255}, {0, 255, 255}, {0, 200, 0}, {255, 255, 0}, {255, 0, 0}};
  const double x = (t + 1) * 2;  // 0..4
  const int i = std::min(3, static_cast<int>(x));
  const double f = x - i;
  Color c;
  for (int k = 0; k < 3; ++k)
    c[k] = static_cast<std::uint8_t>(std::lround(stops[i][k] + f * (stops[i + 1][k] - stops[i][k])));
  return c;
}

}  // namespace vdbscan
