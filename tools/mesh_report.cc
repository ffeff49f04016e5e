#include "mesh_report.h"

#include <sstream>

namespace vdbscan::cli {

nlohmann::json meshFacts(const Mesh& mesh, const MeshTopology& t) {
  return {{"vertices", mesh.vertices.size()},
          {"triangles", mesh.triangles.size()},
          {"quads", mesh.quads.size()},
          {"closed", t.closed},
          {"manifold", t.manifold},
          {"oriented", t.oriented},
          {"boundary_edges", t.boundary_edges},
          {"nonmanifold_edges", t.nonmanifold_edges},
          {"nonmanifold_vertices", t.nonmanifold_vertices},
          {"components", t.components},
          {"euler_characteristic", t.euler_characteristic},
          {"genus", t.genus}};
}

std::string meshFactsLine(const MeshTopology& t) {
  std::ostringstream s;
  s << (t.closed ? "closed" : "OPEN (" + std::to_string(t.boundary_edges) + " boundary edges)") << ", "
    << (t.manifold ? "manifold" : "NOT manifold") << ", " << (t.oriented ? "oriented" : "NOT oriented") << ", "
    << t.components << " component(s), Euler characteristic " << t.euler_characteristic;
  if (t.genus >= 0) s << ", genus " << t.genus;
  return s.str();
}

}  // namespace vdbscan::cli
