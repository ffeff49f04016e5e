// The layout check a .vdb file passes before OpenVDB reads it (Workspace::load).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace vdbscan::workspace_internal {

/// Where one grid of a .vdb file lies (byte offsets from the start of the file).
struct VdbGridLayout {
  std::string name;             ///< unique name from the grid descriptor
  std::string type;             ///< grid type, e.g. "Tree_float_5_4_3"
  std::int64_t descriptor_pos;  ///< the grid descriptor
  std::int64_t grid_pos;        ///< grid metadata and transform
  std::int64_t block_pos;       ///< tree topology and values
  std::int64_t end_pos;         ///< one past the grid's last byte
};

/// Walks the header, the file metadata, every grid descriptor, each grid's metadata and the
/// name of its transform's map (every part OpenVDB reads with lengths it trusts) and checks
/// each length and count against the bytes that are left, each offset against the file size
/// and the next part, every grid type and map type against OpenVDB's registries. Throws
/// InputError naming `path`, the part and the byte offset at the first inconsistency.
/// Returns the grids in file order.
std::vector<VdbGridLayout> validateVdbFile(const std::string& path);

}  // namespace vdbscan::workspace_internal
