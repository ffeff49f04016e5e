// Procedural ground-truth scenes for the simulator: watertight, manifold triangle meshes with
// faces ordered counter-clockwise seen from outside (outward normals), in metres, with their
// analytic volume, area and genus, so that every reconstruction has an exact answer.
//
// Frame: world z is "up" (the turntable axis); every scene is centred on the origin except
// `bowl` (rim at z = 0, opening towards +z) and `city` (standing on the plane z = 0).
//
// | name        | shape                                                   | genus | parts |
// |-------------|---------------------------------------------------------|-------|-------|
// | sphere      | radius 0.05                                             | 0     | 1     |
// | torus       | major radius 0.04, tube radius 0.015, axis z            | 1     | 1     |
// | box         | 0.08 x 0.06 x 0.04                                      | 0     | 1     |
// | box-holes   | 0.10 x 0.03 x 0.04 slab, `holes` square holes along y   | holes | 1     |
// | box-dent    | 0.08 x 0.08 x 0.05 block, 0.04 x 0.04 x 0.025 pit on top | 0     | 1     |
// | bowl        | hemispherical shell, outer radius 0.05, inner 0.04      | 0     | 1     |
// | test-part   | the CT paper's aluminium block, 0.01 x 0.04 x 0.09      | 0     | 1     |
// | city        | three disjoint boxes on z = 0 hiding each other         | 0     | 3     |
//
// All lengths are multiplied by SceneOptions::scale.
#pragma once

#include <string>
#include <vector>

#include "vdbscan/geometry/mesh.h"

namespace vdbscan {

/// How to build a procedural scene.
struct SceneOptions {
  /// Multiplies every length (1 = metres as in the table above; 1000 = millimetres).
  double scale = 1.0;
  /// Segments around the circumference of curved scenes (sphere, torus, bowl); the tube of the
  /// torus and the meridians of the sphere use half as many. At least 8. The faceted surface
  /// is inscribed in the smooth one, so its volume is short by O(1 / resolution^2): at 64,
  /// 0.40 % for the sphere and the bowl, 0.80 % for the torus.
  int resolution = 64;
  /// Number of through-holes of `box-holes` (1..8); its genus.
  int holes = 3;

  /// Throws InputError naming the bad field.
  void validate() const;
};

/// Analytic facts about a scene (for the smooth shape when the mesh only approximates it).
struct SceneInfo {
  std::string name;
  std::string units = "m";  ///< "m" times SceneOptions::scale; "" for a mesh file
  /// Enclosed volume (units^3) and surface area (units^2); for curved scenes those of the
  /// smooth shape (the mesh is inscribed and slightly smaller); negative when unknown.
  double volume = -1;
  double area = -1;
  /// Sum of the genera of the components; -1 when unknown (mesh files).
  int genus = -1;
  /// Number of connected closed components; -1 when unknown.
  int components = -1;
  /// True when `volume` and `area` are exact for the mesh itself (polyhedral scenes).
  bool exact = false;
};

/// The built-in scene names, in the order of the table above.
std::vector<std::string> sceneNames();

/// Whether `name` is one of sceneNames().
bool isSceneName(const std::string& name);

/// Builds a built-in scene. Throws InputError listing the valid names for an unknown one, and
/// for invalid options.
Mesh makeScene(const std::string& name, const SceneOptions& options = {});

/// The analytic facts of a built-in scene built with `options` (same errors as makeScene).
SceneInfo sceneInfo(const std::string& name, const SceneOptions& options = {});

/// A built-in scene by name, or else a mesh file (PLY, OBJ, STL, OFF) read with readMesh
/// (io/mesh_io.h), triangulated and scaled by `options.scale`. `info` (optional) receives
/// sceneInfo() for a built-in scene, or for a file its name with the facts left unknown.
/// Throws InputError when `name_or_path` is neither a scene name nor an existing file (the
/// message lists the valid names), and whatever readMesh throws for a bad file.
Mesh loadScene(const std::string& name_or_path, const SceneOptions& options = {}, SceneInfo* info = nullptr);

}  // namespace vdbscan
