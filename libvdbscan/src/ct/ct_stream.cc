#include "vdbscan/ct/ct_stream.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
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
  nlohmann::json j;
  j.update(vdbscan::toJson(histogram, thresholds));
  j["padding"] = padding.toJson();
  j["mesh"] = {{"mesher", toString(CtMesher::DualMarchingCubes)},
               {"vertices", vertices},
               {"quads", quads},
               {"triangles", triangles}};
  j["stream"] = {{"slab_slices", slab_slices},
                 {"slabs", slabs},
                 {"passes", passes},
                 {"bytes_read", bytes_read},
                 {"peak_slab_voxels", peak_slab_voxels}};
  if (ranks > 1) {
    j["stream"]["ranks"] = ranks;
    j["stream"]["rank_bytes_read"] = rank_bytes_read;
    j["stream"]["rank_slabs"] = rank_slabs;
    j["stream"]["rank_seconds_mesh"] = rank_seconds_mesh;
  }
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
  // For padding detection (when asked): per pixel column (x, y) the lowest active value and
  // how many samples hold it.
  std::vector<float> column_min;
  std::vector<std::uint32_t> column_count;

  void addSlice(const float* v, std::size_t n, float background) {
    for (std::size_t i = 0; i < n; ++i) {
      const float x = v[i];
      if (!std::isfinite(x)) continue;  // the readers leave NaN / inf as background
      min_all = std::min(min_all, double(x));
      max_all = std::max(max_all, double(x));
      if (!(x > background)) continue;
      ++active;
      if (!column_min.empty()) {
        float& m = column_min[i];
        if (x < m) {
          m = x;
          column_count[i] = 1;
        } else if (x == m) {
          ++column_count[i];
        }
      }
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

/// Slices [z0, z1) of the volume as readVolume() stores them: finite samples above
/// `background` (the reader's, or the padding value found), active.
openvdb::FloatGrid::Ptr slabGrid(const VolumeSliceReader& reader, SliceWindow& window, int z0, int z1,
                                 const std::string& name, float background) {
  openvdb::FloatGrid::Ptr grid = reader.makeGrid(name);
  grid->tree().root().setBackground(background, true);  // the padding value, when found
  const VolumeSummary& info = reader.info();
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

/// One rank: sum, min, max and broadcast leave the values as they are.
class SerialCommunicator : public SlabCommunicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void sum(std::vector<std::uint64_t>&) override {}
  void min(std::vector<double>&) override {}
  void max(std::vector<double>&) override {}
  void broadcast(std::vector<std::uint8_t>&, int) override {}
  void send(int, const std::vector<std::uint8_t>&) override {
    throw Error("internal error: a single rank sends nothing");
  }
  std::vector<std::uint8_t> receive(int) override {
    throw Error("internal error: a single rank receives nothing");
  }
};

/// Runs `work` on every rank, then makes them agree: when it threw on any rank, every rank
/// throws (the type of the lowest failing rank's exception, its message). With one rank the
/// exception passes unchanged.
template <typename F>
void collectively(SlabCommunicator& comm, F&& work) {
  enum Kind : std::uint8_t { kOk, kCancelled, kInput, kWrite, kIo, kOther };
  Kind kind = kOk;
  std::string message;
  std::exception_ptr error;
  try {
    work();
  } catch (const Cancelled&) {
    kind = kCancelled;
    error = std::current_exception();
  } catch (const InputError& e) {
    kind = kInput, message = e.what(), error = std::current_exception();
  } catch (const WriteError& e) {
    kind = kWrite, message = e.what(), error = std::current_exception();
  } catch (const IoError& e) {
    kind = kIo, message = e.what(), error = std::current_exception();
  } catch (const std::bad_alloc&) {
    kind = kOther, message = "out of memory", error = std::current_exception();
  } catch (const std::exception& e) {
    kind = kOther, message = e.what(), error = std::current_exception();
  }
  if (comm.size() == 1) {
    if (error) std::rethrow_exception(error);
    return;
  }
  std::vector<std::uint64_t> kinds(std::size_t(comm.size()), 0);
  kinds[std::size_t(comm.rank())] = kind;
  comm.sum(kinds);
  int first = -1;
  bool cancelled = false;
  for (int r = 0; r < comm.size(); ++r) {
    if (kinds[std::size_t(r)] == kCancelled) cancelled = true;
    if (kinds[std::size_t(r)] != kOk && first < 0) first = r;
  }
  if (first < 0) return;
  if (cancelled) throw Cancelled();  // a Ctrl-C on one rank stops them all, as "cancelled"
  std::vector<std::uint8_t> bytes(message.begin(), message.end());
  comm.broadcast(bytes, first);
  if (first == comm.rank()) std::rethrow_exception(error);
  const std::string what =
      (first == 0 ? "" : "rank " + std::to_string(first) + ": ") + std::string(bytes.begin(), bytes.end());
  switch (kinds[std::size_t(first)]) {
    case kInput:
      throw InputError(what);
    case kWrite:
      throw WriteError(what);
    case kIo:
      throw IoError(what);
    default:
      throw Error(what);
  }
}

/// Little-endian bytes of trivially copyable values, for the messages between ranks.
class Bytes {
 public:
  template <typename T>
  void put(const T& v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    data.insert(data.end(), p, p + sizeof(T));
  }
  template <typename T>
  void putVector(const std::vector<T>& v) {
    put(std::uint64_t(v.size()));
    const auto* p = reinterpret_cast<const std::uint8_t*>(v.data());
    data.insert(data.end(), p, p + v.size() * sizeof(T));
  }
  std::vector<std::uint8_t> data;
};

class BytesReader {
 public:
  explicit BytesReader(const std::vector<std::uint8_t>& data) : data_(data) {}
  template <typename T>
  T get() {
    T v;
    take(&v, sizeof(T));
    return v;
  }
  template <typename T>
  std::vector<T> getVector() {
    const auto n = get<std::uint64_t>();
    if (n > (data_.size() - pos_) / sizeof(T)) throw Error("internal error: short message between ranks");
    std::vector<T> v(static_cast<std::size_t>(n));
    take(v.data(), std::size_t(n) * sizeof(T));
    return v;
  }

 private:
  void take(void* out, std::size_t n) {
    if (n > data_.size() - pos_) throw Error("internal error: short message between ranks");
    std::memcpy(out, data_.data() + pos_, n);
    pos_ += n;
  }
  const std::vector<std::uint8_t>& data_;
  std::size_t pos_ = 0;
};

std::vector<std::uint8_t> packMesh(const Mesh& m) {
  Bytes b;
  b.putVector(m.vertices);
  b.putVector(m.normals);
  b.putVector(m.triangles);
  b.putVector(m.quads);
  return std::move(b.data);
}

Mesh unpackMesh(const std::vector<std::uint8_t>& data) {
  BytesReader r(data);
  Mesh m;
  m.vertices = r.getVector<Eigen::Vector3d>();
  m.normals = r.getVector<Eigen::Vector3f>();
  m.triangles = r.getVector<Eigen::Vector3i>();
  m.quads = r.getVector<Eigen::Vector4i>();
  return m;
}

std::vector<std::uint8_t> packSeam(const MeshSeam& seam) {
  Bytes b;
  b.put(std::uint64_t(seam.blocks.size()));
  for (const auto& [c, v] : seam.blocks) {
    b.put(c.x()), b.put(c.y()), b.put(c.z());
    b.put(v);
  }
  return std::move(b.data);
}

MeshSeam unpackSeam(const std::vector<std::uint8_t>& data) {
  BytesReader r(data);
  MeshSeam seam;
  const auto n = r.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < n; ++i) {
    const int x = r.get<int>(), y = r.get<int>(), z = r.get<int>();
    seam.blocks.emplace_back(openvdb::Coord(x, y, z), r.get<std::int64_t>());
  }
  return seam;
}

/// A rank's faces across its first seam point at the vertices of the block layer below, which
/// it numbered itself (`local`, numbers below the rank's own) while the previous rank gave them
/// their global numbers (`global`). Maps a local number to the global one.
class SeamRenumbering {
 public:
  SeamRenumbering(const MeshSeam& local, const MeshSeam& global) {
    if (local.blocks.size() != global.blocks.size()) {
      throw Error("internal error: the recomputed seam holds " + std::to_string(local.blocks.size()) +
                  " blocks, the previous rank's " + std::to_string(global.blocks.size()));
    }
    for (std::size_t i = 0; i < local.blocks.size(); ++i) {
      if (local.blocks[i].first != global.blocks[i].first)
        throw Error("internal error: the recomputed seam differs from the previous rank's");
      starts_.emplace_back(local.blocks[i].second, global.blocks[i].second);
    }
    std::sort(starts_.begin(), starts_.end());
  }
  std::int64_t operator()(std::int64_t v) const {
    auto it = std::upper_bound(starts_.begin(), starts_.end(), v,
                               [](std::int64_t x, const auto& e) { return x < e.first; });
    if (it == starts_.begin()) throw Error("internal error: seam vertex not found");
    --it;
    return it->second + (v - it->first);
  }

 private:
  std::vector<std::pair<std::int64_t, std::int64_t>> starts_;  // local first vertex -> global
};

}  // namespace

void streamCtSurface(const std::string& path, const VolumeReadOptions& read, const CtStreamOptions& options,
                     MeshPartSink& sink, CtStreamSummary* summary, Progress* progress) {
  SerialCommunicator one;
  streamCtSurfaceDistributed(path, read, options, one, &sink, summary, progress);
}

void streamCtSurfaceDistributed(const std::string& path, const VolumeReadOptions& read,
                                const CtStreamOptions& options, SlabCommunicator& comm, MeshPartSink* sink,
                                CtStreamSummary* summary, Progress* progress) {
  const int rank = comm.rank(), nranks = comm.size();
  CtStreamSummary local;
  CtStreamSummary& s = summary ? *summary : local;
  s = CtStreamSummary{};
  s.ranks = nranks;
  const auto t0 = std::chrono::steady_clock::now();

  // The volume's header, the slabs and this rank's share of them. The automatic slab size is
  // the smallest of the ranks' (each rank's budget holds it).
  std::unique_ptr<VolumeSliceReader> reader;
  VolumeSummary info;
  std::vector<double> slab_size(1, 0.0);
  collectively(comm, [&] {
    options.validate();
    if (rank == 0 && !sink) throw Error("internal error: rank 0 needs a sink");
    reader = openVolumeSlices(path, read);
    info = reader->info();
    // Automatic slabs are also small enough for every rank to get one.
    const int per_rank = ((info.dims.z() + nranks - 1) / nranks + 7) / 8 * 8;
    slab_size[0] =
        options.slab_slices > 0 ? options.slab_slices : std::min(automaticSlabSlices(path, info), per_rank);
  });
  comm.min(slab_size);
  const openvdb::Coord dims = info.dims;
  const float background = float(info.background);
  const std::size_t slice_samples = std::size_t(dims.x()) * std::size_t(dims.y());
  s.slab_slices = int(slab_size[0]);
  const int S = s.slab_slices;
  s.slabs = (dims.z() + S - 1) / S;
  const int active_ranks = std::min(nranks, s.slabs);
  auto firstSlab = [&](int r) { return int(std::int64_t(r) * s.slabs / active_ranks); };
  const bool active = rank < active_ranks;
  const int slab_begin = active ? firstSlab(rank) : 0;
  const int slab_end = active ? firstSlab(rank + 1) : 0;
  const int own_z0 = std::min(dims.z(), slab_begin * S), own_z1 = std::min(dims.z(), slab_end * S);
  for (int r = 0; r < nranks; ++r)
    s.rank_slabs.push_back(r < active_ranks ? firstSlab(r + 1) - firstSlab(r) : 0);
  std::uint64_t my_bytes = 0;

  // Pass 1: the histogram (and the volume's summary) from this rank's slices.
  ActiveStats stats;
  const bool detect_padding = !read.background && options.surface.detect_padding;
  collectively(comm, [&] {
    if (detect_padding) {
      checkAllocation(std::uint64_t(slice_samples) * 8, path + ": padding detection's per-pixel counts",
                      "give --background or raise --max-memory");
      stats.column_min.assign(slice_samples, std::numeric_limits<float>::infinity());
      stats.column_count.assign(slice_samples, 0);
    }
    ProgressStage stage(progress, "histogram pass");
    std::vector<float> values(slice_samples);
    for (int k = own_z0; k < own_z1; ++k) {
      stage.update(double(k - own_z0) / std::max(1, own_z1 - own_z0));
      reader->readSlice(k, values.data());
      stats.addSlice(values.data(), slice_samples, background);
    }
    my_bytes += reader->bytesRead();
  });
  s.passes = 1;
  s.volume = reader->info();  // DICOM: the sample type is known once a slice was decoded
  {
    std::vector<double> lows{stats.lo, stats.min_all}, highs{stats.hi, stats.max_all};
    std::vector<std::uint64_t> counts{stats.active, stats.integers ? 0u : 1u};
    comm.min(lows);
    comm.max(highs);
    comm.sum(counts);
    stats.lo = lows[0], stats.min_all = lows[1], stats.hi = highs[0], stats.max_all = highs[1];
    stats.active = counts[0];
    stats.integers = counts[1] == 0;
  }
  s.volume.active_voxels = std::size_t(stats.active);
  s.volume.min_value = std::isfinite(stats.min_all) ? stats.min_all : info.background;
  s.volume.max_value = std::isfinite(stats.max_all) ? stats.max_all : info.background;

  // The histogram computeHistogram() makes of the grid readVolume() returns.
  Histogram& h = s.histogram;
  const HistogramOptions& ho = options.surface.histogram;
  std::size_t bins = std::size_t(ho.bins);
  const bool integer_bins = stats.active > 0 && bins == 0 && stats.integers && stats.hi - stats.lo < 65536.0;
  collectively(comm, [&] {
    if (stats.active == 0) throw InputError(path + ": histogram: the grid has no active voxel");
    h.min_value = stats.lo;
    h.max_value = stats.hi;
    const openvdb::Vec3d vs = reader->makeGrid(read.grid_name)->voxelSize();
    h.voxel_volume = vs[0] * vs[1] * vs[2];
    if (integer_bins) {
      // Every rank's values lie within the global range (< 65536 wide) of its own first value,
      // so its table holds them all.
      bins = std::size_t(stats.hi - stats.lo) + 1;
      h.lo = stats.lo - 0.5;
      h.width = 1.0;
      h.counts.assign(bins, 0);
      if (!stats.table.empty()) {
        const std::size_t first = std::size_t(stats.lo - stats.table_base);
        for (std::size_t b = 0; b < bins; ++b) h.counts[b] = stats.table[first + b];
      }
    } else {
      if (bins == 0) bins = 1024;
      h.lo = stats.lo;
      h.width = stats.hi > stats.lo ? (stats.hi - stats.lo) / double(bins) : 1.0;
      h.counts.assign(bins, 0);
      // A second pass bins the samples.
      ProgressStage stage(progress, "histogram pass 2");
      std::unique_ptr<VolumeSliceReader> again = openVolumeSlices(path, read);
      std::vector<float> values(slice_samples);
      for (int k = own_z0; k < own_z1; ++k) {
        stage.update(double(k - own_z0) / std::max(1, own_z1 - own_z0));
        again->readSlice(k, values.data());
        for (const float x : values) {
          if (std::isfinite(x) && x > background) ++h.counts[h.bin(x)];
        }
      }
      my_bytes += again->bytesRead();
    }
  });
  if (!integer_bins) ++s.passes;
  comm.sum(h.counts);  // exact: integer counts
  for (auto c : h.counts) h.total += c;

  // Padding (ct/padding.h) when no background was given, found as vdbscan ct finds it in
  // memory: the rule on the summed histogram, the samples at its lowest value counted from the
  // pixel columns of pass 1 (the circle is inscribed in the active samples' x-y bounding box).
  float mesh_background = background;
  if (detect_padding && integer_bins) {
    const float pad = float(h.min_value);
    std::vector<double> box_lo{std::numeric_limits<double>::infinity(),
                               std::numeric_limits<double>::infinity()};
    std::vector<double> box_hi{-box_lo[0], -box_lo[0]};
    const int W = dims.x();
    for (std::size_t i = 0; i < slice_samples; ++i) {
      if (!std::isfinite(stats.column_min[i])) continue;
      const int row = int(i) / W;  // pixel (i % W, row)
      const double x = double(int(i) - row * W), y = double(row);
      box_lo[0] = std::min(box_lo[0], x), box_lo[1] = std::min(box_lo[1], y);
      box_hi[0] = std::max(box_hi[0], x), box_hi[1] = std::max(box_hi[1], y);
    }
    comm.min(box_lo);
    comm.max(box_hi);
    const openvdb::Vec3d vs = reader->makeGrid(read.grid_name)->voxelSize();
    const double cx = 0.5 * (box_lo[0] + box_hi[0]), cy = 0.5 * (box_lo[1] + box_hi[1]);
    const double radius =
        0.5 * std::min((box_hi[0] - box_lo[0] + 1) * vs[0], (box_hi[1] - box_lo[1] + 1) * vs[1]);
    std::vector<std::uint64_t> at_pad{0, 0};  // exact, outside
    for (std::size_t i = 0; i < slice_samples; ++i) {
      if (stats.column_min[i] != pad) continue;
      const int row = int(i) / W;  // pixel (i % W, row)
      const double x = double(int(i) - row * W), y = double(row);
      at_pad[0] += stats.column_count[i];
      if (std::hypot((x - cx) * vs[0], (y - cy) * vs[1]) > radius) at_pad[1] += stats.column_count[i];
    }
    comm.sum(at_pad);
    std::vector<float>().swap(stats.column_min);
    std::vector<std::uint32_t>().swap(stats.column_count);
    collectively(comm, [&] {
      PaddingOptions po = options.surface.padding;
      po.parallelism = options.surface.parallelism;
      s.padding = detectPadding(h, po, [&](float) {
        PaddingCounts c{at_pad[0], at_pad[1], h.max_value};
        for (std::size_t b = h.bin(pad) + 1; b < h.counts.size(); ++b) {
          if (h.counts[b] > 0) {
            c.next = h.lo + double(b) + 0.5;  // one bin per integer
            break;
          }
        }
        return c;
      });
    });
    if (s.padding.found) {
      // The histogram of the samples above the padding: computeHistogram's of the grid with
      // the padding made sparse (one bin per integer from the next value on).
      const std::size_t first = h.bin(s.padding.next_value);
      Histogram rest = h;
      rest.counts.assign(h.counts.begin() + std::ptrdiff_t(first), h.counts.end());
      rest.lo = s.padding.next_value - 0.5;
      rest.min_value = s.padding.next_value;
      rest.total = h.total - s.padding.samples;
      h = std::move(rest);
      mesh_background = pad;
      s.volume.background = s.padding.value;
      s.volume.active_voxels -= std::size_t(s.padding.samples);
    }
  } else if (detect_padding) {
    collectively(comm, [&] {
      throw InputError(path +
                       ": padding detection while streaming needs integer samples spanning fewer than 65,536 "
                       "values (these " +
                       (stats.integers ? std::string("span more") : std::string("are not integers")) +
                       "); give --background, the value below which samples are air or padding");
    });
  }
  s.seconds_histogram = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Every rank computes the same thresholds from the same histogram.
  collectively(comm, [&] {
    s.thresholds = selectThreshold(h, options.surface.threshold);
    const double t = s.thresholds.threshold;
    if (t <= mesh_background) {
      std::ostringstream os;
      os << path << ": threshold " << t << " (" << toString(s.thresholds.method) << ") is at or below the "
         << (s.padding.found ? "padding" : "background") << " value " << mesh_background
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
  });

  // Pass 2: this rank's slabs. Rank 0's parts go to the sink as they come; the other ranks
  // number their vertices locally from `ghost_vertices` on (the numbers below are the vertices
  // of the block layer under their first slab, recomputed here) and hold their parts.
  const auto t1 = std::chrono::steady_clock::now();
  MesherOptions mo;
  mo.iso = s.thresholds.threshold;
  mo.inside_above = true;
  mo.triangles = options.surface.triangles;
  mo.sharp_features = options.surface.sharp_features;
  mo.normals = options.surface.normals;
  mo.parallelism = options.surface.parallelism;
  const DualMarchingCubes mesher(mo);
  MeshSeam seam, first_seam;
  std::int64_t ghost_vertices = 0, own_vertices = 0;
  std::vector<Mesh> held;
  double my_mesh_seconds = 0.0;
  std::vector<std::uint64_t> counters(9, 0);  // quads, triangles, then the mesher's counts
  collectively(comm, [&] {
    if (!active) return;
    reader = openVolumeSlices(path, read);
    SliceWindow window(*reader);
    ProgressStage stage(progress, "meshing slabs");
    if (slab_begin > 0) {
      // The block layer below the first slab, meshed as the top of a slab that owns everything
      // below: its per-block vertex counts and order are the previous rank's.
      const int z0 = slab_begin * S;
      MeshSlab ghost;
      ghost.z_end = z0;
      const int lo = std::max(0, z0 - 8 - MeshSlab::kSamplesBelow);
      openvdb::FloatGrid::Ptr grid =
          slabGrid(*reader, window, lo, std::min(dims.z(), z0 + MeshSlab::kSamplesAbove), read.grid_name,
                   mesh_background);
      window.dropBelow(z0 - MeshSlab::kSamplesBelow);
      ghost_vertices = std::int64_t(mesher.meshSlab(*grid, ghost, MeshSeam{}, &seam).vertices.size());
      first_seam = seam;
    }
    for (int si = slab_begin; si < slab_end; ++si) {
      stage.update(double(si - slab_begin) / (slab_end - slab_begin));
      const int z0 = si * S, z1 = std::min(dims.z(), z0 + S);
      MeshSlab slab;
      if (si > 0) slab.z_begin = z0;
      if (si + 1 < s.slabs) slab.z_end = z1;
      slab.vertex_base = ghost_vertices + own_vertices;
      const int lo = std::max(0, z0 - MeshSlab::kSamplesBelow);
      const int hi = std::min(dims.z(), z1 + MeshSlab::kSamplesAbove);
      openvdb::FloatGrid::Ptr grid = slabGrid(*reader, window, lo, hi, read.grid_name, mesh_background);
      window.dropBelow(std::min(dims.z(), z1) - MeshSlab::kSamplesBelow);
      s.peak_slab_voxels = std::max(s.peak_slab_voxels, std::size_t(grid->activeVoxelCount()));
      MeshSeam next;
      MesherSummary ms;
      Mesh part = mesher.meshSlab(*grid, slab, seam, &next, &ms);
      grid.reset();
      seam = std::move(next);
      own_vertices += std::int64_t(part.vertices.size());
      counters[0] += part.quads.size();
      counters[1] += part.triangles.size();
      const std::size_t c[7] = {ms.blocks_visited, ms.blocks_meshed,  ms.cells, ms.ambiguous_faces,
                                ms.patch_vertices, ms.split_vertices, ms.quads};
      for (std::size_t k = 0; k < 7; ++k) counters[2 + k] += c[k];
      if (rank == 0) {
        sink->addPart(part);
      } else {
        held.push_back(std::move(part));
      }
    }
    my_bytes += reader->bytesRead();
    my_mesh_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  });

  {
    std::vector<double> seconds(std::size_t(nranks), 0.0);
    seconds[std::size_t(rank)] = my_mesh_seconds;
    comm.max(seconds);
    s.rank_seconds_mesh = seconds;
  }

  // Global numbers: the ranks' vertex counts in order.
  std::vector<std::uint64_t> vertex_counts(std::size_t(nranks), 0);
  vertex_counts[std::size_t(rank)] = std::uint64_t(own_vertices);
  comm.sum(vertex_counts);
  std::int64_t base = 0;
  for (int r = 0; r < rank; ++r) base += std::int64_t(vertex_counts[std::size_t(r)]);
  for (auto v : vertex_counts) s.vertices += v;
  collectively(comm, [&] {
    if (s.vertices > std::uint64_t(std::numeric_limits<std::int32_t>::max()))
      throw Error("mesher: more than 2^31 vertices; split the grid into bricks");
  });

  // The seams across rank boundaries, then every part to rank 0 in rank order.
  if (nranks > 1) {
    MeshSeam global_top;
    if (active && rank + 1 < active_ranks) {
      for (const auto& [c, v] : seam.blocks) global_top.blocks.emplace_back(c, base + (v - ghost_vertices));
      comm.send(rank + 1, packSeam(global_top));
    }
    collectively(comm, [&] {
      if (!active || rank == 0) return;
      const SeamRenumbering below(first_seam, unpackSeam(comm.receive(rank - 1)));
      auto renumber = [&](int& v) {
        const std::int64_t g = v >= ghost_vertices ? base + (v - ghost_vertices) : below(v);
        v = int(g);
      };
      for (Mesh& part : held) {
        for (auto& q : part.quads)
          for (int k = 0; k < 4; ++k) renumber(q[k]);
        for (auto& t : part.triangles)
          for (int k = 0; k < 3; ++k) renumber(t[k]);
      }
    });
    // Rank 0 receives every part even after its sink failed, so that no rank waits forever.
    collectively(comm, [&] {
      if (rank == 0) {
        std::exception_ptr failed;
        for (int r = 1; r < active_ranks; ++r) {
          for (int p = 0; p < s.rank_slabs[std::size_t(r)]; ++p) {
            const Mesh part = unpackMesh(comm.receive(r));
            if (failed) continue;
            try {
              sink->addPart(part);
            } catch (...) {
              failed = std::current_exception();
            }
          }
        }
        if (failed) std::rethrow_exception(failed);
      } else if (active) {
        for (Mesh& part : held) {
          comm.send(0, packMesh(part));
          part = Mesh{};
        }
      }
    });
  }

  // Totals over the ranks.
  {
    std::vector<std::uint64_t> totals = counters;
    totals.push_back(my_bytes);
    comm.sum(totals);
    std::vector<double> peak{double(s.peak_slab_voxels)};
    comm.max(peak);
    s.quads = totals[0], s.triangles = totals[1];
    s.mesher.blocks_visited = totals[2], s.mesher.blocks_meshed = totals[3], s.mesher.cells = totals[4];
    s.mesher.ambiguous_faces = totals[5], s.mesher.patch_vertices = totals[6];
    s.mesher.split_vertices = totals[7], s.mesher.quads = totals[8];
    s.mesher.triangles = s.triangles;
    s.bytes_read = totals[9];
    s.peak_slab_voxels = std::size_t(peak[0]);
    std::vector<std::uint64_t> per_rank(std::size_t(nranks), 0);
    per_rank[std::size_t(rank)] = my_bytes;
    comm.sum(per_rank);
    s.rank_bytes_read = per_rank;
  }
  ++s.passes;
  s.seconds_mesh = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  s.mesher.seconds = s.seconds_mesh;
}

}  // namespace vdbscan
