#include "vdbscan/inspect/deviation.h"

#include <algorithm>
#include <chrono>
#include <random>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "vdbscan/core/error.h"
#include "vdbscan/inspect/closest_point.h"

namespace vdbscan {

const char* vertexClassName(VertexClass c) {
  switch (c) {
    case VertexClass::Planar: return "planar";
    case VertexClass::Curved: return "curved";
    case VertexClass::Edge: return "edge";
    case VertexClass::Corner: return "corner";
  }
  return "?";
}

void VertexClassOptions::validate() const {
  auto ok = [](double v) { return v > 0 && std::isfinite(v); };
  if (!ok(planar_max_deg)) throw InputError("vertex class option planar_max_deg must be a positive number of degrees");
  if (!ok(edge_min_deg) || edge_min_deg <= planar_max_deg) {
    throw InputError("vertex class option edge_min_deg must be finite and above planar_max_deg");
  }
  if (!ok(corner_min_deg) || corner_min_deg <= edge_min_deg) {
    throw InputError("vertex class option corner_min_deg must be finite and above edge_min_deg");
  }
}

namespace {

std::vector<Eigen::Vector3i> allTriangles(const Mesh& mesh) {
  std::vector<Eigen::Vector3i> tris = mesh.triangles;
  tris.reserve(mesh.triangles.size() + 2 * mesh.quads.size());
  for (const auto& q : mesh.quads)
    for (const auto& t : splitQuad(mesh.vertices, q)) tris.push_back(t);
  return tris;
}

std::uint64_t edgeKey(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
}

Eigen::Vector3d faceNormal(const Mesh& m, const Eigen::Vector3i& t) {
  const Eigen::Vector3d n = (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
  const double len = n.norm();
  return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
}

}  // namespace

std::vector<double> dihedralAngleSums(const Mesh& mesh) {
  mesh.validate("CAD mesh");
  const auto tris = allTriangles(mesh);
  std::vector<Eigen::Vector3d> fn(tris.size());
  for (std::size_t f = 0; f < tris.size(); ++f) fn[f] = faceNormal(mesh, tris[f]);
  // Per edge: its first face, and how many faces it has.
  struct EdgeFaces {
    int first = -1, second = -1, count = 0;
  };
  std::unordered_map<std::uint64_t, EdgeFaces> edges;
  edges.reserve(tris.size() * 2);
  for (std::size_t f = 0; f < tris.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = tris[f][k], b = tris[f][(k + 1) % 3];
      if (a == b) continue;
      EdgeFaces& e = edges[edgeKey(a, b)];
      if (e.count == 0) e.first = static_cast<int>(f);
      else if (e.count == 1) e.second = static_cast<int>(f);
      ++e.count;
    }
  }
  std::vector<double> sum(mesh.vertices.size(), 0.0);
  for (const auto& [key, e] : edges) {
    if (e.count != 2) continue;
    const double c = std::clamp(fn[e.first].dot(fn[e.second]), -1.0, 1.0);
    const double s = fn[e.first].cross(fn[e.second]).norm();
    const double angle = std::atan2(s, c) * 180.0 / M_PI;
    sum[key >> 32] += angle;
    sum[key & 0xffffffffu] += angle;
  }
  return sum;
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

std::vector<Eigen::Vector3d> angleWeightedNormals(const Mesh& mesh) {
  std::vector<Eigen::Vector3d> n(mesh.vertices.size(), Eigen::Vector3d::Zero());
  for (const auto& t : allTriangles(mesh)) {
    const Eigen::Vector3d fn = faceNormal(mesh, t);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& p = mesh.vertices[t[k]];
      const Eigen::Vector3d u = mesh.vertices[t[(k + 1) % 3]] - p, v = mesh.vertices[t[(k + 2) % 3]] - p;
      n[t[k]] += std::atan2(u.cross(v).norm(), u.dot(v)) * fn;
    }
  }
  for (auto& v : n) {
    const double len = v.norm();
    if (len > 0) v /= len;
  }
  return n;
}

Mesh refineMesh(const Mesh& mesh, double max_edge) {
  if (!(max_edge > 0) || !std::isfinite(max_edge)) throw InputError("refineMesh: max_edge must be a positive length");
  mesh.validate("CAD mesh");
  Mesh out;
  out.vertices = mesh.vertices;
  out.triangles = allTriangles(mesh);
  const double max2 = max_edge * max_edge;
  constexpr std::size_t kMaxTriangles = 50'000'000;
  for (;;) {
    std::unordered_map<std::uint64_t, int> mid;
    for (const auto& t : out.triangles) {
      for (int k = 0; k < 3; ++k) {
        const int a = t[k], b = t[(k + 1) % 3];
        if ((out.vertices[a] - out.vertices[b]).squaredNorm() > max2 && !mid.count(edgeKey(a, b))) {
          mid[edgeKey(a, b)] = static_cast<int>(out.vertices.size());
          out.vertices.push_back(0.5 * (out.vertices[a] + out.vertices[b]));
        }
      }
    }
    if (mid.empty()) break;
    std::vector<Eigen::Vector3i> next;
    next.reserve(out.triangles.size() * 3);
    for (const auto& t : out.triangles) {
      int m[3];  // m[k]: midpoint of edge (t[k], t[k+1]) or -1
      int splits = 0;
      for (int k = 0; k < 3; ++k) {
        const auto it = mid.find(edgeKey(t[k], t[(k + 1) % 3]));
        m[k] = it == mid.end() ? -1 : it->second;
        splits += m[k] >= 0;
      }
      if (splits == 0) {
        next.push_back(t);
      } else if (splits == 3) {
        next.emplace_back(t[0], m[0], m[2]);
        next.emplace_back(m[0], t[1], m[1]);
        next.emplace_back(m[2], m[1], t[2]);
        next.emplace_back(m[0], m[1], m[2]);
      } else if (splits == 1) {
        int k = 0;
        while (m[k] < 0) ++k;
        const int a = t[k], b = t[(k + 1) % 3], c = t[(k + 2) % 3];
        next.emplace_back(a, m[k], c);
        next.emplace_back(m[k], b, c);
      } else {
        int k = 0;  // the edge that is not split: (t[k], t[k+1]); the others are split
        while (m[k] >= 0) ++k;
        const int a = t[k], b = t[(k + 1) % 3], c = t[(k + 2) % 3];
        const int mbc = m[(k + 1) % 3], mca = m[(k + 2) % 3];
        next.emplace_back(mca, mbc, c);
        // Quad a, b, mbc, mca: cut along its shorter diagonal.
        if ((out.vertices[a] - out.vertices[mbc]).squaredNorm() <= (out.vertices[b] - out.vertices[mca]).squaredNorm()) {
          next.emplace_back(a, b, mbc);
          next.emplace_back(a, mbc, mca);
        } else {
          next.emplace_back(a, b, mca);
          next.emplace_back(b, mbc, mca);
        }
      }
    }
    if (next.size() > kMaxTriangles) {
      throw InputError("refineMesh: edges of at most " + std::to_string(max_edge) + " would need more than " +
                       std::to_string(kMaxTriangles) + " triangles; choose a larger spacing");
    }
    out.triangles = std::move(next);
  }
  return out;
}

void samplePointsOnSurface(const Mesh& mesh, std::size_t count, std::uint32_t seed,
                           std::vector<Eigen::Vector3d>* points, std::vector<Eigen::Vector3d>* normals) {
  mesh.validate("mesh");
  const auto tris = allTriangles(mesh);
  std::vector<double> area;
  double total = 0;
  for (const auto& t : tris) {
    area.push_back((mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm());
    total += area.back();
  }
  if (!(total > 0)) throw InputError("samplePointsOnSurface: the mesh has no area");
  std::mt19937 rng(seed);
  std::discrete_distribution<std::size_t> face(area.begin(), area.end());
  std::uniform_real_distribution<double> u(0, 1);
  for (std::size_t k = 0; k < count; ++k) {
    const auto& t = tris[face(rng)];
    double a = u(rng), b = u(rng);
    if (a + b > 1) {  // fold the square onto the triangle: uniform by area
      a = 1 - a;
      b = 1 - b;
    }
    const Eigen::Vector3d &p0 = mesh.vertices[t[0]], &p1 = mesh.vertices[t[1]], &p2 = mesh.vertices[t[2]];
    points->push_back(p0 + a * (p1 - p0) + b * (p2 - p0));
    if (normals) normals->push_back(faceNormal(mesh, t));
  }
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
  auto rank = [&](double p) { return a[static_cast<std::size_t>(std::max(0.0, std::ceil(p * a.size()) - 1))]; };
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
  if (!(max_distance > 0)) throw InputError("deviation option max_distance must be positive (infinity = no limit)");
}

std::string DeviationResult::briefReport() const {
  std::ostringstream s;
  s.precision(4);
  s << "deviation (median, 80 %, max +, max -):";
  auto line = [&](const char* name, const DeviationStats& st) {
    s << "\n  " << name << ": " << st.count << " vertices, " << st.median << ", " << st.p80 << ", " << st.max_positive
      << ", " << st.max_negative;
  };
  line("overall", overall);
  for (int c = 0; c < kVertexClassCount; ++c) line(vertexClassName(static_cast<VertexClass>(c)), per_class[c]);
  if (missing) s << "\n  " << missing << " vertices with no reconstruction within reach";
  return s.str();
}

DeviationResult measureDeviation(const Mesh& reconstruction, const Mesh& cad, const DeviationOptions& options,
                                 Progress* progress) {
  options.validate();
  cad.validate("CAD mesh");
  if (cad.faceCount() == 0) throw InputError("CAD mesh: no faces");
  DeviationResult r;
  if (options.sample_spacing > 0) {
    r.cad = refineMesh(cad, options.sample_spacing);
  } else {
    r.cad.vertices = cad.vertices;
    r.cad.triangles = allTriangles(cad);
  }
  r.classes = classifyVertices(r.cad, options.classes, &r.dihedral_sum_deg);
  r.class_options = options.classes;
  const auto normals = angleWeightedNormals(r.cad);
  r.cad.normals.resize(normals.size());
  for (std::size_t i = 0; i < normals.size(); ++i) r.cad.normals[i] = normals[i].cast<float>();

  const auto t0 = std::chrono::steady_clock::now();
  const TriangleTree tree(reconstruction);
  const auto t1 = std::chrono::steady_clock::now();
  const auto hits = tree.closestAll(r.cad.vertices, options.parallelism, progress, options.max_distance);
  const auto t2 = std::chrono::steady_clock::now();
  r.seconds_tree = std::chrono::duration<double>(t1 - t0).count();
  r.seconds_queries = std::chrono::duration<double>(t2 - t1).count();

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
      ++r.missing;
      continue;
    }
    const Eigen::Vector3d delta = hits[i].point - r.cad.vertices[i];
    const double d = normals[i].dot(delta) < 0 ? -hits[i].distance : hits[i].distance;
    r.signed_distance[i] = d;
    r.closest_point[i] = hits[i].point;
    by_class[static_cast<int>(r.classes[i])].push_back(d);
  }
  r.overall = deviationStats(r.signed_distance);
  for (int c = 0; c < kVertexClassCount; ++c) r.per_class[c] = deviationStats(by_class[c]);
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
  for (int k = 0; k < 3; ++k) c[k] = static_cast<std::uint8_t>(std::lround(stops[i][k] + f * (stops[i + 1][k] - stops[i][k])));
  return c;
}

}  // namespace vdbscan
