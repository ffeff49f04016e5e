// The browser viewer (docs/viewer.md): one self-contained HTML file that shows a result in 3-D
// offline — three.js (Debian's libjs-three) and its OrbitControls inlined, the geometry
// embedded as base64 binary arrays, orbit / pan / zoom, vertex colours, the deviation colour
// bar of an inspection, the imaged / occlusion tags of a fusion as toggles.
#pragma once
#include <openvdb/openvdb.h>

#include <array>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/core/progress.h"
#include "vdbscan/geometry/camera.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/inspect/deviation.h"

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

/// Line segments and points drawn by the viewer (camera frusta, planned views, active voxels),
/// with their own toggle. World coordinates.
struct ViewerLines {
  std::string name;                       ///< shown beside its toggle
  std::vector<Eigen::Vector3d> segments;  ///< pairs of end points: segment i is [2i, 2i+1]
  std::vector<Eigen::Vector3d> points;    ///< drawn as dots of `point_size` pixels
  Color color = {255, 255, 255};
  double point_size = 6;  ///< pixels on screen
};

/// What the page shows.
struct ViewerScene {
  std::string title;
  std::vector<ViewerLayer> layers;
  std::vector<ViewerLines> lines;          ///< drawn with the layers; the view is framed on the meshes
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
  std::size_t segments = 0;  ///< line segments drawn (frusta, planned views)
  std::size_t points = 0;    ///< points drawn (camera centres, sensor positions, active voxels)
  std::size_t bytes = 0;     ///< of the HTML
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

/// The four corners of `camera`'s viewing frustum at `depth` (camera z, world units): the
/// camera centre plus the rays through the image corners (-0.5, -0.5), (w-0.5, -0.5),
/// (w-0.5, h-0.5), (-0.5, h-0.5) (Camera::unproject, distortion removed), in that order.
std::array<Eigen::Vector3d, 4> frustumCorners(const Camera& camera, double depth);

/// A layer of 8 segments per camera: centre to each corner of frustumCorners(camera, depth),
/// then the four edges corner k to corner k+1, with the camera centres as points.
/// InputError when depth <= 0.
ViewerLines cameraFrusta(const CameraSet& cameras, double depth, const std::string& name = "cameras");

/// A frustum depth that keeps the frusta small beside the scene: a quarter of the median
/// distance from the camera centres to the centre of the scene's meshes (1 when that is 0).
double defaultFrustumDepth(const CameraSet& cameras, const ViewerScene& scene);

/// One ranked view of `vdbscan plan`'s VIEWS.json.
struct ViewerPlannedView {
  int rank = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d look_at = Eigen::Vector3d::Zero();
  double predicted_gain = 0;
};

/// The `views` of a VIEWS.json (`vdbscan plan --out`): rank, position, look_at, predicted_gain
/// each. InputError naming the file and the view when a field is missing or malformed, IoError
/// when unreadable.
std::vector<ViewerPlannedView> readPlannedViews(const std::string& path);

/// A layer with each view's sensor position as a point and one segment from the position to
/// its look_at, in rank order.
ViewerLines plannedViewLines(const std::vector<ViewerPlannedView>& views,
                             const std::string& name = "planned views");

/// The active voxels of `grid` (any type) as points at their centres (world coordinates), in
/// the grid's iteration order; beyond `max_points` (>= 1) every k-th voxel with
/// k = ceil(count / max_points). `total`, when given, receives the active voxel count.
/// InputError when max_points is 0.
ViewerLines activeVoxelPoints(const openvdb::GridBase& grid, std::size_t max_points,
                              std::size_t* total = nullptr);

/// What `vdbscan view WORKSPACE.vdb --points GRID` shows: the active voxels of grid `grid` of
/// the workspace (or of a result folder's workspace.vdb) as points, at most `max_points`
/// (activeVoxelPoints), with a note saying how many of how many. InputError when the grid is
/// missing (naming the grids there are).
ViewerScene workspacePointsScene(const std::string& path, const std::string& grid, std::size_t max_points);

// ---- Scenes of results held in memory (what a command writes as view.html beside its outputs)

/// An inspection: the CAD coloured by the signed deviation (deviationColor over
/// [-color_range, color_range], as deviation.ply) with the colour bar labelled with `units`.
/// InputError when color_range <= 0 or the deviations do not match the CAD's vertices.
ViewerScene inspectionScene(const DeviationResult& deviation, double color_range, const std::string& units,
                            const std::string& title);

/// A fusion: a mesh with SurfaceTag face labels split into an imaged (blue) and an occlusion
/// (orange) layer; a mesh without labels is one layer. The scans' cameras, when given, are
/// drawn as frusta (defaultFrustumDepth).
ViewerScene fusionScene(const Mesh& tagged, const std::string& title, const CameraSet& scan_cameras = {});

/// A mesh result (reconstruct): the mesh with its colours, and the frusta of `cameras` (the
/// data set's; defaultFrustumDepth) when given.
ViewerScene meshScene(const Mesh& mesh, const std::string& title, const CameraSet& cameras = {});

/// Adds to `scene` what `vdbscan view` adds beside RESULT: the frusta of the cameras in
/// `cameras_file` (any format readCameras reads, or a data-set folder: openDataset's cameras, which
/// also gives Middlebury and P-matrix files their image size, or a range-scan folder of `fuse`:
/// its scans' cameras; depth `frustum_depth`, or
/// defaultFrustumDepth when <= 0) and the planned views of `views_file`; empty paths are
/// skipped. A note says what was added.
void addCamerasAndViews(ViewerScene& scene, const std::string& cameras_file, const std::string& views_file,
                        double frustum_depth = 0);

/// Decimates by vertex clustering on a uniform grid, the coarsest found by bisection that
/// keeps at most `max_triangles` triangles: each cell's vertices merge at their mean (colours
/// averaged), triangles that collapse are dropped, labels follow. Quads are split first.
Mesh decimateForDisplay(const Mesh& mesh, std::size_t max_triangles);

/// The HTML page of `scene`. InputError on invalid options or an empty scene, IoError when
/// three.js cannot be read.
std::string viewerHtml(const ViewerScene& scene, const ViewerOptions& options = {},
                       ViewerSummary* summary = nullptr);

}  // namespace vdbscan
