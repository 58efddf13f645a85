// The renderer's bytes are frozen: every image the dataset and the vision loop render must stay
// bit for bit what the CNN was trained and calibrated on (docs/rendering.md § Throughput).  The
// FNV-1a hash of the image bytes of each case below was computed with main's renderer at dd4839c
// (before the throughput work of 2026-12-24: per-renderer ray table, per-image Earth and hash
// constants, the sensor's early exits) and is stored here; any change of a single byte fails.
//
// Cases: the default scenario along its nominal (the vision loop's poses: 128², 4 spp, sensor
// noise, a new seed per frame), off the nominal by a few degrees, the Earth in view (lit and on
// the night side, its limb with the glow), motion blur with stars, lens distortion, 1 and 9
// samples per pixel, a noiseless sensor, the sphere and the mesh target, and 2 threads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "core/hash.h"
#include "dynamics/hcw.h"
#include "dynamics/truth.h"
#include "guidance/nominal.h"
#include "render/renderer.h"
#include "render_test_util.h"

namespace rcvs::render {
namespace {

std::uint64_t ImageHash(const Image& img) {
  return Fnv1a64(std::string_view(reinterpret_cast<const char*>(img.data.data()), img.data.size()));
}

struct BytesCase {
  std::string name;
  Scenario scenario;
  RenderOptions options;
  std::vector<RenderPose> poses;
};

std::vector<BytesCase> Cases() {
  std::vector<BytesCase> out;
  const Scenario s = DefaultScenario();
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const guidance::NominalInterpolator nom(nominal, s.ego.inertia_kg_m2);
  const dynamics::HcwPassiveOrbit orbit = dynamics::MakeHcwOrbit(s);
  auto along = [&](double t, const Vec3& dsigma, std::uint64_t seed) {
    RenderPose p;
    p.t = t;
    const Vec6 x = nom.State(t);
    p.sigma_BN = x.head<3>() + dsigma;
    p.omega_BN_B = x.tail<3>();
    p.r_BT_H = orbit.Position(t);
    p.noise_seed = seed;
    return p;
  };
  {
    BytesCase c{"nominal", s, RenderOptions::FromScenario(s, 1), {}};
    for (int k = 0; k < 6; ++k) c.poses.push_back(along(10.0 * k, Vec3::Zero(), 0x1234567ull * (k + 1) | 1u));
    c.poses.push_back(along(3.0, Vec3::Zero(), 0));  // RenderOptions::seed
    out.push_back(c);
  }
  {
    BytesCase c{"off_nominal", s, RenderOptions::FromScenario(s, 1), {}};
    for (int k = 0; k < 6; ++k) {
      const Vec3 d = 0.02 * Vec3(std::sin(1.3 * k), std::cos(0.7 * k), std::sin(2.1 * k + 0.4));
      c.poses.push_back(along(1.0 + 8.7 * k, d, 977 + 2 * k));
    }
    out.push_back(c);
  }
  {
    // The camera towards the Earth (centre at −a x_H): the disc, its limb and the night side.
    BytesCase c{"earth_in_view", s, RenderOptions::FromScenario(s, 1), {}};
    c.options.earth_limb_glow = true;
    const Vec3 r_BT_H(0.0, -12.0, 1.0);
    for (int k = 0; k < 4; ++k) {
      const double t = 900.0 * k;
      const double a = s.orbit.SemiMajorAxis(), R = s.orbit.earth_radius_m;
      const double limb = std::asin(R / a);
      const Vec3 look_H(-std::cos(limb + 0.05 * (k - 1)), 0.0, std::sin(limb + 0.05 * (k - 1)));
      c.poses.push_back({t, testing::LookAt(s, t, look_H, Vec3(0, 1, 0)), r_BT_H, 31u + k});
    }
    out.push_back(c);
  }
  {
    BytesCase c{"blur_and_stars", s, RenderOptions::FromScenario(s, 1), {}};
    c.options.exposure_time_s = 0.05;
    c.options.stars = true;
    c.options.star_gain = 1e3;
    for (int k = 0; k < 3; ++k) {
      RenderPose p = along(5.0 + 15.0 * k, Vec3(0.01, -0.01, 0.0), 55 + k);
      p.omega_BN_B = Vec3(0.01, -0.02, 0.015);
      c.poses.push_back(p);
    }
    out.push_back(c);
  }
  {
    Scenario sd = s;
    sd.camera.k1 = -0.05;
    sd.camera.p1 = 1e-3;
    BytesCase c{"distortion", sd, RenderOptions::FromScenario(sd, 1), {}};
    for (int k = 0; k < 3; ++k) c.poses.push_back(along(2.0 + 20.0 * k, Vec3::Zero(), 71 + k));
    out.push_back(c);
  }
  for (const int spp : {1, 9}) {
    BytesCase c{"spp" + std::to_string(spp), s, RenderOptions::FromScenario(s, 1), {}};
    c.options.samples_per_pixel = spp;
    for (int k = 0; k < 3; ++k) c.poses.push_back(along(4.0 + 17.0 * k, Vec3::Zero(), 81 + k));
    out.push_back(c);
  }
  {
    BytesCase c{"noiseless", s, RenderOptions::FromScenario(s, 1), {}};
    c.options.sensor.noise = false;
    for (int k = 0; k < 2; ++k) c.poses.push_back(along(6.0 + 30.0 * k, Vec3::Zero(), 91 + k));
    out.push_back(c);
  }
  {
    BytesCase c{"sphere", s, RenderOptions::FromScenario(s, 1), {}};
    c.options.target = TargetModel::kSphere;
    c.options.sphere_radius_m = 1.5;
    for (int k = 0; k < 2; ++k) c.poses.push_back(along(8.0 + 25.0 * k, Vec3::Zero(), 101 + k));
    out.push_back(c);
  }
  {
    BytesCase c{"mesh", s, RenderOptions::FromScenario(s, 1), {}};
    c.options.target = TargetModel::kMesh;
    c.options.mesh_path = std::string(RCVS_SOURCE_DIR) + "/scenarios/meshes/satellite.obj";
    for (int k = 0; k < 2; ++k) c.poses.push_back(along(12.0 + 20.0 * k, Vec3::Zero(), 111 + k));
    out.push_back(c);
  }
  {
    BytesCase c{"two_threads", s, RenderOptions::FromScenario(s, 2), {}};
    for (int k = 0; k < 2; ++k) c.poses.push_back(along(7.0 + 30.0 * k, Vec3(0.005, 0.0, -0.01), 121 + k));
    out.push_back(c);
  }
  return out;
}

// FNV-1a of each case's images in order, rendered by main's renderer at dd4839c.
const std::vector<std::pair<std::string, std::vector<std::uint64_t>>> kMainHashes = {
    {"nominal", {0x6304353b107c2f13ull, 0x4cbc46bf9999ce8eull, 0xd61dfa05cc73d670ull, 0x86ff2a800d95eb52ull, 0xf8d0b59fc4ddd5daull, 0x72ea4b1110a796d5ull, 0x4abc4623ce511fa6ull}},
    {"off_nominal", {0xbd7f501ec923568bull, 0x29168ca7ee2e4138ull, 0x36f3dfde23d4fb7cull, 0xa40c72d3460593a2ull, 0xc41403c80424d32aull, 0x1325312e46f1197full}},
    {"earth_in_view", {0x1ce0dfd3906529aaull, 0x697a53d201669946ull, 0xa43be9025ce9d8dcull, 0xd74115ef19f0640aull}},
    {"blur_and_stars", {0x67efb20f48708ff5ull, 0x1272c1df23a88043ull, 0x42533b41a5e4aa09ull}},
    {"distortion", {0xf0b570def1183d72ull, 0xbc68b9153697f984ull, 0x04a056b4f9359fc6ull}},
    {"spp1", {0xeb7fc1c76a24b31bull, 0x20b4eb040e5bae7bull, 0xb5dfae8c4bba13e3ull}},
    {"spp9", {0x47d2f7f703dffb9bull, 0xf06a496c6502a7adull, 0xa7b398eaa2d6e0eaull}},
    {"noiseless", {0xe8aec0fd3b67aa7dull, 0x7aba41713bb1e820ull}},
    {"sphere", {0xd3d26ede3e4ab350ull, 0xc42a0d97da63dcd6ull}},
    {"mesh", {0x46443db04f419005ull, 0xb9a5fb5bc2a38ecfull}},
    {"two_threads", {0x7dc787ac7532ce9dull, 0x6236bdc92631d2ccull}},
};

TEST(RenderBytes, EveryImageIsBitIdenticalToMainsRenderer) {
  std::string table;
  std::map<std::string, int> content;  // brightest DN of each case: the cases are not black
  for (const BytesCase& c : Cases()) {
    const Renderer r(c.scenario, c.options);
    const std::vector<std::uint64_t>* expected = nullptr;
    for (const auto& [name, hashes] : kMainHashes)
      if (name == c.name) expected = &hashes;
    table += "    {\"" + c.name + "\", {";
    for (size_t i = 0; i < c.poses.size(); ++i) {
      const Image img = r.Render(c.poses[i]);
      const std::uint64_t h = ImageHash(img);
      content[c.name] = std::max(content[c.name], testing::MaxValue(img));
      char buf[32];
      std::snprintf(buf, sizeof buf, "0x%016llxull", static_cast<unsigned long long>(h));
      table += (i ? ", " : "") + std::string(buf);
      if (expected == nullptr || expected->size() != c.poses.size()) {
        ADD_FAILURE() << "no stored hashes for " << c.name << " image " << i;
      } else {
        EXPECT_EQ(h, (*expected)[i]) << c.name << " image " << i;
      }
    }
    table += "}},\n";
  }
  for (const auto& [name, max_dn] : content) EXPECT_GT(max_dn, 100) << name << " has no lit target or Earth";
  if (HasFailure()) std::printf("hashes of this renderer:\n%s", table.c_str());
}

// The pixel cones (RenderRow decides a pixel whose cone misses the target's ball and the Earth
// without its sample rays): the bytes of tracing every ray (cull_by_bounding_ball = false, no
// cone, every sample shaded).  The cones are on (no blur, no limb glow); the poses put the
// target whole, cut by the border or just outside the view, and the Earth's limb across the
// image, lit and dark, for the satellite and the sphere, with and without lens distortion.
TEST(RenderBytes, ThePixelConesGiveTheImageOfTracingEveryRay) {
  for (const bool distorted : {false, true}) {
    Scenario s = DefaultScenario();
    if (distorted) s.camera.k1 = -0.05;
    const double a = s.orbit.SemiMajorAxis(), R = s.orbit.earth_radius_m;
    const double limb = std::asin(R / a);
    for (const TargetModel model : {TargetModel::kSatellite, TargetModel::kSphere}) {
      RenderOptions o = RenderOptions::FromScenario(s, 1);
      o.target = model;
      o.sphere_radius_m = 1.5;
      RenderOptions all = o;
      all.cull_by_bounding_ball = false;
      const Renderer culled(s, o), traced(s, all);
      for (int k = 0; k < 8; ++k) {
        const double t = 60.0 * k;
        // The target in front, towards the Earth's limb (Earth centre at −a x_H), at 8–40 m.
        const double elevation = limb + 0.02 * (k % 4 - 2);  // the limb above, across or below the image centre
        const Vec3 limb_H(-std::cos(elevation), 0.0, std::sin(elevation));
        const Vec3 r_BT_H = -(8.0 + 4.5 * k) * limb_H + Vec3(0.0, 0.4 * (k % 3) - 0.4, 0.0);
        const Vec3 aim_H = (k % 4) * 0.9 * Vec3(0.0, 1.0, -0.5);  // off-centre: cut or outside the view
        RenderPose pose{t, testing::LookAt(s, t, aim_H - r_BT_H, Vec3(0, 1, 0)), r_BT_H, 200u + k};
        const Image x = culled.Render(pose), y = traced.Render(pose);
        long differ = 0;
        for (size_t i = 0; i < x.data.size(); ++i) differ += x.data[i] != y.data[i];
        EXPECT_EQ(differ, 0) << to_string(model) << (distorted ? " distorted" : "") << " pose " << k;
        long bright = 0;
        for (int j = 0; j < x.height; ++j)
          for (int i = 0; i < x.width; ++i) bright += x.Gray(i, j) > 20.0;
        EXPECT_TRUE(bright > 1000 && bright < x.width * x.height - 1000) << "the Earth's limb is not across pose " << k;
      }
    }
  }
}

}  // namespace
}  // namespace rcvs::render
