#include <gtest/gtest.h>

#include <cmath>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/synth/scenes.h"

namespace vdbscan {
namespace {

// Every built-in scene is a closed, manifold, consistently outward-oriented surface with the
// genus and component count of its description, and encloses its analytic volume: exactly
// (1e-12 relative) for the polyhedral scenes, within 1 % (and from below: the facets are
// inscribed) for the curved ones at the default resolution.
TEST(Scenes, EveryBuiltInSceneIsClosedManifoldOrientedWithItsGenusAndVolume) {
  ASSERT_EQ(sceneNames().size(), 8u);
  for (const auto& name : sceneNames()) {
    SCOPED_TRACE(name);
    const Mesh mesh = makeScene(name);
    const SceneInfo info = sceneInfo(name);
    ASSERT_NO_THROW(mesh.validate(name));
    const MeshTopology topo = analyzeTopology(mesh);
    EXPECT_TRUE(topo.closed);
    EXPECT_TRUE(topo.manifold);
    EXPECT_TRUE(topo.oriented);
    EXPECT_EQ(topo.degenerate_faces, 0u);
    EXPECT_EQ(topo.genus, info.genus);
    EXPECT_EQ(static_cast<int>(topo.components), info.components);
    const double volume = enclosedVolume(mesh);
    const double area = surfaceArea(mesh);
    EXPECT_GT(volume, 0) << "faces must face outwards";
    if (info.exact) {
      EXPECT_NEAR(volume, info.volume, 1e-12 * info.volume);
      EXPECT_NEAR(area, info.area, 1e-12 * info.area);
    } else {
      EXPECT_LT(volume, info.volume);
      EXPECT_GT(volume, 0.99 * info.volume);
      EXPECT_LT(area, info.area);
      EXPECT_GT(area, 0.99 * info.area);
    }
  }
}

TEST(Scenes, CurvedScenesConvergeWithResolution) {
  for (const std::string name : {"sphere", "torus", "bowl"}) {
    SCOPED_TRACE(name);
    SceneOptions coarse, fine;
    coarse.resolution = 32;
    fine.resolution = 256;
    const double exact = sceneInfo(name).volume;
    const double err_coarse = exact - enclosedVolume(makeScene(name, coarse));
    const double err_fine = exact - enclosedVolume(makeScene(name, fine));
    EXPECT_GT(err_fine, 0);
    EXPECT_LT(err_fine, 2e-3 * exact);
    // Inscribed facets: the error falls as 1/resolution^2, so 8x finer is about 64x smaller.
    EXPECT_NEAR(err_coarse / err_fine, 64.0, 16.0);
  }
}

TEST(Scenes, BoxHolesGenusIsItsHoleCount) {
  for (int holes : {1, 2, 5, 8}) {
    SceneOptions o;
    o.holes = holes;
    const Mesh mesh = makeScene("box-holes", o);
    const MeshTopology topo = analyzeTopology(mesh);
    EXPECT_TRUE(topo.closed && topo.manifold && topo.oriented) << holes;
    EXPECT_EQ(topo.genus, holes);
    EXPECT_NEAR(enclosedVolume(mesh), sceneInfo("box-holes", o).volume, 1e-15);
  }
}

TEST(Scenes, SizesAndScale) {
  // The CT paper's block: 1 x 4 x 9 cm, in metres.
  const Eigen::AlignedBox3d part = makeScene("test-part").bounds();
  EXPECT_NEAR(part.sizes().x(), 0.01, 1e-15);
  EXPECT_NEAR(part.sizes().y(), 0.04, 1e-15);
  EXPECT_NEAR(part.sizes().z(), 0.09, 1e-15);
  EXPECT_NEAR(part.center().norm(), 0.0, 1e-15);

  SceneOptions mm;
  mm.scale = 1000;
  const Eigen::AlignedBox3d part_mm = makeScene("test-part", mm).bounds();
  EXPECT_NEAR(part_mm.sizes().z(), 90.0, 1e-12);
  const SceneInfo info = sceneInfo("test-part", mm);
  EXPECT_EQ(info.units, "mm");
  EXPECT_NEAR(info.volume, 10.0 * 40.0 * 90.0, 1e-9);

  // The bowl opens upwards with its rim on z = 0; the city stands on z = 0.
  const Eigen::AlignedBox3d bowl = makeScene("bowl").bounds();
  EXPECT_NEAR(bowl.max().z(), 0.0, 1e-15);
  EXPECT_NEAR(bowl.min().z(), -0.05, 1e-15);
  EXPECT_NEAR(makeScene("city").bounds().min().z(), 0.0, 1e-15);
}

TEST(Scenes, BoxDentPitIsInvisibleFromOutsideTheTopFace) {
  // The pit lowers part of the top face: the convex hull (what silhouettes can recover) is the
  // full block, whose volume exceeds the scene's by the pit's.
  const Mesh mesh = makeScene("box-dent");
  const Eigen::AlignedBox3d box = mesh.bounds();
  const double hull = box.sizes().prod();
  EXPECT_NEAR(hull - enclosedVolume(mesh), 0.04 * 0.04 * 0.025, 1e-15);
}

TEST(Scenes, BadNamesAndOptionsAreInputErrors) {
  try {
    makeScene("teapot");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("teapot"), std::string::npos);
    for (const auto& name : sceneNames()) EXPECT_NE(what.find(name), std::string::npos) << what;
  }
  EXPECT_THROW(sceneInfo("teapot"), InputError);
  EXPECT_TRUE(isSceneName("box-dent"));
  EXPECT_FALSE(isSceneName("Box"));
  SceneOptions o;
  o.resolution = 4;
  EXPECT_THROW(makeScene("sphere", o), InputError);
  o = {};
  o.scale = 0;
  EXPECT_THROW(makeScene("box", o), InputError);
  o = {};
  o.holes = 0;
  EXPECT_THROW(makeScene("box-holes", o), InputError);
}

TEST(Scenes, LoadSceneTakesANameOrAMeshFile) {
  SceneInfo info;
  const Mesh torus = loadScene("torus", {}, &info);
  EXPECT_EQ(info.genus, 1);
  EXPECT_EQ(torus.triangles.size(), makeScene("torus").triangles.size());

  const std::string path = test::tempDir("scenes") + "/dent.ply";
  writeMesh(path, makeScene("box-dent"));
  SceneOptions mm;
  mm.scale = 1000;
  const Mesh back = loadScene(path, mm, &info);
  EXPECT_EQ(info.name, path);
  EXPECT_EQ(info.genus, -1);
  // Default PLY vertices are float: 1e-7 relative.
  EXPECT_NEAR(enclosedVolume(back), sceneInfo("box-dent").volume * 1e9, 1e-6 * 280000);

  try {
    loadScene("/no/such/mesh.ply");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("box-holes"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vdbscan
