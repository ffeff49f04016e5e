// Slab meshing (DualMarchingCubes::meshSlab): a volume meshed slab by slab, each slab from a
// grid that holds only its slices plus the overlap, gives the same mesh as the whole volume.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "mesh/mesh_checks.h"
#include "vdbscan/core/error.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {
namespace {

using openvdb::Coord;

struct Dense {
  Coord dims;
  std::vector<float> v;
  float at(int i, int j, int k) const {
    return v[std::size_t(i) + dims.x() * (std::size_t(j) + dims.y() * k)];
  }
};

/// Slices [z0, z1) of `d` as the CT readers store them: samples above `background` active,
/// the rest unstored.
openvdb::FloatGrid::Ptr gridOf(const Dense& d, float background, int z0, int z1) {
  auto g = openvdb::FloatGrid::create(background);
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  auto acc = g->getAccessor();
  for (int k = std::max(0, z0); k < std::min(d.dims.z(), z1); ++k)
    for (int j = 0; j < d.dims.y(); ++j)
      for (int i = 0; i < d.dims.x(); ++i) {
        const float x = d.at(i, j, k);
        if (x > background) acc.setValue(Coord(i, j, k), x);
      }
  return g;
}

/// The mesh of `d` built slab by slab (`slices` per slab), concatenated in order.
Mesh meshInSlabs(const Dense& d, float background, int slices, const MesherOptions& o, std::size_t* slabs) {
  const DualMarchingCubes mesher(o);
  Mesh all;
  MeshSeam seam;
  *slabs = 0;
  for (int z = 0; z < d.dims.z(); z += slices) {
    MeshSlab slab;
    slab.z_begin = z == 0 ? slab.z_begin : z;
    slab.z_end = z + slices >= d.dims.z() ? slab.z_end : z + slices;
    slab.vertex_base = std::int64_t(all.vertices.size());
    const auto g = gridOf(d, background, z - MeshSlab::kSamplesBelow, z + slices + MeshSlab::kSamplesAbove);
    MeshSeam next;
    const Mesh part = mesher.meshSlab(*g, slab, seam, &next);
    seam = next;
    // Faces are globally numbered already: append without re-indexing.
    all.vertices.insert(all.vertices.end(), part.vertices.begin(), part.vertices.end());
    all.normals.insert(all.normals.end(), part.normals.begin(), part.normals.end());
    all.triangles.insert(all.triangles.end(), part.triangles.begin(), part.triangles.end());
    all.quads.insert(all.quads.end(), part.quads.begin(), part.quads.end());
    ++*slabs;
  }
  return all;
}

/// Blobs of density 1000 over 0, blurred, with noise: many components and seams crossing them.
Dense blobs(Coord dims, unsigned seed) {
  Dense d{dims, std::vector<float>(std::size_t(dims.x()) * dims.y() * dims.z())};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 30.0);
  struct Blob {
    double x, y, z, r;
  };
  std::vector<Blob> b;
  for (int n = 0; n < 9; ++n)
    b.push_back({u(rng) * dims.x(), u(rng) * dims.y(), u(rng) * dims.z(), 2.0 + 6.0 * u(rng)});
  std::size_t n = 0;
  for (int k = 0; k < dims.z(); ++k)
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i, ++n) {
        double v = 0;
        for (const Blob& q : b) {
          const double r = std::sqrt((i - q.x) * (i - q.x) + (j - q.y) * (j - q.y) + (k - q.z) * (k - q.z));
          v += 1000.0 / (1.0 + std::exp((r - q.r) / 0.8));
        }
        d.v[n] = float(std::round(v + noise(rng)));
      }
  return d;
}

TEST(MeshSlabs, SlabByslabMeshEqualsTheWholeVolumeMesh) {
  openvdb::initialize();
  const Dense d = blobs(Coord(37, 30, 67), 5);
  const float background = -200.0f;
  const auto whole = gridOf(d, background, 0, d.dims.z());
  struct Case {
    bool sharp, triangles;
    double iso;
  };
  for (const Case c : {Case{false, false, 500.0}, Case{true, false, 350.0}, Case{false, true, 620.0}}) {
    MesherOptions o;
    o.iso = c.iso;
    o.inside_above = true;
    o.sharp_features = c.sharp;
    o.triangles = c.triangles;
    const Mesh ref = meshGrid(*whole, o);
    ASSERT_GT(ref.faceCount(), 1000u);
    for (int slices : {8, 16, 24, 64}) {
      std::size_t slabs = 0;
      const Mesh streamed = meshInSlabs(d, background, slices, o, &slabs);
      const std::string what = "iso " + std::to_string(c.iso) + (c.sharp ? " qef" : "") +
                               (c.triangles ? " triangles" : "") + ", slabs of " + std::to_string(slices);
      EXPECT_EQ(slabs, std::size_t((d.dims.z() + slices - 1) / slices)) << what;
      // Exact identity: every vertex (position and normal, bit for bit) and every face cycle.
      EXPECT_EQ(test::compareUpToOrder(streamed, ref), "") << what;
      const auto topo = test::checkTopology(streamed);
      EXPECT_TRUE(topo.ok()) << what << ": " << topo.problem;
    }
  }
}

TEST(MeshSlabs, SeamsThroughAmbiguousAndSplitCellsAreIdentical) {
  // Integer samples 0..3 at iso 2: a third of the samples exactly at the iso value, many
  // ambiguous faces and doubled-edge (split) vertices, some of them on the seams.
  Dense d{Coord(20, 18, 48), {}};
  d.v.resize(std::size_t(20) * 18 * 48);
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> u(0, 3);
  for (float& x : d.v) x = float(u(rng));
  MesherOptions o;
  o.iso = 2.0;
  o.inside_above = true;
  MesherSummary s;
  const Mesh ref = meshGrid(*gridOf(d, -1.0f, 0, 48), o, &s);
  ASSERT_GT(s.split_vertices, 20u);
  for (int slices : {8, 16}) {
    std::size_t slabs = 0;
    const Mesh streamed = meshInSlabs(d, -1.0f, slices, o, &slabs);
    EXPECT_EQ(test::compareUpToOrder(streamed, ref), "") << "slabs of " << slices;
    EXPECT_TRUE(test::checkTopology(streamed).ok()) << "slabs of " << slices;
  }
}

TEST(MeshSlabs, InvalidSlabsAndMissingSeamsAreRefused) {
  openvdb::FloatGrid g(0.0f);
  g.fill(openvdb::CoordBBox(Coord(2), Coord(20)), 10.0f, true);
  MesherOptions o;
  o.iso = 5;
  o.inside_above = true;
  const DualMarchingCubes mesher(o);
  MeshSlab bad;
  bad.z_begin = 4;  // not a multiple of 8
  EXPECT_THROW(mesher.meshSlab(g, bad, {}, nullptr), InputError);
  MeshSlab empty;
  empty.z_begin = 8;
  empty.z_end = 8;
  EXPECT_THROW(mesher.meshSlab(g, empty, {}, nullptr), InputError);
  // A slab above the first without the seam of the one below cannot number its seam faces.
  MeshSlab second;
  second.z_begin = 8;
  EXPECT_THROW(mesher.meshSlab(g, second, {}, nullptr), Error);
}

}  // namespace
}  // namespace vdbscan
