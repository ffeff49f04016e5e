#include "vdbscan/ct/ct_stream.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <vector>

#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"

namespace vdbscan {

void MeshCollector::addPart(const Mesh& part) {
  // Faces are globally numbered already: appended without re-indexing.
  mesh.vertices.insert(mesh.vertices.end(), part.vertices.begin(), part.vertices.end());
  mesh.normals.insert(mesh.normals.end(), part.normals.begin(), part.normals.end());
  mesh.colors.insert(mesh.colors.end(), part.colors.begin(), part.colors.end());
  mesh.triangles.insert(mesh.triangles.end(), part.triangles.begin(), part.triangles.end());
  mesh.quads.insert(mesh.quads.end(), part.quads.begin(), part.quads.end());
}

void CtStreamOptions::validate() const {
  surface.validate();
  if (slab_slices < 0 || slab_slices % 8 != 0) {
    throw InputError("slab slices must be a positive multiple of 8 (or 0 for automatic), got " +
                     std::to_string(slab_slices));
  }
  if (surface.mesher != CtMesher::DualMarchingCubes) {
    throw InputError("streaming meshes with dual marching cubes only (--mesher dmc)");
  }
  if (surface.threshold.method == ThresholdMethod::VolumePreserving && surface.refine_vpm) {
    throw InputError(
        "the refined volume-preserving threshold meshes the whole volume several times: not with "
        "streaming; give the threshold as a value");
  }
}

std::string CtStreamSummary::briefReport() const {
  std::ostringstream os;
  os << "thresholds: otsu " << thresholds.otsu << ", mpm " << thresholds.moment_preserving;
  if (thresholds.volume_preserving) os << ", vpm " << *thresholds.volume_preserving;
  os << ", iso50 " << thresholds.iso50 << " (peaks " << thresholds.peaks.background << " / "
     << thresholds.peaks.material << "); used " << toString(thresholds.method) << " " << thresholds.threshold
     << "\n"
     << "mesh (dual marching cubes, streamed in " << slabs << " slab(s) of " << slab_slices
     << " slices): " << vertices << " vertices, " << quads << " quads, " << triangles << " triangles; "
     << passes << " passes, " << bytes_read << " bytes read";
  return os.str();
}

nlohmann::json CtStreamSummary::toJson() const {
  const Histogram& h = histogram;
  const ThresholdReport& tr = thresholds;
  nlohmann::json j;
  j["histogram"] = {{"bins", h.counts.size()},
                    {"low", h.lo},
                    {"high", h.hi()},
                    {"bin_width", h.width},
                    {"samples", h.total},
                    {"min", h.min_value},
                    {"max", h.max_value},
                    {"background_peak", tr.peaks.background},
                    {"material_peak", tr.peaks.material}};
  j["thresholds"] = {{"otsu", tr.otsu}, {"mpm", tr.moment_preserving}, {"iso50", tr.iso50}};
  if (tr.volume_preserving) j["thresholds"]["vpm"] = *tr.volume_preserving;
  j["threshold_method"] = toString(tr.method);
  j["threshold"] = tr.threshold;
  j["voxels_above"] = tr.voxels_above;
  j["voxel_volume_above"] = tr.volume_above;
  j["mesh"] = {{"mesher", toString(CtMesher::DualMarchingCubes)},
               {"vertices", vertices},
               {"quads", quads},
               {"triangles", triangles}};
  j["stream"] = {{"slab_slices", slab_slices},
                 {"slabs", slabs},
                 {"passes", passes},
                 {"bytes_read", bytes_read},
                 {"peak_slab_voxels", peak_slab_voxels}};
  j["seconds"] = {{"histogram", seconds_histogram}, {"mesh", seconds_mesh}};
  return j;
}

namespace {

/// The range and integer counts of the active samples, gathered in one pass. Integer counts
/// are kept in a table around the first value while every value is an integer within 65536 of
/// it: when the automatic histogram has one bin per integer (all integers, range < 65536) the
/// table is that histogram, and no second pass is needed.
struct ActiveStats {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  bool integers = true;
  std::uint64_t active = 0;
  double min_all = std::numeric_limits<double>::infinity();
  double max_all = -std::numeric_limits<double>::infinity();
  bool table_ok = true;
  double table_base = 0.0;
  std::vector<std::uint64_t> table;

  void addSlice(const float* v, std::size_t n, float background) {
    for (std::size_t i = 0; i < n; ++i) {
      const float x = v[i];
      if (!std::isfinite(x)) continue;  // the readers leave NaN / inf as background
      min_all = std::min(min_all, double(x));
      max_all = std::max(max_all, double(x));
      if (!(x > background)) continue;
      ++active;
      lo = std::min(lo, double(x));
      hi = std::max(hi, double(x));
      if (integers && x != std::floor(x)) integers = false;
      if (!integers || !table_ok) continue;
      if (table.empty()) {
        table_base = double(x) - 65536.0;
        table.assign(2 * 65536 + 1, 0);
      }
      const double off = double(x) - table_base;
      if (off < 0 || off >= double(table.size())) {
        table_ok = false;
        continue;
      }
      ++table[std::size_t(off)];
    }
  }
};

/// Dense slices of the volume by index, read in increasing order and dropped when no longer
/// needed (the overlap of consecutive slabs is read once).
class SliceWindow {
 public:
  explicit SliceWindow(VolumeSliceReader& reader)
      : reader_(reader),
        slice_samples_(std::size_t(reader.info().dims.x()) * std::size_t(reader.info().dims.y())) {}
  const std::vector<float>& slice(int k) {
    auto it = slices_.find(k);
    if (it != slices_.end()) return it->second;
    std::vector<float>& s = slices_[k];
    s.resize(slice_samples_);
    reader_.readSlice(k, s.data());
    return s;
  }
  void dropBelow(int k) { slices_.erase(slices_.begin(), slices_.lower_bound(k)); }

 private:
  VolumeSliceReader& reader_;
  std::size_t slice_samples_;
  std::map<int, std::vector<float>> slices_;
};

/// Slices [z0, z1) of the volume as readVolume() stores them: finite samples above the
/// background, active.
openvdb::FloatGrid::Ptr slabGrid(const VolumeSliceReader& reader, SliceWindow& window, int z0, int z1,
                                 const std::string& name) {
  openvdb::FloatGrid::Ptr grid = reader.makeGrid(name);
  const VolumeSummary& info = reader.info();
  const float background = float(info.background);
  auto acc = grid->getAccessor();
  for (int k = z0; k < z1; ++k) {
    const std::vector<float>& v = window.slice(k);
    std::size_t n = 0;
    for (int j = 0; j < info.dims.y(); ++j)
      for (int i = 0; i < info.dims.x(); ++i, ++n) {
        const float x = v[n];
        if (std::isfinite(x) && x > background) acc.setValue(openvdb::Coord(i, j, k), x);
      }
  }
  return grid;
}

/// Slices per slab when the options leave it open: a slab grid (about 1.25 x 4 bytes per sample
/// when dense) and the window of overlap slices within a third of the memory budget.
int automaticSlabSlices(const std::string& path, const VolumeSummary& info) {
  const std::uint64_t slice_bytes =
      std::uint64_t(info.dims.x()) * std::uint64_t(info.dims.y()) * sizeof(float);
  const std::uint64_t overlap =
      std::uint64_t(MeshSlab::kSamplesBelow) + std::uint64_t(MeshSlab::kSamplesAbove);
  const std::uint64_t share = memoryBudget() / 3;
  const std::uint64_t fixed = overlap * slice_bytes * 2;  // the window and the slab's overlap slices
  const std::uint64_t per_slice = slice_bytes + slice_bytes / 4;
  std::uint64_t slices = share > fixed ? (share - fixed) / per_slice : 0;
  slices = slices / 8 * 8;
  if (slices < 8) {
    checkAllocation(3 * (fixed + 8 * per_slice), path + ": a slab of 8 slices and its overlap",
                    "raise --max-memory");
    slices = 8;
  }
  const std::uint64_t all = (std::uint64_t(info.dims.z()) + 7) / 8 * 8;
  return int(std::min(slices, all));
}

}  // namespace

void streamCtSurface(const std::string& path, const VolumeReadOptions& read, const CtStreamOptions& options,
                     MeshPartSink& sink, CtStreamSummary* summary, Progress* progress) {
  options.validate();
  CtStreamSummary local;
  CtStreamSummary& s = summary ? *summary : local;
  s = CtStreamSummary{};
  const auto t0 = std::chrono::steady_clock::now();

  // Pass 1: the histogram (and the volume's summary) from every slice.
  std::unique_ptr<VolumeSliceReader> reader = openVolumeSlices(path, read);
  const VolumeSummary info = reader->info();
  const openvdb::Coord dims = info.dims;
  const float background = float(info.background);
  const std::size_t slice_samples = std::size_t(dims.x()) * std::size_t(dims.y());
  ActiveStats stats;
  {
    ProgressStage stage(progress, "histogram pass");
    std::vector<float> values(slice_samples);
    for (int k = 0; k < dims.z(); ++k) {
      stage.update(double(k) / dims.z());
      reader->readSlice(k, values.data());
      stats.addSlice(values.data(), slice_samples, background);
    }
  }
  s.bytes_read += reader->bytesRead();
  s.passes = 1;
  s.volume = reader->info();  // DICOM: the sample type is known once a slice was decoded
  s.volume.active_voxels = std::size_t(stats.active);
  s.volume.min_value = std::isfinite(stats.min_all) ? stats.min_all : info.background;
  s.volume.max_value = std::isfinite(stats.max_all) ? stats.max_all : info.background;
  if (stats.active == 0) throw InputError(path + ": histogram: the grid has no active voxel");

  // The histogram computeHistogram() makes of the grid readVolume() returns.
  Histogram& h = s.histogram;
  h.min_value = stats.lo;
  h.max_value = stats.hi;
  const openvdb::Vec3d vs = reader->makeGrid(read.grid_name)->voxelSize();
  h.voxel_volume = vs[0] * vs[1] * vs[2];
  const HistogramOptions& ho = options.surface.histogram;
  std::size_t bins = std::size_t(ho.bins);
  const bool integer_bins = bins == 0 && stats.integers && stats.hi - stats.lo < 65536.0;
  if (integer_bins) {
    bins = std::size_t(stats.hi - stats.lo) + 1;
    h.lo = stats.lo - 0.5;
    h.width = 1.0;
    h.counts.assign(bins, 0);
    const std::size_t first = std::size_t(stats.lo - stats.table_base);
    for (std::size_t b = 0; b < bins; ++b) h.counts[b] = stats.table[first + b];
  } else {
    if (bins == 0) bins = 1024;
    h.lo = stats.lo;
    h.width = stats.hi > stats.lo ? (stats.hi - stats.lo) / double(bins) : 1.0;
    h.counts.assign(bins, 0);
    // A second pass bins the samples.
    ProgressStage stage(progress, "histogram pass 2");
    std::unique_ptr<VolumeSliceReader> again = openVolumeSlices(path, read);
    std::vector<float> values(slice_samples);
    for (int k = 0; k < dims.z(); ++k) {
      stage.update(double(k) / dims.z());
      again->readSlice(k, values.data());
      for (const float x : values) {
        if (std::isfinite(x) && x > background) ++h.counts[h.bin(x)];
      }
    }
    s.bytes_read += again->bytesRead();
    ++s.passes;
  }
  for (auto c : h.counts) h.total += c;
  s.thresholds = selectThreshold(h, options.surface.threshold);
  s.seconds_histogram = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const double t = s.thresholds.threshold;
  if (t <= info.background) {
    std::ostringstream os;
    os << path << ": threshold " << t << " (" << toString(s.thresholds.method)
       << ") is at or below the background value " << info.background
       << ": the samples dropped as background would be inside; read the volume with a lower "
          "background value";
    throw InputError(os.str());
  }
  if (t > h.max_value) {
    std::ostringstream os;
    os << path << ": threshold " << t << " (" << toString(s.thresholds.method)
       << ") is above every sample (max " << h.max_value << "): no surface";
    throw InputError(os.str());
  }

  // Pass 2: slab by slab.
  const auto t1 = std::chrono::steady_clock::now();
  MesherOptions mo;
  mo.iso = t;
  mo.inside_above = true;
  mo.triangles = options.surface.triangles;
  mo.sharp_features = options.surface.sharp_features;
  mo.normals = options.surface.normals;
  mo.parallelism = options.surface.parallelism;
  const DualMarchingCubes mesher(mo);
  s.slab_slices = options.slab_slices > 0 ? options.slab_slices : automaticSlabSlices(path, info);
  const int S = s.slab_slices;
  s.slabs = (dims.z() + S - 1) / S;
  reader = openVolumeSlices(path, read);
  SliceWindow window(*reader);
  MeshSeam seam;
  {
    ProgressStage stage(progress, "meshing slabs");
    for (int si = 0; si < s.slabs; ++si) {
      stage.update(double(si) / s.slabs);
      const int z0 = si * S, z1 = std::min(dims.z(), z0 + S);
      MeshSlab slab;
      if (si > 0) slab.z_begin = z0;
      if (si + 1 < s.slabs) slab.z_end = z1;
      slab.vertex_base = std::int64_t(s.vertices);
      const int lo = std::max(0, z0 - MeshSlab::kSamplesBelow);
      const int hi = std::min(dims.z(), z1 + MeshSlab::kSamplesAbove);
      openvdb::FloatGrid::Ptr grid = slabGrid(*reader, window, lo, hi, read.grid_name);
      window.dropBelow(std::min(dims.z(), z1) - MeshSlab::kSamplesBelow);
      s.peak_slab_voxels = std::max(s.peak_slab_voxels, std::size_t(grid->activeVoxelCount()));
      MeshSeam next;
      MesherSummary ms;
      const Mesh part = mesher.meshSlab(*grid, slab, seam, &next, &ms);
      grid.reset();
      seam = std::move(next);
      sink.addPart(part);
      s.vertices += part.vertices.size();
      s.quads += part.quads.size();
      s.triangles += part.triangles.size();
      s.mesher.blocks_visited += ms.blocks_visited;
      s.mesher.blocks_meshed += ms.blocks_meshed;
      s.mesher.cells += ms.cells;
      s.mesher.ambiguous_faces += ms.ambiguous_faces;
      s.mesher.patch_vertices += ms.patch_vertices;
      s.mesher.split_vertices += ms.split_vertices;
      s.mesher.quads += ms.quads;
      s.mesher.triangles += ms.triangles;
    }
  }
  s.bytes_read += reader->bytesRead();
  ++s.passes;
  s.seconds_mesh = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  s.mesher.seconds = s.seconds_mesh;
}

}  // namespace vdbscan
