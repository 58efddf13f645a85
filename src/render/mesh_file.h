// Target meshes from files and the procedural satellite written out as a file.
//
// LoadMeshFile reads OBJ, glTF 2.0 (.gltf/.glb), STL and PLY through assimp; mesh_file.cc is the
// only file that includes assimp headers (as renderer.cc is for Embree).  A file's vertices
// (mesh frame M, file units) go to the target body frame T as
//   p_T = dcm_TM · (scale · p_M) + r_MT_T                                        (M1)
// and every file mesh becomes one TriangleMesh with its material: diffuse colour (or diffuse
// texture), Blinn–Phong specular colour and exponent, emission; docs/rendering.md § Mesh targets
// lists the defaults used where the file has none.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/scenario.h"
#include "core/types.h"
#include "render/satellite.h"

namespace rcvs::render {

/// Where a mesh file sits in the target body frame, (M1).
struct MeshPlacement {
  double scale_m = 1.0;            ///< [m] metres per file unit
  Mat3 dcm_TM = Mat3::Identity();  ///< [-] mesh-frame components → target-frame components
  Vec3 r_MT_T = Vec3::Zero();      ///< [m] origin of M relative to T, T components

  /// target.mesh_scale_m, mesh_sigma_TM, mesh_r_MT_T_m.
  static MeshPlacement FromConfig(const TargetConfig& target);
};

/// The triangles of a mesh file placed by (M1), one part per file mesh (points and lines are
/// dropped).  Throws InputError "<path>: <problem>" for a missing or unreadable file, a file
/// without triangles, a vertex that is not finite, or a diffuse texture that cannot be read.
std::vector<TriangleMesh> LoadMeshFile(const std::string& path, const MeshPlacement& placement);

/// [m] the largest vertex distance from the origin of T.
double BoundingRadius(const std::vector<TriangleMesh>& parts);

/// Writes parts as Wavefront OBJ (vertices in T, metres, one object per part) and its material
/// library beside it (same stem, .mtl: Kd, Ks, Ns, Ke).  Throws RunError if it cannot write.
void WriteObj(const std::vector<TriangleMesh>& parts, const std::filesystem::path& obj_path);

}  // namespace rcvs::render
