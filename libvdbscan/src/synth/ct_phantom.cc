#include "vdbscan/synth/ct_phantom.h"

#include <tbb/enumerable_thread_specific.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <sstream>
#include <vector>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/ct/filters.h"
#include "vdbscan/geometry/eigen_json.h"

namespace vdbscan {

namespace ct_phantom_internal {

/// A triangle of the scanned mesh: x of its vertices and their (y, z) projection.
struct ProjectedTriangle {
  double x[3];
  double y[3];
  double z[3];
  double zmin, zmax, ymin, ymax;
};

/// Sign of the edge function of the directed edge a -> b at point p, as if p were moved by the
/// infinitesimal (eps, eps^2) in (y, z) (simulation of simplicity): never 0 for a proper edge.
/// The value is computed with the endpoints in a canonical order and negated for the other
/// direction, so the two triangles sharing an edge see exactly opposite values: every sample
/// point lies in exactly one of two triangles meeting at an edge (or in both / neither across a
/// fold), never on a crack.
inline int edgeSign(double ay, double az, double by, double bz, double py, double pz, double* value) {
  bool flip = false;
  if (by < ay || (by == ay && bz < az)) {
    std::swap(ay, by);
    std::swap(az, bz);
    flip = true;
  }
  const double e = (by - ay) * (pz - az) - (bz - az) * (py - ay);
  int s;
  if (e != 0.0) {
    s = e > 0.0 ? 1 : -1;
  } else if (bz != az) {
    s = (bz - az) > 0.0 ? -1 : 1;  // d e / d eps = -(bz - az)
  } else {
    s = (by - ay) > 0.0 ? 1 : -1;  // d e / d eps^2 = (by - ay)
  }
  *value = flip ? -e : e;
  return flip ? -s : s;
}

struct Crossing {
  std::uint32_t row;  ///< sub-row index within the slice
  float sign;         ///< +1 entering (winding up), -1 leaving
  double x;
};

std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// In-place separable convolution of an nx * ny image (x fastest) with zero outside.
void blurSlice(std::vector<double>* img, int nx, int ny, const std::vector<double>& kx,
               const std::vector<double>& ky, std::vector<double>* tmp) {
  const int rx = int(kx.size() / 2), ry = int(ky.size() / 2);
  std::vector<double>& t = *tmp;
  t.assign(img->size(), 0.0);
  const std::vector<double>& a = *img;
  if (rx > 0) {
    for (int j = 0; j < ny; ++j) {
      const double* row = a.data() + std::size_t(j) * nx;
      double* out = t.data() + std::size_t(j) * nx;
      for (int i = 0; i < nx; ++i) {
        double s = 0.0;
        const int lo = std::max(-rx, -i), hi = std::min(rx, nx - 1 - i);
        for (int d = lo; d <= hi; ++d) s += kx[d + rx] * row[i + d];
        out[i] = s;
      }
    }
  } else {
    t = a;
  }
  std::vector<double>& b = *img;
  if (ry > 0) {
    for (int j = 0; j < ny; ++j) {
      double* out = b.data() + std::size_t(j) * nx;
      std::fill(out, out + nx, 0.0);
      const int lo = std::max(-ry, -j), hi = std::min(ry, ny - 1 - j);
      for (int d = lo; d <= hi; ++d) {
        const double w = ky[d + ry];
        const double* row = t.data() + std::size_t(j + d) * nx;
        for (int i = 0; i < nx; ++i) out[i] += w * row[i];
      }
    }
  } else {
    b = t;
  }
}

}  // namespace ct_phantom_internal

using namespace ct_phantom_internal;

void CtPhantomOptions::validate() const {
  for (int a = 0; a < 3; ++a) {
    if (!(spacing[a] > 0.0) || !std::isfinite(spacing[a])) {
      throw InputError("ct phantom spacing must be positive and finite on every axis");
    }
  }
  auto nonNegative = [](double v, const char* name) {
    if (!(v >= 0.0) || !std::isfinite(v)) {
      throw InputError(std::string("ct phantom ") + name + " must be finite and >= 0, got " +
                       std::to_string(v));
    }
  };
  nonNegative(slice_thickness, "slice_thickness");
  nonNegative(blur_sigma, "blur_sigma");
  nonNegative(noise_sigma, "noise_sigma");
  nonNegative(margin, "margin");
  if (!std::isfinite(tilt_deg)) throw InputError("ct phantom tilt_deg must be finite");
  if (!std::isfinite(background_value) || !std::isfinite(material_value)) {
    throw InputError("ct phantom background_value and material_value must be finite");
  }
  if (!(material_value > background_value)) {
    throw InputError("ct phantom material_value (" + std::to_string(material_value) +
                     ") must be above background_value (" + std::to_string(background_value) + ")");
  }
  if (subsamples < 1 || subsamples > 256) {
    throw InputError("ct phantom subsamples must be in 1..256, got " + std::to_string(subsamples));
  }
  if (slice_subsamples < 1 || slice_subsamples > 1024) {
    throw InputError("ct phantom slice_subsamples must be in 1..1024, got " +
                     std::to_string(slice_subsamples));
  }
  if (grid_name.empty()) throw InputError("ct phantom grid_name must not be empty");
  if (grid_background && !std::isfinite(*grid_background)) {
    throw InputError("ct phantom grid_background must be finite");
  }
  if (fov_padding && !(std::isfinite(*fov_padding) && *fov_padding < background_value)) {
    throw InputError("ct phantom fov_padding must be finite and below background_value");
  }
}

nlohmann::json CtPhantomOptions::toJson() const {
  nlohmann::json j = {{"spacing", {spacing[0], spacing[1], spacing[2]}},
                      {"slice_thickness", slice_thickness},
                      {"blur_sigma", blur_sigma},
                      {"tilt_deg", tilt_deg},
                      {"background_value", background_value},
                      {"material_value", material_value},
                      {"noise_sigma", noise_sigma},
                      {"margin", margin},
                      {"seed", seed},
                      {"subsamples", subsamples},
                      {"slice_subsamples", slice_subsamples},
                      {"grid_name", grid_name}};
  if (grid_background) j["grid_background"] = *grid_background;
  if (fov_padding) j["fov_padding"] = *fov_padding;
  return j;
}

nlohmann::json CtPhantomSummary::toJson() const {
  return {{"dims", {dims.x(), dims.y(), dims.z()}},
          {"origin", {origin[0], origin[1], origin[2]}},
          {"scan_from_part", matrixJson(scan_from_part.matrix())},
          {"part_volume", part_volume},
          {"coverage_volume", coverage_volume},
          {"active_voxels", active_voxels},
          {"seconds", seconds}};
}

std::string CtPhantomSummary::briefReport() const {
  std::ostringstream os;
  os << dims.x() << "x" << dims.y() << "x" << dims.z() << " samples, " << active_voxels
     << " active voxels; part volume " << part_volume << ", coverage volume " << coverage_volume << "; "
     << seconds << " s";
  return os.str();
}

openvdb::FloatGrid::Ptr makeCtPhantom(const Mesh& part, const CtPhantomOptions& options,
                                      CtPhantomSummary* summary, Progress* progress) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  part.validate("ct phantom mesh");
  Mesh mesh = part;
  mesh.triangulate();
  if (mesh.triangles.empty()) throw InputError("ct phantom: the mesh has no faces");

  // Volume centroid (signed tetrahedra from the origin), the pivot of the tilt.
  double six_v = 0.0;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d& b = mesh.vertices[t[1]];
    const Eigen::Vector3d& c = mesh.vertices[t[2]];
    const double d = a.dot(b.cross(c));
    six_v += d;
    moment += d * (a + b + c) / 4.0;
  }
  if (six_v == 0.0) throw InputError("ct phantom: the mesh encloses no volume (is it closed?)");
  const Eigen::Vector3d centroid = moment / six_v;
  const double part_volume = std::abs(six_v) / 6.0;
  const Eigen::Isometry3d scan_from_part =
      Eigen::Translation3d(centroid) *
      Eigen::AngleAxisd(options.tilt_deg * M_PI / 180.0, Eigen::Vector3d::UnitX()) *
      Eigen::Translation3d(-centroid);
  for (auto& v : mesh.vertices) v = scan_from_part * v;

  Eigen::AlignedBox3d box;
  for (const auto& v : mesh.vertices) box.extend(v);
  const openvdb::Vec3d sp = options.spacing;
  openvdb::Vec3d origin;
  openvdb::Coord dims;
  for (int a = 0; a < 3; ++a) {
    const double lo = box.min()[a] - options.margin, hi = box.max()[a] + options.margin;
    const double i0 = std::floor(lo / sp[a]);
    const double n = std::floor(hi / sp[a]) - i0 + 1.0;
    if (n > 1e6) throw InputError("ct phantom: more than 1e6 samples along one axis; raise the spacing");
    origin[a] = i0 * sp[a];
    dims[a] = int(n);
  }

  std::vector<ProjectedTriangle> tris;
  tris.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    ProjectedTriangle p;
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d& v = mesh.vertices[t[c]];
      p.x[c] = v.x();
      p.y[c] = v.y();
      p.z[c] = v.z();
    }
    p.zmin = std::min({p.z[0], p.z[1], p.z[2]});
    p.zmax = std::max({p.z[0], p.z[1], p.z[2]});
    p.ymin = std::min({p.y[0], p.y[1], p.y[2]});
    p.ymax = std::max({p.y[0], p.y[1], p.y[2]});
    tris.push_back(p);
  }

  // The volume is written dense (NRRD) and mostly stored: refuse what cannot fit before any
  // work (issue #23: --spacing 2e-5 ran for a minute and 7.6 GB, then std::bad_alloc).
  checkAllocation(checkedProduct({std::uint64_t(dims.x()), std::uint64_t(dims.y()), std::uint64_t(dims.z()),
                                  sizeof(float)},
                                 "ct phantom volume"),
                  "ct phantom: a " + std::to_string(dims.x()) + "x" + std::to_string(dims.y()) + "x" +
                      std::to_string(dims.z()) + " volume of float samples",
                  "raise the spacing");
  const int nx = dims.x(), ny = dims.y(), nz = dims.z();
  const int sub_y = options.subsamples;
  const int sub_z =
      options.slice_subsamples > 0 && options.slice_thickness > 0.0 ? options.slice_subsamples : 1;
  const double hy = sp[1] / sub_y;
  const double y_first = origin[1] - 0.5 * sp[1] + 0.5 * hy;  // sub-row s at y_first + s * hy
  const int rows_y = ny * sub_y;
  const double thick = options.slice_thickness;
  const std::vector<double> kx = gaussianKernel(options.blur_sigma / sp[0]);
  const std::vector<double> ky = gaussianKernel(options.blur_sigma / sp[1]);
  const double bg = options.background_value;
  const float store_floor =
      float(options.grid_background.value_or(options.fov_padding ? *options.fov_padding - 1 : bg));
  // The field of view: the circle inscribed in the slice, in index units about its centre.
  const double fov_cx = 0.5 * (nx - 1), fov_cy = 0.5 * (ny - 1);
  const double fov_r = 0.5 * std::min(nx * sp[0], ny * sp[1]);
  const double range = options.material_value - options.background_value;
  const double inv_samples = 1.0 / (double(sub_y) * double(sub_z));

  struct Local {
    openvdb::FloatGrid::Ptr grid;
    std::vector<Crossing> crossings, sorted;
    std::vector<std::uint32_t> start;
    std::vector<double> full, frac, cover, tmp;
    bool open_row = false;
  };
  tbb::enumerable_thread_specific<Local> locals([&] {
    Local l;
    l.grid = openvdb::FloatGrid::create(store_floor);
    return l;
  });
  // Coverage summed per slice, then over the slices in order: the same total for any threads.
  std::vector<double> slice_coverage(std::size_t(nz), 0.0);

  auto scanSlice = [&](int k, Local& L) {
    const double zk = origin[2] + k * sp[2];
    const double hz = sub_z > 1 || thick > 0.0 ? thick / sub_z : 0.0;
    const double z_first = zk - 0.5 * thick + 0.5 * hz;  // sub-plane s at z_first + s * hz
    const double zlo = zk - 0.5 * thick, zhi = zk + 0.5 * thick;
    const std::size_t rows = std::size_t(rows_y) * sub_z;  // row = sz * rows_y + sy
    L.crossings.clear();
    for (const ProjectedTriangle& t : tris) {
      if (t.zmax < zlo || t.zmin > zhi) continue;
      const int sz0 = sub_z == 1 ? 0 : std::max(0, int(std::floor((t.zmin - z_first) / hz)));
      const int sz1 = sub_z == 1 ? 0 : std::min(sub_z - 1, int(std::ceil((t.zmax - z_first) / hz)));
      const int sy0 = std::max(0, int(std::floor((t.ymin - y_first) / hy)));
      const int sy1 = std::min(rows_y - 1, int(std::ceil((t.ymax - y_first) / hy)));
      for (int sz = sz0; sz <= sz1; ++sz) {
        const double pz = sub_z == 1 ? zk : z_first + sz * hz;
        if (pz < t.zmin || pz > t.zmax) continue;
        for (int sy = sy0; sy <= sy1; ++sy) {
          const double py = y_first + sy * hy;
          double e0, e1, e2;
          const int s0 = edgeSign(t.y[1], t.z[1], t.y[2], t.z[2], py, pz, &e0);
          const int s1 = edgeSign(t.y[2], t.z[2], t.y[0], t.z[0], py, pz, &e1);
          if (s0 != s1) continue;
          const int s2 = edgeSign(t.y[0], t.z[0], t.y[1], t.z[1], py, pz, &e2);
          if (s2 != s0) continue;
          const double w = e0 + e1 + e2;
          double x;
          if (w != 0.0) {
            x = (e0 * t.x[0] + e1 * t.x[1] + e2 * t.x[2]) / w;
          } else {
            x = (t.x[0] + t.x[1] + t.x[2]) / 3.0;  // a point-sized triangle
          }
          // Edge functions positive = counter-clockwise in (y, z) = normal along +x = leaving
          // an outward mesh when walking along +x.
          L.crossings.push_back({std::uint32_t(std::size_t(sz) * rows_y + sy), s0 > 0 ? -1.0f : 1.0f, x});
        }
      }
    }
    // Counting sort by row, then each row's few crossings by x.
    L.start.assign(rows + 1, 0);
    for (const Crossing& c : L.crossings) ++L.start[c.row + 1];
    for (std::size_t r = 0; r < rows; ++r) L.start[r + 1] += L.start[r];
    L.sorted.resize(L.crossings.size());
    {
      std::vector<std::uint32_t> fill(L.start.begin(), L.start.end() - 1);
      for (const Crossing& c : L.crossings) L.sorted[fill[c.row]++] = c;
    }
    // Per pixel row: full-voxel runs as a difference array, partial voxels as fractions.
    L.cover.assign(std::size_t(nx) * ny, 0.0);
    L.full.assign(std::size_t(nx) + 1, 0.0);
    L.frac.assign(std::size_t(nx), 0.0);
    const double x_lo = -0.5, x_hi = nx - 0.5;  // index units
    auto addSpan = [&](double xa, double xb) {
      double ua = std::max(x_lo, (xa - origin[0]) / sp[0]);
      double ub = std::min(x_hi, (xb - origin[0]) / sp[0]);
      if (!(ub > ua)) return;
      const int i0 = std::min(nx - 1, int(std::floor(ua + 0.5)));
      const int i1 = std::min(nx - 1, int(std::floor(ub + 0.5)));
      if (i0 == i1) {
        L.frac[i0] += ub - ua;
        return;
      }
      L.frac[i0] += (i0 + 0.5) - ua;
      L.frac[i1] += ub - (i1 - 0.5);
      L.full[i0 + 1] += 1.0;
      L.full[i1] -= 1.0;
    };
    for (int j = 0; j < ny; ++j) {
      std::fill(L.full.begin(), L.full.end(), 0.0);
      std::fill(L.frac.begin(), L.frac.end(), 0.0);
      bool any = false;
      for (int sz = 0; sz < sub_z; ++sz) {
        for (int s = 0; s < sub_y; ++s) {
          const std::size_t row = std::size_t(sz) * rows_y + std::size_t(j) * sub_y + s;
          Crossing* b = L.sorted.data() + L.start[row];
          Crossing* e = L.sorted.data() + L.start[row + 1];
          if (b == e) continue;
          any = true;
          std::sort(b, e, [](const Crossing& p, const Crossing& q) {
            return p.x < q.x || (p.x == q.x && p.sign > q.sign);
          });
          int winding = 0;
          double enter = 0.0;
          for (Crossing* c = b; c != e; ++c) {
            const int before = winding;
            winding += int(c->sign);
            if (before == 0 && winding != 0) enter = c->x;
            if (before != 0 && winding == 0) addSpan(enter, c->x);
          }
          if (winding != 0) L.open_row = true;
        }
      }
      if (!any) continue;
      double run = 0.0;
      double* out = L.cover.data() + std::size_t(j) * nx;
      for (int i = 0; i < nx; ++i) {
        run += L.full[i];
        out[i] = (run + L.frac[i]) * inv_samples;
      }
    }
    double coverage = 0.0;
    for (double c : L.cover) coverage += c;
    slice_coverage[std::size_t(k)] = coverage;
    blurSlice(&L.cover, nx, ny, kx, ky, &L.tmp);

    std::mt19937_64 rng(splitmix(options.seed ^ splitmix(std::uint64_t(k) + 1)));
    std::normal_distribution<double> noise(0.0, 1.0);
    auto acc = L.grid->getAccessor();
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        double v = bg + range * L.cover[std::size_t(j) * nx + i];
        if (options.noise_sigma > 0.0) v += options.noise_sigma * noise(rng);
        if (options.fov_padding && std::hypot((i - fov_cx) * sp[0], (j - fov_cy) * sp[1]) > fov_r) {
          v = *options.fov_padding;
        }
        const float f = float(v);
        if (f > store_floor) acc.setValue(openvdb::Coord(i, j, k), f);
      }
    }
  };

  {
    ProgressStage stage(progress, "ct phantom");
    parallelFor(0, nz, options.parallelism, LoopProgress{progress},
                [&](std::int64_t k) { scanSlice(int(k), locals.local()); });
  }

  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(store_floor);
  bool open_row = false;
  // Slices are disjoint, so merging the per-thread trees is order-independent.
  for (Local& L : locals) {
    grid->tree().merge(L.grid->tree(), openvdb::MERGE_ACTIVE_STATES);
    open_row = open_row || L.open_row;
  }
  double coverage_sum = 0.0;
  for (double c : slice_coverage) coverage_sum += c;
  if (open_row) {
    throw InputError("ct phantom: the mesh is not closed (a scan row enters it and never leaves)");
  }

  grid->setTransform(Workspace::withSpacing(sp, origin).transformPtr());
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  grid->setName(options.grid_name);
  if (summary) {
    summary->dims = dims;
    summary->origin = origin;
    summary->scan_from_part = scan_from_part;
    summary->part_volume = part_volume;
    summary->coverage_volume = coverage_sum * sp[0] * sp[1] * sp[2];
    summary->active_voxels = std::size_t(grid->activeVoxelCount());
    summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return grid;
}

}  // namespace vdbscan

// ---------------------------------------------------------------------------------------
// The streamed analytic phantom.

namespace vdbscan {

void StreamPhantomOptions::validate() const {
  if (dims.x() < 8 || dims.y() < 8 || dims.z() < 8) throw InputError("stream phantom: dims must be >= 8");
  for (int a = 0; a < 3; ++a) {
    if (!(spacing[a] > 0) || !std::isfinite(spacing[a]))
      throw InputError("stream phantom: spacing must be > 0");
  }
  if (!(material > air)) throw InputError("stream phantom: material must be above air");
  if (!(noise >= 0) || !(blur_voxels > 0)) throw InputError("stream phantom: noise >= 0 and blur > 0 needed");
  if (type != SampleType::Int16 && type != SampleType::UInt16 && type != SampleType::Float32) {
    throw InputError("stream phantom: sample type int16, uint16 or float32");
  }
}

namespace {

/// Signed distance (voxels, negative inside) of the phantom's solid at index (i, j, k).
double phantomDistance(const openvdb::Vec3d& p, const openvdb::Vec3d& c, double r) {
  const openvdb::Vec3d d = p - c;
  const double rho = d.length();
  const double shell = std::max(rho - 0.45 * r, 0.27 * r - rho);
  const double tunnel = 0.07 * r - std::sqrt(d[1] * d[1] + d[2] * d[2]);  // > 0 inside the tunnel
  const double holed = std::max(shell, tunnel);
  return std::min(holed, rho - 0.14 * r);
}

}  // namespace

void writeStreamPhantom(const std::string& path, const StreamPhantomOptions& o, Progress* progress) {
  o.validate();
  const bool nrrd = path.size() > 5 && path.compare(path.size() - 5, 5, ".nrrd") == 0;
  if (o.gzip && !nrrd) throw InputError(path + ": gzip needs a .nrrd name");
  const openvdb::Coord dims = o.dims;
  const std::size_t n = std::size_t(dims.x()) * std::size_t(dims.y());
  const std::size_t bytes = sampleBytes(o.type);
  const openvdb::Vec3d c(0.5 * (dims.x() - 1), 0.5 * (dims.y() - 1), 0.5 * (dims.z() - 1));
  const double r = double(std::min({dims.x(), dims.y(), dims.z()}));
  const double scale = 1.0 / (std::sqrt(2.0) * o.blur_voxels);
  ProgressStage stage(progress, "writing phantom");
  writeFileAtomically(path, [&](const std::string& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw IoError(tmp + ": cannot open for writing");
    gzFile gz = nullptr;
    auto fail = [&](const std::string& why) {
      if (gz) gzclose(gz);
      if (f) std::fclose(f);
      throw IoError(path + ": " + why);
    };
    if (nrrd) {
      static const char* names[] = {"", "", "int16", "uint16", "", "", "float"};
      std::ostringstream h;
      h.precision(17);
      h << "NRRD0004\n# vdbscan stream phantom\ntype: " << names[int(o.type)]
        << "\ndimension: 3\nsizes: " << dims.x() << " " << dims.y() << " " << dims.z()
        << "\nspacings: " << o.spacing[0] << " " << o.spacing[1] << " " << o.spacing[2]
        << "\nendian: little\nencoding: " << (o.gzip ? "gzip" : "raw") << "\n\n";
      const std::string text = h.str();
      if (std::fwrite(text.data(), 1, text.size(), f) != text.size() || std::fflush(f) != 0)
        fail("write failed (disk full?)");
      if (o.gzip) {
        gz = gzdopen(dup(fileno(f)), "wb6");
        if (!gz) fail("cannot open the gzip stream");
      }
    }
    std::vector<float> values(n);
    std::vector<unsigned char> out(n * bytes);
    for (int k = 0; k < dims.z(); ++k) {
      stage.update(double(k) / dims.z());
      parallelFor(
          0, dims.y(), {}, {},
          [&](std::int64_t j) {
            for (int i = 0; i < dims.x(); ++i) {
              const double d = phantomDistance(openvdb::Vec3d(i, double(j), k), c, r);
              const std::uint64_t index =
                  std::uint64_t(i) +
                  std::uint64_t(dims.x()) * (std::uint64_t(j) + std::uint64_t(dims.y()) * std::uint64_t(k));
              const double u =
                  double(ct_phantom_internal::splitmix(index) >> 11) * (1.0 / 9007199254740992.0);  // [0, 1)
              const double v =
                  o.air + (o.material - o.air) * 0.5 * std::erfc(d * scale) + o.noise * (2.0 * u - 1.0);
              values[std::size_t(j) * std::size_t(dims.x()) + std::size_t(i)] = float(v);
            }
          },
          8);
      for (std::size_t m = 0; m < n; ++m) {
        const double v = values[m];
        unsigned char* p = out.data() + m * bytes;
        if (o.type == SampleType::Int16) {
          const auto x = std::int16_t(std::clamp(std::round(v), -32768.0, 32767.0));
          std::memcpy(p, &x, 2);
        } else if (o.type == SampleType::UInt16) {
          const auto x = std::uint16_t(std::clamp(std::round(v), 0.0, 65535.0));
          std::memcpy(p, &x, 2);
        } else {
          const float x = float(v);
          std::memcpy(p, &x, 4);
        }
      }
      if (gz) {
        if (gzwrite(gz, out.data(), unsigned(out.size())) != int(out.size())) fail("gzip write failed");
      } else if (std::fwrite(out.data(), 1, out.size(), f) != out.size()) {
        fail("write failed (disk full?)");
      }
    }
    if (gz && gzclose(gz) != Z_OK) {
      gz = nullptr;
      fail("gzip write failed");
    }
    gz = nullptr;
    if (std::fclose(f) != 0) {
      f = nullptr;
      fail("write failed (disk full?)");
    }
  });
}

}  // namespace vdbscan
