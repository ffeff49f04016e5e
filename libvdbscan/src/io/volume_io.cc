#include "vdbscan/io/volume_io.h"

#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "volume_internal.h"

namespace fs = std::filesystem;

namespace vdbscan {

std::size_t sampleBytes(SampleType type) {
  switch (type) {
    case SampleType::Int8:
    case SampleType::UInt8:
      return 1;
    case SampleType::Int16:
    case SampleType::UInt16:
      return 2;
    case SampleType::Int32:
    case SampleType::UInt32:
    case SampleType::Float32:
      return 4;
    case SampleType::Float64:
      return 8;
  }
  return 1;
}

void RawLayout::setType(const std::string& raw_type) {
  for (const auto& [t, name] : EnumNames<SampleType>::table) {
    const std::string base(name);
    if (raw_type.compare(0, base.size(), base) != 0) continue;
    const std::string suffix = raw_type.substr(base.size());
    for (const auto& [o, order_name] : EnumNames<ByteOrder>::table) {
      if (suffix.empty() || suffix == order_name) {
        type = t;
        order = suffix.empty() ? ByteOrder::Little : o;
        return;
      }
    }
  }
  const std::vector<std::string> types = enumNames<SampleType>();
  std::string list;
  for (std::size_t i = 0; i < types.size(); ++i) {
    list += (i == 0 ? "" : i + 1 == types.size() ? " or " : ", ") + types[i];
  }
  throw InputError("raw sample type '" + raw_type + "' unknown: use " + list + ", with '" +
                   toString(ByteOrder::Little) + "' (default) or '" + toString(ByteOrder::Big) +
                   "' appended for the byte order, e.g. int16be");
}

std::string RawLayout::typeName() const {
  return toString(type) + (sampleBytes(type) > 1 ? toString(order) : std::string());
}

void RawLayout::validate() const {
  if (dims.x() <= 0 || dims.y() <= 0 || dims.z() <= 0) {
    std::ostringstream os;
    os << "raw dims must be positive, got " << dims.x() << "," << dims.y() << "," << dims.z();
    throw InputError(os.str());
  }
  for (int a = 0; a < 3; ++a) {
    if (!(spacing[a] > 0.0) || !std::isfinite(spacing[a])) {
      std::ostringstream os;
      os << "raw spacing must be positive and finite, got " << spacing[0] << "," << spacing[1] << ","
         << spacing[2];
      throw InputError(os.str());
    }
    if (!std::isfinite(origin[a])) throw InputError("raw origin must be finite");
  }
}

void VolumeReadOptions::validate() const {
  if (format == VolumeFormat::Raw || (format == VolumeFormat::Auto && raw.dims.x() != 0)) {
    raw.validate();
  }
  if (background && !std::isfinite(*background)) {
    throw InputError("background value must be finite");
  }
  if (grid_name.empty()) throw InputError("grid name must not be empty");
}

std::string VolumeSummary::briefReport() const {
  std::ostringstream os;
  os << format << " " << sample_type << ", " << dims.x() << "x" << dims.y() << "x" << dims.z()
     << " samples, spacing " << spacing[0] << " x " << spacing[1] << " x " << spacing[2] << ", values "
     << min_value << " .. " << max_value << ", " << active_voxels << " active voxels above background "
     << background << ", " << files << " file(s), " << seconds << " s";
  return os.str();
}

nlohmann::json VolumeSummary::toJson() const {
  return {{"format", format},
          {"sample_type", sample_type},
          {"dims", {dims.x(), dims.y(), dims.z()}},
          {"spacing", {spacing[0], spacing[1], spacing[2]}},
          {"origin", {origin[0], origin[1], origin[2]}},
          {"files", files},
          {"skipped_files", skipped_files},
          {"background", background},
          {"min", min_value},
          {"max", max_value},
          {"active_voxels", active_voxels},
          {"rescale_slope", rescale_slope},
          {"rescale_intercept", rescale_intercept},
          {"seconds", seconds}};
}

namespace io_internal {

double typeFloor(SampleType type) {
  switch (type) {
    case SampleType::Int8:
      return -128.0;
    case SampleType::UInt8:
    case SampleType::UInt16:
    case SampleType::UInt32:
      return 0.0;
    case SampleType::Int16:
      return -32768.0;
    case SampleType::Int32:
      return -2147483648.0;
    case SampleType::Float32:
    case SampleType::Float64:
      return -double(std::numeric_limits<float>::max());
  }
  return 0.0;
}

namespace {
template <typename T>
T load(const unsigned char* p, bool swap) {
  unsigned char b[sizeof(T)];
  if (swap) {
    for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = p[sizeof(T) - 1 - i];
  } else {
    std::memcpy(b, p, sizeof(T));
  }
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

template <typename T>
void decodeAs(const unsigned char* bytes, std::size_t count, bool swap, double slope, double intercept,
              float* out) {
  const bool identity = slope == 1.0 && intercept == 0.0;
  for (std::size_t i = 0; i < count; ++i) {
    const double v = double(load<T>(bytes + i * sizeof(T), swap));
    out[i] = float(identity ? v : slope * v + intercept);
  }
}

bool hostIsLittle() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}
}  // namespace

void decodeSamples(const unsigned char* bytes, std::size_t count, SampleType type, ByteOrder order,
                   double slope, double intercept, float* out) {
  const bool swap = (order == ByteOrder::Little) != hostIsLittle();
  switch (type) {
    case SampleType::Int8:
      decodeAs<std::int8_t>(bytes, count, false, slope, intercept, out);
      break;
    case SampleType::UInt8:
      decodeAs<std::uint8_t>(bytes, count, false, slope, intercept, out);
      break;
    case SampleType::Int16:
      decodeAs<std::int16_t>(bytes, count, swap, slope, intercept, out);
      break;
    case SampleType::UInt16:
      decodeAs<std::uint16_t>(bytes, count, swap, slope, intercept, out);
      break;
    case SampleType::Int32:
      decodeAs<std::int32_t>(bytes, count, swap, slope, intercept, out);
      break;
    case SampleType::UInt32:
      decodeAs<std::uint32_t>(bytes, count, swap, slope, intercept, out);
      break;
    case SampleType::Float32:
      decodeAs<float>(bytes, count, swap, slope, intercept, out);
      break;
    case SampleType::Float64:
      decodeAs<double>(bytes, count, swap, slope, intercept, out);
      break;
  }
}

SliceSink::SliceSink(const openvdb::Coord& dims, double background)
    : dims_(dims),
      background_(float(background)),
      grid_(openvdb::FloatGrid::create(float(background))),
      acc_(grid_->getAccessor()),
      min_(std::numeric_limits<double>::infinity()),
      max_(-std::numeric_limits<double>::infinity()) {}

void SliceSink::addSlice(int k, const float* values) {
  std::size_t n = 0;
  for (int j = 0; j < dims_.y(); ++j) {
    for (int i = 0; i < dims_.x(); ++i, ++n) {
      const float v = values[n];
      if (!std::isfinite(v)) continue;  // NaN / inf samples carry no density: left as background
      min_ = std::min(min_, double(v));
      max_ = std::max(max_, double(v));
      if (v > background_) acc_.setValue(openvdb::Coord(i, j, k), v);
    }
  }
}

openvdb::FloatGrid::Ptr finishVolumeGrid(openvdb::FloatGrid::Ptr grid, const std::string& name,
                                         const std::array<openvdb::Vec3d, 3>& axes,
                                         const openvdb::Vec3d& origin) {
  // OpenVDB applies row vectors: world = index * M, so row a of M is axis a and row 3 the
  // origin (for diagonal axes the matrix Workspace::withSpacing builds).
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) m(a, b) = axes[a][b];
    m(3, a) = origin[a];
  }
  grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  grid->setName(name);
  return grid;
}

}  // namespace io_internal

using namespace io_internal;

namespace io_internal {

openvdb::FloatGrid::Ptr readAllSlices(VolumeSliceReader& reader, const std::string& name,
                                      VolumeSummary* summary, Progress* progress) {
  const VolumeSummary& info = reader.info();
  SliceSink sink(info.dims, info.background);
  std::vector<float> values(std::size_t(info.dims.x()) * std::size_t(info.dims.y()));
  for (int k = 0; k < info.dims.z(); ++k) {
    reportOrThrow(progress, double(k) / info.dims.z());
    reader.readSlice(k, values.data());
    sink.addSlice(k, values.data());
  }
  reportOrThrow(progress, 1.0);
  if (summary) {
    *summary = info;
    summary->min_value = sink.minValue();
    summary->max_value = sink.maxValue();
  }
  return finishVolumeGrid(sink.grid(), name, reader.axes(), reader.origin());
}

}  // namespace io_internal

namespace {

std::uintmax_t fileSize(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw IoError(path + ": cannot read file size: " + ec.message());
  return size;
}

std::string dimsText(const openvdb::Coord& d) {
  std::ostringstream os;
  os << d.x() << "x" << d.y() << "x" << d.z();
  return os.str();
}

/// The budget check of the two dense buffers a slice is read through (its bytes as stored and
/// as floats), before either is allocated.
void checkSliceBuffers(const std::string& path, std::uint64_t slice_samples, std::size_t sample_bytes) {
  const std::uint64_t bytes =
      checkedProduct({slice_samples, std::uint64_t(sample_bytes + sizeof(float))}, path + ": one slice");
  checkAllocation(bytes, path + ": one slice of " + std::to_string(slice_samples) + " samples",
                  "check the sizes in the header; if they are right, raise --max-memory");
}

/// Splits "CThead.113" into ("CThead.", 113); false when the name does not end in a digit.
bool splitNumbered(const std::string& name, std::string* prefix, long* number) {
  std::size_t p = name.size();
  while (p > 0 && std::isdigit(static_cast<unsigned char>(name[p - 1]))) --p;
  if (p == name.size() || name.size() - p > 9) return false;
  *prefix = name.substr(0, p);
  *number = std::stol(name.substr(p));
  return true;
}

/// The numbered slice files of a raw stack: the files of `dir` named PREFIX<number>.
std::vector<std::string> numberedFilesIn(const fs::path& dir, const std::string* wanted_prefix) {
  std::vector<std::pair<long, std::string>> found;
  std::string prefix0;
  bool have_prefix = wanted_prefix != nullptr;
  if (have_prefix) prefix0 = *wanted_prefix;
  for (const auto& p : listFiles(dir.string())) {
    std::string prefix;
    long number = 0;
    if (!splitNumbered(p.filename().string(), &prefix, &number)) continue;
    if (!have_prefix) {
      prefix0 = prefix;
      have_prefix = true;
    }
    if (prefix != prefix0) continue;
    found.emplace_back(number, p.string());
  }
  std::sort(found.begin(), found.end());
  for (std::size_t i = 1; i < found.size(); ++i) {
    if (found[i].first == found[i - 1].first) {
      throw InputError(found[i].second + ": slice number " + std::to_string(found[i].first) +
                       " also used by " + found[i - 1].second);
    }
  }
  std::vector<std::string> files;
  for (auto& f : found) files.push_back(std::move(f.second));
  return files;
}

/// Headerless raw volumes: one file or a stack of one file per slice.
class RawSlices final : public VolumeSliceReader {
 public:
  RawSlices(const std::string& path, const VolumeReadOptions& options);
  void readSlice(int k, float* out) override;

 private:
  RawLayout layout_;
  std::vector<std::string> files_;
  bool stack_ = false;
  std::size_t slice_samples_ = 0, slice_bytes_ = 0;
  std::vector<unsigned char> bytes_;
  std::ifstream in_;
  int open_file_ = -1;  // index into files_ of the open stream
  int next_ = 0;        // lowest slice that may be read next
};

RawSlices::RawSlices(const std::string& path, const VolumeReadOptions& options) : layout_(options.raw) {
  const RawLayout& L = layout_;
  L.validate();
  // Every size product checked: a wrapped product would pass the file-size check below.
  const std::string what = path + ": raw " + dimsText(L.dims) + " " + toString(L.type) + " volume";
  const std::size_t slice_samples =
      checkedProduct({std::uint64_t(L.dims.x()), std::uint64_t(L.dims.y())}, what);
  const std::size_t slice_bytes = checkedProduct({slice_samples, sampleBytes(L.type)}, what);
  const std::uintmax_t volume_bytes = checkedProduct({slice_bytes, std::uint64_t(L.dims.z())}, what);
  if (volume_bytes > std::numeric_limits<std::uintmax_t>::max() - L.header_bytes)
    throw InputError(what + ": the size does not fit in 64 bits");

  // One file holding the volume, or a stack of one file per slice.
  std::vector<std::string> files;
  bool stack = false;
  if (fs::is_directory(path)) {
    files = numberedFilesIn(path, nullptr);
    if (files.empty()) throw InputError(path + ": folder holds no numbered slice files");
    stack = true;
  } else {
    if (!fs::exists(path)) throw IoError(path + ": no such file");
    const std::uintmax_t size = fileSize(path);
    std::string prefix;
    long number = 0;
    const bool numbered = splitNumbered(fs::path(path).filename().string(), &prefix, &number);
    if (size == L.header_bytes + volume_bytes || !numbered || L.dims.z() == 1) {
      files = {path};
    } else {
      fs::path dir = fs::path(path).parent_path();
      if (dir.empty()) dir = ".";
      files = numberedFilesIn(dir, &prefix);
      stack = true;
    }
  }
  if (stack && files.size() != std::size_t(L.dims.z())) {
    std::ostringstream os;
    os << path << ": raw stack has " << files.size() << " numbered slice files (" << files.front() << " .. "
       << files.back() << ") but dims " << dimsText(L.dims) << " ask for " << L.dims.z();
    throw InputError(os.str());
  }
  for (const auto& f : files) {
    const std::uintmax_t size = fileSize(f);
    const std::uintmax_t want = L.header_bytes + (stack ? slice_bytes : volume_bytes);
    if (size != want) {
      std::ostringstream os;
      os << f << ": " << (size < want ? "truncated: " : "wrong dimensions: ") << "file has " << size
         << " bytes, but " << (stack ? "one " : "")
         << dimsText(stack ? openvdb::Coord(L.dims.x(), L.dims.y(), 1) : L.dims) << " " << toString(L.type)
         << (stack ? " slice" : " volume");
      if (L.header_bytes) os << " after a " << L.header_bytes << "-byte header";
      os << " needs " << want;
      if (!stack && size > L.header_bytes && (size - L.header_bytes) % slice_bytes == 0) {
        os << " (the file holds " << (size - L.header_bytes) / slice_bytes << " slices)";
      }
      throw InputError(os.str());
    }
  }

  const double background = options.background ? *options.background : typeFloor(L.type);
  checkSliceBuffers(path, slice_samples, sampleBytes(L.type));
  files_ = std::move(files);
  stack_ = stack;
  slice_samples_ = slice_samples;
  slice_bytes_ = slice_bytes;
  bytes_.resize(slice_bytes);
  info_.format = stack ? "raw stack" : "raw";
  info_.sample_type = L.typeName();
  info_.dims = L.dims;
  info_.spacing = L.spacing;
  info_.origin = L.origin;
  info_.files = files_.size();
  info_.background = background;
  axes_ = {openvdb::Vec3d(L.spacing[0], 0, 0), openvdb::Vec3d(0, L.spacing[1], 0),
           openvdb::Vec3d(0, 0, L.spacing[2])};
  origin_ = L.origin;
}

void RawSlices::readSlice(int k, float* out) {
  const RawLayout& L = layout_;
  if (k < next_ || k >= L.dims.z()) throw Error("raw reader: slice " + std::to_string(k) + " out of order");
  const int fi = stack_ ? k : 0;
  const std::string& f = files_[std::size_t(fi)];
  if (fi != open_file_ || k != next_) {
    if (fi != open_file_) {
      in_.close();
      in_.clear();
      in_.open(f, std::ios::binary);
      if (!in_) throw IoError(f + ": cannot open");
      open_file_ = fi;
    }
    const std::uintmax_t at = L.header_bytes + (stack_ ? 0 : std::uintmax_t(k) * slice_bytes_);
    in_.seekg(std::streamoff(at));
  }
  in_.read(reinterpret_cast<char*>(bytes_.data()), std::streamsize(slice_bytes_));
  if (std::size_t(in_.gcount()) != slice_bytes_) {
    throw InputError(f + ": truncated while reading slice " + std::to_string(k));
  }
  bytes_read_ += slice_bytes_;
  decodeSamples(bytes_.data(), slice_samples_, L.type, L.order, 1.0, 0.0, out);
  next_ = k + 1;
}

// ---------------------------------------------------------------------------------------
// NRRD (http://teem.sourceforge.net/nrrd/format.html): the fields a CT volume needs.

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

SampleType nrrdType(const std::string& file, int line, const std::string& text) {
  const std::string t = lowercase(text);
  static const std::pair<const char*, SampleType> names[] = {{"signed char", SampleType::Int8},
                                                             {"int8", SampleType::Int8},
                                                             {"int8_t", SampleType::Int8},
                                                             {"uchar", SampleType::UInt8},
                                                             {"unsigned char", SampleType::UInt8},
                                                             {"uint8", SampleType::UInt8},
                                                             {"uint8_t", SampleType::UInt8},
                                                             {"short", SampleType::Int16},
                                                             {"short int", SampleType::Int16},
                                                             {"signed short", SampleType::Int16},
                                                             {"signed short int", SampleType::Int16},
                                                             {"int16", SampleType::Int16},
                                                             {"int16_t", SampleType::Int16},
                                                             {"ushort", SampleType::UInt16},
                                                             {"unsigned short", SampleType::UInt16},
                                                             {"unsigned short int", SampleType::UInt16},
                                                             {"uint16", SampleType::UInt16},
                                                             {"uint16_t", SampleType::UInt16},
                                                             {"int", SampleType::Int32},
                                                             {"signed int", SampleType::Int32},
                                                             {"int32", SampleType::Int32},
                                                             {"int32_t", SampleType::Int32},
                                                             {"uint", SampleType::UInt32},
                                                             {"unsigned int", SampleType::UInt32},
                                                             {"uint32", SampleType::UInt32},
                                                             {"uint32_t", SampleType::UInt32},
                                                             {"float", SampleType::Float32},
                                                             {"double", SampleType::Float64}};
  for (const auto& [name, type] : names) {
    if (t == name) return type;
  }
  throw InputError(file, line,
                   "NRRD type '" + text + "' is not supported (8/16/32-bit integers, float, double)");
}

std::vector<double> parseNumbers(const std::string& file, int line, const std::string& field,
                                 const std::string& text) {
  std::vector<double> out;
  std::istringstream is(text);
  std::string tok;
  while (is >> tok) {
    double v = 0.0;
    if (!parseFiniteDouble(tok, &v)) {
      throw InputError(file, line, "NRRD field '" + field + "': '" + tok + "' is not a finite number");
    }
    out.push_back(v);
  }
  return out;
}

/// "(1,0,0) (0,1,0) (0,0,2)" or "none (1,0,0) ..." -> vectors (none skipped).
std::vector<openvdb::Vec3d> parseVectors(const std::string& file, int line, const std::string& text) {
  std::vector<openvdb::Vec3d> out;
  std::size_t p = 0;
  while (true) {
    const auto open = text.find('(', p);
    if (open == std::string::npos) break;
    const auto close = text.find(')', open);
    if (close == std::string::npos) throw InputError(file, line, "NRRD vector without ')'");
    std::string inner = text.substr(open + 1, close - open - 1);
    std::replace(inner.begin(), inner.end(), ',', ' ');
    const auto v = parseNumbers(file, line, "space directions", inner);
    if (v.size() != 3)
      throw InputError(file, line, "NRRD vector '" + text.substr(open, close - open + 1) + "' is not 3-D");
    out.emplace_back(v[0], v[1], v[2]);
    p = close + 1;
  }
  return out;
}

/// Reads `n` bytes from either a plain stream or a gzip stream.
class DataReader {
 public:
  /// `exact`: the file holds nothing but the skipped bytes and the samples (detached data).
  DataReader(const std::string& file, std::uintmax_t offset, bool gzip, long byte_skip,
             std::uintmax_t data_bytes, bool exact)
      : file_(file), gzip_(gzip) {
    if (gzip) {
      // Deflate compresses by at most 1032:1, so a stream too short to hold the samples is
      // refused before reading (a 100-byte file cannot claim 80 GB of samples).
      const std::uintmax_t size = fileSize(file);
      const std::uintmax_t compressed = size > offset ? size - offset : 0;
      const std::uintmax_t most = compressed > std::numeric_limits<std::uintmax_t>::max() / 1032
                                      ? std::numeric_limits<std::uintmax_t>::max()
                                      : compressed * 1032 + 64;
      if (data_bytes + std::uintmax_t(std::max(0L, byte_skip)) > most) {
        std::ostringstream os;
        os << file << ": truncated: " << compressed << " bytes of gzip data cannot hold the " << data_bytes
           << " bytes of samples the header declares";
        throw InputError(os.str());
      }
      std::FILE* f = std::fopen(file.c_str(), "rb");
      if (!f) throw IoError(file + ": cannot open");
      if (std::fseek(f, long(offset), SEEK_SET) != 0) {
        std::fclose(f);
        throw InputError(file + ": data offset beyond the end of the file");
      }
      // gzdopen owns a duplicate of the descriptor, which shares the position set by fseek.
      gz_ = gzdopen(dup(fileno(f)), "rb");
      std::fclose(f);
      if (!gz_) throw IoError(file + ": cannot open the gzip stream");
      // zlib reads a stream without the gzip magic as plain bytes ("transparent" mode).
      if (gzdirect(gz_)) throw InputError(file + ": the data is not gzip-compressed (encoding: gzip)");
      if (byte_skip > 0) skip(std::size_t(byte_skip));
    } else {
      const std::uintmax_t size = fileSize(file);
      std::uintmax_t start = offset;
      if (byte_skip == -1) {
        if (size < data_bytes) {
          throw InputError(file + ": truncated: " + std::to_string(size) + " bytes, the data alone needs " +
                           std::to_string(data_bytes));
        }
        start = size - data_bytes;
      } else {
        start += std::uintmax_t(byte_skip);
      }
      if (start > size || size - start < data_bytes) {
        std::ostringstream os;
        os << file << ": truncated: the data needs " << data_bytes << " bytes from offset " << start
           << ", the file has " << size << " bytes";
        throw InputError(os.str());
      }
      if (exact && byte_skip != -1 && size - start != data_bytes) {
        std::ostringstream os;
        os << file << ": wrong size: the detached data should be " << data_bytes << " bytes after " << start
           << " skipped, the file has " << size << " bytes";
        throw InputError(os.str());
      }
      in_.open(file, std::ios::binary);
      if (!in_) throw IoError(file + ": cannot open");
      in_.seekg(std::streamoff(start));
    }
  }
  ~DataReader() {
    if (gz_) gzclose(gz_);
  }
  DataReader(const DataReader&) = delete;
  DataReader& operator=(const DataReader&) = delete;

  /// Skips `n` bytes of samples (seek, or decompress and drop).
  void skipBytes(std::uintmax_t n) {
    if (gzip_) {
      skip(std::size_t(n));
    } else {
      in_.seekg(std::streamoff(n), std::ios::cur);
    }
  }

  void read(unsigned char* out, std::size_t n, int slice) {
    if (gzip_) {
      std::size_t got = 0;
      while (got < n) {
        const unsigned chunk = unsigned(std::min<std::size_t>(n - got, 1u << 30));
        const int r = gzread(gz_, out + got, chunk);
        if (r < 0) {
          int err = 0;
          throw InputError(file_ + ": corrupt gzip data in slice " + std::to_string(slice) + ": " +
                           gzerror(gz_, &err));
        }
        if (r == 0) break;
        got += std::size_t(r);
      }
      if (got != n) throw InputError(file_ + ": truncated: gzip data ends in slice " + std::to_string(slice));
    } else {
      in_.read(reinterpret_cast<char*>(out), std::streamsize(n));
      if (std::size_t(in_.gcount()) != n)
        throw InputError(file_ + ": truncated in slice " + std::to_string(slice));
    }
  }

 private:
  void skip(std::size_t n) {
    std::vector<unsigned char> buf(std::min<std::size_t>(n, 1 << 16));
    while (n > 0) {
      const std::size_t c = std::min(n, buf.size());
      if (gzread(gz_, buf.data(), unsigned(c)) != int(c))
        throw InputError(file_ + ": gzip data shorter than its byte skip");
      n -= c;
    }
  }

  std::string file_;
  bool gzip_;
  gzFile gz_ = nullptr;
  std::ifstream in_;
};

/// NRRD volumes, attached or detached, raw or gzip.
class NrrdSlices final : public VolumeSliceReader {
 public:
  NrrdSlices(const std::string& path, const VolumeReadOptions& options);
  void readSlice(int k, float* out) override;

 private:
  std::string path_;
  SampleType type_ = SampleType::UInt8;
  ByteOrder order_ = ByteOrder::Little;
  std::size_t slice_samples_ = 0, slice_bytes_ = 0;
  std::vector<unsigned char> bytes_;
  std::unique_ptr<DataReader> reader_;
  int next_ = 0;
};

NrrdSlices::NrrdSlices(const std::string& path, const VolumeReadOptions& options) : path_(path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open");
  std::string line;
  int lineno = 1;
  if (!std::getline(in, line) || line.rfind("NRRD000", 0) != 0) {
    throw InputError(path, 1, "not a NRRD file (it must start with NRRD000N)");
  }
  SampleType type = SampleType::UInt8;
  bool have_type = false;
  int dimension = 0;
  std::vector<double> sizes, spacings, origin_v;
  std::vector<openvdb::Vec3d> directions;
  ByteOrder order = ByteOrder::Little;
  bool have_endian = false;
  std::string encoding = "raw";
  std::string data_file;
  long line_skip = 0, byte_skip = 0;
  bool blank_seen = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {
      blank_seen = true;
      break;
    }
    if (line[0] == '#') continue;
    if (line.find(":=") != std::string::npos && line.find(": ") == std::string::npos)
      continue;  // key/value pair
    const auto colon = line.find(": ");
    if (colon == std::string::npos)
      throw InputError(path, lineno, "NRRD header line is not 'field: value': '" + line + "'");
    const std::string field = lowercase(trim(line.substr(0, colon)));
    const std::string value = trim(line.substr(colon + 2));
    if (field == "type") {
      type = nrrdType(path, lineno, value);
      have_type = true;
    } else if (field == "dimension") {
      long long d = 0;
      if (!parseInteger(value, 0, 1000, &d)) {
        throw InputError(path, lineno, "NRRD dimension '" + value + "' is not a number");
      }
      dimension = int(d);
      if (dimension < 2 || dimension > 3)
        throw InputError(path, lineno,
                         "NRRD dimension " + value + ": only 2-D slices and 3-D volumes are read");
    } else if (field == "sizes") {
      sizes = parseNumbers(path, lineno, field, value);
    } else if (field == "spacings") {
      spacings = parseNumbers(path, lineno, field, value);
    } else if (field == "space directions") {
      directions = parseVectors(path, lineno, value);
    } else if (field == "space origin") {
      const auto v = parseVectors(path, lineno, value);
      if (v.size() != 1) throw InputError(path, lineno, "NRRD space origin must be one vector");
      origin_v = {v[0][0], v[0][1], v[0][2]};
    } else if (field == "endian") {
      if (value == "big")
        order = ByteOrder::Big;
      else if (value == "little")
        order = ByteOrder::Little;
      else
        throw InputError(path, lineno, "NRRD endian '" + value + "' (little or big)");
      have_endian = true;
    } else if (field == "encoding") {
      encoding = lowercase(value);
      if (encoding == "gz") encoding = "gzip";
      if (encoding != "raw" && encoding != "gzip") {
        throw InputError(path, lineno, "NRRD encoding '" + value + "' is not supported (raw, gzip)");
      }
    } else if (field == "data file" || field == "datafile") {
      if (value.rfind("LIST", 0) == 0 || value.find('%') != std::string::npos) {
        throw InputError(path, lineno,
                         "NRRD multi-file data ('" + value + "') is not supported: give one data file");
      }
      data_file = value;
    } else if (field == "line skip" || field == "lineskip") {
      long long n = 0;
      if (!parseInteger(value, 0, 1LL << 40, &n)) {
        throw InputError(path, lineno, "NRRD line skip must be a number >= 0");
      }
      line_skip = long(n);
    } else if (field == "byte skip" || field == "byteskip") {
      long long n = 0;
      if (!parseInteger(value, -1, 1LL << 40, &n)) {
        throw InputError(path, lineno, "NRRD byte skip must be a number >= -1");
      }
      byte_skip = long(n);
    }
    // Other fields (kinds, units, space, content, centerings, ...) do not change the samples.
  }
  if (!have_type) throw InputError(path, lineno, "NRRD header has no 'type' field");
  if (dimension == 0) throw InputError(path, lineno, "NRRD header has no 'dimension' field");
  if (int(sizes.size()) != dimension)
    throw InputError(path, lineno, "NRRD 'sizes' must list " + std::to_string(dimension) + " numbers");
  if (sampleBytes(type) > 1 && !have_endian)
    throw InputError(path, lineno, "NRRD header has no 'endian' field for multi-byte samples");
  if (byte_skip == -1 && encoding != "raw")
    throw InputError(path, lineno, "NRRD byte skip -1 is only allowed with raw encoding");

  openvdb::Coord dims(1, 1, 1);
  for (int a = 0; a < dimension; ++a) {
    if (!(sizes[a] >= 1) || sizes[a] != std::floor(sizes[a]) || sizes[a] > 1e9)
      throw InputError(path, lineno, "NRRD size " + std::to_string(sizes[a]) + " is not a positive integer");
    dims[a] = int(sizes[a]);
  }
  std::array<openvdb::Vec3d, 3> axes = {openvdb::Vec3d(1, 0, 0), openvdb::Vec3d(0, 1, 0),
                                        openvdb::Vec3d(0, 0, 1)};
  if (!directions.empty()) {
    if (int(directions.size()) != dimension)
      throw InputError(path, lineno, "NRRD 'space directions' must give one vector per axis");
    for (int a = 0; a < dimension; ++a) axes[a] = directions[a];
  } else if (!spacings.empty()) {
    if (int(spacings.size()) != dimension)
      throw InputError(path, lineno, "NRRD 'spacings' must list one number per axis");
    for (int a = 0; a < dimension; ++a) {
      if (!(spacings[a] > 0) || !std::isfinite(spacings[a]))
        throw InputError(path, lineno, "NRRD spacing must be positive");
      axes[a] = openvdb::Vec3d(0);
      axes[a][a] = spacings[a];
    }
  }
  // Written so that NaN fails too (a NaN comparison is false), and an overflowing product.
  const double volume = std::abs(axes[0].cross(axes[1]).dot(axes[2]));
  if (!(volume > 0.0) || !std::isfinite(volume))
    throw InputError(path, lineno, "NRRD space directions are degenerate or not finite");
  openvdb::Vec3d origin(0);
  if (!origin_v.empty()) origin = openvdb::Vec3d(origin_v[0], origin_v[1], origin_v[2]);
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(origin[a])) throw InputError(path, lineno, "NRRD space origin is not finite");
  }

  // Where the samples are: after the blank line, or in the detached data file.
  std::string data_path = path;
  std::uintmax_t offset = 0;
  if (data_file.empty()) {
    if (!blank_seen)
      throw InputError(path, lineno, "NRRD header without a blank line before the data, and no 'data file'");
    offset = std::uintmax_t(in.tellg());
  } else {
    fs::path p(data_file);
    if (p.is_absolute() && !options.allow_absolute_data_file) {
      throw InputError(path, lineno,
                       "NRRD data file '" + data_file +
                           "' is an absolute path: detached data is read relative to the header "
                           "(allow absolute paths with --allow-absolute-data-file)");
    }
    if (p.is_relative()) p = fs::path(path).parent_path() / p;
    data_path = p.string();
    std::error_code ec;
    if (!fs::exists(data_path, ec)) throw IoError(path + ": data file " + data_path + " not found");
    if (!fs::is_regular_file(data_path, ec))
      throw InputError(path, lineno, "NRRD data file " + data_path + " is not a regular file");
  }
  if (line_skip > 0) {
    std::ifstream d(data_path, std::ios::binary);
    d.seekg(std::streamoff(offset));
    std::string skipped;
    for (long i = 0; i < line_skip; ++i) {
      if (!std::getline(d, skipped)) throw InputError(data_path + ": shorter than its line skip");
    }
    offset = std::uintmax_t(d.tellg());
  }
  in.close();

  const std::string what = path + ": NRRD " + dimsText(dims) + " " + toString(type) + " volume";
  const std::size_t slice_samples = checkedProduct({std::uint64_t(dims.x()), std::uint64_t(dims.y())}, what);
  const std::size_t slice_bytes = checkedProduct({slice_samples, sampleBytes(type)}, what);
  const std::uint64_t data_bytes = checkedProduct({slice_bytes, std::uint64_t(dims.z())}, what);
  reader_ = std::make_unique<DataReader>(data_path, offset, encoding == "gzip", byte_skip, data_bytes,
                                         !data_file.empty() && line_skip == 0);
  const double background = options.background ? *options.background : typeFloor(type);
  checkSliceBuffers(path, slice_samples, sampleBytes(type));
  type_ = type;
  order_ = order;
  slice_samples_ = slice_samples;
  slice_bytes_ = slice_bytes;
  bytes_.resize(slice_bytes);
  info_.format = "nrrd";
  info_.sample_type = toString(type);
  info_.dims = dims;
  info_.spacing = openvdb::Vec3d(axes[0].length(), axes[1].length(), axes[2].length());
  info_.origin = origin;
  info_.files = data_file.empty() ? 1 : 2;
  info_.background = background;
  axes_ = axes;
  origin_ = origin;
}

void NrrdSlices::readSlice(int k, float* out) {
  if (k < next_ || k >= info_.dims.z())
    throw Error("NRRD reader: slice " + std::to_string(k) + " out of order");
  if (k > next_) reader_->skipBytes(std::uintmax_t(k - next_) * slice_bytes_);
  reader_->read(bytes_.data(), slice_bytes_, k);
  bytes_read_ += slice_bytes_;
  decodeSamples(bytes_.data(), slice_samples_, type_, order_, 1.0, 0.0, out);
  next_ = k + 1;
}

}  // namespace

namespace {

template <typename T>
void putSample(unsigned char* p, T v, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  for (std::size_t i = 0; i < sizeof(T); ++i) p[i] = swap ? b[sizeof(T) - 1 - i] : b[i];
}

template <typename T>
void encodeAs(const float* values, std::size_t n, bool swap, unsigned char* out) {
  for (std::size_t i = 0; i < n; ++i) {
    T v;
    if constexpr (std::is_integral_v<T>) {
      const double r = std::round(double(values[i]));
      const double lo = double(std::numeric_limits<T>::lowest());
      const double hi = double(std::numeric_limits<T>::max());
      v = T(std::clamp(std::isfinite(r) ? r : 0.0, lo, hi));
    } else {
      v = T(values[i]);
    }
    putSample(out + i * sizeof(T), v, swap);
  }
}

/// `n` floats encoded as `type` in byte order `order` into `out` (resized).
void encodeSamples(const float* values, std::size_t n, SampleType type, ByteOrder order,
                   std::vector<unsigned char>* out) {
  out->resize(n * sampleBytes(type));
  const bool swap = (order == ByteOrder::Little) != [] {
    const std::uint16_t one = 1;
    unsigned char b;
    std::memcpy(&b, &one, 1);
    return b == 1;
  }();
  unsigned char* p = out->data();
  switch (type) {
    case SampleType::Int8:
      encodeAs<std::int8_t>(values, n, false, p);
      break;
    case SampleType::UInt8:
      encodeAs<std::uint8_t>(values, n, false, p);
      break;
    case SampleType::Int16:
      encodeAs<std::int16_t>(values, n, swap, p);
      break;
    case SampleType::UInt16:
      encodeAs<std::uint16_t>(values, n, swap, p);
      break;
    case SampleType::Int32:
      encodeAs<std::int32_t>(values, n, swap, p);
      break;
    case SampleType::UInt32:
      encodeAs<std::uint32_t>(values, n, swap, p);
      break;
    case SampleType::Float32:
      encodeAs<float>(values, n, swap, p);
      break;
    case SampleType::Float64:
      encodeAs<double>(values, n, swap, p);
      break;
  }
}

}  // namespace

void writeRawVolume(const std::string& path, const float* values, const openvdb::Coord& dims, SampleType type,
                    ByteOrder order) {
  if (!values || dims.x() <= 0 || dims.y() <= 0 || dims.z() <= 0) {
    throw InputError(path + ": writeRawVolume needs data and positive dims");
  }
  const std::size_t n = std::size_t(dims.x()) * dims.y() * dims.z();
  std::vector<unsigned char> bytes;
  encodeSamples(values, n, type, order, &bytes);
  writeTextAtomically(path, std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

namespace {

const char* nrrdTypeName(SampleType type) {
  if (type == SampleType::Float32) return "float";
  if (type == SampleType::Float64) return "double";
  static const std::string names[] = {"int8", "uint8", "int16", "uint16", "int32", "uint32"};
  return names[int(type)].c_str();
}

}  // namespace

void writeNrrdVolume(const std::string& path, const openvdb::FloatGrid& grid, const openvdb::Coord& dims,
                     SampleType type, Progress* progress) {
  if (dims.x() <= 0 || dims.y() <= 0 || dims.z() <= 0) {
    throw InputError(path + ": writeNrrdVolume needs positive dims");
  }
  if (!grid.transform().isLinear()) throw InputError(path + ": NRRD needs a linear transform");
  const auto& xf = grid.transform();
  const openvdb::Vec3d o = xf.indexToWorld(openvdb::Vec3d(0, 0, 0));
  std::ostringstream h;
  h.precision(17);
  h << "NRRD0004\n# written by vdbscan\ntype: " << nrrdTypeName(type)
    << "\ndimension: 3\nspace dimension: 3\n"
    << "sizes: " << dims.x() << " " << dims.y() << " " << dims.z() << "\nspace directions:";
  for (int a = 0; a < 3; ++a) {
    openvdb::Vec3d e(0);
    e[a] = 1.0;
    const openvdb::Vec3d d = xf.indexToWorld(e) - o;
    h << " (" << d[0] << "," << d[1] << "," << d[2] << ")";
  }
  h << "\nspace origin: (" << o[0] << "," << o[1] << "," << o[2] << ")\n";
  if (sampleBytes(type) > 1) h << "endian: little\n";
  h << "encoding: raw\n\n";
  const std::string header = h.str();
  ProgressStage stage(progress, "writing NRRD");
  writeFileAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw IoError(tmp + ": cannot open for writing");
    out.write(header.data(), std::streamsize(header.size()));
    auto acc = grid.getConstAccessor();
    std::vector<float> slice(std::size_t(dims.x()) * dims.y());
    std::vector<unsigned char> bytes;
    for (int k = 0; k < dims.z(); ++k) {
      stage.update(double(k) / dims.z());
      std::size_t n = 0;
      for (int j = 0; j < dims.y(); ++j) {
        for (int i = 0; i < dims.x(); ++i) slice[n++] = acc.getValue(openvdb::Coord(i, j, k));
      }
      encodeSamples(slice.data(), slice.size(), type, ByteOrder::Little, &bytes);
      out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    }
    out.close();
    if (!out) throw IoError(path + ": write failed (disk full?)");
  });
}

openvdb::FloatGrid::Ptr VolumeSliceReader::makeGrid(const std::string& name) const {
  return finishVolumeGrid(openvdb::FloatGrid::create(float(info_.background)), name, axes_, origin_);
}

VolumeFormat detectVolumeFormat(const std::string& path, const VolumeReadOptions& options) {
  VolumeFormat format = options.format;
  if (format == VolumeFormat::Auto) {
    const std::string ext = lowerExtension(path);
    if (ext == ".nrrd" || ext == ".nhdr") {
      format = VolumeFormat::Nrrd;
    } else if (options.raw.dims.x() != 0) {
      format = VolumeFormat::Raw;
    } else if (isImageExtension(ext, ImageKind::Slice)) {
      format = VolumeFormat::ImageStack;
    } else if (fs::is_directory(path)) {
      const auto files = listFiles(path);
      const bool images = std::any_of(files.begin(), files.end(), [](const fs::path& f) {
        return isImageExtension(f.extension().string(), ImageKind::Slice);
      });
      format = images ? VolumeFormat::ImageStack : VolumeFormat::Dicom;
    } else if (!fs::exists(path)) {
      throw IoError(path + ": no such file or folder");
    } else {
      throw InputError(path +
                       ": unknown volume format: give a .nrrd/.nhdr file, a DICOM folder, "
                       "or the raw layout (dims, sample type, spacing) for headerless raw data");
    }
  }
  return format;
}

std::unique_ptr<VolumeSliceReader> openVolumeSlices(const std::string& path,
                                                    const VolumeReadOptions& options) {
  options.validate();
  switch (detectVolumeFormat(path, options)) {
    case VolumeFormat::Nrrd:
      return std::make_unique<NrrdSlices>(path, options);
    case VolumeFormat::Raw:
      return std::make_unique<RawSlices>(path, options);
    case VolumeFormat::Dicom:
      return openDicomSlices(path, options);
    default:
      return openImageStackSlices(path, options);
  }
}

openvdb::FloatGrid::Ptr readVolume(const std::string& path, const VolumeReadOptions& options,
                                   VolumeSummary* summary, Progress* progress) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  ProgressStage stage(progress, "reading volume");
  const VolumeFormat format = detectVolumeFormat(path, options);
  VolumeSummary local;
  VolumeSummary* s = summary ? summary : &local;
  *s = VolumeSummary{};
  openvdb::FloatGrid::Ptr grid = [&] {
    switch (format) {
      case VolumeFormat::Nrrd: {
        NrrdSlices reader(path, options);
        return readAllSlices(reader, options.grid_name, s, progress);
      }
      case VolumeFormat::Dicom:
        return readDicomSeries(path, options, s, progress);
      case VolumeFormat::ImageStack:
        return readImageStack(path, options, s, progress);
      default: {
        RawSlices reader(path, options);
        return readAllSlices(reader, options.grid_name, s, progress);
      }
    }
  }();
  s->active_voxels = std::size_t(grid->activeVoxelCount());
  if (!std::isfinite(s->min_value)) s->min_value = s->max_value = s->background;
  s->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return grid;
}

}  // namespace vdbscan
