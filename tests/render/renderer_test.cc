// Renderer acceptance tests (docs/rendering.md § Tests: geometry, lighting, determinism).  Scenes
// use the default scenario at t = 0 with the world centred on the target (Hill frame H).
#include "render/renderer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "render/satellite.h"
#include "render_test_util.h"

namespace rcvs::render {
namespace {

using testing::Centroid;
using testing::LookAt;
using testing::MaxValue;

RenderOptions Clean(TargetModel model) {
  RenderOptions o;
  o.target = model;
  o.draw_earth = false;
  o.sensor.noise = false;
  o.samples_per_pixel = 1;
  return o;
}

Vec3 SunN(const Scenario& s, const Vec3& sun_H) { return dynamics::CircularHillDcm(s.orbit, 0.0).transpose() * sun_H.normalized(); }

TEST(RenderOptions, DefaultsAreValid) { EXPECT_FALSE(RenderOptions{}.Validate().has_value()); }

TEST(RenderOptions, RejectsANonSquareSampleCount) {
  RenderOptions o;
  o.samples_per_pixel = 3;
  EXPECT_EQ(o.Validate().value_or(""),
            "RenderOptions::samples_per_pixel = 3. Violated: samples_per_pixel is a square in 1..256");
  EXPECT_THROW(Renderer(DefaultScenario(), o), std::invalid_argument);
}

TEST(Scene, SatelliteFitsInADocumentedBoundingSphere) {
  const double r = SatelliteBoundingRadius();
  EXPECT_GT(r, 2.5);
  EXPECT_LT(r, 3.0);
  EXPECT_EQ(BuildSatellite().size(), 6u);
}

// A self-luminous 0.1 m marker at the target, seen from 20 m at several off-axis attitudes:
// the intensity centroid lies within 0.5 px of the pinhole projection (P1) of its centre.
TEST(RenderGeometry, MarkerCentroidMatchesThePinholeProjection) {
  const Scenario s = DefaultScenario();
  RenderOptions o = Clean(TargetModel::kMarker);
  o.sphere_radius_m = 0.1;
  o.samples_per_pixel = 16;
  const Renderer r(s, o);
  const Vec3 r_BT_H(3.0, -20.0, 2.0);
  const Mat3 dcm_HN = dynamics::CircularHillDcm(s.orbit, 0.0);
  for (const Vec3& aim_H : {Vec3(0, 0, 0), Vec3(2.0, 0, 1.0), Vec3(-3.0, 0, -2.5), Vec3(1.3, 0, -4.1)}) {
    const RenderPose pose{0.0, LookAt(s, 0.0, aim_H - r_BT_H, Vec3(0.3, 0.1, 1.0)), r_BT_H};
    const Vec3 p_B = dynamics::MrpToDcm(pose.sigma_BN) * dcm_HN.transpose() * (-r_BT_H);
    const auto uv = r.camera().Project(p_B);
    ASSERT_TRUE(uv.has_value());
    double u = 0, v = 0;
    ASSERT_TRUE(Centroid(r.Render(pose), &u, &v));
    EXPECT_NEAR(u, uv->x(), 0.5) << "aim " << aim_H.transpose();
    EXPECT_NEAR(v, uv->y(), 0.5) << "aim " << aim_H.transpose();
  }
}

// Rolling the camera by 180° about the boresight maps pixel (u, v) to (W−1−u, H−1−v); the
// satellite's asymmetric features make the image differ from its own point reflection.
TEST(RenderGeometry, RollingTheCamera180DegreesFlipsTheImage) {
  const Scenario s = DefaultScenario();
  RenderOptions o = Clean(TargetModel::kSatellite);
  o.sunHat_N = SunN(s, Vec3(0.4, -1.0, 0.6));
  const Renderer r(s, o);
  const Vec3 r_BT_H(1.0, -9.0, 1.5);
  const Vec3 sigma = LookAt(s, 0.0, Vec3(0.2, 0.0, 0.3) - r_BT_H, Vec3(0, 0, 1));
  const Mat3 roll = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  const Vec3 sigma_rolled = dynamics::DcmToMrp(roll * dynamics::MrpToDcm(sigma));
  const Image a = r.Render({0.0, sigma, r_BT_H});
  const Image b = r.Render({0.0, sigma_rolled, r_BT_H});
  const int W = a.width, H = a.height;
  int mismatched = 0, asymmetric = 0, lit = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      lit += a.Gray(u, v) > 0;
      mismatched += std::abs(a.Gray(u, v) - b.Gray(W - 1 - u, H - 1 - v)) > 3.0;
      asymmetric += std::abs(a.Gray(u, v) - a.Gray(W - 1 - u, H - 1 - v)) > 3.0;
    }
  EXPECT_GT(lit, W * H / 20);
  EXPECT_LE(mismatched, W * H / 500);  // edge pixels may round differently
  EXPECT_GT(asymmetric, W * H / 50);
}

// Pointing the boresight away by more than half the field of view plus the target's angular
// radius leaves the image black (Earth off); pointing at it does not.
TEST(RenderGeometry, TargetDisappearsWhenOutsideTheFieldOfView) {
  const Scenario s = DefaultScenario();
  const Renderer r(s, Clean(TargetModel::kSatellite));
  const Vec3 r_BT_H(0.0, -15.0, 0.0);
  const double away = (0.5 * s.camera.fov_deg * M_PI / 180.0) * std::sqrt(2.0) + std::asin(3.0 / 15.0) + 0.02;
  const Vec3 look_in = -r_BT_H;
  EXPECT_GT(MaxValue(r.Render({0.0, LookAt(s, 0.0, look_in, Vec3(0, 0, 1)), r_BT_H})), 50);
  for (const Vec3& axis : {Vec3(0, 0, 1), Vec3(1, 0, 0), Vec3(1, 0, 1).normalized()}) {
    const Vec3 look_out = Eigen::AngleAxisd(away, axis) * look_in;
    EXPECT_EQ(MaxValue(r.Render({0.0, LookAt(s, 0.0, look_out, Vec3(0, 0, 1)), r_BT_H})), 0) << axis.transpose();
  }
}

// Same camera, sun above the local horizon vs. behind the Earth (eclipse, sun along −x_H).
TEST(RenderLighting, SunlitImageIsBrighterThanAnEclipsedOne) {
  const Scenario s = DefaultScenario();
  RenderOptions o;
  o.sunHat_N = SunN(s, Vec3(0.5, -1.0, 0.3));
  const Renderer lit(s, o);
  o.sunHat_N = SunN(s, Vec3(-1.0, 0.05, 0.02));
  const Renderer dark(s, o);
  const Vec3 r_BT_H(0.0, -12.0, 1.0);
  const RenderPose pose{0.0, LookAt(s, 0.0, -r_BT_H, Vec3(0, 0, 1)), r_BT_H};
  const double m_lit = lit.Render(pose).MeanGray(), m_dark = dark.Render(pose).MeanGray();
  EXPECT_GT(m_lit, 2.0);
  EXPECT_LT(m_dark, 0.5);  // read noise only
  EXPECT_GT(m_lit, 10.0 * m_dark);
}

// A 1 m grey sphere (albedo 0.8) seen from 10 m, noiseless, one sample per pixel: each pixel
// whose ray hits the sphere well inside its silhouette reads round(255 · 0.8 · max(0, n̂·ŝ)).
TEST(RenderLighting, SphereShadingFollowsLambertsLaw) {
  const Scenario s = DefaultScenario();
  RenderOptions o = Clean(TargetModel::kSphere);
  const Vec3 sun_H = Vec3(0.7, -0.5, 0.3).normalized();
  o.sunHat_N = SunN(s, sun_H);
  const Renderer r(s, o);
  const Vec3 r_BT_H(0.0, -10.0, 0.0);
  const RenderPose pose{0.0, LookAt(s, 0.0, -r_BT_H, Vec3(0, 0, 1)), r_BT_H};
  const Image img = r.Render(pose);
  const Mat3 dcm_HB = dynamics::CircularHillDcm(s.orbit, 0.0) * dynamics::MrpToDcm(pose.sigma_BN).transpose();
  int checked = 0, lit = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) {
      const Vec3 d = dcm_HB * r.camera().RayDirection(u + 0.5, v + 0.5);
      const double b = r_BT_H.dot(d), c = r_BT_H.squaredNorm() - 1.0, disc = b * b - c;
      if (disc < 0.19) continue;  // miss, or within the outer 10 % of the silhouette
      const Vec3 n = r_BT_H + (-b - std::sqrt(disc)) * d;
      const double cosi = n.dot(sun_H);
      if (std::abs(cosi) < 0.02) continue;  // terminator
      const double expected = std::round(255.0 * 0.8 * std::max(0.0, cosi));
      EXPECT_NEAR(img.at(u, v, 0), expected, 1.0) << "pixel " << u << "," << v;
      ++checked;
      lit += cosi > 0;
    }
  EXPECT_GT(checked, 500);
  EXPECT_GT(lit, 200);
}

// Looking straight down (nadir, −x_H) with a wide lens, sun along +y_H: the lit half of the
// Earth is the half of the image on the side where +y_H projects.
TEST(RenderLighting, EarthIsLitOnTheSunsSide) {
  Scenario s = DefaultScenario();
  s.camera.fov_deg = 150.0;
  s.camera.width_px = s.camera.height_px = 64;
  RenderOptions o;
  o.sensor.noise = false;
  o.samples_per_pixel = 1;
  o.target = TargetModel::kMarker;  // a 1 cm marker 100 m away, out of view
  o.sphere_radius_m = 0.01;
  o.sunHat_N = SunN(s, Vec3(0.0, 1.0, 0.0));
  const Renderer r(s, o);
  const Vec3 r_BT_H(0.0, 0.0, 100.0);
  const RenderPose pose{0.0, LookAt(s, 0.0, Vec3(-1, 0, 0), Vec3(0, 0, 1)), r_BT_H};
  const Image img = r.Render(pose);
  const Mat3 dcm_BH = dynamics::MrpToDcm(pose.sigma_BN) * dynamics::CircularHillDcm(s.orbit, 0.0).transpose();
  const auto uv_sun = r.camera().Project(dcm_BH * Vec3(-1.0, 1.0, 0.0));  // below, towards +y_H
  ASSERT_TRUE(uv_sun.has_value());
  const bool sun_right = uv_sun->x() > 0.5 * img.width;
  double right = 0, left = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) (u >= img.width / 2 ? right : left) += img.Gray(u, v);
  EXPECT_GT(sun_right ? right : left, 5.0 * (sun_right ? left : right) + 1.0);
}

// The full scene (satellite, Earth, sensor noise, 4 samples per pixel): identical PNG bytes with
// 1 and 2 threads, different bytes for another seed.
TEST(RenderDeterminism, SameSeedGivesByteIdenticalPngWithOneAndTwoThreads) {
  Scenario s = DefaultScenario();
  const Vec3 r_BT_H(2.0, -10.0, 6.0);
  const RenderPose pose{3.0, LookAt(s, 3.0, Vec3(-3.0, 0.0, -1.0) - r_BT_H, Vec3(0, 0, 1)), r_BT_H};
  RenderOptions o;
  o.seed = 11;
  o.threads = 1;
  const std::string png1 = EncodePng(Renderer(s, o).Render(pose));
  o.threads = 2;
  const std::string png2 = EncodePng(Renderer(s, o).Render(pose));
  o.seed = 12;
  const std::string png3 = EncodePng(Renderer(s, o).Render(pose));
  EXPECT_EQ(png1, png2);
  EXPECT_NE(png1, png3);
  const Image back = DecodeImage(png1, "png1");
  EXPECT_EQ(back.width, s.camera.width_px);
  EXPECT_GT(back.MeanGray(), 1.0);
}

// Rays outside the target's bounding ball skip Embree: the bytes must be those of tracing every
// ray.  The satellite and the sphere, from 4 to 30 m, aimed so that the target is whole, cut by
// the image border or outside the view, under the scenario's sun (the target lit: a wrongly
// skipped ray would show), with the Earth, noise, motion blur and stars on (the stars are hidden
// by the target through the same test).
TEST(RenderCulling, TheBoundingBallGivesTheImageOfTracingEveryRay) {
  const Scenario s = DefaultScenario();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const TargetModel model : {TargetModel::kSatellite, TargetModel::kSphere}) {
    RenderOptions o = RenderOptions::FromScenario(s, 1);
    o.target = model;
    o.sphere_radius_m = 1.5;
    o.exposure_time_s = 0.05;
    o.stars = true;
    o.star_gain = 1e3;
    RenderOptions all = o;
    all.cull_by_bounding_ball = false;
    const Renderer culled(s, o), traced(s, all);
    int lit = 0;
    for (int k = 0; k < 12; ++k) {
      const Vec3 r_BT_H = (4.0 + 26.0 * (k / 11.0)) * Vec3(U(rng), U(rng), U(rng)).normalized();
      const Vec3 aim_H = (k % 3) * 2.5 * Vec3(U(rng), U(rng), U(rng));  // off-centre: cut or outside the view
      RenderPose pose{1.0 * k, LookAt(s, 1.0 * k, aim_H - r_BT_H, Vec3(U(rng), U(rng), 1.0)), r_BT_H};
      pose.omega_BN_B = Vec3(0.01, -0.02, 0.015);
      pose.noise_seed = 100 + k;
      const Image a = culled.Render(pose), b = traced.Render(pose);
      long differ = 0;
      for (size_t i = 0; i < a.data.size(); ++i) differ += a.data[i] != b.data[i];
      EXPECT_EQ(differ, 0) << to_string(model) << " pose " << k;
      int bright = 0;
      for (const auto v : a.data) bright += v > 40;
      lit += bright > 60;
    }
    EXPECT_GE(lit, 6) << to_string(model);  // the lit target was in view in most poses
  }
}

// The materials are the [render] section's, rounded to single precision; the defaults the same.
TEST(SatelliteMaterials, FromConfigTakesEveryRenderMaterialSetting) {
  RenderConfig rc;
  rc.foil_albedo = Vec3(0.5, 0.25, 0.125);
  rc.cell_specular = 0.375;
  rc.cell_shininess = 12.0;
  const SatelliteMaterials m = SatelliteMaterials::FromConfig(rc);
  EXPECT_EQ(m.foil_albedo, Eigen::Vector3f(0.5f, 0.25f, 0.125f));
  EXPECT_EQ(m.cell_specular, 0.375f);
  EXPECT_EQ(m.cell_shininess, 12.0f);
  const SatelliteMaterials d = SatelliteMaterials::FromConfig(RenderConfig{});
  EXPECT_EQ(d.foil_albedo, SatelliteMaterials{}.foil_albedo);
  EXPECT_EQ(d.cell_specular, SatelliteMaterials{}.cell_specular);
  EXPECT_EQ(d.cell_shininess, SatelliteMaterials{}.cell_shininess);
  // The literals these defaults replaced.
  EXPECT_EQ(d.foil_albedo, Eigen::Vector3f(0.75f, 0.55f, 0.20f));
  EXPECT_EQ(d.cell_specular, 0.6f);
  EXPECT_EQ(d.cell_shininess, 80.0f);
}

}  // namespace
}  // namespace rcvs::render
