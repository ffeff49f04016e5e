#include "vdbscan/turntable/reconstruct.h"

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_ops.h"
#include "vdbscan/geometry/mesh_render.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan {

namespace {

/// Reprojection IoU below which a view is named in a warning.
constexpr double kPoorIoU = 0.9;

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

void ReconstructOptions::validate() const {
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
    line << " (" << photo.method << " carved " << photo.carved_voxels << " of the hull's " << hull_voxels
         << " in " << photo.passes.size() << (photo.method == "space-carving" ? " sweeps, " : " passes, ")
         << toString(photo.termination) << ")";
  }
  line << ", mesh " << mesh_vertices << " vertices " << mesh_triangles + mesh_quads << " faces ("
       << topology.briefReport() << ")";
  line.precision(3);
  if (!view_iou.empty())
    line << ", reprojection IoU " << min_iou << "-" << *std::max_element(view_iou.begin(), view_iou.end());
  if (unseen_surface_fraction >= 0)
    line << ", " << 100.0 * unseen_surface_fraction << " % of the surface unseen";
  line.precision(6);
  line << ", " << total_s << " s";
  if (hull.stray_pieces > 0) {
    line << "; dropped " << hull.stray_pieces << " stray piece(s) of volume " << hull.stray_volume
         << " seen by at most " << hull.stray_most_views << " of the " << hull.views << " views";
  }
  for (const auto& w : warnings) line << "\n  warning: " << w;
  return line.str();
}

nlohmann::json ReconstructSummary::toJson() const {
  const openvdb::Vec3d vs = hull.voxel_size;
  nlohmann::json iou = nlohmann::json::object();
  for (std::size_t v = 0; v < view_iou.size(); ++v)
    iou[v < view_names.size() ? view_names[v] : std::to_string(v)] = view_iou[v];
  return {{"status", status()},
          {"warnings", warnings},
          {"images", images},
          {"views_used", views_used.size()},
          {"view_indices", views_used},
          {"masks", masks_source},
          {"foreground_fraction", foreground_fraction},
          {"working_box",
           {{hull.box.min().x(), hull.box.min().y(), hull.box.min().z()},
            {hull.box.max().x(), hull.box.max().y(), hull.box.max().z()}}},
          {"box_source", hull.box_source},
          {"touches_box", touches_box},
          {"min_views", hull.min_views},
          {"stray_pieces", hull.stray_pieces},
          {"stray_volume", hull.stray_volume},
          {"stray_most_views", hull.stray_most_views},
          {"resolution", {hull.resolution.x(), hull.resolution.y(), hull.resolution.z()}},
          {"voxel_size", {vs[0], vs[1], vs[2]}},
          {"kept_voxels", kept_voxels},
          {"volume", hull.volume},
          {"mesh", meshFactsJson(mesh_vertices, mesh_triangles, mesh_quads, topology)},
          {"components", topology.components},
          {"view_iou", iou},
          {"min_iou", min_iou},
          {"mean_iou", mean_iou},
          {"unseen_vertices", colorize.unseen_vertices},
          {"color_source", color_source},
          {"unseen_surface_fraction", unseen_surface_fraction},
          {"carve", hull.carve.briefReport()},
          {"segmentation", masks_source == "files" ? nlohmann::json() : segmentation.toJson()},
          {"method", method},
          {"support_plane", support_plane},
          {"hull_voxels", hull_voxels},
          {"photo", method != toString(ReconstructMethod::Hull) ? photo.toJson() : nlohmann::json()}};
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
  const bool use_photo = options.method != ReconstructMethod::Hull;
  so.keep_images = options.color || use_photo;
  s.method = toString(options.method);
  so.parallelism = parallelism;
  SilhouetteInputs in = loadSilhouettes(dataset, so, progress);
  s.views_used = in.views;
  s.masks_source = in.masks_source;
  s.foreground_fraction = in.foreground_fraction;
  s.segmentation = in.segmentation;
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
        throw InputError(file + ": method " + toString(options.method) +
                         " needs colour photographs, and this image is grey (or a mask)");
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
    PhotoCarving pc =
        options.method == ReconstructMethod::Gvc
            ? generalizedVoxelColoring(*solid, in.images, in.masks, cameras, po, &s.photo, progress)
            : spaceCarving(*solid, in.images, in.masks, cameras, po, &s.photo, progress);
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
  if (options.color && color) {
    // Photo-consistency coloured every kept surface voxel from exactly the pixels that see it:
    // the mesh takes those colours (no second visibility computation).
    ProgressStage stage(progress, "colouring");
    GridColorOptions go;
    go.unseen = options.colorize.unseen;
    go.parallelism = parallelism;
    colorizeFromGrid(mesh, *color, go, &s.colorize, progress);
    s.color_source = "grid";
  } else if (options.color) {
    ProgressStage stage(progress, "colouring");
    s.color_source = "views";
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

  // The checks a user needs to trust the mesh: does the solid reproject onto the masks it was
  // carved with, is it in one piece, does it reach the working box, how much of it no
  // photograph sees.
  s.warnings = in.warnings;
  s.warnings.insert(s.warnings.end(), s.hull.warnings.begin(), s.hull.warnings.end());
  s.touches_box = s.hull.touches_box;
  if (use_photo) {
    s.warnings.push_back("method " + s.method +
                         " is checked against ground truth on simulated scenes only (docs/turntable.md); "
                         "compare with --method hull before trusting this mesh");
  }
  for (const Camera& cam : cameras) s.view_names.push_back(cam.name());
  {
    ReprojectOptions rp;
    rp.parallelism = parallelism;
    const std::vector<cv::Mat> drawn = reprojectSolid(*solid, cameras, rp, progress);
    std::string poor;
    for (std::size_t v = 0; v < drawn.size(); ++v) {
      s.view_iou.push_back(maskIoU(drawn[v], in.masks[v]));
      if (s.view_iou.back() < kPoorIoU) {
        std::ostringstream one;
        one.precision(3);
        one << (poor.empty() ? "" : ", ") << s.view_names[v] << " " << s.view_iou.back();
        poor += one.str();
      }
    }
    s.min_iou = *std::min_element(s.view_iou.begin(), s.view_iou.end());
    s.mean_iou = std::accumulate(s.view_iou.begin(), s.view_iou.end(), 0.0) / s.view_iou.size();
    if (!poor.empty()) {
      s.warnings.push_back("the solid reprojects poorly onto the masks of view(s) " + poor + " (IoU below " +
                           std::to_string(kPoorIoU).substr(0, 4) +
                           "): masks and cameras disagree there, or the object is cut off");
    }
  }
  if (s.topology.components > 1) {
    s.warnings.push_back("the mesh has " + std::to_string(s.topology.components) +
                         " components: stray pieces that the views do not carve (a --box or a larger "
                         "--min-views drops them) or an object in several parts");
  }
  if (options.color) {
    const std::vector<Eigen::Vector3i> tris = triangleList(mesh);
    double total = 0, unseen = 0;
    for (const auto& t : tris) {
      const double area =
          0.5 *
          (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
      total += area;
      for (int k = 0; k < 3; ++k)
        if (mesh.colors[t[k]] == options.colorize.unseen) unseen += area / 3.0;
    }
    s.unseen_surface_fraction = total > 0 ? unseen / total : 0.0;
  }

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
  std::vector<cv::Mat> masks_used;
  for (const cv::Mat& m : in.masks) masks_used.push_back(m != 0);
  std::vector<std::string> names = s.view_names;
  if (summary) *summary = std::move(s);
  return Reconstruction{std::move(ws), std::move(mesh), std::move(preview), std::move(masks_used),
                        std::move(names)};
}

}  // namespace vdbscan
