#include "vdbscan/core/workspace.h"

#include <openvdb/io/Archive.h>
#include <openvdb/io/File.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/io.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <sstream>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "workspace_internal.h"

namespace vdbscan {

namespace {
// Workspace metadata is stored on every grid with this prefix, so that the file stays a plain
// OpenVDB file that any tool reads, and the metadata survives tools that keep grid metadata.
const char* const kMetaPrefix = "vdbscan:";
}  // namespace

void initializeOpenVDB() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

void checkVoxelSpacing(const openvdb::Vec3d& spacing, const std::string& what) {
  std::ostringstream os;
  os.precision(3);
  for (int a = 0; a < 3; ++a) {
    if (!(spacing[a] > 0) || !std::isfinite(spacing[a])) {
      os << what << ": voxel size must be finite and > 0, got " << spacing[0] << ", " << spacing[1] << ", "
         << spacing[2];
      throw InputError(os.str());
    }
  }
  // OpenVDB (math/Maps.h, ScaleMap) throws ArithmeticError below 3 x its double tolerance.
  if (spacing[0] * spacing[1] * spacing[2] < kMinVoxelVolume * 1.001) {
    os << what << ": voxel size " << spacing[0] << " x " << spacing[1] << " x " << spacing[2]
       << " world units is below OpenVDB's smallest voxel (a volume of " << kMinVoxelVolume
       << ", i.e. an edge of " << kMinVoxelEdge
       << " for cubes); use a coarser resolution or give the data in smaller units (mm instead of m)";
    throw InputError(os.str());
  }
}

Workspace::Workspace(double voxel_size, const openvdb::Vec3d& origin) {
  checkVoxelSpacing(openvdb::Vec3d(voxel_size), "workspace");
  initializeOpenVDB();
  transform_ = openvdb::math::Transform::createLinearTransform(voxel_size);
  transform_->postTranslate(origin);
}

Workspace::Workspace(openvdb::math::Transform::Ptr transform) : transform_(std::move(transform)) {
  initializeOpenVDB();
  if (!transform_) throw InputError("workspace: null transform");
  if (!transform_->isLinear()) throw InputError("workspace: transform must be linear");
}

Workspace Workspace::withSpacing(const openvdb::Vec3d& spacing, const openvdb::Vec3d& origin) {
  for (int i = 0; i < 3; ++i) {
    if (!(spacing[i] > 0)) throw InputError("workspace: spacing must be > 0 on every axis");
  }
  checkVoxelSpacing(spacing, "workspace");
  initializeOpenVDB();
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  m.setToScale(spacing);
  m.setTranslation(origin);
  return Workspace(openvdb::math::Transform::createLinearTransform(m));
}

namespace {

/// Reads a file that validateVdbFile() accepted, the way openvdb::io::File does, but through an
/// ifstream that throws at the first read past the end (OpenVDB never checks the stream state,
/// so a corrupt count would otherwise loop over a failed stream).
class GuardedVdbReader : public openvdb::io::Archive {
 public:
  void read(const std::string& path, const std::vector<workspace_internal::VdbGridLayout>& layout) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path + ": cannot be read");
    in.exceptions(std::ios::failbit | std::ios::badbit);
    readHeader(in);
    auto stream_meta = std::make_shared<openvdb::io::StreamMetadata>();
    stream_meta->setSeekable(true);
    openvdb::io::setStreamMetadataPtr(in, stream_meta, /*transfer=*/false);
    setFormatVersion(in);
    setLibraryVersion(in);
    setDataCompression(in);
    meta = std::make_shared<openvdb::MetaMap>();
    meta->readMeta(in);
    grids = std::make_shared<openvdb::GridPtrVec>();
    NamedGridMap named;
    std::vector<openvdb::io::GridDescriptor> descriptors;
    for (const auto& grid_layout : layout) {
      in.seekg(grid_layout.descriptor_pos);
      openvdb::io::GridDescriptor gd;
      openvdb::GridBase::Ptr grid = gd.read(in);
      if (!grid) throw InputError(path + ": grid '" + gd.gridName() + "' of unknown type " + gd.gridType());
      in.seekg(gd.getGridPos());
      readGrid(grid, gd, in);
      if (grid->getName().empty()) grid->setName(gd.gridName());
      grids->push_back(grid);
      named[gd.uniqueName()] = grid;
      descriptors.push_back(gd);
    }
    for (const auto& gd : descriptors) connectInstance(gd, named);
  }
  openvdb::GridPtrVecPtr grids;
  openvdb::MetaMap::Ptr meta;
};

}  // namespace

void Workspace::insert(const std::string& name, openvdb::GridBase::Ptr grid) {
  if (name.empty()) throw InputError("workspace: grid name must not be empty");
  if (!grid) throw InputError("workspace: grid '" + name + "' is null");
  if (grid->transform() != *transform_) {
    throw InputError("workspace: grid '" + name +
                     "' has a transform different from the workspace's (voxel size " +
                     std::to_string(grid->voxelSize()[0]) + " vs " + std::to_string(voxelSize()[0]) + ")");
  }
  grid->setTransform(transform_);
  grid->setName(name);
  grids_[name] = std::move(grid);
}

std::vector<std::string> Workspace::names() const {
  std::vector<std::string> out;
  for (const auto& kv : grids_) out.push_back(kv.first);
  return out;
}

openvdb::GridBase::Ptr Workspace::base(const std::string& name) const {
  auto it = grids_.find(name);
  if (it == grids_.end()) {
    std::string have;
    for (const auto& kv : grids_) have += (have.empty() ? "" : ", ") + kv.first;
    throw InputError("workspace has no grid '" + name + "' (it has: " + (have.empty() ? "none" : have) + ")");
  }
  return it->second;
}

void Workspace::throwWrongType(const std::string& name, const std::string& wanted) const {
  throw InputError("workspace grid '" + name + "' is of type " + base(name)->type() + ", not " + wanted);
}

std::string Workspace::meta(const std::string& key, const std::string& fallback) const {
  auto it = meta_.find(key);
  return it == meta_.end() ? fallback : it->second;
}

void Workspace::save(const std::string& path) const {
  openvdb::GridPtrVec grids;
  for (const auto& kv : grids_) {
    // Shallow copy: shares the tree, so saving is cheap and the workspace is not modified.
    openvdb::GridBase::Ptr g = kv.second->copyGrid();
    for (const auto& m : meta_) g->insertMeta(kMetaPrefix + m.first, openvdb::StringMetadata(m.second));
    grids.push_back(g);
  }
  openvdb::MetaMap file_meta;
  for (const auto& m : meta_) file_meta.insertMeta(kMetaPrefix + m.first, openvdb::StringMetadata(m.second));
  // Transform of a workspace without grids: kept as file metadata so load() restores it.
  const openvdb::Mat4d mat = transform_->baseMap()->getAffineMap()->getMat4();
  std::string mat_text;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) mat_text += (mat_text.empty() ? "" : " ") + std::to_string(mat(r, c));
  file_meta.insertMeta(std::string(kMetaPrefix) + "transform", openvdb::StringMetadata(mat_text));
  writeFileAtomically(path, [&](const std::string& tmp) {
    try {
      openvdb::io::File file(tmp);
      file.write(grids, file_meta);
      file.close();
    } catch (const openvdb::Exception& e) {
      throw IoError(path + ": cannot write workspace: " + e.what());
    }
  });
}

Workspace Workspace::load(const std::string& path) {
  initializeOpenVDB();
  if (!std::filesystem::exists(path)) throw IoError(path + ": no such file");
  requireRegularOrFolder(path);
  if (std::filesystem::is_directory(path)) throw InputError(path + ": is a folder, not a .vdb file");
  // OpenVDB trusts every length and count it reads (a string length read past the end of a
  // truncated file allocates gigabytes of spaces): check the whole layout first, then let
  // OpenVDB read from a stream that throws at the first read past the end.
  const std::vector<workspace_internal::VdbGridLayout> layout = workspace_internal::validateVdbFile(path);
  openvdb::GridPtrVecPtr grids;
  openvdb::MetaMap::Ptr file_meta;
  try {
    GuardedVdbReader reader;
    reader.read(path, layout);
    grids = reader.grids;
    file_meta = reader.meta;
  } catch (const std::ios_base::failure&) {
    throw InputError(path + ": not a readable OpenVDB file: its data ends early or is corrupt");
  } catch (const std::bad_alloc&) {
    throw InputError(path +
                     ": not a readable OpenVDB file: a size stored in it would need more memory than "
                     "there is (corrupt?)");
  } catch (const openvdb::Exception& e) {
    throw InputError(path + ": not a readable OpenVDB file: " + e.what());
  } catch (const std::exception& e) {
    throw InputError(path + ": not a readable OpenVDB file: " + e.what());
  }
  openvdb::math::Transform::Ptr xform;
  if (!grids->empty()) {
    xform = (*grids)[0]->transformPtr()->copy();
  } else {
    xform = openvdb::math::Transform::createLinearTransform(1.0);
    auto it = file_meta->beginMeta();
    for (; it != file_meta->endMeta(); ++it) {
      if (it->first == std::string(kMetaPrefix) + "transform") {
        std::istringstream ss(it->second->str());
        openvdb::Mat4d m;
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) ss >> m(r, c);
        if (ss) xform = openvdb::math::Transform::createLinearTransform(m);
      }
    }
  }
  if (!xform->isLinear()) throw InputError(path + ": grid transform is not linear");
  Workspace ws(xform);
  for (auto it = file_meta->beginMeta(); it != file_meta->endMeta(); ++it) {
    const std::string& key = it->first;
    if (key.rfind(kMetaPrefix, 0) == 0 && key != std::string(kMetaPrefix) + "transform") {
      ws.meta_[key.substr(std::string(kMetaPrefix).size())] = it->second->str();
    }
  }
  for (auto& g : *grids) {
    if (g->transform() != *xform) {
      throw InputError(path + ": grid '" + g->getName() + "' has a transform different from grid '" +
                       (*grids)[0]->getName() + "'; a workspace needs one transform");
    }
    std::string name = g->getName();
    if (name.empty()) name = "grid" + std::to_string(ws.grids_.size());
    // Strip the workspace metadata copies from the grid itself.
    std::vector<std::string> keys;
    for (auto it = g->beginMeta(); it != g->endMeta(); ++it)
      if (it->first.rfind(kMetaPrefix, 0) == 0) keys.push_back(it->first);
    for (const auto& k : keys) g->removeMeta(k);
    if (ws.grids_.count(name)) throw InputError(path + ": two grids named '" + name + "'");
    g->setTransform(ws.transform_);
    ws.grids_[name] = g;
  }
  return ws;
}

}  // namespace vdbscan

namespace vdbscan::workspace_internal {

namespace {

// Names, type names and map names are short; metadata values (JSON parameters) may be long but
// never longer than the bytes that are left.
constexpr std::uint32_t kMaxNameBytes = 1 << 16;
constexpr std::uint32_t kMaxTypeNameBytes = 1024;
constexpr std::int64_t kMagic = 0x56444220;  // OPENVDB_MAGIC, " BDV"

/// Reads little-endian fields of a .vdb file, never past `end`, naming what it reads.
class BoundedReader {
 public:
  BoundedReader(const std::string& path, std::int64_t size)
      : path_(path), size_(size), in_(path, std::ios::binary) {
    if (!in_) throw IoError(path + ": cannot be read");
  }
  std::int64_t pos() const { return pos_; }
  std::int64_t size() const { return size_; }
  void seek(std::int64_t pos, const std::string& what) {
    if (pos < 0 || pos > size_) fail(what + " at byte " + std::to_string(pos) + " is outside the file");
    in_.clear();
    in_.seekg(pos);
    pos_ = pos;
  }
  template <typename T>
  T value(const std::string& what, std::int64_t end) {
    T v{};
    bytes(reinterpret_cast<char*>(&v), sizeof(T), what, end);
    return v;
  }
  std::string string(const std::string& what, std::uint32_t max_bytes, std::int64_t end) {
    const auto n = value<std::uint32_t>(what + " length", end);
    if (n > max_bytes || static_cast<std::int64_t>(n) > end - pos_) {
      fail(what + " at byte " + std::to_string(pos_ - 4) + " claims " + std::to_string(n) + " bytes, " +
           std::to_string(std::max<std::int64_t>(0, end - pos_)) + " are left");
    }
    std::string s(n, '\0');
    if (n > 0) bytes(s.data(), n, what, end);
    return s;
  }
  void skip(std::int64_t n, const std::string& what, std::int64_t end) {
    if (n < 0 || n > end - pos_) {
      fail(what + " at byte " + std::to_string(pos_) + " claims " + std::to_string(n) + " bytes, " +
           std::to_string(std::max<std::int64_t>(0, end - pos_)) + " are left");
    }
    seek(pos_ + n, what);
  }
  [[noreturn]] void fail(const std::string& why) const {
    throw InputError(path_ + ": not a readable OpenVDB file (truncated or corrupt): " + why);
  }

 private:
  void bytes(char* out, std::size_t n, const std::string& what, std::int64_t end) {
    if (static_cast<std::int64_t>(n) > end - pos_) {
      fail(what + " at byte " + std::to_string(pos_) + " runs past the end of its section (" +
           std::to_string(end) + ")");
    }
    in_.read(out, static_cast<std::streamsize>(n));
    if (!in_) fail(what + " at byte " + std::to_string(pos_) + " cannot be read");
    pos_ += static_cast<std::int64_t>(n);
  }
  std::string path_;
  std::int64_t size_;
  std::ifstream in_;
  std::int64_t pos_ = 0;
};

/// A MetaMap: a count, then per entry a name, a type name and a sized value.
void checkMetaMap(BoundedReader& r, const std::string& what, std::int64_t end) {
  const auto count = r.value<std::uint32_t>(what + " count", end);
  // Each entry takes at least three 4-byte lengths.
  if (static_cast<std::int64_t>(count) > (end - r.pos()) / 12) {
    r.fail(what + " count " + std::to_string(count) + " cannot fit in the " + std::to_string(end - r.pos()) +
           " bytes that are left");
  }
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::string name = r.string(what + " name", kMaxNameBytes, end);
    r.string(what + " '" + name + "' type", kMaxTypeNameBytes, end);
    const auto bytes = r.value<std::uint32_t>(what + " '" + name + "' size", end);
    r.skip(bytes, what + " '" + name + "' value", end);
  }
}

}  // namespace

std::vector<VdbGridLayout> validateVdbFile(const std::string& path) {
  std::error_code ec;
  const auto file_size = std::filesystem::file_size(path, ec);
  if (ec) throw IoError(path + ": cannot be read: " + ec.message());
  const auto size = static_cast<std::int64_t>(file_size);
  BoundedReader r(path, size);
  if (size < 8 || r.value<std::int64_t>("magic number", size) != kMagic) {
    throw InputError(path + ": not an OpenVDB file (no VDB magic number)");
  }
  const auto version = r.value<std::uint32_t>("file format version", size);
  // 218: the UUID as text (OpenVDB 2.0, 2013); older files are not read.
  if (version < 218 || version > openvdb::OPENVDB_FILE_VERSION) {
    r.fail("file format version " + std::to_string(version) + " (this build reads 218 to " +
           std::to_string(openvdb::OPENVDB_FILE_VERSION) + ")");
  }
  r.value<std::uint32_t>("library major version", size);
  r.value<std::uint32_t>("library minor version", size);
  const auto has_offsets = r.value<char>("grid offsets flag", size);
  if (has_offsets != 1) {
    r.fail("the grids have no offsets (a file written as a stream, or a corrupt flag " +
           std::to_string(static_cast<int>(has_offsets)) + ")");
  }
  if (version >= 220 && version < 222) r.value<char>("compression flag", size);
  r.skip(36, "UUID", size);
  checkMetaMap(r, "file metadata", size);
  const auto count = r.value<std::int32_t>("grid count", size);
  // A descriptor is at least three lengths and three offsets.
  if (count < 0 || count > (size - r.pos()) / 36) {
    r.fail("grid count " + std::to_string(count) + " cannot fit in the " + std::to_string(size - r.pos()) +
           " bytes that are left");
  }
  std::vector<VdbGridLayout> grids;
  for (std::int32_t i = 0; i < count; ++i) {
    VdbGridLayout g;
    g.descriptor_pos = r.pos();
    const std::string where = "grid " + std::to_string(i);
    g.name = r.string(where + " name", kMaxNameBytes, size);
    const std::string label = "grid '" + g.name + "'";
    g.type = r.string(label + " type", kMaxTypeNameBytes, size);
    std::string type = g.type;
    const std::string half = "_HalfFloat";
    if (type.size() > half.size() && type.compare(type.size() - half.size(), half.size(), half) == 0) {
      type.resize(type.size() - half.size());
    }
    if (!openvdb::GridBase::isRegistered(type)) r.fail(label + " has an unknown grid type '" + g.type + "'");
    if (version >= 216) r.string(label + " instance parent", kMaxNameBytes, size);
    g.grid_pos = r.value<std::int64_t>(label + " grid offset", size);
    g.block_pos = r.value<std::int64_t>(label + " data offset", size);
    g.end_pos = r.value<std::int64_t>(label + " end offset", size);
    if (g.grid_pos != r.pos() || g.block_pos < g.grid_pos || g.end_pos < g.block_pos || g.end_pos > size) {
      r.fail(label + " offsets " + std::to_string(g.grid_pos) + ", " + std::to_string(g.block_pos) + ", " +
             std::to_string(g.end_pos) + " are inconsistent with the descriptor's end at byte " +
             std::to_string(r.pos()) + " and the file size " + std::to_string(size));
    }
    if (version >= 222) {
      const auto compression = r.value<std::uint32_t>(label + " compression", g.block_pos);
      if (compression > 7) r.fail(label + " has unknown compression flags " + std::to_string(compression));
    }
    checkMetaMap(r, label + " metadata", g.block_pos);
    const std::string map = r.string(label + " transform type", kMaxTypeNameBytes, g.block_pos);
    if (!openvdb::math::MapRegistry::isRegistered(map)) {
      r.fail(label + " has an unknown transform type '" + map + "'");
    }
    grids.push_back(g);
    r.seek(g.end_pos, label + " end");
  }
  return grids;
}

}  // namespace vdbscan::workspace_internal
