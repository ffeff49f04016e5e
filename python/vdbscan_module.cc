// The `vdbscan` Python module (docs/python.md): a thin pybind11 layer over the library's entry
// points. Meshes and volumes cross as NumPy arrays, options as keyword arguments with the C++
// defaults, summaries as dicts (filled in place when `summary=` is given), the library's
// errors as Python exceptions. Long calls release the GIL, report to `progress=` and stop on
// Ctrl-C through the library's Progress.
#include <dlfcn.h>
#include <openvdb/tools/Dense.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <boost/python/object.hpp>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "vdbscan/calib/calibrate.h"
#include "vdbscan/carve/visual_hull.h"
#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/ct/filters.h"
#include "vdbscan/ct/threshold.h"
#include "vdbscan/fusion/fusion.h"
#include "vdbscan/fusion/fusion_workspace.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/inspect/icp.h"
#include "vdbscan/inspect/inspection.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/laser_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/opencv_calibration.h"
#include "vdbscan/io/range_io.h"
#include "vdbscan/io/volume_io.h"
#include "vdbscan/laser/laser_board.h"
#include "vdbscan/mesh/dual_marching_cubes.h"
#include "vdbscan/multiview/measure_marks.h"
#include "vdbscan/plan/plan.h"
#include "vdbscan/synth/board_scans.h"
#include "vdbscan/synth/range.h"
#include "vdbscan/synth/scenes.h"
#include "vdbscan/synth/turntable.h"
#include "vdbscan/turntable/reconstruct.h"
#include "vdbscan/turntable/segmentation.h"
#include "vdbscan/turntable/silhouettes.h"

namespace py = pybind11;
using namespace vdbscan;

namespace {

// ---- exceptions ---------------------------------------------------------------------------

// Leaked on purpose: exception classes live as long as the interpreter.
PyObject* g_error = nullptr;
PyObject* g_input_error = nullptr;
PyObject* g_io_error = nullptr;
PyObject* g_cancelled = nullptr;

PyObject* newException(py::module_& m, const char* name, py::object bases) {
  const std::string full = std::string("vdbscan.") + name;
  PyObject* cls = PyErr_NewException(full.c_str(), bases.ptr(), nullptr);
  if (!cls) throw py::error_already_set();
  m.attr(name) = py::handle(cls);
  return cls;
}

// ---- summaries ----------------------------------------------------------------------------

py::object jsonToPy(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(
      j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
}

void fillSummary(const py::object& summary, const nlohmann::json& j) {
  if (summary.is_none()) return;
  if (!py::isinstance<py::dict>(summary)) throw InputError("summary: must be a dict (or None)");
  summary.cast<py::dict>().attr("update")(jsonToPy(j));
}

// ---- progress, cancellation and Ctrl-C ----------------------------------------------------

class PyProgress : public Progress {
 public:
  explicit PyProgress(py::object callback) : callback_(std::move(callback)) {}
  ~PyProgress() override {
    py::gil_scoped_acquire gil;
    callback_ = py::object();
    error_ = nullptr;
  }
  void begin(const std::string& stage) override {
    std::lock_guard<std::mutex> lock(mutex_);
    stage_ = stage;
  }
  bool update(double fraction) override {
    if (cancelRequested()) return false;
    if (!callback_) return true;
    std::lock_guard<std::mutex> lock(mutex_);
    if (cancelRequested()) return false;
    py::gil_scoped_acquire gil;
    try {
      py::object r = callback_(stage_, fraction);
      if (!r.is_none() && !r.cast<bool>()) requestCancel();
    } catch (py::error_already_set&) {
      error_ = std::current_exception();
      requestCancel();
    }
    return !cancelRequested();
  }
  std::exception_ptr error() const { return error_; }

 private:
  py::object callback_;
  std::mutex mutex_;
  std::string stage_;
  std::exception_ptr error_;
};

std::atomic<Progress*> g_running{nullptr};
std::atomic<bool> g_interrupted{false};

extern "C" void onSigint(int) {
  g_interrupted.store(true);
  if (Progress* p = g_running.load()) p->requestCancel();
}

// Ctrl-C during a call: Python's own handler only runs between bytecodes, i.e. after the call;
// ours cancels the library's work at its next progress check. Restored afterwards.
class SigintGuard {
 public:
  explicit SigintGuard(Progress* p) {
    g_interrupted.store(false);
    g_running.store(p);
    struct sigaction sa;
    std::memset(&sa, 0, sizeof(sa));
    sa.sa_handler = onSigint;
    sigemptyset(&sa.sa_mask);
    installed_ = sigaction(SIGINT, &sa, &previous_) == 0;
  }
  ~SigintGuard() {
    if (installed_) sigaction(SIGINT, &previous_, nullptr);
    g_running.store(nullptr);
  }

 private:
  struct sigaction previous_;
  bool installed_ = false;
};

/// Runs `f(progress)` without the GIL. Cancellation becomes KeyboardInterrupt (Ctrl-C), the
/// progress callable's own exception, or vdbscan.Cancelled (the callable returned False).
template <typename F>
auto runLong(const py::object& callback, F&& f) {
  if (!callback.is_none() && !PyCallable_Check(callback.ptr()))
    throw InputError("progress: must be a callable progress(stage, fraction) (or None)");
  PyProgress progress(callback.is_none() ? py::object() : callback);
  SigintGuard guard(&progress);
  try {
    py::gil_scoped_release release;
    return f(&progress);
  } catch (const Cancelled&) {
    if (progress.error()) std::rethrow_exception(progress.error());
    if (g_interrupted.load()) {
      PyErr_SetNone(PyExc_KeyboardInterrupt);
      throw py::error_already_set();
    }
    throw;
  }
}

// ---- NumPy arrays -------------------------------------------------------------------------

template <typename T>
struct DtypeName;
template <>
struct DtypeName<double> {
  static constexpr const char* name = "float64";
};
template <>
struct DtypeName<float> {
  static constexpr const char* name = "float32";
};
template <>
struct DtypeName<std::int32_t> {
  static constexpr const char* name = "int32";
};
template <>
struct DtypeName<std::uint8_t> {
  static constexpr const char* name = "uint8";
};

/// NumPy's spelling of a shape: (3,) or (2, 3).
std::string shapeText(const py::array& a) {
  std::string shape = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) shape += (d ? ", " : "") + std::to_string(a.shape(d));
  return shape + (a.ndim() == 1 ? ",)" : ")");
}

/// `obj` as a C-contiguous array of T with `cols` columns (0: one-dimensional); InputError
/// naming `what` otherwise. No conversion: a wrong dtype is the caller's mistake to see.
template <typename T>
py::array checkArray(const py::handle& obj, const std::string& what, int cols) {
  if (!py::isinstance<py::array>(obj)) throw InputError(what + ": must be a NumPy array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  const py::dtype want = py::dtype::of<T>();
  if (a.dtype().kind() != want.kind() || a.dtype().itemsize() != want.itemsize())
    throw InputError(what + ": dtype must be " + DtypeName<T>::name + ", got " +
                     std::string(py::str(a.dtype())));
  if (cols == 0 ? a.ndim() != 1 : (a.ndim() != 2 || a.shape(1) != cols))
    throw InputError(what + ": shape must be " + (cols == 0 ? "(N,)" : "(N, " + std::to_string(cols) + ")") +
                     ", got " + shapeText(a));
  if (!(a.flags() & py::array::c_style))
    throw InputError(what + ": array is not C-contiguous (use numpy.ascontiguousarray)");
  return a;
}

template <typename V, typename T, int C>
std::vector<V> rowsFrom(const py::handle& obj, const std::string& what) {
  py::array a = checkArray<T>(obj, what, C);
  std::vector<V> out(static_cast<std::size_t>(a.shape(0)));
  const T* p = static_cast<const T*>(a.data());
  for (std::size_t i = 0; i < out.size(); ++i)
    for (int c = 0; c < C; ++c) out[i][c] = p[i * C + c];
  return out;
}

template <typename T, typename V, int C>
py::array_t<T> rowsTo(const std::vector<V>& rows) {
  py::array_t<T> a({static_cast<py::ssize_t>(rows.size()), static_cast<py::ssize_t>(C)});
  T* p = a.mutable_data();
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int c = 0; c < C; ++c) p[i * C + c] = rows[i][c];
  return a;
}

std::vector<std::int32_t> labelsFrom(const py::handle& obj, const std::string& what) {
  py::array a = checkArray<std::int32_t>(obj, what, 0);
  const auto* p = static_cast<const std::int32_t*>(a.data());
  return std::vector<std::int32_t>(p, p + a.shape(0));
}

openvdb::Vec3d vec3(const std::vector<double>& v, const std::string& what) {
  if (v.size() != 3) throw InputError(what + ": must have 3 values, got " + std::to_string(v.size()));
  return openvdb::Vec3d(v[0], v[1], v[2]);
}

Eigen::Affine3d affineFrom(const py::handle& obj, const std::string& what) {
  if (py::isinstance<py::array>(obj)) {
    py::array shaped = py::reinterpret_borrow<py::array>(obj);
    if (shaped.ndim() != 2 || shaped.shape(0) != 4 || shaped.shape(1) != 4)
      throw InputError(what + ": shape must be (4, 4), got " + shapeText(shaped));
  }
  py::array a = checkArray<double>(obj, what, 4);
  const double* p = static_cast<const double*>(a.data());
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = p[r * 4 + c];
  Eigen::Affine3d t;
  t.matrix() = m;
  return t;
}

py::array_t<double> affineTo(const Eigen::Affine3d& t) {
  py::array_t<double> a({4, 4});
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.mutable_at(r, c) = t.matrix()(r, c);
  return a;
}

/// A camera as a dict: K (3x3), distortion [k1, k2, p1, p2, k3] (OpenCV's order), width,
/// height, cam_from_world (4x4) and name.
py::dict cameraToPy(const Camera& c) {
  py::array_t<double> K({3, 3});
  for (int r = 0; r < 3; ++r)
    for (int col = 0; col < 3; ++col) K.mutable_at(r, col) = c.K()(r, col);
  const Distortion& d = c.distortion();
  py::dict out;
  out["K"] = K;
  out["distortion"] = std::vector<double>{d.k1, d.k2, d.p1, d.p2, d.k3};
  out["width"] = c.width();
  out["height"] = c.height();
  out["cam_from_world"] = affineTo(Eigen::Affine3d(c.camFromWorld().matrix()));
  out["name"] = c.name();
  return out;
}

// ---- zero-copy views of a Mesh's arrays ---------------------------------------------------

static_assert(sizeof(Eigen::Vector3d) == 3 * sizeof(double) && sizeof(Eigen::Vector3f) == 3 * sizeof(float) &&
                  sizeof(Eigen::Vector3i) == 3 * sizeof(int) && sizeof(Eigen::Vector4i) == 4 * sizeof(int) &&
                  sizeof(Color) == 3 && sizeof(int) == sizeof(std::int32_t),
              "a Mesh's rows are packed: its vectors are N x C arrays");

/// NumPy arrays alive that view each Mesh's storage (touched with the GIL held only). Like
/// bytearray's buffer exports: a mesh with live views cannot be resized (setters, triangulate),
/// which would free the memory under them.
std::unordered_map<const Mesh*, int>& meshExports() {
  static auto* exports = new std::unordered_map<const Mesh*, int>();  // leaked: lives with the interpreter
  return *exports;
}

struct MeshExport {
  py::object owner;  ///< the Python Mesh: alive while a view is
  const Mesh* mesh;
};

/// `rows` rows of `cols` values of T at `data`, a view into the Mesh `owner` (no copy), kept
/// alive by the view; read-only when `writeable` is false.
template <typename T>
py::array meshView(const py::object& owner, const void* data, std::size_t rows, int cols, bool writeable) {
  const auto shape = std::vector<py::ssize_t>{py::ssize_t(rows), cols};
  if (rows == 0) return py::array_t<T>(shape);  // nothing to share (and no storage to point at)
  const Mesh* mesh = owner.cast<const Mesh*>();
  auto* token = new MeshExport{owner, mesh};
  py::capsule base(token, [](void* p) {
    auto* t = static_cast<MeshExport*>(p);
    auto& exports = meshExports();
    if (--exports[t->mesh] == 0) exports.erase(t->mesh);
    delete t;
  });
  ++meshExports()[mesh];
  const auto strides = std::vector<py::ssize_t>{py::ssize_t(cols * sizeof(T)), py::ssize_t(sizeof(T))};
  py::array a(py::dtype::of<T>(), shape, strides, data, base);
  if (!writeable) a.attr("setflags")(py::arg("write") = false);
  return a;
}

template <typename T>
py::array labelView(const py::object& owner, const std::vector<T>& v) {
  py::array a = meshView<T>(owner, v.data(), v.size(), 1, true);
  return a.attr("reshape")(py::ssize_t(v.size()));
}

/// A read-only 1-D view of `v`, a vector of the immutable object `owner` (which it holds).
template <typename T>
py::array vectorView(const py::object& owner, const std::vector<T>& v) {
  if (v.empty()) return py::array_t<T>(0);
  py::array a(py::dtype::of<T>(), {py::ssize_t(v.size())}, {py::ssize_t(sizeof(T))}, v.data(), owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

/// Refuses to resize a mesh that NumPy arrays still view (BufferError, as bytearray does).
void checkResizable(const Mesh& mesh) {
  const auto it = meshExports().find(&mesh);
  if (it == meshExports().end()) return;
  throw py::buffer_error("Mesh: " + std::to_string(it->second) +
                         " NumPy array(s) still view its data; delete them or take copies (numpy.array(a)) "
                         "before replacing its arrays or triangulating it");
}

/// Rows of points as an N x 3 float64 array.
py::array_t<double> pointsTo(const std::vector<Eigen::Vector3d>& points) {
  return rowsTo<double, Eigen::Vector3d, 3>(points);
}

/// An 8-bit cv::Mat (1 or 3 channels) as an H x W (x 3) uint8 array viewing the Mat's pixels
/// (no copy: the array holds a reference of the Mat's shared buffer).
py::array matToNumpy(const cv::Mat& image) {
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw InputError("image: expected 8-bit with 1 or 3 channels");
  auto* owner = new cv::Mat(image.isContinuous() ? image : image.clone());
  py::capsule base(owner, [](void* p) { delete static_cast<cv::Mat*>(p); });
  const auto rows = py::ssize_t(owner->rows), cols = py::ssize_t(owner->cols),
             ch = py::ssize_t(owner->channels());
  std::vector<py::ssize_t> shape{rows, cols}, strides{cols * ch, ch};
  if (ch == 3) {
    shape.push_back(3);
    strides.push_back(1);
  }
  return py::array(py::dtype::of<std::uint8_t>(), shape, strides, owner->data, base);
}

// ---- grids --------------------------------------------------------------------------------

/// A grid of a workspace (or a reader's result). Holds the OpenVDB grid shared, not copied.
struct Grid {
  openvdb::GridBase::Ptr grid;
};

openvdb::CoordBBox bboxFrom(const Grid& g, const py::object& bbox) {
  if (bbox.is_none()) {
    openvdb::CoordBBox b = g.grid->evalActiveVoxelBoundingBox();
    if (b.empty()) throw InputError("grid '" + g.grid->getName() + "' has no active voxel: give bbox=");
    return b;
  }
  auto corners = bbox.cast<std::vector<std::vector<int>>>();
  if (corners.size() != 2 || corners[0].size() != 3 || corners[1].size() != 3)
    throw InputError("bbox: must be ((i0, j0, k0), (i1, j1, k1)), inclusive index corners");
  openvdb::CoordBBox b(openvdb::Coord(corners[0][0], corners[0][1], corners[0][2]),
                       openvdb::Coord(corners[1][0], corners[1][1], corners[1][2]));
  if (b.empty()) throw InputError("bbox: the max corner is below the min corner");
  return b;
}

template <typename GridT, typename T>
py::array denseCopy(const GridT& grid, const openvdb::CoordBBox& b) {
  const openvdb::Coord d = b.dim();
  const double n = double(d.x()) * d.y() * d.z();
  if (n > 4e9) throw InputError("to_numpy: bbox of " + std::to_string(n) + " voxels is too large");
  py::array_t<T> out({py::ssize_t(d.x()), py::ssize_t(d.y()), py::ssize_t(d.z())});
  // LayoutZYX: z fastest, i.e. C order of an array indexed [i, j, k], as pyopenvdb uses.
  openvdb::tools::Dense<T, openvdb::tools::LayoutZYX> dense(b, out.mutable_data());
  {
    py::gil_scoped_release release;
    openvdb::tools::copyToDense(grid, dense);
  }
  return out;
}

py::array gridToNumpy(const Grid& g, const py::object& bbox) {
  const openvdb::CoordBBox b = bboxFrom(g, bbox);
  if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g.grid))
    return denseCopy<openvdb::FloatGrid, float>(*f, b);
  if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(g.grid))
    return denseCopy<openvdb::DoubleGrid, double>(*d, b);
  if (auto i = openvdb::gridPtrCast<openvdb::Int32Grid>(g.grid))
    return denseCopy<openvdb::Int32Grid, std::int32_t>(*i, b);
  if (auto m = openvdb::gridPtrCast<openvdb::BoolGrid>(g.grid)) {
    // Active state, which is what a solid means (its values are not used).
    const openvdb::Coord d = b.dim();
    py::array_t<bool> out({py::ssize_t(d.x()), py::ssize_t(d.y()), py::ssize_t(d.z())});
    bool* p = out.mutable_data();
    auto acc = m->getConstAccessor();
    std::size_t n = 0;
    for (int i = b.min().x(); i <= b.max().x(); ++i)
      for (int j = b.min().y(); j <= b.max().y(); ++j)
        for (int k = b.min().z(); k <= b.max().z(); ++k) p[n++] = acc.isValueOn(openvdb::Coord(i, j, k));
    return out;
  }
  throw InputError("to_numpy: grid '" + g.grid->getName() + "' of type " + g.grid->valueType() +
                   " is not supported (float, double, int32, bool)");
}

/// A checked NumPy volume indexed [i, j, k]: 3-D, float32 or float64, C- or Fortran-contiguous,
/// every sample finite. Holds the array; the samples are read where they are.
struct VolumeView {
  py::array array;
  openvdb::Coord dims;
  bool fortran = false;  ///< x (i) fastest; else C order, z (k) fastest
  bool f32 = false;

  std::size_t count() const { return std::size_t(dims.x()) * dims.y() * dims.z(); }
  /// The samples themselves when they are float32 with x fastest (no copy), else nullptr.
  const float* xFastestFloats() const {
    return f32 && fortran ? static_cast<const float*>(array.data()) : nullptr;
  }
};

VolumeView volumeView(const py::handle& obj, const std::string& what) {
  if (!py::isinstance<py::array>(obj)) throw InputError(what + ": must be a NumPy array");
  VolumeView v;
  v.array = py::reinterpret_borrow<py::array>(obj);
  const py::array& a = v.array;
  if (a.ndim() != 3)
    throw InputError(what + ": must be 3-D, indexed [i, j, k], got " + std::to_string(a.ndim()) + "-D");
  const char kind = a.dtype().kind();
  const auto size = a.dtype().itemsize();
  if (kind != 'f' || (size != 4 && size != 8))
    throw InputError(what + ": dtype must be float32 or float64, got " + std::string(py::str(a.dtype())));
  const bool c = a.flags() & py::array::c_style, f = a.flags() & py::array::f_style;
  if (!c && !f) throw InputError(what + ": array is not contiguous (use numpy.ascontiguousarray)");
  for (int d = 0; d < 3; ++d)
    if (a.shape(d) < 1 || a.shape(d) > (1 << 30)) throw InputError(what + ": empty or too large dimension");
  v.dims = openvdb::Coord(int(a.shape(0)), int(a.shape(1)), int(a.shape(2)));
  // Both flags hold for arrays with at most one dimension above 1: either order reads alike.
  v.fortran = f;
  v.f32 = size == 4;
  // The first sample that is not finite, named by its index (GIL released: a read-only scan).
  std::size_t bad = 0;
  bool found = false;
  {
    py::gil_scoped_release release;
    auto scan = [&](const auto* p) {
      const std::size_t n = v.count();
      for (std::size_t q = 0; q < n; ++q)
        if (!std::isfinite(static_cast<float>(p[q]))) {
          bad = q;
          found = true;
          return;
        }
    };
    if (v.f32)
      scan(static_cast<const float*>(a.data()));
    else
      scan(static_cast<const double*>(a.data()));
  }
  if (found) {
    const std::size_t nx = v.dims.x(), ny = v.dims.y(), nz = v.dims.z();
    const std::size_t i = v.fortran ? bad % nx : bad / (ny * nz);
    const std::size_t j = v.fortran ? bad / nx % ny : bad / nz % ny;
    const std::size_t k = v.fortran ? bad / (nx * ny) : bad % nz;
    throw InputError(what + ": sample (" + std::to_string(i) + ", " + std::to_string(j) + ", " +
                     std::to_string(k) + ") is not finite");
  }
  return v;
}

/// The samples as x-fastest floats: a copy (converted, transposed) of what xFastestFloats()
/// cannot give in place. Call without the GIL.
std::vector<float> xFastestCopy(const VolumeView& v) {
  const std::size_t nx = v.dims.x(), ny = v.dims.y(), nz = v.dims.z();
  std::vector<float> out(v.count());
  auto copy = [&](const auto* p) {
    if (v.fortran) {
      for (std::size_t q = 0; q < out.size(); ++q) out[q] = static_cast<float>(p[q]);
      return;
    }
    for (std::size_t i = 0; i < nx; ++i)
      for (std::size_t j = 0; j < ny; ++j)
        for (std::size_t k = 0; k < nz; ++k)
          out[i + nx * (j + ny * k)] = static_cast<float>(p[k + nz * (j + ny * i)]);
  };
  if (v.f32)
    copy(static_cast<const float*>(v.array.data()));
  else
    copy(static_cast<const double*>(v.array.data()));
  return out;
}

openvdb::math::Transform::Ptr spacingTransform(const std::vector<double>& spacing,
                                               const std::vector<double>& origin) {
  const openvdb::Vec3d s = vec3(spacing, "spacing");
  checkVoxelSpacing(s, "spacing");
  return Workspace::withSpacing(s, vec3(origin, "origin")).transformPtr();
}

Grid gridFromNumpy(const py::handle& array, const std::vector<double>& spacing,
                   const std::vector<double>& origin, float background, const std::string& name) {
  const VolumeView v = volumeView(array, "array");
  auto grid = openvdb::FloatGrid::create(background);
  grid->setTransform(spacingTransform(spacing, origin));
  grid->setName(name);
  const openvdb::CoordBBox box(openvdb::Coord(0), v.dims - openvdb::Coord(1));
  py::gil_scoped_release release;
  // float32 samples are read in place, in either order (openvdb::tools::Dense only reads
  // them here: the const_cast does not lead to a write); float64 ones through a float copy.
  if (v.f32 && !v.fortran) {
    const openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> dense(
        box, const_cast<float*>(static_cast<const float*>(v.array.data())));
    openvdb::tools::copyFromDense(dense, *grid, 0.0f);
  } else if (const float* p = v.xFastestFloats()) {
    const openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, const_cast<float*>(p));
    openvdb::tools::copyFromDense(dense, *grid, 0.0f);
  } else {
    std::vector<float> values = xFastestCopy(v);
    const openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, values.data());
    openvdb::tools::copyFromDense(dense, *grid, 0.0f);
  }
  return Grid{grid};
}

// ---- pyopenvdb: grids shared in memory ----------------------------------------------------

#define VDBSCAN_STRINGIFY2(x) #x
#define VDBSCAN_STRINGIFY(x) VDBSCAN_STRINGIFY2(x)

/// OpenVDB's own glue (openvdb/python/pyopenvdb.h): getGridFromPyObject and
/// getPyObjectFromGrid, defined in Debian's pyopenvdb module (Boost.Python). Looked up in the
/// loaded module by their mangled names for this build's OpenVDB ABI namespace, and only used
/// when pyopenvdb resolves libopenvdb to the very library this module uses: then a grid object
/// is one C++ grid seen from both modules.
struct PyOpenVdbGlue {
  openvdb::GridBase::Ptr (*gridFromObject)(const boost::python::api::object&) = nullptr;
  boost::python::api::object (*objectFromGrid)(const openvdb::GridBase::Ptr&) = nullptr;
};

const PyOpenVdbGlue& pyopenvdbGlue() {
  static PyOpenVdbGlue glue;
  if (glue.gridFromObject) return glue;
  py::module_ mod;
  try {
    mod = py::module_::import("pyopenvdb");
  } catch (py::error_already_set&) {
    throw InputError("pyopenvdb is not importable (Debian: apt-get install python3-openvdb)");
  }
  const std::string file = mod.attr("__file__").cast<std::string>();
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_NOLOAD);
  if (!handle) throw InputError("pyopenvdb: cannot open its module " + file);
  const std::string ns = VDBSCAN_STRINGIFY(OPENVDB_VERSION_NAME);
  const std::string abi = std::to_string(ns.size()) + ns;
  // The libopenvdb pyopenvdb resolves, against ours: one library, or no sharing.
  const std::string initialize = "_ZN7openvdb" + abi + "10initializeEv";
  void* theirs = dlsym(handle, initialize.c_str());
  void (*ours)() = &openvdb::initialize;
  Dl_info a{}, b{};
  if (!theirs || !dladdr(theirs, &a) || !dladdr(reinterpret_cast<void*>(ours), &b) ||
      std::string(a.dli_fname) != std::string(b.dli_fname)) {
    dlclose(handle);
    throw InputError("pyopenvdb (" + file + ") does not use this module's libopenvdb (" +
                     (b.dli_fname ? b.dli_fname : "?") +
                     "): grids cannot be shared in memory; exchange them through a .vdb file");
  }
  void* from = dlsym(handle, ("_ZN9pyopenvdb19getGridFromPyObjectERKN5boost6python3api6objectE"));
  void* to =
      dlsym(handle,
            ("_ZN9pyopenvdb19getPyObjectFromGridERKSt10shared_ptrIN7openvdb" + abi + "8GridBaseEE").c_str());
  if (!from || !to) {
    dlclose(handle);
    throw InputError("pyopenvdb (" + file +
                     ") does not export getGridFromPyObject / getPyObjectFromGrid for "
                     "OpenVDB " +
                     ns + ": grids cannot be shared in memory; exchange them through a .vdb file");
  }
  // The handle stays open: pyopenvdb is imported, it is never unloaded.
  glue.objectFromGrid = reinterpret_cast<decltype(glue.objectFromGrid)>(to);
  glue.gridFromObject = reinterpret_cast<decltype(glue.gridFromObject)>(from);
  return glue;
}

/// The pyopenvdb grid object holding the same C++ grid (no copy).
py::object gridToPyopenvdb(const Grid& g) {
  const PyOpenVdbGlue& glue = pyopenvdbGlue();
  try {
    const boost::python::api::object o = glue.objectFromGrid(g.grid);
    return py::reinterpret_borrow<py::object>(o.ptr());
  } catch (const openvdb::TypeError&) {
    throw InputError("to_pyopenvdb: grid '" + g.grid->getName() + "' of type " + g.grid->valueType() +
                     " has no pyopenvdb class (" +
                     std::string(py::str(py::module_::import("pyopenvdb").attr("GridTypes"))) +
                     "); exchange it through a .vdb file");
  }
}

/// The C++ grid a pyopenvdb grid object holds (no copy: changes show on both sides).
Grid gridFromPyopenvdb(const py::object& obj) {
  const PyOpenVdbGlue& glue = pyopenvdbGlue();
  // Checked here: what pyopenvdb raises for another object is not an openvdb exception.
  const py::object types = py::module_::import("pyopenvdb").attr("GridTypes");
  const py::tuple classes(types);
  const int is_grid = PyObject_IsInstance(obj.ptr(), classes.ptr());
  if (is_grid < 0) throw py::error_already_set();
  if (is_grid == 0)
    throw InputError("from_pyopenvdb: expected a pyopenvdb grid (" + std::string(py::str(types)) + "), got " +
                     std::string(py::str(py::type::of(obj))));
  // Through Boost.Python's inline borrowed-reference constructor: the module links no Boost.Python
  // (pyopenvdb's module brings it), so only header-inline parts of it may be used here.
  const boost::python::api::object o{reinterpret_cast<boost::python::detail::borrowed_reference>(obj.ptr())};
  try {
    openvdb::GridBase::Ptr g = glue.gridFromObject(o);
    if (!g) throw openvdb::TypeError("null grid");
    return Grid{g};
  } catch (const openvdb::TypeError&) {
    throw InputError("from_pyopenvdb: expected a pyopenvdb grid (" +
                     std::string(py::str(py::module_::import("pyopenvdb").attr("GridTypes"))) + "), got " +
                     std::string(py::str(py::type::of(obj))));
  }
}

// ---- options ------------------------------------------------------------------------------

template <typename E>
E enumFrom(const std::string& text) {
  return parseEnum<E>(text);
}

Mesh meshAnyGrid(const Grid& g, const MesherOptions& o, const std::optional<Grid>& colors,
                 const std::optional<Grid>& labels, MesherSummary* s, Progress* p) {
  DualMarchingCubes dmc(o);
  if (colors) {
    auto c = openvdb::gridPtrCast<openvdb::Vec3SGrid>(colors->grid);
    if (!c) throw InputError("color_grid: must be a vec3s grid, got " + colors->grid->valueType());
    dmc.setColorGrid(c);
  }
  if (labels) {
    auto l = openvdb::gridPtrCast<openvdb::Int32Grid>(labels->grid);
    if (!l) throw InputError("label_grid: must be an int32 grid, got " + labels->grid->valueType());
    dmc.setLabelGrid(l);
  }
  if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g.grid)) return dmc.mesh(*f, s, p);
  if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(g.grid)) return dmc.mesh(*d, s, p);
  if (auto b = openvdb::gridPtrCast<openvdb::BoolGrid>(g.grid)) return meshMask(*b, o, s, p);
  if (auto m = openvdb::gridPtrCast<openvdb::MaskGrid>(g.grid)) return meshMask(*m, o, s, p);
  throw InputError("mesh_grid: grid '" + g.grid->getName() + "' of type " + g.grid->valueType() +
                   " cannot be meshed (float, double, bool, mask)");
}

MesherOptions mesherOptions(double iso, bool inside_above, bool triangles, bool sharp, bool normals,
                            int threads) {
  MesherOptions o;
  o.iso = iso;
  o.inside_above = inside_above;
  o.triangles = triangles;
  o.sharp_features = sharp;
  o.normals = normals;
  o.parallelism.threads = threads;
  o.validate();
  return o;
}

Mesh meshFromArrays(const py::object& vertices, const py::object& faces, const py::object& quads,
                    const py::object& normals, const py::object& colors, const py::object& face_labels,
                    const py::object& quad_labels) {
  Mesh m;
  m.vertices = rowsFrom<Eigen::Vector3d, double, 3>(vertices, "vertices");
  if (!faces.is_none()) m.triangles = rowsFrom<Eigen::Vector3i, std::int32_t, 3>(faces, "faces");
  if (!quads.is_none()) m.quads = rowsFrom<Eigen::Vector4i, std::int32_t, 4>(quads, "quads");
  if (!normals.is_none()) m.normals = rowsFrom<Eigen::Vector3f, float, 3>(normals, "normals");
  if (!colors.is_none()) m.colors = rowsFrom<Color, std::uint8_t, 3>(colors, "colors");
  if (!face_labels.is_none()) m.triangle_labels = labelsFrom(face_labels, "face_labels");
  if (!quad_labels.is_none()) m.quad_labels = labelsFrom(quad_labels, "quad_labels");
  m.validate("mesh");
  return m;
}

struct TurntableResult {
  Mesh mesh;
  Workspace workspace;
};

struct FusionOutput {
  Mesh mesh;
  Workspace workspace;
  std::string layout;
};

struct InspectResult {
  Eigen::Affine3d cad_from_reconstruction;
  Mesh cad;
  std::vector<double> signed_distance;
  std::vector<std::int32_t> classes;
};

}  // namespace

PYBIND11_MODULE(vdbscan, m) {
  m.doc() = "vdbscan: volumetric reconstruction on OpenVDB (docs/python.md)";
  initializeOpenVDB();
  m.attr("__version__") = VDBSCAN_VERSION;

  g_error = newException(m, "Error", py::make_tuple(py::handle(PyExc_RuntimeError)));
  g_input_error =
      newException(m, "InputError", py::make_tuple(py::handle(PyExc_ValueError), py::handle(g_error)));
  g_io_error = newException(m, "IoError", py::make_tuple(py::handle(PyExc_OSError), py::handle(g_error)));
  g_cancelled = newException(m, "Cancelled", py::make_tuple(py::handle(g_error)));
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(g_input_error, e.what());
    } catch (const IoError& e) {
      PyErr_SetString(g_io_error, e.what());
    } catch (const Cancelled& e) {
      PyErr_SetString(g_cancelled, e.what());
    } catch (const Error& e) {
      PyErr_SetString(g_error, e.what());
    } catch (const openvdb::Exception& e) {
      PyErr_SetString(g_error, e.what());
    }
  });

  // ---- Mesh ----
  py::class_<Mesh>(m, "Mesh", "Vertices, triangles and/or quads, optional normals, colours and face labels.")
      .def(py::init(&meshFromArrays), py::arg("vertices"), py::arg("faces") = py::none(),
           py::arg("quads") = py::none(), py::arg("normals") = py::none(), py::arg("colors") = py::none(),
           py::arg("face_labels") = py::none(), py::arg("quad_labels") = py::none())
      .def_property(
          "vertices",
          [](const py::object& self) {
            const Mesh& s = self.cast<const Mesh&>();
            return meshView<double>(self, s.vertices.data(), s.vertices.size(), 3, true);
          },
          [](Mesh& s, const py::object& a) {
            checkResizable(s);
            s.vertices = rowsFrom<Eigen::Vector3d, double, 3>(a, "vertices");
          },
          "N x 3 float64, world units (a view: writes change the mesh)")
      .def_property(
          "faces",
          [](const py::object& self) {
            const Mesh& s = self.cast<const Mesh&>();
            return meshView<std::int32_t>(self, s.triangles.data(), s.triangles.size(), 3, false);
          },
          [](Mesh& s, const py::object& a) {
            checkResizable(s);
            s.triangles = rowsFrom<Eigen::Vector3i, std::int32_t, 3>(a, "faces");
          },
          "M x 3 int32 triangles (a read-only view; assign to replace)")
      .def_property(
          "quads",
          [](const py::object& self) {
            const Mesh& s = self.cast<const Mesh&>();
            return meshView<std::int32_t>(self, s.quads.data(), s.quads.size(), 4, false);
          },
          [](Mesh& s, const py::object& a) {
            checkResizable(s);
            s.quads = rowsFrom<Eigen::Vector4i, std::int32_t, 4>(a, "quads");
          },
          "K x 4 int32 quads (a read-only view; assign to replace)")
      .def_property(
          "normals",
          [](const py::object& self) {
            const Mesh& s = self.cast<const Mesh&>();
            return meshView<float>(self, s.normals.data(), s.normals.size(), 3, true);
          },
          [](Mesh& s, const py::object& a) {
            checkResizable(s);
            s.normals = rowsFrom<Eigen::Vector3f, float, 3>(a, "normals");
          },
          "N x 3 float32 or 0 x 3 (a view)")
      .def_property(
          "colors",
          [](const py::object& self) {
            const Mesh& s = self.cast<const Mesh&>();
            return meshView<std::uint8_t>(self, s.colors.data(), s.colors.size(), 3, true);
          },
          [](Mesh& s, const py::object& a) {
            checkResizable(s);
            s.colors = rowsFrom<Color, std::uint8_t, 3>(a, "colors");
          },
          "N x 3 uint8 or 0 x 3 (a view)")
      .def_property(
          "face_labels",
          [](const py::object& self) { return labelView(self, self.cast<const Mesh&>().triangle_labels); },
          [](Mesh& s, const py::object& a) {
            checkResizable(s);
            s.triangle_labels = labelsFrom(a, "face_labels");
          },
          "per-triangle int32 labels or empty (a view)")
      .def_property(
          "quad_labels",
          [](const py::object& self) { return labelView(self, self.cast<const Mesh&>().quad_labels); },
          [](Mesh& s, const py::object& a) {
            checkResizable(s);
            s.quad_labels = labelsFrom(a, "quad_labels");
          },
          "per-quad int32 labels or empty (a view)")
      .def(
          "triangulate",
          [](Mesh& s) {
            checkResizable(s);
            s.validate("mesh");  // its arrays may have been replaced one by one since
            s.triangulate();
          },
          "Splits every quad into two triangles (shorter diagonal).")
      .def("validate", &Mesh::validate, py::arg("what") = "mesh", "Raises InputError when inconsistent.")
      .def("face_count", &Mesh::faceCount)
      .def("bounds",
           [](const Mesh& s) {
             const auto b = s.bounds();
             return py::make_tuple(rowsTo<double, Eigen::Vector3d, 3>({b.min()}).attr("ravel")(),
                                   rowsTo<double, Eigen::Vector3d, 3>({b.max()}).attr("ravel")());
           })
      .def("__repr__", [](const Mesh& s) {
        return "<vdbscan.Mesh " + std::to_string(s.vertices.size()) + " vertices, " +
               std::to_string(s.triangles.size()) + " triangles, " + std::to_string(s.quads.size()) +
               " quads>";
      });

  m.def("read_mesh", &readMesh, py::arg("path"), py::call_guard<py::gil_scoped_release>(),
        "Reads a PLY, OBJ, STL or OFF mesh.");
  m.def(
      "write_mesh",
      [](const Mesh& mesh, const std::string& path, bool double_precision, bool normals, bool colors,
         bool labels) {
        mesh.validate("mesh");
        MeshWriteOptions o;
        o.double_precision = double_precision;
        o.normals = normals;
        o.colors = colors;
        o.labels = labels;
        py::gil_scoped_release release;
        writeMesh(path, mesh, o);
      },
      py::arg("mesh"), py::arg("path"), py::arg("double_precision") = false, py::arg("normals") = true,
      py::arg("colors") = true, py::arg("labels") = true, "Writes a mesh by extension, atomically.");

  // ---- grids and workspaces ----
  py::class_<Grid>(m, "Grid", "An OpenVDB grid (shared with its workspace, not copied).")
      .def_static("from_numpy", &gridFromNumpy, py::arg("array"),
                  py::arg("spacing") = std::vector<double>{1, 1, 1},
                  py::arg("origin") = std::vector<double>{0, 0, 0}, py::arg("background") = 0.0f,
                  py::arg("name") = "density",
                  "A float grid from a 3-D float array indexed [i, j, k]; sample (0,0,0) at `origin`.")
      .def("to_numpy", &gridToNumpy, py::arg("bbox") = py::none(),
           "Dense copy of the inclusive index box ((i0,j0,k0),(i1,j1,k1)), default the active bounding box; "
           "indexed [i - i0, j - j0, k - k0]. Bool grids give their active state.")
      .def("to_pyopenvdb", &gridToPyopenvdb,
           "The same grid as a pyopenvdb grid object (Debian's python3-openvdb), shared in memory, not "
           "copied: FloatGrid, BoolGrid and Vec3SGrid (the types Debian's pyopenvdb wraps).")
      .def_static("from_pyopenvdb", &gridFromPyopenvdb, py::arg("grid"),
                  "The C++ grid a pyopenvdb grid object holds, shared in memory, not copied.")
      .def_property_readonly("name", [](const Grid& g) { return g.grid->getName(); })
      .def_property_readonly("type", [](const Grid& g) { return g.grid->valueType(); })
      .def_property_readonly("voxel_size",
                             [](const Grid& g) {
                               const auto v = g.grid->voxelSize();
                               return py::make_tuple(v.x(), v.y(), v.z());
                             })
      .def_property_readonly("active_voxel_count", [](const Grid& g) { return g.grid->activeVoxelCount(); })
      .def_property_readonly("bbox",
                             [](const Grid& g) {
                               const auto b = g.grid->evalActiveVoxelBoundingBox();
                               return py::make_tuple(py::make_tuple(b.min().x(), b.min().y(), b.min().z()),
                                                     py::make_tuple(b.max().x(), b.max().y(), b.max().z()));
                             })
      .def("index_to_world",
           [](const Grid& g, const std::vector<double>& ijk) {
             const auto w = g.grid->transform().indexToWorld(vec3(ijk, "ijk"));
             return py::make_tuple(w.x(), w.y(), w.z());
           })
      .def("__repr__", [](const Grid& g) {
        return "<vdbscan.Grid '" + g.grid->getName() + "' " + g.grid->valueType() + ", " +
               std::to_string(g.grid->activeVoxelCount()) + " active voxels>";
      });

  py::class_<Workspace>(m, "Workspace", "Named grids sharing one transform, saved as one .vdb file.")
      .def(py::init([](double voxel_size, const std::vector<double>& origin) {
             checkVoxelSpacing(openvdb::Vec3d(voxel_size), "voxel_size");
             return Workspace(voxel_size, vec3(origin, "origin"));
           }),
           py::arg("voxel_size") = 1.0, py::arg("origin") = std::vector<double>{0, 0, 0})
      .def_static(
          "load",
          [](const std::string& path) {
            py::gil_scoped_release release;
            return Workspace::load(path);
          },
          py::arg("path"))
      .def(
          "save",
          [](const Workspace& w, const std::string& path) {
            py::gil_scoped_release release;
            w.save(path);
          },
          py::arg("path"))
      .def("names", &Workspace::names)
      .def("__contains__", &Workspace::has)
      .def("__getitem__", [](const Workspace& w, const std::string& name) { return Grid{w.base(name)}; })
      .def(
          "insert", [](Workspace& w, const std::string& name, const Grid& g) { w.insert(name, g.grid); },
          py::arg("name"), py::arg("grid"), "Adds or replaces; the grid's transform must be the workspace's.")
      .def("remove", &Workspace::remove)
      .def_property_readonly("voxel_size",
                             [](const Workspace& w) {
                               const auto v = w.voxelSize();
                               return py::make_tuple(v.x(), v.y(), v.z());
                             })
      .def_property_readonly("meta", [](const Workspace& w) { return w.allMeta(); })
      .def("set_meta", &Workspace::setMeta);

  // ---- the mesher ----
  m.def(
      "mesh_volume",
      [](const py::object& volume, double iso, const std::vector<double>& spacing,
         const std::vector<double>& origin, bool inside_above, bool triangles, bool sharp_features,
         bool normals, int threads, const py::object& summary, const py::object& progress) {
        const MesherOptions o = mesherOptions(iso, inside_above, triangles, sharp_features, normals, threads);
        const VolumeView v = volumeView(volume, "volume");
        auto transform = spacingTransform(spacing, origin);
        // Outside by one unit beyond the iso value: material reaching the array's edge is closed.
        const float background = static_cast<float>(inside_above ? iso - 1.0 : iso + 1.0);
        MesherSummary s;
        Mesh mesh = runLong(progress, [&](Progress* p) {
          // float32 in Fortran order is what the library reads: no copy.
          std::vector<float> copy;
          const float* samples = v.xFastestFloats();
          if (!samples) {
            copy = xFastestCopy(v);
            samples = copy.data();
          }
          auto grid = denseToSparseForMeshing(samples, v.dims, background, o);
          grid->setTransform(transform);
          return meshGrid(*grid, o, &s, p);
        });
        fillSummary(summary, s.toJson());
        return mesh;
      },
      py::arg("volume"), py::arg("iso") = 0.0, py::arg("spacing") = std::vector<double>{1, 1, 1},
      py::arg("origin") = std::vector<double>{0, 0, 0}, py::arg("inside_above") = false,
      py::arg("triangles") = false, py::arg("sharp_features") = false, py::arg("normals") = true,
      py::arg("threads") = 0, py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "Dual marching cubes of a 3-D float array indexed [i, j, k]; sample (i,j,k) at origin + (i,j,k) * "
      "spacing.");

  m.def(
      "mesh_grid",
      [](const Grid& grid, double iso, bool inside_above, bool triangles, bool sharp_features, bool normals,
         std::optional<Grid> color_grid, std::optional<Grid> label_grid, int threads,
         const py::object& summary, const py::object& progress) {
        const MesherOptions o = mesherOptions(iso, inside_above, triangles, sharp_features, normals, threads);
        MesherSummary s;
        Mesh mesh = runLong(progress,
                            [&](Progress* p) { return meshAnyGrid(grid, o, color_grid, label_grid, &s, p); });
        fillSummary(summary, s.toJson());
        return mesh;
      },
      py::arg("grid"), py::arg("iso") = 0.0, py::arg("inside_above") = false, py::arg("triangles") = false,
      py::arg("sharp_features") = false, py::arg("normals") = true, py::arg("color_grid") = py::none(),
      py::arg("label_grid") = py::none(), py::arg("threads") = 0, py::arg("summary") = py::none(),
      py::arg("progress") = py::none(),
      "Dual marching cubes of a float/double grid, or of the active voxels of a bool/mask grid (a solid).");

  // ---- CT ----
  m.def(
      "read_volume",
      [](const std::string& path, const std::string& format, const std::optional<std::vector<int>>& raw_dims,
         const std::optional<std::string>& raw_type, const std::optional<std::vector<double>>& spacing,
         const std::optional<std::vector<double>>& origin, std::size_t header_bytes,
         const std::optional<double>& background, const py::object& summary, const py::object& progress) {
        VolumeReadOptions o;
        o.format = enumFrom<VolumeFormat>(format);
        if (raw_dims) {
          if (raw_dims->size() != 3) throw InputError("raw_dims: must have 3 values (X, Y, Z)");
          o.raw.dims = openvdb::Coord((*raw_dims)[0], (*raw_dims)[1], (*raw_dims)[2]);
        }
        if (raw_type) o.raw.setType(*raw_type);
        if (spacing) o.raw.spacing = vec3(*spacing, "spacing");
        if (origin) o.raw.origin = vec3(*origin, "origin");
        o.raw.header_bytes = header_bytes;
        o.background = background;
        o.validate();
        VolumeSummary s;
        auto grid = runLong(progress, [&](Progress* p) { return readVolume(path, o, &s, p); });
        fillSummary(summary, s.toJson());
        return Grid{grid};
      },
      py::arg("path"), py::arg("format") = "auto", py::arg("raw_dims") = py::none(),
      py::arg("raw_type") = py::none(), py::arg("spacing") = py::none(), py::arg("origin") = py::none(),
      py::arg("header_bytes") = 0, py::arg("background") = py::none(), py::arg("summary") = py::none(),
      py::arg("progress") = py::none(),
      "Reads a CT volume (raw, raw stack, NRRD, DICOM, image stack) as a float grid 'density'.");

  m.def(
      "threshold",
      [](const Grid& grid, const std::string& method, const std::optional<double>& reference_volume, int bins,
         int threads) {
        auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(grid.grid);
        if (!f) throw InputError("threshold: grid must be a float grid, got " + grid.grid->valueType());
        ThresholdOptions t;
        t.setMethodOrValue(method);
        t.reference_volume = reference_volume;
        t.validate();
        HistogramOptions h;
        h.bins = bins;
        h.parallelism.threads = threads;
        h.validate();
        ThresholdReport r;
        {
          py::gil_scoped_release release;
          r = selectThreshold(computeHistogram(*f, h), t);
        }
        py::dict d;
        d["method"] = toString(r.method);
        d["threshold"] = r.threshold;
        d["otsu"] = r.otsu;
        d["mpm"] = r.moment_preserving;
        d["vpm"] =
            r.volume_preserving ? py::object(py::float_(*r.volume_preserving)) : py::object(py::none());
        d["iso50"] = r.iso50;
        d["background_peak"] = r.peaks.background;
        d["material_peak"] = r.peaks.material;
        d["voxels_above"] = r.voxels_above;
        d["volume_above"] = r.volume_above;
        return d;
      },
      py::arg("grid"), py::arg("method") = "otsu", py::arg("reference_volume") = py::none(),
      py::arg("bins") = 0, py::arg("threads") = 0,
      "Every threshold method's value on the grid's histogram and the one chosen.");

  m.def(
      "ct_surface",
      [](const Grid& grid, const std::string& threshold, const std::optional<double>& reference_volume,
         const std::string& mesher, bool sharp_features, bool triangles, bool normals, bool detect_padding,
         int threads, const py::object& summary, const py::object& progress) {
        auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(grid.grid);
        if (!f) throw InputError("ct_surface: grid must be a float grid, got " + grid.grid->valueType());
        CtSurfaceOptions o;
        o.threshold.setMethodOrValue(threshold);
        o.threshold.reference_volume = reference_volume;
        o.mesher = enumFrom<CtMesher>(mesher);
        o.sharp_features = sharp_features;
        o.triangles = triangles;
        o.normals = normals;
        o.detect_padding = detect_padding;
        o.parallelism.threads = threads;
        o.validate();
        CtSurfaceSummary s;
        Mesh mesh = runLong(progress, [&](Progress* p) { return extractCtSurface(*f, o, &s, p); });
        fillSummary(summary, s.toJson());
        return mesh;
      },
      py::arg("grid"), py::arg("threshold") = "otsu", py::arg("reference_volume") = py::none(),
      py::arg("mesher") = "dmc", py::arg("sharp_features") = false, py::arg("triangles") = false,
      py::arg("normals") = true, py::arg("detect_padding") = true, py::arg("threads") = 0,
      py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "The CT surface: threshold (otsu|mpm|vpm|iso50|VALUE), then the isosurface (dmc|mc).");

  m.def(
      "filter_ct",
      [](const Grid& grid, int downsample, int bits, const std::optional<std::vector<double>>& bits_range,
         int median, int diffusion, double kappa, double lambda, double gaussian, int threads,
         const py::object& progress) {
        auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(grid.grid);
        if (!f) throw InputError("filter_ct: grid must be a float grid, got " + grid.grid->valueType());
        CtFilterOptions o;
        if (downsample != 1) o.downsample = DownsampleOptions{downsample, {}};
        if (bits != 0) {
          QuantizeOptions q;
          q.bits = bits;
          if (bits_range) {
            if (bits_range->size() != 2) throw InputError("bits_range: must be (lo, hi)");
            q.lo = (*bits_range)[0];
            q.hi = (*bits_range)[1];
          }
          o.quantize = q;
        }
        if (median != 0) o.median = MedianFilterOptions{median, {}};
        if (diffusion != 0) {
          DiffusionOptions d;
          d.iterations = diffusion;
          d.kappa = kappa;
          d.lambda = lambda;
          o.diffusion = d;
        }
        if (gaussian != 0.0) o.gaussian = GaussianFilterOptions{gaussian, {}};
        o.parallelism.threads = threads;
        o.validate();
        auto out = runLong(progress, [&](Progress* p) { return filterCtVolume(*f, o, p); });
        return Grid{out};
      },
      py::arg("grid"), py::arg("downsample") = 1, py::arg("bits") = 0, py::arg("bits_range") = py::none(),
      py::arg("median") = 0, py::arg("diffusion") = 0, py::arg("kappa") = 50.0, py::arg("lambda_") = 0.15,
      py::arg("gaussian") = 0.0, py::arg("threads") = 0, py::arg("progress") = py::none(),
      "The CT preprocessing chain of `vdbscan ct` in its order (in-plane downsample factor, bits, 2-D "
      "median radius, diffusion iterations with kappa and lambda_, Gaussian sigma in world units); a step "
      "runs when it is set. Returns a new float grid.");

  // ---- calibration and triangulation ----
  m.def(
      "calibrate",
      [](const std::vector<std::string>& images, const std::string& board, double square,
         const std::string& detector, int subpix_window, int radial, bool tangential, bool fix_aspect,
         bool exclude_outliers, int turntable_views, const std::optional<std::string>& out, int threads,
         const py::object& summary, const py::object& progress) {
        const BoardSpec spec = BoardSpec::parse(board, square);
        CalibrationOptions o;
        o.detection.detector = enumFrom<DetectorKind>(detector);
        o.detection.subpix_half_window = subpix_window;
        o.intrinsics.radial = radial;
        o.intrinsics.tangential = tangential;
        o.intrinsics.fix_aspect_ratio = fix_aspect;
        o.intrinsics.exclude_outliers = exclude_outliers;
        o.turntable_views = turntable_views;
        o.parallelism.threads = threads;
        o.validate();
        CalibrationResult r = runLong(progress, [&](Progress* p) {
          CalibrationResult res = calibrateImages(images, spec, o, p);
          if (out) writeCalibration(*out, res);
          return res;
        });
        fillSummary(summary, r.toJson());
        py::dict d;
        d["rms_px"] = r.intrinsics.rms_px;
        d["camera"] = cameraToPy(r.intrinsics.camera);
        d["outlier_views"] = r.intrinsics.outlier_views;
        py::list cams;
        for (const Camera& c : r.cameras) cams.append(cameraToPy(c));
        d["cameras"] = cams;
        return d;
      },
      py::arg("images"), py::arg("board"), py::arg("square"), py::arg("detector") = "classic",
      py::arg("subpix_window") = 11, py::arg("radial") = 3, py::arg("tangential") = true,
      py::arg("fix_aspect") = false, py::arg("exclude_outliers") = false, py::arg("turntable_views") = 0,
      py::arg("out") = py::none(), py::arg("threads") = 0, py::arg("summary") = py::none(),
      py::arg("progress") = py::none(),
      "Chessboard calibration of one camera (what `vdbscan calibrate IMAGES --board COLSxROWS --square S` "
      "does): {'rms_px', 'camera' (intrinsics), 'outlier_views', 'cameras' (one per view, with its pose)}; "
      "`out=` also writes the camera set (.json, _par.txt, .yml).");

  m.def(
      "triangulate",
      [](const std::string& dataset, const std::optional<std::string>& cameras, const std::string& polarity,
         double max_rms_px, double pixel_sigma, int threads, const py::object& summary,
         const py::object& progress) {
        MarkMeasurementOptions o;
        o.detection.polarity = enumFrom<MarkPolarity>(polarity);
        o.max_rms_px = max_rms_px;
        o.triangulation.pixel_sigma = pixel_sigma;
        o.parallelism.threads = threads;
        o.validate();
        MarkMeasurement r = runLong(progress, [&](Progress* p) {
          DatasetOptions dso;
          if (cameras) dso.cameras_file = *cameras;
          dso.shared_images = true;
          return measureMarks(openDataset(dataset, dso), o, p);
        });
        fillSummary(summary, r.toJson());
        std::vector<Eigen::Vector3d> all, pair;
        py::array_t<double> sigma({static_cast<py::ssize_t>(r.points.size()), py::ssize_t(3)});
        for (std::size_t i = 0; i < r.points.size(); ++i) {
          all.push_back(r.points[i].all_views.point_in_world);
          for (int c = 0; c < 3; ++c)
            sigma.mutable_at(py::ssize_t(i), c) = std::sqrt(r.points[i].all_views.covariance(c, c));
          if (r.points[i].in_best_pair) pair.push_back(r.points[i].best_pair.point_in_world);
        }
        py::dict d;
        d["points"] = pointsTo(all);
        d["sigma"] = sigma;
        d["pair_points"] = pointsTo(pair);
        const PointPair* best = r.pair_choice.best();
        d["pair"] = best ? py::object(py::make_tuple(best->a, best->b)) : py::object(py::none());
        return d;
      },
      py::arg("dataset"), py::arg("cameras") = py::none(), py::arg("polarity") = "dark",
      py::arg("max_rms_px") = 1.0, py::arg("pixel_sigma") = 0.1, py::arg("threads") = 0,
      py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "Marks in the calibrated views of a data-set folder -> 3-D points (what `vdbscan triangulate` does): "
      "{'points' (N x 3, all views), 'sigma' (N x 3 standard deviations), 'pair_points', 'pair'}.");

  // ---- range scans: fusion and planning ----
  py::class_<FusionOutput>(m, "Fusion", "What `fuse` returns: the tagged mesh and the workspace.")
      .def_readonly("mesh", &FusionOutput::mesh,
                    "the solid's surface, face_labels / quad_labels 1 = imaged, 0 = occlusion")
      .def_readonly("workspace", &FusionOutput::workspace,
                    "grids 'solid' (bool), 'labels' (int32: 0 unknown, 1 free, 2 occupied), with tsdf=True "
                    "also 'tsdf' and 'tsdf_weight'")
      .def_readonly("layout", &FusionOutput::layout, "the scan folder's layout: 3dmatch, tum or ply");

  m.def(
      "fuse",
      [](const std::string& scans, double voxel_size, int resolution,
         const std::optional<std::vector<double>>& box, double padding, double tag_tolerance,
         double max_range, const std::string& no_return, double margin, bool tsdf, double tsdf_truncation,
         double depth_scale, double max_time_difference, const std::string& cloud_frame,
         const py::object& workspace, bool mesh, bool per_scan_areas, int threads, const py::object& summary,
         const py::object& progress) {
        FusionOptions o;
        o.voxel_size = voxel_size;
        o.resolution = resolution;
        if (box) {
          if (box->size() != 6) throw InputError("box: must be (x0, y0, z0, x1, y1, z1), world units");
          o.box_min = openvdb::Vec3d((*box)[0], (*box)[1], (*box)[2]);
          o.box_max = openvdb::Vec3d((*box)[3], (*box)[4], (*box)[5]);
          for (int a = 0; a < 3; ++a)
            if (!(o.box_max[a] > o.box_min[a])) throw InputError("box: x1, y1, z1 must exceed x0, y0, z0");
        }
        o.padding = padding;
        o.tag_tolerance = tag_tolerance;
        o.range.max_range = max_range;
        o.range.no_return = enumFrom<NoReturn>(no_return);
        o.range.surface_margin = margin;
        o.tsdf = tsdf;
        o.tsdf_truncation = tsdf_truncation;
        o.mesh = mesh;
        o.per_scan_areas = per_scan_areas;
        o.parallelism.threads = threads;
        o.validate();
        RangeReadOptions ro;
        ro.depth_scale = depth_scale;
        ro.max_time_difference = max_time_difference;
        ro.cloud_frame = enumFrom<CloudFrame>(cloud_frame);
        ro.validate();
        FusionResult previous;
        if (!workspace.is_none()) {
          if (!py::isinstance<Workspace>(workspace))
            throw InputError("workspace: must be a vdbscan.Workspace of an earlier fuse (or None)");
          previous = fusionFromWorkspace(workspace.cast<const Workspace&>(), "workspace");
        }
        FusionSummary s;
        int skipped = 0;
        FusionOutput out = runLong(progress, [&](Progress* p) {
          RangeSequence seq = readRangeScans(scans, ro);
          skipped = seq.skipped_without_pose;
          if (seq.layout == "ply" && o.range.no_return == NoReturn::Free)
            throw InputError(
                "no_return='free': point clouds (" + scans +
                ") have no 'no return'; the empty pixels of their virtual images are gaps between "
                "points");
          FusionResult r =
              previous.solid ? addScans(previous, seq.scans, o, &s, p) : fuseScans(seq.scans, o, &s, p);
          // The workspace `vdbscan fuse` writes (workspace.vdb), with its metadata.
          Workspace ws =
              fusionWorkspace(r, o, seq.layout,
                              "vdbscan " VDBSCAN_VERSION " (Python) fuse of " +
                                  std::to_string(seq.scans.size()) + " " + seq.layout + " scans of " + scans);
          return FusionOutput{std::move(r.mesh), std::move(ws), seq.layout};
        });
        nlohmann::json j = s.toJson();
        j["skipped_without_pose"] = skipped;
        fillSummary(summary, j);
        return out;
      },
      py::arg("scans"), py::arg("voxel_size") = 0.0, py::arg("resolution") = 128, py::arg("box") = py::none(),
      py::arg("padding") = 2.0, py::arg("tag_tolerance") = 1.0, py::arg("max_range") = 0.0,
      py::arg("no_return") = "unknown", py::arg("margin") = 0.0, py::arg("tsdf") = false,
      py::arg("tsdf_truncation") = 3.0, py::arg("depth_scale") = 0.0, py::arg("max_time_difference") = 0.02,
      py::arg("cloud_frame") = "sensor", py::arg("workspace") = py::none(), py::arg("mesh") = true,
      py::arg("per_scan_areas") = true, py::arg("threads") = 0, py::arg("summary") = py::none(),
      py::arg("progress") = py::none(),
      "Fuses the range scans of a folder (3DMatch / 7-Scenes, TUM RGB-D, PLY clouds (cloud_frame 'sensor' or "
      "'world'), stripe or line scanner folders) into a labelled solid "
      "and an imaged/occlusion-tagged mesh (what `vdbscan fuse` writes); workspace= adds them to an earlier "
      "result.");

  m.def(
      "plan",
      [](const Workspace& workspace, const py::object& mesh, int views, const std::string& placement,
         const py::object& mask, const py::object& positions, int candidates, double radius,
         const std::vector<double>& elevation, int ring_levels, double standoff_min, double standoff_max,
         double breakdown_deg, double fov_deg, const std::string& unknown, double cluster_voxels,
         int direction_bins, int plan_volume_cells, const std::vector<std::string>& plan_volume_targets,
         const std::string& score, int threads, const py::object& summary, const py::object& progress) {
        PlanOptions o;
        o.views = views;
        o.placement = enumFrom<Placement>(placement);
        o.candidates = candidates;
        o.radius = radius;
        if (elevation.size() != 2) throw InputError("elevation: must be (min, max), degrees");
        o.elevation_min_deg = elevation[0];
        o.elevation_max_deg = elevation[1];
        o.ring_levels = ring_levels;
        if (!positions.is_none()) o.positions = rowsFrom<Eigen::Vector3d, double, 3>(positions, "positions");
        o.standoff_min = standoff_min;
        o.standoff_max = standoff_max;
        o.breakdown_deg = breakdown_deg;
        o.fov_deg = fov_deg;
        o.unknown = enumFrom<UnknownSpace>(unknown);
        o.cluster_voxels = cluster_voxels;
        o.direction_bins = direction_bins;
        o.plan_volume_cells = plan_volume_cells;
        o.plan_volume_targets = plan_volume_targets;
        o.score = enumFrom<PlanScore>(score);
        o.parallelism.threads = threads;
        if (!mask.is_none()) {
          if (o.placement != Placement::Mask) throw InputError("mask: only with placement='mask'");
          if (!py::isinstance<Grid>(mask)) throw InputError("mask: must be a vdbscan.Grid (a bool grid)");
          const Grid& g = mask.cast<const Grid&>();
          auto b = openvdb::gridPtrCast<openvdb::BoolGrid>(g.grid);
          if (!b)
            throw InputError("mask: must be a bool grid, got '" + g.grid->getName() + "' of type " +
                             g.grid->valueType());
          o.placement_mask = b;
        } else if (o.placement == Placement::Mask) {
          throw InputError("placement='mask': give mask= (a bool grid of the allowed sensor positions)");
        }
        o.validate();
        FusionResult fused;
        if (!workspace.has("solid") || !workspace.has("labels"))
          throw InputError("workspace: not a fused workspace (needs the grids 'solid' and 'labels')");
        fused.solid = workspace.get<openvdb::BoolGrid>("solid");
        fused.labels = workspace.get<openvdb::Int32Grid>("labels");
        if (!mesh.is_none()) {
          if (!py::isinstance<Mesh>(mesh))
            throw InputError("mesh: must be a vdbscan.Mesh (fuse's tagged mesh)");
          fused.mesh = mesh.cast<const Mesh&>();
          fused.mesh.validate("mesh");
          if (!fused.mesh.hasLabels()) throw InputError("mesh: no face labels (not a tagged mesh of fuse)");
        }
        PlanSummary s;
        PlanResult r = runLong(progress, [&](Progress* p) { return planViews(fused, o, &s, p); });
        fillSummary(summary, s.toJson());
        py::dict d = jsonToPy(r.toJson());
        d["plan_volume"] = r.plan_volume ? py::cast(Grid{r.plan_volume}) : py::none();
        py::dict per_target;
        for (const auto& g : r.target_plan_volumes) per_target[py::str(g->getName())] = py::cast(Grid{g});
        d["target_plan_volumes"] = per_target;
        return d;
      },
      py::arg("workspace"), py::arg("mesh") = py::none(), py::arg("views") = 5,
      py::arg("placement") = "sphere", py::arg("mask") = py::none(), py::arg("positions") = py::none(),
      py::arg("candidates") = 256, py::arg("radius") = 0.0,
      py::arg("elevation") = std::vector<double>{-90.0, 90.0}, py::arg("ring_levels") = 1,
      py::arg("standoff_min") = 0.0, py::arg("standoff_max") = 0.0, py::arg("breakdown_deg") = 70.0,
      py::arg("fov_deg") = 40.0, py::arg("unknown") = "blocks", py::arg("cluster_voxels") = 4.0,
      py::arg("direction_bins") = 32, py::arg("plan_volume_cells") = 0,
      py::arg("plan_volume_targets") = std::vector<std::string>{}, py::arg("score") = "area",
      py::arg("threads") = 0, py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "Next-best-view planning over a fused workspace (what `vdbscan plan` writes): the views.json document "
      "as a dict ('views' ranked with 'predicted_gain' and 'score', 'targets', 'unreachable', ...), "
      "'plan_volume' (a float grid with plan_volume_cells > 0, else None) and 'target_plan_volumes' (name -> "
      "grid, one per plan_volume_targets name). score='density' ranks by area x samples per unit area.");

  // ---- laser-camera calibration ----
  m.def(
      "calib_laser",
      [](const std::vector<std::string>& scans, const std::vector<std::string>& images,
         const std::string& intrinsics, const std::string& board, double square, bool one_based,
         const py::object& guess, bool strict, const std::string& loss, double loss_scale,
         double inlier_distance, double margin, const std::string& detector, int threads,
         const py::object& summary, const py::object& progress) {
        if (scans.size() != images.size())
          throw InputError(std::to_string(scans.size()) + " scans but " + std::to_string(images.size()) +
                           " images: give one image per scan, in the same order");
        if (images.empty()) throw InputError("images: no scan and image given");
        BoardLaserOptions o;
        o.board = BoardSpec::parse(board, square);
        o.calibration.loss = enumFrom<LaserLoss>(loss);
        o.calibration.loss_scale = loss_scale;
        o.inlier_distance = inlier_distance;
        o.outline_margin_squares = margin;
        o.detection.detector = enumFrom<DetectorKind>(detector);
        if (!guess.is_none()) {
          o.calibration.use_initial_guess = true;
          o.calibration.initial_cam_from_laser.matrix() = affineFrom(guess, "guess").matrix();
        }
        o.parallelism.threads = threads;
        o.validate();
        BoardLaserResult r = runLong(progress, [&](Progress* p) {
          const Camera camera = readIntrinsics(intrinsics, readImageSize(images.front()), one_based);
          std::vector<LaserScan> laser;
          for (const auto& path : scans) laser.push_back(readLaserScan(path));
          return calibrateWithBoard(laser, images, camera, o, p);
        });
        const LaserCalibrationSummary& s = r.summary;
        // As `vdbscan calib-laser`: singular data has no transform; near-degenerate data warns
        // (a RuntimeWarning here) unless strict.
        if (s.singular || (s.degenerate && strict))
          throw InputError(std::string("calib-laser: degenerate data") +
                           (s.singular ? ", the transform is not determined: " : " (strict): ") +
                           s.degeneracy);
        nlohmann::json j = r.toJson();
        const std::string status = r.status();
        j["status"] = status;
        fillSummary(summary, j);
        if (s.degenerate && PyErr_WarnEx(PyExc_RuntimeWarning,
                                         ("calib_laser: near-degenerate data: " + s.degeneracy).c_str(), 1))
          throw py::error_already_set();
        // A transform that misses the board: `vdbscan calib-laser` exits 1; here a warning and
        // status 'failed'.
        if (r.checkFailed() &&
            PyErr_WarnEx(PyExc_RuntimeWarning, ("calib_laser: failed: " + r.checkFailure()).c_str(), 1))
          throw py::error_already_set();
        py::array_t<double> covariance({6, 6});
        for (int a = 0; a < 6; ++a)
          for (int b = 0; b < 6; ++b) covariance.mutable_at(a, b) = s.covariance(a, b);
        py::dict d;
        d["cam_from_laser"] = affineTo(Eigen::Affine3d(s.cam_from_laser.matrix()));
        d["covariance"] = covariance;
        d["rotation_sigma_deg"] = s.rotation_sigma_deg;
        d["translation_sigma"] = s.translation_sigma;
        d["rms"] = s.final_rms;
        d["initial_rms"] = s.initial_rms;
        d["rcond"] = s.rcond;
        d["degenerate"] = s.degenerate;
        d["degeneracy"] = s.degeneracy;
        d["termination"] = toString(s.termination);
        d["used_views"] = r.used_views;
        d["fraction_inside"] = r.fraction_inside;
        d["status"] = status;
        return d;
      },
      py::arg("scans"), py::arg("images"), py::arg("intrinsics"), py::arg("board"), py::arg("square"),
      py::arg("one_based") = false, py::arg("guess") = py::none(), py::arg("strict") = false,
      py::arg("loss") = "none", py::arg("loss_scale") = 10.0, py::arg("inlier_distance") = 40.0,
      py::arg("margin") = 1.0, py::arg("detector") = "classic", py::arg("threads") = 0,
      py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "Laser-camera extrinsic calibration from board poses (what `vdbscan calib-laser` does): scan k (Hokuyo "
      ".log, .xyz or .ply) with image k; {'cam_from_laser' (4x4), 'covariance' (6x6, rotation vector then "
      "translation), 'rms', ...}. guess= a 4x4 cam_from_laser to start from.");

  // ---- data sets, images and segmentation ----
  m.def(
      "open_dataset",
      [](const std::string& folder, const std::optional<std::string>& cameras,
         const std::optional<std::string>& masks) {
        DatasetOptions o;
        if (cameras) o.cameras_file = *cameras;
        if (masks) o.masks_dir = *masks;
        const Dataset ds = openDataset(folder, o);
        py::dict d;
        d["folder"] = ds.folder;
        d["images"] = ds.image_paths;
        d["masks"] = ds.mask_paths;
        d["camera_file"] = ds.camera_file;
        py::list cams;
        for (const Camera& c : ds.cameras) cams.append(cameraToPy(c));
        d["cameras"] = cams;
        d["units"] = ds.units;
        d["good_views"] = ds.goodViews();
        d["support_plane"] =
            ds.support_plane ? py::object(py::make_tuple(pointsTo({ds.support_plane->normal}).attr("ravel")(),
                                                         ds.support_plane->offset))
                             : py::object(py::none());
        return d;
      },
      py::arg("folder"), py::arg("cameras") = py::none(), py::arg("masks") = py::none(),
      "A data-set folder as every turntable command opens it: {'images', 'masks' (paths, image order), "
      "'camera_file', 'cameras' (one dict per image: K, distortion, width, height, cam_from_world, name), "
      "'units', 'good_views' (indices), 'support_plane' ((normal, offset) or None)}.");

  m.def(
      "read_image",
      [](const std::string& path, bool grey) {
        cv::Mat image;
        {
          py::gil_scoped_release release;
          image = readImage(path, grey ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
          if (!grey) cv::cvtColor(image, image, cv::COLOR_BGR2RGB);
        }
        return matToNumpy(image);
      },
      py::arg("path"), py::arg("grey") = false,
      "An 8-bit image as H x W x 3 uint8 RGB (or H x W with grey=True), read by the library (OpenCV).");

  m.def(
      "segment",
      [](const py::object& images, const std::string& method, double threshold, int dilate, int erode,
         double edge_threshold, int edge_close, const std::optional<std::string>& background,
         double difference, const std::optional<std::vector<int>>& key, double key_distance, bool largest,
         const std::optional<std::string>& out, int threads, const py::object& summary,
         const py::object& progress) {
        SegmentOptions so;
        so.method = enumFrom<SegmentMethod>(method);
        so.threshold = threshold;
        so.dilate_px = dilate;
        so.erode_px = erode;
        so.edge_threshold = edge_threshold;
        so.edge_close_px = edge_close;
        so.difference_threshold = difference;
        if (key) {
          if (key->size() != 3) throw InputError("key: must be (R, G, B), 0..255");
          so.key_bgr = {(*key)[2], (*key)[1], (*key)[0]};
          so.estimate_key = false;
        }
        so.key_distance = key_distance;
        so.largest_component = largest;
        so.parallelism.threads = threads;
        if (so.method == SegmentMethod::Background && !background)
          throw InputError(
              "segment: method='background' needs background= (the empty backdrop's photograph)");
        // A folder (its images, as `vdbscan segment DATASET` lists them) or a list of image paths.
        const std::vector<std::string> paths = py::isinstance<py::str>(images)
                                                   ? listImageFiles(images.cast<std::string>())
                                                   : images.cast<std::vector<std::string>>();
        SegmentSummary s;
        std::vector<std::string> warnings;
        std::vector<cv::Mat> masks = runLong(progress, [&](Progress* p) {
          if (background) so.background = readImage(*background);
          so.validate();
          std::vector<cv::Mat> in;
          for (const auto& path : paths) {
            in.push_back(readImage(path));
            if (background && in.back().size() != so.background.size())
              throw InputError(path + ": image size differs from the background plate " + *background);
          }
          std::vector<cv::Mat> result = segmentImages(in, so, &s, p);
          std::vector<std::string> names;
          for (const auto& path : paths) names.push_back(std::filesystem::path(path).stem().string());
          warnings = checkSegmentation(s, so, names);  // InputError when most views are implausible
          if (out)
            for (std::size_t i = 0; i < paths.size(); ++i)
              writeImage(
                  (std::filesystem::path(*out) / std::filesystem::path(paths[i]).stem()).string() + ".png",
                  result[i]);
          return result;
        });
        nlohmann::json j = s.toJson();
        j["warnings"] = warnings;
        j["status"] = warnings.empty() ? "ok" : "check";
        fillSummary(summary, j);
        for (const auto& w : warnings)
          if (PyErr_WarnEx(PyExc_RuntimeWarning, ("segment: " + w).c_str(), 1)) throw py::error_already_set();
        py::list list;
        for (const cv::Mat& mask : masks) list.append(matToNumpy(mask));
        return list;
      },
      py::arg("images"), py::arg("method") = "threshold", py::arg("threshold") = 0.19, py::arg("dilate") = 10,
      py::arg("erode") = 7, py::arg("edge_threshold") = 12.0, py::arg("edge_close") = 3,
      py::arg("background") = py::none(), py::arg("difference") = 0.1, py::arg("key") = py::none(),
      py::arg("key_distance") = 0.35, py::arg("largest") = false, py::arg("out") = py::none(),
      py::arg("threads") = 0, py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "Silhouette masks of a folder's images (or a list of image paths), as `vdbscan segment` makes them: "
      "one H x W uint8 array per image (255 object, 0 backdrop); out= also writes OUT/<image name>.png. "
      "Implausible masks warn (RuntimeWarning); most of them implausible is an InputError.");

  // ---- turntable ----
  py::class_<TurntableResult>(m, "Reconstruction")
      .def_readonly("mesh", &TurntableResult::mesh)
      .def_readonly("workspace", &TurntableResult::workspace);

  m.def(
      "visual_hull",
      [](const std::string& dataset, int resolution, double voxel_size, double min_view_fraction,
         double stray_view_fraction, bool support_plane, bool good_views_only, int threads,
         const py::object& summary, const py::object& progress) {
        VisualHullOptions ho;
        ho.resolution = resolution;
        ho.voxel_size = voxel_size;
        ho.min_view_fraction = min_view_fraction;
        ho.stray_view_fraction = stray_view_fraction;
        ho.parallelism.threads = threads;
        ho.validate();
        SilhouetteInputOptions so;
        so.good_views_only = good_views_only;
        so.parallelism.threads = threads;
        so.validate();
        VisualHullSummary s;
        auto solid = runLong(progress, [&](Progress* p) {
          const Dataset ds = openDataset(dataset);
          // The data set's support plane, as `vdbscan hull` uses it.
          if (support_plane && ds.support_plane) ho.support_plane = ds.support_plane;
          const SilhouetteInputs in = loadSilhouettes(ds, so, p);
          return visualHull(in.masks, in.cameras, ho, &s, p);
        });
        fillSummary(summary, s.toJson());
        return Grid{solid};
      },
      py::arg("dataset"), py::arg("resolution") = 128, py::arg("voxel_size") = 0.0,
      py::arg("min_view_fraction") = VisualHullOptions{}.min_view_fraction,
      py::arg("stray_view_fraction") = VisualHullOptions{}.stray_view_fraction,
      py::arg("support_plane") = true, py::arg("good_views_only") = true, py::arg("threads") = 0,
      py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "The visual hull of a data-set folder as a bool grid 'solid' (what `vdbscan hull` writes).");

  m.def(
      "reconstruct",
      [](const std::string& dataset, const std::string& method, int resolution, double voxel_size,
         double min_view_fraction, double stray_view_fraction, bool triangles, bool sharp_features,
         bool color, int threads, const py::object& summary, const py::object& progress) {
        ReconstructOptions o;
        o.method = enumFrom<ReconstructMethod>(method);
        o.hull.resolution = resolution;
        o.hull.voxel_size = voxel_size;
        o.hull.min_view_fraction = min_view_fraction;
        o.hull.stray_view_fraction = stray_view_fraction;
        o.triangles = triangles;
        o.sharp_features = sharp_features;
        o.color = color;
        o.parallelism.threads = threads;
        o.validate();
        ReconstructSummary s;
        TurntableResult r = runLong(progress, [&](Progress* p) {
          Reconstruction rec = reconstructTurntable(openDataset(dataset), o, &s, p);
          return TurntableResult{std::move(rec.mesh), std::move(rec.workspace)};
        });
        fillSummary(summary, s.toJson());
        return r;
      },
      py::arg("dataset"), py::arg("method") = "hull", py::arg("resolution") = 128,
      py::arg("voxel_size") = 0.0, py::arg("min_view_fraction") = VisualHullOptions{}.min_view_fraction,
      py::arg("stray_view_fraction") = VisualHullOptions{}.stray_view_fraction, py::arg("triangles") = true,
      py::arg("sharp_features") = false, py::arg("color") = true, py::arg("threads") = 0,
      py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "The turntable pipeline on a data-set folder (what `vdbscan reconstruct` runs).");

  // ---- registration and inspection ----
  m.def(
      "icp",
      [](const py::object& source, const Mesh& target, const std::string& metric,
         const std::string& rejection, const std::string& coarse, int max_iterations,
         const py::object& initial, bool estimate_scale, int threads, const py::object& summary,
         const py::object& progress) {
        target.validate("target");
        std::vector<Eigen::Vector3d> points = py::isinstance<Mesh>(source)
                                                  ? source.cast<const Mesh&>().vertices
                                                  : rowsFrom<Eigen::Vector3d, double, 3>(source, "source");
        IcpOptions o;
        o.metric = enumFrom<IcpMetric>(metric);
        o.rejection = enumFrom<IcpRejection>(rejection);
        o.coarse = enumFrom<CoarseAlignment>(coarse);
        o.max_iterations = max_iterations;
        if (!initial.is_none()) o.initial = affineFrom(initial, "initial");
        o.estimate_scale = estimate_scale;
        o.parallelism.threads = threads;
        o.validate();
        IcpSummary s;
        const Eigen::Affine3d t = runLong(progress, [&](Progress* p) {
          const IcpTarget tgt = IcpTarget::fromMesh(target);
          return alignIcp(points, tgt, o, &s, p);
        });
        fillSummary(summary, s.toJson());
        return affineTo(t);
      },
      py::arg("source"), py::arg("target"), py::arg("metric") = "point-to-plane",
      py::arg("rejection") = "lmeds", py::arg("coarse") = "none", py::arg("max_iterations") = 100,
      py::arg("initial") = py::none(), py::arg("estimate_scale") = false, py::arg("threads") = 0,
      py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "ICP of points (Nx3 float64 or a Mesh's vertices) to a mesh: target_from_source 4x4.");

  py::class_<InspectResult>(m, "Inspection")
      .def_property_readonly("cad_from_reconstruction",
                             [](const InspectResult& r) { return affineTo(r.cad_from_reconstruction); })
      .def_readonly("cad", &InspectResult::cad, "the CAD as measured")
      // Read-only views of the result's vectors (it never changes them), holding the result.
      .def_property_readonly(
          "signed_distance",
          [](const py::object& self) {
            return vectorView(self, self.cast<const InspectResult&>().signed_distance);
          },
          "per CAD vertex, world units (NaN where it has no counterpart)")
      .def_property_readonly(
          "classes",
          [](const py::object& self) { return vectorView(self, self.cast<const InspectResult&>().classes); },
          "per CAD vertex: its class (0 planar, 1 curved, 2 edge, 3 corner)");

  m.def(
      "inspect",
      [](const Mesh& reconstruction, const Mesh& cad, bool register_icp, const std::string& coarse,
         int threads, const py::object& summary, const py::object& progress) {
        reconstruction.validate("reconstruction");
        cad.validate("cad");
        InspectionOptions o;
        o.register_icp = register_icp;
        o.icp.coarse = enumFrom<CoarseAlignment>(coarse);
        o.parallelism.threads = threads;
        o.validate();
        InspectionSummary s;
        InspectResult r = runLong(progress, [&](Progress* p) {
          InspectionResult res = inspectMesh(reconstruction, cad, o, &s, p);
          InspectResult out{res.cad_from_reconstruction,
                            std::move(res.deviation.cad),
                            std::move(res.deviation.signed_distance),
                            {}};
          for (VertexClass c : res.deviation.classes) out.classes.push_back(static_cast<std::int32_t>(c));
          return out;
        });
        fillSummary(summary, s.toJson());
        return r;
      },
      py::arg("reconstruction"), py::arg("cad"), py::arg("register") = true, py::arg("coarse") = "none",
      py::arg("threads") = 0, py::arg("summary") = py::none(), py::arg("progress") = py::none(),
      "Registers the reconstruction to the CAD and measures the deviations (what `vdbscan inspect` does).");

  // ---- simulation ----
  m.def("scene_names", &sceneNames);
  m.def(
      "make_scene",
      [](const std::string& name, double scale, int resolution, int holes) {
        SceneOptions o;
        o.scale = scale;
        o.resolution = resolution;
        o.holes = holes;
        o.validate();
        return loadScene(name, o);
      },
      py::arg("name"), py::arg("scale") = 1.0, py::arg("resolution") = 64, py::arg("holes") = 3,
      "A built-in scene (sphere, torus, box, ...) or a mesh file, as `--scene` takes it.");
  m.def(
      "simulate_turntable",
      [](const std::string& scene, const std::string& out, int views, int width, int height, double focal_px,
         double elevation_deg, bool texture, int threads, const py::object& summary,
         const py::object& progress) {
        TurntableOptions t;
        t.views = views;
        t.width = width;
        t.height = height;
        t.focal_px = focal_px;
        t.elevation_deg = elevation_deg;
        t.texture = texture;
        t.scene_name = scene;
        t.parallelism.threads = threads;
        t.validate();
        TurntableSummary s =
            runLong(progress, [&](Progress* p) { return writeTurntable(loadScene(scene), t, out, p); });
        fillSummary(summary, s.toJson());
      },
      py::arg("scene"), py::arg("out"), py::arg("views") = 36, py::arg("width") = 640,
      py::arg("height") = 480, py::arg("focal_px") = 800.0, py::arg("elevation_deg") = 20.0,
      py::arg("texture") = true, py::arg("threads") = 0, py::arg("summary") = py::none(),
      py::arg("progress") = py::none(),
      "Renders a turntable data set of a scene into folder `out` (images, masks, cameras.json, ground "
      "truth).");
  const TurntableOptions range_ring = defaultRangeRing();
  m.def(
      "simulate_range",
      [](const std::string& scene, const std::string& out, int views, int width, int height, double focal_px,
         double elevation_deg, double noise, double dropout, double depth_scale, const std::string& format,
         int threads, const py::object& summary, const py::object& progress) {
        RangeScanOptions o;
        o.ring.views = views;
        o.ring.width = width;
        o.ring.height = height;
        o.ring.focal_px = focal_px;
        o.ring.elevation_deg = elevation_deg;
        o.ring.parallelism.threads = threads;
        o.noise_sigma = noise;
        o.dropout = dropout;
        o.validate();
        if (!(depth_scale > 0)) throw InputError("depth_scale: must be > 0");
        if (format != "3dmatch" && format != "ply")
          throw InputError("format: must be '3dmatch' (depth PNGs) or 'ply' (point clouds), got '" + format +
                           "'");
        // As `vdbscan simulate range`: a folder of earlier simulated scans is overwritten (its
        // stale frames would join the new set), any other non-empty folder is refused.
        namespace fs = std::filesystem;
        std::error_code ec;
        if (fs::exists(out, ec) && !fs::is_empty(out, ec) &&
            !fs::exists(fs::path(out) / "camera-intrinsics.txt") &&
            !fs::exists(fs::path(out) / "cloud-000000.ply"))
          throw InputError(
              out + ": the folder is not empty and holds no simulated range scans; choose another out");
        std::size_t returns = 0, count = 0;
        runLong(progress, [&](Progress* p) {
          fs::remove_all(fs::path(out) / "seq-01", ec);
          if (fs::is_directory(out, ec)) {
            std::vector<fs::path> stale;
            for (const auto& e : fs::directory_iterator(out, ec))
              if (e.path().filename().string().rfind("cloud-", 0) == 0) stale.push_back(e.path());
            for (const auto& f : stale) fs::remove(f, ec);
          }
          if (format == "ply") {  // a 3DMatch camera file would hide the clouds from the reader
            fs::remove(fs::path(out) / "camera-intrinsics.txt", ec);
            fs::remove(fs::path(out) / "camera-distortion.txt", ec);
          }
          const Mesh mesh = loadScene(scene);
          const std::vector<DepthImage> scans = simulateDepthScans(mesh, o, p);
          // The files `vdbscan simulate range` writes: the scans, then the ground truth.
          if (format == "ply")
            writePlyCloudScene(out, scans);
          else
            write3DMatchScene(out, scans, depth_scale);
          writeMesh(out + "/ground_truth.ply", mesh);
          for (const auto& s : scans) returns += s.returns();
          count = scans.size();
          return 0;
        });
        fillSummary(summary, nlohmann::json{{"views", count}, {"returns", returns}});
      },
      py::arg("scene"), py::arg("out"), py::arg("views") = range_ring.views,
      py::arg("width") = range_ring.width, py::arg("height") = range_ring.height,
      py::arg("focal_px") = range_ring.focal_px, py::arg("elevation_deg") = range_ring.elevation_deg,
      py::arg("noise") = 0.0, py::arg("dropout") = 0.0, py::arg("depth_scale") = 1000.0,
      py::arg("format") = "3dmatch", py::arg("threads") = 0, py::arg("summary") = py::none(),
      py::arg("progress") = py::none(),
      "Renders depth cameras on a ring around a scene into folder `out` in the 3DMatch layout (or PLY point "
      "clouds), with ground_truth.ply, as `vdbscan simulate range` does; `fuse` reads it.");

  m.def(
      "simulate_laser_board",
      [](const std::string& out, int poses, double range_noise, bool parallel, std::uint32_t seed) {
        BoardScanOptions o;
        o.poses = poses;
        o.range_noise = range_noise;
        o.parallel = parallel;
        if (parallel) o.min_tilt_deg = o.max_tilt_deg = 20;  // as `vdbscan simulate laser-board`
        o.seed = seed;
        o.validate();
        BoardScans set;
        std::pair<std::vector<std::string>, std::vector<std::string>> paths;
        {
          py::gil_scoped_release release;
          set = simulateBoardScans(o);
          paths = writeBoardScans(set, o, out);
        }
        py::dict d;
        d["scans"] = paths.first;
        d["images"] = paths.second;
        d["intrinsics"] = out + "/intrinsics.yml";
        d["cam_from_laser"] = affineTo(Eigen::Affine3d(set.cam_from_laser.matrix()));
        return d;
      },
      py::arg("out"), py::arg("poses") = 15, py::arg("range_noise") = 3.0, py::arg("parallel") = false,
      py::arg("seed") = 1,
      "3-D laser scans of a 7x5 chessboard (30 mm squares) in clutter with the camera's photographs, written "
      "as `vdbscan simulate laser-board` writes them: {'scans', 'images', 'intrinsics', 'cam_from_laser' "
      "(the truth)}.");
}
