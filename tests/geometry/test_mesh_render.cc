// The preview renderer against a brute-force ray caster written here from its definition (per
// pixel, the nearest triangle the pixel's ray meets, its interpolated colour shaded by the
// headlight), on spheres, overlapping squares, a distorted lens and a camera inside a box;
// pixels whose ray passes within 1e-9 of a triangle's edge, or meets two triangles at the same
// depth, are left out (either answer is right there).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "geometry/mesh_fixtures.h"
#include "support/test_support.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/mesh_render.h"

namespace vdbscan {
namespace {

Camera camera(const Eigen::Vector3d& center, const Eigen::Vector3d& target, int w, int h, double f,
              const Distortion& d = {}) {
  Eigen::Matrix3d K;
  K << f, 0, (w - 1) / 2.0, 0, f, (h - 1) / 2.0, 0, 0, 1;
  return Camera::lookAt(center, target, Eigen::Vector3d::UnitZ(), K, w, h, d);
}

struct Expected {
  bool ambiguous = false;
  bool hit = false;
  Color color{};
};

// The definition, by brute force over every triangle (Möller-Trumbore in double).
Expected reference(const Mesh& mesh, const Camera& cam, int x, int y) {
  const auto tris = triangleList(mesh);
  const Ray ray = cam.ray(Eigen::Vector2d(x, y));
  double best = std::numeric_limits<double>::infinity(), second = best;
  Expected e;
  for (const auto& t : tris) {
    const Eigen::Vector3d &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    const Eigen::Vector3d e1 = b - a, e2 = c - a, p = ray.direction.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-300) continue;
    const Eigen::Vector3d s = ray.origin - a, q = s.cross(e1);
    const double u = s.dot(p) / det, v = ray.direction.dot(q) / det, depth = e2.dot(q) / det;
    const double margin = std::min({u, v, 1 - u - v});
    if (margin < -1e-9 || depth <= 0) continue;
    if (margin < 1e-9) {
      e.ambiguous = true;  // through an edge or a corner
      continue;
    }
    if (depth < best) {
      second = best;
      best = depth;
      Eigen::Vector3d rgb(170, 170, 170);
      if (mesh.hasColors()) {
        auto col = [&](int i) {
          return Eigen::Vector3d(mesh.colors[i][0], mesh.colors[i][1], mesh.colors[i][2]);
        };
        rgb = (1 - u - v) * col(t[0]) + u * col(t[1]) + v * col(t[2]);
      }
      const double shade = 0.35 + 0.65 * std::abs(e1.cross(e2).normalized().dot(ray.direction));
      rgb *= mesh.hasColors() ? std::min(1.0, 0.6 + 0.4 * shade) : shade;
      for (int k = 0; k < 3; ++k)
        e.color[k] = static_cast<std::uint8_t>(std::lrint(std::clamp(rgb[k], 0.0, 255.0)));
      e.hit = true;
    } else {
      second = std::min(second, depth);
    }
  }
  if (e.hit && second - best < 1e-9 * best) e.ambiguous = true;
  return e;
}

// Compares every unambiguous pixel with the definition; returns how many were compared.
int expectMatchesDefinition(const Mesh& mesh, const Camera& cam, const Color& background = {255, 255, 255}) {
  MeshPreviewOptions o;
  o.background = background;
  o.parallelism.threads = 1;
  const RgbImage img = renderMeshPreview(mesh, cam, o);
  EXPECT_EQ(img.width, cam.width());
  EXPECT_EQ(img.height, cam.height());
  o.parallelism.threads = 2;
  EXPECT_EQ(renderMeshPreview(mesh, cam, o).pixels, img.pixels) << "threads change the image";
  int compared = 0, bad = 0;
  for (int y = 0; y < cam.height(); ++y) {
    for (int x = 0; x < cam.width(); ++x) {
      const Expected e = reference(mesh, cam, x, y);
      if (e.ambiguous) continue;
      ++compared;
      const Color want = e.hit ? e.color : background;
      const Color got = img.at(x, y);
      int diff = 0;
      for (int k = 0; k < 3; ++k) diff = std::max(diff, std::abs(int(want[k]) - int(got[k])));
      if (diff > 1 && ++bad <= 10)
        ADD_FAILURE() << "pixel (" << x << ", " << y << "): hit " << e.hit << ", want " << int(want[0]) << " "
                      << int(want[1]) << " " << int(want[2]) << ", got " << int(got[0]) << " " << int(got[1])
                      << " " << int(got[2]);
    }
  }
  EXPECT_EQ(bad, 0);
  return compared;
}

Mesh colouredSphere(int levels) {
  Mesh m = test::icosphere(levels, 1.0);
  m.normals.clear();
  for (const auto& v : m.vertices) {
    auto byte = [](double c) { return static_cast<std::uint8_t>(127.5 + 127.5 * c); };
    m.colors.push_back({byte(v.x()), byte(v.y()), byte(v.z())});
  }
  return m;
}

TEST(MeshPreview, SphereAsTheDefinitionSeesIt) {
  const Mesh sphere = colouredSphere(3);
  const Camera cam = camera({3, -2, 1.5}, {0, 0, 0}, 80, 60, 70);
  EXPECT_GT(expectMatchesDefinition(sphere, cam), 4000);
  Mesh grey = sphere;
  grey.colors.clear();
  expectMatchesDefinition(grey, cam, {10, 20, 30});
}

TEST(MeshPreview, NoPinholesBetweenTrianglesSharingAnEdge) {
  // Every ray that meets the sphere inscribed in the facets meets a triangle: the image has no
  // background pixel inside that disc, whatever the rounding at the shared edges.
  const Mesh sphere = colouredSphere(4);
  const Camera cam = camera({0, -4, 0}, {0, 0, 0}, 160, 160, 200);
  const RgbImage img = renderMeshPreview(sphere, cam);
  const double inscribed = 0.995;  // level-4 facets lie within 0.3 % of the unit sphere
  int inside = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const Ray r = cam.ray(Eigen::Vector2d(x, y));
      const double b = r.origin.dot(r.direction), c = r.origin.squaredNorm() - inscribed * inscribed;
      if (b * b - c <= 0) continue;
      ++inside;
      EXPECT_NE(img.at(x, y), (Color{255, 255, 255})) << x << ", " << y;
    }
  }
  EXPECT_GT(inside, 5000);
}

TEST(MeshPreview, TheNearerSquareHidesTheFartherInAnyFaceOrder) {
  Mesh m;
  auto square = [&](double half, double y, const Color& c) {
    const int base = static_cast<int>(m.vertices.size());
    for (const auto& xz : {Eigen::Vector2d(-half, -half), Eigen::Vector2d(half, -half),
                           Eigen::Vector2d(half, half), Eigen::Vector2d(-half, half)}) {
      m.vertices.emplace_back(xz.x(), y, xz.y());
      m.colors.push_back(c);
    }
    m.quads.emplace_back(base, base + 1, base + 2, base + 3);
  };
  square(1.0, 0.0, {200, 0, 0});   // far, red
  square(0.4, -1.0, {0, 0, 200});  // near, blue
  const Camera cam = camera({0.1, -5, 0.2}, {0, 0, 0}, 64, 64, 60);
  expectMatchesDefinition(m, cam);
  std::swap(m.quads[0], m.quads[1]);
  expectMatchesDefinition(m, cam);
  // The blue square's middle is blue, the red one's corner red.
  const RgbImage img = renderMeshPreview(m, cam);
  Eigen::Vector2d centre, corner;
  ASSERT_TRUE(cam.project(Eigen::Vector3d(0, -1, 0), &centre));
  ASSERT_TRUE(cam.project(Eigen::Vector3d(0.8, 0, 0.8), &corner));
  EXPECT_GT(img.at(int(std::lround(centre.x())), int(std::lround(centre.y())))[2], 150);
  EXPECT_GT(img.at(int(std::lround(corner.x())), int(std::lround(corner.y())))[0], 150);
}

TEST(MeshPreview, DistortedLensAndACameraInsideABox) {
  Distortion d;
  d.k1 = -0.25;
  d.k2 = 0.05;
  d.p1 = 0.002;
  d.p2 = -0.001;
  EXPECT_GT(expectMatchesDefinition(colouredSphere(3), camera({3, -2, 1.5}, {0, 0, 0}, 80, 60, 60, d)), 4000);
  // Inside a cube of quads: the side faces reach behind the camera, so their triangles cross
  // the camera plane; only what lies in front may be drawn, and everything is covered.
  Mesh cube = test::cubeMesh(2.0);
  for (std::size_t i = 0; i < cube.vertices.size(); ++i) {
    cube.colors.push_back({static_cast<std::uint8_t>(40 * i), static_cast<std::uint8_t>(255 - 30 * i), 90});
  }
  const Camera inside = camera({1.2, 0.7, 1.0}, {1.5, 2.0, 1.3}, 64, 48, 30);
  expectMatchesDefinition(cube, inside, {0, 0, 0});
  const RgbImage img = renderMeshPreview(cube, inside);
  for (const Color& c : img.pixels) EXPECT_NE(c, (Color{255, 255, 255}));
}

TEST(MeshPreview, EmptyMeshGivesTheBackgroundAndBadMeshesAreRejected) {
  const Camera cam = camera({0, -4, 0}, {0, 0, 0}, 20, 10, 20);
  MeshPreviewOptions o;
  o.background = {1, 2, 3};
  const RgbImage img = renderMeshPreview(Mesh{}, cam, o);
  EXPECT_EQ(img.pixels, std::vector<Color>(200, Color{1, 2, 3}));
  Mesh bad = test::cubeMesh();
  bad.quads[0][0] = 42;
  test::inputErrorOf([&] { renderMeshPreview(bad, cam); });
}

}  // namespace
}  // namespace vdbscan
