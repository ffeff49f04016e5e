#include "vdbscan/pipeline/reconstruct.h"

#include <opencv2/imgproc.hpp>

#include <chrono>

#include <nlohmann/json.hpp>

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

bool ReconstructOptions::validate(std::string* why) const {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (method != "hull") {
    return fail("reconstruct: method '" + method +
                "' is not available; 'hull' is (space-carving and gvc are planned)");
  }
  std::string inner;
  if (!hull.validate(&inner)) return fail(inner);
  if (!silhouettes.segmentation.validate(&inner)) return fail(inner);
  return true;
}

Reconstruction reconstructTurntable(const Dataset& dataset, const ReconstructOptions& options,
                                    const Parallelism& parallelism, Progress* progress) {
  std::string why;
  if (!options.validate(&why)) throw InputError(why);
  if (dataset.size() == 0) throw InputError(dataset.folder + ": the data set has no images");
  const auto t_start = std::chrono::steady_clock::now();
  ReconstructSummary s;
  s.images = static_cast<int>(dataset.size());
  auto t0 = std::chrono::steady_clock::now();
  SilhouetteInputOptions so = options.silhouettes;
  so.keep_images = options.color;
  SilhouetteInputs in = loadSilhouettes(dataset, so, parallelism, progress);
  s.views_used = in.views;
  s.masks_source = in.masks_source;
  s.foreground_fraction = in.foreground_fraction;
  const CameraSet& cameras = in.cameras;
  s.masks_s = since(t0);

  t0 = std::chrono::steady_clock::now();
  Workspace ws = visualHull(in.masks, cameras, options.hull, &s.hull, parallelism, progress);
  s.carve_s = since(t0);
  const auto solid = ws.get<openvdb::BoolGrid>("solid");
  s.kept_voxels = static_cast<std::size_t>(solid->activeVoxelCount());
  if (s.kept_voxels == 0) {
    throw InputError(dataset.folder + ": the silhouettes carve everything away (no common object in the views; "
                                      "check the masks and the cameras)");
  }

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
    colorizeFromViews(mesh, in.images, cameras, co, &s.colorize, parallelism, progress);
  }
  s.color_s = since(t0);
  s.mesh_vertices = mesh.vertices.size();
  s.mesh_faces = mesh.faceCount();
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

  nlohmann::json params = {{"method", options.method},
                           {"resolution", options.hull.resolution},
                           {"voxel_size", options.hull.voxel_size},
                           {"good_views_only", options.silhouettes.good_views_only},
                           {"masks", s.masks_source},
                           {"views", s.views_used}};
  ws.setMeta("provenance", "vdbscan reconstruct " + std::string(VDBSCAN_VERSION) + " of " + dataset.folder);
  ws.setMeta("parameters", params.dump());
  if (!dataset.units.empty()) ws.setMeta("units", dataset.units);
  s.total_s = since(t_start);
  return Reconstruction{std::move(ws), std::move(mesh), std::move(preview), std::move(s)};
}

}  // namespace vdbscan
