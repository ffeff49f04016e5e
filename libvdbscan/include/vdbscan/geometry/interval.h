#pragma once
// A closed interval [lo, hi] for guaranteed enclosures: pushed through the lens model
// (geometry/lens.h) over a rectangle of normalised coordinates, it bounds where every point of
// the rectangle lands. It has what the lens model needs: sums, products with intervals and
// numbers, and a tight square (lensSquare, found by argument-dependent lookup).
// Used by the silhouette footprints (carve) and the depth-image footprints (geometry).

#include <algorithm>

namespace vdbscan {

struct Interval {
  double lo, hi;
};

inline Interval operator+(Interval a, Interval b) { return {a.lo + b.lo, a.hi + b.hi}; }
inline Interval operator+(Interval a, double c) { return {a.lo + c, a.hi + c}; }
inline Interval operator*(Interval a, double c) {
  return c >= 0 ? Interval{c * a.lo, c * a.hi} : Interval{c * a.hi, c * a.lo};
}
inline Interval operator*(double c, Interval a) { return a * c; }
inline Interval operator*(Interval a, Interval b) {
  const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
  return {std::min(std::min(p[0], p[1]), std::min(p[2], p[3])),
          std::max(std::max(p[0], p[1]), std::max(p[2], p[3]))};
}
/// The square, tighter than a * a when the interval holds 0: [-1, 2]^2 = [0, 4].
inline Interval lensSquare(const Interval& a) {
  const double l = a.lo * a.lo, h = a.hi * a.hi;
  if (a.lo <= 0 && a.hi >= 0) return {0.0, std::max(l, h)};
  return {std::min(l, h), std::max(l, h)};
}

}  // namespace vdbscan
