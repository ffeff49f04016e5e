// PLY meshes with per-vertex scalar properties beside the geometry (a deviation, a class, a
// confidence, a label per vertex), as CloudCompare and MeshLab show scalar fields.
//
// The file is binary little-endian, written atomically (a temporary file renamed over the
// target): vertex x y z (float, or double), nx ny nz (float) and red green blue (uchar) when
// the mesh has them, then the scalar properties in the order given; faces as writeMesh writes
// them (triangles then quads in one `face` element, uchar count and int indices, an int
// `label` when the mesh has labels). readMesh() reads such a file back, skipping the scalars.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// The stored type of a scalar property, by its PLY name.
enum class PlyScalarType : std::uint8_t { UInt8, Int32, Float32, Float64 };

template <>
struct EnumNames<PlyScalarType> {
  static constexpr const char* what = "PLY scalar type";
  static constexpr std::pair<PlyScalarType, const char*> table[] = {{PlyScalarType::UInt8, "uchar"},
                                                                    {PlyScalarType::Int32, "int"},
                                                                    {PlyScalarType::Float32, "float"},
                                                                    {PlyScalarType::Float64, "double"}};
};

/// One scalar per vertex.
struct PlyVertexProperty {
  std::string name;  ///< the PLY property name: letters, digits and '_', not a geometry name
  PlyScalarType type = PlyScalarType::Float32;
  /// One value per vertex. Integer types take whole numbers in their range; float types any
  /// value (NaN included), rounded to the type.
  std::vector<double> values;
};

struct PlyPropertiesOptions {
  std::vector<std::string> comments;  ///< header `comment` lines, in order (no line breaks)
  bool double_precision = false;      ///< vertex coordinates as double instead of float
  bool normals = true;                ///< write the vertex normals when the mesh has them
  bool colors = true;                 ///< write the vertex colours when the mesh has them
  bool labels = true;                 ///< write the face labels when the mesh has them
  /// Throws InputError for a comment with a line break.
  void validate() const;
};

/// Writes `mesh` with `properties` to `path` (see the file comment). Throws InputError for an
/// invalid mesh, a property with a bad or repeated name, a value count other than the vertex
/// count or a value its integer type cannot hold (each message names the property), IoError
/// when the file cannot be written.
void writePlyWithProperties(const std::string& path, const Mesh& mesh,
                            const std::vector<PlyVertexProperty>& properties,
                            const PlyPropertiesOptions& options = {});

}  // namespace vdbscan
