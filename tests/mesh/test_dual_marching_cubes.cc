#include <gtest/gtest.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <cmath>
#include <random>

#include "mesh/mesh_checks.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {
namespace {

using openvdb::Coord;

void expectManifold(const Mesh& m, const std::string& what) {
  const auto r = test::checkTopology(m);
  EXPECT_TRUE(r.ok()) << what << ": " << r.problem;
  // The geometry module's checker agrees.
  const MeshTopology t = analyzeTopology(m);
  EXPECT_TRUE(t.closed && t.manifold && t.oriented) << what;
  EXPECT_EQ(t.genus, r.genus) << what;
}

TEST(DualMarchingCubes, OpenVDBRegressionBoxGives216Quads) {
  openvdb::initialize();
  openvdb::FloatGrid grid(1.0f);
  grid.fill(openvdb::CoordBBox(Coord(1), Coord(6)), -1.0f, true);
  MesherSummary s;
  const Mesh m = meshGrid(grid, {}, &s);
  EXPECT_EQ(m.quads.size(), 216u);
  EXPECT_TRUE(m.triangles.empty());
  EXPECT_EQ(s.quads, 216u);
  expectManifold(m, "box");
  // Every crossing is half-way between -1 and 1: the cube [0.5, 6.5]^3 with its 12 edges and 8
  // corners cut by the centroid placement. Volume between the inner and the outer box.
  const double v = test::enclosedVolumeOf(m);
  EXPECT_GT(v, 5.0 * 5 * 5);
  EXPECT_LT(v, 6.0 * 6 * 6);
  EXPECT_EQ(test::checkTopology(m).genus, 0);
}

TEST(DualMarchingCubes, ActiveLevelOneTileGives384Quads) {
  openvdb::FloatGrid grid(1.0f);
  grid.tree().addTile(1, Coord(0), -1.0f, true);
  ASSERT_EQ(grid.tree().leafCount(), 0u);
  const Mesh m = meshGrid(grid);
  EXPECT_EQ(m.quads.size(), 384u);
  expectManifold(m, "tile");
  // An inactive inside tile is inside too (a level set's interior).
  openvdb::FloatGrid inactive(1.0f);
  inactive.tree().addTile(1, Coord(8), -1.0f, false);
  EXPECT_EQ(meshGrid(inactive).quads.size(), 384u);
  // A level-2 tile (128^3) next to a leaf of inside voxels: no holes where they meet.
  openvdb::FloatGrid big(1.0f);
  big.tree().addTile(2, Coord(0), -1.0f, true);
  big.fill(openvdb::CoordBBox(Coord(128, 0, 0), Coord(131, 3, 3)), -1.0f, true);
  const Mesh mb = meshGrid(big);
  expectManifold(mb, "level-2 tile plus leaf");
  EXPECT_EQ(mb.quads.size(), 6u * 128 * 128 + 4u * 4 * 4);
}

// A 2x2x2 block of samples with a given sign pattern in an outside background.
openvdb::FloatGrid::Ptr cubeConfiguration(int config, float in_value, float out_value) {
  auto grid = openvdb::FloatGrid::create(out_value);
  auto acc = grid->getAccessor();
  for (int c = 0; c < 8; ++c) {
    const Coord ijk(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    acc.setValue(ijk, (config >> c) & 1 ? in_value : out_value);
  }
  return grid;
}

TEST(DualMarchingCubes, All256ConfigurationsAreClosedManifolds) {
  // Three magnitude ratios: ties at the face saddle (joined), inside dominant (joined),
  // outside dominant (separated), for both inside conventions.
  const float ratios[3][2] = {{-1.0f, 1.0f}, {-3.0f, 1.0f}, {-1.0f, 3.0f}};
  int meshes = 0;
  for (int config = 1; config < 256; ++config) {
    for (const auto& rv : ratios) {
      for (bool above : {false, true}) {
        MesherOptions o;
        o.inside_above = above;
        const float in = above ? -rv[0] : rv[0], out = above ? -rv[1] : rv[1];
        const Mesh m = meshGrid(*cubeConfiguration(config, in, out), o);
        const auto r = test::checkTopology(m);
        ASSERT_TRUE(r.ok()) << "config " << config << " ratio " << rv[0] << "/" << rv[1] << ": " << r.problem;
        ASSERT_GT(test::enclosedVolumeOf(m), 0.0) << "config " << config << " inverted";
        ++meshes;
      }
    }
  }
  EXPECT_EQ(meshes, 255 * 6);
}

TEST(DualMarchingCubes, DoubledEdgeConfigurationGetsSplitVertex) {
  // Two inside samples on the diagonal of the face x = 1 shared by cells (0,1,1) and (1,1,1):
  // each cell has one patch holding both segments of that face; one vertex per patch alone
  // would put four quads on one edge.
  openvdb::FloatGrid grid(1.0f);
  grid.tree().setValue(Coord(1, 1, 1), -2.0f);
  grid.tree().setValue(Coord(1, 2, 2), -2.0f);
  MesherSummary s;
  const Mesh m = meshGrid(grid, {}, &s);
  EXPECT_GE(s.split_vertices, 1u);
  expectManifold(m, "doubled edge");
  MesherOptions tri;
  tri.triangles = true;
  const Mesh mt = meshGrid(grid, tri);
  EXPECT_TRUE(mt.quads.empty());
  expectManifold(mt, "doubled edge, triangles");
}

TEST(DualMarchingCubes, ThousandRandomGridsAreClosedManifolds) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> uni(-1.0f, 1.0f);
  std::uniform_int_distribution<int> ints(-2, 2);
  std::size_t splits = 0, ambiguous = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    openvdb::FloatGrid grid(1.0f);
    auto acc = grid.getAccessor();
    const int n = 3 + trial % 4;
    const bool integer = trial % 3 == 0;  // many samples exactly at the iso value
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          acc.setValue(Coord(x - 1, y + 6, z + 3), integer ? float(ints(rng)) : uni(rng));
        }
    MesherOptions o;
    o.triangles = trial % 2 == 1;
    o.sharp_features = trial % 5 == 0;
    MesherSummary s;
    const Mesh m = meshGrid(grid, o, &s);
    splits += s.split_vertices;
    ambiguous += s.ambiguous_faces;
    const auto r = test::checkTopology(m);
    ASSERT_TRUE(r.ok()) << "trial " << trial << ": " << r.problem;
    const MeshTopology t = analyzeTopology(m);
    ASSERT_TRUE(m.empty() || (t.closed && t.manifold && t.oriented)) << "trial " << trial;
    if (!m.empty()) {
      ASSERT_GT(test::enclosedVolumeOf(m), 0.0) << "trial " << trial;
    }
  }
  // The hard cases were exercised, not avoided.
  EXPECT_GT(splits, 50u);
  EXPECT_GT(ambiguous, 1000u);
}

TEST(DualMarchingCubes, SphereAreaAndVolumeWithinHalfPercent) {
  const double r = 50.0;
  auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
      float(r), openvdb::Vec3f(0.3f, -0.2f, 0.1f), 1.0f, 3.0f);
  const double area = 4 * M_PI * r * r, volume = 4.0 / 3.0 * M_PI * r * r * r;
  for (bool sharp : {false, true}) {
    MesherOptions o;
    o.sharp_features = sharp;
    MesherSummary s;
    const Mesh m = meshGrid(*sphere, o, &s);
    expectManifold(m, "sphere");
    const auto t = test::checkTopology(m);
    EXPECT_EQ(t.genus, 0);
    EXPECT_EQ(t.components, 1);
    const double a = test::surfaceAreaOf(m), v = test::enclosedVolumeOf(m);
    // Measured: area -0.025 % / volume -0.046 % plain, +0.097 % / +0.138 % sharp; bounded at
    // about twice that (0.5 % was 10-20x what the mesher does).
    const double tolerance = sharp ? 0.0025 : 0.001;
    EXPECT_NEAR(a / area, 1.0, tolerance) << "sharp " << sharp;
    EXPECT_NEAR(v / volume, 1.0, tolerance) << "sharp " << sharp;
    std::cout << "[ sphere r=50 ] sharp=" << sharp << " area error " << 100 * (a / area - 1)
              << " %, volume error " << 100 * (v / volume - 1) << " %, " << s.cells << " cells, " << s.quads
              << " quads\n";
    EXPECT_EQ(s.toJson()["cells"], s.cells);
    // Normals point outwards.
    ASSERT_EQ(m.normals.size(), m.vertices.size());
    double worst = 1;
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
      const Eigen::Vector3d radial = (m.vertices[i] - Eigen::Vector3d(0.3, -0.2, 0.1)).normalized();
      worst = std::min(worst, radial.dot(m.normals[i].cast<double>()));
    }
    EXPECT_GT(worst, 0.99);
  }
}

openvdb::FloatGrid::Ptr torusGrid(double R, double r, float band) {
  auto grid = openvdb::FloatGrid::create(band);
  auto acc = grid->getAccessor();
  const int ext = int(std::ceil(R + r + band + 1)), hz = int(std::ceil(r + band + 1));
  for (int z = -hz; z <= hz; ++z)
    for (int y = -ext; y <= ext; ++y)
      for (int x = -ext; x <= ext; ++x) {
        const double px = x + 0.25, py = y - 0.4, pz = z + 0.1;
        const double q = std::hypot(px, py) - R;
        const double d = std::hypot(q, pz) - r;
        if (d < band) acc.setValue(Coord(x, y, z), float(std::max(d, -double(band))));
      }
  return grid;
}

TEST(DualMarchingCubes, TorusHasGenusOne) {
  const Mesh m = meshGrid(*torusGrid(20, 6, 3));
  const auto t = test::checkTopology(m);
  ASSERT_TRUE(t.ok()) << t.problem;
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.genus, 1);
  // A 6-voxel tube: the discretisation error (about 1.2 / r^2 relative, as measured on the
  // sphere) is near 3 %; the bound is loose on purpose, the topology is the point here.
  const double volume = 2 * M_PI * M_PI * 20 * 6 * 6;
  EXPECT_NEAR(test::enclosedVolumeOf(m) / volume, 1.0, 0.03);
  // A thin torus (tube radius 1.2 voxels) stays one genus-1 surface.
  const auto thin = test::checkTopology(meshGrid(*torusGrid(10, 1.2, 3)));
  ASSERT_TRUE(thin.ok()) << thin.problem;
  EXPECT_EQ(thin.genus, 1);
}

TEST(DualMarchingCubes, OneAndTwoThreadsGiveIdenticalMeshes) {
  auto sphere =
      openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(30.0f, openvdb::Vec3f(0.5f), 1.0f, 3.0f);
  for (bool sharp : {false, true}) {
    MesherOptions o1, o2;
    o1.parallelism.threads = 1;
    o2.parallelism.threads = 2;
    o1.sharp_features = o2.sharp_features = sharp;
    o1.triangles = o2.triangles = sharp;
    const Mesh a = meshGrid(*sphere, o1), b = meshGrid(*sphere, o2);
    ASSERT_EQ(a.vertices.size(), b.vertices.size());
    EXPECT_TRUE(a.vertices == b.vertices);
    EXPECT_TRUE(a.normals == b.normals);
    EXPECT_TRUE(a.quads == b.quads);
    EXPECT_TRUE(a.triangles == b.triangles);
  }
}

TEST(DualMarchingCubes, IntegerDataWithIsoOnSampleValuesIsClosed) {
  // A CT-like integer phantom: a ball of density 1000 with a shell of 500 in air of 0, plus
  // integer noise; iso exactly 500 and exactly 1000 (values equal to the iso count as inside).
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> noise(-1, 1);
  auto grid = openvdb::FloatGrid::create(0.0f);
  auto acc = grid->getAccessor();
  for (int z = -14; z <= 14; ++z)
    for (int y = -14; y <= 14; ++y)
      for (int x = -14; x <= 14; ++x) {
        const double d = std::sqrt(double(x * x + y * y + z * z));
        const int v = d < 8 ? 1000 : d < 12 ? 500 : 0;
        acc.setValue(Coord(x, y, z), float(std::max(0, v + (v ? noise(rng) * (v / 2) : 0))));
      }
  for (double iso : {500.0, 1000.0, 1500.0}) {
    MesherOptions o;
    o.iso = iso;
    o.inside_above = true;
    const Mesh m = meshGrid(*grid, o);
    const auto t = test::checkTopology(m);
    EXPECT_TRUE(t.ok()) << "iso " << iso << ": " << t.problem;
    EXPECT_FALSE(m.empty());
  }
}

TEST(DualMarchingCubes, MaterialAtTheDataBorderIsClosed) {
  // A dense block whose every sample is inside: the surface closes against the background.
  const openvdb::Coord dims(10, 12, 9);
  std::vector<float> data(std::size_t(dims.x()) * dims.y() * dims.z(), 2000.0f);
  MesherOptions o;
  o.iso = 1590;
  o.inside_above = true;
  auto grid = denseToSparseForMeshing(data.data(), dims, 0.0f, o);
  const Mesh m = meshGrid(*grid, o);
  const auto t = test::checkTopology(m);
  EXPECT_TRUE(t.ok()) << t.problem;
  EXPECT_EQ(t.genus, 0);
}

TEST(DualMarchingCubes, DenseToSparseGivesTheSameMeshAsADenseCopy) {
  // Integer samples at an integer iso (samples equal to it are common), and the same field
  // scaled by 1/1000 at iso 0.3, which no float represents: the block scans compare in float
  // against the nearest float on the inside side, the cells in double, and both must agree.
  const openvdb::Coord dims(96, 81, 67);
  for (const auto& [scale, iso] : {std::pair{1.0f, 300.0}, std::pair{0.001f, 0.3}}) {
    for (const bool inside_above : {true, false}) {
      SCOPED_TRACE("iso " + std::to_string(iso) + (inside_above ? " above" : " below"));
      const float background = inside_above ? 0.0f : 1000.0f * scale;
      std::vector<float> data(std::size_t(dims.x()) * dims.y() * dims.z());
      auto dense = openvdb::FloatGrid::create(background);
      auto acc = dense->getAccessor();
      for (int z = 0; z < dims.z(); ++z)
        for (int y = 0; y < dims.y(); ++y)
          for (int x = 0; x < dims.x(); ++x) {
            const double d = std::hypot(x - 40.3, y - 35.1, (z - 33.2) * 1.5);
            float v = float(std::round(1000.0 * std::exp(-d * d / 150.0))) * scale;
            if (!inside_above) v = 1000.0f * scale - v;
            data[std::size_t(x) + dims.x() * (std::size_t(y) + std::size_t(dims.y()) * z)] = v;
            acc.setValue(Coord(x, y, z), v);
          }
      MesherOptions o;
      o.iso = inside_above ? iso : 1000.0 * double(scale) - iso;
      o.inside_above = inside_above;
      o.sharp_features = true;
      auto sparse = denseToSparseForMeshing(data.data(), dims, background, o);
      EXPECT_LT(sparse->tree().leafCount(), dense->tree().leafCount());
      const Mesh a = meshGrid(*dense, o), b = meshGrid(*sparse, o);
      ASSERT_FALSE(a.empty());
      EXPECT_TRUE(a.vertices == b.vertices);
      EXPECT_TRUE(a.normals == b.normals);
      EXPECT_TRUE(a.quads == b.quads);
      EXPECT_TRUE(a.triangles == b.triangles);
      const auto t = test::checkTopology(b);
      EXPECT_TRUE(t.ok()) << t.problem;
    }
  }
}

TEST(DualMarchingCubes, SamplesExactlyAtTheIsoValueAreInside) {
  // A 3^3 plateau of samples at the iso value itself (for iso 0.3, which no float represents:
  // the nearest float on the inside side), in air, once across a leaf boundary (7..9) and
  // once starting on a leaf's lower face (8..10, reached only by the cells of the block
  // below). Its surface is closed with one quad per sign-changing edge: 6 faces x 9.
  for (const double iso : {300.0, 0.3}) {
    for (const bool inside_above : {true, false}) {
      for (const int start : {7, 8}) {
        SCOPED_TRACE("iso " + std::to_string(iso) + (inside_above ? " above" : " below") + " start " +
                     std::to_string(start));
        float v = float(iso);
        if (inside_above && double(v) < iso) v = std::nextafter(v, 1e30f);
        if (!inside_above && double(v) > iso) v = std::nextafter(v, -1e30f);
        const float air = inside_above ? 0.0f : float(2.0 * iso);
        const openvdb::Coord dims(20, 20, 20);
        std::vector<float> data(std::size_t(dims.x()) * dims.y() * dims.z(), air);
        auto grid = openvdb::FloatGrid::create(air);
        for (int z = start; z < start + 3; ++z)
          for (int y = start; y < start + 3; ++y)
            for (int x = start; x < start + 3; ++x) {
              grid->tree().setValue(Coord(x, y, z), v);
              data[std::size_t(x) + dims.x() * (std::size_t(y) + std::size_t(dims.y()) * z)] = v;
            }
        MesherOptions o;
        o.iso = iso;
        o.inside_above = inside_above;
        auto sparse = denseToSparseForMeshing(data.data(), dims, air, o);
        for (const auto* g : {grid.get(), sparse.get()}) {
          const Mesh m = meshGrid(*g, o);
          EXPECT_EQ(m.quads.size(), 54u);
          const auto t = test::checkTopology(m);
          EXPECT_TRUE(t.ok()) << t.problem;
          EXPECT_EQ(t.genus, 0);
        }
      }
    }
  }
}

TEST(DualMarchingCubes, ColoursAndLabelsComeFromTheirGrids) {
  openvdb::FloatGrid grid(1.0f);
  grid.fill(openvdb::CoordBBox(Coord(0), Coord(9)), -1.0f, true);
  auto colors = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
  colors->fill(openvdb::CoordBBox(Coord(-5), Coord(15)), openvdb::Vec3s(0.5f, 0.25f, 1.0f), true);
  auto labels = openvdb::Int32Grid::create(0);
  labels->fill(openvdb::CoordBBox(Coord(0), Coord(4, 9, 9)), 3, true);
  labels->fill(openvdb::CoordBBox(Coord(5, 0, 0), Coord(9, 9, 9)), 7, true);
  DualMarchingCubes mesher;
  mesher.setColorGrid(colors);
  mesher.setLabelGrid(labels);
  const Mesh m = mesher.mesh(grid);
  ASSERT_EQ(m.colors.size(), m.vertices.size());
  for (const auto& c : m.colors) EXPECT_EQ(c, (Color{128, 64, 255}));
  ASSERT_EQ(m.quad_labels.size(), m.quads.size());
  for (std::size_t i = 0; i < m.quads.size(); ++i) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) c += m.vertices[std::size_t(m.quads[i][k])] / 4;
    // Faces on the x = -0.5 side and the half x < 4.5 carry label 3, the others 7.
    EXPECT_EQ(m.quad_labels[i], c.x() < 4.5 ? 3 : 7) << "face at " << c.transpose();
  }
  // 0..255 colours.
  auto bytes = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
  bytes->fill(openvdb::CoordBBox(Coord(-5), Coord(15)), openvdb::Vec3s(10.0f, 200.0f, 255.0f), true);
  mesher.setColorGrid(bytes);
  for (const auto& c : mesher.mesh(grid).colors) EXPECT_EQ(c, (Color{10, 200, 255}));
}

TEST(DualMarchingCubes, WorldTransformAndAnisotropicSpacing) {
  openvdb::FloatGrid grid(1.0f);
  grid.fill(openvdb::CoordBBox(Coord(1), Coord(6)), -1.0f, true);
  openvdb::math::Mat4d mat = openvdb::math::Mat4d::identity();
  mat.setToScale(openvdb::Vec3d(0.5, 0.5, 1.0));
  mat.setTranslation(openvdb::Vec3d(10, 0, 0));
  grid.setTransform(openvdb::math::Transform::createLinearTransform(mat));
  const Mesh m = meshGrid(grid);
  const auto b = m.bounds();
  // Crossings at index 0.5 and 6.5 on every axis.
  EXPECT_NEAR(b.min().x(), 10.25, 1e-9);
  EXPECT_NEAR(b.max().x(), 13.25, 1e-9);
  EXPECT_NEAR(b.max().z(), 6.5, 1e-9);
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    EXPECT_NEAR(m.normals[i].norm(), 1.0, 1e-5);
  }
}

TEST(DualMarchingCubes, MasksAreMeshedAsZeroOneFields) {
  openvdb::BoolGrid mask(false);
  mask.fill(openvdb::CoordBBox(Coord(0), Coord(3)), true, true);
  const Mesh m = meshMask(mask);
  EXPECT_TRUE(test::checkTopology(m).ok());
  EXPECT_EQ(m.quads.size(), 6u * 16);
  // Crossings half-way between active and inactive samples: faces at -0.5 and 3.5.
  EXPECT_NEAR(m.bounds().min().x(), -0.5, 1e-9);
  EXPECT_NEAR(m.bounds().max().x(), 3.5, 1e-9);
  openvdb::MaskGrid mg;
  mg.tree().addTile(1, Coord(0), true, true);
  EXPECT_EQ(meshMask(mg).quads.size(), 384u);
}

TEST(DualMarchingCubes, BadInputsThrowTheDocumentedErrors) {
  openvdb::FloatGrid inside_bg(-1.0f);
  EXPECT_THROW(meshGrid(inside_bg), InputError);
  MesherOptions o;
  o.iso = std::nan("");
  EXPECT_THROW(o.validate(), InputError);
  EXPECT_THROW(DualMarchingCubes{o}, InputError);
  o = MesherOptions{};
  o.qef_singular_cutoff = 0;
  EXPECT_THROW(meshGrid(openvdb::FloatGrid(1.0f), o), InputError);
  EXPECT_NO_THROW(MesherOptions{}.validate());
  EXPECT_TRUE(meshGrid(openvdb::FloatGrid(1.0f)).empty());
  EXPECT_THROW(denseToSparseForMeshing(nullptr, Coord(1), 1.0f), InputError);
}

TEST(DualMarchingCubes, ProgressCancels) {
  struct Stop : Progress {
    bool update(double) override { return false; }
  } stop;
  auto sphere =
      openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(20.0f, openvdb::Vec3f(0.0f), 1.0f, 3.0f);
  EXPECT_THROW(meshGrid(*sphere, {}, nullptr, &stop), Cancelled);
}

}  // namespace
}  // namespace vdbscan
