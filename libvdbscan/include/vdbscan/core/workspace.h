// The one sparse workspace every pipeline reads and writes (DESIGN.md, "One workspace").
//
// A Workspace is a registry of named, typed OpenVDB grids that all share one transform (voxel
// size, origin, possibly anisotropic scale), plus metadata (units, provenance, parameters). It
// is saved and loaded as one `.vdb` file. Algorithms take the grids they need as arguments;
// the workspace only holds them.
//
// Conventional names: "solid" (what may still be occupied), "labels" (free / occupied /
// unknown, surface tags), "color", "sdf" (narrow-band level set), "weight", "density" (CT).
#pragma once

#include <openvdb/openvdb.h>

#include <map>
#include <string>
#include <vector>

namespace vdbscan {

/// Initialises OpenVDB's grid registry once (thread-safe, idempotent).
void initializeOpenVDB();

/// The smallest voxel OpenVDB accepts: a linear transform whose voxel volume (the product of
/// the edges) is below 3e-15 world units^3 is refused ("Non-zero scale values required"), so
/// cubic voxels must be at least about 1.44e-5 world units. Give such data in smaller units
/// (mm instead of m).
constexpr double kMinVoxelVolume = 3e-15;
/// kMinVoxelVolume's cube root, for messages and --help: 1.44e-5 world units.
constexpr double kMinVoxelEdge = 1.4423e-5;

/// Throws InputError naming `what` when `spacing` (world units per axis) is not finite and
/// positive or is below OpenVDB's minimum (kMinVoxelVolume), before OpenVDB would throw.
void checkVoxelSpacing(const openvdb::Vec3d& spacing, const std::string& what);

class Workspace {
 public:
  /// Uniform voxels of `voxel_size` world units; voxel (0,0,0) is centred at `origin`.
  explicit Workspace(double voxel_size = 1.0, const openvdb::Vec3d& origin = openvdb::Vec3d(0));
  /// Any linear transform (anisotropic spacing, e.g. CT with thick slices).
  explicit Workspace(openvdb::math::Transform::Ptr transform);

  /// Anisotropic voxels: spacing per axis in world units, voxel (0,0,0) centred at `origin`.
  static Workspace withSpacing(const openvdb::Vec3d& spacing,
                               const openvdb::Vec3d& origin = openvdb::Vec3d(0));

  const openvdb::math::Transform& transform() const { return *transform_; }
  openvdb::math::Transform::Ptr transformPtr() const { return transform_; }
  /// Voxel size per axis in world units.
  openvdb::Vec3d voxelSize() const { return transform_->voxelSize(); }

  /// Creates (or replaces) a grid of type GridT named `name` with the workspace transform.
  template <typename GridT>
  typename GridT::Ptr create(const std::string& name, const typename GridT::ValueType& background = {}) {
    auto grid = GridT::create(background);
    grid->setTransform(transform_);
    insert(name, grid);
    return grid;
  }

  /// Adds or replaces `grid` under `name`. The grid's transform must equal the workspace's
  /// (InputError otherwise); its name is set to `name`.
  void insert(const std::string& name, openvdb::GridBase::Ptr grid);

  bool has(const std::string& name) const { return grids_.count(name) != 0; }
  /// Names in alphabetical order.
  std::vector<std::string> names() const;
  /// Removes the grid; no effect when absent.
  void remove(const std::string& name) { grids_.erase(name); }

  /// The grid named `name`; InputError naming the grid when absent.
  openvdb::GridBase::Ptr base(const std::string& name) const;

  /// The grid named `name` as GridT; InputError when absent or of another type.
  template <typename GridT>
  typename GridT::Ptr get(const std::string& name) const {
    auto grid = openvdb::gridPtrCast<GridT>(base(name));
    if (!grid) throwWrongType(name, GridT::gridType());
    return grid;
  }

  /// Free-form metadata saved with the file: "units" (e.g. "m", "mm"), "provenance" (what made
  /// it), "parameters" (JSON text of the options used), and anything else.
  void setMeta(const std::string& key, const std::string& value) { meta_[key] = value; }
  /// The value, or `fallback` when absent.
  std::string meta(const std::string& key, const std::string& fallback = "") const;
  const std::map<std::string, std::string>& allMeta() const { return meta_; }

  /// Writes every grid and the metadata to one `.vdb`, atomically (temp file then rename).
  void save(const std::string& path) const;
  /// Reads a `.vdb` written by save() or by any OpenVDB tool. Grids must share one transform
  /// (InputError otherwise); a file of one grid is accepted whatever its transform. IoError
  /// when unreadable.
  static Workspace load(const std::string& path);

 private:
  [[noreturn]] void throwWrongType(const std::string& name, const std::string& wanted) const;

  openvdb::math::Transform::Ptr transform_;
  std::map<std::string, openvdb::GridBase::Ptr> grids_;
  std::map<std::string, std::string> meta_;
};

}  // namespace vdbscan
