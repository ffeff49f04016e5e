// `vdbscan info PATH`: what is in a workspace .vdb, a mesh file, or a data-set folder.
#include <filesystem>
#include <sstream>

#include "command.h"
#include "mesh_report.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/io/dataset.h"
#include "vdbscan/io/mesh_io.h"

namespace vdbscan::cli {
namespace {

struct InfoOptions {
  std::string path;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Describe a workspace (.vdb), a mesh (.ply .obj .stl .off) or a data-set folder.\n"
      "Example: vdbscan info out/workspace.vdb --json info.json");
  app.add_option("PATH", opt.path, "A .vdb workspace, a mesh file, or a data-set folder")->required();
}

std::string fmt3(const openvdb::Vec3d& v) {
  std::ostringstream ss;
  ss << v[0] << " " << v[1] << " " << v[2];
  return ss.str();
}

int infoWorkspace(Context& ctx) {
  const Workspace ws = Workspace::load(opt.path);
  auto& s = ctx.report["summary"];
  s["kind"] = "workspace";
  const openvdb::Vec3d vs = ws.voxelSize();
  const openvdb::Vec3d origin = ws.transform().indexToWorld(openvdb::Vec3d(0));
  s["voxel_size"] = {vs[0], vs[1], vs[2]};
  s["origin"] = {origin[0], origin[1], origin[2]};
  s["metadata"] = nlohmann::json::object();
  for (const auto& [k, v] : ws.allMeta()) s["metadata"][k] = v;
  s["grids"] = nlohmann::json::array();
  ctx.print(opt.path + ": workspace, voxel size " + fmt3(vs) + ", origin " + fmt3(origin) +
            (ws.meta("units").empty() ? "" : " (" + ws.meta("units") + ")"));
  for (const auto& [k, v] : ws.allMeta()) ctx.print("  meta " + k + " = " + v);
  for (const auto& name : ws.names()) {
    const auto grid = ws.base(name);
    const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    nlohmann::json g;
    g["name"] = name;
    g["type"] = grid->type();
    g["active_voxels"] = grid->activeVoxelCount();
    g["memory_bytes"] = grid->memUsage();
    if (!box.empty()) {
      g["index_bbox"] = {{box.min().x(), box.min().y(), box.min().z()},
                         {box.max().x(), box.max().y(), box.max().z()}};
    }
    s["grids"].push_back(g);
    std::ostringstream line;
    line << "  grid " << name << ": " << grid->type() << ", " << grid->activeVoxelCount()
         << " active voxels, " << grid->memUsage() / 1024 << " KiB";
    if (!box.empty()) line << ", index box " << box.min() << " - " << box.max();
    ctx.print(line.str());
  }
  return kExitOk;
}

int infoMesh(Context& ctx) {
  const Mesh mesh = readMesh(opt.path);
  const MeshTopology t = analyzeTopology(mesh);
  const Eigen::AlignedBox3d box = mesh.bounds();
  auto& s = ctx.report["summary"];
  s["kind"] = "mesh";
  s.update(meshFacts(mesh, t));
  s["attributes"] = {
      {"normals", mesh.hasNormals()}, {"colors", mesh.hasColors()}, {"labels", mesh.hasLabels()}};
  if (!box.isEmpty()) {
    s["bounds"] = {{box.min().x(), box.min().y(), box.min().z()},
                   {box.max().x(), box.max().y(), box.max().z()}};
  }
  const double area = surfaceArea(mesh), volume = enclosedVolume(mesh);
  s["area"] = area;
  s["volume"] = volume;
  std::ostringstream line;
  line << opt.path << ": mesh, " << mesh.vertices.size() << " vertices, " << mesh.triangles.size()
       << " triangles, " << mesh.quads.size() << " quads";
  ctx.print(line.str());
  if (!box.isEmpty()) {
    ctx.print("  bounds " + fmt3(openvdb::Vec3d(box.min().data())) + " - " +
              fmt3(openvdb::Vec3d(box.max().data())));
  }
  ctx.print("  " + meshFactsLine(t));
  std::ostringstream integrals;
  integrals << "  area " << area << ", enclosed volume " << volume;
  ctx.print(integrals.str());
  return kExitOk;
}

int infoDataset(Context& ctx) {
  const Dataset ds = openDataset(opt.path);
  auto& s = ctx.report["summary"];
  s["kind"] = "dataset";
  s["images"] = ds.size();
  s["masks"] = ds.mask_paths.size();
  s["camera_file"] = ds.camera_file;
  s["units"] = ds.units;
  s["good_views"] = ds.goodViews().size();
  if (!ds.cameras.empty()) s["image_size"] = {ds.cameras[0].width(), ds.cameras[0].height()};
  ctx.print(opt.path + ": data set, " + std::to_string(ds.size()) + " images, " +
            (ds.hasMasks() ? std::to_string(ds.mask_paths.size()) + " masks" : "no masks") +
            ", cameras from " + ds.camera_file);
  if (!ds.cameras.empty()) {
    const Camera& c = ds.cameras[0];
    std::ostringstream line;
    line << "  image size " << c.width() << "x" << c.height() << ", first camera fx " << c.fx() << " fy "
         << c.fy() << " centre " << c.center().transpose();
    ctx.print(line.str());
  }
  if (!ds.good_silhouette.empty()) {
    ctx.print("  " + std::to_string(ds.goodViews().size()) + " views listed as good in " +
              ds.good_silhouette_file);
  }
  return kExitOk;
}

int run(Context& ctx) {
  ctx.addInput(opt.path);
  ctx.report["parameters"]["path"] = opt.path;
  namespace fs = std::filesystem;
  if (!fs::exists(opt.path)) throw IoError(opt.path + ": no such file or folder");
  std::string ext = fs::path(opt.path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (fs::is_directory(opt.path)) return infoDataset(ctx);
  if (ext == ".vdb") return infoWorkspace(ctx);
  if (ext == ".ply" || ext == ".obj" || ext == ".stl" || ext == ".off") return infoMesh(ctx);
  throw InputError(opt.path + ": not a .vdb workspace, a mesh or a data-set folder");
}

const bool registered =
    registerCommand({"info", "Describe a workspace, a mesh or a data set", 90, setup, run});

}  // namespace
}  // namespace vdbscan::cli
