#include "vdbscan/core/workspace.h"

#include <openvdb/io/File.h>

#include <filesystem>
#include <mutex>
#include <sstream>

#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"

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

Workspace::Workspace(double voxel_size, const openvdb::Vec3d& origin) {
  if (!(voxel_size > 0))
    throw InputError("workspace: voxel size must be > 0, got " + std::to_string(voxel_size));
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
  initializeOpenVDB();
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  m.setToScale(spacing);
  m.setTranslation(origin);
  return Workspace(openvdb::math::Transform::createLinearTransform(m));
}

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
  openvdb::GridPtrVecPtr grids;
  openvdb::MetaMap::Ptr file_meta;
  try {
    openvdb::io::File file(path);
    file.open();
    grids = file.getGrids();
    file_meta = file.getMetadata();
    file.close();
  } catch (const openvdb::Exception& e) {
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
