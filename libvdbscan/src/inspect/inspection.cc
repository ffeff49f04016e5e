#include "vdbscan/inspect/inspection.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/svg.h"
#include "vdbscan/geometry/camera.h"
#include "vdbscan/geometry/eigen_json.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/geometry/rigid.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/ply_properties.h"

namespace vdbscan {

void InspectionOptions::validate() const {
  icp.validate();
  deviation.validate();
  if (!(min_component >= 0 && min_component <= 1))
    throw InputError("inspection option min_component must be in [0, 1]");
  if (!(min_inlier_fraction > 0 && min_inlier_fraction <= 1))
    throw InputError("inspection option min_inlier_fraction must be in (0, 1]");
  if (!(max_rms_fraction > 0 && max_rms_fraction <= 1))
    throw InputError("inspection option max_rms_fraction must be in (0, 1]");
  // A volume-preserving threshold needs no reference volume here: inspectCtVolume takes the
  // CAD's. Every other CT option is checked as extractCtSurface will.
  CtSurfaceOptions surface = ct;
  if (surface.threshold.method == ThresholdMethod::VolumePreserving && !surface.threshold.reference_volume) {
    surface.threshold.reference_volume = 1.0;
  }
  surface.validate();
}

std::string InspectionSummary::briefReport() const {
  std::string s;
  if (registration_failed) {
    s = "REGISTRATION FAILED: ";
    for (std::size_t k = 0; k < registration_problems.size(); ++k)
      s += (k ? "; " : "") + registration_problems[k];
    s += ". The deviations below do not measure the part.\n";
  }
  if (components_dropped) {
    s += "Dropped " + std::to_string(components_dropped) + " of " + std::to_string(components) +
         " reconstruction components (" + std::to_string(faces_dropped) + " faces)\n";
  }
  if (registered) s += icp.briefReport() + "\n";
  return s + deviation.briefReport();
}

nlohmann::json InspectionSummary::toJson() const {
  nlohmann::json j = deviation.toJson();
  j["registered"] = registered;
  if (registered) j["icp"] = icp.toJson();
  j["registration"] = {
      {"failed", registration_failed},
      {"problems", registration_problems},
      {"rms_limit", registration_rms_limit},
      {"inlier_fraction", icp.source_points ? double(icp.inliers) / icp.source_points : 0.0}};
  j["components"] = {
      {"count", components}, {"dropped", components_dropped}, {"faces_dropped", faces_dropped}};
  j["timings_s"] = {{"icp", seconds_icp},
                    {"deviation", seconds_deviation},
                    {"tree", deviation.seconds_tree},
                    {"queries", deviation.seconds_queries},
                    {"total", seconds}};
  return j;
}

Mesh dropSmallComponents(const Mesh& mesh, double min_fraction, std::size_t* dropped,
                         std::size_t* faces_dropped, std::size_t* components) {
  std::size_t count = 0;
  const std::vector<int> label = faceComponents(mesh, &count);
  std::vector<double> area(count, 0.0);
  const std::size_t nt = mesh.triangles.size();
  auto tri_area = [&](int a, int b, int c) {
    return 0.5 * (mesh.vertices[b] - mesh.vertices[a]).cross(mesh.vertices[c] - mesh.vertices[a]).norm();
  };
  for (std::size_t f = 0; f < nt; ++f) {
    const auto& t = mesh.triangles[f];
    area[label[f]] += tri_area(t[0], t[1], t[2]);
  }
  for (std::size_t f = 0; f < mesh.quads.size(); ++f) {
    const auto& q = mesh.quads[f];
    area[label[nt + f]] += tri_area(q[0], q[1], q[2]) + tri_area(q[0], q[2], q[3]);
  }
  const double largest = count ? *std::max_element(area.begin(), area.end()) : 0.0;
  std::vector<char> keep(count, 0);
  std::size_t n_dropped = 0;
  for (std::size_t c = 0; c < count; ++c) {
    // The largest is always kept.
    keep[c] = area[c] >= min_fraction * largest;
    n_dropped += !keep[c];
  }
  Mesh out;
  std::vector<int> remap(mesh.vertices.size(), -1);
  auto vertex = [&](int v) {
    if (remap[v] < 0) {
      remap[v] = static_cast<int>(out.vertices.size());
      out.vertices.push_back(mesh.vertices[v]);
      if (mesh.hasNormals()) out.normals.push_back(mesh.normals[v]);
      if (mesh.hasColors()) out.colors.push_back(mesh.colors[v]);
    }
    return remap[v];
  };
  std::size_t n_faces = 0;
  for (std::size_t f = 0; f < nt; ++f) {
    if (!keep[label[f]]) {
      ++n_faces;
      continue;
    }
    const auto& t = mesh.triangles[f];
    out.triangles.emplace_back(vertex(t[0]), vertex(t[1]), vertex(t[2]));
    if (!mesh.triangle_labels.empty()) out.triangle_labels.push_back(mesh.triangle_labels[f]);
  }
  for (std::size_t f = 0; f < mesh.quads.size(); ++f) {
    if (!keep[label[nt + f]]) {
      ++n_faces;
      continue;
    }
    const auto& q = mesh.quads[f];
    out.quads.emplace_back(vertex(q[0]), vertex(q[1]), vertex(q[2]), vertex(q[3]));
    if (!mesh.quad_labels.empty()) out.quad_labels.push_back(mesh.quad_labels[f]);
  }
  if (dropped) *dropped = n_dropped;
  if (faces_dropped) *faces_dropped = n_faces;
  if (components) *components = count;
  return out;
}

namespace {

// The verdict on a registration (InspectionOptions: min_inlier_fraction, max_rms_fraction).
void judgeRegistration(const IcpSummary& icp, const Mesh& cad, const InspectionOptions& o,
                       InspectionSummary* s) {
  std::ostringstream m;
  m.precision(4);
  s->registration_rms_limit = o.max_rms_fraction * cad.bounds().diagonal().norm();
  auto problem = [&](const std::ostringstream& text) { s->registration_problems.push_back(text.str()); };
  if (icp.termination != Termination::Converged) {
    m << "ICP stopped at " << icp.iterations << " iterations (" << toString(icp.termination)
      << ") without converging";
    problem(m);
  }
  const double fraction = icp.source_points ? double(icp.inliers) / icp.source_points : 0.0;
  if (fraction < o.min_inlier_fraction) {
    m.str("");
    m << "only " << 100 * fraction << " % of the points kept as pairs (at least "
      << 100 * o.min_inlier_fraction << " % expected)";
    problem(m);
  }
  if (!(icp.final_rms_distance <= s->registration_rms_limit)) {
    m.str("");
    m << "RMS distance of the kept pairs " << icp.final_rms_distance << " exceeds "
      << s->registration_rms_limit << " (" << 100 * o.max_rms_fraction << " % of the CAD diagonal)";
    problem(m);
  }
  s->registration_failed = !s->registration_problems.empty();
  if (s->registration_failed && o.icp.coarse != CoarseAlignment::Global) {
    s->registration_problems.push_back("a start from any pose is coarse = global (--coarse global)");
  }
}

}  // namespace

InspectionResult inspectMesh(const Mesh& reconstruction, const Mesh& cad, const InspectionOptions& options,
                             InspectionSummary* summary, Progress* progress) {
  const auto t_start = std::chrono::steady_clock::now();
  options.validate();
  reconstruction.validate("reconstruction");
  cad.validate("CAD");
  if (reconstruction.faceCount() == 0) throw InputError("reconstruction: no faces");
  if (cad.faceCount() == 0) throw InputError("CAD: no faces");
  InspectionResult r;
  InspectionSummary s;
  Mesh recon = options.min_component > 0
                   ? dropSmallComponents(reconstruction, options.min_component, &s.components_dropped,
                                         &s.faces_dropped, &s.components)
                   : reconstruction;
  recon.normals.clear();
  recon.colors.clear();
  if (options.register_icp) {
    const auto t0 = std::chrono::steady_clock::now();
    IcpOptions icp = options.icp;
    icp.parallelism = options.parallelism;
    // Only vertices used by a face: a mesh file may carry stray points.
    std::vector<char> used(recon.vertices.size(), 0);
    for (const auto& t : recon.triangles)
      for (int k = 0; k < 3; ++k) used[t[k]] = 1;
    for (const auto& q : recon.quads)
      for (int k = 0; k < 4; ++k) used[q[k]] = 1;
    std::vector<Eigen::Vector3d> pts;
    for (std::size_t i = 0; i < recon.vertices.size(); ++i)
      if (used[i]) pts.push_back(recon.vertices[i]);
    r.cad_from_reconstruction = alignIcp(pts, IcpTarget::fromMesh(cad), icp, &s.icp, progress);
    s.registered = true;
    judgeRegistration(s.icp, cad, options, &s);
    recon.transform(r.cad_from_reconstruction);
    s.seconds_icp = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const auto t1 = std::chrono::steady_clock::now();
  DeviationOptions dev = options.deviation;
  dev.parallelism = options.parallelism;
  r.deviation = measureDeviation(recon, cad, dev, &s.deviation, progress);
  s.seconds_deviation = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (summary) *summary = std::move(s);
  return r;
}

InspectionResult inspectCtVolume(const openvdb::FloatGrid& density, const Mesh& cad,
                                 const InspectionOptions& options, InspectionSummary* summary,
                                 Progress* progress) {
  const auto t_start = std::chrono::steady_clock::now();
  options.validate();
  CtSurfaceOptions ct = options.ct;
  if (ct.threshold.method == ThresholdMethod::VolumePreserving && !ct.threshold.reference_volume) {
    ct.threshold.reference_volume = std::abs(enclosedVolume(cad));
  }
  ct.parallelism = options.parallelism;
  CtSurfaceSummary ct_summary;
  Mesh recon = extractCtSurface(density, ct, &ct_summary, progress);
  InspectionSummary s;
  InspectionResult r = inspectMesh(recon, cad, options, &s, progress);
  r.reconstruction = std::move(recon);
  s.ct = std::move(ct_summary);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (summary) *summary = std::move(s);
  return r;
}

void ReportOptions::validate() const {
  if (!(color_range >= 0) || !std::isfinite(color_range))
    throw InputError("report option color_range must be >= 0 (0 = automatic)");
  if (image_size < 64 || image_size > 4096) throw InputError("report option image_size must be in 64..4096");
  if (histogram_bins < 4 || histogram_bins > 1000)
    throw InputError("report option histogram_bins must be in 4..1000");
}

double reportColorRange(const DeviationResult& result, const ReportOptions& options) {
  if (options.color_range > 0) return options.color_range;
  std::vector<double> a;
  for (double d : result.signed_distance)
    if (!std::isnan(d)) a.push_back(std::abs(d));
  if (a.empty()) return 1e-12;
  const std::size_t k = static_cast<std::size_t>(std::ceil(0.95 * a.size())) - 1;
  std::nth_element(a.begin(), a.begin() + k, a.end());
  return std::max(1e-12, a[k]);
}

namespace {

std::string fmt(double v, int digits = 4) {
  if (std::isnan(v)) return "&ndash;";
  std::ostringstream s;
  s << std::setprecision(digits) << v;
  return s.str();
}

std::string colorHex(const Color& c) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c[0], c[1], c[2]);
  return buf;
}

// An SVG histogram of the signed deviations, bars coloured as the views.
std::string histogramSvg(const DeviationResult& r, const DeviationStats& overall, double color_range,
                         int bins, const std::string& units) {
  const double lim = std::max({std::abs(overall.max_negative), std::abs(overall.max_positive), 1e-12});
  HistogramChart chart;
  chart.lo = -lim;
  chart.bin_width = 2 * lim / bins;
  chart.counts.assign(bins, 0.0);
  for (double v : r.signed_distance) {
    if (std::isnan(v)) continue;
    chart.counts[std::clamp(static_cast<int>((v + lim) / (2 * lim) * bins), 0, bins - 1)] += 1;
  }
  for (int b = 0; b < bins; ++b) {
    chart.bar_colors.push_back(colorHex(deviationColor(-lim + (b + 0.5) * 2 * lim / bins, color_range)));
  }
  chart.width = 640;
  chart.height = 240;
  chart.x_label = "signed deviation" + (units.empty() ? "" : " (" + units + ")") +
                  ", positive = reconstruction outside the CAD";
  chart.y_label = "vertices";
  return histogramChartSvg(chart);
}

std::string colorBarSvg(double range, const std::string& units) {
  std::ostringstream s;
  const int W = 480, H = 46, pad = 40;  // room for the end labels
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H
    << "' font-family='sans-serif' font-size='11'><defs><linearGradient id='bar'>";
  for (int k = 0; k <= 8; ++k) {
    s << "<stop offset='" << k / 8.0 << "' stop-color='"
      << colorHex(deviationColor(-range + k * range / 4, range)) << "'/>";
  }
  s << "</linearGradient></defs><rect x='" << pad << "' y='4' width='" << W - 2 * pad
    << "' height='18' fill='url(#bar)' stroke='black'/>";
  for (int k = 0; k <= 4; ++k) {
    const double x = pad + (W - 2 * pad) * k / 4.0;
    s << "<text x='" << x << "' y='38' text-anchor='middle'>"
      << (k == 0   ? "&le; "
          : k == 4 ? "&ge; "
                   : "")
      << fmt(-range + k * range / 2, 3) << (k == 2 && !units.empty() ? " " + xmlEscape(units) : "")
      << "</text>";
  }
  s << "</svg>";
  return s.str();
}

}  // namespace

nlohmann::json inspectionJson(const InspectionResult& result, const InspectionSummary& summary,
                              const ReportOptions& options) {
  nlohmann::json j = summary.toJson();
  j["units"] = options.units;
  j["color_range"] = reportColorRange(result.deviation, options);
  j["cad_from_reconstruction"] = matrixJson(result.cad_from_reconstruction);
  return j;
}

void writeDeviationPly(const std::string& path, const DeviationResult& r, double color_range) {
  Mesh colored = r.cad;
  colored.colors.resize(colored.vertices.size());
  PlyVertexProperty deviation{"deviation", PlyScalarType::Float32, r.signed_distance};
  PlyVertexProperty classes{"class", PlyScalarType::UInt8, {}};
  classes.values.reserve(r.classes.size());
  for (std::size_t i = 0; i < colored.vertices.size(); ++i) {
    colored.colors[i] = deviationColor(r.signed_distance[i], color_range);
    classes.values.push_back(static_cast<double>(r.classes[i]));
  }
  PlyPropertiesOptions o;
  o.comments = {
      "vdbscan inspect: deviation = signed distance to the reconstruction (positive outside the CAD), "
      "class 0 planar 1 curved 2 edge 3 corner"};
  writePlyWithProperties(path, colored, {deviation, classes}, o);
}

std::vector<RgbImage> renderDeviationViews(const DeviationResult& r, const ReportOptions& options) {
  options.validate();
  const double color_range = reportColorRange(r, options);
  const int size = options.image_size;
  Mesh colored = r.cad;
  colored.normals.clear();
  colored.colors.resize(colored.vertices.size());
  for (std::size_t i = 0; i < colored.vertices.size(); ++i) {
    colored.colors[i] = deviationColor(r.signed_distance[i], color_range);
  }
  const Eigen::AlignedBox3d box = colored.bounds();
  const Eigen::Vector3d centre = box.center();
  const double radius = std::max(0.5 * box.diagonal().norm(), 1e-12);
  // The bounding sphere fills 90 % of the image at distance 3 radii.
  const double dist = 3 * radius;
  const double half_angle = std::asin(1.0 / 3.0) / 0.9;
  const double f = 0.5 * size / std::tan(half_angle);
  Eigen::Matrix3d K;
  K << f, 0, 0.5 * size - 0.5, 0, f, 0.5 * size - 0.5, 0, 0, 1;
  MeshPreviewOptions preview;
  preview.parallelism = options.parallelism;
  std::vector<RgbImage> out;
  for (const Eigen::Vector3d& dir : {Eigen::Vector3d(1, -1, 0.8), Eigen::Vector3d(-1, 1, 0.8),
                                     Eigen::Vector3d(1, 1, -0.8), Eigen::Vector3d(-1, -1, -0.8)}) {
    const Camera cam =
        Camera::lookAt(centre + dist * dir.normalized(), centre, Eigen::Vector3d::UnitZ(), K, size, size);
    out.push_back(renderMeshPreview(colored, cam, preview));
  }
  return out;
}

std::string base64Encode(const std::string& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) |
                       (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += table[v >> 18];
    out += table[(v >> 12) & 63];
    out += table[(v >> 6) & 63];
    out += table[v & 63];
  }
  if (i < bytes.size()) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += table[v >> 18];
    out += table[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? table[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string inspectionHtml(const InspectionResult& result, const InspectionSummary& summary,
                           const ReportOptions& options) {
  options.validate();
  const DeviationResult& d = result.deviation;
  const DeviationSummary& ds = summary.deviation;
  const double range = reportColorRange(d, options);
  const std::string u = options.units.empty() ? "" : " " + xmlEscape(options.units);
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>" << xmlEscape(options.title)
    << "</title><style>body{font-family:sans-serif;margin:24px;color:#222;max-width:1100px}"
       "table{border-collapse:collapse;margin:8px 0 18px}td,th{border:1px solid #bbb;padding:4px "
       "10px;text-align:right}"
       "th{background:#eee}td:first-child,th:first-child{text-align:left}.views img{margin:4px;border:1px "
       "solid #ccc}"
       "h2{margin-top:28px}.note{color:#555;font-size:90%}</style></head><body>\n";
  h << "<h1>" << xmlEscape(options.title) << "</h1>\n";
  if (summary.registration_failed) {
    const IcpSummary& s = summary.icp;
    h << "<div id='registration-failed' style='background:#fde8e8;border:3px solid #c00;color:#900;"
         "padding:10px 16px;margin:12px 0'><h2 style='margin:0 0 6px'>Registration failed: the deviations "
         "below do not measure the part</h2><ul>";
    for (const std::string& p : summary.registration_problems) h << "<li>" << xmlEscape(p) << "</li>";
    h << "</ul><p>ICP: " << s.iterations << " iterations (" << toString(s.termination) << "), RMS "
      << fmt(s.initial_rms) << " &rarr; " << fmt(s.final_rms_distance) << u << " (limit "
      << fmt(summary.registration_rms_limit) << u << "), " << s.inliers << " of " << s.source_points
      << " pairs kept.</p></div>\n";
  }
  if (!options.inputs.empty()) {
    h << "<table>";
    for (const auto& [k, v] : options.inputs)
      h << "<tr><th>" << xmlEscape(k) << "</th><td>" << xmlEscape(v) << "</td></tr>";
    h << "</table>\n";
  }
  h << "<h2>Deviation from the CAD model</h2>\n<p class='note'>Distance from each CAD vertex to the closest "
       "point of "
       "the reconstruction, signed by the CAD normal (positive: the reconstruction is outside the CAD "
       "model). "
       "Median and 80 % are quantiles of the absolute distance.</p>\n";
  h << "<table><tr><th>vertices</th><th>count</th><th>share</th><th>median (50 %)" << u << "</th><th>80 %"
    << u << "</th><th>max +" << u << "</th><th>max &minus;" << u << "</th><th>mean" << u << "</th><th>RMS"
    << u << "</th></tr>\n";
  auto row = [&](const std::string& name, const DeviationStats& s) {
    h << "<tr><td>" << name << "</td><td>" << s.count << "</td><td>"
      << fmt(ds.overall.count ? 100.0 * s.count / ds.overall.count : 0.0, 3) << " %</td><td>" << fmt(s.median)
      << "</td><td>" << fmt(s.p80) << "</td><td>" << fmt(s.max_positive) << "</td><td>" << fmt(s.max_negative)
      << "</td><td>" << fmt(s.mean) << "</td><td>" << fmt(s.rms) << "</td></tr>\n";
  };
  row("<b>overall</b>", ds.overall);
  for (int c = 0; c < kVertexClassCount; ++c) row(toString(static_cast<VertexClass>(c)), ds.per_class[c]);
  h << "</table>\n";
  if (ds.missing) {
    h << "<p>" << ds.missing << " CAD vertices have no reconstruction within reach (left out, grey).</p>\n";
  }
  h << "<h2>Distribution</h2>\n"
    << histogramSvg(d, ds.overall, range, options.histogram_bins, options.units) << "\n";
  h << "<h2>Views</h2>\n<div>" << colorBarSvg(range, options.units) << "</div>\n<div class='views'>";
  ReportOptions views = options;
  views.color_range = range;
  for (const RgbImage& img : renderDeviationViews(d, views)) {
    std::vector<unsigned char> png;
    cv::imencode(".png", toBgrMat(img), png);
    h << "<img alt='CAD coloured by deviation' width='" << options.image_size << "' height='"
      << options.image_size << "' src='data:image/png;base64,"
      << base64Encode(std::string(png.begin(), png.end())) << "'>";
  }
  h << "</div>\n";
  h << "<h2>Registration</h2>\n";
  if (summary.registered) {
    const IcpSummary& s = summary.icp;
    h << "<table><tr><th>ICP</th><td>" << s.iterations << " iterations, " << toString(s.termination)
      << "</td></tr>"
      << "<tr><th>pairs kept</th><td>" << s.inliers << " of " << s.source_points << " (limit "
      << fmt(s.rejection_distance) << u << ")</td></tr><tr><th>RMS before / after</th><td>"
      << fmt(s.initial_rms) << " / " << fmt(s.final_rms_distance) << u
      << "</td></tr><tr><th>rotation</th><td>"
      << fmt(rotationAngleDeg(result.cad_from_reconstruction.linear()))
      << "&deg;</td></tr><tr><th>scale</th><td>" << fmt(s.scale, 8) << "</td></tr></table>\n";
  } else {
    h << "<p>Not registered: the reconstruction was measured where it is.</p>\n";
  }
  h << "<p>cad_from_reconstruction:</p><table>";
  for (int i = 0; i < 4; ++i) {
    h << "<tr>";
    for (int k = 0; k < 4; ++k) h << "<td>" << fmt(result.cad_from_reconstruction(i, k), 9) << "</td>";
    h << "</tr>";
  }
  h << "</table>\n<p class='note'>Vertex classes from the sum of absolute dihedral angles around each CAD "
       "vertex "
       "(Delingette et al.). Written by vdbscan "
    << VDBSCAN_VERSION << ".</p>\n</body></html>\n";
  return h.str();
}

void writeInspectionReport(const std::string& out_dir, const InspectionResult& result,
                           const InspectionSummary& summary, const ReportOptions& options) {
  options.validate();
  makeDirectories(out_dir);
  const double range = reportColorRange(result.deviation, options);
  writeTextAtomically(out_dir + "/report.json", inspectionJson(result, summary, options).dump(2) + "\n");
  writeTextAtomically(out_dir + "/report.html", inspectionHtml(result, summary, options));
  writeDeviationPly(out_dir + "/deviation.ply", result.deviation, range);
}

}  // namespace vdbscan
