#include "vdbscan/geometry/mesh.h"

#include <Eigen/LU>
#include <string>

#include "vdbscan/core/error.h"

namespace vdbscan {

std::array<Eigen::Vector3i, 2> splitQuad(const std::vector<Eigen::Vector3d>& vertices,
                                         const Eigen::Vector4i& q) {
  const double d02 = (vertices[q[0]] - vertices[q[2]]).squaredNorm();
  const double d13 = (vertices[q[1]] - vertices[q[3]]).squaredNorm();
  // The shorter diagonal gives the better-shaped pair of triangles and, on a folded quad, the
  // fold that stays closer to the quad's own surface.
  if (d13 < d02) {
    return {Eigen::Vector3i(q[0], q[1], q[3]), Eigen::Vector3i(q[1], q[2], q[3])};
  }
  return {Eigen::Vector3i(q[0], q[1], q[2]), Eigen::Vector3i(q[0], q[2], q[3])};
}

void Mesh::triangulate() {
  if (quads.empty()) return;
  const bool labelled = hasLabels();
  triangles.reserve(triangles.size() + 2 * quads.size());
  if (labelled) {
    triangle_labels.resize(triangles.size(), 0);
    triangle_labels.reserve(triangles.size() + 2 * quads.size());
  }
  for (std::size_t i = 0; i < quads.size(); ++i) {
    const auto pair = splitQuad(vertices, quads[i]);
    triangles.push_back(pair[0]);
    triangles.push_back(pair[1]);
    if (labelled) {
      const std::int32_t label = i < quad_labels.size() ? quad_labels[i] : 0;
      triangle_labels.push_back(label);
      triangle_labels.push_back(label);
    }
  }
  quads.clear();
  quad_labels.clear();
}

void Mesh::append(const Mesh& other) {
  const std::size_t n_here = vertices.size();
  const std::size_t n_there = other.vertices.size();
  // An attribute is kept when a side that contributes vertices (or faces, for labels) has it;
  // an empty side never forces defaults onto the other.
  const bool want_normals = (n_here && hasNormals()) || (n_there && other.hasNormals());
  const bool want_colors = (n_here && hasColors()) || (n_there && other.hasColors());
  const bool want_labels = (faceCount() && hasLabels()) || (other.faceCount() && other.hasLabels());

  if (want_normals) {
    normals.resize(n_here, Eigen::Vector3f::Zero());
    if (other.hasNormals()) {
      normals.insert(normals.end(), other.normals.begin(), other.normals.end());
    } else {
      normals.resize(n_here + n_there, Eigen::Vector3f::Zero());
    }
  } else {
    normals.clear();
  }
  if (want_colors) {
    const Color grey{128, 128, 128};
    colors.resize(n_here, grey);
    if (other.hasColors()) {
      colors.insert(colors.end(), other.colors.begin(), other.colors.end());
    } else {
      colors.resize(n_here + n_there, grey);
    }
  } else {
    colors.clear();
  }
  if (want_labels) {
    triangle_labels.resize(triangles.size(), 0);
    quad_labels.resize(quads.size(), 0);
    if (other.hasLabels()) {
      triangle_labels.insert(triangle_labels.end(), other.triangle_labels.begin(),
                             other.triangle_labels.end());
      quad_labels.insert(quad_labels.end(), other.quad_labels.begin(), other.quad_labels.end());
    }
    triangle_labels.resize(triangles.size() + other.triangles.size(), 0);
    quad_labels.resize(quads.size() + other.quads.size(), 0);
  } else {
    triangle_labels.clear();
    quad_labels.clear();
  }

  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  const int offset = static_cast<int>(n_here);
  triangles.reserve(triangles.size() + other.triangles.size());
  for (const auto& t : other.triangles) triangles.push_back(t.array() + offset);
  quads.reserve(quads.size() + other.quads.size());
  for (const auto& q : other.quads) quads.push_back(q.array() + offset);
}

void Mesh::transform(const Eigen::Affine3d& world_from_mesh) {
  for (auto& v : vertices) v = world_from_mesh * v;
  const Eigen::Matrix3d linear = world_from_mesh.linear();
  if (!normals.empty()) {
    const Eigen::Matrix3f normal_from = linear.inverse().transpose().cast<float>();
    for (auto& n : normals) {
      const Eigen::Vector3f m = normal_from * n;
      const float len = m.norm();
      n = len > 0 ? Eigen::Vector3f(m / len) : Eigen::Vector3f::Zero();
    }
  }
  if (linear.determinant() < 0) {
    for (auto& t : triangles) std::swap(t[1], t[2]);
    for (auto& q : quads) std::swap(q[1], q[3]);
  }
}

Eigen::AlignedBox3d Mesh::bounds() const {
  Eigen::AlignedBox3d box;  // default-constructed is empty
  for (const auto& v : vertices) box.extend(v);
  return box;
}

void Mesh::validate(const std::string& what) const {
  const auto n = static_cast<long long>(vertices.size());
  auto size_error = [&](const char* name, std::size_t got, std::size_t want) {
    throw InputError(what + ": " + name + " has " + std::to_string(got) + " entries, expected " +
                     std::to_string(want));
  };
  if (!normals.empty() && normals.size() != vertices.size()) {
    size_error("normals", normals.size(), vertices.size());
  }
  if (!colors.empty() && colors.size() != vertices.size()) {
    size_error("colors", colors.size(), vertices.size());
  }
  if (hasLabels()) {
    if (triangle_labels.size() != triangles.size()) {
      size_error("triangle_labels", triangle_labels.size(), triangles.size());
    }
    if (quad_labels.size() != quads.size()) {
      size_error("quad_labels", quad_labels.size(), quads.size());
    }
  }
  auto check = [&](const char* kind, std::size_t face, const int* idx, int count) {
    for (int k = 0; k < count; ++k) {
      if (idx[k] < 0 || idx[k] >= n) {
        throw InputError(what + ": " + kind + " " + std::to_string(face) + " has vertex index " +
                         std::to_string(idx[k]) + " out of range [0, " + std::to_string(n) + ")");
      }
    }
  };
  for (std::size_t i = 0; i < triangles.size(); ++i) check("triangle", i, triangles[i].data(), 3);
  for (std::size_t i = 0; i < quads.size(); ++i) check("quad", i, quads[i].data(), 4);
}

}  // namespace vdbscan
