// The lens model, written once: OpenCV's radial-tangential (Brown-Conrady) distortion on
// normalised image coordinates, and the pinhole map to pixels with skew. Templated so that
// one formula serves doubles (Camera), Ceres Jets (calibration, stereo and triangulation
// functors) and intervals (the silhouette evidence's guaranteed footprint bound).
//
//   r2 = x^2 + y^2
//   x_d = x (1 + k1 r2 + k2 r2^2 + k3 r2^3) + 2 p1 x y + p2 (r2 + 2 x^2)
//   y_d = y (1 + k1 r2 + k2 r2^2 + k3 r2^3) + p1 (r2 + 2 y^2) + 2 p2 x y
//   u = fx x_d + s y_d + cx,  v = fy y_d + cy
//
// T is the coordinate type, C the coefficient type (double, or T when the coefficients are
// themselves unknowns). Needs T + T, T * T, C * T, T + C; the square is taken with an
// unqualified `lensSquare(x)` so that a type with a tighter square (an interval: [-1, 2]^2 is
// [0, 4], not [-2, 4]) can supply its own overload found by argument-dependent lookup.
#pragma once

namespace vdbscan {

/// x * x; overload for types where the square is not the product (see the file comment).
template <typename T>
T lensSquare(const T& x) {
  return x * x;
}

/// Distortion coefficients in OpenCV's order k1 k2 p1 p2 k3 (`c[0..4]`), any scalar type.
/// Writes the distorted normalised point (x_d, y_d) of the undistorted point (x, y).
template <typename T, typename C>
void distortNormalized(const C* c, const T& x, const T& y, T* xd, T* yd) {
  const T x2 = lensSquare(x);
  const T y2 = lensSquare(y);
  const T r2 = x2 + y2;
  const T radial = r2 * (r2 * (r2 * c[4] + c[1]) + c[0]) + C(1);
  // The cross terms grouped as ((2 p) x) y: the rounding of the formula the calibration's Ceres
  // functors and Camera always used (another grouping changes results in the last bits, and
  // the Zhang refinement then takes 13 iterations instead of 7 to the same optimum).
  *xd = x * radial + C(2) * c[2] * x * y + (r2 + x2 * C(2)) * c[3];
  *yd = y * radial + (r2 + y2 * C(2)) * c[2] + C(2) * c[3] * x * y;
}

/// Pixel of a distorted normalised point: intrinsics `k` = fx, fy, cx, cy, skew.
template <typename T, typename C>
void normalizedToPixel(const C* k, const T& xd, const T& yd, T* u, T* v) {
  *u = xd * k[0] + yd * k[4] + k[2];
  *v = yd * k[1] + k[3];
}

}  // namespace vdbscan
