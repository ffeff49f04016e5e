#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "geometry/mesh_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan {
namespace {

namespace fs = std::filesystem;

void writeBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good());
}

std::string readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The message of the InputError that reading `path` raises ("" and a failure if none).
std::string inputErrorOf(const std::string& path) {
  try {
    readMesh(path);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "reading " << path << " did not raise InputError";
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// An icosphere with normals, colours and labels, plus a cube of quads: every attribute and
/// both face kinds.
Mesh attributedMesh() {
  Mesh m = test::icosphere(1, 1.5, Eigen::Vector3d(0.1, -0.2, 0.3));
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    m.colors.push_back({static_cast<std::uint8_t>(i * 7), static_cast<std::uint8_t>(255 - i),
                        static_cast<std::uint8_t>(i * 13)});
  }
  for (std::size_t i = 0; i < m.triangles.size(); ++i)
    m.triangle_labels.push_back(static_cast<int>(i % 3) - 1);
  Mesh cube = test::cubeMesh(0.7);
  cube.transform(Eigen::Affine3d(Eigen::Translation3d(4, 0, 0)));
  cube.normals.assign(8, Eigen::Vector3f(0, 0, 1));
  cube.colors.assign(8, Color{1, 2, 3});
  cube.quad_labels = {10, 11, 12, 13, 14, 15};
  m.append(cube);
  return m;
}

void expectSameFaces(const Mesh& a, const Mesh& b) {
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.quads, b.quads);
}

void expectPositionsFloat(const Mesh& back, const Mesh& m) {
  ASSERT_EQ(back.vertices.size(), m.vertices.size());
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    // Float precision: the same float as the original's nearest float.
    EXPECT_EQ(back.vertices[i].cast<float>(), m.vertices[i].cast<float>()) << i;
  }
}

TEST(MeshIo, PlyBinaryRoundTripKeepsEverything) {
  const Mesh m = attributedMesh();
  const std::string dir = test::tempDir("meshio");
  writeMesh(dir + "/m.ply", m);
  const Mesh back = readMesh(dir + "/m.ply");
  expectPositionsFloat(back, m);
  expectSameFaces(back, m);
  EXPECT_EQ(back.normals, m.normals);
  EXPECT_EQ(back.colors, m.colors);
  EXPECT_EQ(back.triangle_labels, m.triangle_labels);
  EXPECT_EQ(back.quad_labels, m.quad_labels);
  EXPECT_TRUE(contains(readBytes(dir + "/m.ply"), "format binary_little_endian 1.0\n"));

  MeshWriteOptions exact;
  exact.double_precision = true;
  writeMesh(dir + "/d.PLY", m, exact);  // extension is case-insensitive
  const Mesh d = readMesh(dir + "/d.PLY");
  EXPECT_EQ(d.vertices, m.vertices);

  MeshWriteOptions bare;
  bare.normals = bare.colors = bare.labels = false;
  writeMesh(dir + "/bare.ply", m, bare);
  const Mesh b = readMesh(dir + "/bare.ply");
  EXPECT_FALSE(b.hasNormals() || b.hasColors() || b.hasLabels());
  expectSameFaces(b, m);
}

TEST(MeshIo, PlyAsciiWithSkippedElementsFansAndUnitColours) {
  const std::string dir = test::tempDir("meshio");
  writeBytes(dir + "/a.ply",
             "ply\r\n"
             "format ascii 1.0\r\n"
             "comment made by hand\r\n"
             "obj_info whatever\r\n"
             "element vertex 5\r\n"
             "property double x\r\nproperty double y\r\nproperty double z\r\n"
             "property float confidence\r\n"
             "property float red\r\nproperty float green\r\nproperty float blue\r\n"
             "property float nx\r\nproperty float ny\r\nproperty float nz\r\n"
             "element face 3\r\n"
             "property list uchar int vertex_index\r\n"
             "property int label\r\n"
             "property list uchar float texcoord\r\n"
             "element edge 1\r\n"
             "property int vertex1\r\nproperty int vertex2\r\n"
             "end_header\r\n"
             "0 0 0 0.5 1 0 0.5 0 0 1\r\n"
             "1 0 0 0.5 0 1 0 0 0 1\r\n"
             "1 1 0 0.5 0 0 1 0 0 1\r\n"
             "0 1 0 0.5 0.2 0.2 0.2 0 0 1\r\n"
             "0.5 1.5 -2.25e-1 0.5 +1 1 1 0 0 1\r\n"
             "3 0 1 2 7 0\r\n"
             "4 0 1 2 3 -8 2 0.5 0.5\r\n"
             "5 0 1 2 4 3 9 0\r\n"
             "0 1\r\n");
  const Mesh m = readMesh(dir + "/a.ply");
  ASSERT_EQ(m.vertices.size(), 5u);
  EXPECT_EQ(m.vertices[4], Eigen::Vector3d(0.5, 1.5, -0.225));
  EXPECT_EQ(m.colors[0], (Color{255, 0, 128}));
  EXPECT_EQ(m.colors[3], (Color{51, 51, 51}));
  EXPECT_EQ(m.normals[2], Eigen::Vector3f(0, 0, 1));
  // Triangle, quad, and a pentagon fanned into three triangles from its first corner.
  ASSERT_EQ(m.triangles.size(), 4u);
  ASSERT_EQ(m.quads.size(), 1u);
  EXPECT_EQ(m.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.triangles[1], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.triangles[2], Eigen::Vector3i(0, 2, 4));
  EXPECT_EQ(m.triangles[3], Eigen::Vector3i(0, 4, 3));
  EXPECT_EQ(m.quads[0], Eigen::Vector4i(0, 1, 2, 3));
  EXPECT_EQ(m.triangle_labels, (std::vector<std::int32_t>{7, 9, 9, 9}));
  EXPECT_EQ(m.quad_labels, std::vector<std::int32_t>{-8});
}

/// A binary big-endian PLY of one quad and one triangle with uchar colours, uint indices and
/// a short label, assembled byte by byte.
std::string bigEndianPly() {
  std::string s =
      "ply\nformat binary_big_endian 1.0\n"
      "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      "element face 2\nproperty list uchar uint vertex_indices\nproperty short label\n"
      "end_header\n";
  auto be = [&](const void* p, int n) {
    const char* c = static_cast<const char*>(p);
    for (int k = n - 1; k >= 0; --k) s.push_back(c[k]);  // the test machines are little-endian
  };
  const float xyz[4][3] = {{0, 0, 0}, {2, 0, 0}, {2, 3, 0}, {0, 3, 0.5f}};
  for (int i = 0; i < 4; ++i) {
    for (float f : xyz[i]) be(&f, 4);
    s.push_back(static_cast<char>(10 * i));
    s.push_back(static_cast<char>(200));
    s.push_back(static_cast<char>(255 - i));
  }
  s.push_back(4);
  for (std::uint32_t v : {0u, 1u, 2u, 3u}) be(&v, 4);
  std::int16_t label = -300;
  be(&label, 2);
  s.push_back(3);
  for (std::uint32_t v : {0u, 2u, 3u}) be(&v, 4);
  label = 5;
  be(&label, 2);
  return s;
}

TEST(MeshIo, PlyBinaryBigEndian) {
  const std::string dir = test::tempDir("meshio");
  writeBytes(dir + "/be.ply", bigEndianPly());
  const Mesh m = readMesh(dir + "/be.ply");
  ASSERT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.vertices[2], Eigen::Vector3d(2, 3, 0));
  EXPECT_EQ(m.vertices[3], Eigen::Vector3d(0, 3, 0.5));
  EXPECT_EQ(m.colors[3], (Color{30, 200, 252}));
  ASSERT_EQ(m.quads.size(), 1u);
  ASSERT_EQ(m.triangles.size(), 1u);
  EXPECT_EQ(m.quads[0], Eigen::Vector4i(0, 1, 2, 3));
  EXPECT_EQ(m.triangles[0], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(m.quad_labels, std::vector<std::int32_t>{-300});
  EXPECT_EQ(m.triangle_labels, std::vector<std::int32_t>{5});
}

TEST(MeshIo, ObjRoundTripKeepsNormalsAndColours) {
  const Mesh m = attributedMesh();
  const std::string dir = test::tempDir("meshio");
  writeMesh(dir + "/m.obj", m);
  const Mesh back = readMesh(dir + "/m.obj");
  expectPositionsFloat(back, m);
  expectSameFaces(back, m);
  EXPECT_EQ(back.normals, m.normals);
  EXPECT_EQ(back.colors, m.colors);
  EXPECT_FALSE(back.hasLabels());  // OBJ has no labels

  MeshWriteOptions exact;
  exact.double_precision = true;
  writeMesh(dir + "/d.obj", m, exact);
  EXPECT_EQ(readMesh(dir + "/d.obj").vertices, m.vertices);
}

TEST(MeshIo, ObjCornerFormsNegativeIndicesAndPolygons) {
  const std::string dir = test::tempDir("meshio");
  writeBytes(dir + "/a.obj",
             "# a comment\n"
             "mtllib x.mtl\n"
             "o thing\n"
             "v 0 0 0\nv 1 0 0\nv 1 1 0   # trailing comment\n"
             "v 0 1 0\nv 0.5 1.5 0\n"
             "vt 0 0\nvt 1 0\nvt 1 1\n"
             "vn 0 0 1\nvn 0 0 -1\n"
             "g group1\nusemtl red\ns off\n"
             "f 1/1/1 2/2/1 3/3/1\n"
             "f -5//1 -4//1 -3//1 -2//1\n"
             "f 1/1 2/2 3/3 5/1 4/2\n"
             "l 1 2\n");
  const Mesh m = readMesh(dir + "/a.obj");
  ASSERT_EQ(m.vertices.size(), 5u);
  EXPECT_EQ(m.vertices[4], Eigen::Vector3d(0.5, 1.5, 0));
  ASSERT_EQ(m.quads.size(), 1u);
  EXPECT_EQ(m.quads[0], Eigen::Vector4i(0, 1, 2, 3));
  ASSERT_EQ(m.triangles.size(), 4u);
  EXPECT_EQ(m.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.triangles[1], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.triangles[3], Eigen::Vector3i(0, 4, 3));
  // The last face's corners have no normals, so the file's normals cannot be per vertex.
  EXPECT_FALSE(m.hasNormals());
  EXPECT_FALSE(m.hasColors());

  // 0..255 colours (some writers) and 0..1 colours (the common convention).
  writeBytes(dir + "/c.obj", "v 0 0 0 255 0 128\nv 1 0 0 0 0 0\nv 0 1 0 10 20 30\nf 1 2 3\n");
  const Mesh c = readMesh(dir + "/c.obj");
  EXPECT_EQ(c.colors[0], (Color{255, 0, 128}));
  EXPECT_EQ(c.colors[2], (Color{10, 20, 30}));
  writeBytes(dir + "/u.obj", "v 0 0 0 1 0 0.5\nv 1 0 0\nv 0 1 0 0 0 0\nf 1 2 3\n");
  const Mesh u = readMesh(dir + "/u.obj");
  EXPECT_EQ(u.colors[0], (Color{255, 0, 128}));
  EXPECT_EQ(u.colors[1], (Color{128, 128, 128}));  // vertex without colour: grey
}

TEST(MeshIo, StlBinaryRoundTripWeldsAndTriangulates) {
  Mesh cube = test::cubeMesh(1.25);
  cube.transform(Eigen::Affine3d(Eigen::Translation3d(0.1, 0.2, 0.3)));
  cube.colors.assign(8, Color{9, 9, 9});
  const std::string dir = test::tempDir("meshio");
  writeMesh(dir + "/c.stl", cube);
  EXPECT_EQ(fs::file_size(dir + "/c.stl"), 84u + 50u * 12u);
  const Mesh back = readMesh(dir + "/c.stl");
  EXPECT_EQ(back.vertices.size(), 8u);
  EXPECT_EQ(back.triangles.size(), 12u);
  EXPECT_TRUE(back.quads.empty());
  EXPECT_FALSE(back.hasColors());  // STL has no colours
  const MeshTopology t = analyzeTopology(back);
  EXPECT_TRUE(t.closed && t.manifold && t.oriented);
  EXPECT_EQ(t.genus, 0);
  EXPECT_NEAR(enclosedVolume(back), 1.25 * 1.25 * 1.25, 1e-6);
  for (const auto& v : back.vertices) {
    bool found = false;
    for (const auto& w : cube.vertices) found = found || v == w.cast<float>().cast<double>();
    EXPECT_TRUE(found) << v.transpose();
  }
  // The stored facet normal is the outward unit normal.
  const std::string bytes = readBytes(dir + "/c.stl");
  float n[3];
  std::memcpy(n, bytes.data() + 84, 12);
  EXPECT_NEAR(Eigen::Vector3f(n[0], n[1], n[2]).norm(), 1.0f, 1e-6f);

  // A binary file whose header starts with "solid" is still binary (size formula decides).
  std::string solid = bytes;
  std::memcpy(&solid[0], "solid cube", 10);
  writeBytes(dir + "/s.stl", solid);
  EXPECT_EQ(readMesh(dir + "/s.stl").triangles.size(), 12u);
}

TEST(MeshIo, StlAsciiTetrahedron) {
  const std::string dir = test::tempDir("meshio");
  const char* facets[4][3] = {{"0 0 0", "0 1 0", "1 0 0"},
                              {"0 0 0", "1 0 0", "0 0 1"},
                              {"0 0 0", "0 0 1", "0 1 0"},
                              {"1 0 0", "0 1 0", "0 0 1"}};
  std::string s = "solid tet by hand\n";
  for (const auto& f : facets) {
    s += "  facet normal 0 0 0\n    outer loop\n";
    for (const char* v : f) s += std::string("      vertex ") + v + "\n";
    s += "    endloop\n  endfacet\n";
  }
  s += "endsolid tet\n";
  writeBytes(dir + "/t.STL", s);
  const Mesh m = readMesh(dir + "/t.STL");
  EXPECT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.triangles.size(), 4u);
  const MeshTopology t = analyzeTopology(m);
  EXPECT_TRUE(t.closed && t.manifold && t.oriented);
  EXPECT_NEAR(enclosedVolume(m), 1.0 / 6.0, 1e-12);
}

TEST(MeshIo, OffVariants) {
  const std::string dir = test::tempDir("meshio");
  writeBytes(dir + "/c.off",
             "OFF\n# a cube\n8 6 12\n"
             "0 0 0\n1 0 0\n0 1 0\n1 1 0\n0 0 1\n1 0 1\n0 1 1\n1 1 1\n"
             "4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n4 1 3 7 5 255 0 0\n");
  const Mesh c = readMesh(dir + "/c.off");
  EXPECT_EQ(c.vertices, test::cubeMesh().vertices);
  EXPECT_EQ(c.quads, test::cubeMesh().quads);
  EXPECT_NEAR(enclosedVolume(c), 1.0, 1e-12);

  writeBytes(dir + "/n.off",
             "CNOFF 3 1 0\n"
             "0 0 0 0 0 1 255 0 0 255\n"
             "1 0 0 0 0 1 0 1.0 0 1.0\n"
             "0 1 0 0 0 1 0 0 255\n"
             "3 0 1 2\n");
  const Mesh n = readMesh(dir + "/n.off");
  ASSERT_EQ(n.vertices.size(), 3u);
  EXPECT_EQ(n.normals[1], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(n.colors[0], (Color{255, 0, 0}));
  EXPECT_EQ(n.colors[1], (Color{0, 255, 0}));
  EXPECT_EQ(n.colors[2], (Color{0, 0, 255}));
  EXPECT_EQ(n.triangles.size(), 1u);
}

TEST(MeshIo, MissingUnknownAndFolderPaths) {
  const std::string dir = test::tempDir("meshio");
  EXPECT_THROW(readMesh(dir + "/nope.ply"), IoError);
  EXPECT_THROW(readMesh(dir + "/nope.obj"), IoError);
  fs::create_directories(dir + "/folder.ply");
  EXPECT_THROW(readMesh(dir + "/folder.ply"), IoError);
  writeBytes(dir + "/x.xyz", "1 2 3\n");
  EXPECT_THROW(readMesh(dir + "/x.xyz"), InputError);
  EXPECT_THROW(writeMesh(dir + "/x.off", test::cubeMesh()), InputError);
  EXPECT_THROW(writeMesh(dir + "/noext", test::cubeMesh()), InputError);
}

TEST(MeshIo, WritesAreAtomicAndValidated) {
  const std::string dir = test::tempDir("meshio");
  const std::string path = dir + "/sub/folder/m.ply";  // parents are created
  writeMesh(path, test::cubeMesh());
  const std::string before = readBytes(path);
  Mesh bad = test::cubeMesh();
  bad.quads[1][2] = 42;
  EXPECT_THROW(writeMesh(path, bad), InputError);
  EXPECT_EQ(readBytes(path), before);
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir + "/sub/folder")) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);  // no temporary left behind

  // A folder where the file should go cannot be replaced by it.
  fs::create_directories(dir + "/taken.obj/inside");
  EXPECT_THROW(writeMesh(dir + "/taken.obj", test::cubeMesh()), InputError);  // exit 2: a usage error
}

TEST(MeshIo, MalformedPlyNamesFileLineAndProblem) {
  const std::string dir = test::tempDir("meshio");
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  struct Case {
    std::string body;
    std::string want;
  };
  const Case cases[] = {
      {"0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", ":13: face 0: vertex index 3"},
      {"0 0 0\n1 0 0\n0 abc 0\n3 0 1 2\n", ":12: vertex 2: non-numeric token 'abc'"},
      {"0 0 0\n1 0 0\n", "unexpected end of file"},                     // a vertex and the face missing
      {"0 0 0\n1 0 0\n3 0 1 2\n", ":12: face 0: face has 2 vertices"},  // one vertex short
      {"0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n", "face 0"},              // one vertex too many
      {"0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "face has 2 vertices"},
      {"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n", "unexpected data after the last element"},
      {"0 0 0\n1 0 0\nnan 1 0\n3 0 1 2\n", "non-finite"},
      {"0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n", "out of range for uchar"},
  };
  int k = 0;
  for (const Case& c : cases) {
    const std::string path = dir + "/bad" + std::to_string(k++) + ".ply";
    writeBytes(path, head + c.body);
    const std::string msg = inputErrorOf(path);
    EXPECT_TRUE(contains(msg, path)) << msg;
    EXPECT_TRUE(contains(msg, c.want)) << "got: " << msg << "\nwant: " << c.want;
  }
  writeBytes(dir + "/fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n");
  EXPECT_TRUE(contains(inputErrorOf(dir + "/fmt.ply"), ":2: unknown PLY format 'binary_middle_endian'"));
  writeBytes(dir + "/magic.ply", "PLY?\n");
  EXPECT_TRUE(contains(inputErrorOf(dir + "/magic.ply"), ":1: not a PLY file"));
  writeBytes(dir + "/noend.ply", "ply\nformat ascii 1.0\nelement vertex 0\n");
  EXPECT_TRUE(contains(inputErrorOf(dir + "/noend.ply"), "no 'end_header'"));
  writeBytes(dir + "/type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n");
  EXPECT_TRUE(contains(inputErrorOf(dir + "/type.ply"), ":4: unknown PLY type 'quad'"));
  writeBytes(dir + "/noxyz.ply",
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n");
  EXPECT_TRUE(contains(inputErrorOf(dir + "/noxyz.ply"), "x, y and z"));
  writeBytes(dir + "/empty.ply", "");
  EXPECT_TRUE(contains(inputErrorOf(dir + "/empty.ply"), "not a PLY file"));
}

TEST(MeshIo, TruncatedBinaryPlyAlwaysFailsCleanly) {
  const std::string dir = test::tempDir("meshio");
  Mesh m = attributedMesh();
  writeMesh(dir + "/full.ply", m);
  const std::string full = readBytes(dir + "/full.ply");
  const std::size_t header = full.find("end_header\n") + 11;
  // Every cut inside the body must be reported as truncation with a byte offset.
  for (std::size_t cut = header; cut < full.size(); ++cut) {
    std::string msg;
    try {
      parseMesh(full.substr(0, cut), "cut.ply");
    } catch (const InputError& e) {
      msg = e.what();
    }
    ASSERT_TRUE(contains(msg, "truncated binary body")) << cut << ": " << msg;
    ASSERT_TRUE(contains(msg, "byte ")) << msg;
  }
  // A vertex count larger than the body holds is caught before reading anything.
  std::string more = full;
  const std::string decl = "element vertex " + std::to_string(m.vertices.size()) + "\n";
  more.replace(more.find(decl), decl.size(), "element vertex 99999999\n");
  writeBytes(dir + "/more.ply", more);
  EXPECT_TRUE(contains(inputErrorOf(dir + "/more.ply"), "declares 99999999 vertex elements"));
}

/// Flips random bytes of `good` many times: each result must read as a valid mesh or raise
/// InputError, never anything else (and never crash, which ASan/valgrind runs would show).
void fuzz(const std::string& dir, const std::string& name, const std::string& good, bool body_only) {
  std::mt19937 rng(12345);
  const std::size_t start = body_only ? good.find("end_header\n") + 11 : 0;
  int errors = 0;
  for (int iter = 0; iter < 2000; ++iter) {
    std::string bad = good;
    const int flips = 1 + iter % 4;
    for (int f = 0; f < flips; ++f) {
      std::uniform_int_distribution<std::size_t> at(start, bad.size() - 1);
      bad[at(rng)] = static_cast<char>(rng() & 0xff);
    }
    if (iter % 5 == 0) bad.resize(std::uniform_int_distribution<std::size_t>(0, bad.size())(rng));
    try {
      const Mesh m = parseMesh(bad, dir + "/" + name);
      m.validate();
    } catch (const InputError&) {
      ++errors;
    }
  }
  EXPECT_GT(errors, 0) << name;
}

TEST(MeshIo, CorruptedFilesFailCleanly) {
  const std::string dir = test::tempDir("meshio");
  const Mesh m = attributedMesh();
  writeMesh(dir + "/g.ply", m);
  writeMesh(dir + "/g.obj", m);
  writeMesh(dir + "/g.stl", m);
  fuzz(dir, "f.ply", readBytes(dir + "/g.ply"), true);
  fuzz(dir, "f.ply", readBytes(dir + "/g.ply"), false);
  fuzz(dir, "f.obj", readBytes(dir + "/g.obj"), false);
  fuzz(dir, "f.stl", readBytes(dir + "/g.stl"), false);
  writeBytes(dir + "/be.ply", bigEndianPly());
  fuzz(dir, "f.ply", bigEndianPly(), false);
}

TEST(MeshIo, MalformedObjStlOff) {
  const std::string dir = test::tempDir("meshio");
  struct Case {
    std::string name, content, want;
  };
  const Case cases[] = {
      {"a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", ":4: vertex index 4 out of range"},
      {"b.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", ":4: vertex index -4 out of range"},
      {"c.obj", "v 0 0 0\nv 1 x 0\n", ":2: non-numeric token 'x'"},
      {"d.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", ":3: face has 2 corners"},
      {"e.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 0 2\n", ":4: bad face corner '0'"},
      {"f.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//2\n", ":5: normal index 2 out of range"},
      // Indices past int32 (libFuzzer found the message's index + 1 overflowing an int).
      {"s.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1888888888888888888 2 3\n",
       ":4: vertex index 2147483648 out of range"},
      {"t.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//99999999999\n",
       ":5: normal index 2147483648 out of range"},
      {"g.obj", "v 0 0\n", ":1: 'v' needs"},
      {"h.stl", std::string(84, '\0') + std::string(10, 'x'), "byte 80: binary STL declares 0 triangles"},
      {"i.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n",
       ":6: facet has 2 vertices"},
      {"j.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n",
       "missing 'endsolid'"},
      {"k.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 zero\n", ":4: non-numeric token 'zero'"},
      {"l.stl", "hello", "not an STL file"},
      {"m.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", ":6: vertex 3 has 4 values, expected 3"},
      {"n.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", ":6: vertex index 3 out of range"},
      {"o.off", "OFF\n5 1 0\n0 0 0\n1 0 0\n", "file ends after 2 of 5 vertices"},
      {"p.off", "PLY\n", ":1: not an OFF file"},
      {"q.off", "STOFF\n", "unsupported OFF variant"},
      {"r.off", "OFF\n3 one 0\n", ":2: expected 'VERTICES FACES [EDGES]'"},
  };
  for (const Case& c : cases) {
    writeBytes(dir + "/" + c.name, c.content);
    const std::string msg = inputErrorOf(dir + "/" + c.name);
    EXPECT_TRUE(contains(msg, dir + "/" + c.name)) << msg;
    EXPECT_TRUE(contains(msg, c.want)) << "got: " << msg << "\nwant: " << c.want;
  }
  // A truncated binary STL (a whole number of facets short) is reported with sizes.
  writeMesh(dir + "/cube.stl", test::cubeMesh());
  const std::string stl = readBytes(dir + "/cube.stl");
  for (std::size_t cut = 0; cut < stl.size(); ++cut) {
    EXPECT_THROW(parseMesh(stl.substr(0, cut), "cut.stl"), InputError) << cut;
  }
  // Every prefix of a text file either reads (it ended at a line break) or fails cleanly.
  writeMesh(dir + "/cube.obj", test::cubeMesh());
  const std::string obj = readBytes(dir + "/cube.obj");
  for (std::size_t cut = 0; cut < obj.size(); ++cut) {
    try {
      parseMesh(obj.substr(0, cut), "cut.obj").validate();
    } catch (const InputError&) {
    }
  }
}

TEST(MeshIo, RealBunnyReadsAndRoundTrips) {
  VDBSCAN_REQUIRE_DATA(path, "meshes/bunny-lowres.obj");
  const Mesh bunny = readMesh(path);
  ASSERT_EQ(bunny.vertices.size(), 1839u);
  ASSERT_EQ(bunny.triangles.size(), 3674u);
  const double volume = enclosedVolume(bunny);
  EXPECT_GT(volume, 0);
  const std::string dir = test::tempDir("meshio");
  for (const char* ext : {".ply", ".obj", ".stl"}) {
    writeMesh(dir + "/bunny" + ext, bunny);
    const Mesh back = readMesh(dir + "/bunny" + ext);
    EXPECT_EQ(back.vertices.size(), 1839u) << ext;
    EXPECT_EQ(back.triangles.size(), 3674u) << ext;
    const MeshTopology t = analyzeTopology(back);
    EXPECT_TRUE(t.closed && t.manifold && t.oriented) << ext;
    EXPECT_EQ(t.genus, 0) << ext;
    EXPECT_NEAR(enclosedVolume(back), volume, 1e-5 * volume) << ext;
  }
}

}  // namespace
}  // namespace vdbscan
