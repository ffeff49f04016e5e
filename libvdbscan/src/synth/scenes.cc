#include "vdbscan/synth/scenes.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <tuple>

#include "vdbscan/core/error.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {

namespace {

constexpr double kPi = 3.14159265358979323846;

const std::vector<std::string>& names() {
  static const std::vector<std::string> list = {"sphere",   "torus", "box",       "box-holes",
                                                "box-dent", "bowl",  "test-part", "city"};
  return list;
}

[[noreturn]] void throwUnknown(const std::string& name, bool or_file = false) {
  std::ostringstream ss;
  ss << (or_file ? "'" + name + "' is neither a mesh file nor a built-in scene"
                 : "unknown scene '" + name + "'")
     << "; valid scenes:";
  for (const auto& n : names()) ss << " " << n;
  throw InputError(ss.str());
}

double signedVolume(const Mesh& mesh) {
  double six_v = 0;
  for (const auto& t : mesh.triangles) {
    six_v += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]]));
  }
  return six_v / 6.0;
}

// A safety net for the single-component builders below: a closed surface whose faces all turn
// the same way encloses a negative volume exactly when they all face inwards.
void orientOutwards(Mesh* mesh) {
  if (signedVolume(*mesh) < 0) {
    for (auto& t : mesh->triangles) std::swap(t[1], t[2]);
  }
}

/// Solid columns over a rectangular grid: cell (i, j) spans [xs[i], xs[i+1]] x [ys[j], ys[j+1]]
/// and z in [0, heights[j][i]] (0 = no column). Each column's top is its own face, walls fill
/// the height differences between neighbours (outside counts as 0), so a cell of height 0 is a
/// hole and a lower cell a pit. The result is manifold as long as no grid vertex sees more
/// than two different heights and no two empty (or lower) cells touch only at a corner; the
/// scenes below respect that.
Mesh extrudeGrid(const std::vector<double>& xs, const std::vector<double>& ys,
                 const std::vector<std::vector<double>>& heights) {
  const int nx = static_cast<int>(xs.size()) - 1;
  const int ny = static_cast<int>(ys.size()) - 1;
  auto h = [&](int i, int j) { return (i < 0 || j < 0 || i >= nx || j >= ny) ? 0.0 : heights[j][i]; };
  Mesh mesh;
  std::map<std::tuple<int, int, double>, int> index;
  auto vertex = [&](int i, int j, double z) {
    const auto key = std::make_tuple(i, j, z);
    auto it = index.find(key);
    if (it != index.end()) return it->second;
    const int id = static_cast<int>(mesh.vertices.size());
    mesh.vertices.emplace_back(xs[i], ys[j], z);
    index.emplace(key, id);
    return id;
  };
  auto quad = [&](int a, int b, int c, int d) {
    mesh.triangles.emplace_back(a, b, c);
    mesh.triangles.emplace_back(a, c, d);
  };
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double top = h(i, j);
      if (top <= 0) continue;
      // Counter-clockwise seen from above: top faces up, bottom (reversed) faces down.
      quad(vertex(i, j, top), vertex(i + 1, j, top), vertex(i + 1, j + 1, top), vertex(i, j + 1, top));
      quad(vertex(i, j, 0), vertex(i, j + 1, 0), vertex(i + 1, j + 1, 0), vertex(i + 1, j, 0));
      // The boundary of the cell counter-clockwise; a wall along edge p -> q faces
      // (d.y, -d.x), away from the cell, and is emitted by the higher of the two cells.
      const int corner[5][2] = {{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}, {i, j}};
      const int neighbour[4][2] = {{i, j - 1}, {i + 1, j}, {i, j + 1}, {i - 1, j}};
      for (int e = 0; e < 4; ++e) {
        const double other = h(neighbour[e][0], neighbour[e][1]);
        if (other >= top) continue;
        const int* p = corner[e];
        const int* q = corner[e + 1];
        quad(vertex(p[0], p[1], other), vertex(q[0], q[1], other), vertex(q[0], q[1], top),
             vertex(p[0], p[1], top));
      }
    }
  }
  return mesh;
}

/// Revolves a profile of (r, z) points about the z axis in `segments` steps. An open profile
/// must start and end on the axis (r = 0; those points become poles); a closed one must keep
/// r > 0 everywhere.
Mesh revolve(const std::vector<Eigen::Vector2d>& profile, bool closed, int segments) {
  Mesh mesh;
  const int m = static_cast<int>(profile.size());
  std::vector<int> first(m);  // index of the first vertex of profile point k
  for (int k = 0; k < m; ++k) {
    first[k] = static_cast<int>(mesh.vertices.size());
    const double r = profile[k].x(), z = profile[k].y();
    if (r == 0) {
      mesh.vertices.emplace_back(0, 0, z);
      continue;
    }
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * kPi * s / segments;
      mesh.vertices.emplace_back(r * std::cos(phi), r * std::sin(phi), z);
    }
  }
  auto at = [&](int k, int s) { return profile[k].x() == 0 ? first[k] : first[k] + s % segments; };
  const int edges = closed ? m : m - 1;
  for (int k = 0; k < edges; ++k) {
    const int k1 = (k + 1) % m;
    for (int s = 0; s < segments; ++s) {
      const int a = at(k, s), b = at(k, s + 1), c = at(k1, s + 1), d = at(k1, s);
      if (profile[k].x() == 0) {
        mesh.triangles.emplace_back(a, c, d);
      } else if (profile[k1].x() == 0) {
        mesh.triangles.emplace_back(a, b, c);
      } else {
        mesh.triangles.emplace_back(a, b, c);
        mesh.triangles.emplace_back(a, c, d);
      }
    }
  }
  orientOutwards(&mesh);
  return mesh;
}

Mesh boxMesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  Mesh mesh = extrudeGrid({lo.x(), hi.x()}, {lo.y(), hi.y()}, {{hi.z() - lo.z()}});
  for (auto& v : mesh.vertices) v.z() += lo.z();
  return mesh;
}

// Fixed dimensions (metres) of the built-in scenes; see the table in scenes.h.
constexpr double kSphereR = 0.05;
constexpr double kTorusR = 0.04, kTorusTube = 0.015;
constexpr double kBoxX = 0.08, kBoxY = 0.06, kBoxZ = 0.04;
constexpr double kSlabX = 0.10, kSlabY = 0.03, kSlabZ = 0.04, kSlabHole = 0.015;
constexpr double kDentXY = 0.08, kDentZ = 0.05, kPitXY = 0.04, kPitDepth = 0.025;
constexpr double kBowlOuter = 0.05, kBowlInner = 0.04;
constexpr double kPartX = 0.01, kPartY = 0.04, kPartZ = 0.09;

struct CityBox {
  Eigen::Vector3d lo, hi;
};
const std::vector<CityBox>& cityBoxes() {
  static const std::vector<CityBox> boxes = {
      {{-0.06, -0.02, 0.0}, {-0.02, 0.02, 0.08}},  // a tower
      {{0.00, -0.01, 0.0}, {0.05, 0.04, 0.05}},    // a hall beside it
      {{-0.03, -0.06, 0.0}, {0.03, -0.04, 0.03}},  // a low wall in front of both
  };
  return boxes;
}

double holeWidth(int holes) { return kSlabX / (2 * holes + 1); }

Mesh makeBoxHoles(int holes) {
  // Built as columns over the (x, z) plane extruded along y, so the holes run along y and the
  // turntable's side views look through them.
  std::vector<double> xs;
  const int cells = 2 * holes + 1;
  for (int i = 0; i <= cells; ++i) xs.push_back(-kSlabX / 2 + kSlabX * i / cells);
  const std::vector<double> zs = {-kSlabZ / 2, -kSlabHole / 2, kSlabHole / 2, kSlabZ / 2};
  std::vector<std::vector<double>> heights(3, std::vector<double>(cells, kSlabY));
  for (int i = 1; i < cells; i += 2) heights[1][i] = 0;
  Mesh mesh = extrudeGrid(xs, zs, heights);
  // Local (x, z, extrusion) -> world (x, y, z): a rotation, so the orientation is kept.
  for (auto& v : mesh.vertices) v = Eigen::Vector3d(v.x(), kSlabY / 2 - v.z(), v.y());
  return mesh;
}

Mesh makeBoxDent() {
  const double a = kDentXY / 2, p = kPitXY / 2;
  const std::vector<double> xs = {-a, -p, p, a};
  std::vector<std::vector<double>> heights(3, std::vector<double>(3, kDentZ));
  heights[1][1] = kDentZ - kPitDepth;
  Mesh mesh = extrudeGrid(xs, xs, heights);
  for (auto& v : mesh.vertices) v.z() -= kDentZ / 2;
  return mesh;
}

std::vector<Eigen::Vector2d> arc(double radius, double from, double to, int steps) {
  std::vector<Eigen::Vector2d> points;
  for (int k = 0; k <= steps; ++k) {
    const double a = from + (to - from) * k / steps;
    points.emplace_back(radius * std::cos(a), radius * std::sin(a));
  }
  return points;
}

Mesh makeBuiltIn(const std::string& name, const SceneOptions& o) {
  const int n = o.resolution;
  if (name == "sphere") {
    auto profile = arc(kSphereR, -kPi / 2, kPi / 2, std::max(4, n / 2));
    profile.front().x() = 0;
    profile.back().x() = 0;
    return revolve(profile, false, n);
  }
  if (name == "torus") {
    const int minor = std::max(8, n / 2);
    std::vector<Eigen::Vector2d> profile;
    for (int k = 0; k < minor; ++k) {
      const double a = 2 * kPi * k / minor;
      profile.emplace_back(kTorusR + kTorusTube * std::cos(a), kTorusTube * std::sin(a));
    }
    return revolve(profile, true, n);
  }
  if (name == "box") {
    return boxMesh(Eigen::Vector3d(-kBoxX, -kBoxY, -kBoxZ) / 2, Eigen::Vector3d(kBoxX, kBoxY, kBoxZ) / 2);
  }
  if (name == "box-holes") return makeBoxHoles(o.holes);
  if (name == "box-dent") return makeBoxDent();
  if (name == "bowl") {
    const int steps = std::max(4, n / 4);
    auto profile = arc(kBowlOuter, -kPi / 2, 0, steps);      // outside, bottom to rim
    const auto inner = arc(kBowlInner, 0, -kPi / 2, steps);  // inside, rim to bottom
    profile.insert(profile.end(), inner.begin(), inner.end());
    profile.front().x() = 0;
    profile.back().x() = 0;
    profile[steps].y() = 0;  // the rim is exactly flat
    profile[steps + 1].y() = 0;
    return revolve(profile, false, n);
  }
  if (name == "test-part") {
    return boxMesh(Eigen::Vector3d(-kPartX, -kPartY, -kPartZ) / 2,
                   Eigen::Vector3d(kPartX, kPartY, kPartZ) / 2);
  }
  if (name == "city") {
    Mesh mesh;
    for (const auto& b : cityBoxes()) mesh.append(boxMesh(b.lo, b.hi));
    return mesh;
  }
  throwUnknown(name);
}

double boxArea(double x, double y, double z) { return 2 * (x * y + y * z + x * z); }

}  // namespace

void SceneOptions::validate() const {
  if (!(scale > 0) || !std::isfinite(scale)) {
    throw InputError("scene option scale must be a positive number, got " + std::to_string(scale));
  }
  if (resolution < 8 || resolution > 4096) {
    throw InputError("scene option resolution must be in 8..4096, got " + std::to_string(resolution));
  }
  if (holes < 1 || holes > 8) {
    throw InputError("scene option holes must be in 1..8, got " + std::to_string(holes));
  }
}

std::vector<std::string> sceneNames() { return names(); }

bool isSceneName(const std::string& name) {
  return std::find(names().begin(), names().end(), name) != names().end();
}

Mesh makeScene(const std::string& name, const SceneOptions& options) {
  if (!isSceneName(name)) throwUnknown(name);
  options.validate();
  Mesh mesh = makeBuiltIn(name, options);
  if (options.scale != 1.0) {
    for (auto& v : mesh.vertices) v *= options.scale;
  }
  return mesh;
}

SceneInfo sceneInfo(const std::string& name, const SceneOptions& options) {
  if (!isSceneName(name)) throwUnknown(name);
  options.validate();
  SceneInfo info;
  info.name = name;
  info.genus = 0;
  info.components = 1;
  info.exact = true;
  if (name == "sphere") {
    info.volume = 4.0 / 3.0 * kPi * std::pow(kSphereR, 3);
    info.area = 4 * kPi * kSphereR * kSphereR;
    info.exact = false;
  } else if (name == "torus") {
    info.volume = 2 * kPi * kPi * kTorusR * kTorusTube * kTorusTube;
    info.area = 4 * kPi * kPi * kTorusR * kTorusTube;
    info.genus = 1;
    info.exact = false;
  } else if (name == "box") {
    info.volume = kBoxX * kBoxY * kBoxZ;
    info.area = boxArea(kBoxX, kBoxY, kBoxZ);
  } else if (name == "box-holes") {
    const double w = holeWidth(options.holes), n = options.holes;
    info.volume = kSlabX * kSlabY * kSlabZ - n * w * kSlabHole * kSlabY;
    info.area = boxArea(kSlabX, kSlabY, kSlabZ) - 2 * n * w * kSlabHole + n * 2 * (w + kSlabHole) * kSlabY;
    info.genus = options.holes;
  } else if (name == "box-dent") {
    info.volume = kDentXY * kDentXY * kDentZ - kPitXY * kPitXY * kPitDepth;
    info.area = boxArea(kDentXY, kDentXY, kDentZ) + 4 * kPitXY * kPitDepth;
  } else if (name == "bowl") {
    const double ro = kBowlOuter, ri = kBowlInner;
    info.volume = 2.0 / 3.0 * kPi * (ro * ro * ro - ri * ri * ri);
    info.area = 2 * kPi * (ro * ro + ri * ri) + kPi * (ro * ro - ri * ri);
    info.exact = false;
  } else if (name == "test-part") {
    info.volume = kPartX * kPartY * kPartZ;
    info.area = boxArea(kPartX, kPartY, kPartZ);
  } else if (name == "city") {
    info.volume = 0;
    info.area = 0;
    for (const auto& b : cityBoxes()) {
      const Eigen::Vector3d e = b.hi - b.lo;
      info.volume += e.prod();
      info.area += boxArea(e.x(), e.y(), e.z());
    }
    info.components = static_cast<int>(cityBoxes().size());
  }
  const double s = options.scale;
  info.volume *= s * s * s;
  info.area *= s * s;
  if (s != 1.0) {
    std::ostringstream units;
    units << (1.0 / s) << " m";
    info.units = s == 1000.0 ? "mm" : units.str();
  }
  return info;
}

Mesh loadScene(const std::string& name_or_path, const SceneOptions& options, SceneInfo* info) {
  if (isSceneName(name_or_path)) {
    if (info) *info = sceneInfo(name_or_path, options);
    return makeScene(name_or_path, options);
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(name_or_path, ec)) throwUnknown(name_or_path, true);
  options.validate();
  Mesh mesh = readMesh(name_or_path);
  mesh.triangulate();
  if (options.scale != 1.0) {
    for (auto& v : mesh.vertices) v *= options.scale;
  }
  if (info) {
    *info = SceneInfo{};
    info->name = name_or_path;
    info->units = "";
  }
  return mesh;
}

}  // namespace vdbscan
