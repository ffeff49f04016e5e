#include <gtest/gtest.h>

#include <cmath>

#include "geometry/mesh_fixtures.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_topology.h"

namespace vdbscan {
namespace {

TEST(Mesh, TriangulateSplitsAlongShorterDiagonalAndKeepsLabels) {
  Mesh m;
  // A rhombus whose 1-3 diagonal (length 1) is shorter than its 0-2 diagonal (length 4).
  m.vertices = {{-2, 0, 0}, {0, -0.5, 0}, {2, 0, 0}, {0, 0.5, 0}};
  m.quads = {{0, 1, 2, 3}};
  m.triangles = {};
  m.quad_labels = {7};
  m.triangulate();
  ASSERT_EQ(m.triangles.size(), 2u);
  EXPECT_TRUE(m.quads.empty());
  EXPECT_TRUE(m.quad_labels.empty());
  EXPECT_EQ(m.triangles[0], Eigen::Vector3i(0, 1, 3));
  EXPECT_EQ(m.triangles[1], Eigen::Vector3i(1, 2, 3));
  EXPECT_EQ(m.triangle_labels, (std::vector<std::int32_t>{7, 7}));
  // Both triangles keep the quad's counter-clockwise (+z) orientation.
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d n =
        (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    EXPECT_GT(n.z(), 0);
  }

  Mesh cube = test::cubeMesh(2.0);
  cube.triangulate();
  EXPECT_EQ(cube.triangles.size(), 12u);
  EXPECT_FALSE(cube.hasLabels());
  EXPECT_NEAR(surfaceArea(cube), 24.0, 1e-12);
  EXPECT_NEAR(enclosedVolume(cube), 8.0, 1e-12);
  const MeshTopology topo = analyzeTopology(cube);
  EXPECT_TRUE(topo.closed && topo.manifold && topo.oriented);
  EXPECT_EQ(topo.edge_count, 18u);
}

TEST(Mesh, AppendReindexesAndFillsMissingAttributes) {
  Mesh a = test::cubeMesh(1.0);
  a.colors.assign(8, Color{10, 20, 30});
  a.quad_labels.assign(6, 3);
  Mesh b = test::icosphere(0, 1.0, Eigen::Vector3d(5, 0, 0));  // has normals, no colours
  a.append(b);
  ASSERT_NO_THROW(a.validate());
  EXPECT_EQ(a.vertices.size(), 20u);
  EXPECT_EQ(a.triangles.size(), 20u);
  EXPECT_EQ(a.quads.size(), 6u);
  EXPECT_EQ(a.triangles[0], Eigen::Vector3i(b.triangles[0].array() + 8));
  ASSERT_EQ(a.normals.size(), 20u);
  EXPECT_EQ(a.normals[0], Eigen::Vector3f::Zero());
  EXPECT_EQ(a.normals[8], b.normals[0]);
  ASSERT_EQ(a.colors.size(), 20u);
  EXPECT_EQ(a.colors[0], (Color{10, 20, 30}));
  EXPECT_EQ(a.colors[19], (Color{128, 128, 128}));
  EXPECT_EQ(a.quad_labels, std::vector<std::int32_t>(6, 3));
  EXPECT_EQ(a.triangle_labels, std::vector<std::int32_t>(20, 0));
  const MeshTopology topo = analyzeTopology(a);
  EXPECT_EQ(topo.components, 2u);
  EXPECT_EQ(topo.genus, 0);

  // Appending to an empty mesh copies the other side's attributes without defaults.
  Mesh empty;
  empty.append(b);
  EXPECT_EQ(empty.normals, b.normals);
  EXPECT_FALSE(empty.hasColors());
  EXPECT_FALSE(empty.hasLabels());
}

TEST(Mesh, TransformMovesVerticesAndKeepsNormalsPerpendicular) {
  Mesh s = test::icosphere(2, 1.0);
  const double volume = enclosedVolume(s);

  const Eigen::Affine3d rigid =
      Eigen::Translation3d(1, 2, 3) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 1, 0).normalized());
  Mesh r = s;
  r.transform(rigid);
  for (std::size_t i = 0; i < s.vertices.size(); ++i) {
    EXPECT_LT((r.vertices[i] - rigid * s.vertices[i]).norm(), 1e-12);
    EXPECT_LT((r.normals[i] - (rigid.linear() * s.normals[i].cast<double>()).cast<float>()).norm(), 1e-6);
  }
  EXPECT_NEAR(enclosedVolume(r), volume, 1e-12);

  // Non-uniform scaling: the sphere becomes an ellipsoid x^2/4 + y^2 + z^2/9 = 1, whose normal
  // is proportional to (x/4, y, z/9); the vertex normals must follow it, not the scaled vector.
  Mesh e = s;
  e.transform(Eigen::Affine3d(Eigen::Scaling(2.0, 1.0, 3.0)));
  for (std::size_t i = 0; i < e.vertices.size(); ++i) {
    const Eigen::Vector3d& p = e.vertices[i];
    const Eigen::Vector3d want = Eigen::Vector3d(p.x() / 4, p.y(), p.z() / 9).normalized();
    EXPECT_LT((e.normals[i].cast<double>() - want).norm(), 1e-6);
  }
  EXPECT_NEAR(enclosedVolume(e), 6.0 * volume, 1e-9);

  // A mirror keeps the faces counter-clockwise from outside: volume stays positive, normals out.
  Mesh m = s;
  m.transform(Eigen::Affine3d(Eigen::Scaling(-1.0, 1.0, 1.0)));
  EXPECT_NEAR(enclosedVolume(m), volume, 1e-12);
  EXPECT_TRUE(analyzeTopology(m).oriented);
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    EXPECT_GT(m.normals[i].cast<double>().dot(m.vertices[i]), 0.99);
  }
}

TEST(Mesh, BoundsOfCubeAndOfEmptyMesh) {
  Mesh c = test::cubeMesh(2.0);
  c.transform(Eigen::Affine3d(Eigen::Translation3d(-1, 0, 5)));
  const Eigen::AlignedBox3d box = c.bounds();
  EXPECT_EQ(box.min(), Eigen::Vector3d(-1, 0, 5));
  EXPECT_EQ(box.max(), Eigen::Vector3d(1, 2, 7));
  EXPECT_TRUE(Mesh().bounds().isEmpty());
}

TEST(Mesh, ValidateRejectsBadIndicesAndAttributeSizes) {
  EXPECT_NO_THROW(test::cubeMesh().validate());
  Mesh m = test::cubeMesh();
  m.quads[2][1] = 8;
  try {
    m.validate("cube.ply");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cube.ply"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("quad 2"), std::string::npos) << e.what();
  }
  m = test::cubeMesh();
  m.triangles.emplace_back(0, -1, 2);
  EXPECT_THROW(m.validate(), InputError);
  m = test::cubeMesh();
  m.normals.resize(7);
  EXPECT_THROW(m.validate(), InputError);
  m = test::cubeMesh();
  m.colors.resize(9);
  EXPECT_THROW(m.validate(), InputError);
  m = test::cubeMesh();
  m.quad_labels.resize(5);
  EXPECT_THROW(m.validate(), InputError);
  m = test::cubeMesh();
  m.triangles.emplace_back(0, 1, 2);
  m.quad_labels.resize(6);  // labelled quads but an unlabelled triangle
  EXPECT_THROW(m.validate(), InputError);
}

}  // namespace
}  // namespace vdbscan
