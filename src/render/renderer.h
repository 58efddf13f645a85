// Deterministic ray tracer of the target scene: the procedural satellite, a mesh file
// (mesh_file.h) or a test sphere / marker on Intel Embree, the textured Earth intersected
// analytically in double precision, a directional sun with shadow rays, black space, the camera
// of camera.h on +x_B and the sensor model of sensor.h; optionally motion blur, stars (stars.h)
// and the Earth's limb glow.  Embree is an implementation detail of renderer.cc (pimpl).
//
// World frame: the Hill frame H with its origin at the target T (so single-precision Embree
// geometry stays within metres of the origin); the Earth's centre is at (−a, 0, 0)_H.
// docs/rendering.md states the frames, the image axes and the shading equations.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "core/scenario.h"
#include "core/types.h"
#include "camera/camera.h"
#include "render/image.h"
#include "render/mesh_file.h"
#include "render/satellite.h"
#include "render/sensor.h"

namespace rcvs::render {

enum class TargetModel {
  kSatellite,  ///< the procedural satellite of satellite.h
  kSphere,     ///< a diffuse grey sphere (albedo 0.8) of radius sphere_radius_m (Lambert tests)
  kMarker,     ///< a self-luminous sphere of radius sphere_radius_m, radiance 1 (geometry tests)
  kMesh,       ///< the triangles of the mesh file mesh_path, placed by mesh_placement (mesh_file.h)
};
std::string_view to_string(TargetModel m);

struct RenderOptions {
  Vec3 sunHat_N = Vec3(1.0, -1.0, 0.5).normalized();  ///< [-] unit vector towards the sun, N components
  int samples_per_pixel = 4;        ///< [-] N² stratified samples (stratum centres of an N×N grid); a square
  std::uint64_t seed = 1;           ///< [-] sensor-noise seed
  int threads = 1;                  ///< [-] worker threads (results do not depend on it)
  bool cull_by_bounding_ball = true;  ///< rays that pass outside the target's bounding ball skip Embree (the same image; false: every ray is traced)
  TargetModel target = TargetModel::kSatellite;
  double sphere_radius_m = 1.0;     ///< [m] radius for kSphere / kMarker
  bool draw_earth = true;           ///< false: no Earth (neither seen nor casting shadows)
  double earth_rotation_rate_rad_s = 7.2921159e-5;  ///< [rad/s] Earth-fixed frame spins about z_N
  double greenwich_angle0_rad = 0.0;  ///< [rad] angle from x_N to the Greenwich meridian at t = 0
  double earth_albedo_scale = 1.0;  ///< [-] texture value × scale = reflectance
  std::string earth_texture_path = "/usr/share/xplanet/images/earth.jpg";  ///< equirectangular image
  SensorModel sensor;
  SatelliteMaterials materials;     ///< for kSatellite
  std::string mesh_path;            ///< for kMesh
  MeshPlacement mesh_placement;     ///< for kMesh
  // Flight-camera realism (docs/rendering.md § Realism); each off by default.
  double exposure_time_s = 0.0;     ///< [s] motion blur from RenderPose::omega_BN_B over the exposure; 0: none
  bool stars = false;               ///< star background (stars.h)
  double star_magnitude_limit = 6.0;  ///< [mag] faintest star drawn
  double star_gain = 1.0;           ///< [-] star flux multiplier on (ST2)
  bool earth_limb_glow = false;     ///< the atmosphere's glow above the Earth's limb (needs draw_earth)

  /// The scenario's [render] section (sun, samples per pixel, sensor, materials, Earth) and
  /// seeds.base; threads as given.
  static RenderOptions FromScenario(const Scenario& scenario, int threads);

  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// What one image depends on.
struct RenderPose {
  double t = 0.0;                ///< [s] time (orientation of H in N, Earth rotation)
  Vec3 sigma_BN = Vec3::Zero();  ///< [-] ego attitude (camera frame C = B)
  Vec3 r_BT_H = Vec3::Zero();    ///< [m] ego relative to the target, Hill frame
  std::uint64_t noise_seed = 0;  ///< [-] sensor-noise seed of this image; 0: RenderOptions::seed
  Vec3 omega_BN_B = Vec3::Zero();  ///< [rad/s] ego body rate (motion blur; t is mid-exposure)
};

class Renderer {
 public:
  /// Reads orbit, camera and target.sigma_TH from the scenario; builds the Embree scene once.
  /// Throws std::invalid_argument for invalid options, InputError if a texture is unreadable or
  /// the mesh is bad (LoadMeshFile) or larger than the closest range of the relative orbit.
  Renderer(const Scenario& scenario, const RenderOptions& options);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// One image; thread-safe (const), deterministic for the options' seed.
  [[nodiscard]] Image Render(const RenderPose& pose) const;

  const camera::PinholeCamera& camera() const;
  const RenderOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rcvs::render
