#include "vdbscan/view/viewer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <unordered_map>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/svg.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/fusion/fusion.h"
#include "vdbscan/inspect/deviation.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/io/camera_io.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/range_io.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {

namespace fs = std::filesystem;

namespace viewer_internal {

/// Triangles of `mesh` (its quads split as Mesh::triangulate does), labels following.
Mesh triangulated(const Mesh& mesh) {
  Mesh out = mesh;
  out.triangulate();
  return out;
}

/// One clustering pass with `cells` cells along the longest side of the box.
Mesh cluster(const Mesh& mesh, const Eigen::AlignedBox3d& box, int cells) {
  const double edge = std::max(box.sizes().maxCoeff(), 1e-300) / cells;
  std::unordered_map<std::uint64_t, int> index;
  std::vector<int> cluster_of(mesh.vertices.size());
  std::vector<Eigen::Vector3d> sum;
  std::vector<Eigen::Vector3d> color_sum;
  std::vector<int> count;
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    const Eigen::Vector3d c = (mesh.vertices[v] - box.min()) / edge;
    const auto q = [&](int a) {
      return static_cast<std::uint64_t>(std::clamp(static_cast<long>(std::floor(c[a])), 0L, 2097151L));
    };
    const std::uint64_t key = q(0) | (q(1) << 21) | (q(2) << 42);
    auto [it, fresh] = index.emplace(key, static_cast<int>(sum.size()));
    if (fresh) {
      sum.emplace_back(Eigen::Vector3d::Zero());
      color_sum.emplace_back(Eigen::Vector3d::Zero());
      count.push_back(0);
    }
    const int k = it->second;
    cluster_of[v] = k;
    sum[k] += mesh.vertices[v];
    if (mesh.hasColors())
      color_sum[k] += Eigen::Vector3d(mesh.colors[v][0], mesh.colors[v][1], mesh.colors[v][2]);
    ++count[k];
  }
  Mesh out;
  out.vertices.resize(sum.size());
  for (std::size_t k = 0; k < sum.size(); ++k) out.vertices[k] = sum[k] / count[k];
  if (mesh.hasColors()) {
    out.colors.resize(sum.size());
    for (std::size_t k = 0; k < sum.size(); ++k)
      for (int c = 0; c < 3; ++c)
        out.colors[k][c] = static_cast<std::uint8_t>(std::lround(color_sum[k][c] / count[k]));
  }
  const bool labels = !mesh.triangle_labels.empty();
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    const Eigen::Vector3i c(cluster_of[t[0]], cluster_of[t[1]], cluster_of[t[2]]);
    if (c[0] == c[1] || c[1] == c[2] || c[0] == c[2]) continue;
    out.triangles.push_back(c);
    if (labels) out.triangle_labels.push_back(mesh.triangle_labels[f]);
  }
  return out;
}

std::string bytesOf(const void* data, std::size_t n) {
  return std::string(static_cast<const char*>(data), n);
}

/// Script text that cannot close the <script> element it is inlined in.
std::string inlineScript(std::string js) {
  for (std::size_t at = js.find("</"); at != std::string::npos; at = js.find("</", at + 3))
    js.insert(at + 1, "\\");
  return js;
}

std::string hex(const Color& c) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c[0], c[1], c[2]);
  return buf;
}

const char* kPageScript = R"JS(
(function () {
  var status = document.getElementById('status');
  function fail(message) { status.textContent = 'error: ' + message; status.className = 'error'; }
  window.addEventListener('error', function (e) { fail(e.message); });
  function decode(text, Type) {
    var bin = atob(text), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }
  try {
    var renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setSize(window.innerWidth, window.innerHeight);
    document.body.appendChild(renderer.domElement);
    var scene = new THREE.Scene();
    scene.background = new THREE.Color(0x1e2228);
    var r = Math.max(DATA.radius, 1e-9);
    var camera = new THREE.PerspectiveCamera(40, window.innerWidth / window.innerHeight, r / 100, r * 100);
    camera.position.set(1.6 * r, -2.2 * r, 1.4 * r);
    camera.up.set(0, 0, 1);
    scene.add(new THREE.AmbientLight(0xffffff, 0.45));
    var light = new THREE.DirectionalLight(0xffffff, 0.75);
    light.position.set(0.3, 0.6, 1);
    camera.add(light);
    scene.add(camera);
    var vertexColors = THREE.VertexColors !== undefined ? THREE.VertexColors : true;
    var toggles = document.getElementById('layers');
    var meshes = [];
    var triangles = 0;
    DATA.layers.forEach(function (L) {
      var g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(decode(L.positions, Float32Array), 3));
      g.setIndex(new THREE.BufferAttribute(decode(L.indices, Uint32Array), 1));
      var options = {side: THREE.DoubleSide};
      if (L.colors) {
        g.setAttribute('color', new THREE.BufferAttribute(decode(L.colors, Uint8Array), 3, true));
        options.vertexColors = vertexColors;
      } else {
        options.color = new THREE.Color(L.color[0] / 255, L.color[1] / 255, L.color[2] / 255);
      }
      g.computeVertexNormals();
      var mesh = new THREE.Mesh(g, new THREE.MeshLambertMaterial(options));
      scene.add(mesh);
      meshes.push(mesh);
      triangles += L.triangles;
      var label = document.createElement('label');
      var box = document.createElement('input');
      box.type = 'checkbox';
      box.checked = true;
      box.addEventListener('change', function () { mesh.visible = box.checked; render(); });
      var swatch = document.createElement('span');
      swatch.className = 'swatch';
      swatch.style.background = L.colors ? 'linear-gradient(90deg,#00f,#0c0,#f00)' :
          'rgb(' + L.color.join(',') + ')';
      label.appendChild(box);
      label.appendChild(swatch);
      label.appendChild(document.createTextNode(L.name + ' (' + L.triangles + ' triangles)'));
      toggles.appendChild(label);
    });
    var segments = 0, points = 0;
    (DATA.lines || []).forEach(function (L) {
      var group = new THREE.Group();
      var color = new THREE.Color(L.color[0] / 255, L.color[1] / 255, L.color[2] / 255);
      if (L.segments) {
        var g = new THREE.BufferGeometry();
        g.setAttribute('position', new THREE.BufferAttribute(decode(L.segments, Float32Array), 3));
        group.add(new THREE.LineSegments(g, new THREE.LineBasicMaterial({color: color})));
      }
      if (L.points) {
        var p = new THREE.BufferGeometry();
        p.setAttribute('position', new THREE.BufferAttribute(decode(L.points, Float32Array), 3));
        group.add(new THREE.Points(p, new THREE.PointsMaterial(
            {color: color, size: L.point_size, sizeAttenuation: false})));
      }
      scene.add(group);
      segments += L.segment_count;
      points += L.point_count;
      var label = document.createElement('label');
      var box = document.createElement('input');
      box.type = 'checkbox';
      box.checked = true;
      box.addEventListener('change', function () { group.visible = box.checked; render(); });
      var swatch = document.createElement('span');
      swatch.className = 'swatch';
      swatch.style.background = 'rgb(' + L.color.join(',') + ')';
      label.appendChild(box);
      label.appendChild(swatch);
      var what = [];
      if (L.segment_count) what.push(L.segment_count + ' segments');
      if (L.point_count) what.push(L.point_count + ' points');
      label.appendChild(document.createTextNode(L.name + ' (' + what.join(', ') + ')'));
      toggles.appendChild(label);
    });
    var controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.target.set(0, 0, 0);
    controls.screenSpacePanning = true;
    function render() { renderer.render(scene, camera); }
    controls.addEventListener('change', render);
    controls.update();
    window.addEventListener('resize', function () {
      camera.aspect = window.innerWidth / window.innerHeight;
      camera.updateProjectionMatrix();
      renderer.setSize(window.innerWidth, window.innerHeight);
      render();
    });
    render();
    status.textContent = 'rendered ' + triangles + ' triangles' +
        (segments ? ', ' + segments + ' segments' : '') + (points ? ', ' + points + ' points' : '');
    status.className = 'ok';
  } catch (e) {
    fail(e.message || String(e));
  }
})();
)JS";

const char* kStyle = R"CSS(
html, body { margin: 0; height: 100%; overflow: hidden; background: #1e2228; color: #e8e8e8;
  font: 13px/1.4 sans-serif; }
#panel { position: absolute; top: 8px; left: 8px; max-width: 40%; background: rgba(0,0,0,0.45);
  padding: 6px 10px; border-radius: 4px; }
#panel h1 { font-size: 15px; margin: 0 0 4px 0; }
#panel p { margin: 2px 0; }
#layers label { display: block; cursor: pointer; }
.swatch { display: inline-block; width: 12px; height: 12px; margin: 0 4px; vertical-align: middle; }
#status.error { color: #ff6b6b; }
#colorbar { position: absolute; right: 24px; top: 20%; height: 60%; width: 28px; border: 1px solid #ddd; }
.tick { position: absolute; right: 60px; transform: translateY(-50%); white-space: nowrap; }
#barlabel { position: absolute; right: 12px; top: calc(20% - 28px); }
)CSS";

}  // namespace viewer_internal

using namespace viewer_internal;

void ViewerOptions::validate() const {
  if (max_triangles < 1000)
    throw InputError("viewer option max_triangles must be >= 1000, got " + std::to_string(max_triangles));
  if (three_js.empty()) throw InputError("viewer option three_js: no path given");
  if (orbit_controls_js.empty()) throw InputError("viewer option orbit_controls_js: no path given");
}

std::string ViewerSummary::briefReport() const {
  std::ostringstream s;
  s << input_kind << ": " << layers << " layer(s), " << triangles << " triangles";
  if (decimated) s << " (decimated from " << input_triangles << ")";
  if (segments) s << ", " << segments << " segments";
  if (points) s << ", " << points << " points";
  s << ", " << (bytes + 512) / 1024 << " KiB, " << seconds << " s";
  return s.str();
}

nlohmann::json ViewerSummary::toJson() const {
  return {{"input_kind", input_kind},
          {"layers", layers},
          {"vertices", vertices},
          {"triangles", triangles},
          {"input_triangles", input_triangles},
          {"decimated", decimated},
          {"segments", segments},
          {"points", points},
          {"bytes", bytes},
          {"seconds", seconds}};
}

Mesh decimateForDisplay(const Mesh& input, std::size_t max_triangles) {
  Mesh mesh = triangulated(input);
  mesh.normals.clear();
  if (mesh.triangles.size() <= max_triangles) return mesh;
  const Eigen::AlignedBox3d box = mesh.bounds();
  // The finest grid (cells along the longest side) whose result fits the budget. A surface
  // clustered on c cells keeps about k c^2 triangles, so each pass predicts the next c from the
  // last count (aiming at 97 % of the budget) inside the bracket [lo fits, hi does not], and
  // bisects when the prediction leaves it. Stops at 95 % of the budget or when the bracket
  // closes: usually 2-4 passes, where plain bisection over 1 .. 2^20 took 20.
  const double target = 0.97 * double(max_triangles);
  int lo = 1, hi = 1 << 20;
  Mesh best = cluster(mesh, box, lo);
  int cells = std::clamp(int(std::lround(std::sqrt(double(max_triangles) / 2.0))), 2, hi - 1);
  while (hi - lo > 1) {
    Mesh m = cluster(mesh, box, cells);
    const double kept = double(m.triangles.size());
    if (m.triangles.size() <= max_triangles) {
      lo = cells;
      best = std::move(m);
      if (kept >= 0.95 * double(max_triangles)) break;
    } else {
      hi = cells;
    }
    const double predicted = cells * std::sqrt(target / std::max(kept, 1.0));
    cells = int(std::lround(predicted));
    if (!(cells > lo && cells < hi)) cells = lo + (hi - lo) / 2;
  }
  return best;
}

std::string viewerHtml(const ViewerScene& scene, const ViewerOptions& options, ViewerSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  options.validate();
  if (scene.layers.empty() && scene.lines.empty()) throw InputError("viewer: nothing to show (no layer)");
  std::size_t input_triangles = 0;
  Eigen::AlignedBox3d box;
  for (const ViewerLayer& layer : scene.layers) {
    layer.mesh.validate(layer.name);
    input_triangles += layer.mesh.triangles.size() + 2 * layer.mesh.quads.size();
    if (!layer.mesh.empty()) box.extend(layer.mesh.bounds());
  }
  std::size_t line_items = 0;
  for (const ViewerLines& lines : scene.lines) {
    if (lines.segments.size() % 2)
      throw InputError("viewer: layer '" + lines.name + "' has an odd number of segment end points");
    line_items += lines.segments.size() + lines.points.size();
  }
  if (input_triangles == 0 && line_items == 0)
    throw InputError("viewer: nothing to show (no face in any layer)");
  if (box.isEmpty()) {  // no mesh: frame the lines and points
    for (const ViewerLines& lines : scene.lines) {
      for (const Eigen::Vector3d& p : lines.segments) box.extend(p);
      for (const Eigen::Vector3d& p : lines.points) box.extend(p);
    }
  }
  const std::string three = readTextFile(options.three_js);
  const std::string orbit = readTextFile(options.orbit_controls_js);

  // Each layer gets its share of the budget.
  const bool decimate = input_triangles > options.max_triangles;
  const Eigen::Vector3d centre = box.center();
  nlohmann::json layers = nlohmann::json::array();
  ViewerSummary s;
  for (const ViewerLayer& layer : scene.layers) {
    const std::size_t own = layer.mesh.triangles.size() + 2 * layer.mesh.quads.size();
    const std::size_t budget =
        decimate
            ? std::max<std::size_t>(
                  1, static_cast<std::size_t>(double(options.max_triangles) * own / double(input_triangles)))
            : own;
    const Mesh m = decimateForDisplay(layer.mesh, budget);
    std::vector<float> positions(3 * m.vertices.size());
    for (std::size_t v = 0; v < m.vertices.size(); ++v)
      for (int c = 0; c < 3; ++c) positions[3 * v + c] = static_cast<float>(m.vertices[v][c] - centre[c]);
    std::vector<std::uint32_t> indices(3 * m.triangles.size());
    for (std::size_t f = 0; f < m.triangles.size(); ++f)
      for (int c = 0; c < 3; ++c) indices[3 * f + c] = static_cast<std::uint32_t>(m.triangles[f][c]);
    nlohmann::json L = {
        {"name", layer.name},
        {"triangles", m.triangles.size()},
        {"color", {layer.color[0], layer.color[1], layer.color[2]}},
        {"positions", base64Encode(bytesOf(positions.data(), positions.size() * sizeof(float)))},
        {"indices", base64Encode(bytesOf(indices.data(), indices.size() * sizeof(std::uint32_t)))},
        {"colors", nullptr}};
    if (m.hasColors()) L["colors"] = base64Encode(bytesOf(m.colors.data(), m.colors.size() * sizeof(Color)));
    layers.push_back(std::move(L));
    s.vertices += m.vertices.size();
    s.triangles += m.triangles.size();
  }
  nlohmann::json line_layers = nlohmann::json::array();
  const auto packed = [&](const std::vector<Eigen::Vector3d>& points) -> nlohmann::json {
    if (points.empty()) return nullptr;
    std::vector<float> xyz(3 * points.size());
    for (std::size_t v = 0; v < points.size(); ++v)
      for (int c = 0; c < 3; ++c) xyz[3 * v + c] = static_cast<float>(points[v][c] - centre[c]);
    return base64Encode(bytesOf(xyz.data(), xyz.size() * sizeof(float)));
  };
  for (const ViewerLines& lines : scene.lines) {
    line_layers.push_back({{"name", lines.name},
                           {"color", {lines.color[0], lines.color[1], lines.color[2]}},
                           {"point_size", lines.point_size},
                           {"segment_count", lines.segments.size() / 2},
                           {"point_count", lines.points.size()},
                           {"segments", packed(lines.segments)},
                           {"points", packed(lines.points)}});
    s.segments += lines.segments.size() / 2;
    s.points += lines.points.size();
  }
  const nlohmann::json data = {{"layers", layers},
                               {"lines", line_layers},
                               {"radius", 0.5 * box.diagonal().norm()},
                               {"center", {centre.x(), centre.y(), centre.z()}}};

  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>"
       << xmlEscape(scene.title) << "</title>\n<style>" << kStyle
       << "</style></head>\n<body>\n<div id=\"panel\"><h1>" << xmlEscape(scene.title) << "</h1>\n";
  for (const std::string& note : scene.notes) html << "<p class=\"note\">" << xmlEscape(note) << "</p>\n";
  if (decimate) {
    html << "<p class=\"note\" id=\"decimation\">decimated for display: " << s.triangles << " of "
         << input_triangles << " triangles (budget " << options.max_triangles
         << "); the file holds every triangle</p>\n";
  }
  html << "<p>drag: orbit &middot; right-drag or shift-drag: pan &middot; wheel: zoom</p>\n"
       << "<div id=\"layers\"></div><p id=\"status\">loading</p></div>\n";
  for (const ViewerColorBar& bar : scene.color_bars) {
    html << "<div id=\"barlabel\">" << xmlEscape(bar.label)
         << "</div><div id=\"colorbar\" style=\"background: "
         << "linear-gradient(to top";
    for (const Color& c : bar.stops) html << ", " << hex(c);
    html << ")\"></div>\n";
    for (int t = 0; t <= 4; ++t) {
      const double v = bar.min_value + (bar.max_value - bar.min_value) * t / 4.0;
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.4g", v);
      html << "<div class=\"tick\" style=\"top: calc(80% - " << 15 * t << "%)\">" << buf << "</div>\n";
    }
  }
  html << "<script>\n"
       << inlineScript(three) << "\n</script>\n<script>\n"
       << inlineScript(orbit) << "\n</script>\n"
       << "<script>\nvar DATA = " << inlineScript(data.dump()) << ";\n"
       << kPageScript << "</script>\n</body></html>\n";
  std::string page = html.str();
  s.layers = scene.layers.size() + scene.lines.size();
  s.input_triangles = input_triangles;
  s.decimated = decimate;
  s.bytes = page.size();
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary) *summary = s;
  return page;
}

std::array<Eigen::Vector3d, 4> frustumCorners(const Camera& camera, double depth) {
  const double w = camera.width() - 0.5, h = camera.height() - 0.5;
  return {camera.unproject({-0.5, -0.5}, depth), camera.unproject({w, -0.5}, depth),
          camera.unproject({w, h}, depth), camera.unproject({-0.5, h}, depth)};
}

ViewerLines cameraFrusta(const CameraSet& cameras, double depth, const std::string& name) {
  if (!(depth > 0) || !std::isfinite(depth))
    throw InputError("viewer: frustum depth must be > 0, got " + std::to_string(depth));
  ViewerLines lines;
  lines.name = name;
  lines.color = {120, 230, 140};
  lines.point_size = 4;
  for (const Camera& camera : cameras) {
    const Eigen::Vector3d c = camera.center();
    const auto corners = frustumCorners(camera, depth);
    for (const Eigen::Vector3d& k : corners) {
      lines.segments.push_back(c);
      lines.segments.push_back(k);
    }
    for (int k = 0; k < 4; ++k) {
      lines.segments.push_back(corners[k]);
      lines.segments.push_back(corners[(k + 1) % 4]);
    }
    lines.points.push_back(c);
  }
  return lines;
}

double defaultFrustumDepth(const CameraSet& cameras, const ViewerScene& scene) {
  Eigen::AlignedBox3d box;
  for (const ViewerLayer& layer : scene.layers)
    if (!layer.mesh.empty()) box.extend(layer.mesh.bounds());
  const Eigen::Vector3d centre =
      box.isEmpty() ? Eigen::Vector3d(Eigen::Vector3d::Zero()) : Eigen::Vector3d(box.center());
  std::vector<double> d;
  for (const Camera& camera : cameras) d.push_back((camera.center() - centre).norm());
  if (d.empty()) return 1;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  const double median = d[d.size() / 2];
  return median > 0 ? 0.25 * median : 1;
}

std::vector<ViewerPlannedView> readPlannedViews(const std::string& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(readTextFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path + ": not JSON (" + e.what() + ")");
  }
  if (!doc.is_object() || !doc.contains("views") || !doc["views"].is_array())
    throw InputError(path + ": no 'views' array (not a VIEWS.json of vdbscan plan)");
  std::vector<ViewerPlannedView> views;
  for (std::size_t i = 0; i < doc["views"].size(); ++i) {
    const nlohmann::json& v = doc["views"][i];
    const std::string where = path + ": views[" + std::to_string(i) + "]";
    const auto point = [&](const char* key) {
      if (!v.is_object() || !v.contains(key) || !v[key].is_array() || v[key].size() != 3)
        throw InputError(where + ": '" + key + "' is not 3 numbers");
      Eigen::Vector3d p;
      for (int c = 0; c < 3; ++c) {
        if (!v[key][c].is_number()) throw InputError(where + ": '" + key + "' is not 3 numbers");
        p[c] = v[key][c].get<double>();
      }
      return p;
    };
    ViewerPlannedView view;
    view.position = point("position");
    view.look_at = point("look_at");
    if (!v.contains("rank") || !v["rank"].is_number_integer())
      throw InputError(where + ": no integer 'rank'");
    view.rank = v["rank"].get<int>();
    if (!v.contains("predicted_gain") || !v["predicted_gain"].is_number())
      throw InputError(where + ": no number 'predicted_gain'");
    view.predicted_gain = v["predicted_gain"].get<double>();
    views.push_back(view);
  }
  std::stable_sort(views.begin(), views.end(),
                   [](const ViewerPlannedView& a, const ViewerPlannedView& b) { return a.rank < b.rank; });
  return views;
}

ViewerLines plannedViewLines(const std::vector<ViewerPlannedView>& views, const std::string& name) {
  ViewerLines lines;
  lines.name = name;
  lines.color = {255, 80, 200};
  lines.point_size = 9;
  for (const ViewerPlannedView& v : views) {
    lines.points.push_back(v.position);
    lines.segments.push_back(v.position);
    lines.segments.push_back(v.look_at);
  }
  return lines;
}

ViewerLines activeVoxelPoints(const openvdb::GridBase& grid, std::size_t max_points, std::size_t* total) {
  if (max_points == 0) throw InputError("viewer: max_points must be >= 1");
  const std::size_t count = static_cast<std::size_t>(grid.activeVoxelCount());
  if (total) *total = count;
  const std::size_t stride = std::max<std::size_t>(1, (count + max_points - 1) / max_points);
  ViewerLines lines;
  lines.name = grid.getName().empty() ? std::string("active voxels") : grid.getName();
  lines.color = {255, 220, 90};
  lines.point_size = 3;
  const openvdb::math::Transform& xform = grid.transform();
  std::size_t n = 0;
  const auto visit = [&](const openvdb::Coord& ijk) {
    if (n++ % stride == 0) {
      const openvdb::Vec3d w = xform.indexToWorld(ijk);
      lines.points.emplace_back(w.x(), w.y(), w.z());
    }
  };
  const bool known = grid.apply<openvdb::GridTypes>([&](const auto& typed) {
    for (auto it = typed.cbeginValueOn(); it; ++it) {
      if (it.isVoxelValue()) {
        visit(it.getCoord());
      } else {
        openvdb::CoordBBox b;
        it.getBoundingBox(b);
        for (auto ijk = b.begin(); ijk; ++ijk) visit(*ijk);
      }
    }
  });
  if (!known)
    throw InputError("viewer: grid '" + grid.getName() + "' has an unsupported type " + grid.type());
  return lines;
}

namespace {

/// The cameras of a data-set folder (openDataset) or, failing that, of a range-scan folder
/// (readRangeScans: 3DMatch or TUM), i.e. the scans `fuse` reads.
CameraSet folderCameras(const std::string& folder) {
  try {
    return openDataset(folder).cameras;
  } catch (const InputError& as_dataset) {
    RangeSequence seq;
    try {
      seq = readRangeScans(folder);
    } catch (const InputError& as_scans) {
      throw InputError(folder + ": neither a data-set folder (" + as_dataset.what() +
                       ") nor a range-scan folder (" + as_scans.what() + ")");
    }
    CameraSet cameras;
    for (const DepthImage& d : seq.scans) cameras.push_back(d.camera);
    return cameras;
  }
}

}  // namespace

void addCamerasAndViews(ViewerScene& scene, const std::string& cameras_file, const std::string& views_file,
                        double frustum_depth) {
  if (!cameras_file.empty()) {
    // A data-set folder gives its cameras with the image sizes the Middlebury and P-matrix
    // files do not store (openDataset).
    const CameraSet cameras =
        fs::is_directory(cameras_file) ? folderCameras(cameras_file) : readCameras(cameras_file);
    if (cameras.empty()) throw InputError(cameras_file + ": no camera");
    const double depth = frustum_depth > 0 ? frustum_depth : defaultFrustumDepth(cameras, scene);
    scene.lines.push_back(cameraFrusta(cameras, depth));
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4g", depth);
    scene.notes.push_back(std::to_string(cameras.size()) + " camera frusta from " +
                          fs::path(cameras_file).filename().string() + " (depth " + buf + ")");
  }
  if (!views_file.empty()) {
    const std::vector<ViewerPlannedView> views = readPlannedViews(views_file);
    scene.lines.push_back(plannedViewLines(views));
    std::string note = std::to_string(views.size()) + " planned views from " +
                       fs::path(views_file).filename().string() + " (sensor dot, line to its aim)";
    for (std::size_t i = 0; i < views.size() && i < 5; ++i) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "%s#%d gain %.4g", i ? ", " : ": ", views[i].rank,
                    views[i].predicted_gain);
      note += buf;
    }
    if (views.size() > 5) note += ", ...";
    scene.notes.push_back(note);
  }
}

namespace {

nlohmann::json readJsonIfPresent(const fs::path& path) {
  if (!fs::exists(path)) return nlohmann::json();
  try {
    return nlohmann::json::parse(readTextFile(path.string()));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path.string() + ": not JSON (" + e.what() + ")");
  }
}

ViewerScene workspaceScene(const std::string& path, Progress* progress) {
  const Workspace ws = Workspace::load(path);
  ViewerScene scene;
  scene.title = fs::path(path).filename().string();
  MesherOptions o;
  o.triangles = true;
  o.normals = false;
  Mesh mesh;
  std::string what;
  if (ws.has("solid")) {
    const auto base = ws.base("solid");
    if (auto b = openvdb::gridPtrCast<openvdb::BoolGrid>(base)) {
      mesh = meshMask(*b, o, nullptr, progress);
    } else if (auto m = openvdb::gridPtrCast<openvdb::MaskGrid>(base)) {
      mesh = meshMask(*m, o, nullptr, progress);
    } else {
      throw InputError(path + ": grid 'solid' is a " + base->type() + " grid, not a bool or mask grid");
    }
    what = "grid 'solid' meshed at its voxel boundary";
  } else if (ws.has("sdf")) {
    mesh = meshGrid(*ws.get<openvdb::FloatGrid>("sdf"), o, nullptr, progress);
    what = "grid 'sdf' meshed at 0";
  } else {
    std::string names;
    for (const std::string& n : ws.names()) names += (names.empty() ? "" : ", ") + n;
    throw InputError(path + ": no grid 'solid' or 'sdf' to show (grids: " + (names.empty() ? "none" : names) +
                     ")");
  }
  scene.notes.push_back(what);
  scene.layers.push_back({"solid", std::move(mesh), {200, 190, 170}});
  return scene;
}

}  // namespace

namespace {

ViewerScene coloredInspectionScene(Mesh colored, double range, const std::string& units,
                                   const std::string& title) {
  ViewerScene scene;
  scene.title = title;
  ViewerColorBar bar{
      units.empty() ? "signed deviation" : "signed deviation (" + units + ")", -range, range, {}};
  for (int i = 0; i <= 16; ++i) bar.stops.push_back(deviationColor(-range + 2 * range * i / 16.0, range));
  scene.color_bars.push_back(bar);
  scene.notes.push_back("CAD coloured by the signed deviation of the reconstruction (deviation.ply)");
  scene.layers.push_back({"deviation", std::move(colored), {200, 200, 200}});
  return scene;
}

void addFrusta(ViewerScene& scene, const CameraSet& cameras, const std::string& name) {
  if (cameras.empty()) return;
  const double depth = defaultFrustumDepth(cameras, scene);
  scene.lines.push_back(cameraFrusta(cameras, depth, name));
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", depth);
  scene.notes.push_back(std::to_string(cameras.size()) + " " + name + " as frusta (depth " + buf + ")");
}

}  // namespace

ViewerScene inspectionScene(const DeviationResult& r, double color_range, const std::string& units,
                            const std::string& title) {
  if (!(color_range > 0) || !std::isfinite(color_range))
    throw InputError("viewer: inspection color_range must be > 0, got " + std::to_string(color_range));
  if (r.signed_distance.size() != r.cad.vertices.size())
    throw InputError("viewer: inspection has " + std::to_string(r.signed_distance.size()) +
                     " deviations for " + std::to_string(r.cad.vertices.size()) + " CAD vertices");
  Mesh colored = r.cad;
  colored.normals.clear();
  colored.colors.resize(colored.vertices.size());
  for (std::size_t i = 0; i < colored.vertices.size(); ++i)
    colored.colors[i] = deviationColor(r.signed_distance[i], color_range);
  return coloredInspectionScene(std::move(colored), color_range, units, title);
}

ViewerScene fusionScene(const Mesh& tagged, const std::string& title, const CameraSet& scan_cameras) {
  ViewerScene scene;
  scene.title = title;
  if (tagged.hasLabels()) {
    Mesh mesh = triangulated(tagged);
    for (SurfaceTag tag : {SurfaceTag::Imaged, SurfaceTag::Occlusion}) {
      Mesh part;
      part.vertices = mesh.vertices;
      for (std::size_t f = 0; f < mesh.triangles.size(); ++f)
        if (mesh.triangle_labels[f] == static_cast<std::int32_t>(tag))
          part.triangles.push_back(mesh.triangles[f]);
      const Color c = tag == SurfaceTag::Imaged ? Color{90, 170, 255} : Color{255, 150, 40};
      scene.layers.push_back({toString(tag), std::move(part), c});  // the tag's colour, not the scan's
    }
    scene.notes.push_back(
        "surface tags of mesh.ply: imaged (seen by a scan) and occlusion (bounds unseen space)");
  } else {
    scene.notes.push_back("fused surface (no face tags)");
    scene.layers.push_back({"mesh", tagged, {200, 190, 170}});
  }
  addFrusta(scene, scan_cameras, "scans");
  return scene;
}

ViewerScene meshScene(const Mesh& mesh, const std::string& title, const CameraSet& cameras) {
  ViewerScene scene;
  scene.title = title;
  scene.notes.push_back(std::to_string(mesh.vertices.size()) + " vertices, " +
                        std::to_string(mesh.faceCount()) + " faces");
  scene.layers.push_back({"mesh", mesh, {200, 190, 170}});
  addFrusta(scene, cameras, "cameras");
  return scene;
}

ViewerScene workspacePointsScene(const std::string& path, const std::string& grid, std::size_t max_points) {
  if (!fs::exists(path)) throw IoError(path + ": no such file or folder");
  const std::string file = fs::is_directory(path) ? (fs::path(path) / "workspace.vdb").string() : path;
  const Workspace ws = Workspace::load(file);
  if (!ws.has(grid)) {
    std::string names;
    for (const std::string& n : ws.names()) names += (names.empty() ? "" : ", ") + n;
    throw InputError(file + ": no grid '" + grid + "' (grids: " + (names.empty() ? "none" : names) + ")");
  }
  ViewerScene scene;
  scene.title = fs::path(file).filename().string() + ": " + grid;
  std::size_t total = 0;
  ViewerLines points = activeVoxelPoints(*ws.base(grid), max_points, &total);
  points.name = grid;
  if (points.points.size() < total) {
    scene.notes.push_back("active voxels of grid '" + grid + "' decimated for display: " +
                          std::to_string(points.points.size()) + " of " + std::to_string(total) + " (every " +
                          std::to_string((total + max_points - 1) / max_points) + "th, budget " +
                          std::to_string(max_points) + ")");
  } else {
    scene.notes.push_back("all " + std::to_string(total) + " active voxels of grid '" + grid +
                          "' as points at their centres");
  }
  scene.lines.push_back(std::move(points));
  return scene;
}

ViewerScene loadViewerScene(const std::string& path, std::string* kind, Progress* progress) {
  if (!fs::exists(path)) throw IoError(path + ": no such file or folder");
  auto setKind = [&](const std::string& k) {
    if (kind) *kind = k;
  };
  if (fs::is_directory(path)) {
    const fs::path dir(path);
    const nlohmann::json report = readJsonIfPresent(dir / "report.json");
    const std::string command = report.is_object() ? report.value("command", std::string()) : std::string();
    if (fs::exists(dir / "deviation.ply")) {
      Mesh mesh = readMesh((dir / "deviation.ply").string());
      double range = 0;
      if (report.is_object()) {
        if (report.contains("color_range"))
          range = report["color_range"].get<double>();
        else if (report.contains("summary") && report["summary"].contains("color_range"))
          range = report["summary"]["color_range"].get<double>();
      }
      if (!(range > 0)) throw InputError((dir / "report.json").string() + ": no positive color_range");
      const std::string units = report.is_object() ? report.value("units", std::string()) : std::string();
      setKind("inspect");
      return coloredInspectionScene(std::move(mesh), range, units, "inspection: " + dir.filename().string());
    }
    if (fs::exists(dir / "mesh.ply")) {
      Mesh mesh = readMesh((dir / "mesh.ply").string());
      ViewerScene scene;
      scene.title = (command.empty() ? std::string("result") : command) + ": " + dir.filename().string();
      if (command == "fuse" && mesh.hasLabels()) {
        const std::string title = scene.title;
        scene = fusionScene(mesh, title);
        setKind("fuse");
      } else {
        scene.notes.push_back("mesh.ply");
        scene.layers.push_back({"mesh", std::move(mesh), {200, 190, 170}});
        setKind(command.empty() ? "mesh folder" : command);
      }
      return scene;
    }
    if (fs::exists(dir / "workspace.vdb")) {
      setKind("workspace");
      return workspaceScene((dir / "workspace.vdb").string(), progress);
    }
    throw InputError(path + ": a folder without deviation.ply, mesh.ply or workspace.vdb");
  }
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".vdb") {
    setKind("workspace");
    return workspaceScene(path, progress);
  }
  ViewerScene scene;
  scene.title = fs::path(path).filename().string();
  Mesh mesh = readMesh(path);
  scene.notes.push_back(std::to_string(mesh.vertices.size()) + " vertices, " +
                        std::to_string(mesh.faceCount()) + " faces");
  scene.layers.push_back({"mesh", std::move(mesh), {200, 190, 170}});
  setKind("mesh");
  return scene;
}

}  // namespace vdbscan
