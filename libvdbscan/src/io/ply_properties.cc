#include "vdbscan/io/ply_properties.h"

#include <cmath>
#include <limits>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {

using io_internal::appendLittleEndian;

bool validName(const std::string& name) {
  if (name.empty()) return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok) return false;
  }
  return true;
}

void checkProperty(const PlyVertexProperty& p, std::size_t vertices) {
  static const char* const kReserved[] = {"x", "y", "z", "nx", "ny", "nz", "red", "green", "blue"};
  for (const char* r : kReserved) {
    if (p.name == r) throw InputError("PLY property '" + p.name + "': the name of a geometry property");
  }
  if (!validName(p.name)) throw InputError("PLY property '" + p.name + "': use letters, digits and '_'");
  if (p.values.size() != vertices) {
    throw InputError("PLY property '" + p.name + "': " + std::to_string(p.values.size()) + " values for " +
                     std::to_string(vertices) + " vertices");
  }
  double lo = 0, hi = 0;
  if (p.type == PlyScalarType::UInt8) {
    hi = 255;
  } else if (p.type == PlyScalarType::Int32) {
    lo = std::numeric_limits<std::int32_t>::min();
    hi = std::numeric_limits<std::int32_t>::max();
  } else {
    return;
  }
  for (std::size_t i = 0; i < p.values.size(); ++i) {
    const double v = p.values[i];
    if (!(v >= lo && v <= hi) || v != std::floor(v)) {
      throw InputError("PLY property '" + p.name + "': value " + std::to_string(v) + " of vertex " +
                       std::to_string(i) + " does not fit a PLY " + toString(p.type));
    }
  }
}

void appendValue(std::string& out, PlyScalarType type, double v) {
  switch (type) {
    case PlyScalarType::UInt8:
      out.push_back(static_cast<char>(static_cast<std::uint8_t>(v)));
      break;
    case PlyScalarType::Int32:
      appendLittleEndian(out, static_cast<std::int32_t>(v));
      break;
    case PlyScalarType::Float32:
      appendLittleEndian(out, static_cast<float>(v));
      break;
    case PlyScalarType::Float64:
      appendLittleEndian(out, v);
      break;
  }
}

std::size_t valueSize(PlyScalarType type) {
  switch (type) {
    case PlyScalarType::UInt8:
      return 1;
    case PlyScalarType::Int32:
    case PlyScalarType::Float32:
      return 4;
    case PlyScalarType::Float64:
      return 8;
  }
  return 0;
}

}  // namespace

void PlyPropertiesOptions::validate() const {
  for (const auto& c : comments) {
    if (c.find_first_of("\r\n") != std::string::npos)
      throw InputError("PLY comment: no line breaks in a comment");
  }
}

void writePlyWithProperties(const std::string& path, const Mesh& mesh,
                            const std::vector<PlyVertexProperty>& properties,
                            const PlyPropertiesOptions& options) {
  options.validate();
  mesh.validate(path);
  for (std::size_t k = 0; k < properties.size(); ++k) {
    checkProperty(properties[k], mesh.vertices.size());
    for (std::size_t j = 0; j < k; ++j) {
      if (properties[j].name == properties[k].name) {
        throw InputError("PLY property '" + properties[k].name + "': repeated");
      }
    }
  }
  const bool normals = options.normals && mesh.hasNormals();
  const bool colors = options.colors && mesh.hasColors();
  const bool labels = options.labels && mesh.hasLabels();
  const char* real = options.double_precision ? "double" : "float";

  std::string h = "ply\nformat binary_little_endian 1.0\n";
  for (const auto& c : options.comments) h += "comment " + c + "\n";
  h += "element vertex " + std::to_string(mesh.vertices.size()) + "\n";
  for (const char* c : {"x", "y", "z"}) h += std::string("property ") + real + " " + c + "\n";
  if (normals) h += "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& p : properties) h += "property " + toString(p.type) + " " + p.name + "\n";
  h += "element face " + std::to_string(mesh.faceCount()) + "\n";
  h += "property list uchar int vertex_indices\n";
  if (labels) h += "property int label\n";
  h += "end_header\n";

  std::size_t vertex_bytes = 3 * (options.double_precision ? 8 : 4) + (normals ? 12 : 0) + (colors ? 3 : 0);
  for (const auto& p : properties) vertex_bytes += valueSize(p.type);
  std::string bytes = std::move(h);
  bytes.reserve(bytes.size() + mesh.vertices.size() * vertex_bytes +
                mesh.triangles.size() * (13 + 4 * labels) + mesh.quads.size() * (17 + 4 * labels));
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (options.double_precision) {
        appendLittleEndian(bytes, mesh.vertices[i][k]);
      } else {
        appendLittleEndian(bytes, static_cast<float>(mesh.vertices[i][k]));
      }
    }
    if (normals) {
      for (int k = 0; k < 3; ++k) appendLittleEndian(bytes, mesh.normals[i][k]);
    }
    if (colors) bytes.append(reinterpret_cast<const char*>(mesh.colors[i].data()), 3);
    for (const auto& p : properties) appendValue(bytes, p.type, p.values[i]);
  }
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    bytes.push_back(3);
    for (int k = 0; k < 3; ++k) appendLittleEndian(bytes, static_cast<std::int32_t>(mesh.triangles[i][k]));
    if (labels) appendLittleEndian(bytes, mesh.triangle_labels[i]);
  }
  for (std::size_t i = 0; i < mesh.quads.size(); ++i) {
    bytes.push_back(4);
    for (int k = 0; k < 4; ++k) appendLittleEndian(bytes, static_cast<std::int32_t>(mesh.quads[i][k]));
    if (labels) appendLittleEndian(bytes, mesh.quad_labels[i]);
  }
  writeTextAtomically(path, bytes);
}

}  // namespace vdbscan
