// The procedural target satellite as triangle meshes in the target body frame T.
//
// Dimensions [m] (docs/rendering.md):
//   bus           box 1.5 (x_T) × 1.0 (y_T) × 1.0 (z_T), centred at the origin, gold foil;
//   solar wings   along ±z_T on 0.25 m booms from the ±z faces; the +z wing has three panels
//                 (0.8 × 0.6 each, gaps 0.05) and the −z wing two; cells face ±y_T;
//   antenna dish  paraboloid of rim radius 0.45, depth 0.15, on a 0.25 m mast on the −x face
//                 (nadir when sigma_TH = 0), offset to +y, opening towards −x_T;
//   asymmetric features: a star-tracker box on the +y face at the (+x, +z) corner, a thruster
//                 cone on the +x face at (−y, −z), and a white payload box on the +x face at (+y, +z).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/scenario.h"
#include "render/image.h"

namespace rcvs::render {

struct Material {
  Eigen::Vector3f albedo = Eigen::Vector3f::Constant(0.5f);  ///< [-] diffuse (Lambert) reflectance per channel
  float specular = 0.0f;    ///< [-] Blinn–Phong specular coefficient k_s
  float shininess = 1.0f;   ///< [-] Blinn–Phong exponent
  float emission = 0.0f;    ///< [-] self-emitted radiance (markers; independent of the sun)
  /// Diffuse texture (mesh files): when set, the albedo at a hit is the texture's value at the
  /// hit's texture coordinates instead of `albedo`.
  std::shared_ptr<const EarthTexture> texture;
};

struct TriangleMesh {
  std::string name;
  std::vector<Eigen::Vector3f> vertices_T;                 ///< [m] in the target body frame
  std::vector<std::array<std::uint32_t, 3>> triangles;     ///< counter-clockwise seen from outside
  Material material;
  std::vector<Eigen::Vector2f> uv;  ///< [-] texture coordinates per vertex (empty: none)
};

/// The materials a scenario may change (paper Sect. II.B: reflections change what the CNN sees).
/// The defaults are the scenario's (RenderConfig, [render]), in single precision: one place for each.
struct SatelliteMaterials {
  Eigen::Vector3f foil_albedo = RenderConfig{}.foil_albedo.cast<float>();  ///< [-] diffuse RGB reflectance of the gold MLI foil (bus)
  float cell_specular = static_cast<float>(RenderConfig{}.cell_specular);    ///< [-] Blinn–Phong k_s of the solar cells
  float cell_shininess = static_cast<float>(RenderConfig{}.cell_shininess);  ///< [-] Blinn–Phong exponent of the solar cells

  /// The materials of the scenario's [render] section.
  static SatelliteMaterials FromConfig(const RenderConfig& rc);
};

/// The satellite above: one mesh per material part.
std::vector<TriangleMesh> BuildSatellite(const SatelliteMaterials& materials = {});

/// Bounding radius of BuildSatellite() about the origin [m].
double SatelliteBoundingRadius();

}  // namespace rcvs::render
