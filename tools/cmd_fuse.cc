// `vdbscan fuse SCANS --out DIR`: occlusion-labelled fusion of range scans on the carving
// engine (docs/range-scans.md).
#include <filesystem>
#include <sstream>

#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/fusion/fusion.h"
#include "vdbscan/fusion/fusion_workspace.h"
#include "vdbscan/geometry/mesh_render.h"
#include "vdbscan/io/image_io.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/io/range_io.h"
#include "view_output.h"

namespace vdbscan::cli {
namespace {

struct FuseCliOptions {
  std::string scans;
  std::string out;
  std::string workspace;
  std::vector<double> box;
  FusionOptions fusion;
  RangeReadOptions read;
  bool no_view = false;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Fuse range scans into one solid with labelled space and a tagged surface (Reed & Allen):\n"
      "each scan's solid (its imaged surface swept away from the sensor) is intersected with\n"
      "the model on the sparse carving engine. Writes to --out:\n"
      "  mesh.ply        the solid's surface (dual marching cubes), face property 'label':\n"
      "                  1 = imaged (a scan saw it), 0 = occlusion (bounds space no scan saw)\n"
      "  workspace.vdb   grids 'solid' (BoolGrid, active = may be occupied) and 'labels'\n"
      "                  (Int32Grid: 0 unknown, 1 free, 2 occupied); with --tsdf also 'tsdf'\n"
      "                  and 'tsdf_weight' (FloatGrids), and the mesh follows the TSDF's zero\n"
      "                  crossing where it is defined inside the solid\n"
      "  preview.png     the mesh from the first scan's camera, imaged green, occlusion red\n"
      "  report.json     per scan: time, returns, voxels carved, imaged and occlusion area\n"
      "SCANS is a 3DMatch / 7-Scenes scene folder (camera-intrinsics.txt, seq-NN/frame-NNNNNN.\n"
      "depth.png in mm + frame-NNNNNN.pose.txt camera-to-world) or a TUM RGB-D sequence\n"
      "(depth/*.png at 1/5000 m, groundtruth.txt) or a folder of PLY point clouds\n"
      "(cloud-NNNNNN.ply in the sensor frame + cloud-NNNNNN.pose.txt sensor-to-world); 3DMatch\n"
      "frames may also be .depth.pfm or .depth.exr (float, world units). Laser stripe scans:\n"
      "stripe-scanner.txt + stripe-NNNNNN.range.pfm with stripe-NNNNNN.pose.txt; line scans\n"
      "(turntable or arm): line-scanner.txt + line-NNNNNN.range.pfm with line-NNNNNN.poses.txt\n"
      "(one profile-to-world 3x4 per row); see docs/formats.md.\n"
      "--workspace adds the scans to an earlier result (carving inside its solid).\n"
      "Example:\n"
      "  vdbscan simulate range --scene city --views 8 --out data/city\n"
      "  vdbscan fuse data/city --voxel-size 0.002 --out city-fused");
  app.add_option("SCANS", opt.scans,
                 "Scan folder (3DMatch scene, TUM sequence, PLY clouds, stripe or line scans)")
      ->required();
  app.add_option("--out", opt.out, "Output folder (created)")->required();
  FusionOptions& f = opt.fusion;
  app.add_option("--voxel-size", f.voxel_size, "Voxel edge, world units (0 = from --resolution)")
      ->capture_default_str();
  app.add_option("--resolution", f.resolution,
                 "Voxels along the working box's longest side when --voxel-size is 0")
      ->capture_default_str();
  app.add_option("--box", opt.box,
                 "Working box x0,y0,z0,x1,y1,z1, world units (default: the returns' bounds)")
      ->delimiter(',')
      ->expected(6);
  app.add_option("--padding", f.padding, "Voxels added around the automatic box")->capture_default_str();
  app.add_option("--max-range", f.range.max_range, "Largest trusted reading, world units (0 = no limit)")
      ->capture_default_str();
  addEnumOption(app, "--no-return", f.range.no_return,
                "Pixels without a return: unknown, or free up to --max-range");
  app.add_option("--margin", f.range.surface_margin,
                 "Free space ends this far in front of each reading, world units")
      ->capture_default_str();
  app.add_option("--depth-scale", opt.read.depth_scale,
                 "PNG depth values per world unit (0 = the layout's: 3DMatch 1000, TUM 5000)")
      ->capture_default_str();
  app.add_option("--max-time-difference", opt.read.max_time_difference,
                 "TUM: largest depth-to-pose gap, seconds")
      ->capture_default_str();
  addEnumOption(app, "--cloud-frame", opt.read.cloud_frame,
                "PLY clouds: the frame of their points, sensor or world (moved by the inverse pose)");
  app.add_option("--workspace", opt.workspace, "Earlier workspace.vdb of `fuse` to add the scans to");
  addNoViewFlag(app, &opt.no_view);
  app.add_flag("--tsdf", f.tsdf,
               "Integrate a truncated signed distance and mesh the imaged surfaces from it (sub-voxel)");
  app.add_option("--tsdf-truncation", f.tsdf_truncation, "TSDF truncation, voxels (>= 1)")
      ->capture_default_str();
}

/// The mesh with one vertex per face corner, coloured by the face's tag, for the preview.
Mesh tagColoured(const Mesh& tagged) {
  Mesh t = tagged;
  t.triangulate();
  Mesh out;
  for (std::size_t f = 0; f < t.triangles.size(); ++f) {
    const bool imaged = t.triangle_labels[f] == static_cast<int>(SurfaceTag::Imaged);
    const Color c = imaged ? Color{70, 170, 80} : Color{210, 70, 60};
    const int base = static_cast<int>(out.vertices.size());
    for (int k = 0; k < 3; ++k) {
      out.vertices.push_back(t.vertices[t.triangles[f][k]]);
      out.colors.push_back(c);
    }
    out.triangles.emplace_back(base, base + 1, base + 2);
  }
  return out;
}

/// The camera a scan is shown from: a depth camera's own; for a fan sensor a 320 x 240 pinhole
/// at the sensor's origin (a line scan's first profile) aimed at the mesh (a fan has no
/// pinhole image).
Camera previewCamera(const DepthImage& scan, const Mesh& mesh) {
  if (scan.model == RangeModel::Pinhole) return scan.camera;
  const Eigen::Vector3d origin = scan.sensorFromWorld(0).inverse().translation();
  const Eigen::Vector3d target =
      mesh.vertices.empty() ? scan.point(scan.width() / 2, 0, 1.0) : mesh.bounds().center();
  // Up: the image up of the ring camera the simulator derives the sensor from (a stripe
  // scanner's -y, its sweep direction being image down; a line scanner's fan axis x).
  const Eigen::Matrix3d axes = scan.sensorFromWorld(0).linear().transpose();
  const Eigen::Vector3d up =
      scan.model == RangeModel::Stripe ? Eigen::Vector3d(-axes.col(1)) : Eigen::Vector3d(axes.col(0));
  Eigen::Matrix3d K;
  K << 300, 0, 159.5, 0, 300, 119.5, 0, 0, 1;
  Camera c = Camera::lookAt(origin, target, up, K, 320, 240);
  c.setName(scan.camera.name());
  return c;
}

int run(Context& ctx) {
  FusionOptions fo = opt.fusion;
  fo.parallelism = ctx.parallelism;
  if (!opt.box.empty()) {
    fo.box_min = openvdb::Vec3d(opt.box[0], opt.box[1], opt.box[2]);
    fo.box_max = openvdb::Vec3d(opt.box[3], opt.box[4], opt.box[5]);
    for (int a = 0; a < 3; ++a) {
      if (!(fo.box_max[a] > fo.box_min[a])) throw InputError("--box: x1, y1, z1 must exceed x0, y0, z0");
    }
  }
  fo.validate();
  RangeSequence seq;
  {
    Timer t(ctx, "read");
    seq = readRangeScans(opt.scans, opt.read);
  }
  ctx.addInput(opt.scans);
  if (seq.layout == "ply" && fo.range.no_return == NoReturn::Free)
    throw InputError(
        "--no-return free: point clouds (" + opt.scans +
        ") have no 'no return'; the empty pixels of their virtual images are gaps between points");
  FusionResult previous;
  if (!opt.workspace.empty()) {
    Timer t(ctx, "read_workspace");
    previous = fusionFromWorkspace(Workspace::load(opt.workspace), opt.workspace);
    ctx.addInput(opt.workspace);
  }
  FusionSummary s;
  FusionResult r;
  {
    Timer t(ctx, "fuse");
    r = previous.solid ? addScans(previous, seq.scans, fo, &s, ctx.progress)
                       : fuseScans(seq.scans, fo, &s, ctx.progress);
  }

  makeDirectories(opt.out);
  const ResultFolder files(opt.out);
  {
    Timer t(ctx, "write");
    writeMesh(files.mesh, r.mesh);
    fusionWorkspace(r, fo, seq.layout,
                    "vdbscan " VDBSCAN_VERSION " fuse of " + std::to_string(seq.scans.size()) + " " +
                        seq.layout + " scans of " + opt.scans +
                        (opt.workspace.empty() ? "" : " added to " + opt.workspace))
        .save(files.workspace);
    MeshPreviewOptions po;
    po.parallelism = ctx.parallelism;
    writeImage(files.preview, toBgrMat(renderMeshPreview(tagColoured(r.mesh),
                                                         previewCamera(seq.scans.front(), r.mesh), po)));
  }
  for (const auto& p : {files.mesh, files.workspace, files.preview}) ctx.addOutput(p);
  ctx.writeReportTo(files.report);
  ctx.report["parameters"] = fo.toJson();
  ctx.report["parameters"]["layout"] = seq.layout;
  ctx.report["parameters"]["depth_scale"] = opt.read.depth_scale;
  ctx.report["parameters"]["cloud_frame"] = toString(opt.read.cloud_frame);
  ctx.report["summary"] = s.toJson();
  ctx.report["summary"]["skipped_without_pose"] = seq.skipped_without_pose;
  writeViewHtml(
      ctx, (std::filesystem::path(opt.out) / "view.html").string(), opt.no_view,
      [&] {
        CameraSet cameras;
        for (const auto& scan : seq.scans) cameras.push_back(previewCamera(scan, r.mesh));
        return fusionScene(r.mesh, "fuse: " + std::filesystem::path(opt.scans).filename().string(), cameras);
      },
      "fuse");
  ctx.print(s.briefReport());
  ctx.print("wrote " + files.mesh + ", " + files.workspace + ", " + files.preview + ", " + files.report);
  return kExitOk;
}

const bool registered = registerCommand(
    {"fuse", "Range scans -> labelled solid and imaged/occlusion-tagged mesh", 28, setup, run});

}  // namespace
}  // namespace vdbscan::cli
