// The only file that includes Embree (STYLE: third-party headers stay in .cc files).
#include "render/renderer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>
#include <vector>

#include "core/error.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "render/satellite.h"

namespace rcvs::render {

std::string_view to_string(TargetModel m) {
  switch (m) {
    case TargetModel::kSatellite:
      return "satellite";
    case TargetModel::kSphere:
      return "sphere";
    case TargetModel::kMarker:
      return "marker";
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
  return sensor.Validate();
}

RenderOptions RenderOptions::FromScenario(const Scenario& scenario, int threads) {
  const RenderConfig& rc = scenario.render;
  RenderOptions o;
  o.sunHat_N = rc.sun_direction_N.normalized();
  o.samples_per_pixel = rc.samples_per_pixel;
  o.seed = static_cast<std::uint64_t>(scenario.seeds.base);
  o.threads = threads;
  o.draw_earth = rc.earth;
  o.earth_albedo_scale = rc.earth_albedo_scale;
  o.sensor.exposure = rc.exposure;
  o.sensor.full_well_e = rc.full_well_e;
  o.sensor.read_noise_e = rc.read_noise_e;
  o.sensor.noise = rc.noise;
  o.materials.foil_albedo = rc.foil_albedo.cast<float>();
  o.materials.cell_specular = static_cast<float>(rc.cell_specular);
  o.materials.cell_shininess = static_cast<float>(rc.cell_shininess);
  return o;
}

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Nearest t > 0 with |o + t d − c| = R (|d| = 1), or +inf.   (E1)
double IntersectSphere(const Vec3& o, const Vec3& d, const Vec3& c, double R) {
  const Vec3 oc = o - c;
  const double b = oc.dot(d);
  const double ocn = oc.norm();
  const double cterm = (ocn - R) * (ocn + R);  // |oc|² − R² without cancellation
  const double disc = b * b - cterm;
  if (disc < 0.0) return kInf;
  const double sq = std::sqrt(disc);
  const double t0 = -b - sq;
  if (t0 > 0.0) return t0;
  const double t1 = -b + sq;
  return (cterm < 0.0 && t1 > 0.0) ? t1 : kInf;
}
}  // namespace

struct Renderer::Impl {
  Scenario scenario;
  RenderOptions opt;
  PinholeCamera camera;
  int n_axis = 2;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Material> materials;  // by geomID
  std::shared_ptr<const EarthTexture> earth;
  double a = 0.0, R = 0.0;  // [m] orbit radius, Earth radius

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
    const Eigen::Matrix3f dcm_HT = MrpToDcm(scenario.target.sigma_TH).transpose().cast<float>();
    if (opt.target == TargetModel::kSatellite) {
      for (const TriangleMesh& m : BuildSatellite(opt.materials)) {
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
        for (size_t i = 0; i < m.triangles.size(); ++i)
          for (int k = 0; k < 3; ++k) idx[3 * i + k] = m.triangles[i][k];
        Attach(g, m.material);
      }
    } else {
      RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
      auto* v = static_cast<float*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
      if (!v) Fail("rtcSetNewGeometryBuffer");
      v[0] = v[1] = v[2] = 0.0f;
      v[3] = static_cast<float>(opt.sphere_radius_m);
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

  void Attach(RTCGeometry g, const Material& mat) {
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    if (materials.size() <= id) materials.resize(id + 1);
    materials[id] = mat;
  }

  struct Frame {
    Mat3 dcm_HB;     // camera ray directions C = B → H
    Vec3 o_H;        // camera position (= r_BT_H)
    Vec3 sHat_H;     // towards the sun
    Vec3 c_H;        // Earth centre
    Mat3 dcm_EH;     // Hill → Earth-fixed (texture lookup)
    std::uint64_t seed;  // sensor-noise seed of this image
  };

  /// Nearest target hit along o + t d (t > 0), t = +inf if none; n = unit normal facing the ray.
  double TraceTarget(const Vec3& o, const Vec3& d, Vec3* n, unsigned* geom) const {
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
    return rh.ray.tfar;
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

  /// Linear RGB radiance along one camera ray.   (L1)–(L3) of docs/rendering.md
  Eigen::Vector3d Shade(const Frame& f, const Vec3& d) const {
    Vec3 n = Vec3::Zero();
    unsigned geom = 0;
    const double t_target = TraceTarget(f.o_H, d, &n, &geom);
    const double t_earth = opt.draw_earth ? IntersectSphere(f.o_H, d, f.c_H, R) : kInf;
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
    if (!std::isfinite(t_target)) return Eigen::Vector3d::Zero();  // black space
    const Material& m = materials[geom];
    Eigen::Vector3d L = Eigen::Vector3d::Constant(m.emission);
    const double cosi = n.dot(s);
    if (cosi <= 0.0) return L;
    const Vec3 p = f.o_H + t_target * d;
    const Vec3 p_off = p + 1e-4 * n;
    if (opt.draw_earth && std::isfinite(IntersectSphere(p_off, s, f.c_H, R))) return L;  // eclipse
    if (TargetOccludes(p_off, s)) return L;                                              // self-shadow
    L += cosi * m.albedo.cast<double>();
    if (m.specular > 0.0f) {
      const Vec3 h = (s - d).normalized();  // Blinn–Phong half vector (view direction −d)
      L += Eigen::Vector3d::Constant(m.specular * std::pow(std::max(0.0, n.dot(h)), static_cast<double>(m.shininess)));
    }
    return L;
  }

  void RenderRows(const Frame& f, Image* img, std::atomic<int>* next_row) const {
    const int W = camera.width_px, H = camera.height_px, N = n_axis;
    const double inv = 1.0 / (N * N);
    for (;;) {
      const int v = next_row->fetch_add(1);
      if (v >= H) return;
      for (int u = 0; u < W; ++u) {
        Eigen::Vector3d L = Eigen::Vector3d::Zero();
        for (int sy = 0; sy < N; ++sy) {
          for (int sx = 0; sx < N; ++sx) {
            const Vec3 d_C = camera.RayDirection(u + (sx + 0.5) / N, v + (sy + 0.5) / N);
            L += Shade(f, f.dcm_HB * d_C);
          }
        }
        L *= inv;
        const std::uint64_t pix = static_cast<std::uint64_t>(v) * W + u;
        for (int c = 0; c < 3; ++c) img->data[3 * pix + c] = SensorResponse(opt.sensor, L[c], f.seed, 3 * pix + c);
      }
    }
  }
};

Renderer::Renderer(const Scenario& scenario, const RenderOptions& options) : impl_(std::make_unique<Impl>()) {
  if (auto err = options.Validate()) throw std::invalid_argument(*err);
  const PinholeCamera cam = PinholeCamera::FromConfig(scenario.camera);
  if (auto err = cam.Validate()) throw std::invalid_argument(*err);
  impl_->scenario = scenario;
  impl_->opt = options;
  impl_->camera = cam;
  impl_->n_axis = static_cast<int>(std::lround(std::sqrt(static_cast<double>(options.samples_per_pixel))));
  impl_->a = scenario.orbit.SemiMajorAxis();
  impl_->R = scenario.orbit.earth_radius_m;
  if (options.draw_earth) impl_->earth = EarthTexture::Load(options.earth_texture_path);
  impl_->Build();
}

Renderer::~Renderer() = default;

const PinholeCamera& Renderer::camera() const { return impl_->camera; }
const RenderOptions& Renderer::options() const { return impl_->opt; }

Image Renderer::Render(const RenderPose& pose) const {
  const Impl& im = *impl_;
  Impl::Frame f;
  const Mat3 dcm_HN = CircularHillDcm(im.scenario.orbit, pose.t);
  const Mat3 dcm_BN = MrpToDcm(pose.sigma_BN);
  f.dcm_HB = dcm_HN * dcm_BN.transpose();
  f.o_H = pose.r_BT_H;
  f.seed = pose.noise_seed != 0 ? pose.noise_seed : im.opt.seed;
  f.sHat_H = dcm_HN * im.opt.sunHat_N;
  f.c_H = Vec3(-im.a, 0.0, 0.0);
  // Earth-fixed frame E: z_E = z_N, x_E through Greenwich, angle θ(t) = θ0 + ω_E t from x_N.
  const double th = im.opt.greenwich_angle0_rad + im.opt.earth_rotation_rate_rad_s * pose.t;
  Mat3 dcm_EN;
  dcm_EN << std::cos(th), std::sin(th), 0.0, -std::sin(th), std::cos(th), 0.0, 0.0, 0.0, 1.0;
  f.dcm_EH = dcm_EN * dcm_HN.transpose();

  Image img;
  img.width = im.camera.width_px;
  img.height = im.camera.height_px;
  img.data.assign(3u * static_cast<size_t>(img.width) * img.height, 0);
  std::atomic<int> next_row{0};
  const int nt = std::min(im.opt.threads, img.height);
  if (nt <= 1) {
    im.RenderRows(f, &img, &next_row);
  } else {
    std::vector<std::thread> pool;
    pool.reserve(nt);
    for (int k = 0; k < nt; ++k) pool.emplace_back([&] { im.RenderRows(f, &img, &next_row); });
    for (auto& th_ : pool) th_.join();
  }
  return img;
}

}  // namespace rcvs::render
