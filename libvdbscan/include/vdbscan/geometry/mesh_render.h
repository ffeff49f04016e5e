// The mesh preview renderer: a mesh seen by a Camera, its vertex colours shaded by a headlight,
// for previews and reports (reconstruct's preview.png, the inspection report's views).
//
// A z-buffer rasteriser with exact per-pixel coverage: a pixel shows the nearest triangle hit
// by the ray through its centre (Camera::ray, distortion removed), as a ray caster would, but
// at the cost of one pass over the triangles. Coverage is watertight (a ray through an edge
// two triangles share is never lost between them) and the image is the same for any thread
// count. No acceleration structure and no image library are needed: the image is a plain RGB
// buffer (io/image_io.h converts it for OpenCV).
#pragma once

#include <cstddef>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/geometry/camera.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// An 8-bit RGB image, row-major from the top-left pixel.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<Color> pixels;  ///< width * height, row by row

  const Color& at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
  Color& at(int x, int y) { return pixels[static_cast<std::size_t>(y) * width + x]; }
};

struct MeshPreviewOptions {
  Color background = {255, 255, 255};  ///< where no triangle is hit
  Parallelism parallelism;             ///< threads; any count gives the same image
  void validate() const {}             ///< every value is valid
};

/// `mesh` (with its vertex colours, grey 170 without) as seen by `camera`, of the camera's
/// size: per pixel the nearest triangle with t > 0 along the pixel's ray (ties: the lower
/// triangle index, quads split as Mesh::triangulate() does), its colour interpolated at the
/// hit and shaded by s = 0.35 + 0.65 |n . d| (n the triangle's unit normal, d the unit ray
/// direction): coloured meshes are scaled by min(1, 0.6 + 0.4 s), grey ones by s. A mesh
/// without faces gives the background. Throws InputError when the mesh is invalid.
RgbImage renderMeshPreview(const Mesh& mesh, const Camera& camera, const MeshPreviewOptions& options = {});

}  // namespace vdbscan
