#include "vdbscan/fusion/fusion_workspace.h"

#include "vdbscan/core/error.h"

namespace vdbscan {

std::string fusionUnits(const std::string& layout) {
  return layout == "tum" || layout == "3dmatch" ? "m" : "scan world units";
}

Workspace fusionWorkspace(const FusionResult& result, const FusionOptions& options, const std::string& layout,
                          const std::string& provenance) {
  if (!result.solid || !result.labels)
    throw InputError("fusion workspace: the result has no solid or labels");
  Workspace ws(result.solid->transformPtr());
  ws.insert("solid", result.solid);
  ws.insert("labels", result.labels);
  if (result.tsdf) {
    ws.insert("tsdf", result.tsdf);
    ws.insert("tsdf_weight", result.tsdf_weight);
  }
  ws.setMeta("units", fusionUnits(layout));
  ws.setMeta("provenance", provenance);
  ws.setMeta("parameters", options.toJson().dump());
  return ws;
}

FusionResult fusionFromWorkspace(const Workspace& ws, const std::string& what) {
  if (!ws.has("solid") || !ws.has("labels"))
    throw InputError(what + ": not a fused workspace (needs the grids 'solid' and 'labels')");
  FusionResult r;
  r.solid = ws.get<openvdb::BoolGrid>("solid");
  r.labels = ws.get<openvdb::Int32Grid>("labels");
  if (ws.has("tsdf") != ws.has("tsdf_weight"))
    throw InputError(what + ": has only one of the TSDF grids 'tsdf' and 'tsdf_weight'");
  if (ws.has("tsdf")) {
    r.tsdf = ws.get<openvdb::FloatGrid>("tsdf");
    r.tsdf_weight = ws.get<openvdb::FloatGrid>("tsdf_weight");
  }
  return r;
}

}  // namespace vdbscan
