// Silhouettes as carving evidence (docs/carving-engine.md, "Silhouettes").
//
// One view per mask and camera. A box of voxels is classified by the bounding rectangle of its
// projected footprint, in rounded pixel coordinates (pixel = floor(u + 0.5), the Camera
// convention), against a summed-area table of the mask:
//   - no foreground pixel in the rectangle, rectangle inside the image, box in front of the
//     camera: Empty;
//   - every pixel of the rectangle's in-image part foreground (or no part in the image): Full
//     (seen only when the whole rectangle is inside the image);
//   - otherwise Split. Boxes straddling the camera plane are Split.
// Pixels outside the image prove nothing, so a box or voxel projecting there is never carved
// by that view. In VoxelTest::Centre mode the box stands for its voxel centres, so the
// rectangle test is conservative with respect to the per-voxel centre rule exactly (the dense
// visual-hull rule); in VoxelTest::Footprint mode it stands for the voxels' whole cubes.
//
// Lens distortion is not a projective map: the image of a box is not the hull of its corner
// images. With distortion, the box is bounded on the undistorted normalised image plane (where
// it is the hull of the corner projections), clipped to the region that can reach the image
// (outside it a point projects outside the image, where nothing is proved), and the
// distortion polynomial is evaluated over that rectangle in interval arithmetic. The interval
// result encloses the footprint with certainty (no sampling) and is inclusion-monotone, so a
// block is never classified less conservatively than the voxels inside it: the hierarchy
// keeps exactly the voxels the per-voxel rule keeps, with or without distortion (tested).
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "vdbscan/carve/evidence.h"
#include "vdbscan/geometry/camera.h"

namespace vdbscan {

class SilhouetteEvidence : public Evidence {
 public:
  /// One view per (mask, camera): masks CV_8UC1 (non-zero = object), each of its camera's
  /// width x height. `names` (optional) label the views in reports; by default the cameras'
  /// names. Throws InputError when there are no views, the counts differ, a mask is empty,
  /// not 8-bit single-channel, of another size than its camera's image, or has no object
  /// pixel at all (the message names the view).
  SilhouetteEvidence(std::vector<cv::Mat> masks, CameraSet cameras, std::vector<std::string> names = {});

  /// The same with raw 3x4 projection matrices P = K [R | t] (world -> homogeneous pixels, no
  /// distortion), used as given: the exactness test follows the published rule on the numbers
  /// of the calibration file. Images are the masks' size.
  static SilhouetteEvidence fromProjectionMatrices(std::vector<cv::Mat> masks,
                                                   const std::vector<Matrix34d>& P,
                                                   std::vector<std::string> names = {});

  std::string name() const override { return "silhouettes"; }
  int viewCount() const override { return static_cast<int>(views_.size()); }
  std::string viewName(int view) const override { return views_[view].name; }
  /// The view's background fraction: the emptier the mask, the more it carves.
  double carvePrior(int view) const override { return views_[view].background_fraction; }

  void bind(const EvidenceFrame& frame) override;
  Classification classifyBox(int view, const openvdb::CoordBBox& box, EvidenceState* state) const override;
  Classification classifyVoxel(int view, const openvdb::Coord& ijk, EvidenceState* state) const override;

  /// After bind(): whether any part of the voxels' cubes of `box` (inclusive index bounds) may
  /// project into `view`'s image, in front of the camera. Conservative (true when unsure: a box
  /// straddling the camera plane; the footprint's bounding rectangle meeting the image). The
  /// working-volume search counts the views that can see a coarse voxel with it.
  bool reachesImage(int view, const openvdb::CoordBBox& box) const;

  /// Foreground pixels of `view`'s mask in the pixel rectangle [i0, i1] x [j0, j1] (clipped
  /// to the image), by the summed-area table.
  std::uint64_t foregroundCount(int view, int i0, int j0, int i1, int j1) const;

 private:
  struct View {
    std::string name;
    int width = 0, height = 0;
    std::vector<std::uint8_t> mask;  ///< 1 = object, row-major
    std::vector<std::uint32_t> sat;  ///< (width + 1) x (height + 1) summed-area table
    double background_fraction = 0;
    bool distorted = false;
    Matrix34d P = Matrix34d::Zero();               ///< world -> homogeneous pixel (pinhole)
    Matrix34d cam_from_world = Matrix34d::Zero();  ///< [R | t], for the distorted path
    /// The lens model's coefficients (geometry/lens.h) for the distorted path: k1 k2 p1 p2 k3,
    /// and fx fy cx cy skew.
    std::array<double, 5> lens{};
    std::array<double, 5> intrinsics{};
    /// Undistorted normalised coordinates that can reach the image (bounding box of the
    /// undistorted image border, padded): outside it a point projects outside the image.
    double nx0 = 0, nx1 = 0, ny0 = 0, ny1 = 0;
    // After bind(): the same maps composed with index -> world.
    Matrix34d M = Matrix34d::Zero();  ///< index -> homogeneous pixel (pinhole) or camera frame (distorted)
  };

  /// Where a box's corners (grown by `off` voxels) land in a view: behind the camera,
  /// straddling its plane, outside the region that can reach the image (distorted views), or a
  /// pixel rectangle [u0, u1] x [v0, v1] that bounds the footprint (`partial`: the part beyond
  /// that region was cut off).
  struct Footprint {
    enum Kind { Behind, Straddles, OutsideImage, Rect } kind = Behind;
    double u0 = 0, v0 = 0, u1 = 0, v1 = 0;
    bool partial = false;
  };

  SilhouetteEvidence() = default;
  Footprint footprint(const View& v, const openvdb::CoordBBox& box, double off) const;
  void addView(const cv::Mat& mask, const std::string& name, int width, int height);
  Classification classifyRect(const View& v, double u0, double v0, double u1, double v1, bool partial) const;

  std::vector<View> views_;
  VoxelTest voxel_test_ = VoxelTest::Footprint;
  bool bound_ = false;
};

}  // namespace vdbscan
