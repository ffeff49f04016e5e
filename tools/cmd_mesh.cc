// `vdbscan mesh WORKSPACE.vdb --grid NAME --out MESH`: dual marching cubes of one grid.
#include <sstream>

#include "command.h"
#include "mesh_report.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/workspace.h"
#include "vdbscan/geometry/mesh_topology.h"
#include "vdbscan/io/mesh_io.h"
#include "vdbscan/mesh/dual_marching_cubes.h"

namespace vdbscan::cli {
namespace {

struct MeshCommandOptions {
  std::string input;
  std::string grid;
  std::string out;
  std::string inside = "auto";
  std::string colors;
  std::string labels;
  MesherOptions mesher;  ///< --iso, --sharp, --triangles, --no-normals
} opt;

void setup(CLI::App& app) {
  app.description(
      "Extract the surface of one grid of a workspace (or of any .vdb) as a watertight,\n"
      "manifold mesh by dual marching cubes (docs/mesher.md): one vertex per marching-cubes\n"
      "patch, one quad per grid edge that crosses the iso value. Float and double grids are\n"
      "meshed at --iso; bool and mask grids as the boundary of their active voxels.\n"
      "A sample equal to the iso value counts as inside. The output format follows the\n"
      "extension of --out (.ply keeps normals, colours and labels; .obj; .stl).\n"
      "Examples:\n"
      "  vdbscan mesh out/workspace.vdb --grid sdf --out out/mesh.ply\n"
      "  vdbscan mesh ct.vdb --grid density --iso 1590 --inside above --sharp --out bone.ply");
  app.add_option("WORKSPACE", opt.input, "A workspace .vdb (or any .vdb file)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--grid", opt.grid, "Grid to mesh (default: the only grid of the file, else 'sdf')");
  app.add_option("--out", opt.out, "Output mesh (.ply, .obj or .stl)")->required();
  app.add_option("--iso", opt.mesher.iso, "Iso value in the grid's units (ignored for masks)")
      ->capture_default_str();
  app.add_option("--inside", opt.inside,
                 "Which side is inside: 'below' (level sets, distances: value <= iso), 'above' (CT "
                 "density: value >= iso), or 'auto' (above for fog volumes and grids named "
                 "'density', else below)")
      ->check(CLI::IsMember({"auto", "above", "below"}));
  app.add_flag("--sharp", opt.mesher.sharp_features,
               "Sharp features: place vertices by a QEF of the tangent planes (keeps edges and corners)");
  app.add_flag("--triangles", opt.mesher.triangles, "Write triangles instead of quads");
  app.add_option("--colors", opt.colors, "Vec3s grid of per-vertex colours (0..1 or 0..255)");
  app.add_option("--labels", opt.labels, "Int32 grid of per-face labels (value at the inside sample)");
  app.add_flag_function(
      "--no-normals", [](std::int64_t) { opt.mesher.normals = false; }, "Do not compute vertex normals");
}

int run(Context& ctx) {
  checkOutputPath(opt.out, "--out");
  Workspace ws = [&] {
    Timer t(ctx, "load");
    return Workspace::load(opt.input);
  }();
  ctx.addInput(opt.input);
  std::string name = opt.grid;
  if (name.empty()) {
    const auto names = ws.names();
    name = names.size() == 1 ? names.front() : "sdf";
  }
  const openvdb::GridBase::Ptr base = [&] {
    try {
      return ws.base(name);
    } catch (const InputError& e) {
      throw InputError(opt.input + ": " + e.what());  // say which file has no such grid
    }
  }();

  MesherOptions mo = opt.mesher;
  mo.parallelism = ctx.parallelism;
  if (opt.inside == "auto") {
    mo.inside_above = base->getGridClass() == openvdb::GRID_FOG_VOLUME || name == "density";
  } else {
    mo.inside_above = opt.inside == "above";
  }
  DualMarchingCubes mesher(mo);
  if (!opt.colors.empty()) mesher.setColorGrid(ws.get<openvdb::Vec3SGrid>(opt.colors));
  if (!opt.labels.empty()) mesher.setLabelGrid(ws.get<openvdb::Int32Grid>(opt.labels));

  Mesh mesh;
  MesherSummary summary;
  {
    Timer t(ctx, "mesh");
    if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) {
      mesh = mesher.mesh(*g, &summary, ctx.progress);
    } else if (auto g = openvdb::gridPtrCast<openvdb::DoubleGrid>(base)) {
      mesh = mesher.mesh(*g, &summary, ctx.progress);
    } else if (auto g = openvdb::gridPtrCast<openvdb::BoolGrid>(base)) {
      mesh = meshMask(*g, mo, &summary, ctx.progress);
    } else if (auto g = openvdb::gridPtrCast<openvdb::MaskGrid>(base)) {
      mesh = meshMask(*g, mo, &summary, ctx.progress);
    } else {
      throw InputError(opt.input + ": grid '" + name + "' is of type " + base->type() +
                       "; mesh takes float, double, bool or mask grids");
    }
  }
  if (mesh.empty()) {
    std::ostringstream os;
    os << opt.input << ": grid '" << name << "' has no surface at iso " << mo.iso << " (inside "
       << (mo.inside_above ? "above" : "below") << ")";
    throw InputError(os.str());
  }
  MeshTopology topo;
  {
    Timer t(ctx, "check");
    topo = analyzeTopology(mesh);
  }
  {
    Timer t(ctx, "write");
    writeMesh(opt.out, mesh);
  }
  ctx.addOutput(opt.out);

  auto& p = ctx.report["parameters"];
  p["grid"] = name;
  p["iso"] = mo.iso;
  p["inside"] = mo.inside_above ? "above" : "below";
  p["sharp"] = mo.sharp_features;
  p["triangles"] = mo.triangles;
  p["threads"] = ctx.parallelism.threads;
  auto& s = ctx.report["summary"];
  s.update(summary.toJson());
  s.update(meshFacts(mesh, topo));
  s["area"] = surfaceArea(mesh);
  s["volume"] = enclosedVolume(mesh);
  std::ostringstream line;
  line << opt.out << ": " << mesh.vertices.size() << " vertices, " << mesh.quads.size() << " quads, "
       << mesh.triangles.size() << " triangles; " << meshFactsLine(topo) << "; meshed in " << summary.seconds
       << " s";
  ctx.print(line.str());
  return kExitOk;
}

const bool registered =
    registerCommand({"mesh", "Mesh a grid (dual marching cubes): watertight, manifold", 60, setup, run});

}  // namespace
}  // namespace vdbscan::cli
