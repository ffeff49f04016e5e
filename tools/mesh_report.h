// What every command reports about a mesh it read or wrote, in one form: the JSON figures and
// the one-line summary (the library's meshFactsJson and MeshTopology::briefReport, under the
// names the commands use).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "vdbscan/geometry/mesh.h"
#include "vdbscan/geometry/mesh_topology.h"

namespace vdbscan::cli {

/// vertices, triangles, quads, closed, manifold, oriented, boundary_edges, nonmanifold_edges,
/// nonmanifold_vertices, components, euler_characteristic, genus (-1 when undefined).
nlohmann::json meshFacts(const Mesh& mesh, const MeshTopology& topology);

/// "closed, manifold, oriented, 1 component(s), Euler characteristic 0, genus 1", with the
/// boundary-edge count when open.
std::string meshFactsLine(const MeshTopology& topology);

}  // namespace vdbscan::cli
