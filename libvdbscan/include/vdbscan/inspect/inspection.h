// The inspection pipeline of the CT accuracy paper in one call, and its report: register the
// reconstruction to the CAD model (inspect/icp.h), measure the signed deviation at every CAD
// vertex (inspect/deviation.h), and write report.json, a self-contained report.html (tables,
// an SVG histogram, PNG views coloured by deviation with a colour bar, embedded as data URIs)
// and deviation.ply (the CAD with a per-vertex `deviation` property and colours).
//
// Frames: the result and every output are in the CAD frame; `cad_from_reconstruction` maps
// the reconstruction into it. Units: the CAD's.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"
#include "vdbscan/ct/ct_surface.h"
#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_render.h"
#include "vdbscan/inspect/deviation.h"
#include "vdbscan/inspect/icp.h"

namespace vdbscan {

struct InspectionOptions {
  /// Register before measuring; false measures the reconstruction where it is (it must then
  /// already be in the CAD frame).
  bool register_icp = true;
  /// Source: the reconstruction's vertices (a stride subset of at most `icp.max_points`);
  /// target: the CAD's triangles. Defaults: point-to-plane, least-median rejection, identity
  /// start (a reconstruction of the part in the scanner's frame is usually close); use
  /// coarse = Moments for an arbitrary pose. Its parallelism is overridden by `parallelism`.
  IcpOptions icp = [] {
    IcpOptions o;
    o.max_points = 200000;
    return o;
  }();
  DeviationOptions deviation;  ///< its parallelism is overridden by `parallelism`
  /// Reconstruction components (faces connected through vertices) whose area is below this
  /// fraction of the largest one's are dropped before registering and measuring (CT noise
  /// specks, loose scan fragments): 0 keeps every component, 1 only the largest. In [0, 1].
  double min_component = 0;
  /// When a registration counts as failed (docs/inspection.md, "Convergence honesty"): ICP
  /// stopped at its iteration cap, or kept fewer than `min_inlier_fraction` of the registered
  /// points as pairs, or the kept pairs' RMS distance exceeds `max_rms_fraction` of the CAD's
  /// bounding-box diagonal. Both in (0, 1].
  double min_inlier_fraction = 0.5;
  double max_rms_fraction = 0.01;
  /// inspectCtVolume only: how the volume is meshed. A volume-preserving threshold without a
  /// reference volume takes the CAD's enclosed volume, as the paper defines VPM. Its
  /// parallelism is overridden by `parallelism`.
  CtSurfaceOptions ct;
  Parallelism parallelism;  ///< every stage; any thread count gives the same result
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// The figures of an inspection: the registration, the statistics, the timings.
struct InspectionSummary {
  bool registered = false;
  IcpSummary icp;  ///< when registered
  /// The registration did not converge or its fit is implausible (InspectionOptions); the
  /// deviations are then not a measurement of the part. Every reason, with its numbers, is in
  /// `registration_problems`.
  bool registration_failed = false;
  std::vector<std::string> registration_problems;
  double registration_rms_limit = 0;   ///< max_rms_fraction x the CAD diagonal, CAD units
  std::size_t components = 0;          ///< of the reconstruction (when min_component > 0)
  std::size_t components_dropped = 0;  ///< by min_component
  std::size_t faces_dropped = 0;       ///< the faces of the dropped components
  DeviationSummary deviation;          ///< in the CAD frame
  CtSurfaceSummary ct;                 ///< inspectCtVolume only: the threshold and the mesh
  double seconds_icp = 0, seconds_deviation = 0;
  double seconds = 0;  ///< the whole call (the CT surface included)
  /// "REGISTRATION FAILED: ..." first when it failed, the ICP line (when registered) and the
  /// deviation table.
  std::string briefReport() const;
  /// DeviationSummary::toJson() with `registered`, `icp` (IcpSummary::toJson()),
  /// `registration` {failed, problems, rms_limit, min_inlier_fraction}, `components`
  /// {count, dropped, faces_dropped} and timings_s.{icp, deviation, tree, queries, total}. The
  /// CT surface is not in it.
  nlohmann::json toJson() const;
};

/// The product of an inspection, in the CAD frame.
struct InspectionResult {
  Eigen::Affine3d cad_from_reconstruction = Eigen::Affine3d::Identity();  ///< identity when not registered
  DeviationResult deviation;                                              ///< the per-vertex deviations
  Mesh reconstruction;  ///< inspectCtVolume only: the CT surface, in the volume's frame
};

/// Drops the components of `mesh` (InspectionOptions::min_component) whose area is below
/// `min_fraction` of the largest's; unused vertices go too. `dropped` / `faces_dropped` /
/// `components` (optional) receive the counts.
Mesh dropSmallComponents(const Mesh& mesh, double min_fraction, std::size_t* dropped = nullptr,
                         std::size_t* faces_dropped = nullptr, std::size_t* components = nullptr);

/// Registers `reconstruction` to `cad` and measures the deviations; a failed registration
/// (InspectionOptions) is not an exception: the summary says so. Throws InputError for
/// invalid meshes or options (and whatever alignIcp / measureDeviation throw); Cancelled.
InspectionResult inspectMesh(const Mesh& reconstruction, const Mesh& cad,
                             const InspectionOptions& options = {}, InspectionSummary* summary = nullptr,
                             Progress* progress = nullptr);

/// The paper's whole chain on a CT volume: extractCtSurface (ct/ct_surface.h) with
/// `options.ct`, then inspectMesh; `summary->ct` receives the surface's summary.
InspectionResult inspectCtVolume(const openvdb::FloatGrid& density, const Mesh& cad,
                                 const InspectionOptions& options = {}, InspectionSummary* summary = nullptr,
                                 Progress* progress = nullptr);

struct ReportOptions {
  std::string title = "Inspection report";
  std::string units = "";  ///< shown after every length ("mm"); "" = world units
  /// Deviation mapped to the ends of the colour scale (blue -range, red +range); 0 = the 95th
  /// percentile of |deviation| (at least 1e-12).
  double color_range = 0;
  int image_size = 480;     ///< pixels, each of the 4 views (square); 64..4096
  int histogram_bins = 50;  ///< 4..1000
  /// Shown in the report's "inputs" table (name -> value), e.g. file names and parameters.
  std::vector<std::pair<std::string, std::string>> inputs;
  Parallelism parallelism;  ///< rendering the views
  /// Throws InputError naming the bad field.
  void validate() const;
};

/// The colour range ReportOptions::color_range resolves to for `result`.
double reportColorRange(const DeviationResult& result, const ReportOptions& options);

/// report.json: InspectionSummary::toJson() with `units`, `color_range` and the 4x4
/// `cad_from_reconstruction`.
nlohmann::json inspectionJson(const InspectionResult& result, const InspectionSummary& summary,
                              const ReportOptions& options = {});

/// Writes the CAD as measured with per-vertex float `deviation` (NaN where not measured),
/// uchar `class` (0 planar, 1 curved, 2 edge, 3 corner), normals and deviation colours
/// (writePlyWithProperties, io/ply_properties.h). readMesh() reads it back (skipping the
/// scalars).
void writeDeviationPly(const std::string& path, const DeviationResult& result, double color_range);

/// The CAD coloured by deviation (colour range as reportColorRange) seen from 4 directions
/// around it (options.image_size pixels square each): from +x-y+z, -x+y+z, +x+y-z, -x-y-z, so
/// that every face of a box is seen at least once.
std::vector<RgbImage> renderDeviationViews(const DeviationResult& result, const ReportOptions& options = {});

/// The self-contained HTML page (no external references).
std::string inspectionHtml(const InspectionResult& result, const InspectionSummary& summary,
                           const ReportOptions& options = {});

/// Writes `out_dir`/report.json, report.html and deviation.ply, each atomically (the folder
/// is created). Throws IoError when a file cannot be written, InputError for bad options.
void writeInspectionReport(const std::string& out_dir, const InspectionResult& result,
                           const InspectionSummary& summary, const ReportOptions& options = {});

/// RFC 4648 base64 of `bytes` (for data URIs).
std::string base64Encode(const std::string& bytes);

}  // namespace vdbscan
