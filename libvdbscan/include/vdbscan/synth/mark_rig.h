// Simulated mark targets and the peg-in-hole paper's mirror rig, with exact ground truth, for
// tests, benchmarks and the worked example of docs/triangulation.md.
//
// The rig: one camera looks at the target through a four-faced mirror pyramid and sees four
// views, one in each quadrant of its image. Each view is modelled as its own (virtual) camera
// in the pixel coordinates of the whole image: the camera a mirror face makes, with its
// principal point moved so that the target falls in its quadrant (a real rig is calibrated
// view by view in the same way). World frame: the target's, z up, millimetres.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/io/camera_io.h"

namespace vdbscan {

/// Flat circular marks (dark discs) in horizontal planes.
struct MarkTarget {
  std::vector<Eigen::Vector3d> centers_in_world;  ///< mm
  double radius = 1.5;                            ///< mm
};

/// A cols x rows grid of marks `spacing` apart, centred on the origin; row j lies at height
/// heights[j % heights.size()] (the paper's test sheet measured at several heights).
MarkTarget gridMarkTarget(int cols, int rows, double spacing, double radius,
                          const std::vector<double>& heights = {0.0});

/// Four views of the origin from azimuths 0, 90, 180, 270 degrees (plus `azimuth_jitter_deg`
/// times 1, -1, 0.5, -0.5 so that no two are exactly alike), `elevation_deg` above the target
/// plane, `distance` (mm) away, focal length `focal_px`, each in one quadrant of a
/// width x height image (region = the quadrant). Distortion k1 for all.
std::vector<View> mirrorRigViews(int width = 1280, int height = 960, double focal_px = 1400,
                                 double distance = 450, double elevation_deg = 50,
                                 double azimuth_jitter_deg = 4, double k1 = -0.05);

struct MarkRenderOptions {
  int supersampling = 4;       ///< samples per pixel along each axis, 1..16
  double blur_sigma_px = 0.7;  ///< optics (Gaussian), 0 = none
  double noise_sigma = 2.0;    ///< grey levels, Gaussian
  std::uint32_t seed = 1;
  int mark_grey = 40, background_grey = 210;
  /// Threads for the rows of the image; the image does not depend on it.
  Parallelism parallelism;
  void validate() const;  ///< InputError naming the bad field
};

/// 8-bit grey image of the target: each pixel is rendered through the camera of the view whose
/// region holds it (pixels outside every region are background). Marks hide each other by depth;
/// the background is the plane z = 0.
cv::Mat renderMarkImage(const std::vector<View>& views, const MarkTarget& target,
                        const MarkRenderOptions& options = {});

}  // namespace vdbscan
