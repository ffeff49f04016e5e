// PLY with per-vertex scalar properties: the header names every property in order, each vertex
// record holds the geometry then the scalars at fixed offsets, readMesh reads the geometry
// back, and bad properties are refused with their name.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "geometry/mesh_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/ply_properties.h"

namespace vdbscan {
namespace {

template <typename T>
T at(const std::string& bytes, std::size_t offset) {
  T v;
  std::memcpy(&v, bytes.data() + offset, sizeof(T));
  return v;
}

TEST(PlyProperties, ScalarsFollowTheGeometryInEachVertexRecord) {
  Mesh m = test::cubeMesh(2.0);
  m.triangles = {{0, 1, 2}};
  m.colors.assign(m.vertices.size(), Color{10, 20, 30});
  m.normals.assign(m.vertices.size(), Eigen::Vector3f(0, 0, 1));
  PlyVertexProperty dev{"deviation", PlyScalarType::Float32, {}}, cls{"class", PlyScalarType::UInt8, {}};
  PlyVertexProperty id{"id", PlyScalarType::Int32, {}}, w{"weight", PlyScalarType::Float64, {}};
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    dev.values.push_back(i == 3 ? std::nan("") : 0.25 * i - 1);
    cls.values.push_back(static_cast<double>(i % 4));
    id.values.push_back(-1000.0 * i);
    w.values.push_back(1.0 / 3 + i);
  }
  PlyPropertiesOptions o;
  o.comments = {"first line", "second line"};
  const std::string path = test::tempDir("ply_props") + "/sub/m.ply";
  writePlyWithProperties(path, m, {dev, cls, id, w}, o);

  const std::string bytes = readTextFile(path);
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment first line\ncomment second line\nelement vertex 8\n"
      "property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty "
      "float nz\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float deviation\nproperty "
      "uchar class\n"
      "property int id\nproperty double weight\nelement face 7\nproperty list uchar int "
      "vertex_indices\nend_header\n";
  ASSERT_EQ(bytes.substr(0, header.size()), header);
  const std::size_t record = 12 + 12 + 3 + 4 + 1 + 4 + 8;
  ASSERT_EQ(bytes.size(), header.size() + 8 * record + 13 + 6 * 17);  // 1 triangle, 6 quads
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    const std::size_t r = header.size() + i * record;
    EXPECT_EQ(at<float>(bytes, r + 4), static_cast<float>(m.vertices[i].y()));
    EXPECT_EQ(at<float>(bytes, r + 20), 1.0f);                 // nz
    EXPECT_EQ(static_cast<unsigned char>(bytes[r + 26]), 30);  // blue
    const float d = at<float>(bytes, r + 27);
    if (i == 3) {
      EXPECT_TRUE(std::isnan(d));
    } else {
      EXPECT_EQ(d, static_cast<float>(dev.values[i]));
    }
    EXPECT_EQ(static_cast<unsigned char>(bytes[r + 31]), i % 4);
    EXPECT_EQ(at<std::int32_t>(bytes, r + 32), -1000 * static_cast<int>(i));
    EXPECT_EQ(at<double>(bytes, r + 36), w.values[i]);
  }
  const Mesh back = readMesh(path);
  EXPECT_EQ(back.vertices.size(), 8u);
  EXPECT_EQ(back.triangles.size(), 1u);
  EXPECT_EQ(back.quads.size(), 6u);
  EXPECT_EQ(back.colors, m.colors);
  EXPECT_EQ(back.quads, m.quads);
}

TEST(PlyProperties, BadPropertiesAreRefusedByName) {
  const Mesh m = test::cubeMesh();
  const std::string path = test::tempDir("ply_props_bad") + "/m.ply";
  auto err = [&](PlyVertexProperty p) {
    return test::inputErrorOf([&] { writePlyWithProperties(path, m, {p}); });
  };
  EXPECT_NE(err({"few", PlyScalarType::Float32, {1, 2}}).find("'few': 2 values for 8 vertices"),
            std::string::npos);
  EXPECT_NE(err({"x", PlyScalarType::Float32, std::vector<double>(8, 0.0)}).find("geometry"),
            std::string::npos);
  EXPECT_NE(err({"a b", PlyScalarType::Float32, std::vector<double>(8, 0.0)}).find("'a b'"),
            std::string::npos);
  EXPECT_NE(err({"c", PlyScalarType::UInt8, std::vector<double>(8, 256.0)}).find("does not fit a PLY uchar"),
            std::string::npos);
  EXPECT_NE(err({"c", PlyScalarType::Int32, std::vector<double>(8, 0.5)}).find("does not fit a PLY int"),
            std::string::npos);
  EXPECT_NE(err({"c", PlyScalarType::UInt8, std::vector<double>(8, std::nan(""))}).find("'c'"),
            std::string::npos);
  const PlyVertexProperty ok{"c", PlyScalarType::UInt8, std::vector<double>(8, 1.0)};
  EXPECT_NE(test::inputErrorOf([&] {
              writePlyWithProperties(path, m, {ok, ok});
            }).find("repeated"),
            std::string::npos);
  PlyPropertiesOptions o;
  o.comments = {"two\nlines"};
  test::inputErrorOf([&] { writePlyWithProperties(path, m, {ok}, o); });
  EXPECT_FALSE(std::filesystem::exists(path));  // nothing written on failure
}

}  // namespace
}  // namespace vdbscan
