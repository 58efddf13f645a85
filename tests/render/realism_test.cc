// Flight-camera realism of the renderer: motion blur, stars, the Earth's limb glow, and the
// camera with intrinsics and distortion in the rendered image.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "cli_util.h"
#include "core/io.h"
#include "render/renderer.h"
#include "render/stars.h"
#include "render_test_util.h"

namespace rcvs::render {
namespace {

using testing::Centroid;
using testing::LookAt;

const Vec3 kR_BT_H(3.0, -12.0, 2.0);

// A self-luminous marker of the given radius, noiseless, no Earth, 16 samples per pixel.
RenderOptions MarkerOptions(double radius_m) {
  RenderOptions o;
  o.target = TargetModel::kMarker;
  o.sphere_radius_m = radius_m;
  o.draw_earth = false;
  o.sensor.noise = false;
  o.samples_per_pixel = 16;
  return o;
}

RenderPose LookingAtTheTarget(const Scenario& s) { return {0.0, LookAt(s, 0.0, -kR_BT_H, Vec3(0, 0, 1)), kR_BT_H}; }

TEST(MotionBlur, StaticCameraRendersTheSameBytesAsNoBlur) {
  const Scenario s = DefaultScenario();
  RenderOptions sharp = RenderOptions::FromScenario(s, 1);
  RenderOptions blurred = sharp;
  blurred.exposure_time_s = 0.05;
  const RenderPose pose = LookingAtTheTarget(s);  // omega_BN_B = 0
  EXPECT_EQ(Renderer(s, sharp).Render(pose).data, Renderer(s, blurred).Render(pose).data);
}

// Second moment of the gray image about its centroid along the image columns [px²].
double ColumnSpread(const Image& img) {
  double u0 = 0, v0 = 0;
  EXPECT_TRUE(Centroid(img, &u0, &v0));
  double s = 0, m = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) {
      s += img.Gray(u, v);
      m += img.Gray(u, v) * (u + 0.5 - u0) * (u + 0.5 - u0);
    }
  return m / s;
}

// A marker seen by a camera yawing about z_B: the image is smeared along the columns by
// ≈ f ω T (±½ of it about the mid-exposure position), the centroid stays.
TEST(MotionBlur, YawRateSmearsAMarkerAlongTheColumns) {
  const Scenario s = DefaultScenario();
  RenderOptions o = MarkerOptions(0.05);
  RenderPose pose = LookingAtTheTarget(s);
  const Image sharp = Renderer(s, o).Render(pose);
  o.exposure_time_s = 0.1;
  pose.omega_BN_B = Vec3(0.0, 0.0, 0.5);  // [rad/s]: f ω T = 176 · 0.05 ≈ 8.8 px
  const Image blurred = Renderer(s, o).Render(pose);
  double us = 0, vs = 0, ub = 0, vb = 0;
  ASSERT_TRUE(Centroid(sharp, &us, &vs));
  ASSERT_TRUE(Centroid(blurred, &ub, &vb));
  EXPECT_NEAR(ub, us, 0.3);
  EXPECT_NEAR(vb, vs, 0.3);
  // A uniform streak of length ℓ adds ℓ²/12 to the variance.
  const double f = camera::PinholeCamera::FromConfig(s.camera).FocalPx();
  const double streak = f * std::tan(0.5 * 0.1 * 0.5) * 2.0;
  EXPECT_NEAR(ColumnSpread(blurred) - ColumnSpread(sharp), streak * streak / 12.0, 0.15 * streak * streak / 12.0);
}

TEST(Stars, GeneratedListFollowsTheDocumentedCounts) {
  const auto stars = BrightStars(6.0);
  EXPECT_NEAR(static_cast<double>(stars.size()), std::pow(10.0, 0.51 * 6.0 + 0.6), 1.0);
  EXPECT_LT(stars.front().magnitude, -1.0);  // a Sirius
  EXPECT_EQ(BrightStars(1.5).size(), 23u);
  double z_mean = 0.0;
  for (const Star& st : stars) {
    EXPECT_NEAR(st.uHat_N.norm(), 1.0, 1e-12);
    z_mean += st.uHat_N.z() / static_cast<double>(stars.size());
  }
  EXPECT_NEAR(z_mean, 0.0, 4.0 / std::sqrt(3.0 * stars.size()));  // uniform: z has variance 1/3
}

TEST(Stars, PhysicalStarsAreFarBelowOneDnAndAmplifiedOnesAppear) {
  const Scenario s = DefaultScenario();
  RenderOptions o = RenderOptions::FromScenario(s, 1);
  o.draw_earth = false;
  o.sensor.noise = false;
  o.target = TargetModel::kMarker;
  o.sphere_radius_m = 1e-3;
  // Looking away from the target, at the sky only.
  const RenderPose pose{0.0, LookAt(s, 0.0, kR_BT_H, Vec3(0, 0, 1)), kR_BT_H};
  o.stars = true;
  EXPECT_EQ(testing::MaxValue(Renderer(s, o).Render(pose)), 0);  // the brightest, m = −1.77: 1e-5 of full scale
  o.star_gain = 1e7;
  const Image sky = Renderer(s, o).Render(pose);
  int lit = 0;
  for (int v = 0; v < sky.height; ++v)
    for (int u = 0; u < sky.width; ++u) lit += sky.Gray(u, v) > 0;
  // ≈ 4500 stars over 4π sr, a 40° × 40° field holds ≈ 4500 · 0.37 / 4π ≈ 130, each on ≤ 4 pixels.
  EXPECT_GT(lit, 20);
  EXPECT_LT(lit, 1200);
}

TEST(Stars, TheTargetHidesTheStarsBehindIt) {
  const Scenario s = DefaultScenario();
  RenderOptions o = RenderOptions::FromScenario(s, 1);
  o.draw_earth = false;
  o.sensor.noise = false;
  o.sunHat_N = dynamics::CircularHillDcm(s.orbit, 0.0).transpose() * (-kR_BT_H.normalized());  // the camera sees the night side
  o.target = TargetModel::kSphere;
  o.sphere_radius_m = 4.0;  // covers most of the image from 12 m
  o.stars = true;
  o.star_gain = 1e8;
  const RenderPose pose = LookingAtTheTarget(s);
  const Image img = Renderer(s, o).Render(pose);
  const camera::PinholeCamera cam = camera::PinholeCamera::FromConfig(s.camera);
  const double f = cam.FocalPx(), rho = kR_BT_H.norm(), r_px = f * std::tan(std::asin(4.0 / rho));
  int inside_lit = 0, outside_lit = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) {
      const double d = std::hypot(u + 0.5 - 64.0, v + 0.5 - 64.0);
      if (img.Gray(u, v) > 0) (d < r_px - 3.0 ? inside_lit : outside_lit) += 1;
    }
  EXPECT_EQ(inside_lit, 0);
  EXPECT_GT(outside_lit, 0);
}

// Looking at the Earth's limb from the target's orbit: with the glow, the sky just above the
// limb on the day side is lit, without it it is black.
TEST(LimbGlow, LightsTheSkyAboveTheDaySideLimb) {
  const Scenario s = DefaultScenario();
  const double a = s.orbit.SemiMajorAxis(), R = s.orbit.earth_radius_m;
  const double dip = std::acos(R / a);  // horizon below the local horizontal
  // Look along +y_H (along track), tilted down to the horizon (Earth at −x_H).
  const Vec3 look_H(-std::sin(dip), std::cos(dip), 0.0);
  RenderOptions o = RenderOptions::FromScenario(s, 1);
  o.sensor.noise = false;
  o.target = TargetModel::kMarker;
  o.sphere_radius_m = 1e-3;
  o.sunHat_N = dynamics::CircularHillDcm(s.orbit, 0.0).transpose() * Vec3(1.0, 0.3, 0.0).normalized();  // sun above: day side
  const RenderPose pose{0.0, LookAt(s, 0.0, look_H, Vec3(1, 0, 0)), Vec3(0.0, -20.0, 0.0)};
  const Image plain = Renderer(s, o).Render(pose);
  o.earth_limb_glow = true;
  const Image glow = Renderer(s, o).Render(pose);
  // The limb crosses the image centre row; sky (image up = +x_H) is above it.
  int sky_plain = 0, sky_glow = 0;
  for (int v = 40; v < 64; ++v) {
    sky_plain += plain.at(64, v, 2);
    sky_glow += glow.at(64, v, 2);
  }
  EXPECT_EQ(sky_plain, 0);
  EXPECT_GT(sky_glow, 50);
  // Far above the limb (the top rows, ≥ 5° ≈ 200 km up) stays black.
  EXPECT_EQ(glow.at(64, 2, 2), 0);
}

// A calibrated, distorted, non-square camera: a marker's centroid lands where Project puts it.
TEST(RenderGeometry, MarkerCentroidMatchesTheDistortedProjection) {
  // The calibrated camera of the example scenario (no mesh: a marker is the target here).
  Scenario s = DefaultScenario();
  s.camera = LoadScenario(std::string(RCVS_SOURCE_DIR) + "/scenarios/mesh_target.toml").camera;
  RenderOptions o = MarkerOptions(0.08);
  const Renderer r(s, o);
  ASSERT_EQ(r.camera().width_px, 160);
  const Mat3 dcm_HN = dynamics::CircularHillDcm(s.orbit, 0.0);
  for (const Vec3& aim_H : {Vec3(0, 0, 0), Vec3(3.0, 0, 2.0), Vec3(-4.0, 0, -2.5)}) {
    const RenderPose pose{0.0, LookAt(s, 0.0, aim_H - kR_BT_H, Vec3(0.3, 0.1, 1.0)), kR_BT_H};
    const Image img = r.Render(pose);
    ASSERT_EQ(img.width, 160);
    ASSERT_EQ(img.height, 120);
    const auto uv = r.camera().Project(dynamics::MrpToDcm(pose.sigma_BN) * dcm_HN.transpose() * (-kR_BT_H));
    ASSERT_TRUE(uv.has_value());
    double u = 0, v = 0;
    ASSERT_TRUE(Centroid(img, &u, &v));
    EXPECT_NEAR(u, uv->x(), 0.3) << aim_H.transpose();
    EXPECT_NEAR(v, uv->y(), 0.3) << aim_H.transpose();
  }
}

// The default scenario's image must not change with the new camera, mesh and realism options:
// tests/render/data/default_scenario_t25.png was written by `rcvs render --t 25` before they
// existed (the commit before "Camera intrinsics and Brown-Conrady distortion ...").
TEST(DefaultScenario, RendersTheSameBytesAsBeforeTheCameraAndMeshOptions) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "rcvs_default_png";
  std::filesystem::remove_all(dir);
  const auto r = rcvs::testing::Rcvs("render --quiet --t 25 --out " + dir.string() + " --out-png " + (dir / "t25.png").string());
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(ReadFile(dir / "t25.png", "render") ==
              ReadFile(std::filesystem::path(RCVS_TEST_DATA_DIR) / "default_scenario_t25.png", "reference"));
}

}  // namespace
}  // namespace rcvs::render
