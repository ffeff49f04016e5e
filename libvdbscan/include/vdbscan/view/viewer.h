// The browser viewer (docs/viewer.md): one self-contained HTML file that shows a result in 3-D
// offline — three.js (Debian's libjs-three) and its OrbitControls inlined, the geometry
// embedded as base64 binary arrays, orbit / pan / zoom, vertex colours, the deviation colour
// bar of an inspection, the imaged / occlusion tags of a fusion as toggles.
#pragma once
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// One mesh drawn by the viewer, with its own toggle.
struct ViewerLayer {
  std::string name;  ///< shown beside its toggle
  Mesh mesh;         ///< triangles and/or quads (quads are split); vertex colours used when present
  Color color = {200, 200, 200};  ///< colour of a mesh without vertex colours
};

/// A colour bar (inspection): `stops` evenly spaced from `min_value` (bottom) to `max_value` (top).
struct ViewerColorBar {
  std::string label;  ///< e.g. "deviation (mm)"
  double min_value = 0, max_value = 0;
  std::vector<Color> stops;
};

/// What the page shows.
struct ViewerScene {
  std::string title;
  std::vector<ViewerLayer> layers;
  std::vector<ViewerColorBar> color_bars;  ///< empty or one
  std::vector<std::string> notes;          ///< lines under the title (what was loaded, decimation)
};

struct ViewerOptions {
  /// Display budget: a scene of more triangles (all layers) is decimated by vertex clustering
  /// until it holds at most this many, and the page says so. >= 1000. 1 M triangles make a page
  /// of about 20 MB.
  std::size_t max_triangles = 1000000;
  /// three.js (the non-module build defining the global THREE) and its OrbitControls.
  std::string three_js = "/usr/share/javascript/three/three.min.js";
  std::string orbit_controls_js = "/usr/share/javascript/three/examples/js/controls/OrbitControls.js";
  /// Throws InputError naming the bad field.
  void validate() const;
};

struct ViewerSummary {
  std::string input_kind;  ///< set by the caller: "mesh", "workspace", "inspect", "fuse", ... (viewerHtml
                           ///< leaves it empty)
  std::size_t layers = 0;
  std::size_t vertices = 0;         ///< drawn
  std::size_t triangles = 0;        ///< drawn
  std::size_t input_triangles = 0;  ///< before decimation (quads count as two)
  bool decimated = false;
  std::size_t bytes = 0;  ///< of the HTML
  double seconds = 0;
  std::string briefReport() const;
  nlohmann::json toJson() const;
};

/// What `vdbscan view` shows for `path`: a mesh file (any format readMesh reads); a `.vdb`
/// workspace (its "solid" meshed at the voxel boundary, else its "sdf" at 0, else its first
/// float grid's active voxels as a mask); or a result folder — `inspect` (deviation.ply with
/// the colour bar of report.json's color_range), `fuse` (mesh.ply split by its face tags into
/// imaged and occlusion layers), or any folder with a mesh.ply (`reconstruct`). InputError when
/// the path is none of these, IoError when unreadable. `kind` receives the input kind.
ViewerScene loadViewerScene(const std::string& path, std::string* kind = nullptr,
                            Progress* progress = nullptr);

/// Decimates by vertex clustering on a uniform grid, the coarsest found by bisection that
/// keeps at most `max_triangles` triangles: each cell's vertices merge at their mean (colours
/// averaged), triangles that collapse are dropped, labels follow. Quads are split first.
Mesh decimateForDisplay(const Mesh& mesh, std::size_t max_triangles);

/// The HTML page of `scene`. InputError on invalid options or an empty scene, IoError when
/// three.js cannot be read.
std::string viewerHtml(const ViewerScene& scene, const ViewerOptions& options = {},
                       ViewerSummary* summary = nullptr);

}  // namespace vdbscan
