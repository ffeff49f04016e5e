#include "mesh_report.h"

namespace vdbscan::cli {

nlohmann::json meshFacts(const Mesh& mesh, const MeshTopology& t) { return meshFactsJson(mesh, t); }

std::string meshFactsLine(const MeshTopology& t) { return t.briefReport(); }

}  // namespace vdbscan::cli
