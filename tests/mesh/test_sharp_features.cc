// Sharp-feature placement (QEF) against exact signed distance fields of machined shapes.
#include <gtest/gtest.h>
#include <openvdb/tools/VolumeToMesh.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "mesh/mesh_checks.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {
namespace {

using openvdb::Coord;

// A box with half extents `half` (world units), rotated by `box_from_world` about `centre`.
struct OrientedBox {
  Eigen::Vector3d half;
  Eigen::Vector3d centre;
  Eigen::Matrix3d box_from_world;

  Eigen::Vector3d local(const Eigen::Vector3d& p_world) const { return box_from_world * (p_world - centre); }
  /// Exact signed distance (negative inside).
  double sdf(const Eigen::Vector3d& p_world) const {
    const Eigen::Vector3d q = local(p_world).cwiseAbs() - half;
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
  }
  /// Distance to the nearest of the 12 edges (corners included).
  double edgeDistance(const Eigen::Vector3d& p_world) const {
    const Eigen::Vector3d a = local(p_world).cwiseAbs();
    double best = 1e300;
    for (int k = 0; k < 3; ++k) {
      const int i = (k + 1) % 3, j = (k + 2) % 3;
      const double dk = std::max(a[k] - half[k], 0.0);
      best = std::min(best, std::sqrt(std::pow(a[i] - half[i], 2) + std::pow(a[j] - half[j], 2) + dk * dk));
    }
    return best;
  }
};

openvdb::FloatGrid::Ptr boxGrid(const OrientedBox& box, double voxel, float band_voxels) {
  auto grid = openvdb::FloatGrid::create(float(band_voxels * voxel));
  grid->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  const double r = box.half.norm() + (band_voxels + 2) * voxel;
  const Coord lo = grid->transform().worldToIndexCellCentered(
      openvdb::Vec3d(box.centre.x() - r, box.centre.y() - r, box.centre.z() - r));
  const Coord hi = grid->transform().worldToIndexCellCentered(
      openvdb::Vec3d(box.centre.x() + r, box.centre.y() + r, box.centre.z() + r));
  auto acc = grid->getAccessor();
  const float band = float(band_voxels * voxel);
  for (int z = lo.z(); z <= hi.z(); ++z)
    for (int y = lo.y(); y <= hi.y(); ++y)
      for (int x = lo.x(); x <= hi.x(); ++x) {
        const double d = box.sdf(Eigen::Vector3d(x, y, z) * voxel);
        if (d < band) acc.setValue(Coord(x, y, z), float(std::max(d, -double(band))));
      }
  return grid;
}

// NaN for an empty set, so that every comparison with it fails.
double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Median distance to the true surface of the vertices whose cell (the unit cell of index space
// holding the vertex; every placement here keeps the vertex in its cell) has its centre within
// `near` of an edge or corner of the box: the cells the feature passes through. There must be
// such vertices (`what` names the mesh in the failure).
double featureError(const std::vector<Eigen::Vector3d>& vertices, const OrientedBox& box, double voxel,
                    double near, const std::string& what) {
  std::vector<double> d;
  for (const auto& v : vertices) {
    const Eigen::Vector3d centre = ((v / voxel).array().floor() + 0.5).matrix() * voxel;
    if (box.edgeDistance(centre) < near) d.push_back(std::abs(box.sdf(v)));
  }
  EXPECT_FALSE(d.empty()) << what << ": no vertex in a cell on an edge or corner";
  return median(d);
}

struct FeatureResult {
  double plain, sharp, openvdb;
};

FeatureResult compare(const OrientedBox& box, double voxel, const std::string& name) {
  auto grid = boxGrid(box, voxel, 3.0f);
  MesherOptions plain, sharp;
  sharp.sharp_features = true;
  const Mesh mp = meshGrid(*grid, plain), ms = meshGrid(*grid, sharp);
  for (const Mesh* m : {&mp, &ms}) {
    const auto t = test::checkTopology(*m);
    EXPECT_TRUE(t.ok()) << name << ": " << t.problem;
    EXPECT_EQ(t.genus, 0) << name;
  }
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(*grid, points, quads, 0.0);
  std::vector<Eigen::Vector3d> vdb_vertices;
  for (const auto& p : points) vdb_vertices.emplace_back(p[0], p[1], p[2]);
  const double near = 0.5 * voxel;
  FeatureResult r{featureError(mp.vertices, box, voxel, near, name + " plain") / voxel,
                  featureError(ms.vertices, box, voxel, near, name + " sharp") / voxel,
                  featureError(vdb_vertices, box, voxel, near, name + " volumeToMesh") / voxel};
  // Volume of the sharp mesh against the exact one.
  const double volume = 8 * box.half.prod();
  const double vs = test::enclosedVolumeOf(ms), vp = test::enclosedVolumeOf(mp);
  std::cout << "[ " << name
            << " ] median distance to the surface of the vertices in cells on an edge, in voxels: plain "
            << r.plain << ", sharp " << r.sharp << ", OpenVDB volumeToMesh " << r.openvdb
            << "; volume error plain " << 100 * (vp / volume - 1) << " %, sharp " << 100 * (vs / volume - 1)
            << " %\n";
  // The QEF keeps edges and corners: less volume lost than by centroid placement.
  EXPECT_LT(std::abs(vs / volume - 1) * 2, std::abs(vp / volume - 1)) << name;
  return r;
}

Eigen::Matrix3d rotation(double degrees, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(degrees * M_PI / 180, axis.normalized()).toRotationMatrix();
}

TEST(SharpFeatures, RotatedBoxEdgesAreThreeTimesCloserWithTheQEF) {
  const OrientedBox box{{12.3, 8.7, 6.1}, {0.37, -0.21, 0.13}, rotation(23, {1, 2, 3})};
  const FeatureResult r = compare(box, 1.0, "box");
  EXPECT_LT(r.sharp * 3, r.plain);
  EXPECT_LT(r.sharp * 3, r.openvdb);
}

TEST(SharpFeatures, CTTestPartEdgesAreThreeTimesCloserWithTheQEF) {
  // The CT paper's aluminium block, 1 x 4 x 9 cm, at 1 mm voxels (units: mm), tilted.
  const OrientedBox part{{5.0, 20.0, 45.0}, {0.31, 0.17, -0.42}, rotation(17, {2, -1, 1})};
  const FeatureResult r = compare(part, 1.0, "test-part");
  EXPECT_LT(r.sharp * 3, r.plain);
  EXPECT_LT(r.sharp * 3, r.openvdb);
}

}  // namespace
}  // namespace vdbscan
