#include "vdbscan/turntable/reconstruct.h"

#include <chrono>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_render.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

void ReconstructOptions::validate() const {
  if (method == ReconstructMethod::SpaceCarving) {
    throw InputError("reconstruct: method '" + toString(method) +
                     "' is not available; 'hull' and 'gvc' are (space-carving is planned)");
  }
  hull.validate();
  photo.validate();
  silhouettes.validate();
  colorize.validate();
}

std::string ReconstructSummary::briefReport() const {
  std::ostringstream line;
  line << "from " << views_used.size() << " of " << images << " views (" << masks_source
       << " masks): " << kept_voxels << " voxels at " << hull.resolution.x() << "x" << hull.resolution.y()
       << "x" << hull.resolution.z();
  if (!photo.passes.empty()) {
    line << " (gvc carved " << photo.carved_voxels << " of the hull's " << hull_voxels << " in "
         << photo.passes.size() << " passes, " << toString(photo.termination) << ")";
  }
  line << ", mesh " << mesh_vertices << " vertices " << mesh_triangles + mesh_quads << " faces ("
       << topology.briefReport() << ")"
       << ", " << total_s << " s";
  return line.str();
}

nlohmann::json ReconstructSummary::toJson() const {
  const openvdb::Vec3d vs = hull.voxel_size;
  return {{"images", images},
          {"views_used", views_used.size()},
          {"view_indices", views_used},
          {"masks", masks_source},
          {"foreground_fraction", foreground_fraction},
          {"working_box",
           {{hull.box.min().x(), hull.box.min().y(), hull.box.min().z()},
            {hull.box.max().x(), hull.box.max().y(), hull.box.max().z()}}},
          {"box_source", hull.box_source},
          {"resolution", {hull.resolution.x(), hull.resolution.y(), hull.resolution.z()}},
          {"voxel_size", {vs[0], vs[1], vs[2]}},
          {"kept_voxels", kept_voxels},
          {"volume", hull.volume},
          {"mesh", meshFactsJson(mesh_vertices, mesh_triangles, mesh_quads, topology)},
          {"unseen_vertices", colorize.unseen_vertices},
          {"carve", hull.carve.briefReport()},
          {"method", method},
          {"support_plane", support_plane},
          {"hull_voxels", hull_voxels},
          {"photo", method == toString(ReconstructMethod::Gvc) ? photo.toJson() : nlohmann::json()}};
}

Reconstruction reconstructTurntable(const Dataset& dataset, const ReconstructOptions& options,
                                    ReconstructSummary* summary, Progress* progress) {
  options.validate();
  if (dataset.size() == 0) throw InputError(dataset.folder + ": the data set has no images");
  const Parallelism& parallelism = options.parallelism;
  const auto t_start = std::chrono::steady_clock::now();
  ReconstructSummary s;
  s.images = static_cast<int>(dataset.size());
  auto t0 = std::chrono::steady_clock::now();
  SilhouetteInputOptions so = options.silhouettes;
  const bool use_photo = options.method == ReconstructMethod::Gvc;
  so.keep_images = options.color || use_photo;
  s.method = toString(options.method);
  so.parallelism = parallelism;
  SilhouetteInputs in = loadSilhouettes(dataset, so, progress);
  s.views_used = in.views;
  s.masks_source = in.masks_source;
  s.foreground_fraction = in.foreground_fraction;
  const CameraSet& cameras = in.cameras;
  s.masks_s = since(t0);

  t0 = std::chrono::steady_clock::now();
  VisualHullOptions ho = options.hull;
  ho.parallelism = parallelism;
  s.support_plane = ho.support_plane ? "given" : "none";
  if (!ho.support_plane && options.dataset_support_plane && dataset.support_plane) {
    ho.support_plane = dataset.support_plane;
    s.support_plane = "dataset";
  }
  if (use_photo) {
    // Photo-consistency needs the photographs in colour, of their cameras' size.
    for (std::size_t k = 0; k < in.images.size(); ++k) {
      const std::string& file = dataset.image_paths[in.views[k]];
      const cv::Mat& im = in.images[k];
      bool grey = im.type() != CV_8UC3;
      if (!grey) {
        // Read as BGR, a grey file has three equal channels: it holds no colour evidence.
        cv::Mat ch[3];
        cv::split(im, ch);
        grey = cv::countNonZero(ch[0] != ch[1]) == 0 && cv::countNonZero(ch[1] != ch[2]) == 0;
      }
      if (grey) {
        throw InputError(file + ": method gvc needs colour photographs, and this image is grey (or a mask)");
      }
    }
  }
  openvdb::BoolGrid::Ptr solid = visualHull(in.masks, cameras, ho, &s.hull, progress);
  s.carve_s = since(t0);
  s.hull_voxels = static_cast<std::size_t>(solid->activeVoxelCount());
  if (s.hull_voxels == 0) {
    throw InputError(dataset.folder +
                     ": the silhouettes carve everything away (no common object in the views; "
                     "check the masks and the cameras)");
  }
  openvdb::Vec3SGrid::Ptr color;
  if (use_photo) {
    t0 = std::chrono::steady_clock::now();
    ProgressStage stage(progress, "photo-consistency");
    PhotoConsistencyOptions po = options.photo;
    po.parallelism = parallelism;
    PhotoCarving pc = generalizedVoxelColoring(*solid, in.images, in.masks, cameras, po, &s.photo, progress);
    solid = pc.solid;
    color = pc.color;
    s.photo_s = since(t0);
  }
  s.kept_voxels = static_cast<std::size_t>(solid->activeVoxelCount());
  Workspace ws(solid->transformPtr());
  ws.insert("solid", solid);
  if (color) ws.insert("color", color);

  t0 = std::chrono::steady_clock::now();
  MesherOptions mo;
  mo.triangles = options.triangles;
  mo.sharp_features = options.sharp_features;
  mo.parallelism = parallelism;
  Mesh mesh;
  {
    ProgressStage stage(progress, "meshing");
    mesh = meshMask(*solid, mo, nullptr, progress);
  }
  s.mesh_s = since(t0);

  t0 = std::chrono::steady_clock::now();
  if (options.color) {
    ProgressStage stage(progress, "colouring");
    ColorizeOptions co = options.colorize;
    // The hull's surface is terraced at the voxel scale: a ray leaving a vertex towards a camera
    // may graze the next terrace, so the self-occlusion margin is a few voxels by default.
    if (co.occlusion_margin <= 0) co.occlusion_margin = 3.0 * ws.voxelSize().length();
    co.parallelism = parallelism;
    colorizeFromViews(mesh, in.images, cameras, co, &s.colorize, progress);
  }
  s.color_s = since(t0);
  s.mesh_vertices = mesh.vertices.size();
  s.mesh_triangles = mesh.triangles.size();
  s.mesh_quads = mesh.quads.size();
  s.topology = analyzeTopology(mesh);

  // Preview: the first photograph used beside the reconstruction seen by its camera.
  MeshPreviewOptions preview_options;
  preview_options.parallelism = parallelism;
  const cv::Mat rendered = toBgrMat(renderMeshPreview(mesh, cameras.front(), preview_options));
  cv::Mat photo;
  const cv::Mat& first = in.images.empty() ? in.masks.front() : in.images.front();
  if (first.channels() == 3) {
    photo = first;
  } else {
    cv::cvtColor(first, photo, cv::COLOR_GRAY2BGR);
  }
  cv::Mat preview;
  cv::hconcat(photo, rendered, preview);

  nlohmann::json params = {{"method", toString(options.method)},
                           {"support_plane", s.support_plane},
                           {"resolution", options.hull.resolution},
                           {"voxel_size", options.hull.voxel_size},
                           {"good_views_only", options.silhouettes.good_views_only},
                           {"masks", s.masks_source},
                           {"views", s.views_used}};
  ws.setMeta("provenance", "vdbscan reconstruct " + std::string(VDBSCAN_VERSION) + " of " + dataset.folder);
  ws.setMeta("parameters", params.dump());
  if (!dataset.units.empty()) ws.setMeta("units", dataset.units);
  s.total_s = since(t_start);
  if (summary) *summary = std::move(s);
  return Reconstruction{std::move(ws), std::move(mesh), std::move(preview)};
}

}  // namespace vdbscan
