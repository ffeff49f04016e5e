#include "vdbscan/carve/silhouette_evidence.h"

#include <algorithm>
#include <cmath>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/grid_transform.h"
#include "vdbscan/geometry/interval.h"
#include "vdbscan/geometry/lens.h"

namespace vdbscan {

namespace {

// Rounding slack of the rectangle test, in pixels: the corners of a box and its voxels are
// projected with different floating-point operations, so the rectangle is grown by far more
// than their rounding differences (1e-13 px) and far less than anything that matters.
constexpr double kRectSlack = 1e-6;
// Distortion over a rectangle is enclosed with geometry/interval.h: inclusion-monotone, so a
// sub-rectangle always gets a sub-enclosure and a block's verdict is never less conservative
// than its voxels' verdicts.

int clampToInt(double x) { return static_cast<int>(std::clamp(x, -1e9, 1e9)); }

}  // namespace

void SilhouetteEvidence::addView(const cv::Mat& mask, const std::string& name, int width, int height) {
  const std::string label =
      "silhouette view " + std::to_string(views_.size()) + (name.empty() ? "" : " (" + name + ")");
  if (mask.empty()) throw InputError(label + ": the mask is empty (no pixels)");
  if (mask.type() != CV_8UC1) {
    throw InputError(label + ": the mask must be 8-bit single-channel, got " +
                     std::to_string(mask.channels()) + " channel(s) of depth code " +
                     std::to_string(mask.depth()));
  }
  if (mask.cols != width || mask.rows != height) {
    throw InputError(label + ": mask is " + std::to_string(mask.cols) + "x" + std::to_string(mask.rows) +
                     " pixels but the camera's image is " + std::to_string(width) + "x" +
                     std::to_string(height));
  }
  View v;
  v.name = name;
  v.width = width;
  v.height = height;
  v.mask.resize(static_cast<std::size_t>(width) * height);
  v.sat.assign(static_cast<std::size_t>(width + 1) * (height + 1), 0);
  std::uint64_t fg = 0;
  for (int j = 0; j < height; ++j) {
    const std::uint8_t* row = mask.ptr<std::uint8_t>(j);
    std::uint32_t run = 0;
    for (int i = 0; i < width; ++i) {
      const std::uint8_t m = row[i] != 0;
      v.mask[static_cast<std::size_t>(j) * width + i] = m;
      run += m;
      v.sat[static_cast<std::size_t>(j + 1) * (width + 1) + i + 1] =
          v.sat[static_cast<std::size_t>(j) * (width + 1) + i + 1] + run;
    }
    fg += run;
  }
  if (fg == 0)
    throw InputError(label + ": the mask has no object pixel (an empty silhouette would carve everything)");
  v.background_fraction = 1.0 - static_cast<double>(fg) / (static_cast<double>(width) * height);
  views_.push_back(std::move(v));
}

SilhouetteEvidence::SilhouetteEvidence(std::vector<cv::Mat> masks, CameraSet cameras,
                                       std::vector<std::string> names) {
  if (masks.empty() || cameras.empty()) throw InputError("silhouettes: zero views (no masks or no cameras)");
  if (masks.size() != cameras.size()) {
    throw InputError("silhouettes: " + std::to_string(masks.size()) + " masks but " +
                     std::to_string(cameras.size()) + " cameras");
  }
  if (!names.empty() && names.size() != masks.size())
    throw InputError("silhouettes: names and masks differ in number");
  for (std::size_t i = 0; i < masks.size(); ++i) {
    const Camera& cam = cameras[i];
    const std::string name = names.empty() ? cam.name() : names[i];
    addView(masks[i], name, cam.width(), cam.height());
    View& v = views_.back();
    v.P = cam.projectionMatrix();
    const Distortion& dist = cam.distortion();
    v.lens = {dist.k1, dist.k2, dist.p1, dist.p2, dist.k3};
    v.intrinsics = {cam.fx(), cam.fy(), cam.cx(), cam.cy(), cam.skew()};
    v.distorted = !cam.distortion().isZero();
    v.cam_from_world = cam.camFromWorld().matrix().topRows<3>();
    if (v.distorted) {
      // Where undistorted normalised coordinates can still reach the image.
      const Eigen::AlignedBox2d bounds = cam.undistortedImageBounds();
      v.nx0 = bounds.min().x();
      v.nx1 = bounds.max().x();
      v.ny0 = bounds.min().y();
      v.ny1 = bounds.max().y();
    }
  }
}

SilhouetteEvidence SilhouetteEvidence::fromProjectionMatrices(std::vector<cv::Mat> masks,
                                                              const std::vector<Matrix34d>& P,
                                                              std::vector<std::string> names) {
  if (masks.empty() || P.empty())
    throw InputError("silhouettes: zero views (no masks or no projection matrices)");
  if (masks.size() != P.size()) {
    throw InputError("silhouettes: " + std::to_string(masks.size()) + " masks but " +
                     std::to_string(P.size()) + " projection matrices");
  }
  if (!names.empty() && names.size() != masks.size())
    throw InputError("silhouettes: names and masks differ in number");
  SilhouetteEvidence e;
  for (std::size_t i = 0; i < masks.size(); ++i) {
    e.addView(masks[i], names.empty() ? std::to_string(i) : names[i], masks[i].cols, masks[i].rows);
    e.views_.back().P = P[i];
  }
  return e;
}

void SilhouetteEvidence::bind(const EvidenceFrame& frame) {
  if (!frame.index_to_world) throw InputError("silhouettes: bind() without a transform");
  const Eigen::Matrix4d A = indexToWorldMatrix(*frame.index_to_world);
  for (View& v : views_) v.M = (v.distorted ? v.cam_from_world : v.P) * A;
  voxel_test_ = frame.voxel_test;
  bound_ = true;
}

std::uint64_t SilhouetteEvidence::foregroundCount(int view, int i0, int j0, int i1, int j1) const {
  const View& v = views_[view];
  i0 = std::max(i0, 0);
  j0 = std::max(j0, 0);
  i1 = std::min(i1, v.width - 1);
  j1 = std::min(j1, v.height - 1);
  if (i0 > i1 || j0 > j1) return 0;
  const std::size_t w = v.width + 1;
  const std::uint32_t* s = v.sat.data();
  return static_cast<std::uint64_t>(s[(j1 + 1) * w + i1 + 1]) - s[j0 * w + i1 + 1] - s[(j1 + 1) * w + i0] +
         s[j0 * w + i0];
}

Classification SilhouetteEvidence::classifyRect(const View& v, double u0, double v0, double u1, double v1,
                                                bool partial) const {
  // Every point of [u0, u1] x [v0, v1] rounds to a pixel of [i0, i1] x [j0, j1].
  const int i0 = clampToInt(std::floor(u0 + 0.5 - kRectSlack));
  const int i1 = clampToInt(std::floor(u1 + 0.5 + kRectSlack));
  const int j0 = clampToInt(std::floor(v0 + 0.5 - kRectSlack));
  const int j1 = clampToInt(std::floor(v1 + 0.5 + kRectSlack));
  const int ci0 = std::max(i0, 0), ci1 = std::min(i1, v.width - 1);
  const int cj0 = std::max(j0, 0), cj1 = std::min(j1, v.height - 1);
  if (ci0 > ci1 || cj0 > cj1) return {Verdict::Full, false};  // wholly outside: proves nothing
  const bool inside = !partial && i0 == ci0 && i1 == ci1 && j0 == cj0 && j1 == cj1;
  const std::size_t w = v.width + 1;
  const std::uint32_t* s = v.sat.data();
  const std::uint64_t count = static_cast<std::uint64_t>(s[(cj1 + 1) * w + ci1 + 1]) - s[cj0 * w + ci1 + 1] -
                              s[(cj1 + 1) * w + ci0] + s[cj0 * w + ci0];
  if (count == 0 && inside) return {Verdict::Empty, true};
  const std::uint64_t area =
      static_cast<std::uint64_t>(ci1 - ci0 + 1) * static_cast<std::uint64_t>(cj1 - cj0 + 1);
  if (count == area) return {Verdict::Full, inside};
  return {Verdict::Split, false};
}

SilhouetteEvidence::Footprint SilhouetteEvidence::footprint(const View& v, const openvdb::CoordBBox& box,
                                                            double off) const {
  const Eigen::Vector4d lo(box.min().x() - off, box.min().y() - off, box.min().z() - off, 1.0);
  const Eigen::Vector3d base = v.M * lo;
  const Eigen::Vector3d ex = v.M.col(0) * (box.max().x() - box.min().x() + 2 * off);
  const Eigen::Vector3d ey = v.M.col(1) * (box.max().y() - box.min().y() + 2 * off);
  const Eigen::Vector3d ez = v.M.col(2) * (box.max().z() - box.min().z() + 2 * off);
  Eigen::Vector3d h[8];
  double zmin = 1e300, zmax = -1e300;
  for (int c = 0; c < 8; ++c) {
    h[c] = base;
    if (c & 1) h[c] += ex;
    if (c & 2) h[c] += ey;
    if (c & 4) h[c] += ez;
    zmin = std::min(zmin, h[c].z());
    zmax = std::max(zmax, h[c].z());
  }
  Footprint f;
  if (zmax <= 0) return f;  // wholly behind the camera
  if (zmin <= 0) {
    f.kind = Footprint::Straddles;
    return f;
  }
  // In front of the camera a box's image under a projective map is the convex hull of its
  // corners' images, whatever K is (skew, aspect, principal point anywhere): the rectangle of
  // the corner pixels bounds it.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (int c = 0; c < 8; ++c) {
    const double inv = 1.0 / h[c].z();
    const double x = h[c].x() * inv, y = h[c].y() * inv;
    x0 = std::min(x0, x);
    x1 = std::max(x1, x);
    y0 = std::min(y0, y);
    y1 = std::max(y1, y);
  }
  f.kind = Footprint::Rect;
  if (!v.distorted) {
    f.u0 = x0, f.v0 = y0, f.u1 = x1, f.v1 = y1;
    return f;
  }
  // Distorted: [x0, x1] x [y0, y1] bounds the box on the undistorted normalised plane.
  if (x1 < v.nx0 || x0 > v.nx1 || y1 < v.ny0 || y0 > v.ny1) {
    f.kind = Footprint::OutsideImage;
    return f;
  }
  f.partial = x0 < v.nx0 || x1 > v.nx1 || y0 < v.ny0 || y1 > v.ny1;
  x0 = std::max(x0, v.nx0);
  x1 = std::min(x1, v.nx1);
  y0 = std::max(y0, v.ny0);
  y1 = std::min(y1, v.ny1);
  // The lens model evaluated in interval arithmetic over [x0, x1] x [y0, y1].
  Interval xd, yd, u, w;
  distortNormalized(v.lens.data(), Interval{x0, x1}, Interval{y0, y1}, &xd, &yd);
  normalizedToPixel(v.intrinsics.data(), xd, yd, &u, &w);
  f.u0 = u.lo, f.v0 = w.lo, f.u1 = u.hi, f.v1 = w.hi;
  return f;
}

Classification SilhouetteEvidence::classifyBox(int view, const openvdb::CoordBBox& box,
                                               EvidenceState*) const {
  const View& v = views_[view];
  const Footprint f = footprint(v, box, voxel_test_ == VoxelTest::Centre ? 0.0 : 0.5);
  switch (f.kind) {
    case Footprint::Behind:
    case Footprint::OutsideImage:
      return {Verdict::Full, false};  // not observed
    case Footprint::Straddles:
      return {Verdict::Split, false};  // straddles the camera plane
    case Footprint::Rect:
      break;
  }
  return classifyRect(v, f.u0, f.v0, f.u1, f.v1, f.partial);
}

bool SilhouetteEvidence::reachesImage(int view, const openvdb::CoordBBox& box) const {
  const View& v = views_[view];
  const Footprint f = footprint(v, box, 0.5);
  switch (f.kind) {
    case Footprint::Behind:
    case Footprint::OutsideImage:
      return false;
    case Footprint::Straddles:
      return true;  // part of it is in front and may project anywhere
    case Footprint::Rect:
      break;
  }
  const int i0 = clampToInt(std::floor(f.u0 + 0.5 - kRectSlack));
  const int i1 = clampToInt(std::floor(f.u1 + 0.5 + kRectSlack));
  const int j0 = clampToInt(std::floor(f.v0 + 0.5 - kRectSlack));
  const int j1 = clampToInt(std::floor(f.v1 + 0.5 + kRectSlack));
  return i1 >= 0 && i0 <= v.width - 1 && j1 >= 0 && j0 <= v.height - 1;
}

Classification SilhouetteEvidence::classifyVoxel(int view, const openvdb::Coord& ijk,
                                                 EvidenceState* state) const {
  if (voxel_test_ == VoxelTest::Footprint) return classifyBox(view, openvdb::CoordBBox(ijk, ijk), state);
  const View& v = views_[view];
  const Eigen::Vector3d h = v.M * Eigen::Vector4d(ijk.x(), ijk.y(), ijk.z(), 1.0);
  if (h.z() <= 0) return {Verdict::Full, false};  // behind the camera: not observed
  double u, w;
  if (!v.distorted) {
    u = h.x() / h.z();
    w = h.y() / h.z();
  } else {
    const double x = h.x() / h.z(), y = h.y() / h.z();
    if (x < v.nx0 || x > v.nx1 || y < v.ny0 || y > v.ny1) return {Verdict::Full, false};
    double xd, yd;
    distortNormalized(v.lens.data(), x, y, &xd, &yd);
    normalizedToPixel(v.intrinsics.data(), xd, yd, &u, &w);
  }
  const double fi = std::floor(u + 0.5), fj = std::floor(w + 0.5);
  if (!(fi >= 0 && fi < v.width && fj >= 0 && fj < v.height)) return {Verdict::Full, false};
  const std::size_t idx = static_cast<std::size_t>(fj) * v.width + static_cast<std::size_t>(fi);
  return v.mask[idx] ? Classification{Verdict::Full, true} : Classification{Verdict::Empty, true};
}

}  // namespace vdbscan
