#include "vdbscan/ct/filters.h"

#include <openvdb/tools/Statistics.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"

namespace vdbscan {

namespace ct_filters_internal {

/// The active box of a density grid as a dense array, x fastest; unstored samples read as the
/// background.
struct DenseBox {
  openvdb::CoordBBox box;
  int nx = 0, ny = 0, nz = 0;
  std::vector<float> v;
  std::size_t at(int i, int j, int k) const { return (std::size_t(k) * ny + j) * nx + i; }
};

openvdb::CoordBBox activeBox(const openvdb::FloatGrid& g, const char* what) {
  const openvdb::CoordBBox box = g.evalActiveVoxelBoundingBox();
  if (box.empty() || g.activeVoxelCount() == 0) {
    throw InputError(std::string(what) + ": the density grid '" + g.getName() + "' has no stored samples");
  }
  return box;
}

/// Runs f(k) for every slice k in [0, n), one slice per chunk, reporting progress from `base`
/// to `base + span` once per slice and throwing Cancelled when asked to stop.
template <typename F>
void forSlices(int n, const Parallelism& par, Progress* progress, double base, double span, F&& f) {
  parallelFor(0, n, par, LoopProgress{progress, base, base + span}, [&](std::int64_t k) { f(int(k)); });
}

/// The memory budget check of `copies` dense float arrays over `box`, before any is allocated.
void checkDenseCopies(const openvdb::CoordBBox& box, int copies, const std::string& what) {
  const openvdb::Coord e = box.dim();
  const std::uint64_t bytes = checkedProduct({std::uint64_t(e.x()), std::uint64_t(e.y()),
                                              std::uint64_t(e.z()), sizeof(float), std::uint64_t(copies)},
                                             what);
  checkAllocation(bytes,
                  what + ": " + std::to_string(copies) + " dense cop" + (copies == 1 ? "y" : "ies") +
                      " of the " + std::to_string(e.x()) + "x" + std::to_string(e.y()) + "x" +
                      std::to_string(e.z()) + " scanned box",
                  "down-sample in the plane first (--downsample), or raise --max-memory");
}

/// The active box of `g` as a dense array, after checking that `copies` such arrays (the
/// filter's whole scratch) fit the memory budget.
DenseBox toDense(const openvdb::FloatGrid& g, const char* what, const Parallelism& par, int copies) {
  DenseBox d;
  d.box = activeBox(g, what);
  checkDenseCopies(d.box, copies, std::string(what) + " of grid '" + g.getName() + "'");
  const openvdb::Coord e = d.box.dim();
  d.nx = e.x();
  d.ny = e.y();
  d.nz = e.z();
  d.v.resize(std::size_t(d.nx) * d.ny * d.nz);
  const openvdb::Coord o = d.box.min();
  forSlices(d.nz, par, nullptr, 0, 0, [&](int k) {
    auto acc = g.getConstAccessor();
    for (int j = 0; j < d.ny; ++j)
      for (int i = 0; i < d.nx; ++i) d.v[d.at(i, j, k)] = acc.getValue(o + openvdb::Coord(i, j, k));
  });
  return d;
}

/// A grid like `like` (transform, name, class, background) holding the samples of `d` above
/// the background. Each thread fills its own tree (slices are disjoint); the trees are merged.
openvdb::FloatGrid::Ptr fromDense(const DenseBox& d, const openvdb::FloatGrid& like, const Parallelism& par) {
  const float bg = like.background();
  tbb::enumerable_thread_specific<openvdb::FloatGrid::Ptr> locals(
      [bg] { return openvdb::FloatGrid::create(bg); });
  const openvdb::Coord o = d.box.min();
  forSlices(d.nz, par, nullptr, 0, 0, [&](int k) {
    auto acc = locals.local()->getAccessor();
    for (int j = 0; j < d.ny; ++j)
      for (int i = 0; i < d.nx; ++i) {
        const float v = d.v[d.at(i, j, k)];
        if (v > bg) acc.setValue(o + openvdb::Coord(i, j, k), v);
      }
  });
  auto out = openvdb::FloatGrid::create(bg);
  for (auto& l : locals) out->tree().merge(l->tree(), openvdb::MERGE_ACTIVE_STATES);
  out->setTransform(like.transform().copy());
  out->setName(like.getName());
  out->setGridClass(like.getGridClass());
  return out;
}

openvdb::Vec3d spacingOf(const openvdb::FloatGrid& g) { return g.transform().voxelSize(); }

}  // namespace ct_filters_internal

using namespace ct_filters_internal;

std::vector<double> gaussianKernel(double sigma) {
  if (!(sigma > 0.0)) return {1.0};
  const int r = std::max(1, int(std::ceil(4.0 * sigma)));
  std::vector<double> k(2 * r + 1);
  double sum = 0.0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = std::exp(-0.5 * double(i) * double(i) / (sigma * sigma));
  for (auto& v : k) v /= sum;
  return k;
}

std::vector<double> gaussianKernelOnAxis(double sigma, int n) {
  if (!(sigma > 0.0)) return {1.0};
  // The radius gaussianKernel would use, without overflowing an int for a huge sigma.
  const double r = std::max(1.0, std::ceil(4.0 * sigma));
  if (r < n) return gaussianKernel(sigma);
  const int R = std::max(1, n);
  auto g = [sigma](double d) {
    const double t = d / sigma;  // not d * d / (sigma * sigma), which is inf / inf for a huge sigma
    return std::exp(-0.5 * t * t);
  };
  std::vector<double> k(2 * std::size_t(R) + 1);
  double sum = 0.0;
  for (int i = -R + 1; i <= R - 1; ++i) sum += k[i + R] = g(i);
  // Tail: sum of g(d) for d in [R, r]; exact when short, else the trapezoid rule, whose error
  // for a Gaussian this much wider than the volume is far below float precision.
  double tail = 0.0;
  if (r - R < 1e6) {
    for (double d = R; d <= r; d += 1.0) tail += g(d);
  } else {
    tail = sigma * std::sqrt(M_PI / 2.0) *
               (std::erfc(R / (sigma * M_SQRT2)) - std::erfc(r / (sigma * M_SQRT2))) +
           0.5 * (g(R) + g(r));
  }
  k[0] = k[2 * std::size_t(R)] = tail;
  sum += 2.0 * tail;
  for (auto& v : k) v /= sum;
  return k;
}

void MedianFilterOptions::validate() const {
  if (radius < 1 || radius > 16)
    throw InputError("median filter radius must be in 1..16, got " + std::to_string(radius));
}

void DiffusionOptions::validate() const {
  if (iterations < 1 || iterations > 1000) {
    throw InputError("diffusion iterations must be in 1..1000, got " + std::to_string(iterations));
  }
  if (!(kappa > 0.0) || !std::isfinite(kappa)) throw InputError("diffusion kappa must be positive");
  if (!(lambda > 0.0) || lambda > 1.0 / 6.0 + 1e-12) {
    throw InputError("diffusion lambda must be in (0, 1/6] for a stable explicit scheme, got " +
                     std::to_string(lambda));
  }
}

void GaussianFilterOptions::validate() const {
  if (!(sigma >= 0.0) || !std::isfinite(sigma)) {
    throw InputError("gaussian filter sigma must be finite and >= 0 (world units)");
  }
}

void DownsampleOptions::validate() const {
  if (factor < 1 || factor > 64) {
    throw InputError("in-plane downsampling factor must be in 1..64, got " + std::to_string(factor));
  }
}

void QuantizeOptions::validate() const {
  if (bits < 1 || bits > 24) throw InputError("quantize bits must be in 1..24, got " + std::to_string(bits));
  if (!std::isfinite(lo) || !std::isfinite(hi)) throw InputError("quantize range must be finite");
}

openvdb::FloatGrid::Ptr medianFilterSlices(const openvdb::FloatGrid& density,
                                           const MedianFilterOptions& options, Progress* progress) {
  options.validate();
  ProgressStage stage(progress, "median filter");
  const DenseBox in = toDense(density, "median filter", options.parallelism, 2);
  DenseBox out = in;
  const int r = options.radius;
  forSlices(in.nz, options.parallelism, progress, 0.0, 1.0, [&](int k) {
    std::vector<float> window;
    window.reserve(std::size_t(2 * r + 1) * (2 * r + 1));
    for (int j = 0; j < in.ny; ++j) {
      const int j0 = std::max(0, j - r), j1 = std::min(in.ny - 1, j + r);
      for (int i = 0; i < in.nx; ++i) {
        const int i0 = std::max(0, i - r), i1 = std::min(in.nx - 1, i + r);
        window.clear();
        for (int jj = j0; jj <= j1; ++jj)
          for (int ii = i0; ii <= i1; ++ii) window.push_back(in.v[in.at(ii, jj, k)]);
        auto mid = window.begin() + (window.size() - 1) / 2;
        std::nth_element(window.begin(), mid, window.end());
        out.v[out.at(i, j, k)] = *mid;
      }
    }
  });
  return fromDense(out, density, options.parallelism);
}

openvdb::FloatGrid::Ptr anisotropicDiffusion(const openvdb::FloatGrid& density,
                                             const DiffusionOptions& options, Progress* progress) {
  options.validate();
  ProgressStage stage(progress, "anisotropic diffusion");
  DenseBox a = toDense(density, "anisotropic diffusion", options.parallelism, 2);
  DenseBox b = a;
  const openvdb::Vec3d h = spacingOf(density);
  const double hmin = std::min({h[0], h[1], h[2]});
  const double w[3] = {std::pow(hmin / h[0], 2), std::pow(hmin / h[1], 2), std::pow(hmin / h[2], 2)};
  const double grad_scale[3] = {hmin / h[0], hmin / h[1], hmin / h[2]};
  const double inv_k2 = 1.0 / (options.kappa * options.kappa);
  const double lambda = options.lambda;
  const std::size_t step[3] = {1, std::size_t(a.nx), std::size_t(a.nx) * a.ny};
  for (int it = 0; it < options.iterations; ++it) {
    const DenseBox& src = (it % 2 == 0) ? a : b;
    DenseBox& dst = (it % 2 == 0) ? b : a;
    forSlices(a.nz, options.parallelism, progress, double(it) / options.iterations, 1.0 / options.iterations,
              [&](int k) {
                for (int j = 0; j < a.ny; ++j)
                  for (int i = 0; i < a.nx; ++i) {
                    const std::size_t c = src.at(i, j, k);
                    const double u = src.v[c];
                    const int idx[3] = {i, j, k};
                    const int n[3] = {a.nx, a.ny, a.nz};
                    double flux = 0.0;
                    for (int ax = 0; ax < 3; ++ax) {
                      // Faces with no neighbour carry no flux (Neumann), so the sum is kept.
                      if (idx[ax] > 0) {
                        const double d = double(src.v[c - step[ax]]) - u;
                        const double s = d * grad_scale[ax];
                        flux += w[ax] * std::exp(-s * s * inv_k2) * d;
                      }
                      if (idx[ax] + 1 < n[ax]) {
                        const double d = double(src.v[c + step[ax]]) - u;
                        const double s = d * grad_scale[ax];
                        flux += w[ax] * std::exp(-s * s * inv_k2) * d;
                      }
                    }
                    dst.v[c] = float(u + lambda * flux);
                  }
              });
  }
  return fromDense(options.iterations % 2 == 0 ? a : b, density, options.parallelism);
}

openvdb::FloatGrid::Ptr gaussianFilter(const openvdb::FloatGrid& density,
                                       const GaussianFilterOptions& options, Progress* progress) {
  options.validate();
  ProgressStage stage(progress, "gaussian filter");
  DenseBox a = toDense(density, "gaussian filter", options.parallelism, 2);
  DenseBox b = a;
  const openvdb::Vec3d h = spacingOf(density);
  const int n[3] = {a.nx, a.ny, a.nz};
  const std::size_t step[3] = {1, std::size_t(a.nx), std::size_t(a.nx) * a.ny};
  DenseBox* src = &a;
  DenseBox* dst = &b;
  for (int ax = 0; ax < 3; ++ax) {
    const std::vector<double> kern = gaussianKernelOnAxis(options.sigma / h[ax], n[ax]);
    const int r = int(kern.size() / 2);
    forSlices(a.nz, options.parallelism, progress, ax / 3.0, 1.0 / 3.0, [&](int k) {
      for (int j = 0; j < a.ny; ++j)
        for (int i = 0; i < a.nx; ++i) {
          const int idx[3] = {i, j, k};
          const std::size_t c = src->at(i, j, k);
          double s = 0.0;
          for (int d = -r; d <= r; ++d) {
            const int q = std::clamp(idx[ax] + d, 0, n[ax] - 1);  // repeat the edge sample
            s += kern[d + r] * src->v[c + (std::ptrdiff_t(q) - idx[ax]) * std::ptrdiff_t(step[ax])];
          }
          dst->v[c] = float(s);
        }
    });
    std::swap(src, dst);
  }
  return fromDense(*src, density, options.parallelism);
}

openvdb::FloatGrid::Ptr downsampleInPlane(const openvdb::FloatGrid& density, const DownsampleOptions& options,
                                          Progress* progress) {
  options.validate();
  const int factor = options.factor;
  const Parallelism& parallelism = options.parallelism;
  ProgressStage stage(progress, "in-plane downsampling");
  const openvdb::CoordBBox in = activeBox(density, "in-plane downsampling");
  auto floorDiv = [factor](int v) { return v >= 0 ? v / factor : -((-v + factor - 1) / factor); };
  const openvdb::Coord lo(floorDiv(in.min().x()), floorDiv(in.min().y()), in.min().z());
  const openvdb::Coord hi(floorDiv(in.max().x()), floorDiv(in.max().y()), in.max().z());
  DenseBox out;
  out.box = openvdb::CoordBBox(lo, hi);
  out.nx = hi.x() - lo.x() + 1;
  out.ny = hi.y() - lo.y() + 1;
  out.nz = hi.z() - lo.z() + 1;
  checkDenseCopies(out.box, 1, "in-plane downsampling");
  out.v.resize(std::size_t(out.nx) * out.ny * out.nz);
  const double inv = 1.0 / (double(factor) * factor);
  forSlices(out.nz, parallelism, progress, 0.0, 1.0, [&](int k) {
    auto acc = density.getConstAccessor();
    for (int J = 0; J < out.ny; ++J)
      for (int I = 0; I < out.nx; ++I) {
        double s = 0.0;
        const int i0 = (lo.x() + I) * factor, j0 = (lo.y() + J) * factor;
        for (int dj = 0; dj < factor; ++dj)
          for (int di = 0; di < factor; ++di) s += acc.getValue(openvdb::Coord(i0 + di, j0 + dj, lo.z() + k));
        out.v[out.at(I, J, k)] = float(s * inv);
      }
  });
  // world = old(factor * I + (factor - 1) / 2): translate, then scale, on the index side.
  openvdb::math::Transform::Ptr xf = density.transform().copy();
  xf->preTranslate(openvdb::Vec3d(0.5 * (factor - 1), 0.5 * (factor - 1), 0.0));
  xf->preScale(openvdb::Vec3d(factor, factor, 1.0));
  auto like = openvdb::FloatGrid::create(density.background());
  like->setTransform(xf);
  like->setName(density.getName());
  like->setGridClass(density.getGridClass());
  return fromDense(out, *like, parallelism);
}

openvdb::FloatGrid::Ptr quantizeIntensity(const openvdb::FloatGrid& density, const QuantizeOptions& options,
                                          Progress* progress) {
  options.validate();
  ProgressStage stage(progress, "intensity quantisation");
  double lo = options.lo, hi = options.hi;
  if (!(hi > lo)) {
    activeBox(density, "intensity quantisation");
    const auto mm = openvdb::tools::minMax(density.tree(), /*threaded=*/false);
    lo = mm.min();
    hi = mm.max();
  }
  const double levels = std::ldexp(1.0, options.bits) - 1.0;
  const double step = hi > lo ? (hi - lo) / levels : 1.0;
  auto out = density.deepCopy();
  const float bg = density.background();
  openvdb::tree::LeafManager<openvdb::FloatTree> leaves(out->tree());
  runWithThreads(options.parallelism, [&] {
    leaves.foreach ([&](openvdb::FloatTree::LeafNodeType& leaf, std::size_t) {
      for (auto it = leaf.beginValueOn(); it; ++it) {
        const double q = std::round((std::clamp(double(*it), lo, hi) - lo) / step);
        const float v = float(lo + q * step);
        if (v > bg)
          it.setValue(v);
        else
          leaf.setValueOff(it.pos(), bg);
      }
    });
    // Active tiles (a constant region of a large grid) are quantised as one value.
    for (auto it = out->tree().beginValueOn(); it; ++it) {
      if (it.isVoxelValue()) continue;
      const double q = std::round((std::clamp(double(*it), lo, hi) - lo) / step);
      const float v = float(lo + q * step);
      if (v > bg)
        it.setValue(v);
      else
        it.setValueOff();
    }
  });
  reportOrThrow(progress, 1.0);
  return out;
}

bool CtFilterOptions::empty() const { return !downsample && !quantize && !median && !diffusion && !gaussian; }

void CtFilterOptions::validate() const {
  if (downsample) downsample->validate();
  if (quantize) quantize->validate();
  if (median) median->validate();
  if (diffusion) diffusion->validate();
  if (gaussian) gaussian->validate();
}

nlohmann::json CtFilterOptions::toJson() const {
  nlohmann::json steps = nlohmann::json::array();
  if (downsample) steps.push_back({{"downsample", downsample->factor}});
  if (quantize) steps.push_back({{"bits", quantize->bits}});
  if (median) steps.push_back({{"median", median->radius}});
  if (diffusion) steps.push_back({{"diffusion", diffusion->iterations}, {"kappa", diffusion->kappa}});
  if (gaussian) steps.push_back({{"gaussian", gaussian->sigma}});
  return steps;
}

openvdb::FloatGrid::Ptr filterCtVolume(const openvdb::FloatGrid& density, const CtFilterOptions& options,
                                       Progress* progress) {
  options.validate();
  // Each step reads the previous result; the first reads the input.
  openvdb::FloatGrid::Ptr grid;
  auto input = [&]() -> const openvdb::FloatGrid& { return grid ? *grid : density; };
  auto with = [&](auto step) {
    step.parallelism = options.parallelism;
    return step;
  };
  if (options.downsample) grid = downsampleInPlane(input(), with(*options.downsample), progress);
  if (options.quantize) grid = quantizeIntensity(input(), with(*options.quantize), progress);
  if (options.median) grid = medianFilterSlices(input(), with(*options.median), progress);
  if (options.diffusion) grid = anisotropicDiffusion(input(), with(*options.diffusion), progress);
  if (options.gaussian) grid = gaussianFilter(input(), with(*options.gaussian), progress);
  return grid ? grid : density.deepCopy();
}

}  // namespace vdbscan
