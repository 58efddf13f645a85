// The only file that includes Embree (STYLE: third-party headers stay in .cc files).
#include "render/renderer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "core/error.h"
#include "core/hash.h"
#include "core/io.h"
#include "core/parallel.h"
#include "core/seeds.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "dynamics/hcw.h"
#include "render/satellite.h"
#include "render/stars.h"

namespace rcvs::render {

std::string_view to_string(TargetModel m) {
  switch (m) {
    case TargetModel::kSatellite:
      return "satellite";
    case TargetModel::kSphere:
      return "sphere";
    case TargetModel::kMarker:
      return "marker";
    case TargetModel::kMesh:
      return "mesh";
  }
  return "?";
}

std::optional<std::string> RenderOptions::Validate() const {
  if (!(std::abs(sunHat_N.norm() - 1.0) < 1e-6))
    return "RenderOptions::sunHat_N has norm " + std::to_string(sunHat_N.norm()) + ". Violated: |sunHat_N| = 1";
  const int n = static_cast<int>(std::lround(std::sqrt(static_cast<double>(samples_per_pixel))));
  if (samples_per_pixel < 1 || samples_per_pixel > 256 || n * n != samples_per_pixel)
    return "RenderOptions::samples_per_pixel = " + std::to_string(samples_per_pixel) +
           ". Violated: samples_per_pixel is a square in 1..256";
  if (threads < 1 || threads > 256)
    return "RenderOptions::threads = " + std::to_string(threads) + ". Violated: 1 <= threads <= 256";
  if (!(sphere_radius_m > 0.0 && sphere_radius_m < 100.0))
    return "RenderOptions::sphere_radius_m = " + std::to_string(sphere_radius_m) + ". Violated: 0 < sphere_radius_m < 100";
  if (!(earth_albedo_scale >= 0.0))
    return "RenderOptions::earth_albedo_scale = " + std::to_string(earth_albedo_scale) + ". Violated: >= 0";
  if (target == TargetModel::kMesh && mesh_path.empty()) return "RenderOptions::mesh_path is empty. Violated: set for kMesh";
  if (!(mesh_placement.scale_m > 0.0))
    return "RenderOptions::mesh_placement.scale_m = " + std::to_string(mesh_placement.scale_m) + ". Violated: > 0";
  if (!(exposure_time_s >= 0.0 && exposure_time_s <= 1.0))
    return "RenderOptions::exposure_time_s = " + std::to_string(exposure_time_s) + ". Violated: 0 <= exposure_time_s <= 1";
  if (!(star_magnitude_limit <= 8.0))
    return "RenderOptions::star_magnitude_limit = " + std::to_string(star_magnitude_limit) + ". Violated: <= 8";
  if (!(star_gain >= 0.0)) return "RenderOptions::star_gain = " + std::to_string(star_gain) + ". Violated: >= 0";
  return sensor.Validate();
}

RenderOptions RenderOptions::FromScenario(const Scenario& scenario, int threads) {
  const RenderConfig& rc = scenario.render;
  RenderOptions o;
  o.sunHat_N = rc.sun_direction_N.normalized();
  o.samples_per_pixel = rc.samples_per_pixel;
  o.seed = StageSeed(scenario.seeds.base, "render");
  o.threads = threads;
  o.draw_earth = rc.earth;
  o.earth_albedo_scale = rc.earth_albedo_scale;
  o.sensor = SensorModel::FromConfig(rc);
  o.materials = SatelliteMaterials::FromConfig(rc);
  if (!scenario.target.mesh.empty()) {
    o.target = TargetModel::kMesh;
    o.mesh_path = scenario.target.mesh;
    o.mesh_placement = MeshPlacement::FromConfig(scenario.target);
  }
  o.exposure_time_s = rc.exposure_time_s;
  o.stars = rc.stars;
  o.star_magnitude_limit = rc.star_magnitude_limit;
  o.star_gain = rc.star_gain;
  o.earth_limb_glow = rc.earth_limb_glow;
  return o;
}

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

/// What (E1) needs of a ray origin o and a sphere (c, R): the same for every ray from o (the
/// camera's rays: once per image).
struct SphereFromOrigin {
  Vec3 oc;             // o − c
  double cterm = 0.0;  // |oc|² − R² without cancellation
  SphereFromOrigin(const Vec3& o, const Vec3& c, double R) : oc(o - c) {
    const double ocn = oc.norm();
    cterm = (ocn - R) * (ocn + R);
  }
};

/// Nearest t > 0 with |o + t d − c| = R (|d| = 1), or +inf.   (E1)
double IntersectSphere(const SphereFromOrigin& s, const Vec3& d) {
  const double b = s.oc.dot(d);
  const double disc = b * b - s.cterm;
  if (disc < 0.0) return kInf;
  const double sq = std::sqrt(disc);
  const double t0 = -b - sq;
  if (t0 > 0.0) return t0;
  const double t1 = -b + sq;
  return (s.cterm < 0.0 && t1 > 0.0) ? t1 : kInf;
}
double IntersectSphere(const Vec3& o, const Vec3& d, const Vec3& c, double R) {
  return IntersectSphere(SphereFromOrigin(o, c, R), d);
}

/// exp([θ×]) for θ = ω τ (Rodrigues); exactly the identity for θ = 0, so that a camera at rest
/// renders the same bits with and without motion blur.
Mat3 RotationExp(const Vec3& theta) {
  const double a = theta.norm();
  if (a == 0.0) return Mat3::Identity();
  const Mat3 K = Skew(theta / a);
  return Mat3::Identity() + std::sin(a) * K + (1.0 - std::cos(a)) * K * K;
}

// Limb glow (docs/rendering.md (L4)): peak radiance, colour and scale height of the emission
// above the limb, for rays that pass the Earth at tangent altitude h.
constexpr double kGlowRadiance = 0.25;      // [-] at h = 0 on the day side
constexpr double kGlowScaleHeight_m = 25e3;  // [m]
const Eigen::Vector3d kGlowColour(0.35, 0.55, 1.0);
}  // namespace

struct Renderer::Impl {
  Scenario scenario;
  RenderOptions opt;
  SensorReadout readout{SensorModel{}};  // opt.sensor's
  camera::PinholeCamera camera;
  int n_axis = 2;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Material> materials;  // by geomID
  std::vector<TriangleMesh> textured;  // by geomID: the triangles and uv of textured parts (else empty)
  std::vector<Star> stars;          // opt.stars: the list above star_magnitude_limit
  std::shared_ptr<const EarthTexture> earth;
  double a = 0.0, R = 0.0;  // [m] orbit radius, Earth radius
  double target_radius_m = 0.0;  // [m] every vertex of the target lies within this of the H origin
  // Unit ray direction in C of every sample, pixel after pixel (row-major), the N² strata of a
  // pixel in RenderRow's order: the same for every image, so worked out once (PixelRays' bits).
  // Empty above kMaxRayTable samples (then RenderRow works a row out per image).
  std::vector<Vec3> ray_C;
  static constexpr std::size_t kMaxRayTable = std::size_t{1} << 20;  // 24 MB
  // The pixel cones (with ray_C): the unit ray through each pixel's centre in C, and an angle
  // [rad] that every sample ray of any pixel lies within of its pixel's centre ray.
  std::vector<Vec3> centre_C;
  double cone_rad = 0.0;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  void Fail(const char* what) const {
    throw RunError(std::string("Renderer: Embree ") + what + " failed (error " +
                   std::to_string(static_cast<int>(rtcGetDeviceError(device))) + ")");
  }

  void Build() {
    device = rtcNewDevice("threads=1");
    if (!device) throw RunError("Renderer: rtcNewDevice failed");
    scene = rtcNewScene(device);
    if (!scene) Fail("rtcNewScene");
    const Eigen::Matrix3f dcm_HT = dynamics::MrpToDcm(scenario.target.sigma_TH).transpose().cast<float>();
    if (opt.target == TargetModel::kSatellite || opt.target == TargetModel::kMesh) {
      const std::vector<TriangleMesh> parts = opt.target == TargetModel::kSatellite
                                                  ? BuildSatellite(opt.materials)
                                                  : LoadMeshFile(opt.mesh_path, opt.mesh_placement);
      if (opt.target == TargetModel::kMesh) CheckMeshFitsTheRange(parts);
      target_radius_m = BoundingRadius(parts);
      for (const TriangleMesh& m : parts) {
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                              3 * sizeof(float), m.vertices_T.size()));
        auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                   3 * sizeof(unsigned), m.triangles.size()));
        if (!v || !idx) Fail("rtcSetNewGeometryBuffer");
        for (size_t i = 0; i < m.vertices_T.size(); ++i) {
          const Eigen::Vector3f p_H = dcm_HT * m.vertices_T[i];
          v[3 * i] = p_H.x();
          v[3 * i + 1] = p_H.y();
          v[3 * i + 2] = p_H.z();
        }
        for (size_t i = 0; i < m.triangles.size(); ++i) {
          for (int k = 0; k < 3; ++k) {
            if (m.triangles[i][k] >= m.vertices_T.size()) {
              throw InputError(opt.mesh_path + ": triangle " + std::to_string(i) + " of mesh '" + m.name +
                               "' names vertex " + std::to_string(m.triangles[i][k]) + " of " +
                               std::to_string(m.vertices_T.size()));
            }
            idx[3 * i + k] = m.triangles[i][k];
          }
        }
        const unsigned id = Attach(g, m.material);
        if (m.material.texture) {
          if (textured.size() <= id) textured.resize(id + 1);
          textured[id] = m;
        }
      }
    } else {
      RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
      auto* v = static_cast<float*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
      if (!v) Fail("rtcSetNewGeometryBuffer");
      v[0] = v[1] = v[2] = 0.0f;
      v[3] = static_cast<float>(opt.sphere_radius_m);
      target_radius_m = opt.sphere_radius_m;
      Material mat;
      if (opt.target == TargetModel::kSphere) {
        mat.albedo = Eigen::Vector3f::Constant(0.8f);
      } else {
        mat.albedo = Eigen::Vector3f::Zero();
        mat.emission = 1.0f;
      }
      Attach(g, mat);
    }
    rtcCommitScene(scene);
    if (rtcGetDeviceError(device) != RTC_ERROR_NONE) Fail("scene build");
  }

  unsigned Attach(RTCGeometry g, const Material& mat) {
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    if (materials.size() <= id) materials.resize(id + 1);
    materials[id] = mat;
    return id;
  }

  /// A mesh in the wrong units (mm read as m) would put the camera inside the target: the
  /// bounding sphere must stay clear of the closest point of the passive relative orbit.
  void CheckMeshFitsTheRange(const std::vector<TriangleMesh>& parts) const {
    const dynamics::HcwPassiveOrbit orbit = dynamics::MakeHcwOrbit(scenario);
    const double period = 2.0 * M_PI / scenario.orbit.MeanMotion();
    double range_min = kInf;
    for (int i = 0; i < 2000; ++i) range_min = std::min(range_min, orbit.Position(period * i / 2000.0).norm());
    const double radius = BoundingRadius(parts);
    if (!(radius < range_min)) {
      throw InputError(opt.mesh_path + ": the mesh's bounding radius " + FormatFull(radius) +
                       " m (target.mesh_scale_m = " + FormatFull(opt.mesh_placement.scale_m) +
                       ") is not smaller than the closest range " + FormatFull(range_min) +
                       " m of the relative orbit; check the mesh units");
    }
  }

  struct Frame {
    Mat3 dcm_HB;     // camera ray directions C = B → H
    std::vector<Mat3> dcm_HB_sample;  // motion blur: dcm_HB at the exposure time of sample k (N² strata)
    std::vector<float> star_L;        // stars: radiance per pixel (empty: none)
    Vec3 o_H;        // camera position (= r_BT_H)
    double o2 = 0.0;       // |o_H|²
    double ball_r2 = 0.0;  // squared radius of the enlarged target ball (MissesTargetBall)
    Mat3 dcm_HN;     // inertial → Hill (stars)
    Vec3 sHat_H;     // towards the sun
    Vec3 c_H;        // Earth centre
    Mat3 dcm_EH;     // Hill → Earth-fixed (texture lookup)
    std::uint64_t seed;  // sensor-noise seed of this image
    std::uint64_t mixed_seed;  // SplitMix64(seed): the sensor's hashes of this image (HashCounterMixed)
    SphereFromOrigin earth_from_camera{Vec3::Zero(), Vec3::Zero(), 0.0};  // (E1) of the camera rays
    // SetSpaceCones: a pixel whose centre ray d has toTarget·d < cos_target and toEarth·d <
    // cos_earth sees space in every sample (false: no pixel is decided so).
    bool space_cones = false;
    Vec3 toTargetHat_H, toEarthHat_H;  // from the camera towards the target ball's and the Earth's centres
    double cos_target = 0.0, cos_earth = 0.0;
  };

  /// Nearest target hit along o + t d (t > 0), t = +inf if none; n = unit normal facing the ray;
  /// prim and bary (if given): the triangle and Embree's barycentric (u, v) of the hit.
  double TraceTarget(const Frame& f, const Vec3& d, Vec3* n, unsigned* geom, unsigned* prim = nullptr,
                     Eigen::Vector2f* bary = nullptr) const {
    if (opt.cull_by_bounding_ball && MissesTargetBall(f, d)) return kInf;
    const Vec3& o = f.o_H;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = static_cast<float>(o.x());
    rh.ray.org_y = static_cast<float>(o.y());
    rh.ray.org_z = static_cast<float>(o.z());
    rh.ray.dir_x = static_cast<float>(d.x());
    rh.ray.dir_y = static_cast<float>(d.y());
    rh.ray.dir_z = static_cast<float>(d.z());
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = std::numeric_limits<float>::infinity();
    rh.ray.time = 0.0f;
    rh.ray.mask = static_cast<unsigned>(-1);
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return kInf;
    Vec3 ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);  // not normalised by Embree
    ng.normalize();
    if (ng.dot(d) > 0.0) ng = -ng;  // two-sided surfaces
    *n = ng;
    *geom = rh.hit.geomID;
    if (prim) *prim = rh.hit.primID;
    if (bary) *bary = Eigen::Vector2f(rh.hit.u, rh.hit.v);
    return rh.ray.tfar;
  }

  /// The ball of MissesTargetBall for a camera at o_H: the vertices' radius plus
  /// 1e-4 (|o| + radius).  The ray Embree traces is the float-rounded o and d, which pass within
  /// ~1e-7 (|o| + radius) of the double ray across the ball (and the float-rotated vertices lie
  /// within ~1e-7 of the radius).  Once per image.
  void SetTargetBall(Frame* f) const {
    f->o2 = f->o_H.squaredNorm();
    const double r = target_radius_m + 1e-4 * (std::sqrt(f->o2) + target_radius_m);
    f->ball_r2 = r * r;
  }

  /// The pixel cones' test of RenderRow, once per image.  A sample ray lies within cone_rad of
  /// its pixel's centre ray (the rotation to H keeps angles), so when the centre ray makes an
  /// angle above θ + cone_rad + margin with the direction to the centre of a ball of angular
  /// radius θ, every sample ray misses that ball: the target's (MissesTargetBall's ball:
  /// sin θ = r / |o|) and the Earth's (sin θ = R / |o − c|).  The margin, 1e-6 rad, covers the
  /// rounding of the cosines and of the per-ray tests (~1e-15 rad) many times over.  Only for a
  /// ray table, culling on, no motion blur (the samples' rotations differ) and no limb glow
  /// (space is not black); the camera outside both balls.
  void SetSpaceCones(Frame* f) const {
    constexpr double kMargin_rad = 1e-6;
    f->space_cones = false;
    if (centre_C.empty() || !opt.cull_by_bounding_ball || !f->dcm_HB_sample.empty() ||
        (opt.earth_limb_glow && opt.draw_earth) || !(f->o2 > f->ball_r2))
      return;
    auto cos_limit = [&](double sin_theta) {
      const double a = std::asin(std::min(1.0, sin_theta)) + cone_rad + kMargin_rad;
      return a < M_PI ? std::cos(a) : -2.0;  // -2: every direction is within the limit
    };
    const double o = std::sqrt(f->o2);
    f->toTargetHat_H = -f->o_H / o;
    f->cos_target = cos_limit(std::sqrt(f->ball_r2) / o);
    if (opt.draw_earth) {
      if (!(f->earth_from_camera.cterm > 0.0)) return;  // inside the Earth's ball
      const double oc = f->earth_from_camera.oc.norm();
      f->toEarthHat_H = -f->earth_from_camera.oc / oc;
      f->cos_earth = cos_limit(R / oc);
    } else {
      f->toEarthHat_H = Vec3::Zero();
      f->cos_earth = 1.0;  // 0 < 1: no Earth to meet
    }
    f->space_cones = true;
  }

  /// True when the ray o_H + t d (t > 0, |d| = 1) passes outside the frame's target ball, which
  /// holds every point Embree could report: most camera rays of a small target, and the call
  /// into Embree is then not made (the image is the same).
  bool MissesTargetBall(const Frame& f, const Vec3& d) const {
    if (f.o2 <= f.ball_r2) return false;  // starts inside the ball
    const double b = -f.o_H.dot(d);  // the ray's parameter at the point closest to the ball's centre
    return b < 0.0 || f.o2 - b * b > f.ball_r2;  // the ball is behind, or the line passes outside it
  }

  bool TargetOccludes(const Vec3& o, const Vec3& d) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay r;
    r.org_x = static_cast<float>(o.x());
    r.org_y = static_cast<float>(o.y());
    r.org_z = static_cast<float>(o.z());
    r.dir_x = static_cast<float>(d.x());
    r.dir_y = static_cast<float>(d.y());
    r.dir_z = static_cast<float>(d.z());
    r.tnear = 0.0f;
    r.tfar = std::numeric_limits<float>::infinity();
    r.time = 0.0f;
    r.mask = static_cast<unsigned>(-1);
    r.id = 0;
    r.flags = 0;
    rtcOccluded1(scene, &ctx, &r);
    return r.tfar < 0.0f;  // Embree sets tfar = −inf on a hit
  }

  /// Diffuse texture value at Embree's barycentric (b1, b2) of a triangle: uv interpolated as
  /// (1 − b1 − b2) uv0 + b1 uv1 + b2 uv2.
  Eigen::Vector3f TextureAlbedo(unsigned geom, unsigned prim, const Eigen::Vector2f& bary) const {
    const TriangleMesh& m = textured[geom];
    const auto& tri = m.triangles[prim];
    const Eigen::Vector2f uv = (1.0f - bary.x() - bary.y()) * m.uv[tri[0]] + bary.x() * m.uv[tri[1]] + bary.y() * m.uv[tri[2]];
    float rgb[3];
    m.material.texture->SampleUv(uv.x(), uv.y(), rgb);
    return Eigen::Vector3f(rgb[0], rgb[1], rgb[2]);
  }

  /// (L4): a ray that misses the Earth passes its centre at tangent altitude h; the glow is
  /// kGlowRadiance exp(−h / H) on the day side, faded across the terminator by the sun's
  /// elevation at the tangent point.
  Eigen::Vector3d LimbGlow(const Frame& f, const Vec3& d) const {
    const double b = (f.c_H - f.o_H).dot(d);
    if (b <= 0.0) return Eigen::Vector3d::Zero();  // looking away from the Earth
    const Vec3 q_H = f.o_H + b * d - f.c_H;        // tangent point relative to the Earth's centre
    const double h = q_H.norm() - R;
    if (h < 0.0 || h > 10.0 * kGlowScaleHeight_m) return Eigen::Vector3d::Zero();
    const double day = std::clamp(0.5 + 2.0 * q_H.normalized().dot(f.sHat_H), 0.0, 1.0);
    return kGlowRadiance * day * std::exp(-h / kGlowScaleHeight_m) * kGlowColour;
  }

  /// The camera ray's Earth distance (E1), +inf without the Earth.
  double CameraRayEarth(const Frame& f, const Vec3& d) const {
    return opt.draw_earth ? IntersectSphere(f.earth_from_camera, d) : kInf;
  }

  /// Radiance of a camera ray that meets neither the target nor the Earth: the limb glow or black.
  Eigen::Vector3d Space(const Frame& f, const Vec3& d) const {
    return opt.earth_limb_glow && opt.draw_earth ? LimbGlow(f, d) : Eigen::Vector3d::Zero();
  }

  /// Linear RGB radiance along one camera ray, t_earth = CameraRayEarth(f, d).   (L1)–(L4) of
  /// docs/rendering.md
  Eigen::Vector3d Shade(const Frame& f, const Vec3& d, double t_earth) const {
    Vec3 n = Vec3::Zero();
    unsigned geom = 0, prim = 0;
    Eigen::Vector2f bary = Eigen::Vector2f::Zero();
    const double t_target = TraceTarget(f, d, &n, &geom, &prim, &bary);
    const Vec3& s = f.sHat_H;
    if (t_earth < t_target) {
      const Vec3 q_H = f.o_H + t_earth * d - f.c_H;
      const Vec3 nE = q_H / R;
      const double cosi = nE.dot(s);
      if (cosi <= 0.0) return Eigen::Vector3d::Zero();  // night side
      const Vec3 q_E = f.dcm_EH * q_H;
      float rgb[3];
      earth->Sample(std::atan2(q_E.y(), q_E.x()), std::asin(std::clamp(q_E.z() / q_E.norm(), -1.0, 1.0)), rgb);
      return opt.earth_albedo_scale * cosi * Eigen::Vector3d(rgb[0], rgb[1], rgb[2]);
    }
    if (!std::isfinite(t_target)) return Space(f, d);
    const Material& m = materials[geom];
    Eigen::Vector3d L = Eigen::Vector3d::Constant(m.emission);
    const double cosi = n.dot(s);
    if (cosi <= 0.0) return L;
    const Vec3 p = f.o_H + t_target * d;
    const Vec3 p_off = p + 1e-4 * n;
    if (opt.draw_earth && std::isfinite(IntersectSphere(p_off, s, f.c_H, R))) return L;  // eclipse
    if (TargetOccludes(p_off, s)) return L;                                              // self-shadow
    L += cosi * (m.texture ? TextureAlbedo(geom, prim, bary) : m.albedo).cast<double>();
    if (m.specular > 0.0f) {
      const Vec3 h = (s - d).normalized();  // Blinn–Phong half vector (view direction −d)
      L += Eigen::Vector3d::Constant(m.specular * std::pow(std::max(0.0, n.dot(h)), static_cast<double>(m.shininess)));
    }
    return L;
  }

  /// Stars as point sources at infinity, hidden behind the target and the Earth, spread
  /// bilinearly over the four pixels around their image point; with motion blur one image point
  /// per exposure stratum, each with 1/N² of the flux (a streak).   (ST2)
  std::vector<float> StarRadiance(const Frame& f) const {
    const int W = camera.width_px, H = camera.height_px;
    std::vector<float> L(static_cast<size_t>(W) * H, 0.0f);
    const std::vector<Mat3> one{f.dcm_HB};
    const std::vector<Mat3>& dcms = f.dcm_HB_sample.empty() ? one : f.dcm_HB_sample;
    const double fx = camera.Fx(), fy = camera.Fy();
    for (const Star& star : stars) {
      const Vec3 d_H = f.dcm_HN * star.uHat_N;
      if (opt.draw_earth && std::isfinite(IntersectSphere(f.o_H, d_H, f.c_H, R))) continue;
      Vec3 n;
      unsigned geom;
      if (std::isfinite(TraceTarget(f, d_H, &n, &geom))) continue;
      const double flux = opt.star_gain * StarPixelRadiance(star.magnitude, fx, fy) / static_cast<double>(dcms.size());
      for (const Mat3& dcm_HB : dcms) {
        const auto uv = camera.Project(dcm_HB.transpose() * d_H);
        if (!uv) continue;
        // Bilinear between the pixel centres (i + ½, j + ½) around the image point.
        const double x = uv->x() - 0.5, y = uv->y() - 0.5;
        const int i0 = static_cast<int>(std::floor(x)), j0 = static_cast<int>(std::floor(y));
        const double ax = x - i0, ay = y - j0;
        for (int dj = 0; dj < 2; ++dj)
          for (int di = 0; di < 2; ++di) {
            const int i = i0 + di, j = j0 + dj;
            if (i < 0 || j < 0 || i >= W || j >= H) continue;
            const double w = (di ? ax : 1.0 - ax) * (dj ? ay : 1.0 - ay);
            L[static_cast<size_t>(j) * W + i] += static_cast<float>(w * flux);
          }
      }
    }
    return L;
  }

  // The camera-frame ray directions of row v, N² per pixel (RenderRow's order): the table's row,
  // or worked out into `buffer` when there is no table.
  const Vec3* RowRays(int v, std::vector<Vec3>* buffer) const {
    const int W = camera.width_px, N = n_axis;
    const std::size_t per_row = static_cast<std::size_t>(W) * N * N;
    if (!ray_C.empty()) return ray_C.data() + per_row * v;
    buffer->resize(per_row);
    FillRowRays(v, buffer->data());
    return buffer->data();
  }
  void FillRowRays(int v, Vec3* out) const {
    const int W = camera.width_px, N = n_axis;
    const camera::PixelRays rays(camera);
    for (int u = 0; u < W; ++u)
      for (int sy = 0; sy < N; ++sy)
        for (int sx = 0; sx < N; ++sx) *out++ = rays.Direction(u + (sx + 0.5) / N, v + (sy + 0.5) / N);
  }

  // Row v of the image (rows are independent: any thread may render any row).  A ray that passes
  // outside the target's ball and misses the Earth sees space: neither Embree nor the shading is
  // called for it (most rays of the vision loop's images).
  void RenderRow(const Frame& f, Image* img, int v, std::vector<Vec3>* ray_buffer) const {
    const int W = camera.width_px, N = n_axis;
    const double inv = 1.0 / (N * N);
    const Vec3* ray = RowRays(v, ray_buffer);
    const bool cull = opt.cull_by_bounding_ball;
    for (int u = 0; u < W; ++u, ray += N * N) {
      Eigen::Vector3d L = Eigen::Vector3d::Zero();
      const std::uint64_t pix = static_cast<std::uint64_t>(v) * W + u;
      if (f.space_cones) {
        const Vec3 c = f.dcm_HB * centre_C[pix];
        if (f.toTargetHat_H.dot(c) < f.cos_target && f.toEarthHat_H.dot(c) < f.cos_earth) {
          ReadPixel(f, img, pix, L);  // every sample sees space: L = 0, as their sum
          continue;
        }
      }
      // Motion blur: sample k of the pixel is taken at exposure stratum (k + shift) mod N², the
      // shift varying over the image so that the time pattern is not the same in every pixel.
      const int shift = (u + 3 * v) % (N * N);
      for (int sy = 0; sy < N; ++sy) {
        for (int sx = 0; sx < N; ++sx) {
          const Vec3& d_C = ray[sy * N + sx];
          const Mat3& dcm_HB = f.dcm_HB_sample.empty() ? f.dcm_HB : f.dcm_HB_sample[(sy * N + sx + shift) % (N * N)];
          const Vec3 d = dcm_HB * d_C;
          const double t_earth = CameraRayEarth(f, d);
          if (cull && !std::isfinite(t_earth) && MissesTargetBall(f, d)) {
            L += Space(f, d);
          } else {
            L += Shade(f, d, t_earth);
          }
        }
      }
      L *= inv;
      ReadPixel(f, img, pix, L);
    }
  }

  // The stars and the sensor on the pixel's mean radiance L.
  void ReadPixel(const Frame& f, Image* img, std::uint64_t pix, Eigen::Vector3d L) const {
    if (!f.star_L.empty()) L += Eigen::Vector3d::Constant(f.star_L[pix]);
    for (int c = 0; c < 3; ++c) img->data[3 * pix + c] = readout.Read(L[c], f.mixed_seed, 3 * pix + c);
  }
};

Renderer::Renderer(const Scenario& scenario, const RenderOptions& options) : impl_(std::make_unique<Impl>()) {
  if (auto err = options.Validate()) throw std::invalid_argument(*err);
  const camera::PinholeCamera cam = camera::PinholeCamera::FromConfig(scenario.camera);
  if (auto err = cam.Validate()) throw std::invalid_argument(*err);
  impl_->scenario = scenario;
  impl_->opt = options;
  impl_->readout = SensorReadout(options.sensor);
  impl_->camera = cam;
  impl_->n_axis = static_cast<int>(std::lround(std::sqrt(static_cast<double>(options.samples_per_pixel))));
  impl_->a = scenario.orbit.SemiMajorAxis();
  impl_->R = scenario.orbit.earth_radius_m;
  if (options.draw_earth) impl_->earth = EarthTexture::Load(options.earth_texture_path);
  if (options.stars) impl_->stars = BrightStars(options.star_magnitude_limit);
  impl_->Build();
  const std::size_t samples = static_cast<std::size_t>(cam.width_px) * cam.height_px * options.samples_per_pixel;
  if (samples <= Impl::kMaxRayTable) {
    impl_->ray_C.resize(samples);
    const std::size_t per_row = samples / static_cast<std::size_t>(cam.height_px);
    for (int v = 0; v < cam.height_px; ++v) impl_->FillRowRays(v, impl_->ray_C.data() + per_row * v);
    const camera::PixelRays rays(cam);
    const int NN = options.samples_per_pixel;
    bool finite = true;
    impl_->centre_C.resize(static_cast<std::size_t>(cam.width_px) * cam.height_px);
    for (int v = 0; v < cam.height_px; ++v)
      for (int u = 0; u < cam.width_px; ++u) {
        const std::size_t pix = static_cast<std::size_t>(v) * cam.width_px + u;
        const Vec3 c = rays.Direction(u + 0.5, v + 0.5);
        impl_->centre_C[pix] = c;
        for (int k = 0; k < NN; ++k) {
          const Vec3& d = impl_->ray_C[pix * NN + k];
          // The angle from the cross product's norm and the dot (accurate at small angles).
          const double angle = std::atan2(c.cross(d).norm(), c.dot(d));
          finite = finite && std::isfinite(angle);
          if (finite) impl_->cone_rad = std::max(impl_->cone_rad, angle);
        }
      }
    // NaN rays (no undistorted preimage) or an implausible cone: no pixel is decided early.
    if (!finite || impl_->cone_rad > 0.1) impl_->centre_C.clear();
  }
}

Renderer::~Renderer() = default;

const camera::PinholeCamera& Renderer::camera() const { return impl_->camera; }
const RenderOptions& Renderer::options() const { return impl_->opt; }

Image Renderer::Render(const RenderPose& pose) const {
  const Impl& im = *impl_;
  Impl::Frame f;
  const Mat3 dcm_HN = dynamics::CircularHillDcm(im.scenario.orbit, pose.t);
  const Mat3 dcm_BN = dynamics::MrpToDcm(pose.sigma_BN);
  f.dcm_HB = dcm_HN * dcm_BN.transpose();
  f.o_H = pose.r_BT_H;
  im.SetTargetBall(&f);
  f.seed = pose.noise_seed != 0 ? pose.noise_seed : im.opt.seed;
  f.mixed_seed = SplitMix64(f.seed);
  f.dcm_HN = dcm_HN;
  f.sHat_H = dcm_HN * im.opt.sunHat_N;
  f.c_H = Vec3(-im.a, 0.0, 0.0);
  f.earth_from_camera = SphereFromOrigin(f.o_H, f.c_H, im.R);
  // Earth-fixed frame E: z_E = z_N, x_E through Greenwich, angle θ(t) = θ0 + ω_E t from x_N.
  const double th = im.opt.greenwich_angle0_rad + im.opt.earth_rotation_rate_rad_s * pose.t;
  Mat3 dcm_EN;
  dcm_EN << std::cos(th), std::sin(th), 0.0, -std::sin(th), std::cos(th), 0.0, 0.0, 0.0, 1.0;
  f.dcm_EH = dcm_EN * dcm_HN.transpose();
  if (im.opt.exposure_time_s > 0.0) {
    // Mid-exposure at t: stratum k at τ_k = ((k + ½)/N² − ½) T; the body turns as
    // dcm_BN(t + τ) = exp(−[ω τ×]) dcm_BN(t), so dcm_HB(t + τ) = dcm_HB(t) exp([ω τ×]).   (B1)
    const int NN = im.n_axis * im.n_axis;
    for (int k = 0; k < NN; ++k) {
      const double tau = ((k + 0.5) / NN - 0.5) * im.opt.exposure_time_s;
      f.dcm_HB_sample.push_back(f.dcm_HB * RotationExp(pose.omega_BN_B * tau));
    }
  }
  im.SetSpaceCones(&f);
  if (im.opt.stars) f.star_L = im.StarRadiance(f);

  Image img;
  img.width = im.camera.width_px;
  img.height = im.camera.height_px;
  img.data.assign(3u * static_cast<size_t>(img.width) * img.height, 0);
  if (im.opt.threads <= 1) {
    std::vector<Vec3> ray_buffer;
    for (int v = 0; v < img.height; ++v) im.RenderRow(f, &img, v, &ray_buffer);
  } else {
    ParallelFor(img.height, im.opt.threads, [&](int v) {
      std::vector<Vec3> ray_buffer;
      im.RenderRow(f, &img, v, &ray_buffer);
    });
  }
  return img;
}

}  // namespace rcvs::render
